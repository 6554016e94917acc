"""Bad input to ``cosim sweep`` is one line and exit 2 with nothing written under --out, found
before the sweep's first line is printed; environment faults (a scheduler nobody answers
at, a full disk) are one line and exit 1, naming the address or the file (issue 16)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cosim import sweeps as sweep
from cosim.cli import main
from cosim.engine.errors import ConfigError

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for small_disk
from small_disk import tmpfs  # noqa: E402
import cli_output  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TINY = "stop_time=0.02"


def one_line(capsys) -> str:
    cap = capsys.readouterr()
    err = cli_output.one_line(cap.err)
    assert "sweep of" not in err and cap.out == "", (cap.out, err)
    return err


def cosim(*args, env=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "cosim.cli", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout, env=dict(os.environ, PYTHONPATH=str(ROOT), **(env or {})))


@pytest.mark.parametrize("address, why", [
    ("not a url", "missing port number"),
    ("tcp://host", "missing port number"),
    ("tcp://host:abc", "invalid literal"),
    ("foo://host:1", "unknown address scheme"),
    ("tcp://:8786", "no host name"),
    ("tcp://host:99999", "outside 1..65535"),
])
def test_a_malformed_scheduler_address_is_bad_input(tmp_path, capsys, address, why):
    out = tmp_path / "o"
    assert main(["sweep", "vsi-rl-fcs", "--grid", "Ts=1e-4", "--set", TINY, "--scheduler", address,
                 "--out", str(out)]) == 2
    err = one_line(capsys)
    assert "--scheduler: " in err and repr(address) in err and why in err, err
    assert not out.exists()
    assert sweep.scheduler_address("tcp://127.0.0.1:8786") == "tcp://127.0.0.1:8786"


def test_a_scheduler_nobody_answers_at_is_one_line_and_nothing_written(tmp_path):
    out = tmp_path / "o"
    r = cosim("sweep", "vsi-rl-fcs", "--grid", "Ts=1e-4", "--set", TINY, "--scheduler", "tcp://127.0.0.1:1",
              "--out", str(out), env={"DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "1s"})
    err = r.stderr.strip()
    assert r.returncode == 1 and len(err.splitlines()) == 1, err
    assert "cannot connect to the Dask scheduler at tcp://127.0.0.1:1 (--scheduler)" in err, err
    assert "environment fault" in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("where, words", [
    ("f", "f is a file; expected a folder"),
    ("f/x", "is a file, not a folder"),
])
def test_an_out_that_is_or_lies_under_a_file_is_bad_input(tmp_path, capsys, where, words):
    (tmp_path / "f").write_text("mine\n")
    assert main(["sweep", "vsi-rl-fcs", "--grid", "Ts=1e-4", "--set", TINY, "--out", str(tmp_path / where)]) == 2
    err = one_line(capsys)
    assert "--out: " in err and words in err, err
    assert (tmp_path / "f").read_text() == "mine\n"


@pytest.mark.parametrize("args, point, words", [
    (["--grid", "plant.Lx=1e-3,2e-3"], "point p0000 (plant.Lx=1e-3)", "instance 'plant' has no variable 'Lx'"),
    (["--grid", "Ts=1e-4", "--set", "stop_time=1e12"], "point p0000 (stop_time=1e12 Ts=1e-4)", "FMU steps"),
    (["--grid", "stop_time=0.02,1e12"], "point p0001 (stop_time=1e12)", "FMU steps"),
    (["--grid", "Ts=1e-4", "--grid", "ctrl.Ts=abc"], "point p0000 (Ts=1e-4 ctrl.Ts=abc)", "ctrl.Ts is a Real: expected a number"),
])
def test_every_point_is_checked_against_the_fmus_before_anything(tmp_path, capsys, built, args, point, words):
    out = tmp_path / "o"
    assert main(["sweep", "vsi-rl-fcs", *args, "--out", str(out)]) == 2
    err = one_line(capsys)
    assert point in err and words in err, err
    assert not out.exists()


def test_model_descriptions_are_read_once_per_fmu_file(built, monkeypatch):
    import cosim.engine.fmi

    read = []
    real = cosim.engine.fmi.read_fmu
    monkeypatch.setattr(cosim.engine.fmi, "read_fmu", lambda path, *a, **k: (read.append(Path(path).name),
                                                                            real(path, *a, **k))[1])
    points = sweep.grid_points("vsi-rl-fcs", ["Ts=1e-4,2e-4,3e-4", "plant.R=8,10"], sets=[TINY])
    assert len(points) == 6
    assert sorted(read) == ["fcs_mpc.fmu", "vsi_rl.fmu"]
    # what run_points plans with is what was checked
    checked = sweep.check_points(points)
    assert set(checked) == {p.id for p in points}
    cfg, mds = checked["p0005"]
    assert cfg.fmu("plant").name == "plant" and set(mds) == {"plant", "ctrl"}
    with pytest.raises(ConfigError, match=r"^point p0001 \(plant\.Lx=2\): "):
        sweep.check_points([sweep.Point(0, "vsi-rl-fcs", [TINY]), sweep.Point(1, "vsi-rl-fcs", ["plant.Lx=2"])])




def test_a_full_disk_names_the_file_and_leaves_failed_json(tmp_path, built):
    """A 0.1 s point writes about 670 kB of results.csv: a 200 kB disk refuses it. The
    partial results.csv is removed, failed.json says which file and why; one line."""
    with tmpfs(tmp_path / "disk", "size=200k") as disk:
        out = disk / "o"
        r = cosim("sweep", "vsi-rl-fcs", "--grid", "Ts=1e-4", "--set", "stop_time=0.1", "--workers", "1",
                  "--out", str(out))
        err = [x for x in r.stderr.splitlines() if x.strip() and not x.startswith("sweep of ")]
        assert r.returncode == 1 and len(err) == 1, r.stderr
        point = out / "points" / "p0000"
        assert "No space left on device" in err[0] and str(point / "results.csv") in err[0], err
        assert "environment fault" in err[0] and "Traceback" not in r.stderr
        failed = json.loads((point / "failed.json").read_text())
        assert failed["status"] == "failed" and str(point / "results.csv") in failed["error"]
        assert failed["sets"] == ["stop_time=0.1", "Ts=1e-4"]
        assert not (point / "done.json").exists() and not (point / "results.csv").exists()
        assert not (point / "run.json").exists()  # written after results.csv: none saying ok
        assert not list(point.glob(".*.part"))
