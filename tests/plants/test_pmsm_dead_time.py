"""Dead time in the VSI + PMSM drive plant (:meth:`plants.pmsm.Pmsm._step_dead`).

Against an independent integration: the machine written in phase quantities (for
``Ld = Lq``: each phase ``L di/dt = v_xn - Rs i - e_x``, a floating phase taking the other two
in series), the diode logic as ``solve_ivp`` events, the floating leg's voltage from the
back-EMF. The plant integrates in the rotor frame with RK4 and solves a floating leg's
voltage at every stage, so the two share no code. With ``t_dead = 0`` nothing changes.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plants.pmsm import Pmsm
from plants.switching import TWO_LEVEL_STATES, phase_voltages

VDC, RS, LS, PSI, P, J = 700.0, 0.1379, 19.43e-3, 0.42675, 3, 0.01
PHI = (0.0, 2 * math.pi / 3, -2 * math.pi / 3)
ON, LO, HI, FL = "on", "lo", "hi", "fl"


def _emf(y):
    """Back-EMF of each phase, ``d psi_pm,x / dt`` with ``psi_pm,x = psi cos(theta - phi_x)``."""
    return [-P * y[3] * PSI * math.sin(y[4] - f) for f in PHI]


def _legs(mode, g, y):
    """Every leg voltage to N: the known ones, and a floating leg's from the back-EMF."""
    u = [VDC * g[x] if m == ON else 0.0 if m == LO else VDC if m == HI else None
         for x, m in enumerate(mode)]
    e = _emf(y)
    fl = [x for x in range(3) if mode[x] == FL]
    if len(fl) == 1:          # the others in series: v_nN = (u_y + u_z)/2 + e_x/2
        x = fl[0]
        y_, z = [k for k in range(3) if k != x]
        u[x] = 0.5 * (u[y_] + u[z]) + 1.5 * e[x]
    elif len(fl) == 2:        # no current: every phase voltage is its back-EMF
        z = [k for k in range(3) if k not in fl][0]
        for x in fl:
            u[x] = u[z] - e[z] + e[x]
    elif len(fl) == 3:
        c = 0.5 * (VDC - max(e) - min(e))
        u = [c + ex for ex in e]
    return u


def _rhs(mode, g, locked, tl):
    def f(_, y):
        u = _legs(mode, g, y)
        e = _emf(y)
        fl = [x for x in range(3) if mode[x] == FL]
        di = [0.0, 0.0, 0.0]
        if not fl:
            vn = sum(u) / 3
            di = [(u[x] - vn - RS * y[x] - e[x]) / LS for x in range(3)]
        elif len(fl) == 1:
            y_, z = [k for k in range(3) if k != fl[0]]
            di[y_] = (0.5 * (u[y_] - u[z] - e[y_] + e[z]) - RS * y[y_]) / LS
            di[z] = -di[y_]
        te = -P * PSI * sum(y[x] * math.sin(y[4] - PHI[x]) for x in range(3))
        dw = 0.0 if locked else (te - tl) / J
        return di + [dw, P * y[3]]
    return f


class _Salient:
    """The machine with ``Ld != Lq`` in the stationary frame: flux ``L(theta) i + psi (cos,
    sin)``, ``L(theta) = R(theta)^T diag(Ld, Lq) R(theta)``, so ``L di/dt = v - Rs i -
    omega_e L'(theta) i - omega_e psi (-sin, cos)``. A floating phase x keeps ``i`` on the
    line normal to its axis ``e_x``: ``di/dt = j n_x``, and ``(j, u_x)`` solve the two
    voltage equations together (two floating: no current, the two leg voltages solved).
    The plant instead solves ``di_x/dt = 0`` in the rotor frame: they share no code."""

    def __init__(self, Ld, Lq):
        self.Ld, self.Lq = Ld, Lq
        self.E = [np.array([math.cos(f), math.sin(f)]) for f in PHI]

    def _solve(self, mode, g, y):
        Ld, Lq = self.Ld, self.Lq
        i = np.array([y[0], (y[1] - y[2]) / math.sqrt(3.0)])
        we, th = P * y[3], y[4]
        c, s, dl = math.cos(th), math.sin(th), Ld - Lq
        L = np.array([[Ld * c * c + Lq * s * s, dl * s * c], [dl * s * c, Ld * s * s + Lq * c * c]])
        dL = dl * np.array([[-math.sin(2 * th), math.cos(2 * th)], [math.cos(2 * th), math.sin(2 * th)]])
        u = [VDC * g[x] if m == ON else 0.0 if m == LO else VDC if m == HI else None
             for x, m in enumerate(mode)]
        fl = [x for x in range(3) if mode[x] == FL]
        r = -RS * i - we * dL @ i - we * PSI * np.array([-s, c])
        r = r + sum(2 / 3 * u[x] * self.E[x] for x in range(3) if x not in fl)
        di = np.zeros(2)
        if not fl:
            di = np.linalg.solve(L, r)
        elif len(fl) == 1:
            x = fl[0]
            n = np.array([-self.E[x][1], self.E[x][0]])
            j, u[x] = np.linalg.solve(np.column_stack([L @ n, -2 / 3 * self.E[x]]), r)
            di = j * n
        elif len(fl) == 2:
            u[fl[0]], u[fl[1]] = np.linalg.solve(2 / 3 * np.column_stack([self.E[fl[0]], self.E[fl[1]]]), -r)
        else:
            e = _emf(y)
            u = [0.5 * (VDC - max(e) - min(e)) + ex for ex in e]
        return di, [float(v) for v in u]

    def legs(self, mode, g, y):
        return self._solve(mode, g, y)[1]

    def rhs(self, mode, g, locked, tl):
        def f(_, y):
            di = self._solve(mode, g, y)[0]
            r3 = math.sqrt(3.0) / 2
            ia, ib = y[0], (y[1] - y[2]) / math.sqrt(3.0)
            c, s = math.cos(y[4]), math.sin(y[4])
            i_d, i_q = c * ia + s * ib, -s * ia + c * ib
            te = 1.5 * P * (PSI * i_q + (self.Ld - self.Lq) * i_d * i_q)
            dw = 0.0 if locked else (te - tl) / J
            return [di[0], -0.5 * di[0] + r3 * di[1], -0.5 * di[0] - r3 * di[1], dw, P * y[3]]
        return f


def _settle(mode, g, y, seen=None, legs=_legs):
    for _ in range(3):
        fl = [x for x in range(3) if mode[x] == FL]
        if not fl:
            return
        u = legs(mode, g, y)
        x = max(fl, key=lambda k: max(-u[k], u[k] - VDC))
        if 0.0 <= u[x] <= VDC:
            return
        mode[x] = LO if u[x] < 0 else HI
        if seen is not None:
            seen[f"fl>{mode[x]}"] = seen.get(f"fl>{mode[x]}", 0) + 1


def _reference(seq, h, td, w0, locked, tl=0.0, seen=None, legs=_legs, rhs=_rhs):
    """Step ends ``(ia, ib, ic, omega_m)`` by DOP853 (rtol 1e-12) between the known times
    (step starts, dead-time ends) and the diode events; ``seen`` counts the mode changes
    (``"lo>fl"``: a lower diode's current reached zero, ``"fl>hi"``: a floating leg's
    voltage reached the upper rail, ``"2fl"``: two legs floating). ``legs`` and ``rhs``:
    the machine (default: ``Ld = Lq`` in phase quantities; :class:`_Salient` for
    ``Ld != Lq``)."""
    seen = {} if seen is None else seen
    y = np.array([0.0, 0.0, 0.0, w0, 0.0])
    cmd, off_until, mode = (0, 0, 0), [-1.0] * 3, [ON] * 3
    out = []
    for k, g in enumerate(seq):
        t0, t1 = k * h, (k + 1) * h
        for x in range(3):
            if g[x] != cmd[x]:
                off_until[x] = t0 + td
                mode[x] = LO if y[x] > 0 else HI if y[x] < 0 else FL
        cmd = g
        _settle(mode, g, y, seen, legs)
        t = t0
        while t < t1 - 1e-18:
            ends = [v for v in off_until if t + 1e-15 < v < t1]
            t_next = min(ends) if ends else t1
            events, owners = [], []
            for x in range(3):
                if mode[x] in (LO, HI):     # the diode's current reaching zero
                    def ev(_, yy, x=x):
                        return yy[x]
                    ev.terminal, ev.direction = True, (-1 if mode[x] == LO else 1)
                    events.append(ev)
                    owners.append((x, FL))
                elif mode[x] == FL:          # the floating leg's voltage reaching a rail
                    for rail, new, d in ((0.0, LO, -1), (VDC, HI, 1)):
                        def ev(_, yy, x=x, rail=rail, mode=tuple(mode)):
                            return legs(mode, g, yy)[x] - rail
                        ev.terminal, ev.direction = True, d
                        events.append(ev)
                        owners.append((x, new))
            sol = solve_ivp(rhs(tuple(mode), g, locked, tl), (t, t_next), y, method="DOP853",
                            rtol=1e-12, atol=1e-12, events=events or None)
            y = sol.y[:, -1].copy()
            hits = [(e[0], j) for j, e in enumerate(sol.t_events or []) if len(e)]
            if hits:
                t, j = min(hits)
                x, new = owners[j]
                seen[f"{mode[x]}>{new}"] = seen.get(f"{mode[x]}>{new}", 0) + 1
                mode[x] = new
                if mode.count(FL) >= 2:
                    seen["2fl"] = seen.get("2fl", 0) + 1
                if mode.count(FL) >= 2:
                    y[:3] = 0.0
                elif new == FL:
                    y[x] = 0.0
                _settle(mode, g, y, seen, legs)
            else:
                t = t_next
                for x in range(3):
                    if mode[x] != ON and off_until[x] <= t + 1e-15:
                        mode[x] = ON
                _settle(mode, g, y, seen, legs)   # the floating legs' voltages jump with it
        out.append((y[0], y[1], y[2], y[3]))
    return np.array(out)


def _run(seq, h, td, w0, locked, tl=0.0, **kw):
    m = Pmsm(t_dead=td, speed_locked=locked, omega_m0=w0, **kw)
    got = []
    for g in seq:
        m.step(g, tl, h)
        got.append((m.ia, m.ib, m.ic, m.omega_m))
    return m, np.array(got)


def _random(seed, n=120):
    rng = np.random.default_rng(seed)
    seq = [TWO_LEVEL_STATES[k] for k in rng.integers(0, 8, n)]
    return [s for j, s in enumerate(seq) for _ in range(1 + (j % 4))]   # some held steps


def _tracked(td, h, w0, locked, amp, angle, n=400):
    """Gates of a one-step predictive controller (Euler, ideal switches) holding a small
    current of peak ``amp`` at ``angle`` from the d axis on the plant with dead time: the
    currents cross zero often, so the diodes block and the legs float."""
    m = Pmsm(t_dead=td, speed_locked=locked, omega_m0=w0)
    seq = []
    for _ in range(n):
        th = m.theta_e
        ref = [amp * math.cos(th + angle - f) for f in PHI]
        i = m.phase_currents()
        e = _emf((0, 0, 0, m.omega_m, th))

        def cost(g):
            return sum((r - (ix + h / LS * (v - RS * ix - ex))) ** 2
                       for r, ix, v, ex in zip(ref, i, phase_voltages(*g, VDC), e))
        g = min(TWO_LEVEL_STATES, key=cost)
        m.step(g, 0.0, h)
        seq.append(g)
    return seq


def test_zero_dead_time_changes_nothing():
    seq = _random(7)
    for locked in (True, False):
        a, ra = _run(seq, 12.5e-6, 0.0, 100.0, locked)
        b = Pmsm(speed_locked=locked, omega_m0=100.0)
        rb = []
        for g in seq:
            b.step(g, 0.0, 12.5e-6)
            rb.append([b.ia, b.ib, b.ic, b.omega_m])
        assert ra.tolist() == rb and a.n_com == b.n_com and a.dead_an == 0.0


_CASES = {   # name: (gate sequence, h, t_dead, omega_m0, speed locked, mode changes it must show)
    "random, 12.5 us, 1200 rpm": (lambda: _random(145), 12.5e-6, 2e-6, 125.0, True, ()),
    "random, dead time > step": (lambda: _random(600), 25e-6, 30e-6, 300.0, True, ("hi>fl",)),
    "random, 100 us, free speed": (lambda: _random(70), 100e-6, 1e-6, 60.0, False, ()),
    "d-axis current, floating legs reach the upper rail":
        (lambda: _tracked(8e-6, 25e-6, 250.0, True, 0.5, 0.0), 25e-6, 8e-6, 250.0, True,
         ("lo>fl", "hi>fl", "fl>hi")),
    "2 A, longer dead time":
        (lambda: _tracked(10e-6, 25e-6, 200.0, True, 2.0, 0.5), 25e-6, 10e-6, 200.0, True,
         ("lo>fl", "hi>fl")),
    "free speed, both rails":
        (lambda: _tracked(8e-6, 25e-6, 320.0, False, 0.5, 0.5), 25e-6, 8e-6, 320.0, False,
         ("fl>lo", "fl>hi")),
    "all legs off: two float, no current":
        (lambda: [(1, 0, 0)] * 3 + [(0, 1, 1)] * 12, 25e-6, 50e-6, 50.0, True, ("2fl",)),
    "all legs off at 3800 rpm: the diodes rectify the back-EMF":
        (lambda: [(1, 1, 1)] * 40, 25e-6, 1e-3, 400.0, True, ("fl>lo", "fl>hi")),
}


@pytest.mark.parametrize("case", list(_CASES))
def test_against_solve_ivp_in_phase_quantities_with_the_diode_logic_as_events(case):
    """Measured: 3.6e-15 to 1.7e-11 A and at most 5.2e-12 rad/s (the issue asks 1e-6 A)."""
    make, h, td, w0, locked, must = _CASES[case]
    seq = make()
    m, got = _run(seq, h, td, w0, locked)
    seen = {}
    ref = _reference(seq, h, td, w0, locked, seen=seen)
    assert set(must) <= set(seen), seen                          # the case does what it says
    assert np.max(np.abs(ref[:, :3])) > 0.4                       # the currents really move
    err_i = np.max(np.abs(got[:, :3] - ref[:, :3]))
    err_w = np.max(np.abs(got[:, 3] - ref[:, 3]))
    assert err_i < 1e-9 and err_w < 1e-9, (err_i, err_w)
    assert np.max(np.abs(got[:, :3].sum(axis=1))) < 1e-9


def test_a_leg_floating_on_the_edge_of_its_rail_conducts_at_once():
    """From rest at theta_e = 0, leg a turned on: it floats at u_a = 1.5 e_a = 0, exactly
    on the lower rail, and the back-EMF pulls it below at once, so the lower diode
    conducts from the start. The result is the limit of a start just past the edge
    (where u_a < 0 already); a leg left floating would carry no current."""
    runs = []
    for th0 in (0.0, 1e-12):
        m = Pmsm(t_dead=10e-6, speed_locked=True, omega_m0=200.0, theta_e0=th0)
        for _ in range(3):
            m.step((1, 0, 0), 0.0, 25e-6)
        runs.append(m.phase_currents())
    assert runs[1][0] > 0.05
    assert runs[0] == pytest.approx(runs[1], abs=1e-9)


@pytest.mark.parametrize("floating, gates", [((True, False, False), (1, 0, 1)),
                                             ((False, True, False), (0, 0, 1)),
                                             ((True, False, True), (0, 1, 0))])
def test_a_floating_leg_holds_its_current_at_zero_on_a_salient_machine(floating, gates):
    """``Ld != Lq`` is outside the reference above: here the leg voltage solved at each
    RK stage must keep the floating phases' currents at zero on the RK4 solution itself,
    before the projection that removes RK4's own residue (a wrong solve leaves the
    current drifting at about its error times the sub-step)."""
    m = Pmsm(Ld=10e-3, Lq=25e-3, t_dead=5e-6, speed_locked=False, omega_m0=250.0)
    th = 0.7
    x = floating.index(True)
    # currents with i_x = 0 (one floating) or none at all (two)
    t = th - PHI[x]
    state = ((5.0 * math.sin(t), 5.0 * math.cos(t)) if sum(floating) == 1 else (0.0, 0.0)) \
        + (250.0, 0.0)
    assert abs(m._phase_current(x, state, th)) < 1e-12
    mode = [3 if f else 0 for f in floating]
    u = m._known(gates, mode)
    new, _ = m._piece(state, th, 2.5e-6, mode, u, 0.0)
    moved = max(abs(m._phase_current(k, new, th + new[3])) for k in range(3))
    assert moved > 0.01 or sum(floating) == 2                 # the others do move
    for k in range(3):
        if floating[k]:
            assert abs(m._phase_current(k, new, th + new[3])) < 1e-9


_SALIENT = ["random, dead time > step", "d-axis current, floating legs reach the upper rail",
            "free speed, both rails", "all legs off: two float, no current",
            "all legs off at 3800 rpm: the diodes rectify the back-EMF"]


@pytest.mark.parametrize("case", _SALIENT)
def test_a_salient_machine_against_solve_ivp_in_the_stationary_frame(case):
    """``Ld = 10 mH``, ``Lq = 25 mH``: the plant's rotor-frame solve against the stationary
    frame with an angle-dependent inductance, over the gate sequences above. Measured:
    4.1e-13 to 3.9e-11 A, at most 7.4e-12 rad/s."""
    make, h, td, w0, locked, must = _CASES[case]
    seq = make()
    machine = _Salient(10e-3, 25e-3)
    m, got = _run(seq, h, td, w0, locked, Ld=10e-3, Lq=25e-3)
    seen = {}
    ref = _reference(seq, h, td, w0, locked, seen=seen, legs=machine.legs, rhs=machine.rhs)
    assert set(k for k in seen if k.startswith("fl>") or k.endswith(">fl")), seen   # diodes block, legs float
    assert np.max(np.abs(ref[:, :3])) > 0.4
    err_i = np.max(np.abs(got[:, :3] - ref[:, :3]))
    err_w = np.max(np.abs(got[:, 3] - ref[:, 3]))
    assert err_i < 1e-9 and err_w < 1e-9, (err_i, err_w, seen)


def test_the_two_references_agree_for_a_round_rotor():
    """The stationary-frame reference at ``Ld = Lq`` against the phase-quantity one: it is
    itself checked (measured 8.7e-15 to 4.5e-13)."""
    for case in ("free speed, both rails", "all legs off: two float, no current"):
        make, h, td, w0, locked, _ = _CASES[case]
        seq = make()
        round_rotor = _Salient(LS, LS)
        a = _reference(seq, h, td, w0, locked)
        b = _reference(seq, h, td, w0, locked, legs=round_rotor.legs, rhs=round_rotor.rhs)
        assert np.max(np.abs(a - b)) < 1e-10


@pytest.mark.parametrize("seed, td, w0", [(1, 20e-6, 0.0), (2, 20e-6, -100.0), (3, 3e-6, 0.0), (4, 50e-6, 300.0)])
def test_without_a_magnet_the_drive_plant_is_the_rl_plant(seed, td, w0):
    """``psi_pm = 0``, ``Ld = Lq``: no back-EMF, so the drive plant (RK4, floating legs
    solved per stage) must follow the exact RL plant (closed form) under dead time; the
    speed, locked or not, then does not matter. Random gates every 10 us step, some held.
    This caught a floating leg whose conducting neighbours sit on one rail: its solved
    voltage is that rail to round-off, and it went back and forth between floating and
    that rail's diode until the event guard raised."""
    from plants.vsi_rl import VsiRl

    seq = _random(seed, 150)
    m = Pmsm(Vdc=520.0, Rs=10.0, Ld=10e-3, Lq=10e-3, psi_pm=0.0, speed_locked=True, omega_m0=w0,
             theta_e0=1.0 + seed, t_dead=td, h_int=1.25e-6)
    r = VsiRl(Vdc=520.0, R=10.0, L=10e-3, t_dead=td)
    err = peak = 0.0
    for g in seq:
        m.step(g, 0.0, 10e-6)
        r.step(g, 10e-6)
        err = max(err, max(abs(a - b) for a, b in zip(m.phase_currents(), (r.ia, r.ib, r.ic))))
        peak = max(peak, abs(r.ia), abs(r.ib), abs(r.ic))
    assert peak > 1.0 and err < 1e-9, (peak, err)


def test_from_rest_at_standstill_every_edge_steps():
    """A machine at rest (no back-EMF) and zero currents: legs switched in every pattern at
    every rotor angle (39 of 100 angles raised before the fix above)."""
    for k in range(100):
        for first, second in (((1, 1, 1), (0, 0, 1)), ((1, 1, 1), (1, 0, 1)), ((0, 0, 0), (1, 1, 1))):
            m = Pmsm(t_dead=1e-6, theta_e0=2 * math.pi * k / 100)
            m.step(first, 0.0, 1e-5)
            m.step(second, 0.0, 1e-5)
            assert all(math.isfinite(i) for i in m.phase_currents())
            assert m._dead == (0.0, 0.0, 0.0) and m._mode == (0, 0, 0)   # over: every leg as commanded


def test_a_failed_step_leaves_the_state_and_the_counters(monkeypatch):
    """A step with dead time that raises (here inside the dead-time path; for the RL plant
    the event guard at 0 events) leaves state, gates and counters as they were."""
    from plants.vsi_rl import VsiRl
    import plants.vsi_rl as vsi

    def fail(*args):
        raise RuntimeError("dead time: more than 24 events in one step")

    m = Pmsm(t_dead=2e-6, omega_m0=200.0)
    m.step((1, 0, 0), 0.0, 12.5e-6)
    m.step((1, 0, 0), 0.0, 12.5e-6)
    before = (m.id, m.iq, m.omega_m, m.theta_e, m.gates, list(m.n_on), list(m.n_com), m._dead, m._mode)
    monkeypatch.setattr(Pmsm, "_settle", fail)
    with pytest.raises(RuntimeError):
        m.step((1, 1, 0), 0.0, 12.5e-6)
    assert (m.id, m.iq, m.omega_m, m.theta_e, m.gates, list(m.n_on), list(m.n_com), m._dead, m._mode) == before
    r = VsiRl(t_dead=2e-6)
    r.step((1, 0, 0), 25e-6)
    r.step((1, 0, 0), 25e-6)
    before = (r.ia, r.ib, r.ic, r.gates, list(r.n_on), list(r.n_com), r._dead)
    monkeypatch.setattr(vsi, "_MAX_EVENTS", 0)
    with pytest.raises(RuntimeError):
        r.step((1, 1, 0), 25e-6)
    assert (r.ia, r.ib, r.ic, r.gates, list(r.n_on), list(r.n_com), r._dead) == before


def test_a_dead_time_shortened_mid_way_applies_at_once():
    """The time a leg has been off counts: 10 us into a 50 us dead time, a new 15 us leaves
    5 us; a new 1 us ends it at once (that leg is on again)."""
    from plants.vsi_rl import VsiRl

    for plant, step in ((Pmsm(t_dead=50e-6, omega_m0=100.0), lambda p, g: p.step(g, 0.0, 10e-6)),
                        (VsiRl(t_dead=50e-6), lambda p, g: p.step(g, 10e-6))):
        step(plant, (1, 1, 0))
        assert max(plant._dead) == pytest.approx(40e-6)
        plant.t_dead = 15e-6
        plant.validate()
        assert max(plant._dead) == pytest.approx(5e-6)
        plant.t_dead = 1e-6
        plant.validate()
        assert plant._dead == (0.0, 0.0, 0.0)
        assert getattr(plant, "_mode", (0, 0, 0)) == (0, 0, 0)
        assert getattr(plant, "_float", (False,) * 3) == (False,) * 3
        step(plant, (1, 1, 0))
        assert plant._dead == (0.0, 0.0, 0.0)
