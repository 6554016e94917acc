"""``cosim``: the command line, a thin layer over the Python API (one function per command).

Exit status: 0 success; 1 a run failed (or ``validate`` found problems); 2 bad input.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from cosim.engine.errors import ConfigError, CosimError, RunEnded, os_error_text

DEFAULT_SCENARIO = "vsi-rl-fcs"


def _eprint(*a):
    print(*a, file=sys.stderr, flush=True)


class Progress:
    """A progress line on a terminal, plain lines (every 10 %) otherwise."""

    def __init__(self, label: str, stream=None):
        self.label, self.stream = label, stream or sys.stderr
        self.tty = self.stream.isatty()
        self._last_decile = -1
        self._shown = False

    def __call__(self, frac: float, elapsed: float):
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        if self.tty:
            bar = "#" * int(30 * frac)
            self.stream.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f} %  elapsed {elapsed:6.1f} s"
                              f"  eta {eta:6.1f} s")
            if frac >= 1:
                self.stream.write("\n")
            self.stream.flush()
        else:
            decile = int(10 * frac)
            if decile > self._last_decile and (decile < 10 or self._shown):
                self._last_decile = decile
                self._shown = True
                print(f"{self.label}: {100 * frac:.0f} % after {elapsed:.1f} s (eta {eta:.1f} s)",
                      file=self.stream, flush=True)


# -- commands ----------------------------------------------------------------------------
def _under_a_file(p: Path) -> Path | None:
    """The first existing ancestor of ``p`` if it is not a folder (so ``p`` cannot be made)."""
    for parent in p.absolute().parents:
        if parent.exists():
            return None if parent.is_dir() else parent
    return None


def out_folder(arg: str, option: str = "--out") -> Path:
    """An output folder as given: a ConfigError (before anything runs) if it is empty, a
    file or lies under one."""
    if not arg.strip():
        raise ConfigError("expected a folder, got an empty name", key=option)
    p = Path(arg)
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{p} is a file; expected a folder (existing or to be made)", key=option)
    blocker = _under_a_file(p)
    if blocker is not None:
        raise ConfigError(f"{p} cannot be made: {blocker} is a file, not a folder", key=option)
    return p


def out_file(arg: str, option: str = "-o") -> Path:
    """An output file as given: a ConfigError if it is empty, a folder or lies under a file."""
    if not arg.strip():
        raise ConfigError("expected a file name, got an empty one", key=option)
    p = Path(arg)
    if p.is_dir():
        raise ConfigError(f"{p} is a folder; expected the file to write", key=option)
    blocker = _under_a_file(p)
    if blocker is not None:
        raise ConfigError(f"{p} cannot be made: {blocker} is a file, not a folder", key=option)
    return p


def cmd_build(args) -> int:
    from fmus.builder import BUILTIN, build_all, default_dir

    out = out_folder(args.out) if args.out else default_dir()
    names = args.names or list(BUILTIN)
    for n in names:
        if n not in BUILTIN:
            raise ConfigError(f"unknown built-in FMU {n!r}; expected one of {', '.join(BUILTIN)}")

    import time

    started = {}

    def starting(name):
        started[name] = time.perf_counter()
        print(f"building: {name} ...", flush=True)

    def report(name, path, built):
        took = f" ({time.perf_counter() - started.pop(name):.1f} s)" if built and name in started else ""
        print(f"{'built' if built else 'up to date'}: {name:10s} {path}{took}", flush=True)

    build_all(out, names, force=args.force, progress=report, fmi=args.fmi, on_start=starting)
    return 0


def _fmi_versions(text: str) -> tuple[int, ...]:
    """``--fmi 2``, ``3`` or ``2,3``."""
    try:
        versions = tuple(dict.fromkeys(int(v) for v in text.split(",")))
    except ValueError:
        versions = ()
    if not versions or any(v not in (2, 3) for v in versions):
        raise argparse.ArgumentTypeError(f"expected 2, 3 or 2,3, got {text!r}")
    return versions


def _fmi_version(text: str) -> int:
    if text not in ("2", "3"):
        raise argparse.ArgumentTypeError(f"expected 2 or 3, got {text!r}")
    return int(text)


def cmd_list(args) -> int:
    from cosim.experiment import list_scenarios
    from fmus.builder import BUILTIN

    print("scenarios:")
    for name, desc in list_scenarios().items():
        mark = " (default)" if name == DEFAULT_SCENARIO else ""
        print(f"  {name:22s} {desc}{mark}")
    print("built-in FMUs:")
    for name, module in BUILTIN.items():
        print(f"  {name:22s} fmus/{module}.py")
    return 0


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def print_metrics(metrics: dict, stream=None) -> None:
    stream = stream or sys.stdout
    rows = [(k, "n/a" if v is None else _fmt(v)) for k, v in metrics.items()
            if k not in ("window_s", "metric_errors")]
    width = max((len(k) for k, _ in rows), default=10)
    print(f"{'figure':{width}s}  value", file=stream)
    print(f"{'-' * width}  {'-' * 12}", file=stream)
    for k, v in rows:
        print(f"{k:{width}s}  {v}", file=stream)
    for k, why in metrics.get("metric_errors", {}).items():
        print(f"note: {k} n/a: {why}", file=stream)


class _Building:
    """Says on stderr when a built-in FMU starts building and how long it took."""

    def __init__(self):
        self.t0 = {}

    def __call__(self, name, path):
        import time

        if path is None:
            self.t0[name] = time.perf_counter()
            _eprint(f"building FMU {name} ...")
        else:
            took = time.perf_counter() - self.t0.pop(name, time.perf_counter())
            _eprint(f"built FMU {name}: {path} ({took:.1f} s)")


def _load(target: str, sets: list[str]):
    """``experiment.load``, each unit conversion of a ``--set`` said once on stderr."""
    from cosim import experiment

    cfg = experiment.load(target, sets)
    for line in cfg.echo:
        _eprint(line)
    return cfg


def cmd_run(args) -> int:
    from cosim import api

    target = args.config or DEFAULT_SCENARIO
    out = out_folder(args.out) if args.out is not None else None
    cfg = _load(target, args.set)
    cfg.limits = not args.no_limits
    name = cfg.scenario or Path(cfg.file).stem
    out = out or out_folder(str(Path("runs") / name))
    info = api.run(cfg, out, progress=Progress(name), timeout=args.timeout, overwrite=args.overwrite,
                   strict=args.strict, on_build=_Building(), fmi=args.fmi).info
    if info["status"] == "terminated":
        _eprint(f"note: {info['terminated']['message']}: the run ends there (terminated)")
    m = info["metrics"]
    ratio = m["sim_s"] / m["wall_s"] if m.get("wall_s") else float("nan")
    print(f"{name}: {m['sim_s']:g} s simulated in {m['wall_s']:.2f} s (real-time factor {ratio:.2f})")
    print_metrics(m)
    print(f"results: {out / 'results.csv'}  run.json: {out / 'run.json'}"
          + (f"  plots: {', '.join(info.get('plots', []))}" if info.get("plots") else ""))
    return 0


def cmd_sweep(args) -> int:
    from cosim import sweeps as sweep

    if not args.grid and not args.zip:
        raise ConfigError("expected at least one --grid or --zip axis", key="--grid")
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers expects a number >= 1, got {args.workers}", key="--workers")
    out = out_folder(args.out) if args.out is not None else None
    if args.scheduler is not None:
        sweep.scheduler_address(args.scheduler)
    points = sweep.grid_points(args.config, args.grid, args.zip, args.set)
    name = config_name(args.config)
    out = out or out_folder(str(Path("runs") / f"sweep-{name}"))
    rows = sweep.run_points(points, out, workers=args.workers, scheduler=args.scheduler, plots=args.plots,
                            title=f"sweep of {name}: {len(points)} points -> {out}")
    failed = [r for r in rows if r["status"] != "ok"]
    for r in failed:
        print(f"failed: {r['point']}: {r['error']}", file=sys.stderr)
    print(f"table: {out / 'sweep.csv'} ({len(rows)} points, {len(failed)} failed)")
    return 1 if failed else 0


def config_name(target: str) -> str:
    from cosim import experiment

    path, scenario = experiment.locate(target)
    return scenario or path.stem


#: the papers `cosim reproduce` knows (cosim.papers.reproduce.PAPERS; a test keeps them equal)
PAPERS = {"000": "PMSM drive, switched DMPC (Fig. 5-7)", "001": "grid-tied cascaded H-bridge, hybrid FCS-MPC",
          "002": "two-level VSI with RL load, classical and fixed-frequency FCS-MPC (Tables II, III)",
          "003": "3L-NPC back-to-back PMSG, sphere decoder"}
PAPER_HELP = "; ".join(f"{k} ({v})" for k, v in PAPERS.items())


def cmd_show(args) -> int:
    from cosim import experiment
    from cosim.describe import render

    cfg = _load(args.config or DEFAULT_SCENARIO, args.set)
    try:
        sys.stdout.write(render(cfg, experiment.config_files(cfg)))
    finally:
        experiment.release(cfg)
    return 0


def cmd_reference(args) -> int:
    from cosim.reference import build_and_render

    text = build_and_render()
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text, encoding="utf-8")
        print(args.out)
    else:
        sys.stdout.write(text)
    return 0


def cmd_reproduce(args) -> int:
    from cosim.papers import reproduce

    out = out_folder(str(Path("runs") / f"reproduce-{args.paper}") if args.out is None else args.out)
    rows = reproduce.reproduce(args.paper, out, workers=args.workers, scheduler=args.scheduler)
    reproduce.print_table(rows)
    print(f"table: {out / 'table.md'}  {out / 'table.csv'}")
    return 0


def cmd_plot(args) -> int:
    from cosim import api
    from cosim.analysis import plots

    skipped: list[str] = []   # as cosim run: the plots that can be drawn are, the others say why
    for path in api.plot(args.run_dir, skipped):
        print(path)
    if skipped:
        _eprint(f"plots: not drawn: {plots.not_drawn(skipped)}")
    return 0


def _resolve_fmu(arg: str) -> Path:
    from fmus.builder import BUILTIN, ensure_built

    if arg in BUILTIN and not Path(arg).exists():
        return ensure_built(arg)[0]
    p = Path(arg)
    if not p.is_file():
        raise ConfigError(f"FMU not found: {arg}")
    return p


def cmd_inspect(args) -> int:
    from fmpy import read_model_description

    from cosim.engine import archive

    path = _resolve_fmu(args.fmu)
    try:
        archive.check(path)   # caps and member paths before fmpy reads it
        md = read_model_description(path, validate=False)
    except Exception as e:
        raise ConfigError(f"{path}: not a readable FMU: {e}") from None
    print(f"{md.modelName}  (FMI {md.fmiVersion}, {md.generationTool}, version {md.version})")
    if md.description:
        print(md.description)
    from cosim.experiment import _build_info

    build = _build_info(path) or {}
    py = build.get("python")
    if py:   # one of ours: the Python it embeds (fmus/loader.py)
        print(f"embeds Python {py.get('version')}: {py.get('libpython')}, site-packages {py.get('path')}; "
              + ("loads in a C/C++ host with nothing set" if build.get("c_host_loader")
                 else "a C/C++ host must preload libpython"))
    rows = [("name", "causality", "variability", "type", "unit", "start", "description")]
    for v in md.modelVariables:
        rows.append((v.name, v.causality or "", v.variability or "", v.type, v.unit or "",
                     "" if v.start is None else str(v.start), v.description or ""))
    widths = [max(len(r[i]) for r in rows) for i in range(6)]
    for j, r in enumerate(rows):
        print("  ".join(f"{c:{w}s}" for c, w in zip(r[:6], widths)) + "  " + r[6])
        if j == 0:
            print("  ".join("-" * w for w in widths) + "  " + "-" * 11)
    return 0


def cmd_compare(args) -> int:
    from cosim import experiment
    from cosim.interop import criteria

    name = Path(args.config).stem
    out = out_folder(args.out or str(Path("runs") / f"compare-{name}"))
    junit = out_file(args.junit, "--junit") if args.junit is not None else None
    if args.criteria is not None and not args.criteria.strip():
        raise ConfigError("expected a criteria file (TOML), got an empty name", key="--criteria")
    r = experiment.compare(args.config, args.plant, args.map, out, args.set,
                           plots=not args.no_plots, progress=Progress(name), junit=junit,
                           criteria=args.criteria)
    w = max([len(f["figure"]) for f in r["figures"]] + [6])
    print(f"{'figure':{w}s}  {'ours':>12s}  {'theirs':>12s}")
    for f in r["figures"]:
        th = "" if f["theirs"] is None else f"{f['theirs']:.6g}"
        print(f"{f['figure']:{w}s}  {f['ours']:12.6g}  {th:>12s}")
    wa, wb = r["wall_s"]
    if wa is not None and wb is not None:
        print(f"wall time: ours {wa:.2f} s, theirs {wb:.2f} s")
    n = len(r["differences"])
    print(f"largest trajectory differences (theirs in our units, over the whole run, the largest "
          f"relative to our peak first{f'; 8 of {n}, 15 in compare.md, all in compare.json' if n > 8 else ''}):")
    for d in r["differences"][:8]:
        print(f"  {d['ours']} vs {d['theirs']}: max {d['max_abs']:.3g} at {d['at_s']:.6g} s, "
              f"RMS {d['rms']:.3g}, {d['rows_differing']} rows differ")
    for n in r["notes"]:
        print(f"note: {n}")
    print("criteria" + (f" (from {r['criteria_file']})" if r["criteria_given"] else
                        " (none given: every figure within 5 % of ours)") + ":")
    wc = max([len(v["criterion"]) for v in r["criteria"]] + [9])
    for v in r["criteria"]:
        print(f"  {v['criterion']:{wc}s}  {criteria.describe(v)}")
    print(f"compare: {out / 'compare.md'}  {out / 'compare.json'}"
          + (f"  {r['plot']}" if r.get("plot") else "") + (f"  {junit}" if junit else ""))
    print(f"verdict: {r['verdict'].upper()}" + (f" ({'; '.join(r['why'])})" if r["why"] else ""))
    return 0 if r["verdict"] == criteria.PASS else 1


def cmd_export_osp(args) -> int:
    from cosim import api

    out = out_folder(args.out, "-o")
    path, notes = api.export_osp(_load(args.config, args.set), out, on_build=_Building())
    for note in notes:   # after the export: a failed one is its one line
        _eprint(f"note: {note}")
    print(path)
    return 0


def cmd_export_ssp(args) -> int:
    from cosim import experiment

    out = out_file(args.out)
    cfg = _load(args.config, args.set)
    cfg.limits = False   # nothing runs here: `cosim run SYSTEM.ssp` checks the limits
    try:
        path = experiment.export_ssp(cfg, out, on_build=_Building())
    finally:
        experiment.release(cfg)
    print(f"{path}: {len(cfg.fmus)} components, {len(cfg.connections)} connections, "
          f"stop time {cfg.t(cfg.stop):g} s")
    return 0


def cmd_validate(args) -> int:
    from cosim import api

    worst = 0
    for arg in args.fmus:
        p = Path(arg)
        if not p.is_file():
            _eprint(f"cosim validate: {arg}: no such file")
            worst = 2
            continue
        try:  # fmpy checks the XML; the archive (caps, member paths, a binary here) is ours
            problems = api.validate(p)
        except Exception as e:
            _eprint(f"cosim validate: {arg}: not an FMU ({e})")
            worst = 2
            continue
        if problems:
            print(f"{arg}: {len(problems)} problem(s)")
            for pr in problems:
                print(f"  - {pr}")
            worst = max(worst, 1)
        else:
            print(f"{arg}: no problems")
    return worst


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (exit 2) like every other bad input; the
    usage stays one ``--help`` away."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _wall_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected wall seconds > 0, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected wall seconds > 0, got {text!r}")
    return value


def parser() -> argparse.ArgumentParser:
    from cosim import __version__

    ap = _Parser(prog="cosim", description="FCS-MPC co-simulation: build FMUs, run experiments.")
    ap.add_argument("--version", action="version", version=f"cosim (fcsmpc-cosim) {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("build", help="build the built-in FMUs")
    p.add_argument("names", nargs="*", help="which FMUs (default: all)")
    p.add_argument("--out", help="output folder (default: the FMU cache cosim run uses)")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.add_argument("--fmi", type=_fmi_versions, default=(2,), metavar="2|3|2,3",
                   help="FMI version(s) to build: 2 (default), 3 (NAME_fmi3.fmu, pythonfmu3) or both")
    p.set_defaults(func=cmd_build)
    p = sub.add_parser("list", help="list scenarios and built-in FMUs")
    p.set_defaults(func=cmd_list)
    p = sub.add_parser("show", help="a scenario's or config's variables (values, units, comments), instances, "
                       "connections, events, record, figures and plots")
    p.add_argument("config", nargs="?", help=f"scenario name, CONFIG.toml or SYSTEM.ssp (default {DEFAULT_SCENARIO})")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="as for run: show the config with these overrides")
    p.set_defaults(func=cmd_show)
    p = sub.add_parser("run", help="run a scenario or a config file")
    p.add_argument("config", nargs="?", help=f"scenario name, CONFIG.toml or SYSTEM.ssp (default {DEFAULT_SCENARIO})")
    p.add_argument("--out", help="results folder (default runs/NAME)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a scenario variable, else instance.variable (a start value)")
    p.add_argument("--timeout", type=_wall_seconds, metavar="SECONDS",
                   help="end the run as 'timeout' after this much wall time (default: the config's timeout, else none)")
    p.add_argument("--overwrite", action="store_true",
                   help="empty an --out folder that holds files no run wrote (an earlier run's are replaced anyway)")
    p.add_argument("--strict", action="store_true",
                   help="notices (undriven inputs, steps longer than the run, ...) are errors (exit 2 before the run)")
    p.add_argument("--no-limits", action="store_true",
                   help="run even beyond 1e9 FMU steps or 10 GB of results (refused by default)")
    p.add_argument("--fmi", type=_fmi_version, default=2, metavar="2|3",
                   help="run the built-in FMUs as FMI 2.0 (default) or FMI 3.0 builds")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("sweep", help="run a grid of co-simulations on Dask, one table of all")
    p.add_argument("config", metavar="CONFIG|SCENARIO")
    p.add_argument("--grid", action="append", default=[], metavar="NAME=v1,v2,...",
                   help="an axis of the Cartesian product (a scenario variable or instance.variable)")
    p.add_argument("--zip", action="append", default=[], metavar="NAME=v1,v2,...",
                   help="axes that vary together (same number of values)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a fixed override of every point, as for run (not also an axis)")
    p.add_argument("--workers", type=int,
                   help="local worker processes (default and at most: one per core, one per point to run)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--out", help="output folder (default runs/sweep-NAME)")
    p.add_argument("--plots", action="store_true", help="draw each point's plots too")
    p.set_defaults(func=cmd_sweep)
    p = sub.add_parser("reproduce", help="run a paper's cases and print our table beside the paper's")
    p.add_argument("paper", help=f"paper key: {PAPER_HELP}")
    p.add_argument("--out", help="output folder (default runs/reproduce-PAPER)")
    p.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler")
    p.set_defaults(func=cmd_reproduce)
    p = sub.add_parser("plot", help="redraw a run's plots from its saved results (a sweep folder: sweep.png)")
    p.add_argument("run_dir", metavar="RUN_DIR|SWEEP_DIR")
    p.set_defaults(func=cmd_plot)
    p = sub.add_parser("inspect", help="print an FMU's interface table")
    p.add_argument("fmu", help="an .fmu file or a built-in FMU name")
    p.set_defaults(func=cmd_inspect)
    p = sub.add_parser("reference", help="the interface reference of every built-in FMU, as Markdown "
                       "(docs/fmus.md)")
    p.add_argument("-o", "--out", metavar="FILE.md", help="write it here (default: print it)")
    p.set_defaults(func=cmd_reference)
    p = sub.add_parser("validate", help="print fmpy's validation problems of FMUs")
    p.add_argument("fmus", nargs="+", metavar="FMU")
    p.set_defaults(func=cmd_validate)
    p = sub.add_parser("export-osp", help="write an OspSystemStructure.xml (and the FMUs) for libcosim")
    p.add_argument("config", metavar="CONFIG|SCENARIO")
    p.add_argument("-o", "--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a scenario variable, else instance.variable (a start value)")
    p.set_defaults(func=cmd_export_osp)
    p = sub.add_parser("export-ssp", help="write an SSP 1.0 archive (SystemStructure.ssd and the FMUs); "
                       "cosim run reads it back")
    p.add_argument("config", metavar="CONFIG|SCENARIO")
    p.add_argument("-o", "--out", required=True, metavar="SYSTEM.ssp", help="the archive to write")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a scenario variable, else instance.variable (a start value)")
    p.set_defaults(func=cmd_export_ssp)
    p = sub.add_parser("compare", help="run a scenario with our plant and with another FMU "
                       "(through a map file), the controller unchanged; the map's criteria judged "
                       "(exit 0 pass, 1 fail, 2 bad input), figures and trajectories side by side")
    p.add_argument("config", metavar="SCENARIO", help="scenario name or CONFIG.toml")
    p.add_argument("--plant", required=True, metavar="PATH.fmu", help="the FMU replacing our plant")
    p.add_argument("--map", required=True, metavar="MAP.toml",
                   help="how its variables correspond to ours (see cosim.interop.compare)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--out", help="results folder (default runs/compare-NAME)")
    p.add_argument("--criteria", metavar="FILE.toml",
                   help="acceptance criteria from this file's [criteria] table, in place of the map's")
    p.add_argument("--junit", metavar="FILE.xml",
                   help="also write the verdicts as a JUnit XML report (a test case per criterion)")
    p.add_argument("--no-plots", action="store_true")
    p.set_defaults(func=cmd_compare)
    return ap


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as e:
        _eprint(f"cosim {args.command}: error: {e}")
        return 2
    except RunEnded as e:  # crashed or timeout: run.json says where
        _eprint(f"cosim {args.command}: run {e.status}: {e}")
        return 1
    except CosimError as e:
        _eprint(f"cosim {args.command}: run failed: {e}")
        return 1
    except OSError as e:  # the machine refused: a full disk, a read-only or forbidden folder
        _eprint(f"cosim {args.command}: error: {os_error_text(e)} (an environment fault, not the config)")
        return 1
    except KeyboardInterrupt:
        _eprint(f"cosim {args.command}: interrupted")
        return 130


def entry() -> None:
    """The ``cosim`` command: :func:`main`, then exit without finalising the interpreter.

    pythonfmu 0.7.0 FMUs embed the interpreter they run in; their libraries' exit-time
    clean-up can corrupt the heap of a Python host once the run is over ("corrupted
    double-linked list", exit status 134 in about half the runs of npc-startup on this
    machine; PythonFMU issue #228). Every file is closed by then: flush and leave.
    """
    status = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


if __name__ == "__main__":
    entry()
