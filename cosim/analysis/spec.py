"""What a config's ``[plots]`` table names, checked without loading matplotlib (a config
is validated before anything runs): the keys it may have and the variables it draws.
The ``[metrics]`` table's are :func:`cosim.analysis.figures.references`."""
from __future__ import annotations

import math

from cosim.engine.config import known_keys
from cosim.engine.errors import ConfigError

PLOT_KEYS = {"gates", "window", "panels", "span", "spectra"}
MAX_WINDOW_S = 1e9   # s: a gate plot's window beyond this (some 30 years) is a typo, not a plot
DEFAULT_WINDOW_S = 4e-4


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _names(value, file: str, key: str) -> list:
    """A list of 'instance.variable' (each checked by the caller, against the models)."""
    if not isinstance(value, list):
        raise ConfigError(f"expected a list of 'instance.variable', got {value!r:.60}", file, key)
    return value


def check_plots(plots, file: str) -> None:
    """The ``[plots]`` table's keys and the types of their values: a ConfigError naming
    ``plots.<key>`` and what is expected (the variables are checked against the models by
    :func:`cosim.experiment.check`)."""
    if not isinstance(plots, dict):
        raise ConfigError(f"expected a [plots] table, got {plots!r:.60}", file, "plots")
    known_keys(plots, PLOT_KEYS, file, "plots")
    for key in ("gates", "spectra"):
        _names(plots.get(key, []), file, f"plots.{key}")
    panels = plots.get("panels", [])
    if not isinstance(panels, list):
        raise ConfigError(f"expected a list of panels, each a list of 'instance.variable', got {panels!r:.60}",
                          file, "plots.panels")
    for j, panel in enumerate(panels):
        _names(panel, file, f"plots.panels[{j}]")
    if "window" in plots:
        w = plots["window"]
        if not _is_number(w) or not math.isfinite(w) or not 0 < w <= MAX_WINDOW_S:
            raise ConfigError(f"expected the gate plot's window in s, a number > 0 and at most "
                              f"{MAX_WINDOW_S:g}, got {w!r:.60}", file, "plots.window")
    if "span" in plots:
        span = plots["span"]
        if not (isinstance(span, list) and len(span) == 2 and all(_is_number(v) and math.isfinite(v)
                                                                  for v in span)
                and 0 <= span[0] < span[1]):
            raise ConfigError(f"expected [t0, t1] in s, 0 <= t0 < t1, got {span!r:.60}", file, "plots.span")


def plot_references(plots, file: str) -> list[tuple[str, object]]:
    """(key, reference as written) of every variable ``[plots]`` draws, in table order; a
    ConfigError for an unknown key or a value of the wrong type (:func:`check_plots`)."""
    check_plots(plots, file)
    refs = [(f"plots.gates[{j}]", r) for j, r in enumerate(plots.get("gates", []))]
    refs += [(f"plots.spectra[{j}]", r) for j, r in enumerate(plots.get("spectra", []))]
    for j, panel in enumerate(plots.get("panels", [])):
        refs += [(f"plots.panels[{j}][{k}]", r) for k, r in enumerate(panel)]
    return refs


def phases(name: str) -> list[str]:
    """'plant.ia' -> the three phases 'plant.ia', 'plant.ib', 'plant.ic' (and x_ref alike):
    what the waveform plot draws beside a current or its reference."""
    if name[-1:] in ("a", "b", "c"):
        return [name[:-1] + x for x in "abc"]
    if len(name) > 4 and name[-5] in "abc" and name.endswith("_ref"):
        return [name[:-5] + x + "_ref" for x in "abc"]
    return [name]


def columns_needed(metrics: dict, plots: dict, file: str = "") -> list[str]:
    """Every recorded column the figures (``[metrics]``) and the plots (``[plots]``) read,
    so that a finished run's record is read back by these columns only."""
    from cosim.analysis import figures

    names = [f"{inst}.{var}" for _, inst, var in figures.references(metrics, file)]
    names += [r for _, r in plot_references(plots or {}, file) if isinstance(r, str)]
    for key in ("current", "reference"):
        if isinstance(metrics.get(key), str):
            names += phases(metrics[key])
    return list(dict.fromkeys(names))


def event_span(at: float, metrics: dict, t_first: float, t_last: float) -> tuple[float, float]:
    """``event.png``'s span around the first event at ``at`` (s): two fundamental periods
    before it and three after (``[metrics] f1``), without a fundamental a twentieth of the
    run (``t_first`` to ``t_last``) either side."""
    f1 = metrics.get("f1") if isinstance(metrics, dict) else None
    if isinstance(f1, (int, float)) and not isinstance(f1, bool) and f1 > 0:
        return at - 2 / f1, at + 3 / f1
    d = (t_last - t_first) / 20
    return at - d, at + d
