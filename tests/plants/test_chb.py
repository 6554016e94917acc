"""CHB + L filter core against an ODE solver, itself, counted gate edges and bad inputs."""
import math
import time

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plants.chb import Chb
from plants.params import ParameterError

LF, RF, VG, FG = 12.6e-3, 0.6, 64.0, 50.0
W = 2 * math.pi * FG


def _ode_reference(gate_seq, steps, Vdc, Lf, Rf, Vg, fg, phase_g=0.0, i0=0.0, t0=0.0):
    # Independent model: eq. 1-4 written directly, cell voltage Vdc (S1 - S2).
    w = 2 * math.pi * fg
    Vdc = np.asarray(Vdc, float)

    def rhs(t, i, vo):
        return [(vo - Rf * i[0] - Vg * math.sin(w * t + phase_g)) / Lf]

    i, t = i0, t0
    out = []
    for g, h in zip(gate_seq, steps):
        g = np.asarray(g).reshape(-1, 2)
        vo = float(np.dot(Vdc, g[:, 0] - g[:, 1]))
        sol = solve_ivp(rhs, (t, t + h), [i], args=(vo,), method="DOP853", rtol=1e-10, atol=1e-12)
        i = sol.y[0, -1]
        t += h
        out.append(i)
    return np.array(out)


@pytest.mark.parametrize("Rf, Vdc", [(RF, (30.0, 30.0, 30.0)), (0.0, (30.0, 27.5, 33.0)),
                                     (5.0, (31.0, 29.0, 30.5))])
def test_random_sequence_against_solve_ivp(Rf, Vdc):
    rng = np.random.default_rng(11)
    n = 200
    gate_seq = [tuple(int(x) for x in rng.integers(0, 2, 6)) for _ in range(n)]
    steps = rng.uniform(5e-6, 400e-6, n)
    phase = 0.3
    expected = _ode_reference(gate_seq, steps, Vdc, LF, Rf, VG, FG, phase)
    p = Chb(3, Vdc, LF, Rf, VG, FG, phase)
    got = []
    t = 0.0
    for g, h in zip(gate_seq, steps):
        p.step(g, t, h)
        t += h
        got.append(p.i_f)
    # DOP853 at rtol 1e-10 vs the exact solution; the current reaches ~ 3 A over 200 steps.
    scale = np.max(np.abs(expected))
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * scale)
    assert p.v_g == pytest.approx(VG * math.sin(W * t + phase), rel=1e-12, abs=1e-12 * VG)  # round-off


def test_rf_zero_closed_form():
    # Rf = 0, v_o = Vdc, grid from zero phase: i(t) = Vdc t/Lf - (Vg/(Lf w)) (1 - cos w t).
    p = Chb(1, 30.0, LF, 0.0, VG, FG)
    h = 1e-4
    for k in range(50):
        p.step((1, 0), k * h, h)
    T = 50 * h
    expected = 30.0 * T / LF - VG / (LF * W) * (1 - math.cos(W * T))
    assert p.i_f == pytest.approx(expected, rel=1e-12)  # round-off over 50 steps


def test_no_grid_is_first_order_lag():
    p = Chb(2, (30.0, 20.0), LF, RF, 0.0, FG)
    p.step((1, 0, 0, 1), 0.0, 0.01)  # v_o = 30 - 20 = 10 V
    assert p.v_o == 10.0 and p.u == (1, -1) and p.v_c == (30.0, -20.0)
    assert p.i_f == pytest.approx(10.0 / RF * (1 - math.exp(-RF / LF * 0.01)), rel=1e-14)  # closed form


def test_one_big_step_equals_many_small_steps():
    gates = (1, 0, 1, 1, 0, 1)  # u = (1, 0, -1): v_o = 0 with equal Vdc; use unequal ones
    Vdc = (30.0, 25.0, 20.0)
    t0, T, m = 0.0123, 3e-3, 3000
    big = Chb(3, Vdc)
    big.reset(i_f=1.5)
    big.step(gates, t0, T)
    fine = Chb(3, Vdc)
    fine.reset(i_f=1.5)
    h = T / m
    for k in range(m):
        fine.step(gates, t0 + k * h, h)
    # Round-off accumulated over 3000 steps (|i| ~ 1-3 A, |terms| <~ 10 A per step).
    assert fine.i_f == pytest.approx(big.i_f, rel=1e-11, abs=1e-11)
    assert fine.v_g == pytest.approx(big.v_g, rel=1e-11, abs=1e-11)
    assert big.v_g == pytest.approx(VG * math.sin(W * (t0 + T)), rel=1e-13)  # round-off


def test_vo_is_sum_of_cell_voltages():
    rng = np.random.default_rng(5)
    Vdc = (30.0, 28.0, 31.5)
    p = Chb(3, Vdc)
    t = 0.0
    for _ in range(500):
        g = tuple(int(x) for x in rng.integers(0, 2, 6))
        p.step(g, t, 1e-4)
        t += 1e-4
        u = tuple(g[2 * i] - g[2 * i + 1] for i in range(3))
        assert p.u == u
        assert p.v_c == tuple(v * ui for v, ui in zip(Vdc, u))
        assert (p.v_c1, p.v_c2, p.v_c3) == p.v_c
        assert p.v_o == pytest.approx(sum(p.v_c), abs=1e-13)  # exact sum of <= 3 multiples
        assert p.gates == g


def test_counters_unipolar_one_cell():
    p = Chb()
    assert p.n_on == [0] * 12 and p.n_com == [0] * 12 and p.gates == (0,) * 6
    # Cell 2, unipolar: u = 0, 1, 0, -1, 0 via (S1, S2) = (0,0), (1,0), (1,1), (0,1), (0,0).
    cell2 = [(0, 0), (1, 0), (1, 1), (0, 1), (0, 0)]
    us = []
    for k, (s1, s2) in enumerate(cell2):
        p.step((0, 0, s1, s2, 0, 0), k * 1e-4, 1e-4)
        us.append(p.u[1])
    assert us == [0, 1, 0, -1, 0]
    # Leg 1 (S1_2): 0 1 1 0 0 -> up once, down once: T1 on 1, T2 on 1, each 2 changes.
    # Leg 2 (S2_2): 0 0 1 1 0 -> same for T3/T4.
    #                cell 1      cell 2      cell 3
    assert p.n_on == [0, 0, 0, 0, 1, 1, 1, 1, 0, 0, 0, 0]
    assert p.n_com == [0, 0, 0, 0, 2, 2, 2, 2, 0, 0, 0, 0]
    # Bipolar-like jump 0 -> u = 1 on cell 3 from (1, 1): leg 2 falls only.
    p.step((0, 0, 0, 0, 1, 1), 1e-3, 1e-4)
    p.step((0, 0, 0, 0, 1, 0), 1.1e-3, 1e-4)
    assert p.n_on[8:] == [1, 0, 1, 1]
    assert p.n_com[8:] == [1, 1, 2, 2]
    assert p.outputs()["n_on"] == tuple(p.n_on)


def test_lf_change_mid_run_takes_effect():
    gates = [(1, 0, 1, 0, 0, 0), (1, 0, 1, 0, 1, 0), (0, 0, 1, 1, 0, 1)] * 40
    h = 1e-4
    p = Chb()
    t = 0.0
    for g in gates:
        p.step(g, t, h)
        t += h
    i_mid = p.i_f
    p.Lf = 6.3e-3  # paper 001, Fig. 18: -50 %
    p.validate()
    for g in gates:
        p.step(g, t, h)
        t += h
    # A fresh plant with Lf = 6.3 mH started from the same current at the same time.
    q = Chb(Lf=6.3e-3)
    q.reset(i_f=i_mid)
    t2 = len(gates) * h
    for g in gates:
        q.step(g, t2, h)
        t2 += h
    assert p.i_f == pytest.approx(q.i_f, rel=1e-12, abs=1e-12)  # same arithmetic path
    ref = _ode_reference(gates, [h] * len(gates), (30.0,) * 3, 6.3e-3, RF, VG, FG,
                         i0=i_mid, t0=len(gates) * h)[-1]
    assert p.i_f == pytest.approx(ref, rel=1e-9, abs=1e-9)  # DOP853 at rtol 1e-10
    # And the change mattered: with 12.6 mH the current is different.
    r = Chb()
    r.reset(i_f=i_mid)
    t3 = len(gates) * h
    for g in gates:
        r.step(g, t3, h)
        t3 += h
    assert abs(r.i_f - p.i_f) > 1e-3


def test_lf_change_without_validate_still_recomputes():
    p = Chb()
    p.step((1, 0) * 3, 0.0, 1e-4)
    p.Lf = 6.3e-3  # cache is keyed on Lf, so even a caller that forgets validate() is exact
    i0 = p.i_f
    p.step((1, 0) * 3, 1e-4, 1e-4)
    q = Chb(Lf=6.3e-3)
    q.reset(i_f=i0)
    q.step((1, 0) * 3, 1e-4, 1e-4)
    assert p.i_f == q.i_f


def test_vdc_api():
    p = Chb(3, (30.0, 29.0, 31.0))
    assert p.Vdc == (30.0, 29.0, 31.0) and (p.Vdc1, p.Vdc2, p.Vdc3) == p.Vdc
    assert not hasattr(p, "Vdc4")
    p.step((1, 0, 1, 0, 1, 0), 0.0, 1e-4)
    assert p.v_o == 90.0
    p.set_vdc(2, 20.0)
    assert p.Vdc == (30.0, 20.0, 31.0)
    assert p.v_o == 90.0  # outputs still describe the last step
    p.step((1, 0, 1, 0, 1, 0), 1e-4, 1e-4)
    assert p.v_c == (30.0, 20.0, 31.0) and p.v_o == 81.0
    p.Vdc3 = 10  # plain attribute, takes effect at validate()
    p.validate()
    assert p.Vdc3 == 10.0 and type(p.Vdc3) is float
    p.step((1, 0, 1, 0, 1, 0), 2e-4, 1e-4)
    assert p.v_c3 == 10.0 and p.n_on[0] == 1  # re-applying the same gates counts nothing
    p.Vdc = 25.0
    assert p.Vdc == (25.0,) * 3
    with pytest.raises(IndexError):
        p.set_vdc(4, 1.0)
    assert Chb(5).Vdc == (30.0,) * 5 and Chb(5).n_on == [0] * 20


@pytest.mark.parametrize("kwargs, name", [
    ({"Lf": 0.0}, "Lf"), ({"Lf": float("nan")}, "Lf"), ({"Rf": -0.1}, "Rf"), ({"Vg": -1.0}, "Vg"),
    ({"fg": 0.0}, "fg"), ({"phase_g": float("inf")}, "phase_g"), ({"Vdc": (30.0, -1.0, 30.0)}, "Vdc2"),
    ({"Vdc": (30.0, 30.0)}, "Vdc"), ({"n": 0}, "n"), ({"n": 2.0}, "n"), ({"n": True}, "n")])
def test_bad_parameters(kwargs, name):
    with pytest.raises(ParameterError, match=rf"parameter {name} ") as info:
        Chb(**kwargs)
    assert info.value.name == name


def test_bad_change_rejected_by_validate():
    p = Chb()
    p.Vdc1 = -5.0
    with pytest.raises(ParameterError, match="parameter Vdc1 "):
        p.validate()
    p.Vdc1 = 30.0
    with pytest.raises(ParameterError, match="parameter Vdc3 "):
        p.set_vdc(3, float("nan"))


@pytest.mark.parametrize("gates, match", [((2, 0, 0, 0, 0, 0), "gate S1_1 = 2"),
                                          ((0, 0, 0, -1, 0, 0), "gate S2_2 = -1"),
                                          ((0, 0, 0, 0, 0.5, 0), "gate S1_3 = 0.5"),
                                          ((1, 0, 1, 0), "6 entries")])
def test_bad_gates_rejected(gates, match):
    p = Chb()
    with pytest.raises(ValueError, match=match):
        p.step(gates, 0.0, 1e-4)
    assert p.gates == (0,) * 6 and p.n_com == [0] * 12 and p.i_f == 0.0


def test_bad_step_rejected():
    p = Chb()
    with pytest.raises(ValueError, match="h = 0"):
        p.step((1, 0) * 3, 0.0, 0.0)
    assert p.gates == (0,) * 6 and p.n_com == [0] * 12 and p.i_f == 0.0


def test_gate_types_accepted():
    p = Chb()
    p.step(np.array([1, 0, True, 0, 1.0, 0]), 0.0, 1e-4)
    assert p.gates == (1, 0, 1, 0, 1, 0) and all(type(x) is int for x in p.gates)


def test_outputs_dict():
    p = Chb()
    p.step((1, 0, 0, 1, 1, 1), 0.0, 2e-4)
    out = p.outputs()
    assert set(out) == {"i_f", "v_o", "v_g", "v_c", "v_c1", "v_c2", "v_c3", "u", "n_on", "n_com"}
    assert out["v_c"] == (30.0, -30.0, 0.0) and out["v_o"] == 0.0 and out["u"] == (1, -1, 0)
    assert out["i_f"] == p.i_f and out["v_g"] == pytest.approx(VG * math.sin(W * 2e-4), rel=1e-13)


def test_step_time(capsys):
    # Per-call cost of step() with n = 3, a fixed h and gates changing every 4th call.
    p = Chb()
    seq = [(1, 0, 0, 0, 0, 0), (1, 0, 1, 0, 0, 0)]
    m = 20000
    h = 1e-4
    t0 = time.perf_counter()
    for k in range(m):
        p.step(seq[(k >> 2) & 1], k * h, h)
    changing = (time.perf_counter() - t0) / m
    g = (1, 0, 1, 0, 1, 0)
    t0 = time.perf_counter()
    for k in range(m):
        p.step(g, k * h, h)
    constant = (time.perf_counter() - t0) / m
    with capsys.disabled():
        print(f"\nChb.step (n=3): {constant * 1e6:.2f} us/call constant gates, "
              f"{changing * 1e6:.2f} us/call gates changing every 4th call")
    assert constant < 50e-6  # generous: a few us expected; guards against a pathological path
