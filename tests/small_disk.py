"""A small tmpfs disk for the tests of environment faults (a full disk, a read-only one)."""
from __future__ import annotations

import contextlib
import subprocess
from pathlib import Path

import pytest


@contextlib.contextmanager
def tmpfs(path: Path, options: str):
    """Mount a tmpfs with ``options`` (``size=300k``, ``ro,size=1m``) at the new folder
    ``path`` and yield it; unmounted afterwards. Skips the test where mounting needs a root
    this process is not."""
    path.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True)
    if r.returncode:
        pytest.skip(f"needs a tmpfs mount (root): {r.stderr.decode().strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", str(path)])
