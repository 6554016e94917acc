"""The drive scenarios of paper 000 with a dead time (``--set t_dead=...``): the PMSM plant's
lost voltage against the textbook square wave, and every drive scenario accepts it."""
from __future__ import annotations

import math

import pytest

from cosim import experiment
from cosim.engine.recorder import read_csv


def test_pmsm_steady_loses_the_textbook_fundamental(tmp_path):
    """The switched DMPC switches at about 5.3 kHz; the fundamental of what 4 us of dead
    time took from v_an is 4/pi t_d f_sw Vdc (the mean magnitude's square wave against the
    current), about 19 V here. Without dead time nothing is lost."""
    figs = {}
    for td in ("0", "4us"):
        cfg = experiment.load("pmsm-steady", [f"t_dead={td}", "stop_time=0.06"])
        figs[td] = experiment.run(cfg, tmp_path / td, plots=False)["metrics"]
    assert figs["0"]["dead_an1_V"] == 0.0
    f = figs["4us"]
    est = 4 / math.pi * 4e-6 * f["fsw_device_hz"] * 700.0
    assert 0.95 < f["dead_an1_V"] / est < 1.05, (f["dead_an1_V"], est)
    assert f["ia_h5_A"] > 0 and f["ia_h7_A"] > 0


@pytest.mark.parametrize("name", ["pmsm-steady", "pmsm-torque-step", "pmsm-speed-reversal"])
def test_every_drive_scenario_takes_a_dead_time(name):
    assert experiment.load(name, []).fmu("plant").start["t_dead"] == 0.0   # the paper's
    assert experiment.load(name, ["t_dead=2us"]).fmu("plant").start["t_dead"] == pytest.approx(2e-6)


def test_the_locked_speed_torque_step_runs_with_a_dead_time(tmp_path):
    cfg = experiment.load("pmsm-torque-step", ["t_dead=2us", "stop_time=0.021"])
    info = experiment.run(cfg, tmp_path / "r", plots=False)
    assert info["status"] == "ok"
    cols, d = read_csv(tmp_path / "r" / "results.csv")
    assert abs(d[-1, cols.index("plant.dead_an")]) > 0   # the dead time acted
