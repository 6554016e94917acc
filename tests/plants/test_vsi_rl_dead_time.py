"""Dead time in the two-level VSI + RL plant (:meth:`plants.vsi_rl.VsiRl._step_dead`).

Against a piecewise closed form written out for one switching leg (the other two held),
both current signs and a current that reaches zero inside the dead time; and the
three-phase plant against an independent integration (``solve_ivp`` with the diode logic
as events) over random gate sequences. With ``t_dead = 0`` nothing changes.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plants.switching import TWO_LEVEL_STATES
from plants.vsi_rl import VsiRl

VDC, R, L = 520.0, 10.0, 10e-3
TAU = L / R


def _free(i0, v, t):
    """``L di/dt = v - R i`` from ``i0`` after ``t``."""
    return v / R + (i0 - v / R) * math.exp(-t / TAU)


def test_zero_dead_time_changes_nothing():
    rng = np.random.default_rng(2)
    a, b = VsiRl(), VsiRl(t_dead=0.0)
    a_rows, b_rows = [], []
    for k in rng.integers(0, 8, 400):
        g = TWO_LEVEL_STATES[k]
        a.step(g, 25e-6)
        b.step(g, 25e-6)
        a_rows.append((a.ia, a.ib, a.ic, a.van, a.vbn, a.vcn))
        b_rows.append((b.ia, b.ib, b.ic, b.van, b.vbn, b.vcn))
    assert a_rows == b_rows and a.n_com == b.n_com


def test_rising_edge_with_current_out_of_the_leg_waits_for_the_dead_time():
    """Leg a 0 -> 1 with i_a > 0: the lower diode keeps v_aN = 0 for t_d (the voltage
    lost), then v_an = 2 Vdc / 3. b, c at 0 throughout."""
    td, h = 3e-6, 25e-6
    m = VsiRl(t_dead=td)
    m.ia, m.ib, m.ic = 4.0, -2.0, -2.0
    m.step((1, 0, 0), h)
    i_td = [x * math.exp(-td / TAU) for x in (4.0, -2.0, -2.0)]   # all legs at 0: free decay
    v = (2 * VDC / 3, -VDC / 3, -VDC / 3)
    expected = [_free(i0, vx, h - td) for i0, vx in zip(i_td, v)]
    assert [m.ia, m.ib, m.ic] == pytest.approx(expected, abs=1e-12)
    assert m.van == pytest.approx(2 * VDC / 3 * (h - td) / h, rel=1e-12)   # the mean over h
    again = VsiRl(t_dead=td)    # the same with the edge in its own short step
    again.ia, again.ib, again.ic = 4.0, -2.0, -2.0
    again.step((1, 0, 0), td)
    assert again.van == pytest.approx(0.0, abs=1e-9) and again.ia == pytest.approx(i_td[0], abs=1e-12)


def test_falling_edge_with_current_out_of_the_leg_loses_nothing():
    """Leg a 1 -> 0 with i_a > 0: the lower diode conducts at once, as the switch would."""
    td, h = 3e-6, 25e-6
    m, ideal = VsiRl(t_dead=td), VsiRl()
    for p in (m, ideal):
        p.step((1, 0, 0), h)   # ideal: no dead time for the setup edge either
    m.ia, m.ib, m.ic = ideal.ia, ideal.ib, ideal.ic
    m._dead = (0.0, 0.0, 0.0)
    for p in (m, ideal):
        p.step((0, 0, 0), h)
    assert [m.ia, m.ib, m.ic] == pytest.approx([ideal.ia, ideal.ib, ideal.ic], abs=1e-12)
    assert (m.van, m.vbn, m.vcn) == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)


def test_falling_edge_with_current_into_the_leg_reaching_zero_then_floating():
    """b = 1, c = 0 held; i_a < 0 (into leg a) and a: 1 -> 0. In the dead time the upper
    diode holds v_aN = Vdc, so v_an = Vdc/3 drives i_a up to zero at t_z (closed form);
    then leg a floats: i_a = 0 and b, c carry +-i in series (v_bn = Vdc/2 = -v_cn) until
    the dead time ends; then a is at 0 (v_an = -Vdc/3)."""
    td, h = 50e-6, 100e-6
    i0 = [-0.3, 1.3, -1.0]
    m = VsiRl(t_dead=td)
    m.step((1, 1, 0), 1e-9)            # the legs' commanded state before the edge (b's edge
    m._dead = (0.0, 0.0, 0.0)          # and a's are over)
    m.ia, m.ib, m.ic = i0
    lost0 = m.dead_an
    m.step((0, 1, 0), h)
    v1 = (VDC / 3, VDC / 3, -2 * VDC / 3)           # v_aN = Vdc (diode), v_bN = Vdc, v_cN = 0
    tz = TAU * math.log((v1[0] / R - i0[0]) / (v1[0] / R))   # i_a reaches 0
    assert 0 < tz < td
    i_z = [_free(i, v, tz) for i, v in zip(i0, v1)]
    assert abs(i_z[0]) < 1e-12
    v2 = (0.0, VDC / 2, -VDC / 2)                    # a floats
    i_td = [0.0] + [_free(i, v, td - tz) for i, v in zip(i_z[1:], v2[1:])]
    v3 = (-VDC / 3, 2 * VDC / 3, -VDC / 3)           # a at 0 after the dead time
    expected = [_free(i, v, h - td) for i, v in zip(i_td, v3)]
    assert [m.ia, m.ib, m.ic] == pytest.approx(expected, abs=1e-12)
    mean_a = (v1[0] * tz + v3[0] * (h - td)) / h
    assert m.van == pytest.approx(mean_a, rel=1e-10)
    assert m.ia + m.ib + m.ic == pytest.approx(0.0, abs=1e-12)
    assert m.dead_an - lost0 == pytest.approx((-VDC / 3 - mean_a) * h, rel=1e-10)   # ideal: a at 0 all along
    before = m.dead_an
    m.step((0, 1, 0), h)                  # no edge, no dead time: nothing more is lost
    assert m.dead_an == before


def test_a_dead_time_longer_than_the_step_carries_over():
    td, h = 60e-6, 25e-6
    m = VsiRl(t_dead=td)
    m.ia, m.ib, m.ic = 2.0, -1.0, -1.0
    m.step((1, 0, 0), h)
    m.step((1, 0, 0), h)               # still in the dead time: v_aN = 0 (lower diode)
    assert m.van == pytest.approx(0.0, abs=1e-9)
    m.step((1, 0, 0), h)               # the dead time ends 10 us into this step
    assert m.van == pytest.approx(2 * VDC / 3 * 15e-6 / h, rel=1e-10)


# -- three phases against solve_ivp ---------------------------------------------------
def _reference(gates_seq, h, td, i0):
    """The plant written as an ODE with modes: leg x is off from each commanded edge for
    ``td``; while off, clamped by the diode of its current's sign (terminal events on that
    current reaching zero), floating at zero current. Integrated by solve_ivp (DOP853,
    rtol 1e-12) between the known times (step starts, dead-time ends) and the events."""
    i = np.array(i0, float)
    cmd = (0, 0, 0)
    off_until = [-1.0, -1.0, -1.0]
    floating = [False, False, False]
    out = []
    for k, g in enumerate(gates_seq):
        t0, t1 = k * h, (k + 1) * h
        for x in range(3):
            if g[x] != cmd[x]:
                off_until[x], floating[x] = t0 + td, False
        cmd = g
        t = t0
        while t < t1 - 1e-18:
            ends = [u for u in off_until if t + 1e-15 < u < t1]
            t_next = min(ends) if ends else t1
            dead = [off_until[x] > t + 1e-15 for x in range(3)]
            for x in range(3):
                if not dead[x]:
                    floating[x] = False
                elif abs(i[x]) < 1e-13:
                    floating[x], i[x] = True, 0.0
            leg = [VDC * g[x] if not dead[x] else (0.0 if i[x] > 0 else VDC) for x in range(3)]
            on = [x for x in range(3) if not floating[x]]
            vn = sum(leg[x] for x in on) / len(on) if len(on) >= 2 else 0.0
            v = [leg[x] - vn if x in on and len(on) >= 2 else 0.0 for x in range(3)]
            clamped = [x for x in range(3) if dead[x] and not floating[x]]

            def rhs(_, y):
                return [(v[x] - R * y[x]) / L if not floating[x] and len(on) >= 2 else 0.0
                        for x in range(3)]

            events = []
            for x in clamped:
                def ev(_, y, x=x):
                    return y[x]
                ev.terminal, ev.direction = True, (1 if i[x] < 0 else -1)
                events.append(ev)
            sol = solve_ivp(rhs, (t, t_next), i, method="DOP853", rtol=1e-12, atol=1e-13,
                            events=events or None)
            i = sol.y[:, -1].copy()
            t_hit = [e[0] for e in (sol.t_events or []) if len(e)]
            if t_hit:   # a clamped current reached zero: that leg floats
                t = min(t_hit)
                x = clamped[[j for j, e in enumerate(sol.t_events) if len(e) and e[0] == t][0]]
                i[x], floating[x] = 0.0, True
            else:
                t = t_next
        out.append(i.copy())
    return np.array(out)


@pytest.mark.parametrize("td, h, seed", [(2e-6, 25e-6, 1), (4e-6, 25e-6, 2), (30e-6, 25e-6, 3),
                                         (1e-6, 100e-6, 4)])
def test_three_phases_against_solve_ivp_with_the_diode_logic_as_events(td, h, seed):
    rng = np.random.default_rng(seed)
    seq = [TWO_LEVEL_STATES[k] for k in rng.integers(0, 8, 300)]
    seq = [s for j, s in enumerate(seq) for _ in range(1 + (j % 3))]   # some held steps
    m = VsiRl(t_dead=td)
    got = []
    for g in seq:
        m.step(g, h)
        got.append((m.ia, m.ib, m.ic))
    ref = _reference(seq, h, td, (0.0, 0.0, 0.0))
    got = np.array(got)
    assert np.max(np.abs(ref)) > 5.0      # the currents really move
    assert np.max(np.abs(got - ref)) < 1e-9   # the issue asks 1e-6 A; measured 1.5e-13 to 5.4e-12 A
    assert np.max(np.abs(got.sum(axis=1))) < 1e-9   # no neutral wire: they sum to zero
