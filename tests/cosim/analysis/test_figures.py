"""The [metrics] sub-tables for drives: step response, operating mode, window means."""
import math
import re

import numpy as np
import pytest

from cosim.analysis import figures
from cosim.engine.errors import ConfigError

F1, DT = 50.0, 1e-4


def record(n=4001):
    t = np.arange(n) * DT  # 0.4 s: 20 periods of 50 Hz
    tau = 2e-3
    y = np.where(t < 0.1, 15.0, -25.0 + 40.0 * np.exp(-(t - 0.1) / tau))  # step 15 -> -25 at 0.1 s
    mode = np.where((t >= 0.1) & (t < 0.15), 1, 2)
    fsw = 5000.0 + 10 * np.sin(2 * np.pi * F1 * t)
    i = 10 * np.sin(2 * np.pi * F1 * t)
    cols = ["time", "p.Te", "c.mode", "c.fsw", "p.ia"]
    return cols, np.column_stack([t, y, mode, fsw, i])


SPEC = {"f1": F1, "periods": 5, "current": "p.ia",
        "step": {"signal": "p.Te", "at": 0.1, "initial": 15.0, "final": -25.0},
        "mode": {"signal": "c.mode"}, "means": {"fsw_meas_hz": "c.fsw"}}


def test_step_mode_and_means():
    cols, data = record()
    m = figures.compute(SPEC, cols, data)
    # first-order step: the 5 % band is left last at tau ln(1/0.05) (linear interpolation of samples)
    assert m["settling_s"] == pytest.approx(2e-3 * math.log(20), abs=DT)
    assert m["overshoot_step_pct"] == 0.0 and m["overshoot_final_pct"] == 0.0
    assert m["time_mode1_s"] == pytest.approx(0.05, abs=DT) and m["time_mode2_s"] == pytest.approx(0.35, abs=DT)
    assert m["mode_changes"] == 2 and m["mode_changes_window"] == 0
    assert m["fsw_meas_hz"] == pytest.approx(5000.0, abs=1e-9)  # whole periods: the sine averages out
    assert m["thd_h50_pct"] == pytest.approx(0.0, abs=1e-9)


def test_bad_sub_tables_are_config_errors():
    with pytest.raises(ConfigError, match="metrics.step"):
        figures.references({"f1": 50, "periods": 1, "step": {"signal": "p.Te"}}, "f.toml")
    with pytest.raises(ConfigError, match="metrics.mode"):
        figures.references({"f1": 50, "periods": 1, "mode": {"sig": "c.mode"}}, "f.toml")
    refs = figures.references(SPEC, "f.toml")
    assert ("metrics.means.fsw_meas_hz", "c", "fsw") in refs


@pytest.mark.parametrize("key, value, words", [
    ("f1", "x", "a finite number > 0, got 'x'"), ("f1", 0, "a finite number > 0, got 0"),
    ("f1", float("nan"), "got nan"), ("f1", True, "got True"),
    ("periods", -1, "a whole number >= 1, got -1"), ("periods", float("nan"), "got nan"),
    ("periods", 2.5, "a whole number >= 1, got 2.5"), ("periods", 0, "got 0"),
    ("max_harmonic", 1, "a whole number >= 2"), ("switching_base_hz", -50.0, "> 0"),
    ("rmse", 5, "a [metrics.rmse] table"),
])
def test_bad_top_level_keys_are_config_errors(key, value, words):
    """Before the run: not a run whose every figure is None."""
    with pytest.raises(ConfigError, match=re.escape(f"f.toml: metrics.{key}: ")) as e:
        figures.references({"f1": 50.0, "periods": 5, key: value}, "f.toml")
    assert words in str(e.value)
    figures.references({"f1": 50, "periods": 5, "max_harmonic": 2}, "f.toml")  # an integer f1 is fine


def test_fundamentals_thd_of_asfs_and_response():
    t = np.arange(4001) * DT
    v = 30 * 0.75 * np.sin(2 * np.pi * F1 * t) + 3.0 * np.sin(2 * np.pi * 3 * F1 * t)
    ref = np.where(t < 0.2, 1.5, 3.0) * np.sin(2 * np.pi * F1 * t)
    i = ref + np.where(t < 0.2, 0.0, 0.5 * np.exp(-(t - 0.2) / 1e-3))  # error 0.5 A decaying, tau 1 ms
    n_com = np.floor(t * 1000.0)  # 1000 commutations per second per device
    cols = ["time", "p.vc1", "c.iref", "p.i", "p.n1"]
    data = np.column_stack([t, v, ref, i, n_com])
    spec = {"f1": F1, "periods": 5, "commutation_counters": ["p.n1"], "switching_base_hz": 50.0,
            "fundamentals": {"vc1_pu": ["p.vc1", 30.0]}, "thd_of": {"vc1": "p.vc1"},
            "response": {"signal": "p.i", "reference": "c.iref", "at": 0.2, "band": 0.15}}
    m = figures.compute(spec, cols, data)
    assert m["vc1_pu"] == pytest.approx(0.75, rel=1e-12)  # bin-centred sine: exact
    assert m["thd_vc1_h50_pct"] == pytest.approx(100 * 3.0 / 22.5, rel=1e-12)
    assert m["commutations_device_pu"] == pytest.approx(20.0, rel=1e-3)  # 1000 Hz / 50 Hz
    assert m["response_s"] == pytest.approx(1e-3 * math.log(0.5 / 0.15), abs=DT)  # exp decay to the band


def test_rmse_and_fsw_groups():
    t = np.arange(4001) * DT
    te = 20.0 + 0.5 * np.sin(2 * np.pi * 1000 * t)  # 0.5 N m ripple: RMSE 0.5/sqrt(2)
    n1, n2 = np.floor(t * 2000.0), np.floor(t * 500.0)
    cols = ["time", "p.Te", "p.n1", "p.n2"]
    spec = {"f1": F1, "periods": 5, "rmse": {"te_rmse_Nm": ["p.Te", 20.0]},
            "fsw": {"fsw_a_hz": ["p.n1"], "fsw_b_hz": ["p.n2"]}}
    m = figures.compute(spec, cols, np.column_stack([t, te, n1, n2]))
    assert m["te_rmse_Nm"] == pytest.approx(0.5 / math.sqrt(2), rel=1e-9)  # whole periods of the ripple
    assert m["fsw_a_hz"] == pytest.approx(2000.0, rel=1e-3) and m["fsw_b_hz"] == pytest.approx(500.0, rel=1e-3)


def test_whole_run_tables_and_reference_factor():
    """peak_run and rmse_run see the transient the steady window leaves out; a factor on the
    reference compares signals of opposite sign conventions."""
    t = np.arange(4001) * DT
    te = np.where(t < 0.05, 30.0, 20.0) + 0.5 * np.sin(2 * np.pi * 1000 * t)
    ref = -np.where(t < 0.05, 30.0, 20.0)           # the other convention
    cols = ["time", "p.Te", "s.Te_ref"]
    spec = {"f1": F1, "periods": 5, "peak": {"te_peak": "p.Te"}, "peak_run": {"te_peak_run": "p.Te"},
            "rmse": {"e_w": ["p.Te", "s.Te_ref", -1.0]}, "rmse_run": {"e_run": ["p.Te", "s.Te_ref", -1.0],
                                                                    "e_run_const": ["p.Te", 20.0]}}
    m = figures.compute(spec, cols, np.column_stack([t, te, ref]))
    top = 0.5 * math.sin(0.4 * math.pi)              # the ripple's largest sample (10 kS/s, 1 kHz)
    assert m["te_peak"] == pytest.approx(20.0 + top, rel=1e-12)
    assert m["te_peak_run"] == pytest.approx(30.0 + top, rel=1e-12)
    assert m["e_w"] == pytest.approx(0.5 / math.sqrt(2), rel=1e-9)
    assert m["e_run"] == pytest.approx(0.5 / math.sqrt(2), rel=1e-3)
    # 0.05 s of a 10 N m offset out of 0.4 s: sqrt(mean of the squared error)
    assert m["e_run_const"] == pytest.approx(math.sqrt((500 * 100 + 4001 * 0.125) / 4001), rel=2e-3)
    refs = figures.references(spec, "f.toml")
    assert ("metrics.rmse_run.e_run", "s", "Te_ref") in refs
    with pytest.raises(ConfigError, match="factor on the reference"):
        figures.references({"f1": F1, "periods": 5, "rmse_run": {"x": ["p.Te", 1.0, "a"]}}, "f.toml")
