"""Master semantics with tiny instrumented FMUs: ticks, call order, delay 0/1, multi-rate,
events, and an FMU failure that stops the run but keeps its results."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cosim import experiment
from cosim.engine.errors import FmuError
from cosim.engine.recorder import read_csv

MS = 1e-3


def probe_config(tmp_path, probes, *, ctrl_delay=None, ctrl_step=3e-3, plant_step=1e-3,
                 stop=12e-3, extra="", plant_start=""):
    log = tmp_path / "calls.log"
    delay = "" if ctrl_delay is None else f"delay = {ctrl_delay}"
    text = f"""
stop_time = {stop!r}

[[fmus]]
name = "plant"
fmu = "{probes['probe_plant']}"
step = {plant_step!r}
[fmus.start]
log_path = "{log}"
{plant_start}

[[fmus]]
name = "ctrl"
fmu = "{probes['probe_ctrl']}"
step = {ctrl_step!r}
{delay}
[fmus.start]
log_path = "{log}"
Ts = {ctrl_step!r}

[[connections]]
from = "plant.y"
to = "ctrl.m"
[[connections]]
from = "ctrl.y"
to = "plant.u"
{extra}
"""
    path = tmp_path / "probe.toml"
    path.write_text(text)
    return path, log


def calls(log: Path):
    out = []
    for line in log.read_text().splitlines():
        parts = line.split()
        if parts[1] == "step":
            out.append((parts[0], float(parts[2]), float(parts[3]), float(parts[4])))
    return out


def run_probe(tmp_path, probes, **kw):
    path, log = probe_config(tmp_path, probes, **kw)
    info = experiment.run(experiment.load(str(path)), tmp_path / "out", plots=False)
    return info, calls(log)


def test_tick_counts_and_exact_times(tmp_path, probes):
    info, c = run_probe(tmp_path, probes)
    plant = [x for x in c if x[0] == "plant"]
    ctrl = [x for x in c if x[0] == "ctrl"]
    assert len(plant) == 12 and len(ctrl) == 4
    # t = k * tick computed from integer ticks, never accumulated: bit-exact
    assert [x[1] for x in plant] == [k * 1_000_000 * 1e-9 for k in range(12)]
    assert [x[1] for x in ctrl] == [k * 3_000_000 * 1e-9 for k in range(4)]
    assert {x[2] for x in plant} == {1_000_000 * 1e-9}
    assert info["controllers"]["ctrl"]["delay_samples"] == 1  # default for an FMU with Ts


def test_delay_one_sample(tmp_path, probes):
    """delay = 1: the sample taken at t_k acts on [t_k + Ts, t_k + 2 Ts)."""
    _, c = run_probe(tmp_path, probes, ctrl_delay=1)
    ctrl = [x for x in c if x[0] == "ctrl"]
    # the controller samples the plant output at its own instant: y(t_k) = t_k
    assert [x[3] for x in ctrl] == pytest.approx([x[1] for x in ctrl], abs=1e-15)
    for name, t, h, u in c:
        if name == "plant":
            k = int(round(t / 3e-3 - 0.5 + 1e-9))  # index of the sample period holding t
            expected = max(k - 1, 0) * 3e-3
            assert u == pytest.approx(expected, abs=1e-15), t


def test_delay_zero_and_call_order(tmp_path, probes):
    """delay = 0: the controller steps first and its output acts on the same sample."""
    info, c = run_probe(tmp_path, probes, ctrl_delay=0)
    assert info["controllers"]["ctrl"]["delay_samples"] == 0
    for name, t, h, u in c:
        if name == "plant":
            assert u == pytest.approx(np.floor(t / 3e-3 + 1e-9) * 3e-3, abs=1e-15), t
    # at each sample instant the controller's step precedes the plant's
    order = [(x[0], round(x[1] / MS)) for x in c]
    for k in (0, 3, 6, 9):
        assert order.index(("ctrl", k)) < order.index(("plant", k))


def test_delay_one_call_order_is_config_order(tmp_path, probes):
    _, c = run_probe(tmp_path, probes, ctrl_delay=1)
    order = [(x[0], round(x[1] / MS)) for x in c]
    for k in (0, 3, 6, 9):
        assert order.index(("plant", k)) < order.index(("ctrl", k))


def test_multirate_recording_is_values_in_effect(tmp_path, probes):
    """Recorded row at t: plant output at t, controller output acting from t on."""
    info, _ = run_probe(tmp_path, probes, ctrl_delay=1, plant_step=0.5e-3, ctrl_step=2e-3, stop=8e-3)
    cols, data = read_csv(tmp_path / "out" / "results.csv")
    t = data[:, 0]
    assert t == pytest.approx(np.arange(17) * 0.5e-3, abs=1e-15)  # record step = finest step
    y_plant = data[:, cols.index("plant.y")]
    y_ctrl = data[:, cols.index("ctrl.y")]
    assert y_plant == pytest.approx(t, abs=1e-15)
    # the value acting at t was sampled one period before the last sample instant <= t
    k = np.floor(t / 2e-3 + 1e-9)
    assert y_ctrl == pytest.approx(np.maximum(k - 1, 0) * 2e-3, abs=1e-15)
    assert info["record_step_s"] == pytest.approx(0.5e-3)


def test_event_sets_input_at_its_time(tmp_path, probes):
    extra = '[[events]]\nat = 0.006\nset = "plant.v"\nvalue = 2.5\n'
    run_probe(tmp_path, probes, extra=extra)
    lines = (tmp_path / "calls.log").read_text().splitlines()
    v = {round(float(l.split()[2]) / MS): float(l.split()[5]) for l in lines if l.startswith("plant step")}
    assert all(v[k] == 0.0 for k in range(6)) and all(v[k] == 2.5 for k in range(6, 12))


def test_fmu_failure_stops_run_keeps_results(tmp_path, probes):
    path, _ = probe_config(tmp_path, probes, plant_start="fail_at = 0.005")
    with pytest.raises(FmuError) as e:
        experiment.run(experiment.load(str(path)), tmp_path / "out", plots=False)
    err = e.value
    assert err.instance == "plant" and err.function == "fmi2DoStep"
    assert err.time == pytest.approx(0.005)
    assert any("probe failure" in line for line in err.log)  # the FMU's own log
    info = json.loads((tmp_path / "out" / "run.json").read_text())
    assert info["status"] == "failed" and info["error"]["instance"] == "plant"
    cols, data = read_csv(tmp_path / "out" / "results.csv")
    assert data[:, 0] == pytest.approx(np.arange(6) * 1e-3, abs=1e-15)  # rows up to 5 ms kept


def test_fmu_failure_cli_exit_status(tmp_path, probes, capsys):
    from cosim.cli import main

    path, _ = probe_config(tmp_path, probes, plant_start="fail_at = 0.005")
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "'plant'" in err and "fmi2DoStep" in err and "t = 0.005" in err and "probe failure" in err


def test_read_csv_of_a_run_without_rows(tmp_path):
    """A run that stopped before its first row leaves a header only: reading it back gives
    zero rows of the asked-for columns, without numpy's empty-input warning."""
    import warnings

    path = tmp_path / "results.csv"
    path.write_text("time,plant.y,ctrl.u\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cols, data = read_csv(path)
        assert cols == ["time", "plant.y", "ctrl.u"] and data.shape == (0, 3)
        cols, data = read_csv(path, columns=["ctrl.u", "missing"])
        assert cols == ["time", "ctrl.u"] and data.shape == (0, 2)


SELF_FED = """stop_time = 0.02
[[fmus]]
name = "plant"
fmu = "pmsm"
step = 25e-6
[fmus.start]
Sa = 1
J = 1e-4
theta_e0 = 1.0
[[connections]]
from = "plant.omega_m"
to = "plant.TL"
factor = 0.05
[record]
step = {record}
"""


@pytest.mark.parametrize("record", ["500e-6", "25e-6"])
def test_the_tight_loop_changes_nothing_even_for_an_fmu_fed_by_itself(tmp_path, built, monkeypatch, record):
    """A lone FMU is stepped in a tight loop between the times anything else happens
    (Master._fast_forward). Its results are those of the general loop, also when its output
    feeds its own input (a load torque from its own speed), which the loop must not skip."""
    from cosim import experiment
    from cosim.engine import master as M
    from cosim.engine.recorder import read_csv

    path = tmp_path / "self_fed.toml"
    path.write_text(SELF_FED.format(record=record))
    got = {}
    for tight in (True, False):
        if not tight:
            monkeypatch.setattr(M.Master, "_fast_forward", lambda self, c, x: None)
        info = experiment.run(experiment.load(str(path)), tmp_path / f"r{tight}", plots=False)
        assert info["status"] == "ok"
        got[tight] = read_csv(tmp_path / f"r{tight}" / "results.csv")[1]
    assert got[True].shape == got[False].shape and (got[True] == got[False]).all()
    assert abs(got[True][-1, 0] - 0.02) < 1e-12


def test_a_lone_fmu_running_alone_all_along_still_reports_progress(tmp_path, built):
    """One FMU, nothing else due: the tight loop may run to the stop time, and still says
    how far it is (a progress report at most twice a second)."""
    from cosim import experiment

    path = tmp_path / "alone.toml"
    path.write_text(SELF_FED.split("[[connections]]")[0].replace("stop_time = 0.02", "stop_time = 2.0")
                    + "[record]\nstep = 2.0\n")   # 80 000 steps: seconds of wall time
    seen = []
    info = experiment.run(experiment.load(str(path)), tmp_path / "r", plots=False,
                          progress=lambda fraction, wall: seen.append(fraction))
    assert info["status"] == "ok" and info["fast_steps"] > 70000
    assert any(0.0 < f < 1.0 for f in seen), seen
