"""Our FMUs carry the bytecode of their Python (fmus.builder._add_bytecode): checked against
each source's hash, so a host imports them without compiling, and a source edited after
extraction is compiled anew, never run stale."""
from __future__ import annotations

import importlib.util
import subprocess
import sys
import zipfile

from fmus.builder import ensure_built

# imports every module of the vendored package and counts what was compiled from source
PROBE = r"""
import importlib, importlib._bootstrap_external as ext, pkgutil, sys
compiled = []
orig = ext.SourceLoader.source_to_code
def counting(self, data, path, **kw):
    compiled.append(path)
    return orig(self, data, path, **kw)
ext.SourceLoader.source_to_code = counting
sys.path.insert(0, sys.argv[1])
pkg = importlib.import_module(sys.argv[2])
for sub in ("plants", "controllers", "fmus"):
    m = importlib.import_module(f"{sys.argv[2]}.{sub}")
    for info in pkgutil.iter_modules(m.__path__):
        importlib.import_module(f"{m.__name__}.{info.name}")
print(len(compiled), *compiled)
print(getattr(importlib.import_module(sys.argv[2] + ".plants.params"), "EDITED", "no"))
"""


def test_every_source_has_its_checked_hash_bytecode(fmu_dir):
    path = ensure_built("vsi_rl", fmu_dir)[0]
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        sources = [n for n in names if n.startswith("resources/") and n.endswith(".py")]
        assert len(sources) > 20
        for name in sources:
            pyc = importlib.util.cache_from_source(name)
            assert pyc in names, name
            data = z.read(pyc)
            assert data[:4] == importlib.util.MAGIC_NUMBER
            assert int.from_bytes(data[4:8], "little") == 0b11, name   # hash-based, checked
            assert data[8:16] == importlib.util.source_hash(z.read(name)), name


def test_imports_compile_nothing_and_an_edited_source_is_compiled(tmp_path, fmu_dir):
    path = ensure_built("vsi_rl", fmu_dir)[0]
    with zipfile.ZipFile(path) as z:
        z.extractall(tmp_path)
    resources = tmp_path / "resources"
    package = next(p.name for p in resources.iterdir() if p.name.startswith("fcsmpc_vsi_rl_"))
    run = [sys.executable, "-c", PROBE, str(resources), package]
    first = subprocess.run(run, capture_output=True, text=True, check=True).stdout.split("\n")
    assert first[0] == "0" and first[1] == "no", first
    params = resources / package / "plants" / "params.py"
    params.write_text(params.read_text() + "\nEDITED = 'yes'\n")
    again = subprocess.run(run, capture_output=True, text=True, check=True).stdout.split("\n")
    assert again[0] == f"1 {params}" and again[1] == "yes", again
