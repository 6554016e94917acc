"""The sweep engine: same table with 1 and 2 workers, a failing point that does not stop
the others, and a sweep interrupted and resumed without recomputing finished points."""
from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

_TESTS = str(Path(__file__).resolve().parents[1])  # tests/, for dask_cluster
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)
from dask_cluster import separate_cluster  # noqa: E402

from cosim import experiment
from cosim import sweeps as sweep
from cosim.engine.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
GRID = ["Ts=1e-4,3e-4", "plant.R=8,10"]
SHORT = "stop_time=0.1"  # 5 periods: the figures' window is the whole run


def table(path: Path, drop=("wall_s",)):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return [{k: v for k, v in r.items() if k not in drop} for r in rows]


def points():
    return sweep.grid_points("vsi-rl-fcs", GRID + [SHORT])


def test_same_table_with_one_and_two_workers(tmp_path):
    r1 = sweep.run_points(points(), tmp_path / "w1", workers=1, progress=False)
    r2 = sweep.run_points(points(), tmp_path / "w2", workers=2, progress=False)
    t1, t2 = table(tmp_path / "w1" / "sweep.csv"), table(tmp_path / "w2" / "sweep.csv")
    assert len(t1) == 4 and all(r["status"] == "ok" for r in t1)
    assert t1 == t2  # bit-identical figures, in point order, whatever the workers
    assert [r["Ts"] for r in t1] == ["0.0001", "0.0001", "0.0003", "0.0003"]
    assert {r["plant.R"] for r in t1} == {"8", "10"}
    assert float(t1[0]["es_rms_A"]) > 0 and r1[0]["es_rms_A"] == r2[0]["es_rms_A"]
    # every point has its own results folder, complete
    for p in range(4):
        d = tmp_path / "w2" / "points" / f"p{p:04d}"
        assert (d / "done.json").is_file() and (d / "results.csv").is_file() and (d / "run.json").is_file()


def test_zip_axes_vary_together():
    ps = sweep.grid_points("vsi-rl-fcs", ["plant.R=8,10"], ["Ts=1e-4,3e-4", "ctrl.I_ref=5,10"])
    assert [p.sets for p in ps] == [
        ["plant.R=8", "Ts=1e-4", "ctrl.I_ref=5"], ["plant.R=8", "Ts=3e-4", "ctrl.I_ref=10"],
        ["plant.R=10", "Ts=1e-4", "ctrl.I_ref=5"], ["plant.R=10", "Ts=3e-4", "ctrl.I_ref=10"]]
    with pytest.raises(ConfigError, match="same number of values"):
        sweep.grid_points("vsi-rl-fcs", [], ["Ts=1e-4,3e-4", "ctrl.I_ref=5"])
    with pytest.raises(ConfigError, match="p0001"):  # a bad point is named before anything runs
        sweep.grid_points("vsi-rl-fcs", ["Ts=1e-4,1.00000001e-4"])


def test_a_failing_point_is_reported_and_the_others_complete(tmp_path, capsys):
    from cosim.cli import main

    status = main(["sweep", "vsi-rl-fcs", "--grid", "plant.L=0,0.01", "--grid", SHORT,
                   "--workers", "2", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert status == 1
    assert "failed: p0000" in err and "parameter L = 0.0 H is outside the accepted range" in err
    t = table(tmp_path / "s" / "sweep.csv")
    assert [r["status"] for r in t] == ["failed", "ok"]
    assert "parameter L" in t[0]["error"] and t[0]["es_rms_A"] == "" and float(t[1]["es_rms_A"]) > 0
    assert (tmp_path / "s" / "points" / "p0000" / "failed.json").is_file()
    assert not (tmp_path / "s" / "points" / "p0000" / "done.json").exists()


def test_interrupted_sweep_resumes_without_recomputing(tmp_path):
    out = tmp_path / "s"
    cmd = [sys.executable, "-m", "cosim.cli", "sweep", "vsi-rl-fcs", "--grid", "Ts=1e-4,2e-4,3e-4,4e-4,5e-4,6e-4",
           "--grid", "stop_time=0.3", "--workers", "1", "--out", str(out)]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    # SIGINT as a terminal gives it, also from a background job (which starts with it ignored)
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120
    while time.time() < deadline and len(list(out.glob("points/*/done.json"))) < 2:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    done_before = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("points/*/done.json")}
    assert 2 <= len(done_before) < 6, "the sweep must be stopped half way"
    rows = sweep.run_points(sweep.grid_points("vsi-rl-fcs", ["Ts=1e-4,2e-4,3e-4,4e-4,5e-4,6e-4", "stop_time=0.3"]),
                            out, workers=1, progress=False)
    assert all(r["status"] == "ok" for r in rows) and len(rows) == 6
    after = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("points/*/done.json")}
    assert len(after) == 6
    for pid, mtime in done_before.items():
        assert after[pid] == mtime, f"{pid} was computed again"


def test_changed_config_invalidates_a_complete_point(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(experiment.scenario_files()["vsi-rl-fcs"].read_text())
    ps = sweep.grid_points(str(cfg), [SHORT])
    sweep.run_points(ps, tmp_path / "s", workers=1, progress=False)
    key1 = json.loads((tmp_path / "s" / "points" / "p0000" / "done.json").read_text())["key"]
    text = cfg.read_text()
    cfg.write_text(re.sub(r"^R = 10\.0", "R = 9.0", text, count=1, flags=re.M))
    assert cfg.read_text() != text
    assert sweep.point_key(sweep.grid_points(str(cfg), [SHORT])[0]) != key1


def test_sweep_on_an_existing_cluster(tmp_path):
    """`--scheduler tcp://...`: a scheduler and a worker started apart (the worker in its
    own folder with its own FMU folder): the worker builds its FMUs itself, the results
    come back to the client, which writes them under --out."""
    worker_home = tmp_path / "worker"
    with separate_cluster(worker_home, worker_home / "fmus") as address:
        out = tmp_path / "client-out"
        rows = sweep.run_points(sweep.grid_points("vsi-rl-fcs", ["Ts=1e-4,3e-4", SHORT]), out,
                                scheduler=address, progress=False)
        assert [r["status"] for r in rows] == ["ok", "ok"]
        from fmus.builder import BUILTIN

        # every built-in FMU, built on the worker side into the worker's own folder
        assert sorted(p.name for p in (worker_home / "fmus").glob("*.fmu")) == sorted(f"{n}.fmu" for n in BUILTIN)
        for p in ("p0000", "p0001"):
            assert (out / "points" / p / "results.csv").stat().st_size > 0
        assert not list(worker_home.glob("**/results.csv"))  # nothing left on the worker


TINY = "stop_time=0.01"  # no figure over the window, but a whole run: enough for these


def test_set_fixes_a_value_beside_the_axes(tmp_path, capsys):
    from cosim.cli import main

    ps = sweep.grid_points("vsi-rl-fcs", ["Ts=1e-4,3e-4"], sets=["plant.R=8", TINY])
    assert [p.sets for p in ps] == [["plant.R=8", TINY, "Ts=1e-4"], ["plant.R=8", TINY, "Ts=3e-4"]]
    assert [p.params for p in ps] == [{"Ts": 1e-4}, {"Ts": 3e-4}]  # the table's columns: the axes
    out = tmp_path / "s"
    assert main(["sweep", "vsi-rl-fcs", "--grid", "Ts=1e-4,3e-4", "--set", TINY, "--set", "plant.R=8",
                 "--workers", "1", "--out", str(out)]) == 0
    t = table(out / "sweep.csv")
    assert [r["Ts"] for r in t] == ["0.0001", "0.0003"] and "plant.R" not in t[0] and "stop_time" not in t[0]
    for p in ("p0000", "p0001"):
        info = json.loads((out / "points" / p / "run.json").read_text())
        assert info["stop_time_s"] == 0.01
        assert info["config"]["fmus"][0]["start"]["R"] == 8  # the scenario says 10.0


@pytest.mark.parametrize("bad, expect", [
    (["--grid", "Ts=1e-4,3e-4", "--set", "Ts=2e-4"], "--set Ts=2e-4: Ts is also a sweep axis"),
    (["--zip", "Ts=1e-4,3e-4", "--set", " Ts =2e-4"], "Ts is also a sweep axis"),
    (["--grid", "Ts=1e-4,3e-4", "--set", "stop_time"], "--set expects NAME=VALUE, got 'stop_time'"),
    (["--grid", "Ts=1e-4,3e-4", "--set", "nosuch=1"], ("--set nosuch", "not a scenario variable")),
])
def test_a_bad_set_is_bad_input(tmp_path, capsys, bad, expect):
    from cosim.cli import main

    out = tmp_path / "s"
    assert main(["sweep", "vsi-rl-fcs", *bad, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    words = (expect,) if isinstance(expect, str) else expect
    assert len(err.strip().splitlines()) == 1 and all(w in err for w in words) and "Traceback" not in err, err
    assert not out.exists()


def test_workers_are_capped_at_the_points_to_run_and_the_cores(tmp_path, capsys, monkeypatch):
    from cosim.cli import main

    cores = len(os.sched_getaffinity(0))
    assert sweep.worker_count(None, 100) == cores and sweep.worker_count(None, 1) == 1
    assert sweep.worker_count(cores + 5, 100) == cores and sweep.worker_count(1, 100) == 1
    seen = []
    client = sweep._client
    monkeypatch.setattr(sweep, "_client", lambda n, scheduler: (seen.append(n), client(n, scheduler))[1])
    assert main(["sweep", "vsi-rl-fcs", "--grid", "Ts=1e-4", "--set", TINY, "--workers", "64",
                 "--out", str(tmp_path / "s")]) == 0
    lines = [x for x in capsys.readouterr().err.splitlines() if "--workers" in x]
    assert lines == [f"sweep: --workers 64 capped to 1 (1 point(s) to run, {cores} core(s))"]
    assert seen == [1]  # the local cluster got one worker


def test_no_port_8787_warning_while_another_cluster_holds_it(tmp_path, capfd):
    import socket
    import warnings

    held = socket.socket()
    try:
        held.bind(("127.0.0.1", 8787))
        held.listen()
    except OSError:
        pass  # another cluster holds it already: just as good
    try:
        with socket.socket() as probe, pytest.raises(OSError):
            probe.bind(("127.0.0.1", 8787))  # the port is taken, whoever holds it
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            rows = sweep.run_points(sweep.grid_points("vsi-rl-fcs", [TINY]), tmp_path / "s", workers=1,
                                    progress=False)
    finally:
        held.close()
    assert [r["status"] for r in rows] == ["ok"]
    assert [str(w.message) for w in caught if "already in use" in str(w.message)] == []
    assert "already in use" not in capfd.readouterr().err


def test_a_sweep_draws_each_figure_against_the_swept_axis(tmp_path, capsys):
    from cosim.analysis import plots
    from cosim.cli import main

    out = tmp_path / "sw"
    assert main(["sweep", "vsi-rl-ff", "--grid", "Ts=100us,300e-6", "--set", "stop_time=0.12",
                 "--workers", "1", "--out", str(out)]) == 0
    png = out / "sweep.png"
    assert png.is_file() and png.stat().st_size > 10_000
    png.unlink()
    assert main(["plot", str(out)]) == 0 and png.is_file()          # cosim plot SWEEP_DIR
    assert capsys.readouterr().out.strip().endswith(str(png))
    assert plots._number("300us") == 300e-6 and plots._number("1e-4") == 1e-4 and plots._number("x") is None
    # nothing to draw: said, not a crash
    assert plots.draw_sweep(tmp_path, [{"point": "p0", "Ts": 1e-4, "status": "failed"}], ["Ts"]) == "no point ran"


def test_stages_in_a_shared_cluster_start_it_once_and_its_runs_fork(tmp_path, monkeypatch):
    """Inside shared_cluster() three sweeps run on one local cluster, closed at the block's
    end: the first starts it with 2 workers, the others want 1 for 1 point and run on it
    (more points than that would start a 1-worker cluster: --workers is a limit); its workers
    are no daemons, so each run's master is a fork of the worker's fork server (started by
    the first run), not a new interpreter."""
    made = []
    real = sweep._client

    def counting(n, scheduler):
        made.append(real(n, scheduler))
        return made[-1]

    monkeypatch.setattr(sweep, "_client", counting)
    ps = sweep.grid_points("vsi-rl-fcs", ["Ts=1e-4,3e-4", "stop_time=0.01"])
    with sweep.shared_cluster():
        a = sweep.run_points(ps, tmp_path / "a", workers=2, progress=False, sweep_plot=False)
        b = sweep.run_points(ps[:1], tmp_path / "b", workers=1, progress=False, sweep_plot=False)
        c = sweep.run_points(ps[1:], tmp_path / "c", progress=False, sweep_plot=False)
        client, cluster = made[0]
        assert len(made) == 1
        d = sweep.run_points(ps, tmp_path / "d", workers=1, progress=False, sweep_plot=False)
        assert len(made) == 2 and len(made[1][0].scheduler_info()["workers"]) == 1   # 2 points, 1 at a time
        modes = client.run(lambda: (__import__("cosim.engine.supervise").engine.supervise._can_forkserver(),
                                    __import__("cosim.engine.supervise").engine.supervise._FORKSERVER is not None))
    assert len(modes) == 2                  # the 2-worker cluster served the first three
    assert all(can for can, _ in modes.values()) and any(up for _, up in modes.values())
    assert [r["status"] for r in a + b + c + d] == ["ok"] * 6
    assert a[0]["es_rms_A"] == b[0]["es_rms_A"] and a[1]["es_rms_A"] == c[0]["es_rms_A"]
    assert client.status == "closed" and cluster.status.name == "closed" and made[1][0].status == "closed"
