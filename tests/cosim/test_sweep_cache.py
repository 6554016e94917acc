"""The sweep cache trusts a point only while its inputs and its files are what it recorded,
and FMUs given by a path relative to the config file reach the workers, local and remote.

One sweep of a config beside a vendored FMU (``cfg/c.toml`` with ``fmu =
"../vendor/plant.fmu"``, a copy of the built-in plant) runs once per module; each cache
test copies that tree, tampers with one thing and sweeps again from the copy's root
(the config given relative to the cwd, the FMU relative to the config).
"""
from __future__ import annotations

import csv
import json
import os
import re
import shutil
import sys
import zipfile
from pathlib import Path

import pytest

_TESTS = str(Path(__file__).resolve().parents[1])  # tests/, for dask_cluster
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)
from dask_cluster import separate_cluster  # noqa: E402

from cosim import experiment
from cosim import sweeps as sweep

ROOT = Path(__file__).resolve().parents[2]
CONFIG = "cfg/c.toml"  # relative to a tree's root
AXES = ["plant.R=8,10"]


def table(path: Path):
    with open(path) as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def make_tree(root: Path, plant_fmu: Path) -> Path:
    """``root/cfg/c.toml`` (vsi-rl-fcs, one period, 0.02 s) using ``root/vendor/plant.fmu``."""
    (root / "cfg").mkdir(parents=True)
    (root / "vendor").mkdir()
    shutil.copy(plant_fmu, root / "vendor" / "plant.fmu")
    text = experiment.scenario_files()["vsi-rl-fcs"].read_text()
    text, n = re.subn(r'^fmu = "vsi_rl"$', 'fmu = "../vendor/plant.fmu"', text, flags=re.M)
    assert n == 1
    text, n = re.subn(r"^periods = 5$", "periods = 1", text, flags=re.M)
    assert n == 1
    text, n = re.subn(r"^stop_time = 0\.2 ", "stop_time = 0.02 ", text, flags=re.M)
    assert n == 1
    (root / CONFIG).write_text(text)
    return root


def sweep_in(root: Path, monkeypatch, **kw):
    monkeypatch.chdir(root)
    return sweep.run_points(sweep.grid_points(CONFIG, AXES), Path("out"), **kw)


@pytest.fixture(scope="module")
def base(tmp_path_factory, built):
    """A tree and its complete sweep on the local cluster, run from the tree's root: the
    config is found relative to the cwd, its FMU relative to the config (not the cwd)."""
    root = make_tree(tmp_path_factory.mktemp("tree") / "t", built["vsi_rl"])
    cwd = os.getcwd()
    os.chdir(root)
    try:
        rows = sweep.run_points(sweep.grid_points(CONFIG, AXES), Path("out"), workers=1, progress=False)
    finally:
        os.chdir(cwd)
    return root, rows


@pytest.fixture
def tree(base, tmp_path, monkeypatch):
    """A copy of the base tree, its sweep complete (the keys hold no absolute path)."""
    root = tmp_path / "t"
    shutil.copytree(base[0], root)
    monkeypatch.chdir(root)
    return root


def stamps(root: Path) -> dict:
    return {p.parent.name: p.stat().st_mtime_ns for p in (root / "out" / "points").glob("*/done.json")}


def test_relative_fmu_path_on_the_local_cluster(base):
    root, rows = base
    assert [r["status"] for r in rows] == ["ok", "ok"], [r["error"] for r in rows]
    info = json.loads((root / "out" / "points" / "p0000" / "run.json").read_text())
    assert Path(info["fmus"]["plant"]["path"]) == (root / "vendor" / "plant.fmu").resolve()
    assert info["fmus"]["plant"]["builtin"] is None
    assert float(rows[0]["es_rms_A"]) > 0 and rows[0]["es_rms_A"] != rows[1]["es_rms_A"]


def test_unchanged_points_are_skipped(tree, monkeypatch, capsys):
    before = stamps(tree)
    capsys.readouterr()
    sweep_in(tree, monkeypatch, workers=1)
    err = capsys.readouterr().err
    assert "all 2 points complete" in err and "nothing to run" in err
    assert "computed again" not in err
    assert stamps(tree) == before


def test_a_changed_fmu_file_recomputes_its_points(tree, monkeypatch, capsys):
    fmu = tree / "vendor" / "plant.fmu"
    with zipfile.ZipFile(fmu, "a") as z:  # same model, other bytes
        z.writestr("documentation/note.txt", "a vendor's new release\n")
    before = stamps(tree)
    keys = {p: json.loads((tree / "out" / "points" / p / "done.json").read_text())["key"] for p in before}
    capsys.readouterr()
    rows = sweep_in(tree, monkeypatch, workers=1, progress=False)
    err = capsys.readouterr().err
    for p in ("p0000", "p0001"):
        line = next(x for x in err.splitlines() if x.startswith(f"sweep: {p} computed again:"))
        assert f"FMU plant ({fmu.resolve()}) changed" in line
        assert json.loads((tree / "out" / "points" / p / "done.json").read_text())["key"] != keys[p]
    assert [r["status"] for r in rows] == ["ok", "ok"]
    after = stamps(tree)
    assert all(after[p] != before[p] for p in before)


def test_a_truncated_results_csv_is_recomputed(tree, monkeypatch, capsys):
    csv_path = tree / "out" / "points" / "p0001" / "results.csv"
    whole = csv_path.read_bytes()
    csv_path.write_bytes(whole[: len(whole) // 2])
    before = stamps(tree)
    capsys.readouterr()
    sweep_in(tree, monkeypatch, workers=1, progress=False)
    err = capsys.readouterr().err
    assert "sweep: p0001 computed again: results.csv does not match the hash recorded in done.json" in err
    assert "p0000 computed again" not in err
    after = stamps(tree)
    assert after["p0000"] == before["p0000"] and after["p0001"] != before["p0001"]
    assert csv_path.read_bytes() == whole  # the run again, in full


def test_an_edited_figure_in_done_json_is_recomputed(tree, monkeypatch, capsys):
    done = tree / "out" / "points" / "p0000" / "done.json"
    rec = json.loads(done.read_text())
    true_value = rec["metrics"]["es_rms_A"]
    rec["metrics"]["es_rms_A"] = 0.001
    done.write_text(json.dumps(rec, indent=1) + "\n")
    capsys.readouterr()
    rows = sweep_in(tree, monkeypatch, workers=1, progress=False)
    err = capsys.readouterr().err
    assert "sweep: p0000 computed again: done.json was edited" in err
    assert "p0001 computed again" not in err
    assert json.loads(done.read_text())["metrics"]["es_rms_A"] == true_value
    assert rows[0]["es_rms_A"] == true_value
    assert float(table(tree / "out" / "sweep.csv")[0]["es_rms_A"]) == true_value


def test_relative_fmu_path_on_a_separately_started_scheduler(base, tmp_path, fmu_dir):
    """A scheduler and one worker started apart, the worker in its own folder: the FMU given
    relative to the config reaches it (its bytes travel with the points), and the table is
    the local cluster's."""
    root = base[0]
    # the built-in controller comes from the session's FMU folder (already built)
    with separate_cluster(tmp_path / "worker", fmu_dir) as address:
        out = tmp_path / "remote-out"
        rows = sweep.run_points(sweep.grid_points(str(root / CONFIG), AXES), out,
                                scheduler=address, progress=False)
        assert [r["status"] for r in rows] == ["ok", "ok"], [r["error"] for r in rows]
        assert table(out / "sweep.csv") == table(root / "out" / "sweep.csv")
        info = json.loads((out / "points" / "p0000" / "run.json").read_text())
        # the worker ran the shipped copy, not the client's file
        used = Path(info["fmus"]["plant"]["path"])
        assert used.name == "plant.fmu" and used != (root / "vendor" / "plant.fmu").resolve()
        assert info["config_file"] == str((root / CONFIG).resolve())


def test_a_changed_built_in_fmu_build_changes_the_key(monkeypatch):
    """A built-in FMU is part of the key by its build hash (its cores and its wrapper)."""
    from fmus import builder

    p = sweep.grid_points("vsi-rl-fcs", ["plant.R=8"])[0]
    before = sweep._inputs(p)
    real = builder.build_hash
    monkeypatch.setattr(builder, "build_hash", lambda name: real(name)[::-1] if name == "fcs_mpc" else real(name))
    after = sweep._inputs(p)
    assert after.key() != before.key()
    assert sweep._changed(before.summary(), after.summary()) == "the sources of built-in FMU fcs_mpc (ctrl) changed"


def test_an_fmu_changed_during_the_sweep_fails_its_point(tree, tmp_path):
    """The local worker runs the FMU at its path only if it still has the hash the key holds."""
    fmu = tree / "vendor" / "plant.fmu"
    inp = sweep._inputs(sweep.grid_points(CONFIG, AXES)[0])
    entry = [(0, str(fmu.resolve()), fmu.name, inp.fmus["plant"]["hash"])]
    with zipfile.ZipFile(fmu, "a") as z:
        z.writestr("documentation/note.txt", "changed after hashing\n")
    result = sweep.run_point(inp.name, inp.text, inp.sets, False, inp.file, None, entry)
    assert result["status"] == "failed" and "changed or went away since the sweep hashed it" in result["error"]
