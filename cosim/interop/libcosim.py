"""Run an OSP system structure (or an SSP) in libcosim, in a subprocess, and read back its
time series: an independent master to check ours against.

:func:`run_libcosim` starts ``python -m cosim.interop.libcosim`` (the same interpreter), which
loads the system with libcosimpy 0.0.6 (libcosim 0.11.2), runs it with ``simulate_until``
under a time-series observer and writes an ``.npz`` the parent reads. A subprocess
because an FMU error during libcosim's initialisation is a C++ ``std::terminate`` (the
process dies with SIGABRT, no exception reaches Python), and because pythonfmu FMUs
embed the host's interpreter (see :func:`cosim.cli.entry`). Every failure comes back as
a :class:`CosimError` carrying libcosim's own message (``cosim_last_error_message``; a
failed load is only a bare ``AssertionError`` in libcosimpy) or, for a crash, the signal
and the tail of the child's output; an unknown instance or variable is a
:class:`ConfigError`.

Results are on the base-step grid ``t_n = t_0 + n * base`` (integer nanoseconds, as
libcosim counts): a slave's value at ``t_n`` is its sample at the end of its last
completed step at or before ``t_n`` (what our master records as "the values in effect at
``t``"). Three libcosimpy gotchas are handled here: the observer is created with a buffer
of every base step (the default keeps the last 10 000 samples per slave); samples are
read through the C function with its returned count (libcosimpy trims the arrays by
counting zero step numbers and so drops the last sample whenever the step-0 sample is
there); and the request size covers every base step (libcosim returns only the samples
whose *step number* is below ``fromStep + nSamples``, so a slave at 5 base steps per
step would otherwise come back cut to a fifth). Only Real and Integer variables can be
observed as time series (libcosim 0.11); Boolean and String ones are refused.

What libcosim's ``fixedStep`` algorithm does (fixed_step_algorithm.cpp of 0.11, checked
against our master in ``tests/cosim/interop/test_libcosim.py``):

- Every base step ``n`` (``base`` = ``<BaseStepSize>``), each simulator with
  ``n % d == 0`` (``d`` = its decimation, ``stepSize / base`` rounded down, at least 1)
  starts ``do_step(t_n, d * base)``; all run in parallel on a thread pool. After the base
  step, a connection is transferred (source output read, cached as the target's input,
  set before the target's next step) when ``(n + 1) % lcm(d_src, d_dst) == 0``.
- So no simulator ever sees an output computed in the same step (Jacobi). For a
  controller at ``Ts = d * base`` and a plant at ``base`` (nested steps, and equal steps
  as the case ``d = 1``): the controller stepping at ``t_k`` sees the plant output at
  ``t_k`` and its outputs reach the plant at ``t_k + Ts``, held for the plant's ``d``
  steps up to ``t_k + 2 Ts``: exactly our master's ``delay = 1``. A slower supervisory
  FMU (the speed PI at 1 ms over a 12.5 us drive) is the same case, one level up.
  Measured (full precision, not through results.csv): vsi-rl-fcs-delay over 0.04 s,
  gates equal at all 401 controller samples, max |d i| = 3.9e-13 A with the plant at
  Ts/4 and 2.8e-13 A at Ts; pmsm-steady (speed PI at 1 ms, ``delay = 1``) over 0.02 s,
  gates and mode equal, max |d i| = 4.5e-13 A, |d Te| = 7.9e-13 N m. The only
  difference is the step length libcosim hands the FMU, ``double(t + h) - double(t)``
  in seconds, a few ulps off ours (``step * tick``).
- It cannot express ``delay = 0`` (an output acting in the step that computed it): such an
  FMU behaves as ``delay = 1`` (:func:`cosim.interop.osp.check_osp` says so).
- Non-nested steps (neither a multiple of the other) exchange values, in both directions,
  only every lcm of the two decimations. Measured with base 20 us, plant 40 us, controller
  100 us (decimations 2 and 5, lcm 10, so every 200 us): the controller steps starting at
  100, 300, 500 us still see the plant current of 100 us earlier; the outputs of its
  steps ending at 100, 300, 500 us are overwritten before any transfer and never reach the
  plant, whose gates change only at multiples of 200 us. libcosim gives no warning. A
  step that is not a multiple of the base step is rounded down to one, with a log warning
  only. :mod:`cosim.interop.osp` refuses both.
- Initialisation: N rounds (N = number of simulators) of ``do_iteration`` + transfer
  propagate the initial outputs; the controller's initial outputs (gates 0) act over its
  first sample, as in ours.

The pythonfmu FMUs run inside the child's own interpreter (it exports the ``Py*``
symbols), so this interpreter needs their packages (numpy, scipy); in a C/C++ host the
FMUs' own loader brings the Python they were built with (fmus/loader.py).

This module knows nothing of our configs: it runs a file and returns arrays.
"""
from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np

from cosim.engine.errors import ConfigError, CosimError

NS_PER_S = 1_000_000_000
OSP_DEFAULT_BASE_STEP_S = 0.1   # libcosim's value when <BaseStepSize> is missing
_OSP_NS = "{http://opensimulationplatform.com/MSMI/OSPSystemStructure}"
_TAIL = 40                       # lines of the child's output kept in an error
_LOGGED_ERROR = re.compile(r"\[error\]\s+(?:\[FMI status=\w+, category=\w*\]\s*)?(.+)")


class LibcosimResult(dict):
    """``"time"`` (s) and ``"instance.variable"`` -> arrays on the base-step grid, plus
    ``info``: base step, slaves' steps, wall times (``load_wall_s``, ``simulate_wall_s``
    for ``simulate_until`` alone, ``process_wall_s`` for the whole subprocess) and
    libcosim's log."""

    def __init__(self, data: dict, info: dict):
        super().__init__(data)
        self.info = info


# -- parent side -----------------------------------------------------------------------
def run_libcosim(osp_dir_or_ssp, stop_time: float, variables: list[str] | None = None,
                 timeout: float | None = None) -> LibcosimResult:
    """Run the system in libcosim up to ``stop_time`` (s) in a subprocess; return the time
    series of ``variables`` (``"instance.variable"``; default: every Real and Integer
    output) at every base step.

    ``osp_dir_or_ssp``: a folder holding ``OspSystemStructure.xml``, that file, an ``.ssp``
    archive, a folder holding ``SystemStructure.ssd``, or that ``.ssd``.
    """
    path = Path(osp_dir_or_ssp)
    if not path.exists():
        raise ConfigError(f"not found: {path} (expected an OSP folder or XML, or an SSP)")
    if not (isinstance(stop_time, (int, float)) and math.isfinite(stop_time) and stop_time > 0):
        raise ConfigError(f"expected a stop time > 0 s, got {stop_time!r}", key="stop_time")
    with tempfile.TemporaryDirectory(prefix="cosim_libcosim_") as tmp:
        out = Path(tmp) / "result.npz"
        error = Path(tmp) / "error.json"
        cmd = [sys.executable, "-m", "cosim.interop.libcosim", str(path.resolve()), "--stop", repr(float(stop_time)),
               "--out", str(out), "--error", str(error)]
        for v in variables or []:
            cmd += ["--var", v]
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parent.parent)
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise CosimError(f"libcosim run of {path} did not finish within {timeout} s") from None
        wall = time.perf_counter() - t0
        log = (proc.stdout + proc.stderr).splitlines()
        if proc.returncode != 0 or not out.is_file():
            raise _failure(path, proc.returncode, error, log)
        with np.load(out) as z:
            data = {k: z[k] for k in z.files if k != "__info__"}
            info = json.loads(str(z["__info__"]))
    info["process_wall_s"] = wall
    info["log"] = log
    return LibcosimResult(data, info)


def _failure(path: Path, rc: int, error: Path, log: list[str]) -> CosimError:
    log = [line for line in log if not line.startswith("cosim.interop.libcosim: error:")]
    tail = "\n".join("    " + line for line in log[-_TAIL:])
    if error.is_file():
        e = json.loads(error.read_text())
        text = f"libcosim: {e['message']}" + (f"\n  libcosim output:\n{tail}" if log else "")
        return (ConfigError if e.get("kind") == "config" else CosimError)(text)
    if rc < 0:
        try:
            how = f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            how = f"killed by signal {-rc}"
    else:
        how = f"exited with status {rc}"
    # the first error libcosim logged is the cause, usually (an FMU's message)
    cause = next((m.group(1) for m in map(_LOGGED_ERROR.search, log) if m), None)
    if cause is None:
        cause = next((line.split("what():", 1)[1].strip() for line in log if "what():" in line), None)
    hint = (" (libcosim aborts on an FMU error during initialisation)"
            if rc in (-signal.SIGABRT, 128 + signal.SIGABRT) else "")
    return CosimError(f"libcosim process for {path} {how}{hint}" + (f": {cause}" if cause else "")
                      + (f"\n  its output:\n{tail}" if log else ""))


# -- child side ------------------------------------------------------------------------
class _Fail(Exception):
    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


def _to_ns(seconds: float) -> int:
    return int(seconds * NS_PER_S)  # libcosim's duration_cast<nanoseconds> truncates


def base_step_ns(path: Path) -> int:
    """The base step libcosim will use for an OSP file or an SSP (ns)."""
    if path.is_dir():
        for name in ("OspSystemStructure.xml", "SystemStructure.ssd"):
            if (path / name).is_file():
                return base_step_ns(path / name)
        raise _Fail("load", f"{path} holds neither OspSystemStructure.xml nor SystemStructure.ssd")
    if path.suffix == ".ssp":
        with zipfile.ZipFile(path) as z:
            root = ET.fromstring(z.read("SystemStructure.ssd"))
    else:
        root = ET.parse(path).getroot()
    if root.tag.startswith(_OSP_NS):
        el = root.find(f"{_OSP_NS}BaseStepSize")
        return _to_ns(float(el.text) if el is not None else OSP_DEFAULT_BASE_STEP_S)
    for el in root.iter():
        if el.tag.endswith("FixedStepAlgorithm") and "baseStepSize" in el.attrib:
            return _to_ns(float(el.attrib["baseStepSize"]))
    raise _Fail("load", f"{path}: no osp:FixedStepAlgorithm baseStepSize (libcosim needs one)")


def _samples_fn(lib, typ: str):
    # lib[...] gives a fresh function object: libcosimpy's own argtypes stay untouched
    fn = lib["cosim_observer_slave_get_real_samples" if typ == "REAL"
             else "cosim_observer_slave_get_integer_samples"]
    val = ctypes.c_double if typ == "REAL" else ctypes.c_int
    fn.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint32, ctypes.c_int64, ctypes.c_size_t,
                   ctypes.POINTER(val), ctypes.POINTER(ctypes.c_int64), ctypes.POINTER(ctypes.c_int64)]
    fn.restype = ctypes.c_int64
    return fn, (np.float64 if typ == "REAL" else np.int32)


def simulate(path: Path, stop_time: float, variables: list[str] | None):
    """Load and run in this process; return (data, info). Raises _Fail."""
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy._internal import get_last_error_message, libcosimc

    base = base_step_ns(path)
    t0 = time.perf_counter()
    try:
        if path.suffix in (".ssp", ".ssd") or (path.is_dir() and (path / "SystemStructure.ssd").is_file()):
            ex = CosimExecution.from_ssp_file(str(path))
        else:
            ex = CosimExecution.from_osp_config_file(str(path))
    except AssertionError:
        raise _Fail("load", f"cannot load {path}: {get_last_error_message()}") from None
    load_wall = time.perf_counter() - t0

    slaves = {s.name.decode(): s.index for s in ex.slave_infos()}
    described = {name: {v.name.decode(): v for v in ex.slave_variables(i)} for name, i in slaves.items()}
    wanted = []
    if variables is None:
        for name, vs in described.items():
            wanted += [(name, n) for n, v in vs.items()
                       if v.causality == CosimVariableCausality.OUTPUT.value
                       and v.type in (CosimVariableType.REAL.value, CosimVariableType.INTEGER.value)]
    else:
        for ref in variables:
            inst, _, var = ref.partition(".")
            if inst not in described:
                raise _Fail("config", f"no instance {inst!r} in {path} (instances: {', '.join(slaves)})")
            if var not in described[inst]:
                raise _Fail("config", f"instance {inst!r} has no variable {var!r}")
            typ = CosimVariableType(described[inst][var].type).name
            if typ not in ("REAL", "INTEGER"):
                raise _Fail("config", f"{ref} is {typ.title()}: libcosim's time-series observer "
                                      "records Real and Integer variables only")
            wanted.append((inst, var))

    start = ex.status().current_time
    stop = round(stop_time * NS_PER_S)
    n_max = -(-(stop - start) // base) + 2       # every base step, and some slack
    obs = CosimObserver.create_time_series(buffer_size=n_max)
    ex.add_observer(obs)
    for inst, var in wanted:
        v = described[inst][var]
        if not obs.start_time_series(slaves[inst], v.reference, CosimVariableType(v.type)):
            raise _Fail("run", f"cannot observe {inst}.{var}: {get_last_error_message()}")

    t0 = time.perf_counter()
    ok = ex.simulate_until(stop)
    sim_wall = time.perf_counter() - t0
    end = ex.status().current_time
    if not ok:
        raise _Fail("run", f"simulation failed at t = {end / NS_PER_S:.9g} s: {get_last_error_message()}")

    n = (end - start) // base
    grid = start + base * np.arange(n + 1, dtype=np.int64)
    data = {"time": grid / NS_PER_S}
    lib, ptr = libcosimc(), ctypes.cast(obs._CosimObserver__ptr, ctypes.c_void_p)
    steps_seen = {}
    for inst, var in wanted:
        v = described[inst][var]
        fn, dtype = _samples_fn(lib, CosimVariableType(v.type).name)
        vals = np.zeros(n_max, dtype)
        steps = np.zeros(n_max, np.int64)
        times = np.zeros(n_max, np.int64)
        got = fn(ptr, slaves[inst], v.reference, 0, n_max, vals.ctypes.data_as(fn.argtypes[5]),
                 steps.ctypes.data_as(fn.argtypes[6]), times.ctypes.data_as(fn.argtypes[7]))
        if got <= 0:
            raise _Fail("run", f"no samples of {inst}.{var}: {get_last_error_message()}")
        vals, steps, times = vals[:got], steps[:got], times[:got]
        if times[0] != start:
            raise _Fail("run", f"{inst}.{var}: the first sample is at {times[0]} ns, not {start} ns "
                               "(the observer lost samples)")
        idx = np.searchsorted(times, grid, side="right") - 1
        data[f"{inst}.{var}"] = vals[idx]
        if got > 1:
            steps_seen[inst] = int(steps[1] - steps[0]) * base / NS_PER_S
    info = {"path": str(path), "base_step_s": base / NS_PER_S, "start_s": start / NS_PER_S,
            "end_s": end / NS_PER_S, "steps_s": steps_seen, "load_wall_s": load_wall,
            "simulate_wall_s": sim_wall}
    return data, info


def main(argv=None) -> int:
    """``python -m cosim.interop.libcosim PATH --stop S --out RESULT.npz [--var inst.var ...]``."""
    ap = argparse.ArgumentParser(prog="python -m cosim.interop.libcosim",
                                 description="Run an OSP/SSP system in libcosim; write its time series")
    ap.add_argument("path", help="OSP folder or OspSystemStructure.xml, or .ssp / SSP folder / .ssd")
    ap.add_argument("--stop", type=float, required=True, help="stop time, s")
    ap.add_argument("--out", required=True, help="the .npz to write")
    ap.add_argument("--var", action="append", help="instance.variable (default: every Real/Integer output)")
    ap.add_argument("--error", help="write {kind, message} here on a failure")
    ap.add_argument("--log", default="WARNING", help="libcosim log level (default WARNING)")
    args = ap.parse_args(argv)
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel[args.log.upper()])  # the default prints every FMI Library line
    try:
        data, info = simulate(Path(args.path), args.stop, args.var)
    except (_Fail, OSError, ET.ParseError, zipfile.BadZipFile, KeyError) as e:
        kind = getattr(e, "kind", "load")
        if args.error:
            Path(args.error).write_text(json.dumps({"kind": kind, "message": str(e)}))
        print(f"cosim.interop.libcosim: error: {e}", file=sys.stderr)
        return 2 if kind == "config" else 1
    np.savez(args.out, __info__=np.array(json.dumps(info)), **data)
    return 0


if __name__ == "__main__":
    status = main()
    # pythonfmu FMUs' exit-time clean-up can corrupt a Python host's heap (cosim.cli.entry)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)
