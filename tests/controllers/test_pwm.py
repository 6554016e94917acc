"""Center-aligned PWM core: edge times, gate values, next events, switching count."""
import math

import pytest

from controllers.pwm import CenterAlignedPwm

TS = 100e-6


def test_edges_are_centred_and_sequence_starts_with_v0():
    p = CenterAlignedPwm(TS)
    p.latch((0.7, 0.4, 0.1), 0.0)
    # leg high on [(1-d) Ts/2, (1+d) Ts/2): exact arithmetic of the definition
    assert p._rise == pytest.approx((0.15 * TS, 0.3 * TS, 0.45 * TS), rel=1e-15)
    assert p._fall == pytest.approx((0.85 * TS, 0.7 * TS, 0.55 * TS), rel=1e-15)
    assert p.gates(0.0) == (0, 0, 0)                 # V0 at the sample instant
    assert p.gates(0.2 * TS) == (1, 0, 0)            # Va
    assert p.gates(0.4 * TS) == (1, 1, 0)            # Vb
    assert p.gates(0.5 * TS) == (1, 1, 1)            # V7 in the middle
    assert p.gates(0.8 * TS) == (1, 0, 0)
    assert p.gates(0.9 * TS) == (0, 0, 0)


def test_gate_is_right_limit_at_an_edge_and_next_event_walks_edges():
    p = CenterAlignedPwm(TS)
    p.latch((0.7, 0.4, 0.1), 3 * TS)
    edges = p.edges()
    assert len(edges) == 6
    t, seen = 3 * TS, []
    while True:
        t = p.next_event(t)
        if t >= 4 * TS - 1e-18:
            break
        seen.append(t)
    assert seen == edges
    assert p.gates(edges[0]) == (1, 0, 0)  # the edge at exactly t has happened
    assert p.next_event(edges[-1]) == pytest.approx(4 * TS, rel=1e-15)


def test_duty_zero_and_one_have_no_edges_inside_the_period():
    p = CenterAlignedPwm(TS)
    p.latch((0.0, 1.0, 1.7), 0.0)  # 1.7 is clipped to 1
    assert p.duties == (0.0, 1.0, 1.0)
    assert p.gates(0.3 * TS) == (0, 1, 1)
    assert [e for e in p.edges() if 0 < e < TS] == []
    assert p.next_event(0.0) == pytest.approx(TS)


def test_mean_gate_equals_duty():
    p = CenterAlignedPwm(TS)
    d = (0.63, 0.21, 0.995)
    p.latch(d, 0.0)
    n = 200_000  # midpoint rule: error below 1/n of a period
    mean = [sum(p.gates((k + 0.5) / n * TS)[x] for k in range(n)) / n for x in range(3)]
    assert mean == pytest.approx(d, abs=1e-5)


def test_bad_period_rejected():
    with pytest.raises(ValueError, match="Ts"):
        CenterAlignedPwm(0.0)
    assert math.isfinite(CenterAlignedPwm(TS).next_event(0.0))
