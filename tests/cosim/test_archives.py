"""Hostile archives get nowhere (issue 16): an FMU or SSP over the caps on uncompressed size
or member count, or with a member that points outside the archive, is refused before
anything is extracted; an FMU without a binary for this platform is refused at prepare.
Each is exit 2 with one line and nothing written. ``cosim validate`` reports each as a
problem; ``cosim plot`` on a folder whose run.json is not JSON is one line, exit 2."""
from __future__ import annotations

import struct
import subprocess
import sys
import time
import zipfile
import zlib
from pathlib import Path

import fmpy
import pytest

from cosim import experiment
from cosim.cli import main
from cosim.engine import archive
from cosim.engine.errors import ConfigError

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for cli_output
from cli_output import one_line  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
MIB = 1 << 20
# 2100 MiB of zeros (more than the 2 GiB default cap) deflated to 2.2 MB: a raw deflate
# stream of one 1 MiB block of zeros after a full flush is the same bytes every time, so
# the block is repeated. Its CRC-32, computed once with zlib.crc32 over the 2100 blocks
# (zipfile's testzip() reads the archive back without error: checked when this was written,
# 6 s, too slow to repeat here).
BOMB_MIB, BOMB_CRC = 2100, 0xB1A18733


def _bomb_stream(mib: int) -> bytes:
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    block = c.compress(bytes(MIB)) + c.flush(zlib.Z_FULL_FLUSH)
    return block * mib + c.flush()


def raw_zip(path: Path, entries) -> Path:
    """A zip file written byte by byte: ``entries`` are (name, method, data as stored, CRC,
    uncompressed size), what the headers declare is what is given (method 0 stored, 8 deflated)."""
    out, central = bytearray(), bytearray()
    for name, method, data, crc, size in entries:
        n, offset = name.encode(), len(out)
        out += struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, method, 0, 0x21, crc, len(data), size,
                           len(n), 0) + n + data
        central += struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, 0, method, 0, 0x21, crc,
                               len(data), size, len(n), 0, 0, 0, 0, 0, offset) + n
    out += central + struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, len(entries), len(entries),
                                 len(central), len(out), 0)
    path.write_bytes(bytes(out))
    return path


def stored(name: str, data: bytes):
    return name, 0, data, zlib.crc32(data), len(data)


def members_of(src: Path, skip=lambda name: False) -> list:
    """A built archive's members, as raw_zip entries (stored)."""
    with zipfile.ZipFile(src) as z:
        return [stored(i.filename, z.read(i)) for i in z.infolist() if not skip(i.filename)]


def bomb_entry(name="resources/zeros.bin"):
    return name, 8, _bomb_stream(BOMB_MIB), BOMB_CRC, BOMB_MIB * MIB


def config_for(tmp_path: Path, fmu: Path, name="hostile") -> Path:
    """The vsi_rl plant alone (its inputs keep their start values)."""
    p = tmp_path / f"{name}.toml"
    p.write_text(f'stop_time = 0.001\n[[fmus]]\nname = "plant"\nfmu = "{fmu}"\nstep = 25e-6\n')
    return p


@pytest.fixture
def opened(monkeypatch):
    """The members any zipfile.ZipFile.open reads, from now on (nothing extracted: none)."""
    names = []
    real = zipfile.ZipFile.open

    def spy(self, name, *a, **k):
        names.append(getattr(name, "filename", name))
        return real(self, name, *a, **k)

    monkeypatch.setattr(zipfile.ZipFile, "open", spy)
    return names


def _temp_dirs() -> set[str]:
    import tempfile

    return {p.name for p in Path(tempfile.gettempdir()).iterdir() if p.name.startswith(("cosim_", "cosim-ssp-"))}


def run_refused(capsys, cfg, out: Path) -> str:
    """``cosim run cfg --out out``: exit 2, one line, no run folder; the line."""
    status = main(["run", str(cfg), "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2, err
    assert not out.exists()
    return one_line(err)


# --- the caps -------------------------------------------------------------------------------

def test_a_zip_bomb_fmu_is_refused_before_extraction_at_start_up_cost(tmp_path, built):
    fmu = raw_zip(tmp_path / "bomb.fmu", members_of(built["vsi_rl"]) + [bomb_entry()])
    assert fmu.stat().st_size < 5 * MIB
    cfg, out = config_for(tmp_path, fmu), tmp_path / "out"

    def refused(config):
        t0 = time.monotonic()
        proc = subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(config), "--out", str(out)],
                              check=False, cwd=ROOT, capture_output=True, text=True, timeout=60)
        return proc, time.monotonic() - t0

    # against the same command refused for a missing FMU (start-up and config only), measured
    # beside it: no absolute time, as the machines differ; extracting 2 GB would take seconds
    _, t_missing = refused(config_for(tmp_path, tmp_path / "missing.fmu", name="missing"))
    proc, t_bomb = refused(cfg)
    print(f"bomb refused after {t_bomb:.2f} s from process start; a missing FMU after {t_missing:.2f} s")
    assert t_bomb < 3 * t_missing
    assert proc.returncode == 2, proc.stderr
    line = one_line(proc.stderr)
    assert str(fmu) in line and "fmus[0].fmu" in line and "more than the limit of 2147483648" in line, line
    assert not out.exists()


def test_a_zip_bomb_fmu_reads_no_member(tmp_path, capsys, built, opened):
    fmu = raw_zip(tmp_path / "bomb.fmu", members_of(built["vsi_rl"]) + [bomb_entry()])
    opened.clear()
    before = _temp_dirs()
    line = run_refused(capsys, config_for(tmp_path, fmu), tmp_path / "out")
    assert "uncompressed" in line
    assert opened == [] and _temp_dirs() == before   # not even modelDescription.xml was read


def test_a_zip_bomb_ssp_is_refused_before_extraction(tmp_path, capsys, built, opened):
    good = experiment.export_ssp(experiment.load("vsi-rl-fcs"), tmp_path / "good.ssp")
    ssp = raw_zip(tmp_path / "bomb.ssp", members_of(good) + [bomb_entry()])
    opened.clear()
    before = _temp_dirs()
    t0 = time.monotonic()
    line = run_refused(capsys, ssp, tmp_path / "out")
    assert time.monotonic() - t0 < 2.0
    assert line.startswith(f"cosim run: error: {ssp}: ") and "more than the limit of 2147483648" in line, line
    assert opened == [] and _temp_dirs() == before


def test_the_member_count_cap(tmp_path, capsys, built, opened):
    pad = [stored(f"resources/pad/{k}", b"") for k in range(archive.MAX_MEMBERS)]
    fmu = raw_zip(tmp_path / "many.fmu", members_of(built["vsi_rl"]) + pad)
    opened.clear()
    line = run_refused(capsys, config_for(tmp_path, fmu), tmp_path / "out")
    assert str(fmu) in line and "more than the limit of 10000" in line and opened == [], line
    good = experiment.export_ssp(experiment.load("vsi-rl-fcs"), tmp_path / "good.ssp")
    ssp = raw_zip(tmp_path / "many.ssp", members_of(good) + pad)
    opened.clear()
    line = run_refused(capsys, ssp, tmp_path / "out")
    assert "members, more than the limit of 10000" in line and opened == [], line


def test_the_caps_are_set_by_environment_variables(tmp_path, monkeypatch):
    z = tmp_path / "eight.zip"
    with zipfile.ZipFile(z, "w", zipfile.ZIP_DEFLATED) as f:
        f.writestr("a.bin", bytes(8 * MIB))
        f.writestr("b.txt", "b")
    archive.check(z)  # under the defaults
    monkeypatch.setenv(archive.BYTES_ENV, str(4 * MIB))
    with pytest.raises(archive.ArchiveError, match="more than the limit of 4194304"):
        archive.extract(z, tmp_path / "x")
    assert not (tmp_path / "x").exists()
    monkeypatch.setenv(archive.BYTES_ENV, str(9 * MIB))
    monkeypatch.setenv(archive.MEMBERS_ENV, "1")
    with pytest.raises(archive.ArchiveError, match="2 members, more than the limit of 1"):
        archive.check(z)
    monkeypatch.setenv(archive.MEMBERS_ENV, "lots")
    with pytest.raises(ConfigError, match="FCSMPC_MAX_ARCHIVE_MEMBERS: expected a whole number"):
        archive.check(z)


def test_a_header_that_lies_about_the_size_gets_no_further_than_it_says(tmp_path):
    """The headers say 10 bytes; the stream holds 5 MiB of zeros. zipfile stops at the 10
    bytes: with the CRC of the whole stream the member fails (and is not left behind), with
    the CRC of its first 10 bytes it is those 10 bytes."""
    data = zlib.compress(bytes(5 * MIB))[2:-4]   # raw deflate
    z = raw_zip(tmp_path / "lie.zip", [("a.bin", 8, data, zlib.crc32(bytes(5 * MIB)), 10)])
    with pytest.raises(archive.ArchiveError, match="cannot extract the archive: Bad CRC-32"):
        archive.extract(z, tmp_path / "x")
    assert list((tmp_path / "x").iterdir()) == []
    z = raw_zip(tmp_path / "lie.zip", [("a.bin", 8, data, zlib.crc32(bytes(10)), 10)])
    archive.extract(z, tmp_path / "y")
    assert (tmp_path / "y" / "a.bin").read_bytes() == bytes(10)


def test_extraction_counts_what_it_writes(tmp_path, monkeypatch):
    """Were a member's stream to give more than its header says, the count stops it."""
    import io

    z = raw_zip(tmp_path / "small.zip", [stored("a.bin", bytes(10))])
    monkeypatch.setenv(archive.BYTES_ENV, "1000")
    monkeypatch.setattr(zipfile.ZipFile, "open", lambda self, *a, **k: io.BytesIO(bytes(3 * MIB)))
    with pytest.raises(archive.ArchiveError, match="more than 1000 bytes uncompressed"):
        archive.extract(z, tmp_path / "x")
    assert list((tmp_path / "x").iterdir()) == []


# --- member paths ---------------------------------------------------------------------------

@pytest.mark.parametrize("member", ["{tmp}/abs-evil.txt", "../evil.txt", "resources/../../evil.txt",
                                    "..\\evil.txt", "C:evil.txt"])
def test_an_fmu_member_outside_the_archive_is_a_config_error(tmp_path, capsys, built, member):
    member = member.format(tmp=tmp_path)   # an absolute path
    fmu = raw_zip(tmp_path / "evil.fmu", members_of(built["vsi_rl"]) + [stored(member, b"x")])
    line = run_refused(capsys, config_for(tmp_path, fmu), tmp_path / "out")
    assert line.startswith("cosim run: error: ") and str(fmu) in line and "fmus[0].fmu" in line, line
    assert f"archive member {member!r} points outside the archive" in line, line
    assert not (tmp_path / "evil.txt").exists() and not (tmp_path / "abs-evil.txt").exists()


def test_an_ssp_member_outside_the_archive_is_a_config_error(tmp_path, capsys, built):
    good = experiment.export_ssp(experiment.load("vsi-rl-fcs"), tmp_path / "good.ssp")
    ssp = raw_zip(tmp_path / "evil.ssp", members_of(good) + [stored("../evil.txt", b"x")])
    line = run_refused(capsys, ssp, tmp_path / "out")
    assert f"{ssp}: archive member '../evil.txt' points outside the archive" in line, line
    assert not (tmp_path / "evil.txt").exists()


@pytest.mark.parametrize("hostile", ["bomb", "evil"])
def test_an_fmu_in_an_ssp_is_checked_before_it_is_read(tmp_path, capsys, built, opened, hostile):
    extra = bomb_entry() if hostile == "bomb" else stored("../evil.txt", b"x")
    inner = raw_zip(tmp_path / "inner.fmu", members_of(built["vsi_rl"]) + [extra])
    good = experiment.export_ssp(experiment.load("vsi-rl-fcs"), tmp_path / "good.ssp")
    entries = [stored(e[0], inner.read_bytes()) if e[0] == "resources/vsi_rl.fmu" else e for e in members_of(good)]
    ssp = raw_zip(tmp_path / f"{hostile}.ssp", entries)
    opened.clear()
    line = run_refused(capsys, ssp, tmp_path / "out")
    words = "more than the limit of 2147483648" if hostile == "bomb" else "'../evil.txt' points outside"
    assert line.startswith(f"cosim run: error: {ssp}: resources/vsi_rl.fmu: ") and words in line, line
    assert "modelDescription.xml" not in opened   # neither the SSP's FMU nor its model description read


# --- binaries -------------------------------------------------------------------------------

def without(tmp_path: Path, built, prefix: str, name: str) -> Path:
    return raw_zip(tmp_path / name, members_of(built["vsi_rl"], lambda n: n.startswith(prefix)))


def test_an_fmu_without_a_binary_for_this_platform_is_refused_at_prepare(tmp_path, capsys, built, monkeypatch):
    from cosim.engine import master

    monkeypatch.setattr(master, "extract", lambda *a: pytest.fail("an FMU was extracted"))
    want = f"binaries/{fmpy.platform}/VsiRlPlant{fmpy.sharedLibraryExtension}"
    other = without(tmp_path, built, f"binaries/{fmpy.platform}/", "other.fmu")
    line = run_refused(capsys, config_for(tmp_path, other), tmp_path / "out")
    assert str(other) in line and "fmus[0].fmu" in line, line
    assert f"no binary for this platform (looked for {want}); it has binaries for win64" in line, line
    bare = without(tmp_path, built, "binaries/", "bare.fmu")
    line = run_refused(capsys, config_for(tmp_path, bare), tmp_path / "out")
    assert str(bare) in line and f"(looked for {want}); it has no binaries" in line, line


# --- cosim validate -------------------------------------------------------------------------

def test_validate_reports_archive_problems(tmp_path, capsys, built):
    evil = raw_zip(tmp_path / "evil.fmu", members_of(built["vsi_rl"]) + [stored("../evil.txt", b"x")])
    other = without(tmp_path, built, f"binaries/{fmpy.platform}/", "other.fmu")
    bare = without(tmp_path, built, "binaries/", "bare.fmu")
    bomb = raw_zip(tmp_path / "bomb.fmu", members_of(built["vsi_rl"]) + [bomb_entry()])
    assert main(["validate", str(built["vsi_rl"])]) == 0
    assert capsys.readouterr().out.strip() == f"{built['vsi_rl']}: no problems"
    for fmu, words in ((evil, "archive member '../evil.txt' points outside the archive"),
                       (other, "no binary for this platform"), (bare, "it has no binaries"),
                       (bomb, "more than the limit of 2147483648")):
        t0 = time.monotonic()
        assert main(["validate", str(fmu)]) == 1
        assert time.monotonic() - t0 < 2.0
        out = capsys.readouterr().out
        assert out.startswith(f"{fmu}: 1 problem(s)\n") and words in out, out
    assert not (tmp_path / "evil.txt").exists()


# --- cosim plot -----------------------------------------------------------------------------

@pytest.mark.parametrize("text", ['{"status": "ok", ', "[1, 2]", "\udcff"])
def test_plot_on_a_run_json_that_is_not_json(tmp_path, capsys, text):
    d = tmp_path / "run"
    d.mkdir()
    (d / "run.json").write_bytes(text.encode("utf-8", "surrogateescape"))
    (d / "results.csv").write_text("time,plant.ia\n0,0\n")
    assert main(["plot", str(d)]) == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"cosim plot: error: {d / 'run.json'}: ") and "run.json cosim run writes" in line, line
    assert sorted(p.name for p in d.iterdir()) == ["results.csv", "run.json"]


def test_inspect_and_compare_check_the_archive_first(tmp_path, capsys, built, opened):
    """The two other commands that open an FMU given by path: exit 2, one line, no member read."""
    fmu = raw_zip(tmp_path / "bomb.fmu", members_of(built["vsi_rl"]) + [bomb_entry()])
    opened.clear()
    assert main(["inspect", str(fmu)]) == 2
    assert "uncompressed" in one_line(capsys.readouterr().err)
    mapfile = tmp_path / "map.toml"
    mapfile.write_text('instance = "plant"\n[variables]\nR = "R"\n')
    out = tmp_path / "cmp"
    assert main(["compare", "vsi-rl-fcs", "--plant", str(fmu), "--map", str(mapfile), "--out", str(out)]) == 2
    line = one_line(capsys.readouterr().err)
    assert "--plant" in line and "uncompressed" in line, line
    assert opened == [] and not out.exists()


def _rewritten(src: Path, dest: Path, edit) -> Path:
    """``src`` copied member by member (deflated) into ``dest``, ``edit(zout)`` adding more."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            zout.writestr(item.filename, zin.read(item))
        edit(zout)
    return dest


def _set_encrypted_flag(path: Path, member: str) -> None:
    """Bit 0 of the general-purpose flags of ``member``, in its local header and in the
    central directory (APPNOTE 4.4.4)."""
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(member)
    data[info.header_offset + 6] |= 0x1
    name = member.encode()
    at = 0
    while True:
        at = data.index(struct.pack("<I", 0x02014B50), at)
        n = struct.unpack_from("<H", data, at + 28)[0]
        if data[at + 46:at + 46 + n] == name:
            data[at + 8] |= 0x1
            break
        at += 4
    path.write_bytes(bytes(data))
    with zipfile.ZipFile(path) as z:
        assert z.getinfo(member).flag_bits & 0x1


def test_encrypted_and_file_and_folder_members_are_refused_before_extraction(tmp_path, capsys, built):
    def encrypted(z):   # zipfile writes no encrypted member: the flag is set afterwards
        z.writestr("resources/secret.bin", b"x")

    def file_and_folder(z):
        z.writestr("documentation", b"a file")
        z.writestr("documentation/index.html", b"and a folder")

    for name, edit, words in (("enc", encrypted, "'resources/secret.bin' is encrypted"),
                              ("dup", file_and_folder, "'documentation' is a file and a folder")):
        fmu = _rewritten(built["vsi_rl"], tmp_path / f"{name}.fmu", edit)
        if name == "enc":
            _set_encrypted_flag(fmu, "resources/secret.bin")
        line = run_refused(capsys, config_for(tmp_path, fmu, name), tmp_path / f"out_{name}")
        assert words in line and "fmus[0].fmu" in line, line


def test_corrupt_data_in_an_ssp_is_a_config_error(tmp_path, capsys, built):
    """Compressed bytes that do not inflate (zlib.error): one line, exit 2, not a traceback."""
    good = experiment.export_ssp(experiment.load("vsi-rl-fcs"), tmp_path / "good.ssp")
    data = bytearray(good.read_bytes())
    with zipfile.ZipFile(good) as z:
        info = z.getinfo("SystemStructure.ssd")
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    for k in range(start, start + min(64, info.compress_size)):   # the deflate stream's first bytes
        data[k] ^= 0xFF
    bad = tmp_path / "bad.ssp"
    bad.write_bytes(bytes(data))
    line = run_refused(capsys, bad, tmp_path / "out")
    assert f"{bad}: cannot extract the archive" in line, line
