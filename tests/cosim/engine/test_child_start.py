"""A threaded process (a Dask worker) starts each run's master from its fork server; the
child must not import the process's main script again (multiprocessing's children do, as
``__mp_main__``), which costs its imports at every run and runs its top-level code."""
from __future__ import annotations

import os
import subprocess
import sys

SCRIPT = r"""
import os, sys, threading, tempfile
from pathlib import Path
if __name__ != "__main__":          # imported again by a child: leave a mark
    Path(os.environ["MARK"]).write_text(__name__)
else:
    from cosim import experiment
    from cosim.engine import supervise
    stop = threading.Event()
    threading.Thread(target=stop.wait, daemon=True).start()   # threaded: no plain fork
    assert not supervise._can_fork() and supervise._can_forkserver()
    with tempfile.TemporaryDirectory() as tmp:
        cfg = experiment.load("vsi-rl-fcs", ["stop_time=0.005"])
        info = experiment.run(cfg, Path(tmp) / "r", plots=False)
    print(info["status"], supervise._FORKSERVER is not None)
    sys.stdout.flush()
    os._exit(0)
"""


def test_a_fork_server_child_does_not_import_the_main_script(tmp_path, built):
    script = tmp_path / "main_script.py"
    script.write_text(SCRIPT)
    mark = tmp_path / "imported"
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "MARK": str(mark)})
    assert r.stdout.split() == ["ok", "True"], r.stderr[-2000:]
    assert not mark.exists(), mark.read_text()
