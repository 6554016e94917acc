"""The binary that lets a C/C++ host load our FMUs with nothing set by hand (issue 17).

pythonfmu's FMU binary needs libpython already in the process, in its global symbol scope,
and the site-packages holding numpy and scipy on ``sys.path``: Python hosts have all that,
a C/C++ host (Ecos, a hand-written one) has none of it and dies at ``dlopen``. The FMU's
``binaries/linux64/<id>.so`` becomes ``fmus/python_loader.c``, compiled at build time with
the libpython, prefix and site-packages of the interpreter that builds it; pythonfmu's
binary moves beside it as ``<id>.pythonfmu.so`` and gets every call forwarded. In a process
that has a Python already, the loader loads nothing and pythonfmu runs in that Python, as
before. Where the recorded Python is missing, ``fmi2Instantiate`` fails with a log message
naming it and the environment variables that point elsewhere (``FCSMPC_LIBPYTHON``,
``FCSMPC_PYTHONHOME``, ``FCSMPC_PYTHONPATH``).

A compiler is needed at build time (gcc or cc, and fmpy's FMI headers); without one the
FMU is pythonfmu's as it is, which Python hosts load, and the build says so. FMI 3.0 builds
(pythonfmu3) get the same loader compiled with ``-DFMI3``.
"""
from __future__ import annotations

import os
import shutil
import site
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

SOURCE = Path(__file__).with_name("python_loader.c")
PLATFORM = "linux64"   # the FMI 2.0 platform folder this is built for
PLATFORMS = {2: "linux64", 3: "x86_64-linux"}   # FMI version -> binaries/ folder


def python_info() -> dict:
    """The interpreter the FMUs built by this process use: libpython, prefix, site-packages."""
    libdir, soname = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME")
    lib = os.path.join(libdir, soname) if libdir and soname else ""
    return {"version": sys.version.split()[0], "libpython": lib, "home": sys.base_prefix,
            "path": os.pathsep.join(site.getsitepackages())}


def _compiler() -> str | None:
    return next((c for c in (os.environ.get("CC"), "gcc", "cc") if c and shutil.which(c)), None)


def _include_dir() -> Path | None:
    import fmpy

    d = Path(fmpy.__file__).parent / "c-code"
    return d if (d / "fmi2Functions.h").is_file() else None


def why_not(fmi: int = 2) -> str | None:
    """None if the loader can be built here, else why not (for the build's note)."""
    if not sys.platform.startswith("linux") or sysconfig.get_platform() != "linux-x86_64":
        return f"the loader is built for Linux x86_64 only, not {sysconfig.get_platform()}"
    if not python_info()["libpython"] or not Path(python_info()["libpython"]).is_file():
        return "this Python has no shared libpython (a C host cannot embed it)"
    if _compiler() is None:
        return "no C compiler (gcc or cc) on PATH"
    if _include_dir() is None or not (_include_dir() / f"fmi{fmi}Functions.h").is_file():
        return f"fmpy's FMI {fmi}.0 headers are missing"
    return None


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def compile_loader(dest: Path, info: dict | None = None, fmi: int = 2) -> Path:
    """``python_loader.c`` compiled for ``info`` (default :func:`python_info`) and FMI
    ``fmi``.0 at ``dest``."""
    info = info or python_info()
    cmd = [_compiler(), "-shared", "-fPIC", "-O2", "-Wall", "-Wextra", "-fvisibility=hidden",
           *(["-DFMI3"] if fmi == 3 else []),
           f"-I{_include_dir()}", f"-DLIBPYTHON={_c_string(info['libpython'])}",
           f"-DPYTHONHOME_={_c_string(info['home'])}", f"-DPYTHONPATH_={_c_string(info['path'])}",
           str(SOURCE), "-ldl", "-o", str(dest)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode:
        raise RuntimeError(f"compiling {SOURCE.name} failed: {r.stderr.strip()}")
    return dest


def install(fmu: Path, model_identifier: str, loader: Path, fmi: int = 2) -> None:
    """Rewrite the FMU zip ``fmu``: pythonfmu's ``<id>.so`` becomes ``<id>.pythonfmu.so`` and
    the compiled ``loader`` takes its name."""
    binary = f"binaries/{PLATFORMS[fmi]}/{model_identifier}.so"
    part = fmu.with_name(fmu.name + ".loader")
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as zout:
        names = zin.namelist()
        if binary not in names:
            raise RuntimeError(f"{fmu}: no {binary} to wrap")
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == binary:
                item.filename = binary[:-3] + ".pythonfmu.so"
            zout.writestr(item, data)
        zout.write(loader, binary)
    os.replace(part, fmu)
