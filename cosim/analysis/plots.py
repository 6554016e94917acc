"""PNG plots beside a run's results: the figures a person would rather look at than read.

``currents.png``: the current named by ``[metrics] current`` (and the other phases of the
same instance, if recorded) with the reference, and the ``voltage`` below it, over the last
two fundamental periods (voltages are held over a step: drawn as steps, ending at each
sample);
``spectrum.png``: its single-sided amplitude spectrum in % of the fundamental over the
steady window, every DFT bin a bar and the harmonic bins ``h f1`` coloured: the orders up
to 13 bin by bin above (a sideband or the leakage next to the fundamental is its own bar,
not the fundamental's flank), the whole band up to Nyquist below, harmonics 2..50 shaded;
the title gives both THDs (or why one is refused) and the measured fundamental frequency;
``gates.png``: the gate signals named by ``[plots] gates`` over the last ``[plots] window``
seconds (default 4 samples of 100 us), drawn from every recorded row, edge rows included
(a gate value holds from its row's time on);
``timeseries.png``: one panel per list in ``[plots] panels`` (signals drawn together, as
held samples), over ``[plots] span = [t0, t1]`` (default the whole run): torque and its
reference, currents, switch positions, switching frequency, mode, as in paper 000's
Fig. 5 and 6.

Uses matplotlib's Agg backend (no screen needed). :func:`redraw` draws them again from a
run folder (``cosim plot RUN_DIR``).
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cosim.analysis import figures, metrics as m  # noqa: E402
from cosim.analysis.spec import DEFAULT_WINDOW_S, event_span, phases  # noqa: E402


def save(fig, path: Path, dpi: int = 110) -> Path:
    """Lay out, write and close a figure; returns ``path``."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return Path(path)


def _siblings(name: str, columns: list[str]) -> list[str]:
    """'plant.ia' -> ['plant.ia', 'plant.ib', 'plant.ic'] where recorded."""
    return [c for c in phases(name) if c in columns]


def _unit_label(names, units: dict, what: str = "") -> str:
    """A y label from the units the results carry: ``"current [A]"``, or the names when
    their units differ."""
    us = {units.get(n, "") for n in names}
    if len(us) == 1:
        u = us.pop()
        return f"{what} [{u}]".strip() if u else what
    return ", ".join(f"{n} [{units.get(n) or '-'}]" for n in names)


def _outside_legend(ax, **kw):
    """The legend beside the axes, off the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=7, borderaxespad=0.0, **kw)


def _discrete(values) -> bool:
    v = values[np.isfinite(values)]
    return v.size > 0 and bool(np.all(v == np.round(v)))


def _integer_axis(ax):
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(integer=True))


def _mark_events(ax, events, t0: float, t1: float, label: bool):
    """Dashed lines at the event times inside [t0, t1] (s), named on the first axes (one
    label under the other, so that close events stay readable)."""
    k = 0
    for at, what in events or ():
        if t0 <= at <= t1:
            ax.axvline(at * 1e3, color="tab:red", ls="--", lw=0.9, alpha=0.8)
            if label:
                ax.annotate(what, (at * 1e3, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -10 - 9 * k),
                            textcoords="offset points", fontsize=7, color="tab:red",
                            bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.8})
                k += 1


ENVELOPE_POINTS = 1500   # more samples than this in view: min/max per bin, and the mean


def _trace(ax, t_ms, y, label, step="post", **kw):
    """A signal as held samples; a fast one (more samples than :data:`ENVELOPE_POINTS`
    with many changes) as its min/max envelope per bin with the bin mean on top, so a
    switched voltage over many periods reads as its local average and its range, not as
    a solid block."""
    changes = np.count_nonzero(np.diff(y)) if y.size > 1 else 0
    if y.size <= ENVELOPE_POINTS or changes < ENVELOPE_POINTS // 2:
        ax.step(t_ms, y, where=step, label=label, **kw)
        return
    # bins of at least 8 samples: the mean is then the local average over a few switching periods
    bins = np.array_split(np.arange(y.size), max(50, min(ENVELOPE_POINTS // 2, y.size // 8)))
    tb = np.array([t_ms[b].mean() for b in bins])
    lo = np.array([y[b].min() for b in bins])
    hi = np.array([y[b].max() for b in bins])
    span = float(np.nanmax(y) - np.nanmin(y))
    if not span or np.median(hi - lo) < 0.05 * span:   # smooth at this scale: the line itself
        ax.step(t_ms, y, where=step, label=label, **kw)
        return
    mean = np.array([y[b].mean() for b in bins])
    line = ax.plot(tb, mean, lw=kw.get("lw", 0.9), label=f"{label} (mean per {np.diff(tb).mean():.2g} ms)")[0]
    ax.fill_between(tb, lo, hi, color=line.get_color(), alpha=0.18, lw=0, label=f"{label} (min..max)")


def draw(out: Path, spec: dict, columns: list[str], data: np.ndarray, title: str = "",
         plots: dict | None = None, all_rows: np.ndarray | None = None, whole=None,
         skipped: list[str] | None = None, units: dict | None = None, events=None,
         around=None) -> list[Path]:
    """Draw the plots of one run; ``data`` on the uniform record grid, ``all_rows`` with
    the edge rows too (default: ``data``); these may be the record's last rows only when
    ``whole = (columns, data)`` holds every row of the panels' signals. Returns the files
    written.

    With a list ``skipped``, a plot the config asks for that cannot be drawn (a run
    shorter than the figures' window, its signals not recorded) is left out and the reason
    appended (``"currents.png: need 5 whole periods ..."``), the others still drawn;
    without it, a :class:`~cosim.analysis.metrics.MetricError` of one plot ends them all."""
    out = Path(out)
    paths = []
    plots = plots or {}
    units = units or {}
    rows = data if all_rows is None else all_rows

    def attempt(names, fn, *args):
        try:
            drawn = fn(*args)
        except m.MetricError as e:
            if skipped is None:
                raise
            skipped.append(f"{names}: {e}")
            return
        if isinstance(drawn, str):   # why nothing was drawn
            if skipped is not None:
                skipped.append(f"{names}: {drawn}")
            return
        paths.extend(drawn)

    if plots.get("gates"):
        attempt("gates.png", _gates, out, plots, columns, rows, title, events)
    if plots.get("panels"):
        pc, pd = whole if whole is not None else (columns, rows)
        attempt("timeseries.png", _panels, out, plots, pc, pd, title, units, events)
    if plots.get("spectra") and spec:
        attempt("spectra.png", _spectra, out, spec, plots["spectra"], columns, data, title, units)
    if spec and "current" in spec:
        attempt("currents.png, spectrum.png", _waveforms, out, spec, columns, data, title, units, events)
    if spec and "current" in spec and spec.get("rate_fundamentals"):
        attempt("rates.png", _rates, out, spec, columns, data, title, units)
    if events and around is not None:
        attempt("event.png", _around_event, out, spec, plots, around, title, units, events)
    return paths


def not_drawn(skipped: list[str]) -> str:
    """The reasons of :func:`draw`'s ``skipped`` on one line, plots with the same reason
    together: ``"currents.png, spectrum.png, spectra.png: need 5 whole periods ..."``."""
    by_reason: dict[str, list[str]] = {}
    for entry in skipped:
        names, reason = entry.split(": ", 1)
        by_reason.setdefault(reason, []).append(names)
    return "; ".join(f"{', '.join(names)}: {reason}" for reason, names in by_reason.items())


def _rows(data, least):
    """Why a plot cannot be drawn from ``data`` with fewer than ``least`` rows (else None)."""
    if data.shape[0] < least:
        return f"the record holds {data.shape[0]} row(s); the plot needs {least}"
    return None


def _unrecorded(names):
    return f"none of {', '.join(map(str, names))} is in the record"


def _gates(out, plots, columns, data, title, events=None):
    col = {c: i for i, c in enumerate(columns)}
    names = [g for g in plots["gates"] if g in col]
    if not names:
        return _unrecorded(plots["gates"])
    if why := _rows(data, 2):
        return why
    t = data[:, 0]
    window = float(plots.get("window", DEFAULT_WINDOW_S))
    shown = t >= t[-1] - window
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 1.1 * len(names) + 1.2), sharex=True, squeeze=False)
    for k, (ax, name) in enumerate(zip(axes[:, 0], names)):
        y = data[shown, col[name]]
        ax.step(t[shown] * 1e3, y, where="post", lw=1.0)
        lo, hi = (min(0, np.nanmin(y)), max(1, np.nanmax(y))) if y.size else (0, 1)
        ax.set_ylim(lo - 0.2, hi + 0.2)
        ax.set_yticks(range(int(lo), int(hi) + 1))
        ax.set_ylabel(name, rotation=0, ha="right", va="center", fontsize=8)
        ax.grid(alpha=0.3)
        _mark_events(ax, events, t[shown][0] if y.size else 0, t[-1], k == 0)
    n_edges = sum(int(np.count_nonzero(np.diff(data[shown, col[g]]))) for g in names)
    what = f"gate signals over the last {window * 1e3:.3g} ms ({n_edges} transitions)"
    axes[0, 0].set_title(f"{title}: {what}" if title else what)
    axes[-1, 0].set_xlabel("time (ms)")
    return [save(fig, out / "gates.png")]


def _draw_groups(axes, groups, t, data, col, shown, units, events, t0, t1, style):
    """One axes per group of signals over the rows ``shown``: traces (``style(name)``: the
    line's keywords), the unit label, integer ticks for discrete signals, the legend beside
    the data, the events marked (named on the first axes)."""
    for k, (ax, group) in enumerate(zip(axes, groups)):
        for name in group:
            _trace(ax, t[shown] * 1e3, data[shown, col[name]], name, **style(name))
        ax.set_ylabel(_unit_label(group, units), fontsize=8)
        if all(_discrete(data[shown, col[n]]) for n in group):
            _integer_axis(ax)
        ax.grid(alpha=0.3)
        _outside_legend(ax)
        _mark_events(ax, events, t0, t1, k == 0)


def _panels(out, plots, columns, data, title, units=None, events=None):
    col = {c: i for i, c in enumerate(columns)}
    panels = [[n for n in panel if n in col] for panel in plots["panels"]]
    panels = [p for p in panels if p]
    if not panels:
        return _unrecorded([n for panel in plots["panels"] for n in panel])
    if why := _rows(data, 2):
        return why
    t = data[:, 0]
    t0, t1 = plots.get("span", [t[0], t[-1]])
    shown = (t >= t0) & (t <= t1)
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 1.9 * len(panels) + 0.8), sharex=True,
                             squeeze=False)
    _draw_groups(axes[:, 0], panels, t, data, col, shown, units or {}, events, t0, t1,
                 lambda name: {"lw": 0.8})
    what = f"{t0 * 1e3:.4g} to {t1 * 1e3:.4g} ms"
    axes[0, 0].set_title(f"{title}: {what}" if title else what)
    axes[-1, 0].set_xlabel("time (ms)")
    return [save(fig, out / "timeseries.png")]


def _spectra(out, spec, names, columns, data, title, units=None):
    """One amplitude spectrum per signal (in % of its fundamental), over the steady window."""
    col = {c: i for i, c in enumerate(columns)}
    if not [n for n in names if n in col]:
        return _unrecorded(names)
    names = [n for n in names if n in col]
    if why := _rows(data, 4):
        return why
    t = data[:, 0]
    dt = m.sample_interval(t)
    w = m.steady_window(t, spec["f1"], spec["periods"])
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 2.4 * len(names) + 0.8), sharex=True, squeeze=False)
    units = units or {}
    for ax, name in zip(axes[:, 0], names):
        x = data[w, col[name]]
        f, a = m.spectrum(x, dt)
        a1 = abs(m.fundamental(x, dt, spec["f1"])) or 1.0
        k1 = max(int(round(spec["f1"] * x.size * dt)), 1)
        upto = min(50 * k1 + k1 // 2, f.size - 1)       # orders up to 50, every bin a bar
        sel = np.arange(1, upto + 1)
        harm = sel % k1 == 0
        y = np.maximum(100 * a[sel] / a1, 1e-3)
        ax.bar(f[sel][~harm] / spec["f1"], y[~harm] - 1e-3, bottom=1e-3, width=0.6 / k1, color="0.6",
               label="other bins")
        ax.bar(f[sel][harm] / spec["f1"], y[harm] - 1e-3, bottom=1e-3, width=0.6 / k1, color="tab:blue",
               label="harmonics h f1")
        ax.set_ylabel(f"{name}\n% of {a1:.3g} {units.get(name, '')}".rstrip(), fontsize=8)
        ax.set_yscale("log")
        ax.set_ylim(1e-2, 200)
        ax.set_xlim(0, f[upto] / spec["f1"] + 0.5)
        ax.grid(alpha=0.3, which="both")
    _outside_legend(axes[0, 0])
    what = f"amplitude spectra up to order 50, % of each fundamental ({spec['periods']} periods)"
    axes[0, 0].set_title(f"{title}: {what}" if title else what, fontsize=10)
    axes[-1, 0].set_xlabel(f"harmonic order (p.u. of {spec['f1']:g} Hz)")
    return [save(fig, out / "spectra.png")]


def _waveforms(out, spec, columns, data, title, units=None, events=None):
    col = {c: i for i, c in enumerate(columns)}
    if spec["current"] not in col:
        return f"{spec['current']} is not in the record"
    if why := _rows(data, 4):
        return why
    t = data[:, 0]
    dt = m.sample_interval(t)
    w = m.steady_window(t, spec["f1"], spec["periods"])
    paths = []

    # the last two periods: the ripple stays readable (the figures use the whole window)
    shown = slice(max(w.start, len(t) - 1 - int(round(2 / (spec["f1"] * dt)))), None)
    rows = 2 if spec.get("voltage") in col else 1
    fig, axes = plt.subplots(rows, 1, figsize=(9, 3.2 * rows + 0.8), sharex=True, squeeze=False)
    ax = axes[0, 0]
    units = units or {}
    currents = _siblings(spec["current"], columns)
    for name in currents:
        ax.plot(t[shown] * 1e3, data[shown, col[name]], lw=0.9, label=name)
    refs = _siblings(spec.get("reference", ""), columns) if spec.get("reference") else []
    for name in refs:
        ax.plot(t[shown] * 1e3, data[shown, col[name]], "k--", lw=0.7, label=name)
    ax.set_ylabel(_unit_label(currents, units, "current"))
    what = ("currents and their references" if refs else "currents") + " over the last two periods"
    ax.set_title(f"{title}: {what}" if title else what)
    ax.grid(alpha=0.3)
    _outside_legend(ax)
    _mark_events(ax, events, t[shown][0], t[-1], True)
    if rows == 2:
        axv = axes[1, 0]
        _trace(axv, t[shown] * 1e3, data[shown, col[spec["voltage"]]], spec["voltage"], step="pre", lw=0.7)
        axv.set_ylabel(_unit_label([spec["voltage"]], units, "voltage"))
        axv.grid(alpha=0.3)
        _outside_legend(axv)
        _mark_events(axv, events, t[shown][0], t[-1], False)
    axes[-1, 0].set_xlabel("time (ms)")
    paths.append(save(fig, out / "currents.png"))

    x = data[w, col[spec["current"]]]
    paths.append(_spectrum(out, spec, spec["current"], x, dt, units.get(spec["current"], "")))
    return paths


def _rates(out, spec, columns, data, title, units=None):
    """``rates.png``: the mean rate per record step of each ``[metrics.rate_fundamentals]``
    signal (a cumulative one: the dead time's lost volt-seconds give the voltage error),
    beside the figures' current, over the last two periods (about, as currents.png: the
    record step need not divide them), with the rate's fundamental dashed: the figure's,
    :func:`cosim.analysis.metrics.fundamental` over the figures' window. Drawn only when a
    signal changes there: nothing (an empty list) otherwise."""
    col = {c: i for i, c in enumerate(columns)}
    names = [n for n in spec["rate_fundamentals"].values() if n in col]
    if spec["current"] not in col or not names or data.shape[0] < 4:
        return []
    t = data[:, 0]
    dt = m.sample_interval(t)
    f1 = spec["f1"]
    try:   # the figures' window (so the fundamental is the figure's); too short: currents.png says so
        w = m.steady_window(t, f1, spec["periods"])
    except m.MetricError:
        return []
    if w.start < 1:
        return []
    rates = {n: np.diff(data[w.start - 1:w.stop, col[n]]) / dt for n in names}
    names = [n for n in names if np.any(rates[n] != 0.0)]
    if not names:
        return []
    units = units or {}
    periods = min(2, spec["periods"])
    shown = slice(max(0, (w.stop - w.start) - int(round(periods / (f1 * dt)))), None)   # of the window
    tw = t[w]
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 2.8 * len(names) + 0.8), sharex=True, squeeze=False)
    for ax, n in zip(axes[:, 0], names):
        r = rates[n]
        x1 = m.fundamental(r, dt, f1)
        ts = tw[shown]
        ax.step(ts * 1e3, r[shown], where="pre", lw=0.6, color="C3", alpha=0.5,
                label=f"d/dt {n} (mean per record step)")
        ax.plot(ts * 1e3, abs(x1) * np.cos(2 * np.pi * f1 * (ts - tw[0]) + np.angle(x1)), "--", color="k",
                lw=1.6, zorder=3, label=f"its fundamental ({abs(x1):.3g} peak)")
        u = units.get(n, "")
        ax.set_ylabel(f"d/dt {n}" + (f" [{u[:-2]}]" if u.endswith(".s") else ""), fontsize=8)
        ax.grid(alpha=0.3)
        axi = ax.twinx()
        axi.plot(ts * 1e3, data[w, col[spec["current"]]][shown], lw=0.8, color="C0", label=spec["current"])
        axi.axhline(0.0, color="C0", lw=0.5, alpha=0.5)
        axi.set_ylabel(_unit_label([spec["current"]], units, spec["current"]), fontsize=8, color="C0")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = axi.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, loc="upper left", bbox_to_anchor=(1.08, 1.0), fontsize=7, borderaxespad=0.0)
    what = (f"rates of {', '.join(names)} and {spec['current']}, last "
            + ("period" if periods == 1 else f"{periods} periods") + f" (fundamental over {spec['periods']})")
    axes[0, 0].set_title(f"{title}: {what}" if title else what, fontsize=9)
    axes[-1, 0].set_xlabel("time (ms)")
    return [save(fig, out / "rates.png")]


def _around_event(out, spec, plots, around, title, units, events):
    """``event.png``: the signals of currents.png (else the panels') around the first event,
    over ``around = (columns, rows, span)`` (:func:`cosim.analysis.spec.event_span`)."""
    columns, data, (t0, t1) = around
    col = {c: i for i, c in enumerate(columns)}
    if spec and spec.get("current") in col:
        groups = [[n for n in _siblings(spec["current"], columns)]
                  + ([n for n in _siblings(spec["reference"], columns)] if spec.get("reference") else [])]
        if spec.get("voltage") in col:
            groups.append([spec["voltage"]])
    else:
        groups = [[n for n in panel if n in col] for panel in plots.get("panels", [])]
    groups = [g for g in groups if g]
    if not groups:
        return "no signal of currents.png or of the panels is in the record"
    if why := _rows(data, 2):
        return why
    t = data[:, 0]
    at, what = events[0]
    shown = (t >= t0) & (t <= t1)
    if np.count_nonzero(shown) < 2:
        return f"the record holds fewer than two rows around the event at {at:g} s"
    fig, axes = plt.subplots(len(groups), 1, figsize=(9, 2.8 * len(groups) + 0.8), sharex=True, squeeze=False)
    refs = set(_siblings(spec["reference"], columns)) if spec and spec.get("reference") else set()
    _draw_groups(axes[:, 0], groups, t, data, col, shown, units, events, t0, t1,
                 lambda name: {"lw": 0.7, "color": "k", "ls": "--"} if name in refs else {"lw": 0.9})
    head = f"around the first event, at {at * 1e3:.4g} ms ({what})"
    axes[0, 0].set_title(f"{title}: {head}" if title else head)
    axes[-1, 0].set_xlabel("time (ms)")
    return [save(fig, out / "event.png")]


def _figure_text(fn, label, *args) -> str:
    try:
        return f"{label} {fn(*args):.2f} %"
    except m.DriftError:
        return f"{label} refused (the fundamental drifts)"
    except m.MetricError:
        return f"{label} refused"


def _spectrum(out, spec, name, x, dt, unit_of_x: str = ""):
    """``spectrum.png``: every DFT bin of the window as a bar, harmonic bins (``h f1``)
    coloured: the low orders bin by bin (a sideband next to the fundamental shows as its
    own bar), then the whole band up to Nyquist."""
    f1 = spec["f1"]
    f, a = m.spectrum(x, dt)
    a1 = abs(m.fundamental(x, dt, f1))
    k1 = int(round(f1 * x.size * dt))
    harm = np.zeros(f.size, bool)
    harm[k1::k1] = True
    zoom = min(13 * k1 + k1 // 2, f.size - 1)      # harmonics up to 13, bin by bin
    floor = 1e-3
    fig, axes = plt.subplots(2, 1, figsize=(9, 7.2))
    if a1 > 0:
        y = np.maximum(100 * a / a1, floor)
        unit = f"% of the fundamental, {a1:.4g} {unit_of_x}".rstrip()
        fm = m.fundamental_frequency(x, dt, f1)
        title = (f"spectrum of {name}: {_figure_text(m.thd, 'THD(2..50)', x, dt, f1)}, "
                 f"{_figure_text(m.thd_full, 'full band', x, dt, f1)}\n"
                 f"window {x.size * dt * 1e3:.4g} ms = {k1} periods of {f1:g} Hz "
                 f"(bins {1 / (x.size * dt):.4g} Hz); fundamental {a1:.4g} {unit_of_x} at {fm:.6g} Hz "
                 f"({(fm - f1) * x.size * dt:+.2g} bins)")
        top = 200.0
    else:  # no fundamental (a controller that never switched): absolute amplitudes, no THD
        y = np.maximum(a, 1e-9)
        floor = 1e-9
        unit = unit_of_x or "-"
        title = f"spectrum of {name}: no fundamental, THD undefined"
        top = max(2 * float(y.max()), 1e-8)
    for ax, upto, lw in ((axes[0], zoom, None), (axes[1], f.size - 1, 0.6)):
        sel = np.arange(1, upto + 1)
        other = sel[~harm[sel]]
        hs = sel[harm[sel]]
        if lw is None:  # a few bins: true bars, 60 % of a bin wide
            width = 0.6 * (f[1] - f[0])
            ax.bar(f[other], y[other] - floor, width=width, bottom=floor, color="0.55",
                   label="other bins (interharmonics, sidebands, leakage)")
            ax.bar(f[hs], y[hs] - floor, width=width, bottom=floor, color="tab:blue",
                   label="harmonic bins h f1")
            ax.set_xlim(0, f[upto] + f[1])
        else:           # thousands of bins: one line each, the harmonics' tops marked
            ax.vlines(f[sel], floor, y[sel], colors="0.55", lw=lw, label="every bin")
            hs = hs[y[hs] > floor]  # not the ones below the axis
            ax.plot(f[hs], y[hs], ".", color="tab:blue", ms=3.5, label="harmonic bins h f1")
            ax.axvspan(2 * f1, 50 * f1, color="tab:orange", alpha=0.12,
                       label="harmonics 2..50 (thd_h50)")
            ax.set_xlim(0, f[-1] * 1.01)
        ax.set_yscale("log")
        ax.set_ylim(floor, top)
        ax.set_ylabel(f"amplitude ({unit})")
        ax.set_xlabel("frequency (Hz)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    axes[0].set_title(title, fontsize=10)
    return save(fig, out / "spectrum.png")


def redraw(run_dir: Path, skipped: list[str] | None = None) -> list[Path]:
    """Draw a finished run's plots again from its ``run.json`` and ``results.csv``, as
    ``cosim run`` drew them: on the record grid, a plot that cannot be drawn left out with
    its reason appended to ``skipped``. A ConfigError naming the file (and key) when the
    folder's files are not what ``cosim run`` writes, when its config asks for no plot, and
    when no plot it asks for can be drawn (the reasons, as ``cosim run`` prints them); then
    nothing is written."""
    import json

    from cosim.analysis.spec import check_plots
    from cosim.engine.errors import ConfigError
    from cosim.engine.recorder import grid_rows

    run_dir = Path(run_dir)
    path = run_dir / "run.json"
    try:
        info = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as e:  # JSONDecodeError is a ValueError
        raise ConfigError(f"not JSON ({str(e).splitlines()[0]}): expected the run.json cosim run writes",
                          str(path)) from None
    if not isinstance(info, dict):
        raise ConfigError(f"expected a JSON object (the run.json cosim run writes), got {type(info).__name__}",
                          str(path))
    cfg = info.get("config")
    if not isinstance(cfg, dict):
        raise ConfigError("expected the run's config (the run.json cosim run writes), got "
                          f"{cfg!r:.60}", str(path), "config")
    spec, plots = cfg.get("metrics", {}), cfg.get("plots", {})
    try:  # a hand-edited run.json: the same checks as the config had before its run
        if not isinstance(spec, dict):
            raise ConfigError(f"expected a [metrics] table, got {spec!r:.60}", str(path), "metrics")
        figures.references(spec, str(path))
        check_plots(plots, str(path))
    except ConfigError as e:
        raise ConfigError(e.message, str(path), f"config.{e.key}") from None
    if not (plots.get("gates") or plots.get("panels") or (spec and (plots.get("spectra") or "current" in spec))):
        raise ConfigError("no plot to draw: the run's config has no [plots] gates, panels or spectra "
                          "and no [metrics] current", str(path), "config")
    step = info.get("record_step_s")
    if not (isinstance(step, (int, float)) and not isinstance(step, bool) and step > 0):
        raise ConfigError(f"expected the record step in s, a number > 0, got {step!r:.60}", str(path),
                          "record_step_s")
    columns, data = _read_results(run_dir / "results.csv")
    grid = grid_rows(data, step)  # what cosim run drew from: no edge rows, no off-grid last row
    title = info.get("scenario") or Path(str(info.get("config_file", "run"))).stem
    reasons: list[str] = []
    def shown(v):
        return f"{v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)

    events = [(float(e["at_s"]), f"{e.get('set')} = {shown(e.get('value'))}") for e in info.get("events") or []
              if isinstance(e, dict) and isinstance(e.get("at_s"), (int, float))]
    around = None
    if events and len(grid):
        t = grid[:, 0]
        span = event_span(min(a for a, _ in events), spec, float(t[0]), float(t[-1]))
        around = (columns, grid[(t >= span[0]) & (t <= span[1])], span)
    units = info.get("units") if isinstance(info.get("units"), dict) else {}
    paths = draw(run_dir, spec, columns, grid, title=title, plots=plots, all_rows=data, skipped=reasons,
                 units=units, events=sorted(events), around=around)
    if not paths:
        raise ConfigError(f"not drawn: {not_drawn(reasons)}", str(run_dir), "plots")
    if skipped is not None:
        skipped += reasons
    return paths


def _read_results(path: Path):
    """A run's results.csv as (columns, rows): a ConfigError naming the file (and the line)
    when it is not one cosim run writes: no ``time`` column first, no rows, a value that is
    not a number."""
    import csv

    from cosim.engine.errors import ConfigError
    from cosim.engine.recorder import read_csv

    where = str(path)
    if path.stat().st_size == 0:
        raise ConfigError("empty (no header, no rows): nothing to plot", where)
    try:
        columns, data = read_csv(path)
    except UnicodeDecodeError as e:
        raise ConfigError(f"not UTF-8 text ({e.reason} at byte {e.start})", where) from None
    except (ValueError, IndexError) as e:
        why = str(e).splitlines()[0] if str(e) else type(e).__name__
        with open(path, newline="", encoding="utf-8") as f:  # which line, in words
            reader = csv.reader(f)
            header = next(reader, [])
            for row in reader:
                bad = next((v for v in row if not _is_float(v)), None)
                if bad is not None:
                    why = f"line {reader.line_num}: {bad!r:.40} is not a number"
                    break
                if len(row) != len(header):
                    why = f"line {reader.line_num}: {len(row)} values under a header of {len(header)} names"
                    break
        raise ConfigError(f"{why}; expected rows of numbers, as many as the header's names", where) from None
    if not columns or columns[0] != "time":
        raise ConfigError(f"expected the header cosim run writes (time first), got {columns[:3]!r:.60}", where)
    if data.shape[0] == 0:
        raise ConfigError("no rows (the run recorded nothing): nothing to plot", where)
    return columns, data


def _is_float(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return False
    return True


# -- a sweep -------------------------------------------------------------------------------
_NOT_FIGURES = {"point", "status", "error"} | figures.RUN_FACTS


def _number(v):
    """A swept value as a number: a float, or a unit-suffixed value in SI (``"300us"``)."""
    from cosim.engine.units import SUFFIXES, convert, split

    if isinstance(v, bool):
        return float(v)
    try:
        return float(v)
    except (TypeError, ValueError):
        pass
    q = split(str(v)) if v is not None else None
    if q:
        for unit, table in SUFFIXES.items():
            if q[1] in table:
                return convert(*q, unit)
    return None


def draw_sweep(out: Path, rows: list[dict], axes: list[str], units: dict | None = None) -> Path | str:
    """``sweep.png``: every figure of the sweep against every swept axis, one line per
    combination of the other axes' values (points that failed left out); ``units`` the
    swept variables' units where known. Returns the path, or why nothing was drawn."""
    units = units or {}
    ok = [r for r in rows if r.get("status") == "ok"]
    figures = []
    for k in dict.fromkeys(k for r in ok for k in r):
        if k in _NOT_FIGURES or k in axes or k.startswith("t_step"):
            continue
        if any(isinstance(r.get(k), (int, float)) and not isinstance(r.get(k), bool) for r in ok):
            figures.append(k)
    numeric = [a for a in axes if all(_number(r.get(a)) is not None for r in ok)]
    if not ok or not figures or not numeric:
        return ("no point ran" if not ok else "no figure to draw" if not figures
                else "no swept axis is a number")
    from matplotlib.ticker import EngFormatter

    # one swept variable: the figures in three columns; several: a row per figure, a column per variable
    ncol = 3 if len(numeric) == 1 else len(numeric)
    nrow = -(-len(figures) // 3) if len(numeric) == 1 else len(figures)
    fig, grid = plt.subplots(nrow, ncol, figsize=(3.6 * ncol + (2.2 if len(axes) > 1 else 0), 2.4 * nrow + 0.8),
                             squeeze=False)
    for ax in grid.flat[len(figures) * len(numeric):]:
        ax.set_visible(False)
    for j, axis in enumerate(numeric):
        others = [a for a in axes if a != axis]
        groups: dict[tuple, list[dict]] = {}
        for r in ok:
            groups.setdefault(tuple(str(r.get(a)) for a in others), []).append(r)
        xs = sorted({_number(r[axis]) for r in ok})
        for i, name in enumerate(figures):
            ax = grid.flat[i] if len(numeric) == 1 else grid[i, j]
            ax.xaxis.set_major_formatter(EngFormatter(unit=units.get(axis, "")))
            if len(xs) <= 8:
                ax.set_xticks(xs)
            for key, members in groups.items():
                pts = sorted((_number(r[axis]), r.get(name)) for r in members
                             if isinstance(r.get(name), (int, float)) and not isinstance(r.get(name), bool))
                if pts:
                    label = ", ".join(f"{a}={v}" for a, v in zip(others, key)) or None
                    ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", ms=3.5, lw=1.0, label=label)
            ax.set_title(name, fontsize=9)
            ax.grid(alpha=0.3)
            ax.set_xlabel(axis if axis in units else f"{axis} (SI units)", fontsize=8)
            if i == 0 and others:
                ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=7)
    fig.suptitle(f"sweep: {len(ok)} of {len(rows)} points ran; each figure against "
                 + ("the swept variable" if len(numeric) == 1 else "each swept variable, a line per other value"))
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(Path(out) / "sweep.png", dpi=100)
    plt.close(fig)
    return Path(out) / "sweep.png"


def redraw_sweep(sweep_dir: Path) -> Path | str:
    """Draw ``sweep.png`` again from a sweep folder's ``sweep.csv`` (the axes are its
    columns between ``point`` and ``status``)."""
    import csv

    with open(Path(sweep_dir) / "sweep.csv", newline="") as f:
        table = list(csv.reader(f))
    head, body = table[0], table[1:]
    axes = head[1:head.index("status")]

    def value(text):
        if text == "":
            return None
        try:
            return float(text)
        except ValueError:
            return text

    rows = [{c: (v if c in ("point", "status", "error") or c in axes else value(v)) for c, v in zip(head, r)}
            for r in body]
    return draw_sweep(sweep_dir, rows, axes)
