"""Builds the native C test FMUs of ``tests/fixtures/native`` with gcc, at test time.

The fixtures are the plant of ``plants/vsi_rl.py`` (two-level VSI + star RL load, exact for
held gates) written as plain C against the FMI 2.0 and 3.0 headers that fmpy ships, with
an interface named and typed unlike our pythonfmu plants. Compile-time options turn on
the behaviours a master must cope with (fixed step, warnings, errors, a parameter that
must be set). This module knows nothing of our master; it only compiles and zips.

Usage from a test::

    from native_fmu import build_native_fmu, have_compiler

    if not have_compiler():
        pytest.skip("needs gcc and fmpy's FMI headers")
    path = build_native_fmu("fmi2", tmp_path, warn_at=0.005)

Variables (both kinds; value references in parentheses, FMI 2.0 then FMI 3.0)

======================= ================ ======= ========= =============================
name                    FMI 2.0 / 3.0    vr 2/3  causality notes
======================= ================ ======= ========= =============================
``time``                - / Float64      - / 0   indep.    FMI 3.0 only
``inverter.S[1..3]``    Real / Float64   0-2/1-3 input     discrete, start 0, on if > 0.5
``load.i[1..3]``        Real / Float64   3-5/4-6 output    A, initial exact 0
``protection.trip``     Boolean          0 / 7   output    any abs(i) > I_max, calculated
``inverter.switchings`` Integer / Int32  0 / 8   output    leg changes so far, exact 0
``dc.V``                Real / Float64   6 / 9   parameter V, fixed, 520 (0: needs_start)
``load.R``              Real / Float64   7 / 10  parameter ohm, fixed, 10
``load.L``              Real / Float64   8 / 11  parameter H, fixed, 10e-3
``protection.I_max``    Real / Float64   9 / 12  parameter A, fixed, 1e9
``label``               String           0 / 13  parameter fixed, "native"
======================= ================ ======= ========= =============================
"""
from __future__ import annotations

import functools
import hashlib
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path

NATIVE_DIR = Path(__file__).parent / "fixtures" / "native"

#: kind -> (model identifier, platform folder under binaries/)
KINDS = {
    "fmi2": ("vsi_rl_fmi2", "linux64"),
    "fmi3": ("vsi_rl_fmi3", "x86_64-linux"),
}

CFLAGS = ("-shared", "-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra", "-fvisibility=hidden")


class NativeBuildError(RuntimeError):
    """gcc failed, or the FMI headers are missing; the message carries gcc's output."""


# the map file of `cosim compare` from our vsi_rl plant onto this fixture's names
MAP = """
instance = "plant"
[variables]
Sa = "inverter.S[1]"
Sb = "inverter.S[2]"
Sc = "inverter.S[3]"
ia = "load.i[1]"
ib = "load.i[2]"
ic = "load.i[3]"
Vdc = "dc.V"
R = "load.R"
L = "load.L"
"""


def fmi_include_dir() -> Path | None:
    """The folder of fmpy's FMI headers (``fmi2Functions.h``, ``fmi3Functions.h``), or None."""
    try:
        import fmpy
    except ImportError:
        return None
    inc = Path(fmpy.__file__).parent / "c-code"
    if (inc / "fmi2Functions.h").is_file() and (inc / "fmi3Functions.h").is_file():
        return inc
    return None


@functools.lru_cache(maxsize=None)
def have_compiler() -> bool:
    """True when :func:`build_native_fmu` can work here: x86_64 Linux, gcc, fmpy's headers."""
    return (sys.platform.startswith("linux")
            and platform.machine() in ("x86_64", "AMD64")
            and shutil.which("gcc") is not None
            and fmi_include_dir() is not None)


def _check_time(name, value):
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"option {name} must be None or a finite number of seconds, "
                         f"got {value!r}")
    return float(value)


def build_native_fmu(kind: str, out_dir: Path, *, variable_step: bool = True,
                     warn_at: float | None = None, fail_at: float | None = None,
                     needs_start: bool = False, crash_at: float | None = None,
                     abort_at: float | None = None, hang_at: float | None = None,
                     terminate_at: float | None = None, r_factor: float = 1.0) -> Path:
    """Compile the native VSI + RL fixture ``kind`` and zip it into ``out_dir``.

    Parameters
    ----------
    kind : {"fmi2", "fmi3"}
        FMI 2.0 co-simulation (``vsi_rl_fmi2``) or FMI 3.0 co-simulation (``vsi_rl_fmi3``).
    out_dir : Path
        Where the .fmu goes (created if missing). The name is ``vsi_rl_<kind>.fmu`` for the
        default options, ``vsi_rl_<kind>-<hash>.fmu`` otherwise; an existing file of that
        name is reused (the hash covers sources, template, options and flags).
    variable_step : bool
        ``canHandleVariableCommunicationStepSize``. When False, a step whose size differs
        from the first step's by more than 1e-9 (relative) fails with an error status.
    warn_at : float or None
        The first step starting at ``t >= warn_at`` is done but returns a warning status,
        logged in category ``logStatusWarning``.
    fail_at : float or None
        The first step starting at ``t >= fail_at`` returns an error status (logged in
        ``logStatusError``) without stepping; the instance is then in the error state.
    crash_at, abort_at, hang_at : float or None
        Faults: the first step starting at ``t >=`` the time segfaults (writes through NULL),
        calls ``abort()``, or never returns.
    terminate_at : float or None
        The first step starting at ``t >= terminate_at`` is done and the FMU asks to end the
        simulation (FMI 2.0: fmi2Discard with fmi2Terminated true; FMI 3.0:
        terminateSimulation = true).
    needs_start : bool
        ``dc.V`` starts at 0 (FMI requires a start value on every parameter): the master
        must set it > 0, else exit of initialization mode fails with the log
        "dc.V must be set > 0 before initialisation".
    r_factor : float
        A modelling difference: the load acts with ``r_factor`` times the resistance
        ``load.R`` says (1: the same model as ours). ``cosim compare`` must see it.

    Returns
    -------
    Path
        The .fmu: ``modelDescription.xml`` and ``binaries/<platform>/<modelIdentifier>.so``.
        Its guid (FMI 2.0) / instantiationToken (FMI 3.0) changes with the options.

    Raises
    ------
    ValueError
        For an unknown ``kind`` or an option of the wrong type.
    NativeBuildError
        When the headers are missing or gcc fails (gcc's messages included).
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {sorted(KINDS)}, got {kind!r}")
    faults = {k: _check_time(k, v) for k, v in (("warn_at", warn_at), ("fail_at", fail_at),
                                                  ("crash_at", crash_at), ("abort_at", abort_at),
                                                  ("hang_at", hang_at), ("terminate_at", terminate_at))}
    variable_step = bool(variable_step)
    needs_start = bool(needs_start)
    if isinstance(r_factor, bool) or not isinstance(r_factor, (int, float)) or not 0 < r_factor < math.inf:
        raise ValueError(f"r_factor must be a number > 0, got {r_factor!r}")
    inc = fmi_include_dir()
    if inc is None:
        raise NativeBuildError("fmpy's FMI headers (fmpy/c-code/fmi2Functions.h, "
                               "fmi3Functions.h) were not found")
    model_id, plat = KINDS[kind]
    src = NATIVE_DIR / f"{model_id}.c"
    template = (NATIVE_DIR / f"{model_id}.xml").read_text(encoding="utf-8")

    options = {"variable_step": variable_step, "warn_at": faults["warn_at"],
               "fail_at": faults["fail_at"], "needs_start": needs_start}
    options.update({k: v for k, v in faults.items() if v is not None and k not in options})
    if r_factor != 1.0:
        options["r_factor"] = float(r_factor)
    options_text = ", ".join(f"{k}={v!r}" for k, v in options.items())
    digest = hashlib.sha256()
    for part in (kind, options_text, " ".join(CFLAGS), template):
        digest.update(part.encode() + b"\0")
    digest.update(src.read_bytes())
    digest.update((NATIVE_DIR / "faults.h").read_bytes())   # included by both fixtures
    guid = "{" + str(uuid.UUID(bytes=digest.digest()[:16])) + "}"
    is_default = options == {"variable_step": True, "warn_at": None, "fail_at": None,
                             "needs_start": False}
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fmu = out_dir / (f"{model_id}.fmu" if is_default
                     else f"{model_id}-{digest.hexdigest()[:10]}.fmu")
    if fmu.is_file():
        return fmu

    defines = [f'-DMODEL_GUID="{guid}"', f"-DVARIABLE_STEP={int(variable_step)}",
               f"-DNEEDS_START={int(needs_start)}"]
    defines += [f"-D{k.upper()}={v!r}" for k, v in faults.items() if v is not None]
    if r_factor != 1.0:
        defines.append(f"-DR_FACTOR={float(r_factor)!r}")
    xml = template.format(guid=guid,
                          can_handle_variable_step="true" if variable_step else "false",
                          dc_v_start="0" if needs_start else "520",
                          options=options_text)

    with tempfile.TemporaryDirectory(dir=out_dir, prefix=f".{model_id}-") as tmp:
        so = Path(tmp) / f"{model_id}.so"
        cmd = ["gcc", *CFLAGS, f"-I{inc}", *defines, str(src), "-o", str(so), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise NativeBuildError(f"gcc failed ({proc.returncode}) building {src.name}:\n"
                                   f"{' '.join(cmd)}\n{proc.stderr}")
        part = Path(tmp) / fmu.name
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", xml)
            zf.write(so, f"binaries/{plat}/{model_id}.so")
        os.replace(part, fmu)  # atomic: a parallel build of the same options sees a whole file
    return fmu
