"""Shared fixtures: a per-session FMU folder, and small instrumented FMUs for the master."""
from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import pytest

FIXTURES = Path(__file__).parent / "fixtures"


@pytest.fixture(scope="session", autouse=True)
def fmu_dir(tmp_path_factory):
    """Built-in FMUs go to a fresh folder per test session (never the user's cache)."""
    d = tmp_path_factory.mktemp("fmus")
    old = os.environ.get("FCSMPC_FMU_DIR")
    os.environ["FCSMPC_FMU_DIR"] = str(d)
    yield d
    if old is None:
        os.environ.pop("FCSMPC_FMU_DIR", None)
    else:
        os.environ["FCSMPC_FMU_DIR"] = old


@pytest.fixture(scope="session")
def built(fmu_dir):
    """All built-in FMUs, built once per session: name -> path."""
    from fmus.builder import BUILTIN, ensure_built

    return {name: ensure_built(name, fmu_dir)[0] for name in BUILTIN}


@pytest.fixture(scope="session")
def probes(tmp_path_factory):
    """The instrumented probe FMUs of tests/fixtures, built with plain pythonfmu."""
    from pythonfmu import FmuBuilder

    out = tmp_path_factory.mktemp("probes")
    paths = {}
    for script in ("probe_plant.py", "probe_ctrl.py"):
        src = out / "src"
        src.mkdir(exist_ok=True)
        shutil.copy(FIXTURES / script, src / script)
        paths[script[:-3]] = FmuBuilder.build_FMU(src / script, dest=out, needsExecutionTool="false")
        sys.modules.pop(script[:-3], None)
    return paths


# pythonfmu's exit-time clean-up in a Python host can corrupt the heap after everything is
# done (see cosim.cli.entry): once pytest has reported, leave with its own status.
_EXIT_STATUS = 0


def pytest_sessionfinish(session, exitstatus):
    global _EXIT_STATUS
    _EXIT_STATUS = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(_EXIT_STATUS)
