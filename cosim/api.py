"""The Python API: what the ``cosim`` command does, from a script or a notebook.

::

    import cosim

    r = cosim.simulate("vsi-rl-fcs", Ts="300us", stop_time=0.15)   # a scenario, a .toml or an .ssp
    r.metrics["thd_h50_pct"]          # the figures (run.json's "metrics")
    r.units["plant.ia"]               # "A": every column's unit, from the FMUs
    r.data["plant.ia"]                # results.csv as a pandas DataFrame (index: time in s)
    r.run_dir                         # the run folder (a temporary one kept by r if no out=)
    r.plot()                          # the scenario's plots, drawn into run_dir: their paths

    table = cosim.sweep("vsi-rl-fcs", grid={"Ts": ["100us", "300us"]}, stop_time=0.12)
    cosim.show("pmsm-steady")         # the text of `cosim show`
    cosim.compare("vsi-rl-fcs", plant="their.fmu", map_file="map.toml", out="cmp")
    cosim.reproduce("002")            # a paper's table, ours beside the paper's, as a DataFrame
    cosim.build(out="dist", fmi=(2, 3)); cosim.export_ssp(...); cosim.export_osp(...)
    cosim.validate("dist/vsi_rl.fmu"); cosim.plot("runs/vsi-rl-fcs")

``cosim run`` is :func:`load` then :func:`run`; every command of the CLI has its function here.

Scenario variables are keyword arguments (``Ts=300e-6`` or, where the scenario declares the
unit, ``Ts="300us"``); start values of FMU variables go in ``start={"plant.L": 5e-3}``. Both
become the ``--set NAME=VALUE`` of the command line, so the same checks and messages apply:
a bad value is a :class:`~cosim.engine.errors.ConfigError` naming the file and the key. A
run that fails raises after its run.json says why (:func:`cosim.experiment.run`).
"""
from __future__ import annotations

import json
import tempfile
from functools import cached_property
from pathlib import Path

from cosim.engine.errors import ConfigError


def _value(v, key: str = "") -> str:
    """A keyword argument as a ``--set`` value (numpy numbers as Python ones)."""
    import numbers

    where = f"{key}: " if key else ""
    import numpy as np

    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, numbers.Integral):
        v = int(v)
        if abs(v) >= 2**63:
            raise ConfigError(f"{where}expected an integer within 64 bits, got one of {v.bit_length()} bits")
        return str(v)
    if isinstance(v, numbers.Real):
        return repr(float(v))
    if isinstance(v, str):
        return v
    raise ConfigError(f"{where}expected a number, a string or a bool, got {v!r:.60}")


def _sets(variables: dict, start: dict | None, sets) -> list[str]:
    if isinstance(sets, str) or not all(isinstance(x, str) for x in (sets or ())):
        raise ConfigError(f"sets: expected a list of 'NAME=VALUE' strings, got {sets!r:.60}")
    if start is not None and not isinstance(start, dict):
        raise ConfigError(f"start: expected a dict of 'instance.variable': value, got {start!r:.60}")
    out = list(sets or ())
    out += [f"{k}={_value(v, k)}" for k, v in variables.items()]
    out += [f"{k}={_value(v, k)}" for k, v in (start or {}).items()]
    return out


def _config(config) -> str:
    if not isinstance(config, (str, Path)) or not str(config):
        raise ConfigError(f"expected a scenario name, a CONFIG.toml or a SYSTEM.ssp, got {config!r:.60}")
    return str(config)


def _fmi(fmi) -> int:
    if fmi not in (2, 3) or isinstance(fmi, bool):
        raise ConfigError(f"fmi: expected 2 or 3, got {fmi!r:.20}")
    return int(fmi)


class Result:
    """One run: its folder and what it wrote (run.json, results.csv, plots)."""

    def __init__(self, run_dir: Path, keep=None):
        self.run_dir = Path(run_dir)
        self._keep = keep           # the temporary folder, removed with this object

    @cached_property
    def info(self) -> dict:
        """run.json."""
        return json.loads((self.run_dir / "run.json").read_text())

    @property
    def status(self) -> str:
        return self.info["status"]

    @property
    def metrics(self) -> dict:
        """The figures: name -> value (None where not computed; ``metric_errors`` says why)."""
        return self.info.get("metrics", {})

    @property
    def units(self) -> dict:
        """Column -> unit ("" where the FMU declares none)."""
        return self.info.get("units", {})

    @cached_property
    def data(self):
        """results.csv as a pandas DataFrame, indexed by ``time`` (s)."""
        import pandas as pd

        return pd.read_csv(self.run_dir / "results.csv", index_col="time")

    def plot(self) -> list[Path]:
        """Draw the scenario's plots into :attr:`run_dir` (as ``cosim plot``); their paths.
        A plot the run cannot fill is left out, as ``cosim run`` does."""
        return plot(self.run_dir)

    def __repr__(self) -> str:
        return f"Result({self.info.get('scenario') or self.info.get('config_file')!r}, {self.status}, {self.run_dir})"


def load(config: str = "vsi-rl-fcs", start: dict | None = None, sets=(), **variables):
    """The checked :class:`~cosim.engine.config.Config` of a scenario, ``.toml`` or ``.ssp``."""
    from cosim import experiment

    return experiment.load(_config(config), _sets(variables, start, sets))


def simulate(config: str = "vsi-rl-fcs", out=None, *, start: dict | None = None, sets=(), fmi: int = 2,
             plots: bool = True, timeout: float | None = None, overwrite: bool = False,
             strict: bool = False, **variables) -> Result:
    """Run ``config`` (a scenario name, a ``.toml`` or an ``.ssp``) into ``out`` (default: a
    temporary folder that the returned :class:`Result` keeps) and return the result.

    ``variables`` are scenario variables (``Ts=300e-6``, ``Ts="300us"``), ``start`` the start
    values of FMU variables (``{"plant.L": 5e-3}``), ``sets`` raw ``NAME=VALUE`` strings as
    on the command line; ``fmi=3`` runs the built-in FMUs as FMI 3.0 builds.
    """
    from cosim import experiment

    _fmi(fmi)
    cfg = experiment.load(_config(config), _sets(variables, start, sets))
    return run(cfg, out, fmi=fmi, plots=plots, timeout=timeout, overwrite=overwrite, strict=strict)


def run(cfg, out=None, *, fmi: int = 2, plots: bool = True, timeout: float | None = None,
        overwrite: bool = False, strict: bool = False, progress=None, on_build=None) -> Result:
    """Run a loaded config (:func:`load`) into ``out`` (default: a temporary folder the
    result keeps); ``progress(t, stop)`` and ``on_build(name, path)`` are called as the run
    goes (``on_build(name, None)`` when a built-in FMU starts building; ``cosim run`` prints
    them). The config's extracted files are released after."""
    import math

    from cosim import experiment

    _fmi(fmi)
    if timeout is not None and (isinstance(timeout, bool) or not isinstance(timeout, (int, float))
                                or not math.isfinite(timeout) or timeout <= 0):
        raise ConfigError(f"timeout: expected wall seconds > 0, got {timeout!r:.40}")
    keep = None
    if out is None:
        keep = tempfile.TemporaryDirectory(prefix="cosim-run-")
        out = Path(keep.name) / (cfg.scenario or Path(cfg.file).stem)
    try:
        experiment.run(cfg, Path(out), plots=plots, timeout=timeout, overwrite=overwrite, strict=strict,
                       fmi=fmi, progress=progress, on_build=on_build)
    finally:
        experiment.release(cfg)
    return Result(Path(out), keep)


def sweep(config: str, grid: dict | None = None, zip: dict | None = None, out=None, *, start: dict | None = None,
          sets=(), workers: int | None = None, scheduler: str | None = None, plots: bool = False, **variables):
    """A grid of runs on Dask (as ``cosim sweep``): ``grid`` maps a variable (or
    ``instance.variable``) to its values (a Cartesian product), ``zip`` axes vary together.
    Returns the table (``sweep.csv``) as a pandas DataFrame, one row per point.

    From a script, call it under ``if __name__ == "__main__":``: Dask's local workers are new
    processes that import the script (``examples/sweep_ts.py``)."""
    import pandas as pd

    from cosim import sweeps as sw

    def axes(table, what):
        if table is not None and not isinstance(table, dict):
            raise ConfigError(f"{what}: expected a dict of name: [values], got {table!r:.60}")
        out = []
        for k, vs in (table or {}).items():
            if isinstance(vs, (str, bytes)) or not hasattr(vs, "__iter__"):
                raise ConfigError(f"{what}[{k!r}]: expected a list of values, got {vs!r:.60}")
            texts = [_value(v, k) for v in vs]
            if not texts or any("," in t for t in texts):
                raise ConfigError(f"{what}[{k!r}]: expected a non-empty list of values without commas, got {vs!r:.60}")
            out.append(f"{k}={','.join(texts)}")
        return out

    if not grid and not zip:
        raise ConfigError("expected at least one grid or zip axis", key="grid")
    points = sw.grid_points(_config(config), axes(grid, "grid"), axes(zip, "zip"), _sets(variables, start, sets))
    keep = None
    if out is None:
        keep = tempfile.TemporaryDirectory(prefix="cosim-sweep-")
        out = keep.name
    try:
        rows = sw.run_points(points, Path(out), workers=workers, scheduler=scheduler, plots=plots)
        table = pd.DataFrame(rows)
    finally:
        if keep is not None:
            keep.cleanup()
    return table


def compare(scenario: str, plant: str, map_file: str, out=None, *, start: dict | None = None, sets=(),
            plots: bool = True, junit=None, criteria=None, **variables) -> dict:
    """``cosim compare``: the scenario with our plant and with ``plant`` in its place
    (through ``map_file``); returns the comparison written to ``out`` (default
    ``runs/compare-SCENARIO``): ``verdict`` (``"pass"`` or ``"fail"``) and ``why``, one
    verdict per criterion under ``criteria``, figures and differences. ``junit``: also
    write a JUnit XML report there; ``criteria``: a file whose ``[criteria]`` replace the
    map's."""
    from cosim import experiment

    out = Path(out) if out is not None else Path("runs") / f"compare-{scenario}"
    return experiment.compare(scenario, plant, map_file, out, _sets(variables, start, sets), plots=plots,
                              junit=junit, criteria=criteria)


def show(config: str = "vsi-rl-fcs", *, start: dict | None = None, sets=(), **variables) -> str:
    """The text of ``cosim show``: variables with values, units and comments, instances,
    connections, events, record, figures, plots."""
    from cosim import experiment
    from cosim.describe import render

    cfg = experiment.load(_config(config), _sets(variables, start, sets))
    try:
        return render(cfg, experiment.config_files(cfg))
    finally:
        experiment.release(cfg)


def plot(run_dir, skipped: list[str] | None = None) -> list[Path]:
    """``cosim plot``: redraw a run folder's plots from its results.csv and run.json (a plot
    that cannot be drawn is left out, with its reason appended to ``skipped``), or a sweep
    folder's ``sweep.png`` from its sweep.csv."""
    from cosim.analysis import plots

    d = Path(run_dir)
    if not d.is_dir():
        raise ConfigError(f"{d}: no such folder (expected a run or a sweep folder)")
    if (d / "sweep.csv").is_file() and not (d / "run.json").is_file():
        drawn = plots.redraw_sweep(d)
        if isinstance(drawn, str):
            raise ConfigError(f"{d}: sweep.png not drawn: {drawn}")
        return [drawn]
    for need in ("run.json", "results.csv"):
        if not (d / need).is_file():
            raise ConfigError(f"{d}: no {need} (expected a folder written by cosim run)")
    return [Path(p) for p in plots.redraw(d, [] if skipped is None else skipped)]


def validate(fmu) -> list[str]:
    """``cosim validate``: an FMU's problems (our archive checks, then fmpy's); [] if none."""
    from fmpy.validation import validate_fmu

    from cosim.engine.archive import fmu_problems

    problems, readable = fmu_problems(Path(fmu))
    return problems + (validate_fmu(str(fmu)) if readable else [])


def reproduce(paper: str, out=None, *, workers: int | None = None, scheduler: str | None = None):
    """``cosim reproduce``: a paper's cases (000, 001, 002, 003); its table (ours beside the
    paper's) as a pandas DataFrame, also written to ``out`` (default runs/reproduce-PAPER)."""
    import pandas as pd

    from cosim.papers import reproduce as rp

    out = Path(out) if out is not None else Path("runs") / f"reproduce-{paper}"
    return pd.DataFrame(rp.reproduce(paper, out, workers=workers, scheduler=scheduler))


def export_osp(config, out, *, start: dict | None = None, sets=(), on_build=None,
               **variables) -> tuple[Path, list[str]]:
    """``cosim export-osp``: OspSystemStructure.xml and the FMUs in folder ``out``; returns
    its path and the notes on what OSP cannot say. ``config``: a name or path, or a
    loaded :class:`~cosim.engine.config.Config` (released after)."""
    from cosim import experiment
    from cosim.engine.config import Config
    from cosim.interop import osp

    cfg = config if isinstance(config, Config) else experiment.load(_config(config), _sets(variables, start, sets))
    cfg.limits = False   # nothing runs here: the host that runs it decides
    try:
        mds = experiment.prepare(cfg, on_build=on_build)
        return osp.export_osp(cfg, mds, Path(out)), osp.check_osp(cfg, mds)
    finally:
        experiment.release(cfg)


def build(names=None, out=None, fmi=(2,), force: bool = False) -> list[Path]:
    """``cosim build``: the built-in FMUs (all, or ``names``) for FMI versions ``fmi``."""
    from fmus.builder import BUILTIN, build_all

    names = [names] if isinstance(names, str) else names
    versions = (fmi,) if isinstance(fmi, int) else tuple(fmi)
    for v in versions:
        _fmi(v)
    for n in names or ():
        if n not in BUILTIN:
            raise ConfigError(f"unknown built-in FMU {n!r}; expected one of {', '.join(BUILTIN)}")
    return build_all(Path(out) if out else None, names, force=force, fmi=versions)


def export_ssp(config: str, out, *, start: dict | None = None, sets=(), **variables) -> Path:
    """``cosim export-ssp``: the system as an SSP 1.0 archive at ``out``."""
    from cosim import experiment

    return experiment.export_ssp(experiment.load(_config(config), _sets(variables, start, sets)), Path(out))
