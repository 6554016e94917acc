"""The archive itself: what is written into it (byte for byte the same for the same
config) and what is taken out of it (nothing that points outside the archive)."""
from __future__ import annotations

import zipfile
from pathlib import Path

from cosim.engine import archive
from cosim.engine.config import Config
from cosim.engine.errors import ConfigError
from cosim.interop.ssp.names import _FIXED_DATE, SSD


def add(z: zipfile.ZipFile, name: str, data: bytes, compression: int) -> None:
    info = zipfile.ZipInfo(name, date_time=_FIXED_DATE)
    info.compress_type = compression
    info.external_attr = 0o644 << 16
    z.writestr(info, data)


def member_names(cfg: Config) -> tuple[dict, dict]:
    """instance -> "resources/<file>.fmu", and archive name -> FMU file (each file once)."""
    by_file, files, sources = {}, {}, {}
    for spec in cfg.fmus:
        key = Path(spec.path).resolve()
        if key not in by_file:
            stem, suffix = Path(spec.path).stem, Path(spec.path).suffix or ".fmu"
            arc, n = f"resources/{stem}{suffix}", 1
            while arc in files:
                n += 1
                arc = f"resources/{stem}_{n}{suffix}"
            by_file[key] = arc
            files[arc] = spec.path
        sources[spec.name] = by_file[key]
    return sources, files


def extract(path: Path, dest: Path) -> None:
    """Extract an SSP archive into ``dest`` through :func:`cosim.engine.archive.extract`:
    over the caps on members and uncompressed size, or with a member that points outside
    the archive, it is refused before anything is extracted; so is each FMU in it before
    its model description is read. A ConfigError naming the archive (and the FMU in it)."""
    file = str(path)
    if not Path(path).exists():
        raise ConfigError("config file not found", file)
    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
    except (zipfile.BadZipFile, OSError, ValueError) as e:
        raise ConfigError(f"not an SSP archive (expected a zip file): {e}", file) from None
    if SSD not in names:
        raise ConfigError(f"no {SSD} in the archive (it holds {', '.join(names[:8]) or 'nothing'})", file)
    try:
        archive.extract(path, dest)
    except archive.ArchiveError as e:
        raise ConfigError(e.reason, file) from None
    for n in names:  # the FMUs in it, before anything reads them
        if n.lower().endswith(".fmu") and (Path(dest) / n).is_file():
            try:
                archive.check(Path(dest) / n)
            except archive.ArchiveError as e:
                raise ConfigError(f"{n}: {e.reason}", file) from None
