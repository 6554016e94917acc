"""Parameter sweeps on Dask: many full co-simulations, one table, resumable, any cluster.

A sweep is a list of points, each a config (a built-in scenario or a TOML file) with its
``--set`` overrides. :func:`grid_points` makes the Cartesian product of ``--grid`` axes
(``--zip`` axes vary together, as one more axis), each point with the fixed ``--set``
overrides first (a name both fixed and swept is a ConfigError); ``cosim reproduce`` builds
its own list. :func:`run_points` runs them on Dask (``dask.distributed``):

- a local cluster by default, one single-threaded worker process per core, or an existing
  cluster (``scheduler="tcp://host:8786"``) with no other change. ``workers`` is capped at
  the points to run and the cores (saying so on stderr when it was asked for). Workers need
  this package installed, not a shared filesystem: a point runs in a temporary folder on
  its worker and its files come back to the client, which writes them under
  ``out/points/<id>/``.
- a config file travels as text, loaded on the worker as if it were where it is on the
  client. An FMU given by path (relative paths are relative to the config file, as for
  ``cosim run``) is resolved and hashed on the client. A local cluster shares the client's
  filesystem, so the worker is given the FMU's absolute path; an existing cluster
  (``scheduler``) is not assumed to, so the FMU's bytes are scattered to it (once per
  file and sweep) and each point writes them into its temporary folder (``run.json``
  names that copy).
- FMUs are built once per worker environment, before its first point (a worker plugin),
  into that environment's FMU folder; builds are atomic and locked, so concurrent workers
  neither race nor build twice.
- the costliest points go first (``priority`` = estimated FMU steps, edges of a modulator
  included: :func:`estimate_cost`, times the point's ``weight`` for what the estimate cannot
  see, such as a controller's search effort), so a long point does not start last on an idle
  cluster.
- a point is complete when its ``done.json`` exists (written last, atomically) with the
  point's key: a hash of the config text, the overrides, the cores' sources and every FMU
  (a built-in one by its build hash, :func:`fmus.builder.build_hash`: its cores and
  wrapper, what its build is made of; one given by path by the SHA-256 of the file).
  done.json also records the SHA-256 of every file the point wrote (``results.csv``,
  ``run.json``, plots, logs) and a digest of its own content (figures included). A rerun
  skips a point only if its key matches and done.json and the files are intact; any other
  point with a done.json is computed again, with one line on stderr saying why (an FMU
  changed, a file truncated, done.json edited, ...). This guards against accidents, not
  forgery: a digest can be recomputed. A failed point writes ``failed.json`` with its
  error, does not stop the others, and is retried on a rerun.
- the table (``sweep.csv``; rows in point order, parameters, status, error, metrics) is
  the same whatever the number of workers, but for the timing column ``wall_s``.
- the local cluster's scheduler serves HTTP on a free loopback port, no dashboard: no
  "Port 8787 is already in use" warning while another cluster runs.
"""
from __future__ import annotations

import atexit
import contextlib
import csv
import hashlib
import itertools
import json
import os
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from cosim import experiment
from cosim.engine import config
from cosim.engine.errors import ConfigError

DONE, FAILED = "done.json", "failed.json"


@dataclass
class Point:
    index: int
    config: str                  # scenario name or config path, as given
    sets: list[str]
    params: dict = field(default_factory=dict)
    label: str = ""
    weight: float = 1.0          # cost per FMU step relative to the estimate (a costly controller)

    @property
    def id(self) -> str:
        return f"p{self.index:04d}"


def _axis(spec: str, flag: str) -> tuple[str, list]:
    if "=" not in spec:
        raise ConfigError(f"{flag} expects NAME=v1,v2,..., got {spec!r}", key=flag)
    name, values = spec.split("=", 1)
    items = [v.strip() for v in values.split(",") if v.strip()]
    if not name.strip() or not items:
        raise ConfigError(f"{flag} expects NAME=v1,v2,..., got {spec!r}", key=flag)
    return name.strip(), items


def _set_name(spec: str) -> str:
    if "=" not in spec or not spec.split("=", 1)[0].strip():
        raise ConfigError(f"--set expects NAME=VALUE, got {spec!r}", key="--set")
    return spec.split("=", 1)[0].strip()


def grid_points(cfg_name: str, grid: list[str], zips: list[str] | None = None,
                sets: list[str] | None = None) -> list[Point]:
    """The Cartesian product of the ``grid`` axes and the ``zips`` axes (varying together),
    each point with the fixed overrides ``sets`` (``--set NAME=VALUE``) first.

    Every point is validated (:func:`check_points`: loaded and checked against the model
    descriptions) before anything runs or is written: a bad name, value or run size is a
    ConfigError naming the point and its overrides. A name both swept and ``--set`` is a
    ConfigError.
    """
    axes = [_axis(g, "--grid") for g in grid]
    zipped = [_axis(z, "--zip") for z in (zips or [])]
    fixed = list(sets or [])
    if zipped:
        n = {len(v) for _, v in zipped}
        if len(n) != 1:
            raise ConfigError("--zip axes must have the same number of values, got "
                              + ", ".join(f"{k}: {len(v)}" for k, v in zipped), key="--zip")
    names = [k for k, _ in axes] + [k for k, _ in zipped]
    if len(set(names)) != len(names):
        raise ConfigError(f"a name is swept twice: {', '.join(names)}", key="--grid")
    for s in fixed:
        if _set_name(s) in names:
            raise ConfigError(f"--set {s}: {_set_name(s)} is also a sweep axis (--grid/--zip); "
                              "give it one way only", key="--set")
    zip_rows = list(zip(*[v for _, v in zipped])) if zipped else [()]
    points = []
    for combo in itertools.product(*[v for _, v in axes], zip_rows):
        values = list(combo[:-1]) + list(combo[-1])
        swept = [f"{k}={v}" for k, v in zip(names, values)]
        points.append(Point(len(points), cfg_name, fixed + swept,
                            dict(zip(names, (config.parse_value(v) for v in values)))))
    check_points(points)
    return points


def _model_descriptions(cfg, cache: dict) -> dict:
    """Instance name -> model description of every FMU of ``cfg``, as
    :func:`cosim.experiment.prepare` reads them (built-in FMUs built if missing or stale,
    each archive checked), but each built-in FMU and each FMU file once per ``cache``."""
    from cosim.engine import archive
    from fmus.builder import ensure_built

    mds = {}
    for i, spec in enumerate(cfg.fmus):
        if spec.builtin:
            if ("builtin", spec.builtin) not in cache:
                cache[("builtin", spec.builtin)] = ensure_built(spec.builtin)[0]
            spec.path = cache[("builtin", spec.builtin)]
        path = Path(spec.path).resolve()
        if path not in cache:
            try:
                cache[path] = archive.read_checked(path)
            except ValueError as e:
                raise ConfigError(str(e), cfg.file, f"fmus[{i}].fmu") from None
        mds[spec.name] = cache[path]
    return mds


def check_points(points: list[Point], cache: dict | None = None) -> dict:
    """Every point's config loaded and checked against the model descriptions (names,
    types, causalities, plots and figures, the run-size limits: :func:`cosim.experiment.check`),
    each FMU read once; a ConfigError naming the point and its overrides at the first bad
    one. Returns point id -> (Config, model descriptions). Nothing is written (but the FMU
    folder, where a built-in FMU is missing or stale)."""
    cache = {} if cache is None else cache
    out = {}
    for p in points:
        try:
            cfg = experiment.load(p.config, p.sets)
            mds = _model_descriptions(cfg, cache)
            experiment.check(cfg, mds)
        except ConfigError as e:
            raise ConfigError(f"point {p.id} ({' '.join(p.sets) or 'no overrides'}): {e}") from None
        out[p.id] = (cfg, mds)
    return out


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@dataclass
class _Inputs:
    """What a point's result depends on, read on the client: the config (file, text, scenario),
    its overrides and every FMU (a built-in one by its build hash, one given by path by the
    SHA-256 of its file, found where the config file says: relative to the config file)."""
    name: str                    # the config as given (scenario name or path)
    file: str | None             # the config file, absolute (None: a scenario name shipped by name)
    text: str                    # the config file's text
    scenario: str | None
    sets: list[str]
    fmus: dict                   # instance -> {"builtin": name, "hash": ...} or {"path": abs, "hash": sha256}
    paths: dict                  # fmus[i] index -> absolute path of an FMU given by path
    core: str = ""               # fmus.builder.core_hash(), read once per sweep ("" : read it now)

    def key(self) -> str:
        from fmus.builder import core_hash

        parts = [self.name, self.text, *self.sets, self.core or core_hash(),
                 *(f"{n}:{f.get('builtin') or ''}:{f['hash']}" for n, f in sorted(self.fmus.items()))]
        return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:16]

    def summary(self) -> dict:
        """Recorded in done.json, to say what changed when a point is computed again."""
        return {"config": hashlib.sha256(self.text.encode()).hexdigest(), "sets": self.sets,
                "fmus": self.fmus}


def _inputs(point: Point, hashes: dict | None = None, cfg=None) -> _Inputs:
    """``hashes``: a memo for one sweep (the FMU files', the cores', each built-in's)."""
    from fmus.builder import build_hash, core_hash

    hashes = {} if hashes is None else hashes
    if "core" not in hashes:
        hashes["core"] = core_hash()
    path, scenario = experiment.locate(point.config)
    if path.suffix == ".ssp":
        raise ConfigError(f"{point.config}: a sweep takes a TOML config or a scenario name, not an SSP "
                          "archive (run `cosim run` on the archive, or sweep the config it came from)")
    cfg = cfg if cfg is not None else experiment.load(point.config, point.sets)
    fmus, paths = {}, {}
    for i, spec in enumerate(cfg.fmus):
        if spec.builtin:
            if ("build", spec.builtin) not in hashes:
                hashes[("build", spec.builtin)] = build_hash(spec.builtin)
            fmus[spec.name] = {"builtin": spec.builtin, "hash": hashes[("build", spec.builtin)]}
            continue
        fmu = Path(spec.path).resolve()
        if fmu not in hashes:
            try:
                hashes[fmu] = _sha256_file(fmu)
            except OSError as e:
                raise ConfigError(f"cannot read the FMU: {e}", cfg.file, f"fmus[{i}].fmu") from None
        fmus[spec.name] = {"path": str(fmu), "hash": hashes[fmu]}
        paths[i] = fmu
    file = None if scenario and not paths else str(path.resolve())
    if ("text", path) not in hashes:   # one read of the config (and what it extends) per sweep
        hashes[("text", path)] = _text(path)
    return _Inputs(point.config, file, hashes[("text", path)], scenario, list(point.sets), fmus, paths,
                   hashes["core"])


def _text(path: Path) -> str:
    """The config's text; for one that extends others, the merged config as TOML (what a
    worker loads, and what the point's key covers: a change in an extended file too)."""
    import tomlkit

    from cosim.engine import config

    raw, files = config.read_chain(path, experiment.extended)
    return path.read_text() if len(files) == 1 else tomlkit.dumps(raw)


def point_key(point: Point) -> str:
    """The point's done-key: a hash of the config text, the overrides, the cores' sources and
    every FMU (built-in: its build hash; by path: the SHA-256 of the file)."""
    return _inputs(point).key()


def estimate_cost(point: Point, cache: dict | None = None) -> int:
    """Estimated FMU steps of a point: a scheduling priority, not a promise.

    Every FMU counts its grid steps. An FMU exposing ``nextEventTime`` (a modulator) is
    taken to switch each of its Integer outputs twice per sample of the FMUs feeding it,
    and each such edge costs one sub-step of every FMU stepped with it.
    """

    cfg = experiment.load(point.config, point.sets)
    return _cost(cfg, _model_descriptions(cfg, {} if cache is None else cache))


def _cost(cfg, mds: dict) -> int:
    """:func:`estimate_cost` of a loaded config and its model descriptions."""
    cost = sum(cfg.stop // spec.step for spec in cfg.fmus)
    for spec in cfg.fmus:
        md = mds[spec.name]
        if not any(v.name == "nextEventTime" for v in md.modelVariables):
            continue
        feeders = [cfg.fmu(c.src[0]).step for c in cfg.connections if c.dst[0] == spec.name]
        sample = min(feeders) if feeders else spec.step
        n_out = sum(1 for v in md.modelVariables if v.causality == "output" and v.type == "Integer")
        stepped_with = sum(1 for s in cfg.fmus if s.step == spec.step)
        cost += 2 * max(n_out, 1) * (cfg.stop // sample) * stepped_with
    return int(cost)


# -- the worker side ---------------------------------------------------------------------
def run_point(name: str, text: str | None, sets: list[str], plots: bool, file: str | None = None,
              scenario: str | None = None, fmus: list | None = None, blobs: list | None = None) -> dict:
    """Run one point in a temporary folder; return its status, metrics and files.

    ``text is None``: ``name`` is a built-in scenario, loaded by name (the package is
    installed on the worker). Otherwise ``text`` is the config file's text (``file`` its
    absolute path on the client, for messages), loaded as if it were there; ``fmus`` lists
    the FMUs given by path as ``(index in [[fmus]], absolute path on the client, file name,
    SHA-256)``: each ``fmu`` entry is replaced by that absolute path (a worker sharing the
    client's filesystem; the point fails if the file no longer has that hash), or, with
    ``blobs`` (the files' bytes, in the same order), by a copy of the bytes written into the
    point's folder (a worker that does not).
    """
    import tomllib

    from cosim.engine.errors import CosimError, RunEnded

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="cosim_point_") as tmp:
        tmp = Path(tmp)
        out = tmp / "out"
        result = {"status": "ok", "error": None, "metrics": {}}
        try:
            if text is None:
                cfg = experiment.load(name, sets)
            else:
                raw = tomllib.loads(text)
                where = file or name
                for j, (index, path, filename, digest) in enumerate(fmus or []):
                    if blobs:
                        local = tmp / "fmus" / str(index) / filename
                        local.parent.mkdir(parents=True)
                        local.write_bytes(blobs[j])
                        path = str(local)
                    elif not Path(path).is_file() or _sha256_file(Path(path)) != digest:
                        raise ConfigError(f"{path} changed or went away since the sweep hashed it "
                                          "(a rerun computes the point with the new file)",
                                          where, f"fmus[{index}].fmu")
                    raw["fmus"][index]["fmu"] = path
                cfg = experiment.from_dict(raw, where, sets, Path(where).parent)
                cfg.scenario = scenario
            info = experiment.run(cfg, out, plots=plots)
            result["metrics"] = info["metrics"]
        except CosimError as e:  # failed, or crashed / timeout
            result.update(status=e.status if isinstance(e, RunEnded) else "failed", error=str(e))
        except Exception as e:  # a point must never take the sweep down
            result.update(status="failed", error=f"{type(e).__name__}: {e}\n{traceback.format_exc()}")
        result["files"] = {p.name: p.read_bytes() for p in out.glob("*") if p.is_file()} if out.exists() else {}
    result["wall_s"] = time.perf_counter() - t0
    return result


from distributed import WorkerPlugin  # noqa: E402  (dask is only needed for sweeps)


def _leave_without_finalising() -> None:
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


class BuildFmus(WorkerPlugin):
    """Dask worker plugin: build the built-in FMUs once, when the worker starts."""

    name = "fcsmpc-build-fmus"

    def __init__(self, plots: bool = True):
        self.plots = plots

    def setup(self, worker=None):
        from fmus.builder import build_all

        # a worker that ran pythonfmu FMUs must not finalise its interpreter (see
        # cosim.cli.entry): registered first, this runs last of the exit handlers and
        # leaves before the FMUs' clean-up ("free(): corrupted unsorted chunks" otherwise)
        atexit.register(_leave_without_finalising)
        build_all()
        import cosim.experiment  # noqa: F401  (warm the worker: fmpy, numpy load once)
        if self.plots:   # matplotlib only where plots are drawn
            import cosim.analysis.plots  # noqa: F401


_SHARED: dict | None = None   # inside shared_cluster(): worker count -> (client, cluster)


@contextlib.contextmanager
def shared_cluster():
    """Inside this block, local sweeps share the Dask clusters started by the first that
    needed them (a sweep runs on a kept cluster with as many workers as it wants, or on a
    larger one when it has no more points than that, else starts one), all closed at the
    block's end, so stages that follow each other (``cosim reproduce``'s cases and
    follow-ups) pay the start once. Nested blocks share the outermost one's."""
    global _SHARED
    if _SHARED is not None:
        yield
        return
    _SHARED = {}
    try:
        yield
    finally:
        kept, _SHARED = _SHARED, None
        for client, cluster in kept.values():
            client.close()
            cluster.close()


# -- the client side ---------------------------------------------------------------------
class SweepProgress:
    """Points done/total, failures, elapsed and estimate: a bar on a terminal, lines otherwise."""

    def __init__(self, total: int, skipped: int, stream=None):
        self.total, self.skipped, self.stream = total, skipped, stream or sys.stderr
        self.tty = self.stream.isatty()
        self.t0 = time.perf_counter()
        self.done = self.failed = 0
        self._last_line = 0.0

    def update(self, ok: bool, label: str):
        self.done += 1
        self.failed += 0 if ok else 1
        todo = self.total - self.skipped
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / self.done * (todo - self.done)
        text = (f"{self.skipped + self.done}/{self.total} points"
                f"{f' ({self.skipped} skipped)' if self.skipped else ''}, {self.failed} failed, "
                f"elapsed {elapsed:.1f} s, eta {eta:.1f} s")
        if self.tty:
            bar = "#" * int(30 * (self.skipped + self.done) / self.total)
            self.stream.write(f"\rsweep [{bar:<30}] {text}")
            if self.done == todo:
                self.stream.write("\n")
        else:
            self.stream.write(f"sweep: {text}{'' if ok else f' (failed: {label})'}\n")
        self.stream.flush()


def _digest(record: dict) -> str:
    """SHA-256 of a done.json record (as JSON reads it back) without its ``digest`` field."""
    body = {k: v for k, v in record.items() if k != "digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _write_point(folder: Path, point: Point, key: str, result: dict, inputs: dict | None = None) -> None:
    """Write a point's files into ``folder``, its ``done.json`` (or ``failed.json``) last.

    Where the disk refuses a file (full, read-only): the partly written file is removed
    (which also frees its blocks), a small ``failed.json`` is written saying which file and
    why (a rerun computes the point again) and the OSError is raised naming that file: the
    sweep ends there (exit 1). If the folder cannot take even that ``failed.json`` (or
    cannot be made), what was written stays with neither ``done.json`` nor ``failed.json``:
    a rerun computes the point again all the same, since only a ``done.json`` makes a point
    complete. ``run.json`` is written after the other files, so a refused ``results.csv``
    leaves no ``run.json`` of this attempt saying ``ok``."""
    folder.mkdir(parents=True, exist_ok=True)
    for marker in (DONE, FAILED):  # the point is incomplete while its files are replaced
        if (folder / marker).exists():
            (folder / marker).unlink()
    files = result.get("files", {})
    written: dict[str, str] = {}
    for name in sorted(files, key=lambda n: (n == "run.json", n)):
        try:
            (folder / name).write_bytes(files[name])
        except OSError as e:
            _refused(folder, point, key, folder / name, e, written)
        written[name] = hashlib.sha256(files[name]).hexdigest()
    record = {"point": point.id, "config": point.config, "sets": point.sets, "params": point.params,
              "key": key, "inputs": inputs, "status": result["status"], "error": result["error"],
              "metrics": result["metrics"], "wall_s": result["wall_s"],
              "files": dict(sorted(written.items()))}
    record = json.loads(json.dumps(record, default=str))  # as a reader will see it
    record["digest"] = _digest(record)
    marker = DONE if result["status"] == "ok" else FAILED
    part = folder / f".{marker}.part"
    try:
        part.write_text(json.dumps(record, indent=1) + "\n")
        os.replace(part, folder / marker)  # written last: the point is complete only now
    except OSError as e:
        _refused(folder, point, key, part, e, written, report=folder / marker)


def _refused(folder: Path, point: Point, key: str, path: Path, error: OSError, written: dict,
             report: Path | None = None) -> None:
    """The disk refused ``path`` (``report``: the name to give, when ``path`` is a
    temporary file): remove it, leave a small failed.json if the folder takes it, and raise
    the OSError naming the file."""
    report = report or path
    text = f"{error.strerror or error}: {report}"
    path.unlink(missing_ok=True)
    record = {"point": point.id, "config": point.config, "sets": point.sets, "key": key,
              "status": "failed", "error": f"{text} (an environment fault, not the config)",
              "files": dict(sorted(written.items()))}
    part = folder / f".{FAILED}.part"
    try:
        part.write_text(json.dumps(record, default=str) + "\n")
        os.replace(part, folder / FAILED)
    except OSError:
        try:
            part.unlink(missing_ok=True)
        except OSError:
            pass
    raise OSError(error.errno, error.strerror or str(error), str(report)) from None


def _changed(old: dict | None, new: dict) -> str:
    """What differs between the inputs recorded in done.json and the current ones."""
    if not isinstance(old, dict):
        return "its inputs changed (config, overrides, FMUs or the cores' sources)"
    what = []
    if old.get("config") != new["config"]:
        what.append("the config file changed")
    if old.get("sets") != new["sets"]:
        what.append("the overrides changed")
    ofmus = old.get("fmus") if isinstance(old.get("fmus"), dict) else {}
    for name, f in new["fmus"].items():
        o = ofmus.get(name) if isinstance(ofmus.get(name), dict) else None
        if o is not None and o.get("builtin") == f.get("builtin") and o.get("hash") == f["hash"]:
            continue  # the same FMU (if by path, perhaps moved with its tree)
        if o is None or o.get("builtin") != f.get("builtin"):
            what.append(f"FMU {name} is {f.get('builtin') or f['path']} now"
                        + (f" (was {o.get('builtin') or o.get('path')})" if o else ""))
        elif f.get("builtin"):
            what.append(f"the sources of built-in FMU {f['builtin']} ({name}) changed")
        else:
            what.append(f"FMU {name} ({f['path']}) changed (SHA-256 {str(o.get('hash'))[:12]} -> {f['hash'][:12]})")
    return ", ".join(what) or "the cores' sources or the config's name as given changed"


def _complete(folder: Path, key: str, inputs: dict | None = None) -> tuple[dict | None, str | None]:
    """(the point's done.json record, None) if it is complete and intact for ``key``, else
    (None, why it must be computed again; None if it never completed)."""
    try:
        text = (folder / DONE).read_text()
    except FileNotFoundError:
        return None, None
    except OSError as e:
        return None, f"done.json cannot be read ({e})"
    try:
        record = json.loads(text)
    except ValueError:
        return None, "done.json is not JSON"
    if not isinstance(record, dict) or not isinstance(record.get("files"), dict) or "digest" not in record:
        return None, "done.json records no hashes of the point's files (written by an older version)"
    if record["digest"] != _digest(record):
        return None, "done.json was edited after the point completed (its digest does not match)"
    if record.get("key") != key:
        return None, _changed(record.get("inputs"), inputs) if inputs else "its key changed"
    for name, digest in record["files"].items():
        path = folder / name
        if not path.is_file():
            return None, f"{name} is missing"
        if _sha256_file(path) != digest:
            return None, f"{name} does not match the hash recorded in done.json"
    return record, None


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def worker_count(requested: int | None, points: int) -> int:
    """Local worker processes for ``points`` points to run: ``requested`` (default one per
    core), at most one per point and one per core."""
    return max(1, min(requested or _cores(), points, _cores()))


def scheduler_address(scheduler: str) -> str:
    """``--scheduler`` as given, if it is a Dask address with a host and a port
    (``tcp://host:8786``, ``host:8786``, ``tls://...``); a ConfigError naming --scheduler
    if not. Whether anything listens there is found out by connecting."""
    from distributed.comm import get_address_host_port

    why = None
    try:
        host, port = get_address_host_port(scheduler)
        if not host or any(c.isspace() for c in host):
            why = "no host name in it" if not host else f"{host!r} is not a host name"
        elif not 0 < port < 65536:
            why = f"port {port} is outside 1..65535"
    except (ValueError, TypeError) as e:
        why = str(e)
    if why:
        raise ConfigError(f"expected a Dask scheduler address such as tcp://host:8786, got {scheduler!r} "
                          f"({why})", key="--scheduler")
    return scheduler


def _client(workers: int, scheduler: str | None):
    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler), None
        except OSError as e:  # nobody answers there (a timeout), or the host is unknown
            raise OSError(f"cannot connect to the Dask scheduler at {scheduler} (--scheduler): "
                          f"{e}") from None
    # The scheduler always serves HTTP (health and metrics routes) even without a dashboard,
    # on dashboard_address or else on port 8787 (distributed.node.start_http_server's
    # default_port), and warns "Port 8787 is already in use" when another cluster holds
    # it. Any free port on the loopback: no warning, nothing exposed; no dashboard.
    # Workers that are not daemon processes may have children: each run's master then starts
    # as a fork of the worker's fork server (cosim.engine.supervise), not a new interpreter
    with dask.config.set({"distributed.worker.daemon": False}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, worker_dashboard_address=None,
                               scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"})
    return Client(cluster), cluster


def run_points(points: list[Point], out: Path, workers: int | None = None,
               scheduler: str | None = None, plots: bool = False, progress: bool = True,
               stream=None, title: str | None = None, sweep_plot: bool = True) -> list[dict]:
    """Run ``points`` (skipping complete ones) and write ``out/sweep.csv``; return the rows.

    Before anything is written under ``out``: every point is checked
    (:func:`check_points`), ``scheduler`` must be an address (:func:`scheduler_address`)
    and the cluster must be connected; ``title`` (a line for ``stream``) is printed only
    then. An OSError (a full disk, a read-only folder) ends the sweep naming the file
    (:func:`_write_point` says what a point's folder keeps)."""
    from dask.distributed import as_completed

    from fmus.builder import build_all

    out = Path(out)
    stream = stream or sys.stderr
    if scheduler:
        scheduler_address(scheduler)
    cache: dict = {}
    checked = check_points(points, cache)
    hashes: dict = {}
    inputs = {p.id: _inputs(p, hashes, checked[p.id][0]) for p in points}
    keys = {p.id: inputs[p.id].key() for p in points}
    records: dict[str, dict] = {}
    todo, again = [], []
    for p in points:
        rec, why = _complete(out / "points" / p.id, keys[p.id], inputs[p.id].summary())
        if rec is not None:
            records[p.id] = rec
        else:
            todo.append(p)
            if why:
                again.append(f"sweep: {p.id} computed again: {why}")
    if not todo:
        if title:
            print(title, file=stream, flush=True)
        if progress:
            print(f"sweep: all {len(points)} points complete in {out}: nothing to run", file=stream)
    else:
        n = None
        notes = []
        if scheduler and workers is not None:
            notes.append(f"sweep: --workers {workers} ignored: the cluster at {scheduler} has its own workers")
        if not scheduler:
            build_all()  # the local workers share this machine's FMU folder: build it once here
            n = worker_count(workers, len(todo))
            if workers is not None and n < workers:
                notes.append(f"sweep: --workers {workers} capped to {n} ({len(todo)} point(s) to run, "
                             f"{_cores()} core(s))")
        priority = {p.id: int(_cost(*checked[p.id]) * p.weight) for p in todo}
        shared = _SHARED is not None and not scheduler
        # a kept cluster with n workers serves, or a larger one when this stage has no more
        # than n points (so no more than n run at once: --workers stays a limit)
        kept = (n if n in _SHARED else min((k for k in _SHARED if k > n and len(todo) <= n), default=None)) \
            if shared else None
        fresh = kept is None
        if fresh:
            client, cluster = _client(n, scheduler)
            if shared:
                _SHARED[n] = (client, cluster)
        else:
            client, cluster = _SHARED[kept]
        try:
            (out / "points").mkdir(parents=True, exist_ok=True)  # only now: the sweep can start
            for line in ([title] if title else []) + again + notes:
                print(line, file=stream, flush=True)
            bar = SweepProgress(len(points), len(points) - len(todo), stream) if progress else None
            if fresh:
                client.register_plugin(BuildFmus(plots))
            blobs: dict = {}  # a remote cluster gets the bytes of FMUs given by path, once each
            futures = {}
            for p in sorted(todo, key=lambda p: -priority[p.id]):
                inp = inputs[p.id]
                fmus = [(i, str(path), path.name, hashes[path]) for i, path in sorted(inp.paths.items())]
                if scheduler:
                    for i, path, _, digest in fmus:
                        if path not in blobs:
                            data = Path(path).read_bytes()
                            if hashlib.sha256(data).hexdigest() != digest:
                                raise ConfigError(f"{path} changed while the sweep started; run it again",
                                                  inp.file, f"fmus[{i}].fmu")
                            blobs[path] = client.scatter(data)
                f = client.submit(run_point, inp.scenario if inp.file is None else inp.name,
                                  None if inp.file is None else inp.text, p.sets, plots,
                                  inp.file, inp.scenario, fmus,
                                  [blobs[path] for _, path, _, _ in fmus] if scheduler else None,
                                  key=f"{p.id}-{keys[p.id]}", priority=priority[p.id], pure=False)
                futures[f] = p
            for f in as_completed(futures):
                p = futures[f]
                result = f.result()
                _write_point(out / "points" / p.id, p, keys[p.id], result, inputs[p.id].summary())
                records[p.id] = {"params": p.params, "status": result["status"], "error": result["error"],
                                 "metrics": result["metrics"], "wall_s": result["wall_s"]}
                if bar:
                    bar.update(result["status"] == "ok", f"{p.id} {' '.join(p.sets)}: "
                               f"{(result['error'] or '').splitlines()[0] if result['error'] else ''}")
        finally:
            if not shared:
                client.close()
                if cluster is not None:
                    cluster.close()
    rows = [_row(p, records[p.id]) for p in points]
    out.mkdir(parents=True, exist_ok=True)
    write_table(out / "sweep.csv", rows)
    if sweep_plot:
        from cosim.analysis import plots as sweep_plots

        axes = list(dict.fromkeys(k for p in points for k in p.params))
        units = checked[points[0].id][0].units if points else {}
        drawn = sweep_plots.draw_sweep(out, rows, axes, units)
        if isinstance(drawn, str):
            print(f"sweep: sweep.png not drawn: {drawn}", file=stream)
    return rows


def _row(p: Point, rec: dict) -> dict:
    row = {"point": p.id, **{k: p.params.get(k) for k in p.params}, "status": rec["status"],
           "error": (rec.get("error") or "").splitlines()[0] if rec.get("error") else ""}
    for k, v in sorted((rec.get("metrics") or {}).items()):
        if k in ("window_s", "metric_errors", "wall_s"):
            continue
        row[k] = v
    row["wall_s"] = rec.get("wall_s")
    return row


def write_table(path: Path, rows: list[dict]) -> None:
    """One CSV of every point: the union of the columns, in first-seen order (wall_s last)."""
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols and k != "wall_s":
                cols.append(k)
    cols.append("wall_s")
    try:
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(cols)
            for r in rows:
                w.writerow(["" if r.get(c) is None else (repr(r[c]) if isinstance(r.get(c), float) else r[c])
                            for c in cols])
    except OSError as e:  # a full disk refuses the writes, not the open: name the file
        if e.filename:
            raise
        raise OSError(e.errno, e.strerror or str(e), str(path)) from None
