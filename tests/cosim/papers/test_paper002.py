"""Paper 002 [Rojas], classical FCS-MPC (Table II) through FMUs and the master: the default
scenario.

[Rojas] Table II (classical): Ts = 100/300/500/700 us -> THD(i_a) 8.07/22.18/43.89/289.25 %,
e_s 0.75/2.1/3.67/52.91 A. We ask e_s within 25 % of the paper's at 100, 300, 500 us (at
700 us the paper's value exceeds what the load can carry, see below).
"""
from __future__ import annotations

import math

import pytest

from cosim import experiment

# [Rojas] Table II, classical controller: e_s in A
PAPER_ES = {100e-6: 0.75, 300e-6: 2.1, 500e-6: 3.67}


def run_ts(tmp_path, ts, scenario="vsi-rl-fcs", sets=()):
    cfg = experiment.load(scenario, [f"Ts={ts!r}", *sets])
    return experiment.run(cfg, tmp_path / f"ts{ts:g}", plots=False)["metrics"]


@pytest.mark.parametrize("ts", sorted(PAPER_ES))
def test_classical_es_within_25_pct_of_table_ii(tmp_path, ts):
    m = run_ts(tmp_path, ts)
    assert m["es_rms_A"] == pytest.approx(PAPER_ES[ts], rel=0.25)  # our tolerance: 25 %
    # the THD definitions nest: the full band holds the 2..50 band
    assert m["thd_full_pct"] >= m["thd_h50_pct"] > 0
    # the switching frequency from the recorded commands is the counters' up to one change
    # per leg at each end of the 0.1 s window (cosim.analysis.metrics): 1/T = 10 Hz
    assert m["fsw_gates_hz"] > 0 and abs(m["fsw_gates_hz"] - m["fsw_device_hz"]) <= 1 / 0.1 + 1e-9


def test_classical_thd_grows_with_ts(tmp_path):
    thd = [run_ts(tmp_path, ts)["thd_h50_pct"] for ts in (100e-6, 300e-6, 500e-6)]
    assert thd[0] < thd[1] < thd[2]  # [Rojas] Table II: 8.07 < 22.18 < 43.89


def test_classical_700us_never_leaves_the_zero_vector(tmp_path):
    """At Ts = 700 us the Euler model (eq. 11) predicts a jump of Ts/L * 2/3 Vdc = 24 A per
    active vector against a 10 A reference, so from rest every active vector costs more
    than a zero vector: the current stays at zero and e_s is the reference RMS, 10/sqrt(2) A.
    The paper's 52.91 A exceeds what the load can carry (|i| <= 2 Vdc / 3 R = 34.7 A)."""
    m = run_ts(tmp_path, 700e-6)
    assert m["i1_A"] == 0.0 and m["fsw_device_hz"] == 0.0
    # e_s against the continuous sine over 5 whole periods: its RMS, 10/sqrt(2) A
    assert m["es_rms_A"] == pytest.approx(10 / math.sqrt(2), rel=1e-9)


def test_delay_compensation(tmp_path):
    """A one-sample delay without compensation degrades tracking; two-step prediction
    restores it (our realistic variant of [Rojas])."""
    comp = run_ts(tmp_path, 100e-6, "vsi-rl-fcs-delay")
    plain = run_ts(tmp_path, 100e-6, "vsi-rl-fcs-delay", ["two_step=false"])
    ideal = run_ts(tmp_path, 100e-6)
    assert comp["es_rms_A"] < 0.75 * plain["es_rms_A"]
    assert comp["es_rms_A"] == pytest.approx(ideal["es_rms_A"], rel=0.25)
