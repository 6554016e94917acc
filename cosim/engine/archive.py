"""Archives (``.fmu``, ``.ssp``: zip files) looked at before anything is taken out of them.

Every archive is read from its central directory first (:func:`members`) and refused, with
nothing extracted, when

- it holds more than ``FCSMPC_MAX_ARCHIVE_MEMBERS`` members (default 10 000), or its
  members' uncompressed sizes add up to more than ``FCSMPC_MAX_ARCHIVE_BYTES`` (default
  2 GiB = 2 147 483 648 bytes): environment variables, a whole number each, read at each
  call (the defaults are :data:`MAX_MEMBERS` and :data:`MAX_BYTES`);
- a member's path is absolute (``/x``, ``\\x``), names a drive (``C:x``) or has a ``..``
  part (``/`` and ``\\`` both count as separators): it would point outside the folder.

:func:`extract` then writes the members one by one and counts what it writes: zipfile
stops decompressing a member at its declared size and checks its CRC, so a header that
lies about the size fails the member (a corrupt archive, not left behind); the count is a
second guard that does not rely on zipfile. An FMU is also refused when it has no binary for this
platform (:func:`read_checked`: the shared library fmpy would load, ``binaries/linux64/X.so``
for FMI 2.0, ``binaries/x86_64-linux/X.so`` for FMI 3.0), naming the platforms it has.

Problems are :class:`ArchiveError` (a ValueError naming the archive, and the member where
there is one); the layers above turn them into config errors.
"""
from __future__ import annotations

import os
import zipfile
import zlib
from pathlib import Path, PurePosixPath

from cosim.engine.errors import ConfigError

MAX_BYTES = 2 * 1024 ** 3     #: default cap on the sum of members' uncompressed sizes
MAX_MEMBERS = 10_000          #: default cap on the number of members
BYTES_ENV, MEMBERS_ENV = "FCSMPC_MAX_ARCHIVE_BYTES", "FCSMPC_MAX_ARCHIVE_MEMBERS"
_CHUNK = 1 << 20


class ArchiveError(ValueError):
    """An archive refused: ``path`` and ``reason`` (``str()`` is ``"path: reason"``)."""

    def __init__(self, path, reason: str):
        self.path, self.reason = str(path), reason
        super().__init__(f"{path}: {reason}")


def limits() -> tuple[int, int]:
    """(max uncompressed bytes, max members), from the environment or the defaults."""
    out = []
    for env, default in ((BYTES_ENV, MAX_BYTES), (MEMBERS_ENV, MAX_MEMBERS)):
        text = os.environ.get(env, "").strip()
        if not text:
            out.append(default)
            continue
        try:
            value = int(text)
        except ValueError:
            value = 0
        if value < 1:
            raise ConfigError(f"expected a whole number >= 1, got {text!r}", key=env)
        out.append(value)
    return out[0], out[1]


def unsafe_name(name: str) -> bool:
    """Whether a member's path would point outside the folder it is extracted to."""
    parts = PurePosixPath(name.replace("\\", "/")).parts
    return name.startswith(("/", "\\")) or ".." in parts or (bool(parts) and ":" in parts[0])


def open_zip(path) -> zipfile.ZipFile:
    """The archive, opened; ArchiveError if it is not a zip file."""
    try:
        return zipfile.ZipFile(path)
    except FileNotFoundError:
        raise ArchiveError(path, "no such file") from None
    except (zipfile.BadZipFile, OSError, ValueError) as e:
        raise ArchiveError(path, f"not a zip archive: {e}") from None


def members(z: zipfile.ZipFile, path) -> list[zipfile.ZipInfo]:
    """The members of an open archive, after the caps and the member paths are checked
    (from the central directory alone: nothing is decompressed)."""
    infos = z.infolist()
    _caps(infos, path)
    files = set()
    for i in infos:
        if unsafe_name(i.filename):
            raise ArchiveError(path, f"archive member {i.filename!r} points outside the archive")
        if i.flag_bits & 0x1:
            raise ArchiveError(path, f"archive member {i.filename!r} is encrypted")
        if not i.is_dir():
            files.add(PurePosixPath(i.filename.replace("\\", "/")).as_posix())
    for name in files:   # a member that is a file and also a folder of others cannot be extracted
        for parent in PurePosixPath(name).parents:
            if parent.as_posix() in files:
                raise ArchiveError(path, f"archive member {parent.as_posix()!r} is a file and a folder "
                                         f"(of {name!r})")
    return infos


def _caps(infos, path) -> None:
    max_bytes, max_members = limits()
    if len(infos) > max_members:
        raise ArchiveError(path, f"{len(infos)} members, more than the limit of {max_members} "
                                 f"(set {MEMBERS_ENV} to allow more)")
    total = sum(i.file_size for i in infos)
    if total > max_bytes:
        raise ArchiveError(path, f"{total} bytes uncompressed, more than the limit of {max_bytes} "
                                 f"(set {BYTES_ENV} to allow more); nothing extracted")


def check(path) -> list[zipfile.ZipInfo]:
    """:func:`members` of the archive at ``path``."""
    with open_zip(path) as z:
        return members(z, path)


def running_member(name: str) -> bool:
    """Whether an FMU's member is needed to run it here: the model description, this
    platform's binaries and the resources (not other platforms' binaries, the sources or
    the documentation)."""
    import fmpy

    top = name.split("/", 1)[0]
    if top == "binaries":
        return name.split("/")[1:2] in ([fmpy.platform], [fmpy.platform_tuple])
    return top not in ("sources", "documentation")


def extract(path, dest, keep=None) -> Path:
    """Extract the archive at ``path`` into ``dest`` (made if need be) after :func:`members`
    accepts it, counting the bytes written against the cap; ``dest``. With ``keep`` (a test
    of the member's name, such as :func:`running_member`), only the members it passes."""
    dest = Path(dest)
    max_bytes, _ = limits()
    with open_zip(path) as z:
        infos = members(z, path)
        written = 0
        made = set()
        try:
            dest.mkdir(parents=True, exist_ok=True)
            for info in infos:
                name = info.filename.replace("\\", "/")
                if keep is not None and not keep(name):
                    continue
                parts = PurePosixPath(name).parts
                if not parts:
                    continue
                target = dest.joinpath(*parts)
                if info.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                if target.parent not in made:
                    target.parent.mkdir(parents=True, exist_ok=True)
                    made.add(target.parent)
                try:
                    with z.open(info) as src, open(target, "wb") as out:
                        while chunk := src.read(_CHUNK):
                            written += len(chunk)
                            if written > max_bytes:
                                raise ArchiveError(path, f"more than {max_bytes} bytes uncompressed "
                                                         f"(set {BYTES_ENV} to allow more)")
                            out.write(chunk)
                except BaseException:
                    target.unlink(missing_ok=True)  # no partial member left behind
                    raise
        except ArchiveError:
            raise
        except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, ValueError, EOFError,
                zlib.error, RuntimeError) as e:   # zlib.error: corrupt data; RuntimeError: encrypted
            raise ArchiveError(path, f"cannot extract the archive: {e}") from None
    return dest


def _expected_binary(md) -> str:
    """The member fmpy loads for this model description on this platform."""
    import fmpy

    folder = fmpy.platform_tuple if str(md.fmiVersion).startswith("3") else fmpy.platform
    return f"binaries/{folder}/{md.coSimulation.modelIdentifier}{fmpy.sharedLibraryExtension}"


def platforms(names) -> list[str]:
    """The platform folders under ``binaries/`` that hold a file, sorted."""
    found = set()
    for n in names:
        parts = n.split("/")
        if len(parts) >= 3 and parts[0] == "binaries" and parts[1] and parts[-1]:
            found.add(parts[1])
    return sorted(found)


def binary_problem(infos, path, md) -> str | None:
    """Why the FMU cannot be loaded on this platform (no binary), or None."""
    if md.coSimulation is None:
        return None
    names = {i.filename for i in infos}
    want = _expected_binary(md)
    if want in names:
        return None
    has = platforms(names)
    sources = any(n.startswith("sources/") and not n.endswith("/") for n in names)
    if has:
        what = f"it has binaries for {', '.join(has)}"
    else:
        what = "it has no binaries" + (" (source code only)" if sources else "")
    return f"no binary for this platform (looked for {want}); {what}"


def read_checked(path):
    """The model description of the FMU at ``path``, read after :func:`check` accepted the
    archive (nothing of a hostile one is read), then refused if it has no binary for this
    platform. ArchiveError (a ValueError) if not."""
    from cosim.engine import fmi   # looked up at call time (tests count the reads)

    infos = check(path)
    md = fmi.read_fmu(path)
    problem = binary_problem(infos, path, md)
    if problem:
        raise ArchiveError(path, problem)
    return md


def fmu_problems(path) -> tuple[list[str], bool]:
    """What ``cosim validate`` adds to fmpy's checks of the XML: (problems, whether the
    model description may be read at all). Unsafe member paths and a missing binary are
    problems; an archive over the caps is one too, and its contents are not read further."""
    from fmpy import read_model_description

    with open_zip(path) as z:
        infos = z.infolist()
        try:
            _caps(infos, path)
        except ArchiveError as e:
            return [e.reason], False
        out = [f"archive member {i.filename!r} points outside the archive"
               for i in infos if unsafe_name(i.filename)]
    try:
        md = read_model_description(str(path), validate=False)
    except Exception:  # fmpy's own validation reports an unreadable model description
        return out, True
    problem = binary_problem(infos, path, md)
    return out + ([problem] if problem else []), True
