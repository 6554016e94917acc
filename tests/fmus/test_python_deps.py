"""fmus/_python.py: an FMU run by a Python host whose environment lacks numpy and scipy (Ecos's
Python API in its own venv, say) finds them in the site-packages recorded at build, or says
what is missing. The host is played by this interpreter started with -I -S: no site-packages,
no environment."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from fmus import loader

ROOT = Path(__file__).resolve().parents[2]
HOST = f"""
import sys
sys.path.insert(0, {str(ROOT)!r})
from pathlib import Path
from fmus._python import find_dependencies
find_dependencies(Path(sys.argv[1]))
import numpy, scipy
print(numpy.__file__)
"""


def host(tmp_path, python: dict, env: dict | None = None):
    info = tmp_path / "fcsmpc_build.json"
    info.write_text(json.dumps({"name": "x", "python": python}))
    return subprocess.run([sys.executable, "-I", "-S", "-c", HOST, str(info)], capture_output=True,
                          text=True, timeout=120, env=env or {})


def test_the_bare_host_has_no_numpy(tmp_path):
    r = subprocess.run([sys.executable, "-I", "-S", "-c", "import numpy"], capture_output=True, text=True,
                       env={})
    assert r.returncode == 1 and "No module named 'numpy'" in r.stderr


def test_the_recorded_site_packages_are_found(tmp_path):
    r = host(tmp_path, loader.python_info())
    assert r.returncode == 0, r.stderr
    assert Path(r.stdout.strip()).is_relative_to(Path(loader.python_info()["path"].split(":")[0]))


def test_what_is_missing_is_said(tmp_path):
    built = {**loader.python_info(), "path": "/elsewhere/site-packages"}
    r = host(tmp_path, built)
    assert r.returncode == 1
    said = ("this FMU needs numpy, scipy, which the Python running it "
            f"({sys.version.split()[0]}, {sys.executable}) cannot import; it was built with Python "
            f"{built['version']} (site-packages /elsewhere/site-packages); FCSMPC_PYTHONPATH")
    assert said in r.stderr                                    # the ImportError pythonfmu logs
    assert f"fcsmpc-cosim FMU: {said}" in r.stderr             # and the line on stderr


def test_another_python_version_does_not_take_the_build_s_packages(tmp_path):
    r = host(tmp_path, {**loader.python_info(), "version": "3.9.1"})
    assert r.returncode == 1
    assert "built with Python 3.9.1" in r.stderr
    assert "cannot be used by another Python version" in r.stderr


def test_fcsmpc_pythonpath_points_elsewhere(tmp_path):
    r = host(tmp_path, {**loader.python_info(), "path": "/elsewhere"},
             env={"FCSMPC_PYTHONPATH": loader.python_info()["path"]})
    assert r.returncode == 0, r.stderr
