"""VSI + RL load core against the closed form, an ODE solver, and counted gate edges."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plants.params import ParameterError
from plants.switching import TWO_LEVEL_STATES
from plants.vsi_rl import VsiRl

VDC, R, L = 520.0, 10.0, 10e-3
TAU = L / R


def _currents(p):
    return np.array([p.ia, p.ib, p.ic])


@pytest.mark.parametrize("gates", [(1, 0, 0), (1, 1, 0), (0, 1, 1), (0, 0, 1)])
def test_constant_gates_closed_form(gates):
    v = VDC * (np.array(gates) - sum(gates) / 3.0)
    h = 1e-6
    fine = VsiRl(VDC, R, L)
    n_done = 0
    for n in (100, 500, 1000, 2000, 5000):  # 0.1 tau .. 5 tau
        for _ in range(n - n_done):
            fine.step(gates, h)
        n_done = n
        t = n * h
        expected = v / R * (1.0 - math.exp(-t / TAU))
        np.testing.assert_allclose(_currents(fine), expected, rtol=1e-12)  # round-off over n steps
        big = VsiRl(VDC, R, L)
        big.step(gates, t)
        np.testing.assert_allclose(_currents(big), expected, rtol=1e-12)  # round-off
        np.testing.assert_allclose(_currents(big), _currents(fine), rtol=1e-12)  # round-off
        assert (fine.van, fine.vbn, fine.vcn) == pytest.approx(tuple(v), rel=1e-15)


def test_zero_resistance_is_a_ramp():
    p = VsiRl(VDC, 0.0, L)
    for _ in range(10):
        p.step((1, 0, 0), 1e-5)
    # di/dt = v/L with v_an = 2/3 Vdc.
    assert p.ia == pytest.approx(2 / 3 * VDC * 1e-4 / L, rel=1e-13)  # closed form
    assert p.ib == pytest.approx(-1 / 3 * VDC * 1e-4 / L, rel=1e-13)  # closed form


def _ode_reference(gate_seq, steps, Vdc, R, L):
    # Independent model: leg voltages to the negative rail, neutral voltage from eq. 4-6.
    def rhs(t, i, s):
        v_xN = Vdc * np.asarray(s, float)
        v_nN = v_xN.sum() / 3.0
        return (v_xN - v_nN - R * i) / L

    i = np.zeros(3)
    out = []
    for s, h in zip(gate_seq, steps):
        sol = solve_ivp(rhs, (0.0, h), i, args=(s,), method="DOP853", rtol=1e-13, atol=1e-12)
        i = sol.y[:, -1]
        out.append(i)
    return np.array(out)


def test_random_sequence_against_solve_ivp():
    rng = np.random.default_rng(7)
    n = 300
    gate_seq = [TWO_LEVEL_STATES[j] for j in rng.integers(0, 8, n)]
    steps = rng.uniform(5e-6, 300e-6, n)
    expected = _ode_reference(gate_seq, steps, VDC, R, L)
    p = VsiRl(VDC, R, L)
    got = []
    for s, h in zip(gate_seq, steps):
        p.step(s, h)
        got.append(_currents(p))
    # Cross-check between integrators: DOP853 at rtol 1e-13 vs the exact solution.
    np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-10 * VDC / R)


def test_currents_sum_to_zero():
    rng = np.random.default_rng(3)
    p = VsiRl()
    for j in rng.integers(0, 8, 2000):
        p.step(TWO_LEVEL_STATES[j], 50e-6)
        assert abs(p.ia + p.ib + p.ic) < 1e-12 * VDC / R  # round-off
        assert abs(p.van + p.vbn + p.vcn) < 1e-12 * VDC  # round-off


def test_counters_on_known_sequence():
    p = VsiRl()
    assert p.gates == (0, 0, 0) and p.n_on == [0] * 6 and p.n_com == [0] * 6
    seq = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (1, 1, 0), (0, 1, 1), (1, 1, 1), (0, 0, 0)]
    for s in seq:
        p.step(s, 1e-4)
    # Leg a: 0 1 1 1 0 1 0 -> up x2, down x2.  Leg b: 0 0 1 1 1 1 0 -> up x1, down x1.
    # Leg c: 0 0 0 0 1 1 0 -> up x1, down x1.
    #            S1 S2 S3 S4 S5 S6
    assert p.n_on == [2, 1, 1, 2, 1, 1]
    assert p.n_com == [4, 2, 2, 4, 2, 2]
    assert p.gates == (0, 0, 0)
    # Every commutation of a leg moves both of its switches.
    assert p.n_com[:3] == p.n_com[3:]


def test_first_turn_on_of_lower_switch_counts_only_after_a_rise():
    p = VsiRl()
    p.step((1, 1, 1), 1e-4)
    assert p.n_on == [1, 1, 1, 0, 0, 0]
    assert p.n_com == [1, 1, 1, 1, 1, 1]
    p.step((0, 1, 1), 1e-4)
    assert p.n_on == [1, 1, 1, 1, 0, 0]


@pytest.mark.parametrize("kwargs, name", [({"L": 0.0}, "L"), ({"R": -1.0}, "R"), ({"Vdc": 0.0}, "Vdc"),
                                          ({"L": float("nan")}, "L")])
def test_bad_parameters(kwargs, name):
    with pytest.raises(ParameterError, match=rf"parameter {name} ") as info:
        VsiRl(**kwargs)
    assert info.value.name == name


def test_validate_after_change():
    p = VsiRl()
    p.step((1, 0, 0), 1e-4)
    p.L = -1e-3
    with pytest.raises(ParameterError, match="parameter L "):
        p.validate()
    # A valid change takes effect at the next step (the exponential is recomputed).
    p2 = VsiRl()
    p2.step((1, 0, 0), 1e-4)
    p2.R = 5.0
    p2.validate()
    ia0 = p2.ia
    p2.step((1, 0, 0), 1e-4)
    v = 2 / 3 * VDC
    assert p2.ia == pytest.approx(v / 5.0 + (ia0 - v / 5.0) * math.exp(-5.0 * 1e-4 / L), rel=1e-13)  # closed form


@pytest.mark.parametrize("gates, leg, value", [((2, 0, 0), "Sa", "2"), ((0, -1, 0), "Sb", "-1"),
                                               ((0, 0, 0.5), "Sc", "0.5")])
def test_bad_gate_rejected(gates, leg, value):
    p = VsiRl()
    with pytest.raises(ValueError, match=rf"gate {leg} = {value}"):
        p.step(gates, 1e-4)
    # Nothing was applied or counted.
    assert p.gates == (0, 0, 0) and p.n_com == [0] * 6 and p.ia == 0.0


def test_bad_gate_shape_and_step_rejected():
    p = VsiRl()
    with pytest.raises(ValueError, match="3 entries"):
        p.step((1, 0), 1e-4)
    with pytest.raises(ValueError, match="h = 0"):
        p.step((1, 0, 0), 0.0)
    assert p.gates == (0, 0, 0) and p.n_com == [0] * 6


def test_outputs_dict():
    p = VsiRl()
    p.step((1, 1, 0), 2e-4)
    out = p.outputs()
    assert set(out) == {"ia", "ib", "ic", "van", "vbn", "vcn"}
    assert out["ia"] == p.ia and out["vcn"] == pytest.approx(-2 / 3 * VDC, rel=1e-15)
