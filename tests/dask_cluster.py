"""A Dask scheduler and one single-threaded worker started apart, as on a real cluster
(for the tests of ``cosim sweep --scheduler``)."""
from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def separate_cluster(worker_home: Path, fmu_dir: Path):
    """Yield the address of a scheduler with one worker whose working folder is
    ``worker_home`` and whose FMU folder is ``fmu_dir``; both stopped afterwards."""
    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("the dask command is not beside this Python")
    port = free_port()
    worker_home.mkdir(exist_ok=True)
    env = dict(os.environ, PYTHONPATH=str(ROOT), FCSMPC_FMU_DIR=str(fmu_dir))
    quiet = {"cwd": worker_home, "env": env, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], **quiet)]
    try:
        procs.append(subprocess.Popen([str(dask), "worker", f"tcp://127.0.0.1:{port}", "--nthreads", "1",
                                       "--no-dashboard", "--local-directory", str(worker_home / "tmp")],
                                      **quiet))
        from dask.distributed import Client

        with Client(f"tcp://127.0.0.1:{port}", timeout=60) as c:
            c.wait_for_workers(1, timeout=60)
        yield f"tcp://127.0.0.1:{port}"
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            p.wait(timeout=30)
