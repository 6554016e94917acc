"""Environment faults are not bad input: a full disk or a read-only folder ends with exit
status 1 and one line naming the file, and a run that had started leaves a run.json saying
``failed`` and the whole rows written before the disk filled (issue 16). The disks are small
tmpfs mounts, so these tests need root (they are skipped elsewhere)."""
from __future__ import annotations

import csv
import json
import re
import sys
from pathlib import Path

import pytest

from cosim.cli import main
from cosim.engine.recorder import read_csv

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for small_disk
from small_disk import tmpfs  # noqa: E402




@pytest.fixture(params=["1m", "300k"])
def disk(tmp_path, request):
    """A small disk: a 0.2 s vsi-rl-fcs run writes about 1.4 MB of results.csv, in blocks of
    4096 rows (about 700 kB): 1 MB fills in the second block, 300 kB in the first."""
    with tmpfs(tmp_path / "disk", f"size={request.param}") as d:
        yield d


@pytest.fixture
def read_only(tmp_path):
    with tmpfs(tmp_path / "ro", "ro,size=1m") as d:
        yield d


PROGRESS = re.compile(r"^[\w.-]+: \d+ % after [\d.]+ s \(eta [\d.]+ s\)$")   # a slow run's progress lines


def lines(err):
    out = [x for x in err.splitlines() if x.strip() and not x.startswith("note: ") and not PROGRESS.match(x)]
    assert "Traceback" not in err
    return out


def test_a_full_disk_fails_the_run_and_says_so(disk, capsys, built):
    out = disk / "run"
    status = main(["run", "vsi-rl-fcs", "--out", str(out)])
    err = lines(capsys.readouterr().err)
    assert status == 1 and len(err) == 1, err
    assert "No space left on device" in err[0] and "results.csv" in err[0] and "environment fault" in err[0]
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "failed" and "No space left on device" in info["error"]["message"]
    assert not (out / "run.json.part").exists()
    cols, data = read_csv(out / "results.csv")     # whole rows only: the half row is cut
    assert data.shape[0] > 1000 and data.shape[1] == len(cols)
    assert data[-1, 0] < 0.2
    with open(out / "results.csv", newline="") as f:   # every row whole
        assert {len(r) for r in csv.reader(f)} == {len(cols)}


def test_a_read_only_folder_is_one_line(read_only, capsys, built):
    status = main(["run", "vsi-rl-fcs", "--set", "stop_time=0.01", "--out", str(read_only / "run")])
    err = lines(capsys.readouterr().err)
    assert status == 1 and len(err) == 1, err
    assert "Read-only file system" in err[0] and str(read_only / "run") in err[0]
    status = main(["export-ssp", "vsi-rl-fcs", "-o", str(read_only / "s.ssp")])
    err = lines(capsys.readouterr().err)
    assert status == 1 and len(err) == 1 and "Read-only file system" in err[0], err


def test_exports_on_a_full_disk_name_the_file_and_leave_no_half_export(tmp_path, capsys, built):
    with tmpfs(tmp_path / "small", "size=300k") as small:   # less than one built FMU
        status = main(["export-osp", "vsi-rl-fcs", "-o", str(small / "osp")])
        err = capsys.readouterr().err.splitlines()     # no notes before the error either
        assert status == 1 and len(err) == 1 and "No space left on device" in err[0], err
        assert str(small / "osp") in err[0]                  # ours, not the FMU it copies from
        assert list((small / "osp").iterdir()) == []
        status = main(["export-ssp", "vsi-rl-fcs", "-o", str(small / "s.ssp")])
        err = lines(capsys.readouterr().err)
        assert status == 1 and len(err) == 1 and str(small / "s.ssp") in err[0], err
        assert sorted(p.name for p in small.iterdir()) == ["osp"]   # no s.ssp.part
