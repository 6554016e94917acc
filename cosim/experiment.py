"""One experiment end to end: validate, build, run, record, compute figures, plot.

This is the layer that knows the built-in FMUs (:mod:`fmus.builder`), the scenarios (each
paper's TOML files, beside it in ``cosim/papers/pNNN/``) and the analysis; the engine below
it knows none of them. :func:`load` reads a scenario, a TOML config or an SSP archive (by
its suffix) into a :class:`~cosim.engine.config.Config`; :func:`prepare` builds the
built-in FMUs and finishes validating a config against the FMUs' model descriptions (read
from the files, no FMU loaded); :func:`run` runs it and writes into the output folder
``results.csv``, ``run.json`` (config, versions, FMUs and their parameters, controllers'
delay and compensation, timing, metrics, status) and the plots. A failed run still writes
both files, with ``status = "failed"`` and the error. :func:`compare` runs a scenario with
our plant and with another FMU in its place; :func:`export_ssp` writes a config as an SSP
archive.
"""
from __future__ import annotations

import json
import math
import os
import platform
import shutil
import sys
import tomllib
import traceback
import zipfile
from importlib import metadata
from pathlib import Path

import numpy as np

from cosim.analysis import figures
from cosim.analysis.spec import columns_needed, event_span, plot_references
from cosim.engine import archive
from cosim.engine import check as engine_check
from cosim.engine import config
from cosim.engine.config import Config
from cosim.engine import supervise
from cosim.engine.errors import ConfigError, CosimError, EnvironmentFault, RunEnded, os_error_text
from cosim.engine.fmi import variable_map
from cosim.engine.recorder import grid_rows, read_csv
from cosim.engine.roles import resolve
from fmus.builder import BUILTIN

PAPERS_DIR = Path(__file__).parent / "papers"


def scenario_files() -> dict[str, Path]:
    """Built-in scenario name -> its TOML file (each paper's scenarios live beside it, in
    ``cosim/papers/pNNN/``)."""
    return {p.stem: p for p in sorted(PAPERS_DIR.glob("p*/*.toml"), key=lambda p: p.name)}


def list_scenarios() -> dict[str, str]:
    """Built-in scenario name -> description."""
    out = {}
    for name, p in scenario_files().items():
        try:
            out[name] = tomllib.loads(p.read_text()).get("description", "")
        except tomllib.TOMLDecodeError:
            out[name] = "(unreadable)"
    return out


def locate(name: str) -> tuple[Path, str | None]:
    """A config path or a scenario name -> (file, scenario name or None)."""
    p = Path(name)
    if p.is_dir() and "/" not in name and name in scenario_files():   # a run folder named after it
        return scenario_files()[name], name
    if p.is_dir():
        raise ConfigError(f"{name} is a folder; expected a scenario name, a CONFIG.toml or a SYSTEM.ssp")
    if p.suffix in (".toml", ".ssp") or p.is_file() or "/" in name:
        if not p.is_file():
            raise ConfigError(f"config file not found: {name}")
        return p, None
    f = scenario_files().get(name)
    if f is None:
        raise ConfigError(f"unknown scenario {name!r}; built-in scenarios: {', '.join(list_scenarios())}")
    return f, name


def load(name: str, sets: list[str] | None = None) -> Config:
    """A scenario name, a TOML config or an SSP archive (by its suffix) -> a validated
    Config with ``--set`` overrides applied (built-in FMU names known, nothing built)."""
    path, scenario = locate(name)
    if path.suffix == ".ssp":  # an SSP 1.0 archive: cosim.interop.ssp maps it to the same Config
        from cosim.interop import ssp
        # the limits when it runs (prepare): cosim run --no-limits applies to an archive too
        return ssp.load(path, sets or [], check=lambda c, m: check(c, m, limits=False))
    cfg = config.load_toml(path, sets, builtin=BUILTIN, resolve=extended)
    cfg.scenario = scenario
    return cfg


def extended(name: str, file: str) -> Path:
    """What ``extends = NAME`` in ``file`` names: a config path relative to ``file``, else a
    scenario."""
    p = Path(file).parent / name
    if p.suffix == ".ssp":
        raise ConfigError(f"{p}: an SSP archive cannot be extended (extend the config it was exported "
                          "from, or a scenario)", file, "extends")
    if p.is_dir():
        raise ConfigError(f"{p} is a folder; expected a scenario name or a config file", file, "extends")
    if p.suffix == ".toml" or "/" in name:
        if not p.is_file():
            raise ConfigError(f"config file not found: {p}", file, "extends")
        return p
    f = scenario_files().get(name)
    if f is None:
        raise ConfigError(f"unknown scenario {name!r}; built-in scenarios: {', '.join(list_scenarios())}",
                          file, "extends")
    return f


def config_files(cfg: Config) -> list[Path]:
    """The files a config was read from, extended ones first."""
    return list(getattr(cfg, "files", None) or [Path(cfg.file)])


def release(cfg: Config) -> None:
    """Remove what a loaded config holds on disk (an SSP archive's extracted FMUs), now:
    the ``cosim`` command leaves without finalising the interpreter, so nothing would."""
    tmp = getattr(cfg, "ssp_dir", None)
    if tmp is not None:
        tmp.cleanup()


def from_dict(raw: dict, file: str, sets: list[str], base: Path) -> Config:
    """:func:`cosim.engine.config.from_dict` with the built-in FMU names known."""
    return config.from_dict(raw, file, sets, base, builtin=BUILTIN)


def prepare(cfg: Config, fmu_dir: Path | None = None, on_build=None, fmi: int = 2) -> dict:
    """Build missing/stale built-in FMUs (as FMI ``fmi``.0 FMUs), read every model
    description, validate the config. ``on_build(name, None)`` is called before a build
    starts, ``on_build(name, path)`` when it is done."""
    from fmus.builder import ensure_built

    mds = {}
    for i, spec in enumerate(cfg.fmus):
        if spec.builtin:
            spec.path, rebuilt = ensure_built(spec.builtin, fmu_dir, fmi,
                                              on_start=(lambda n: on_build(n, None)) if on_build else None)
            if rebuilt and on_build:
                on_build(spec.builtin, spec.path)
        try:
            mds[spec.name] = archive.read_checked(spec.path)
        except ValueError as e:
            raise ConfigError(str(e), cfg.file, f"fmus[{i}].fmu") from None
    check(cfg, mds)
    return mds


def export_ssp(cfg: Config, out, fmu_dir: Path | None = None, on_build=None) -> Path:
    """``cfg`` as an SSP 1.0 archive at ``out`` (:func:`cosim.interop.ssp.export`), its
    built-in FMUs built and the config checked first: a bad config writes nothing."""
    from cosim.interop import ssp

    return ssp.export(cfg, prepare(cfg, fmu_dir, on_build), out)


def compare(scenario: str, plant: str, map_file: str, out: Path, sets: list[str] | None = None,
            plots: bool = True, progress=None, junit=None, criteria=None) -> dict:
    """Run ``scenario`` with our plant and with ``plant`` in its place (through ``map_file``);
    write and return the comparison with its verdicts (:mod:`cosim.interop.compare`; also
    as a JUnit XML report to ``junit``, if given; ``criteria``: a file whose ``[criteria]``
    replace the map's). Their run failing is a verdict (``fail``,
    the report written); ours failing raises, as :func:`run` does."""
    from cosim.interop import compare as cmp

    out = Path(out)
    written = [out / name for name in cmp.REPORT_FILES]
    if junit is not None:
        junit = Path(junit)
        if junit.is_dir():
            raise ConfigError(f"{junit} is a folder; expected the JUnit XML file to write", key="--junit")
        if junit.resolve() in {p.resolve() for p in written + [Path(map_file)] + ([Path(criteria)] if criteria else [])}:
            raise ConfigError(f"{junit} is one of the comparison's own files; expected another name",
                              key="--junit")
    for stale in written + ([junit] if junit is not None else []):   # never an old verdict as new
        if stale.is_file():
            stale.unlink()
    pm = cmp.load_map(map_file, criteria)
    ours_cfg = load(scenario, sets)
    plant_path, theirs_md = cmp.their_plant(pm, ours_cfg, plant)
    mds = prepare(ours_cfg)
    cmp.check_entries(pm, mds[pm.instance], theirs_md, str(plant_path))
    cmp.check_signals(pm, ours_cfg, mds)
    raw, notes = cmp.their_config(ours_cfg.raw, pm, plant_path, Path(ours_cfg.file).parent,
                                  mds[pm.instance])
    try:  # their config checked against their FMU before either run writes anything
        theirs_cfg = from_dict(raw, pm.file, [], base=Path(pm.file).parent)
        prepare(theirs_cfg)
    except ConfigError as e:
        raise cmp.map_error(e, pm, raw, ours_cfg.raw) from None
    theirs_cfg.scenario = ours_cfg.scenario
    a = run(ours_cfg, out / "ours", progress=progress, plots=plots)
    try:
        b = run(theirs_cfg, out / "theirs", progress=progress, plots=plots)
    except (ConfigError, EnvironmentFault):
        raise
    except CosimError as e:   # their FMU failed, crashed, hung or gave NaN: run.json says how
        b = _read_info(out / "theirs", e)
    return cmp.report(out, ours_cfg, a, b, pm, plant_path, notes, plots, junit)


def _read_info(folder: Path, e: Exception) -> dict:
    """run.json of a run that raised ``e`` (as written when it ended)."""
    try:
        return json.loads((folder / "run.json").read_text())
    except (OSError, ValueError):
        return {"status": "failed", "error": {"message": str(e)}}


def notices(cfg: Config, mds: dict) -> list[str]:
    """What a prepared config leaves to chance, before it runs: the engine's (undriven
    inputs, steps longer than the run, outputs left out of the record) and a figures'
    window the run cannot fill."""
    out = engine_check.notices(cfg, mds)
    m = cfg.metrics
    if m and isinstance(m.get("f1"), (int, float)) and isinstance(m.get("periods"), int) and m["f1"] > 0:
        need = m["periods"] / m["f1"]
        if need > cfg.t(cfg.stop):
            out.append(f"the figures' window ({m['periods']} period(s) of {m['f1']:g} Hz = {need:g} s) "
                       f"is longer than the run ({cfg.t(cfg.stop):g} s): no figure over it can be "
                       "computed (metric_errors says so for each)")
    return out


def check(cfg: Config, mds: dict, limits: bool | None = None) -> None:
    """The engine's checks (:mod:`cosim.engine.check`), the run-size limits (if ``limits``,
    default ``cfg.limits``: :func:`cosim.engine.check.check_limits`), then the variables the
    plots and the figures name: they must exist, and a figure's must be recorded."""
    f = cfg.file
    names = engine_check.check(cfg, mds)
    if cfg.limits if limits is None else limits:
        try:
            engine_check.check_limits(cfg, mds)
        except ConfigError as e:
            raise config.explain(e, cfg.origins) from None
    for key, ref in plot_references(cfg.raw.get("plots", {}), f):
        if not isinstance(ref, str) or "." not in ref or ref.split(".", 1)[0] not in names.vmaps:
            raise ConfigError(f"expected 'instance.variable' of a known instance, got {ref!r}", f, key)
        names.lookup(*ref.split(".", 1), key)
    recorded = None if cfg.record is None else set(cfg.record)
    for key, inst, var in figures.references(cfg.metrics, f):
        if inst not in names.vmaps:
            raise ConfigError(f"unknown instance {inst!r}", f, key)
        names.lookup(inst, var, key)
        if recorded is not None and (inst, var) not in recorded:
            raise ConfigError(f"{inst}.{var} is used by a metric but not recorded", f, key)


def _versions() -> dict:
    out = {"python": platform.python_version()}
    for dist in ("fcsmpc-cosim", "fmpy", "pythonfmu", "numpy", "scipy"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out


def _build_info(path: Path):
    try:
        with zipfile.ZipFile(path) as z:
            return json.loads(z.read("resources/fcsmpc_build.json"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def _clean(obj):
    """JSON-safe: non-finite floats become strings ('inf'), as strict JSON has no inf."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def run(cfg: Config, out: Path, fmu_dir: Path | None = None, progress=None, on_build=None,
        plots: bool = True, timeout: float | None = None, isolate: bool = True,
        overwrite: bool = False, strict: bool = False, fmi: int = 2) -> dict:
    """Run ``cfg``; write results.csv, run.json and plots into ``out``; return run.json's dict.

    ``run.json`` is written before the FMUs load (``status: "running"``) and ends as ``ok``,
    ``terminated`` (an FMU asked to end the simulation: rows kept, figures over what
    exists), ``failed``, ``crashed`` (the process running the FMUs died), ``timeout``
    (``timeout`` wall seconds, default the config's ``timeout``) or ``interrupted``. The
    master runs in a supervised child process unless ``isolate`` is false
    (:mod:`cosim.engine.supervise`). ``out`` is a run folder (:class:`RunFolder`).

    What the config leaves to chance (:func:`notices`) is printed and listed in run.json's
    ``notices``; with ``strict`` it is a ConfigError before anything runs. ``fmi`` = 3
    runs the built-in FMUs as FMI 3.0 builds (``cosim run --fmi 3``).

    Raises :class:`ConfigError` (before anything is written or loaded), :class:`FmuError`
    (failed), :class:`RunEnded` (crashed, timeout) or KeyboardInterrupt (interrupted),
    each after run.json says what happened.
    """
    mds = prepare(cfg, fmu_dir, on_build, fmi)
    before = notices(cfg, mds)
    if strict and before:
        raise ConfigError(f"--strict: {len(before)} notice(s): " + "; ".join(before), cfg.file)
    timeout = cfg.timeout if timeout is None else timeout
    with RunFolder(Path(out), overwrite) as folder:
        for n in before:   # once the folder is ours: a refused folder is one line alone
            print(f"note: {n}", file=sys.stderr)
        info = _start_info(cfg, mds)
        info["notices"] = before
        folder.write(info)
        outcome = supervise.run_master(cfg, mds, folder.path / "results.csv",
                                       folder.path / CRASH_LOG, progress, timeout, isolate)
        try:
            _ending(info, outcome, cfg, mds, folder)
            if outcome.status in ("ok", "terminated"):
                _figures_and_plots(info, cfg, folder, plots)
            folder.write(info)
        except OSError as e:   # the disk refused what the run wrote after its end
            folder.write_failure(info, e)
            raise EnvironmentFault(info["error"]["message"]) from None
    if outcome.status == "failed":
        raise outcome.exception
    if outcome.status == "interrupted":
        raise KeyboardInterrupt
    if outcome.status in ("crashed", "timeout"):
        raise RunEnded(outcome.status, outcome.error["message"])
    return info


def _start_info(cfg: Config, mds: dict) -> dict:
    """run.json as it is while the run goes on."""
    info = {
        "status": "running", "config_file": cfg.file, "scenario": cfg.scenario,
        "config": cfg.raw, "variables": cfg.variables, "versions": _versions(),
        "tick_s": cfg.tick, "stop_time_s": cfg.t(cfg.stop),
        "fmus": {}, "controllers": {}, "connections": [
            _connection_info(c) for c in cfg.connections],
        "events": [{"at_s": cfg.t(e.at), "set": ".".join(e.target), "value": e.value} for e in cfg.events],
    }
    roles = resolve(cfg, mds)
    for spec in cfg.fmus:
        md = mds[spec.name]
        info["fmus"][spec.name] = {
            "path": str(spec.path), "builtin": spec.builtin, "model_name": md.modelName,
            "guid": md.guid, "version": md.version, "generation_tool": md.generationTool,
            "build": _build_info(spec.path), "step_s": cfg.t(spec.step),
            "delay_samples": roles[spec.name].delay,
        }
    info["record_step_s"] = cfg.t(cfg.record_every)
    return info


def _ending(info: dict, outcome, cfg: Config, mds: dict, folder: "RunFolder") -> None:
    """What the run left, into run.json: parameters, notices, warnings, timing, status."""
    roles = resolve(cfg, mds)
    for spec in cfg.fmus:
        params = outcome.parameters.get(spec.name, {})
        info["fmus"][spec.name]["parameters"] = params
        role = roles[spec.name]
        if role.controller:  # its delay and whether it compensates it
            info["controllers"][spec.name] = {"delay_samples": role.delay,
                                              "two_step": params.get(role.compensation)}
    info.update(outcome.timing)
    info["notices"] = info.get("notices", []) + list(outcome.notices)
    for n in outcome.notices:
        print(f"note: {n}", file=sys.stderr)
    folder.write_text("fmu_warnings.log", "\n".join(outcome.warnings) + ("\n" if outcome.warnings else ""))
    crash = folder.path / CRASH_LOG
    if crash.is_file():
        if crash.stat().st_size:
            folder.files.append(CRASH_LOG)   # the Python stack of a fatal signal
        else:
            crash.unlink()
    info["status"] = outcome.status
    info["units"] = column_units(folder.path / "results.csv", mds)
    info["metrics"] = {}
    if outcome.error is not None:
        info["error" if outcome.status != "terminated" else "terminated"] = outcome.error


def column_units(results: Path, mds: dict) -> dict:
    """``results.csv``'s columns -> their units, from the model descriptions ("s" for time,
    "" where a variable declares none); {} if the file has no header yet."""
    try:
        with open(results, encoding="utf-8") as f:
            header = f.readline().rstrip("\n")
    except OSError:
        return {}
    units = {}
    for col in header.split(",") if header else []:
        inst, _, var = col.partition(".")
        v = variable_map(mds[inst]).get(var) if inst in mds else None
        unit = (v.unit or getattr(v.declaredType, "unit", None)) if v is not None else None
        units[col] = "s" if col == "time" else (unit or "")
    return units


def _figures_and_plots(info: dict, cfg: Config, folder: "RunFolder", plots: bool) -> None:
    out = folder.path
    rec = _Record(cfg, info, out / "results.csv")
    try:
        met = figures.compute(cfg.metrics, rec.columns, rec.data, whole=rec.whole)
    except ValueError as e:  # e.g. a record shorter than the steady-state window
        met = {"metric_errors": {"all": str(e)}}
    met["sim_s"] = rec.end if info["status"] == "terminated" else cfg.t(cfg.stop)
    met["wall_s"] = info["wall_s"]
    met["record_step_s"] = info["record_step_s"]
    info["metrics"] = met
    if plots:
        from cosim.analysis import plots as p
        skipped: list[str] = []   # the plots that cannot be drawn, with why: the others are drawn
        try:
            drawn = p.draw(out, cfg.metrics, rec.columns, rec.data, title=cfg.scenario or Path(cfg.file).stem,
                           plots=cfg.raw.get("plots", {}), all_rows=rec.all_rows, whole=rec.whole,
                           skipped=skipped, units=info.get("units"), events=_event_marks(cfg),
                           around=rec.around)
            info["plots"] = [x.name for x in drawn]
            folder.files += info["plots"]
            if skipped:
                info["plots_error"] = p.not_drawn(skipped)
                print(f"plots: not drawn: {info['plots_error']}", file=sys.stderr)
        except ValueError as e:  # the same reason the figures give (e.g. a window too long)
            info["plots_error"] = f"{type(e).__name__}: {e}"
            print(f"plots: not drawn: {e}", file=sys.stderr)
        except Exception as e:  # a plot must never lose a finished run
            info["plots_error"] = f"{type(e).__name__}: {e}"
            traceback.print_exc(file=sys.stderr)


def _event_marks(cfg: Config) -> list[tuple[float, str]]:
    """(time s, "instance.variable = value") of each event, for the plots."""
    return [(cfg.t(e.at), f"{'.'.join(e.target)} = {e.value:g}" if isinstance(e.value, (int, float))
             and not isinstance(e.value, bool) else f"{'.'.join(e.target)} = {e.value}") for e in cfg.events]


class _Record:
    """A finished run's record as the figures and plots read it, without loading it whole:
    the columns they name over the rows from just before the steady-state window (and the
    gate plot's window) on, and the few signals read over the whole run (a step response,
    a mode, panels) over every row. On the record grid: edge rows, the row where a
    terminated run stopped and a last row at an off-grid stop time are left out of
    ``data`` (``all_rows`` keeps the edge rows, for the gate plot)."""

    def __init__(self, cfg: Config, info: dict, path: Path):
        step = info["record_step_s"]
        off_grid = cfg.stop % cfg.record_every
        grid = cfg.record_edges or info["status"] == "terminated" or bool(off_grid)
        keep = (lambda d: grid_rows(d, step)) if grid else (lambda d: d)
        plots = cfg.raw.get("plots", {})
        _, times = read_csv(path, [])
        t = times[:, 0]
        self.end = float(t[-1]) if len(t) else 0.0
        first = self._first_row(cfg.metrics, plots, t, keep(times)[:, 0] if len(t) else t)
        self.columns, self.all_rows = read_csv(path, columns_needed(cfg.metrics, plots, cfg.file), first)
        self.data = keep(self.all_rows)
        self.whole = None
        if first:
            names = figures.whole_run_signals(cfg.metrics) + [n for panel in plots.get("panels", [])
                                                             for n in panel if isinstance(n, str)]
            wc, wd = read_csv(path, names) if names else (["time"], times)
            self.whole = (wc, keep(wd))
        self.around = None   # the rows around the first event (event.png)
        if cfg.events and len(t):
            span = event_span(cfg.t(min(e.at for e in cfg.events)), cfg.metrics, float(t[0]), float(t[-1]))
            start = max(int(np.searchsorted(t, span[0], side="left")) - 1, 0)
            ac, ad = read_csv(path, columns_needed(cfg.metrics, plots, cfg.file), start)
            ad = keep(ad)
            self.around = (ac, ad[ad[:, 0] <= span[1]], span)

    @staticmethod
    def _first_row(metrics: dict, plots: dict, t, t_grid) -> int:
        """The first row the window figures and plots need (0: read every row)."""
        if not metrics or len(t_grid) < 2:
            return 0
        from cosim.analysis import metrics as m

        try:
            start = t_grid[m.steady_window(t_grid, metrics["f1"], metrics["periods"]).start]
        except m.MetricError:
            return 0  # the figures say why
        if plots.get("gates"):
            start = min(start, t[-1] - float(plots.get("window", 4e-4)))
        return max(int(np.searchsorted(t, start, side="left")) - 1, 0)


CRASH_LOG = "crash.log"
LOCK_FILE = ".cosim.lock"


class RunFolder:
    """The folder of one run: locked while the run goes on (a second run into it is
    refused), and holding only that run's files. The files an earlier run wrote (those its
    run.json lists) are removed before the new run starts; a folder holding anything else is
    refused unless ``overwrite`` (then emptied). run.json lists the files this run writes."""

    def __init__(self, path: Path, overwrite: bool = False):
        self.path, self.overwrite = Path(path), overwrite
        self.files: list[str] = ["run.json", "results.csv", "fmu_warnings.log"]
        self._lock = None

    def __enter__(self) -> "RunFolder":
        import fcntl

        p = self.path
        if p.exists() and not p.is_dir():
            raise ConfigError(f"{p} is a file, not a folder for the run's results", key="--out")
        p.mkdir(parents=True, exist_ok=True)
        self._lock = open(p / LOCK_FILE, "a+")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock.close()
            self._lock = None
            raise ConfigError(f"{p} is in use by another run (locked); choose another folder",
                              key="--out") from None
        try:
            self._clear()
        except BaseException:
            self._release()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self._release()

    def _release(self) -> None:
        if self._lock is not None:
            (self.path / LOCK_FILE).unlink(missing_ok=True)
            self._lock.close()
            self._lock = None

    def _earlier(self) -> set[str]:
        """The files of the run this folder holds (its run.json's list)."""
        try:
            old = json.loads((self.path / "run.json").read_text())
        except (OSError, ValueError):
            return set()
        if not isinstance(old, dict):
            return set()
        listed = old.get("files")
        if isinstance(listed, list):
            return {str(x) for x in listed} | {"run.json"}
        # a run.json of a version that did not list its files: the ones it always wrote
        return {"run.json", "results.csv", "fmu_warnings.log", *[str(x) for x in old.get("plots", [])]}

    def _clear(self) -> None:
        earlier = self._earlier()
        entries = [x for x in self.path.iterdir() if x.name != LOCK_FILE]
        foreign = sorted(x.name for x in entries if x.name not in earlier)
        if foreign and not self.overwrite:
            raise ConfigError(f"{self.path} holds files no run wrote ({', '.join(foreign[:5])}"
                              f"{', ...' if len(foreign) > 5 else ''}); choose an empty folder or "
                              "give --overwrite", key="--out")
        for x in entries:
            if x.is_dir() and not x.is_symlink():
                shutil.rmtree(x)
            else:
                x.unlink()

    def write(self, info: dict) -> None:
        """run.json, atomically (a reader never sees half of it), listing this run's files.
        Raises OSError (nothing half-written left behind) where the disk refuses it."""
        info["files"] = list(dict.fromkeys(self.files))
        part = self.path / "run.json.part"
        try:
            part.write_text(json.dumps(_clean(info), indent=1, default=str) + "\n")
            part.replace(self.path / "run.json")
        except OSError as e:
            part.unlink(missing_ok=True)
            raise OSError(e.errno, e.strerror, e.filename or str(self.path / "run.json")) from None

    def write_failure(self, info: dict, error: OSError) -> None:
        """run.json saying ``failed`` because of ``error`` (a full disk, a folder made
        read-only during the run): atomically if the disk allows it, else the essentials
        written over the run.json the run began with (in place: a full disk has no room for a
        new file, but the blocks of the old one are still ours)."""
        fault = f"{os_error_text(error)} (an environment fault, not the config)"
        if info.get("status") == "failed" and isinstance(info.get("error"), dict):
            info["error"]["then"] = fault   # the run's own failure (the disk filling up) stays first
        else:
            info["status"] = "failed"
            info["error"] = {"message": fault}
        try:
            self.write(info)
            return
        except OSError:
            pass
        keep = ("status", "error", "config_file", "scenario", "stop_time_s", "files")
        short = {k: info[k] for k in keep if k in info}
        short["note"] = "the essentials only, written in place: the disk refused a whole run.json"
        text = (json.dumps(_clean(short), indent=1, default=str) + "\n").encode()
        target = self.path / "run.json"
        with open(target, "r+b") as f:
            if len(text) > os.fstat(f.fileno()).st_size:
                text = (json.dumps({"status": "failed", "error": short["error"]}) + "\n").encode()
            f.write(text)
            f.truncate()

    def write_text(self, name: str, text: str) -> None:
        (self.path / name).write_text(text)
        if name not in self.files:
            self.files.append(name)


def _connection_info(c) -> dict:
    info = {"from": ".".join(c.src), "to": ".".join(c.dst)}
    if c.transformed:
        info.update(factor=c.factor, offset=c.offset)
    if c.threshold is not None:
        info["threshold"] = c.threshold
    return info
