"""What an FMU of ours needs from the Python it runs in, found before the cores import it.

In a C/C++ host the loader (:mod:`fmus.loader`) starts the Python that built the FMU with its
site-packages on the path. In a host that is itself Python (FMPy, libcosimpy, Ecos's Python
API) pythonfmu runs the FMU in the host's interpreter, whose environment may lack numpy and
scipy: then the build's site-packages (recorded in ``resources/fcsmpc_build.json``) are
appended to ``sys.path`` (after the host's own, so the host's packages win), if the host runs
the same Python version, and ``FCSMPC_PYTHONPATH`` before them. What is still missing
is an ``ImportError`` naming it and both Pythons, which pythonfmu logs from
``fmi2Instantiate`` (and which is printed on stderr, for hosts that drop that log).
"""
from __future__ import annotations

import importlib.util
import json
import os
import sys
from pathlib import Path

NEEDED = ("numpy", "scipy")


def _missing() -> list[str]:
    return [m for m in NEEDED if importlib.util.find_spec(m) is None]


def find_dependencies(build_info: Path | None = None) -> None:
    """Make :data:`NEEDED` importable, or raise ImportError saying what is missing and why."""
    if not _missing():
        return
    info_file = build_info or Path(__file__).resolve().parents[2] / "fcsmpc_build.json"
    try:
        built = json.loads(info_file.read_text())["python"]
    except (OSError, ValueError, KeyError, TypeError):
        built = {}
    running = sys.version.split()[0]
    same = built.get("version", "").split(".")[:2] == running.split(".")[:2]
    extra = [p for p in os.environ.get("FCSMPC_PYTHONPATH", "").split(os.pathsep) if p]
    if same:
        extra += [p for p in built.get("path", "").split(os.pathsep) if p]
    sys.path.extend(p for p in dict.fromkeys(extra) if p not in sys.path)
    importlib.invalidate_caches()
    missing = _missing()
    if missing:
        where = (f"it was built with Python {built.get('version', '?')} (site-packages "
                 f"{built.get('path') or '?'})" if built else f"{info_file} is unreadable")
        hint = ("" if same or not built else
                "; a build's packages cannot be used by another Python version: install them "
                "in this Python or build the FMUs with it (cosim build)")
        message = (f"this FMU needs {', '.join(missing)}, which the Python running it ({running}, "
                   f"{sys.executable}) cannot import; {where}{hint}; FCSMPC_PYTHONPATH=DIR[:DIR...] "
                   "adds folders to search")
        # on stderr too: a host may drop what fmi2Instantiate logs (Ecos 0.7.2 does)
        print(f"fcsmpc-cosim FMU: {message}", file=sys.stderr, flush=True)
        raise ImportError(message)
