"""VSI + PMSM core against an independent ODE, closed forms, an energy balance and counted edges.

Accuracy model used by the tolerances: RK4 on a solution that rotates at ``omega_e`` (the
abc voltage is constant within a step, so it rotates in dq) has a local error of about
``(omega_e h_int)^5 / 120`` of the rotating part per substep, i.e. a global relative error
of about ``t omega_e^5 h_int^4 / 120`` after a time ``t`` (:func:`_rk4_estimate`). At the
default ``h_int = 2.5e-6`` s, the Table I speeds and the 5-75 ms runs here that is below
3e-13, near round-off, which grows at most like (number of substeps) x eps. The tests at
a coarse ``h_int`` check that this estimate is honest (the error is seen, within a factor
10 of it, with order 4).
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plants.params import ParameterError
from plants.pmsm import Pmsm
from plants.switching import TWO_LEVEL_STATES, TwoLevelSwitchCounter
from plants.vsi_rl import VsiRl

# 000, Table I
VDC, RS, LS, PSI, P, J = 700.0, 0.1379, 19.43e-3, 0.42675, 3, 0.01
EPS = np.finfo(float).eps
SQRT3 = math.sqrt(3.0)
TWO_PI = 2.0 * math.pi


def _rk4_estimate(t, omega_e, h_int):
    """Relative global RK4 error after time t on a solution rotating at omega_e (docstring)."""
    return t * abs(omega_e) ** 5 * h_int ** 4 / 120.0


def _v_alpha_beta(gates, Vdc):
    # Written out here, not taken from plants: leg voltages Vdc S_x to the negative rail,
    # amplitude-invariant Clarke (the common mode v_nN drops out).
    va, vb, vc = (Vdc * s for s in gates)
    return (2.0 * va - vb - vc) / 3.0, (vb - vc) / SQRT3


def _i_alpha_beta(m):
    # From the phase-current outputs, amplitude-invariant Clarke written out.
    return (2.0 * m.ia - m.ib - m.ic) / 3.0, (m.ib - m.ic) / SQRT3


def _angle_diff(a, b):
    return (np.asarray(a) - np.asarray(b) + math.pi) % TWO_PI - math.pi


# -- against an independent ODE -------------------------------------------------------------
def _reference(params, gate_seq, h, TL, w0, th0):
    """solve_ivp (DOP853, rtol 1e-10, atol 1e-12) of the machine written independently.

    Stationary frame, stator flux linkage as state: ``dpsi_ab/dt = v_ab - Rs i_ab`` with
    ``psi_ab = R(theta) (Ld i_d + psi_pm, Lq i_q)``, so ``i_ab`` follows from ``psi_ab``
    and ``theta`` by rotating into the rotor frame; ``Te = 1.5 p (psi_a i_b - psi_b i_a)``,
    ``J dw/dt = Te - TL - B w``, ``dtheta/dt = p w``. Returns rows (i_d, i_q, w, theta).
    """
    Vdc, Rs, Ld, Lq, psi, p, Jm, B = (params[k] for k in ("Vdc", "Rs", "Ld", "Lq", "psi_pm",
                                                          "p", "J", "B"))

    def currents(pa, pb, th):
        c, s = math.cos(th), math.sin(th)
        i_d = (c * pa + s * pb - psi) / Ld
        i_q = (c * pb - s * pa) / Lq
        return i_d, i_q, c * i_d - s * i_q, s * i_d + c * i_q

    def rhs(t, y, va, vb):
        pa, pb, w, th = y
        _, _, ia, ib = currents(pa, pb, th)
        te = 1.5 * p * (pa * ib - pb * ia)
        return [va - Rs * ia, vb - Rs * ib, (te - TL - B * w) / Jm, p * w]

    y = np.array([psi * math.cos(th0), psi * math.sin(th0), w0, th0])
    rows = []
    for g in gate_seq:
        sol = solve_ivp(rhs, (0.0, h), y, args=_v_alpha_beta(g, Vdc), method="DOP853",
                        rtol=1e-10, atol=1e-12)
        y = sol.y[:, -1]
        i_d, i_q, _, _ = currents(y[0], y[1], y[3])
        rows.append((i_d, i_q, y[2], y[3]))
    return np.array(rows)


@pytest.mark.parametrize("Ld, Lq", [(LS, LS), (15e-3, 25e-3)])
def test_random_sequence_against_solve_ivp(Ld, Lq):
    params = dict(Vdc=VDC, Rs=RS, Ld=Ld, Lq=Lq, psi_pm=PSI, p=P, J=J, B=1e-3)
    rng = np.random.default_rng(11)
    n, h, TL, w0, th0 = 400, 12.5e-6, 10.0, 100.0, 0.3  # 5 ms at 80 kHz, free speed
    gate_seq = [TWO_LEVEL_STATES[j] for j in rng.integers(0, 8, n)]
    ref = _reference(params, gate_seq, h, TL, w0, th0)
    i_scale = np.max(np.abs(ref[:, :2]))
    assert i_scale > 5.0 and abs(ref[-1, 2] - w0) > 5.0  # currents and speed really move
    omega_e = P * np.max(np.abs(ref[:, 2]))
    for h_int in (1e-6, h):
        m = Pmsm(**params, omega_m0=w0, theta_e0=th0, h_int=h_int)
        got = []
        for g in gate_seq:
            m.step(g, TL, h)
            got.append((m.id, m.iq, m.omega_m, m.theta_e))
        got = np.array(got)
        err_i = np.max(np.abs(got[:, :2] - ref[:, :2])) / i_scale
        est = _rk4_estimate(n * h, omega_e, h_int)
        # RK4 estimate (x10) + round-off over n ceil(h/h_int) substeps (measured: 2e-15 to
        # 5e-15 at h_int = 1e-6; DOP853 over 12.5 us segments is as good: against itself at
        # max_step h/8 it moves by 3e-15).
        n_sub = n * math.ceil(h / h_int)
        tol = 10.0 * est + n_sub * EPS
        assert err_i < tol
        assert np.max(np.abs(got[:, 2] - ref[:, 2])) < tol * abs(w0)
        assert np.max(np.abs(_angle_diff(got[:, 3], ref[:, 3]))) < tol
        if h_int == h:
            # One substep per 12.5 us: the RK4 error (about 2e-12) is resolved, and within
            # a factor 10 of the estimate, so the comparison is sharp enough to trust tol.
            assert est > 10 * n_sub * EPS and err_i > 0.1 * est


# -- closed form at locked speed -----------------------------------------------------------
def _closed_form(i0, v, t, omega_e, th0, R=RS, L=LS, psi=PSI):
    """Current of the non-salient machine at constant speed, constant stator voltage.

    Complex stationary frame, ``i = i_alpha + j i_beta``, ``v = v_alpha + j v_beta`` constant
    (gates held), rotor angle ``th(t) = th0 + omega_e t``. The stator flux is
    ``L i + psi e^{j th}``, so ``L di/dt = v - R i - e(t)`` with the back-EMF
    ``e(t) = j omega_e psi e^{j th(t)} = omega_e psi (-sin th, cos th)``. This is linear
    first order with sinusoidal forcing; a particular solution is ``v/R + A e^{j th(t)}``
    where ``(R + j omega_e L) A = -j omega_e psi``, and the homogeneous one decays as
    ``exp(-R t/L)``. Hence::

        i(t) = v/R + A e^{j th(t)} + (i0 - v/R - A e^{j th0}) exp(-R t/L)
             = i0 exp(-R t/L) + (v/R) (1 - exp(-R t/L)) + A (e^{j th(t)} - e^{j th0} exp(-R t/L)),
        A = -j omega_e psi / (R + j omega_e L).

    Evaluated in the second form with ``expm1``: the first one cancels ``v/R`` (3.4 kA
    here) against itself and would lose 1e-12 A to round-off.
    """
    A = -1j * omega_e * psi / (R + 1j * omega_e * L)
    x = R * t / L
    decay = math.exp(-x)
    return i0 * decay - v / R * math.expm1(-x) + A * (np.exp(1j * (th0 + omega_e * t))
                                                      - np.exp(1j * th0) * decay)


def test_locked_speed_closed_form():
    w, th0, h = 1200 * TWO_PI / 60, 0.7, 12.5e-6  # rated speed, Table I
    omega_e = P * w
    m = Pmsm(speed_locked=True, omega_m0=w, theta_e0=th0)
    i0 = 0.0j
    t_seg = 0.0
    checks = (1, 10, 100, 1000)
    scale = PSI / LS  # the short-circuit current, then the largest current so far
    for gates in ((1, 0, 0), (0, 1, 1), (0, 0, 0)):  # each held 12.5 ms
        v = complex(*_v_alpha_beta(gates, VDC))
        done = 0
        for k in checks:
            for _ in range(k - done):
                m.step(gates, 50.0, h)  # TL has no effect when locked
            done = k
            expected = _closed_form(i0, v, k * h, omega_e, th0 + omega_e * t_seg)
            ia, ib = _i_alpha_beta(m)
            # RK4 estimate + round-off over the ceil(h/h_int) substeps per step so far
            # (worst case, linear growth), relative to the largest current so far.
            scale = max(abs(expected), scale)
            n_sub = math.ceil(h / m.h_int * (1 - 1e-12)) * (round(t_seg / h) + k)
            tol = _rk4_estimate(t_seg + k * h, omega_e, m.h_int) + n_sub * EPS
            assert abs(complex(ia, ib) - expected) < tol * scale
            assert m.omega_m == w
        i0 = _closed_form(i0, v, done * h, omega_e, th0 + omega_e * t_seg)
        t_seg += done * h
    assert scale > 250.0  # the test exercised large currents, not a trivial zero


def test_rk4_order_against_closed_form():
    # Coarse internal steps at high speed, one communication step: error ~ h_int^4.
    w, th0, h, gates = 300.0, 0.2, 2e-3, (1, 1, 0)
    omega_e = P * w
    v = complex(*_v_alpha_beta(gates, VDC))
    expected = _closed_form(0.0j, v, h, omega_e, th0)
    errors = []
    for h_int in (1e-4, 5e-5, 2.5e-5):
        m = Pmsm(speed_locked=True, omega_m0=w, theta_e0=th0, h_int=h_int)
        m.step(gates, 0.0, h)
        err = abs(complex(*_i_alpha_beta(m)) - expected) / abs(expected)
        est = _rk4_estimate(h, omega_e, h_int)
        assert 0.1 * est < err < 10.0 * est  # the estimate of the module docstring
        errors.append(err)
    for coarse, fine in zip(errors, errors[1:]):
        assert 12.0 < coarse / fine < 20.0  # order 4: halving h_int divides by 2^4 = 16


def test_substeps_are_the_fewest_with_step_at_most_h_int():
    # 3e-3 / 3e-4 evaluates to 10.000000000000002: ceil alone would take 11 substeps.
    h, gates = 3e-3, (1, 0, 0)
    states = []
    for h_int in (3e-4, h / 10, h / 10.5):
        m = Pmsm(speed_locked=True, omega_m0=300.0, h_int=h_int)
        m.step(gates, 0.0, h)
        states.append((m.id, m.iq))
    assert states[0] == states[1]  # both 10 substeps of h/10
    assert states[2] != states[0]  # 11 substeps: a different RK4 error (about 1e-7 here)


# -- torque, mechanics, energy ---------------------------------------------------------------
def test_torque_constant_table_i():
    m = Pmsm()
    m.id, m.iq = 0.0, 15.0
    assert m.Te == pytest.approx(1.5 * P * PSI * 15.0, rel=1e-15)  # closed form, 28.806 N m
    assert 28.5 <= m.Te < 29.5  # Table I: 29 N m at 15 A, given to 2 significant digits
    # Reluctance torque when salient: 1.5 p (psi iq + (Ld - Lq) id iq).
    s = Pmsm(Ld=15e-3, Lq=25e-3)
    s.id, s.iq = -5.0, 15.0
    assert s.Te == pytest.approx(1.5 * P * (PSI * 15.0 + (15e-3 - 25e-3) * -5.0 * 15.0), rel=1e-15)


@pytest.mark.parametrize("B", [0.0, 0.02])
def test_mechanics_without_current(B):
    # psi_pm = 0 and gates (0, 0, 0): no voltage, no back-EMF, the currents stay exactly 0
    # and only J dw/dt = -TL - B w remains (closed form below).
    w0, th0, TL, h, n = 50.0, 1.0, 5.0, 12.5e-6, 6000
    m = Pmsm(psi_pm=0.0, B=B, omega_m0=w0, theta_e0=th0)
    for _ in range(n):
        m.step((0, 0, 0), TL, h)
    t = n * h
    if B == 0.0:
        w = w0 - TL * t / J
        th = th0 + P * (w0 * t - TL * t * t / (2 * J))
    else:
        a = w0 + TL / B
        w = a * math.exp(-B * t / J) - TL / B
        th = th0 + P * (a * J / B * (1.0 - math.exp(-B * t / J)) - TL / B * t)
    assert m.id == 0.0 and m.iq == 0.0 and m.Te == 0.0
    assert abs(w0 - w) > 30.0  # the load really decelerated the shaft
    # B = 0: RK4 is exact for this polynomial solution; B > 0: (B h/J)^5 / 120 ~ 1e-24.
    # Round-off over n ceil(h/h_int) substeps.
    tol = n * 13 * EPS
    assert abs(m.omega_m - w) < tol * w0
    assert abs(_angle_diff(m.theta_e, th)) < tol * abs(th - th0)


def test_speed_locked_holds_speed_and_advances_angle_exactly():
    w, th0, h, n = -200.0, 0.5, 12.5e-6, 4000
    m = Pmsm(speed_locked=True, omega_m0=w, theta_e0=th0)
    rng = np.random.default_rng(4)
    for k, j in enumerate(rng.integers(0, 8, n), start=1):
        m.step(TWO_LEVEL_STATES[j], 1e3, h)
        assert m.omega_m == w and m.omega_e == P * w
        assert 0.0 <= m.theta_e < TWO_PI
    # theta_e0 + p w t, to the round-off of n additions of a wrapped angle
    assert abs(_angle_diff(m.theta_e, th0 + P * w * n * h)) < n * 4 * EPS * TWO_PI


def test_energy_balance():
    """Electric energy in = copper loss + magnetic energy + kinetic energy (TL = B = 0).

    Power in the abc frame, ``sum v_xn i_x`` (no Clarke scaling involved), so the factor 1.5
    of the torque is checked against the amplitude-invariant transform. The integrals are
    Simpson's rule over pairs of 1 us steps with the gates held: its error,
    ``(2 h)^4 omega_e^4 / 2880`` relative, is about 1e-21 here, so the residual is round-off.
    Magnetic energy ``0.75 (Ld id^2 + Lq iq^2)``, kinetic ``J w^2 / 2``.
    """
    Ld, Lq, w0 = 15e-3, 25e-3, 100.0
    m = Pmsm(Ld=Ld, Lq=Lq, omega_m0=w0, theta_e0=0.4)
    rng = np.random.default_rng(2)
    h = 1e-6
    e_in = e_cu = 0.0
    cur = (m.ia, m.ib, m.ic)
    for j in rng.integers(0, 8, 400):
        g = TWO_LEVEL_STATES[j]
        for _ in range(12):  # gates held 24 us
            i0 = cur
            m.step(g, 0.0, h)
            i1 = (m.ia, m.ib, m.ic)
            m.step(g, 0.0, h)
            i2 = cur = (m.ia, m.ib, m.ic)
            v = (m.van, m.vbn, m.vcn)
            e_in += h / 3 * sum(vx * (a + 4 * b + c) for vx, a, b, c in zip(v, i0, i1, i2))
            e_cu += h / 3 * RS * sum(a * a + 4 * b * b + c * c for a, b, c in zip(i0, i1, i2))
    w_mag = 0.75 * (Ld * m.id ** 2 + Lq * m.iq ** 2)
    w_kin = 0.5 * J * (m.omega_m ** 2 - w0 ** 2)
    assert abs(w_kin) > 0.01 * e_in  # the shaft exchanged a real share of the energy
    residual = e_in - e_cu - w_mag - w_kin
    assert abs(residual) < 1e-10 * abs(e_in)  # round-off (measured 1e-13)


def test_currents_and_voltages_sum_to_zero():
    rng = np.random.default_rng(3)
    m = Pmsm(omega_m0=50.0)
    for j in rng.integers(0, 8, 2000):
        m.step(TWO_LEVEL_STATES[j], 5.0, 12.5e-6)
        scale = max(abs(m.ia), abs(m.ib), abs(m.ic), 1.0)
        assert abs(m.ia + m.ib + m.ic) < 8 * EPS * scale  # round-off of the inverse Clarke
        assert abs(m.van + m.vbn + m.vcn) < 8 * EPS * VDC
    assert scale > 5.0


def test_phase_currents_are_the_inverse_park_clarke_of_dq():
    m = Pmsm()
    m.id, m.iq, m.theta_e = 3.0, -4.0, 1.1
    c, s = math.cos(1.1), math.sin(1.1)
    ia, ib = 3.0 * c + 4.0 * s, 3.0 * s - 4.0 * c  # alpha, beta
    assert m.ia == pytest.approx(ia, rel=1e-15)
    assert m.ib == pytest.approx(-ia / 2 + SQRT3 / 2 * ib, rel=1e-14)
    assert m.ic == pytest.approx(-ia / 2 - SQRT3 / 2 * ib, rel=1e-14)
    # Amplitude-invariant: over a turn of the rotor the peak phase current is |i_dq| = 5 A.
    peaks = []
    for th in np.linspace(0.0, TWO_PI, 721):
        m.theta_e = th
        peaks.append(max(abs(m.ia), abs(m.ib), abs(m.ic)))
    assert max(peaks) == pytest.approx(5.0, rel=1e-5)  # 0.5 deg grid: 1 - cos(0.25 deg) = 1e-5


# -- counters, parameters, interface ---------------------------------------------------------
def test_counters_on_known_sequence():
    m = Pmsm()
    assert m.gates == (0, 0, 0) and m.n_on == [0] * 6 and m.n_com == [0] * 6
    seq = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (1, 1, 0), (0, 1, 1), (1, 1, 1), (0, 0, 0)]
    for s in seq:
        m.step(s, 0.0, 1e-5)
    # Same sequence and counts as tests/plants/test_vsi_rl.py.
    assert m.n_on == [2, 1, 1, 2, 1, 1]
    assert m.n_com == [4, 2, 2, 4, 2, 2]
    assert m.gates == (0, 0, 0)


def test_counters_match_vsi_rl_and_the_shared_counter():
    rng = np.random.default_rng(8)
    m, r, c = Pmsm(), VsiRl(), TwoLevelSwitchCounter()
    for j in rng.integers(0, 8, 500):
        g = TWO_LEVEL_STATES[j]
        m.step(list(g), 0.0, 12.5e-6)  # lists are accepted too
        r.step(g, 12.5e-6)
        assert c.apply(np.array(g)) == g
    assert m.n_on == r.n_on == c.n_on and m.n_com == r.n_com == c.n_com
    assert sum(m.n_on) > 300 and m.n_com[:3] == m.n_com[3:]
    assert type(m.gates[0]) is int
    m.reset()
    assert m.n_on == [0] * 6 and m.n_com == [0] * 6 and m.gates == (0, 0, 0)


def test_shared_counter_rejects_and_canonicalises():
    c = TwoLevelSwitchCounter()
    assert c.apply((True, 1.0, np.int64(0))) == (1, 1, 0)
    assert c.n_on == [1, 1, 0, 0, 0, 0] and c.n_com == [1, 1, 0, 1, 1, 0]
    with pytest.raises(ValueError, match="gate Sc = 0.5"):
        c.apply((1, 1, 0.5))
    assert c.gates == (1, 1, 0) and c.n_on == [1, 1, 0, 0, 0, 0]
    c.reset()
    assert c.gates == (0, 0, 0) and c.n_com == [0] * 6


@pytest.mark.parametrize("gates, leg, value", [((2, 0, 0), "Sa", "2"), ((0, -1, 0), "Sb", "-1"),
                                               ((0, 0, 0.5), "Sc", "0.5")])
def test_bad_gate_rejected(gates, leg, value):
    m = Pmsm(omega_m0=10.0)
    with pytest.raises(ValueError, match=rf"gate {leg} = {value}"):
        m.step(gates, 0.0, 1e-5)
    assert m.gates == (0, 0, 0) and m.n_com == [0] * 6
    assert (m.id, m.iq, m.omega_m, m.theta_e) == (0.0, 0.0, 10.0, 0.0)


def test_bad_shape_step_and_torque_rejected():
    m = Pmsm()
    with pytest.raises(ValueError, match="3 entries"):
        m.step((1, 0), 0.0, 1e-5)
    with pytest.raises(ValueError, match="h = 0"):
        m.step((1, 0, 0), 0.0, 0.0)
    with pytest.raises(ValueError, match="h = -1e-05"):
        m.step((1, 0, 0), 0.0, -1e-5)
    with pytest.raises(TypeError):
        m.step((1, 0, 0), "10", 1e-5)
    assert m.gates == (0, 0, 0) and m.n_com == [0] * 6 and m.iq == 0.0


@pytest.mark.parametrize("kwargs, name", [
    ({"Vdc": 0.0}, "Vdc"), ({"Rs": -1.0}, "Rs"), ({"Ld": 0.0}, "Ld"), ({"Lq": -1e-3}, "Lq"),
    ({"psi_pm": -0.1}, "psi_pm"), ({"p": 0}, "p"), ({"p": 2.5}, "p"), ({"p": float("nan")}, "p"),
    ({"J": 0.0}, "J"), ({"B": -0.01}, "B"), ({"h_int": 0.0}, "h_int"),
    ({"Ld": float("nan")}, "Ld"),
    ({"speed_locked": 2}, "speed_locked"), ({"omega_m0": float("inf")}, "omega_m0"),
    ({"theta_e0": float("nan")}, "theta_e0"),
])
def test_bad_parameters(kwargs, name):
    with pytest.raises(ParameterError, match=rf"parameter {name} ") as info:
        Pmsm(**kwargs)
    assert info.value.name == name


def test_parameters_stored_and_accepted_forms():
    m = Pmsm(p=3.0, speed_locked=1, Rs=0, psi_pm=0)
    assert m.p == 3 and type(m.p) is int and m.speed_locked is True
    assert m.Rs == 0.0 and m.psi_pm == 0.0
    assert Pmsm(theta_e0=-1.0).theta_e == pytest.approx(TWO_PI - 1.0, rel=1e-15)


def test_validate_before_first_step_applies_initial_conditions():
    m = Pmsm()
    m.omega_m0, m.theta_e0 = 50.0, 7.0  # as an FMU sets parameters during initialisation
    m.validate()
    assert m.omega_m == 50.0 and m.theta_e == pytest.approx(7.0 - TWO_PI, rel=1e-15)
    m.step((1, 0, 0), 0.0, 1e-5)
    w = m.omega_m
    m.omega_m0 = 10.0
    m.validate()
    assert m.omega_m == w  # a running machine keeps its state
    m.reset()
    assert m.omega_m == 10.0 and m.id == m.iq == 0.0


def test_validate_after_change():
    m = Pmsm()
    m.step((1, 0, 0), 0.0, 1e-5)
    m.Lq = 0.0
    with pytest.raises(ParameterError, match="parameter Lq "):
        m.validate()
    # A valid change takes effect at the next step (tables and substeps recomputed).
    m2 = Pmsm(speed_locked=True)
    m2.step((1, 0, 0), 0.0, 1e-5)
    m2.Vdc = 350.0
    m2.validate()
    m2.step((1, 0, 0), 0.0, 1e-5)
    assert m2.van == pytest.approx(2 / 3 * 350.0, rel=1e-15)
    # At standstill the current rises as (1 - exp(-Rs t/Ls)) v/Rs: closed form over 2 steps.
    i1 = 2 / 3 * 700.0 / RS * -math.expm1(-RS * 1e-5 / LS)
    v2 = 2 / 3 * 350.0
    i2 = v2 / RS + (i1 - v2 / RS) * math.exp(-RS * 1e-5 / LS)
    assert m2.ia == pytest.approx(i2, rel=1e-12)  # RK4 on exp(-Rs t/L): (Rs h/L)^5 / 120


def test_outputs_dict():
    m = Pmsm(omega_m0=20.0)
    m.step((1, 1, 0), 3.0, 2e-4)
    out = m.outputs()
    assert set(out) == {"ia", "ib", "ic", "id", "iq", "theta_e", "omega_m", "omega_e", "Te",
                        "van", "vbn", "vcn", "dead_an", "dead_bn", "dead_cn", "n_on", "n_com"}
    assert out["ia"] == m.ia and out["iq"] == m.iq and out["Te"] == m.Te
    assert out["omega_e"] == P * out["omega_m"] and out["n_on"] == [1, 1, 0, 0, 0, 0]
    assert out["vcn"] == pytest.approx(-2 / 3 * VDC, rel=1e-15)
    out["n_on"][0] = 99  # a copy
    assert m.n_on[0] == 1
