"""One experiment end to end: validate, build, run, record, compute figures, plot.

:func:`prepare` finishes validating a config against the FMUs' model descriptions (read
from the files, no FMU loaded); :func:`run` runs it and writes into the output folder
``results.csv``, ``run.json`` (config, versions, FMUs and their parameters, controllers'
delay and compensation, timing, metrics, status) and the plots. A failed run still writes
both files, with ``status = "failed"`` and the error.
"""
from __future__ import annotations

import json
import math
import platform
import sys
import time
import traceback
import zipfile
from importlib import metadata
from pathlib import Path

from fmpy import read_model_description

from cosim import figures
from cosim.config import Config
from cosim import convert
from cosim.errors import ConfigError, CosimError, FmuError
from cosim.master import Master, _is_controller, variable_map
from cosim.recorder import CsvRecorder, grid_rows, read_csv

_SETTABLE_TYPES = {"Real": (int, float), "Integer": (int,), "Boolean": (bool,), "String": (str,)}


def prepare(cfg: Config, fmu_dir: Path | None = None, on_build=None) -> dict:
    """Build missing/stale built-in FMUs, read every model description, validate the config."""
    from fmus.builder import ensure_built

    mds = {}
    for i, spec in enumerate(cfg.fmus):
        if spec.builtin:
            spec.path, rebuilt = ensure_built(spec.builtin, fmu_dir)
            if rebuilt and on_build:
                on_build(spec.builtin, spec.path)
        try:
            mds[spec.name] = read_fmu(spec.path)
        except ValueError as e:
            raise ConfigError(str(e), cfg.file, f"fmus[{i}].fmu") from None
    check(cfg, mds)
    return mds


def read_fmu(path):
    """The model description of an FMI 2.0 or 3.0 co-simulation FMU, FMI 3.0 types given
    the names the master knows (:func:`cosim.fmi3.normalise`); ValueError saying why not."""
    from cosim import fmi3

    try:
        md = read_model_description(path, validate=False)
    except Exception as e:
        raise ValueError(f"{path} is not a readable FMU: {e}") from None
    if (md.fmiVersion != "2.0" and not fmi3.is_fmi3(md)) or md.coSimulation is None:
        raise ValueError(f"{path}: expected an FMI 2.0 or 3.0 co-simulation FMU (fmiVersion "
                         f"{md.fmiVersion}{'' if md.coSimulation else ', model exchange only'})")
    if fmi3.is_fmi3(md):
        fmi3.normalise(md)  # Float64 -> Real, Int32 -> Integer: what check() and the master know
    return md


def _type_ok(var, value) -> bool:
    if var.type == "Real":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if var.type == "Integer":
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, _SETTABLE_TYPES.get(var.type, ()))


def check(cfg: Config, mds: dict) -> None:
    """Validate names, causalities, types, steps and events against the model descriptions."""
    f = cfg.file
    vmaps = {n: variable_map(md) for n, md in mds.items()}

    def lookup(inst, var, key):
        vm = vmaps[inst]
        if var not in vm:
            near = [n for n in vm if var.lower() in n.lower() or n.lower() in var.lower()][:5]
            hint = f" (similar: {', '.join(near)})" if near else ""
            raise ConfigError(f"instance {inst!r} has no variable {var!r}{hint}", f, key)
        return vm[var]

    for i, spec in enumerate(cfg.fmus):
        for name, value in spec.start.items():
            key = f"fmus[{i}].start.{name}"
            v = lookup(spec.name, name, key)
            if v.causality not in ("parameter", "input"):
                raise ConfigError(f"{spec.name}.{name} is an {v.causality}: only parameters and "
                                  "inputs take start values", f, key)
            if not _type_ok(v, value):
                raise ConfigError(f"{spec.name}.{name} is {v.type}, got {value!r}", f, key)
        md = mds[spec.name]
        if spec.delay is None and _is_controller(md):
            spec.delay = 1  # a digital controller's computation delay, unless the config says 0
        if _is_controller(md):
            ts = spec.start.get("Ts", vmaps[spec.name]["Ts"].start)
            try:
                ts_ticks = round(float(ts) / cfg.tick)
            except (TypeError, ValueError):
                ts_ticks = None
            if ts_ticks != spec.step:
                raise ConfigError(f"controller {spec.name!r} has Ts = {ts} s but its step is "
                                  f"{cfg.t(spec.step):g} s; they must agree", f, f"fmus[{i}].step")
    _check_event_sources(cfg, mds, vmaps)
    for c in cfg.connections:
        src = lookup(*c.src, f"{c.key}.from")
        dst = lookup(*c.dst, f"{c.key}.to")
        if src.causality != "output":
            raise ConfigError(f"'from' must be an output; {'.'.join(c.src)} is an {src.causality}"
                              + (" (input-to-input connection)" if src.causality == "input" else ""),
                              f, f"{c.key}.from")
        if dst.causality != "input":
            raise ConfigError(f"'to' must be an input; {'.'.join(c.dst)} is an {dst.causality}"
                              + (" (output-to-output connection)" if dst.causality == "output" else ""),
                              f, f"{c.key}.to")
        why = convert.problem(src.type, dst.type, c.transformed, c.threshold)
        if why:
            raise ConfigError(f"{'.'.join(c.src)} ({src.type}) -> {'.'.join(c.dst)} ({dst.type}): "
                              f"{why}", f, c.key)
    driven = {c.dst: c.key for c in cfg.connections}
    for e in cfg.events:
        v = lookup(*e.target, f"{e.key}.set")
        name = ".".join(e.target)
        if v.causality == "input" and e.target in driven:
            raise ConfigError(f"{name} is driven by {driven[e.target]}; an event cannot set it", f, f"{e.key}.set")
        if not (v.causality == "input" or (v.causality == "parameter" and v.variability == "tunable")):
            raise ConfigError(f"{name} is a {v.variability or ''} {v.causality}: events set inputs "
                              "and tunable parameters", f, f"{e.key}.set")
        if not _type_ok(v, e.value):
            raise ConfigError(f"{name} is {v.type}, got {e.value!r}", f, f"{e.key}.value")
    recorded = None
    if cfg.record is not None:
        recorded = set(cfg.record)
        for j, r in enumerate(cfg.record):
            v = lookup(*r, f"record.variables[{j}]")
            if v.causality != "output":
                raise ConfigError(f"{'.'.join(r)} is an {v.causality}: only outputs are recorded",
                                  f, f"record.variables[{j}]")
    if cfg.record_step is not None:
        finest = min(s.step for s in cfg.fmus)
        if cfg.record_step % finest:
            raise ConfigError(f"record step {cfg.t(cfg.record_step):g} s is not a multiple of the "
                              f"finest FMU step {cfg.t(finest):g} s", f, "record.step")
    plots = cfg.raw.get("plots", {})
    if not isinstance(plots, dict) or set(plots) - {"gates", "window", "panels", "span", "spectra"}:
        raise ConfigError("expected a table with gates = [\"instance.variable\", ...], window (s), "
                          "panels = [[...], ...], span = [t0, t1]", f, "plots")
    plot_refs = [(f"plots.gates[{j}]", r) for j, r in enumerate(plots.get("gates", []))]
    plot_refs += [(f"plots.spectra[{j}]", r) for j, r in enumerate(plots.get("spectra", []))]
    for j, panel in enumerate(plots.get("panels", [])):
        if not isinstance(panel, list):
            raise ConfigError("expected a list of 'instance.variable'", f, f"plots.panels[{j}]")
        plot_refs += [(f"plots.panels[{j}][{k}]", r) for k, r in enumerate(panel)]
    for key, ref in plot_refs:
        if not isinstance(ref, str) or "." not in ref or ref.split(".", 1)[0] not in vmaps:
            raise ConfigError(f"expected 'instance.variable' of a known instance, got {ref!r}", f, key)
        lookup(*ref.split(".", 1), key)
    for key, inst, var in figures.references(cfg.metrics, f):
        if inst not in vmaps:
            raise ConfigError(f"unknown instance {inst!r}", f, key)
        lookup(inst, var, key)
        if recorded is not None and (inst, var) not in recorded:
            raise ConfigError(f"{inst}.{var} is used by a metric but not recorded", f, key)


def _check_event_sources(cfg: Config, mds: dict, vmaps: dict) -> None:
    """FMUs exposing nextEventTime must run at the finest (non-controller) step, and every
    FMU of that event-aligned group must accept a variable communication step."""
    plain = [(i, s) for i, s in enumerate(cfg.fmus) if not _is_controller(mds[s.name]) and s.delay != 0]
    sources = [(i, s) for i, s in plain if "nextEventTime" in vmaps[s.name]]
    if not sources or not cfg.align_events:
        return
    finest = min(s.step for _, s in plain)
    for i, s in sources:
        v = vmaps[s.name]["nextEventTime"]
        if v.causality != "output" or v.type != "Real":
            raise ConfigError(f"{s.name}.nextEventTime must be a Real output to align steps on it",
                              cfg.file, f"fmus[{i}].fmu")
        if s.step != finest:
            raise ConfigError(f"{s.name} exposes nextEventTime, so it must run at the finest step "
                              f"({cfg.t(finest):g} s), not {cfg.t(s.step):g} s", cfg.file, f"fmus[{i}].step")
    # an FMU of the group that cannot take a variable step is not an error: the master
    # keeps the group on its grid and says so (Master.notices)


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
        plots: bool = True) -> dict:
    """Run ``cfg``; write results.csv, run.json and plots into ``out``; return run.json's dict.

    Raises :class:`ConfigError` (before any FMU is loaded) or :class:`FmuError` (after
    writing run.json with status "failed").
    """
    mds = prepare(cfg, fmu_dir, on_build)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    info = {
        "status": "running", "config_file": cfg.file, "scenario": cfg.scenario,
        "config": cfg.raw, "variables": cfg.variables, "versions": _versions(),
        "tick_s": cfg.tick, "stop_time_s": cfg.t(cfg.stop),
        "fmus": {}, "controllers": {}, "connections": [
            _connection_info(c) for c in cfg.connections],
        "events": [{"at_s": cfg.t(e.at), "set": ".".join(e.target), "value": e.value} for e in cfg.events],
    }
    for spec in cfg.fmus:
        md = mds[spec.name]
        info["fmus"][spec.name] = {
            "path": str(spec.path), "builtin": spec.builtin, "model_name": md.modelName,
            "guid": md.guid, "version": md.version, "generation_tool": md.generationTool,
            "build": _build_info(spec.path), "step_s": cfg.t(spec.step), "delay_samples": spec.delay,
        }
    master = Master(cfg, mds, None, progress)
    columns, types, _ = master.record_plan()
    recorder = CsvRecorder(out / "results.csv", columns, types)
    master.recorder = recorder
    t0 = time.perf_counter()
    error = None
    try:
        timing = master.run()
    except FmuError as e:
        error = e
        timing = {"wall_s": time.perf_counter() - t0}
    finally:
        recorder.close()
    for spec in cfg.fmus:
        params = master.parameters.get(spec.name, {})
        info["fmus"][spec.name]["parameters"] = params
        if _is_controller(mds[spec.name]):
            info["controllers"][spec.name] = {
                "delay_samples": spec.delay,
                "two_step": params.get("two_step"),  # the controller's delay compensation
            }
    info.update(timing)
    info["notices"] = list(master.notices)
    for n in master.notices:
        print(f"note: {n}", file=sys.stderr)
    info["record_step_s"] = cfg.t(cfg.record_step or min(s.step for s in cfg.fmus))
    (out / "fmu_warnings.log").write_text("\n".join(master.log.warnings) + ("\n" if master.log.warnings else ""))
    if error is not None:
        info["status"] = "failed"
        info["error"] = {"instance": error.instance, "function": error.function, "time_s": error.time,
                         "status": error.status, "log": error.log, "message": str(error)}
        info["metrics"] = {}
        _write(out, info)
        raise error
    columns, data = read_csv(out / "results.csv")
    # the figures need uniform samples: the record grid only, not the edge rows
    all_rows = data
    if cfg.record_edges:
        data = grid_rows(data, info["record_step_s"])
    try:
        met = figures.compute(cfg.metrics, columns, data)
    except ValueError as e:  # e.g. a record shorter than the steady-state window
        met = {"metric_errors": {"all": str(e)}}
    met["sim_s"] = cfg.t(cfg.stop)
    met["wall_s"] = info["wall_s"]
    met["record_step_s"] = info["record_step_s"]
    info["metrics"] = met
    info["status"] = "ok"
    if plots:
        from cosim import plots as p
        try:
            drawn = p.draw(out, cfg.metrics, columns, data, title=cfg.scenario or Path(cfg.file).stem,
                           plots=cfg.raw.get("plots", {}), all_rows=all_rows)
            info["plots"] = [x.name for x in drawn]
        except ValueError as e:  # the same reason the figures give (e.g. a window too long)
            info["plots_error"] = f"{type(e).__name__}: {e}"
            print(f"plots: not drawn: {e}", file=sys.stderr)
        except Exception as e:  # a plot must never lose a finished run
            info["plots_error"] = f"{type(e).__name__}: {e}"
            traceback.print_exc(file=sys.stderr)
    _write(out, info)
    return info


def _connection_info(c) -> dict:
    info = {"from": ".".join(c.src), "to": ".".join(c.dst)}
    if c.transformed:
        info.update(factor=c.factor, offset=c.offset)
    if c.threshold is not None:
        info["threshold"] = c.threshold
    return info


def _write(out: Path, info: dict) -> None:
    (out / "run.json").write_text(json.dumps(_clean(info), indent=1, default=str) + "\n")
