"""Build our FMUs: vendor the cores under a content-hashed package, then call pythonfmu.

Every FMU carries its own copy of ``plants/``, ``controllers/`` and ``fmus/_*.py``
(an exported FMU is self-contained). pythonfmu puts each instance's resources folder first
on ``sys.path`` and Python keeps the first module of a name it imported, so copies named
``plants`` would silently stand in for each other and for the installed package. The
builder therefore renames the copies to ``fcsmpc_<name>_<hash10>.plants`` etc., where the
hash is over the original sources and the wrapper: the package belongs to one FMU build,
and two FMUs that share a package name share its content. (A package shared by different
FMUs would break when the folder it was first imported from is removed, as a master
removes its extracted FMUs, and a later FMU needs a submodule not yet imported.) Import
lines ``from plants...``/``from controllers...``/``from fmus...`` are rewritten; any other
form of import of those packages is a build error. The slave module gets a unique name too
(``<wrapper>_<hash8>``), because pythonfmu imports it by name (pythonfmu issues #213, #228).

The FMU records the hash in its ``version`` attribute (``0.1.0+core.<hash12>``) and in
``resources/fcsmpc_build.json``; a built FMU whose hash differs from the current sources is
stale and rebuilt by :func:`ensure_built`. Writes are atomic (temporary file, then
``os.replace``) so concurrent builders never leave a half-written FMU.
"""
from __future__ import annotations

import fcntl
import hashlib
import importlib.util
import json
import os
import py_compile
import re
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path

import pythonfmu

ROOT = Path(__file__).resolve().parent.parent
VERSION = "0.1.0"

#: built-in FMU name -> wrapper module in fmus/ (its one CoreSlave subclass is the model)
BUILTIN = {
    "vsi_rl": "vsi_rl",
    "fcs_mpc": "fcs_mpc",
    "fcs_mpc_ff": "fcs_mpc_ff",
    "pwm": "pwm",
    "pmsm": "pmsm",
    "cdmpc": "cdmpc",
    "ppc": "ppc",
    "sdmpc": "sdmpc",
    "speed_pi": "speed_pi",
    "chb": "chb",
    "chb_mpc": "chb_mpc",
    "chb_hybrid": "chb_hybrid",
    "npc_b2b": "npc_b2b",
    "npc_mpc": "npc_mpc",
}

_CORE_PACKAGES = ("plants", "controllers")
_IMPORT = re.compile(r"^(\s*)from (plants|controllers|fmus)(\.| )", re.M)
_BAD_IMPORT = re.compile(r"^\s*(import (plants|controllers|fmus)\b|from \. |from \.\w)", re.M)


class BuildError(RuntimeError):
    """The sources cannot be turned into an FMU."""


def default_dir() -> Path:
    """Where ``cosim run`` keeps built-in FMUs: ``$FCSMPC_FMU_DIR`` or the user cache."""
    env = os.environ.get("FCSMPC_FMU_DIR")
    if env:
        return Path(env)
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return cache / "fcsmpc-cosim" / "fmus"


def _core_files() -> list[Path]:
    """The cores and the wrappers' private helpers (``fmus/_*.py``): what every FMU carries."""
    files = [p for pkg in _CORE_PACKAGES for p in sorted((ROOT / pkg).glob("*.py"))]
    return files + sorted(p for p in (ROOT / "fmus").glob("_*.py") if p.name != "__init__.py")


def core_hash() -> str:
    """SHA-256 over the original core sources (paths and bytes) and the pythonfmu version."""
    h = hashlib.sha256(f"pythonfmu {pythonfmu.__version__}\n".encode())
    for p in _core_files():
        h.update(p.relative_to(ROOT).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def build_hash(name: str, fmi: int = 2) -> str:
    """Hash of one FMU: the cores plus its wrapper, the C-host loader (:mod:`fmus.loader`),
    the Python it embeds, the archive's layout (:data:`_LAYOUT`) and, for an FMI 3.0 build,
    pythonfmu3's version."""
    from fmus import loader

    _check_fmi(fmi)
    wrapper = ROOT / "fmus" / f"{_module(name)}.py"
    extra = (loader.SOURCE.read_bytes() + Path(loader.__file__).read_bytes()
             + json.dumps(loader.python_info(), sort_keys=True).encode() + _LAYOUT.encode())
    if fmi == 3:
        extra += f"\0fmi 3, pythonfmu3 {_pythonfmu3().__version__}".encode()
    return hashlib.sha256((core_hash() + "\0").encode() + wrapper.read_bytes() + extra).hexdigest()


FMI_VERSIONS = (2, 3)
#: What the builder adds to pythonfmu's archive; a change here makes every earlier build stale.
_LAYOUT = "layout 2: bytecode under resources/ (_add_bytecode)"


def _check_fmi(fmi) -> None:
    if fmi not in FMI_VERSIONS:
        raise BuildError(f"FMI version {fmi!r}: expected 2 or 3")


def _pythonfmu3():
    try:
        import pythonfmu3
    except ImportError:
        raise BuildError("an FMI 3.0 build needs pythonfmu3 (pip install pythonfmu3==0.3.4)") from None
    return pythonfmu3


def _module(name: str) -> str:
    try:
        return BUILTIN[name]
    except KeyError:
        raise BuildError(f"unknown built-in FMU {name!r}; expected one of {', '.join(BUILTIN)}") from None


def _rewrite(text: str, package: str, origin: Path) -> str:
    bad = _BAD_IMPORT.search(text)
    if bad:
        raise BuildError(f"{origin}: line {text[:bad.start()].count(chr(10)) + 1}: "
                         f"'{bad.group(0).strip()}': cores must use 'from plants.x import y' "
                         "(absolute 'from' imports) so the builder can vendor them")
    return _IMPORT.sub(lambda m: f"{m.group(1)}from {package}.{m.group(2)}{m.group(3)}", text)


def package_name(name: str, fmi: int = 2) -> str:
    """The vendored package of built-in FMU ``name`` for the current sources."""
    return f"fcsmpc_{name}_{build_hash(name, fmi)[:10]}"


def _vendor(dest: Path, chash: str, package: str, fmi: int = 2) -> str:
    pkg = dest / package
    for sub in _CORE_PACKAGES + ("fmus",):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text(  # numpy and scipy found before any core imports them
        f'"""Vendored fcsmpc-cosim cores."""\nCORE_HASH = "{chash}"\n\n'
        f"from {package}.fmus._python import find_dependencies\n\nfind_dependencies()\n")
    for src in _core_files():
        text = _rewrite(src.read_text(), package, src)
        if src.name == "_slave.py":
            for key, old, value in (("CORE_HASH", "", chash), ("PACKAGE", "", package), ("FMI", "2", str(fmi))):
                text, n = re.subn(rf'^{key} = "{old}"$', f'{key} = "{value}"', text, flags=re.M)
                if n != 1:
                    raise BuildError(f"{src}: expected one line '{key} = \"{old}\"'")
        (pkg / src.relative_to(ROOT)).write_text(text)
    return package


def fmu_file(name: str, out: Path | None = None, fmi: int = 2) -> Path:
    """Path of built-in FMU ``name`` in ``out`` (default :func:`default_dir`):
    ``<name>.fmu``, ``<name>_fmi3.fmu`` for an FMI 3.0 build."""
    _module(name)
    _check_fmi(fmi)
    return Path(out or default_dir()) / (f"{name}.fmu" if fmi == 2 else f"{name}_fmi3.fmu")


def built_hash(path: Path) -> str | None:
    """The build hash recorded in an FMU we built, or None (missing, foreign or broken)."""
    try:
        with zipfile.ZipFile(path) as z:
            return json.loads(z.read("resources/fcsmpc_build.json"))["build_hash"]
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def is_stale(name: str, path: Path, fmi: int = 2) -> bool:
    return built_hash(path) != build_hash(name, fmi)


def build(name: str, out: Path | None = None, fmi: int = 2) -> Path:
    """Build built-in FMU ``name`` (FMI ``fmi``.0) into ``out`` and return its path."""
    module = _module(name)
    chash, bhash = core_hash(), build_hash(name, fmi)
    target = fmu_file(name, out, fmi)
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="fcsmpc_build_") as tmp:
        tmp = Path(tmp)
        src_dir = tmp / "src"
        src_dir.mkdir()
        package = _vendor(src_dir, chash, package_name(name, fmi), fmi)
        wrapper = ROOT / "fmus" / f"{module}.py"
        script = src_dir / f"{module}_{bhash[:8]}.py"
        text = _rewrite(wrapper.read_text(), package, wrapper)
        if fmi == 3:  # pythonfmu3's builder finds the model class by 'Fmi3Slave' among its bases
            text, n = re.subn(r"^class (\w+)\(CoreSlave\):", r"class \1(CoreSlave, Fmi3Slave):", text, flags=re.M)
            if n != 1:
                raise BuildError(f"{wrapper}: expected one 'class X(CoreSlave):' line")
            text = text.replace("\nclass ", "\nfrom pythonfmu3 import Fmi3Slave\n\n\nclass ", 1)
        script.write_text(text)
        from fmus import loader

        no_loader = loader.why_not(fmi)
        info = src_dir / "fcsmpc_build.json"
        info.write_text(json.dumps({"name": name, "build_hash": bhash, "core_hash": chash,
                                    "core_package": package, "version": VERSION, "fmi": f"{fmi}.0",
                                    "python": loader.python_info(), "c_host_loader": no_loader is None},
                                   indent=1))
        tool = pythonfmu if fmi == 2 else _pythonfmu3()
        fmu = tool.FmuBuilder.build_FMU(
            script, dest=tmp / "out", project_files=[src_dir / package, info],
            needsExecutionTool="false", canHandleVariableCommunicationStepSize="true",
            canBeInstantiatedOnlyOncePerProcess="false")
        # the build imported the vendored package from this temporary folder: forget it,
        # or the next build in this process would look for its submodules here
        for mod in [m for m in sys.modules if m == script.stem or m.split(".")[0] == package]:
            del sys.modules[mod]
        sys.path[:] = [p for p in sys.path if p != str(src_dir)]
        if no_loader is None:   # loadable by a C/C++ host with nothing set (fmus/loader.py)
            with zipfile.ZipFile(fmu) as z:
                binaries = [n for n in z.namelist()
                            if n.startswith(f"binaries/{loader.PLATFORMS[fmi]}/") and n.endswith(".so")]
            if len(binaries) != 1:
                raise BuildError(f"{name}: expected one pythonfmu binary, found {binaries}")
            ident = binaries[0].rsplit("/", 1)[1][:-3]
            loader.install(Path(fmu), ident, loader.compile_loader(tmp / "loader.so", fmi=fmi), fmi)
        else:
            print(f"note: {name}: built for Python hosts only ({no_loader}); a C/C++ host needs "
                  "libpython preloaded", file=sys.stderr)
        _add_bytecode(Path(fmu), tmp / "pyc")
        partial = target.with_name(f".{target.name}.{os.getpid()}.part")
        shutil.copyfile(fmu, partial)
        os.replace(partial, target)
    return target


def _add_bytecode(fmu: Path, work: Path) -> None:
    """Add to ``fmu`` the bytecode of every Python file under ``resources/``, compiled by this
    Python (``__pycache__/*.cpython-3XY.pyc``, checked against the source's hash, PEP 552).

    A host imports an FMU's modules from the folder it extracted them to, which is new for
    every run, so without bytecode they are compiled at every instantiation (10-20 ms per
    FMU here); a host with another Python ignores these files, and an edited source is
    compiled anew (its hash differs), never run stale. pythonfmu's builder leaves
    ``__pycache__`` out of the archive, so they are added to the built archive."""
    with zipfile.ZipFile(fmu) as z:
        sources = [n for n in z.namelist() if n.startswith("resources/") and n.endswith(".py")]
        for name in sources:
            z.extract(name, work)
    with zipfile.ZipFile(fmu, "a", compression=zipfile.ZIP_DEFLATED) as z:
        for name in sources:
            pyc = importlib.util.cache_from_source(name)
            py_compile.compile(str(work / name), cfile=str(work / pyc), dfile=name, doraise=True,
                               invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
            z.write(work / pyc, pyc)


def _lock_file(path: Path) -> Path:
    """The lock of one FMU target, outside the output folder (``cosim build --out dist/``
    leaves only FMUs there): in the temporary directory, named by the target's path."""
    digest = hashlib.sha256(str(path.resolve()).encode()).hexdigest()[:16]
    return Path(tempfile.gettempdir()) / f"fcsmpc-build-{digest}.lock"


def ensure_built(name: str, out: Path | None = None, fmi: int = 2, on_start=None) -> tuple[Path, bool]:
    """Return (path, rebuilt): build ``name`` (FMI ``fmi``.0) if missing or stale;
    ``on_start(name)`` is called before a build starts.

    Processes sharing the folder (sweep workers) take a lock per FMU, so one builds and
    the others find it done; the write itself is atomic in any case.
    """
    path = fmu_file(name, out, fmi)
    if path.exists() and not is_stale(name, path, fmi):
        return path, False
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(_lock_file(path), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if path.exists() and not is_stale(name, path, fmi):
                return path, False
            if on_start:
                on_start(name)
            return build(name, out, fmi), True
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def build_all(out: Path | None = None, names=None, force: bool = False, progress=None,
              fmi: tuple[int, ...] = (2,), on_start=None) -> list[Path]:
    """Build the named (default all) built-in FMUs, for each FMI version in ``fmi``; skip
    up-to-date ones unless ``force``. ``on_start(name)`` before each build,
    ``progress(name, path, built)`` after each FMU."""
    paths = []
    for version in fmi:
        for name in names or BUILTIN:
            if force:
                if on_start:
                    on_start(name)
                path, done = build(name, out, version), True
            else:
                path, done = ensure_built(name, out, version, on_start)
            if progress:
                progress(name, path, done)
            paths.append(path)
    return paths
