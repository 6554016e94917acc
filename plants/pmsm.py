"""Two-level three-phase VSI feeding a permanent-magnet synchronous motor, with its shaft.

The plant of paper 000 ([Liu] section II, Fig. 1a, Table I):
ideal two-level inverter with constant DC-link voltage, star-connected stator with
floating neutral, surface or interior rotor (``Ld != Lq`` allowed), one rigid inertia.
Physics only: knows nothing of controllers or FMI.

Model
-----
Converter ([Liu] eq. 4, :func:`plants.switching.phase_voltages`): load phase voltages to
the floating neutral ``v_xn = Vdc (S_x - (S_a+S_b+S_c)/3)``, mapped onto the stationary
frame with the amplitude-invariant Clarke transform (:func:`plants.frames.clarke_amplitude`)
and onto the rotor frame (d axis on the magnet flux, at electrical angle ``theta_e`` from
the alpha axis) with the Park rotation of :func:`plants.frames.park` (written out inline
in the step).

Machine, amplitude-invariant dq frame (a balanced set of peak ``I`` has ``|i_dq| = I``;
``psi_pm`` is the peak phase flux linkage of the magnet, our choice explained below)::

    v_d = Rs i_d + Ld di_d/dt - omega_e Lq i_q
    v_q = Rs i_q + Lq di_q/dt + omega_e (Ld i_d + psi_pm)
    Te  = 1.5 p (psi_pm i_q + (Ld - Lq) i_d i_q)
    J domega_m/dt = Te - TL - B omega_m
    dtheta_e/dt   = omega_e = p omega_m

The factor 1.5 is that of the amplitude-invariant power ``p = 1.5 (v_d i_d + v_q i_q)``:
15 A peak on the q axis gives ``1.5 * 3 * 0.42675 * 15 = 28.8 N m``, the 29 N m / 15 A of
Table I. ([Liu] eq. 1 is the power-invariant Park transform; read as a power-invariant
dq flux, 0.42675 Wb would give only 23.5 N m at 15 A peak. Our choice is therefore the
amplitude-invariant reading, with ``psi_pm`` the peak phase flux linkage.)
``TL`` is the load torque in motor convention (positive brakes a motor turning forward).

Integration
-----------
Gates are held over a communication step ``h``, so the abc (and alpha-beta) voltages are
constant within it; in the dq frame that voltage rotates with ``theta_e``, and the speed
couples back through the back-EMF and the torque (products ``omega_e i``, ``i_d i_q``), so
the model is nonlinear and has no closed form. All four states are integrated with
classical fourth-order Runge-Kutta on ``x = (i_d, i_q, omega_m, theta_e)`` with
``n = ceil(h / h_int)`` equal substeps, so the internal step is ``h/n <= h_int``. (The
quotient is taken 1e-12 smaller, so that decimal values that divide exactly, such as
``h = 1e-5``, ``h_int = 1e-6``, give 10 substeps and not 11 through their binary
rounding.) Since the input is constant within ``h`` and the right side is smooth, the only
discretisation error is RK4's: local ``O(h_int^5)``, global ``O(h_int^4)``, about
``t omega_e^5 h_int^4 / 120`` relative after a time ``t``. For the Table I machine at rated
speed (``omega_e = 377 rad/s``) and the default ``h_int`` (2.5 us: 5 substeps per 12.5 us
sample) that is 2.5e-12 after 1 s; tests/plants/test_pmsm.py checks the estimate against a
closed form and an ODE solver, and the order-4 convergence. ``python
bench/bench_pmsm_scheme.py`` measures the choice against DOP853 (rtol 1e-12) over 100 ms of
random gates at 12.5 us: 2.5 us and 1 us (the default before) both stay within 6e-12 A,
the reference's own level, and 2.5 us costs 0.42x the time per step; 6.25 us would cost
0.21x at 2.5e-10 A.

With ``speed_locked`` the speed is not integrated: ``omega_m`` keeps its value, ``TL``,
``B`` and ``J`` have no effect, and ``theta_e`` advances exactly, by ``p omega_m h`` per
step. The current equations are then linear (constant speed, rotating input); they are
still integrated by RK4 at ``h_int`` rather than by a matrix exponential, since the RK4
error is below round-off there.

``theta_e`` is kept wrapped to ``[0, 2 pi)`` after every step (the Python float modulo is
exact up to one rounding of the added ``2 pi``), so the trigonometric functions always see
a small argument. Within a step the angle is not accumulated substep by substep: the stage
angles are the step's initial angle plus the (small, finely rounded) angle advanced since,
so ``theta_e`` takes one rounding per communication step, not one per substep (that walk
otherwise dominates the current error: 3e-10 A instead of 1e-11 A after 12.5 ms at 1200
rpm and 290 A).

Performance: the step is plain float arithmetic (no numpy), with the per-gate-state
voltages and the parameter combinations precomputed by :meth:`Pmsm.validate` and the
substep count cached per ``h``. Free, a substep costs 4 (cos, sin) pairs; locked, the
angles of stages 2 and 3 coincide and stage 4's is the next substep's first, so 2 pairs.

Dead time
---------
With ``t_dead > 0`` (default 0: the paper's ideal switches, and the code path and results
of before) a leg whose commanded gate changes turns its conducting switch off at once and
the other on ``t_dead`` later (a new edge within that time restarts it; a dead time longer
than the step carries over). While both switches of a leg are off the free-wheeling diode
of the current's direction conducts: the lower one (``v_xN = 0``) for ``i_x > 0``, out of
the leg, the upper one (``v_xN = Vdc``) for ``i_x < 0``. A diode's current that reaches
zero cannot reverse: the leg floats, its current stays zero and its voltage is whatever
keeps it so. With no neutral wire the other two phases then carry ``+-i`` in series; the
floating leg's voltage is the neutral's plus its back-EMF (plus, for ``Ld != Lq``, the
flux the other currents induce in it), and it is solved at every RK stage from
``di_x/dt = 0``, which is linear in that voltage for any ``Ld``, ``Lq``. When it would leave
``[0, Vdc]`` (the back-EMF pushing the leg past a rail, by more than 1e-9 Vdc: with no
back-EMF and its neighbours on one rail it is on that rail to round-off, and stays
floating) that rail's diode conducts and the current leaves zero on its side. Two floating legs leave no current; three (a start at
rest with every leg switched) leave the back-EMF alone, and the diodes rectify it when the
line-to-line back-EMF exceeds ``Vdc``.

Between events the leg modes are fixed and RK4 integrates as above. The step is cut at
the sub-steps and at every dead-time end; an event inside a piece (a diode current
reaching zero, a floating voltage reaching a rail) is located with
``scipy.optimize.brentq`` on that piece's RK4 solution to 1e-15 s, the piece is cut there
and the mode changes (a floating current is then set to exactly zero, removing RK4's
residue). So the located event is as accurate as the RK4 solution it is found on, and the
ideal case's error estimate holds piecewise. tests/plants/test_pmsm_dead_time.py checks
against an independent integration, the machine in phase quantities with the diode logic
as ``solve_ivp`` events (``Ld = Lq``): within 1.7e-11 A over every kind of event; for
``Ld != Lq`` against the stationary frame with an angle-dependent inductance (a floating
phase solved there with its voltage): within 3.9e-11 A. The dead-time
path is plain Python too, and slower: it is taken from a step's first edge until its
dead times end, and the rest of the step goes the ideal way (``python
bench/bench_dead_time.py``: over random gates changing every fourth 12.5 us step, 2 us of
dead time cost 3.4x to 3.8x the ideal step's time on average). ``dead_an, dead_bn, dead_cn`` integrate what the dead time
took from the ideal-switch phase voltages of the commanded gates (V s), as in
:mod:`plants.vsi_rl`; the gates stay the commanded states, and the switch counters count
the commanded edges.

Outputs ``van, vbn, vcn`` are the phase voltages applied during the last step (exact means
over it; with dead time, the RK4 quadrature of the stage values). ``ia, ib, ic, omega_e, Te`` are computed from the state when read (inverse Park
and Clarke of :mod:`plants.frames`), so they always agree with it. Switch counters ``n_on``,
``n_com`` as in :mod:`plants.vsi_rl` (:class:`plants.switching.TwoLevelSwitchCounter`).

Initial conditions: currents zero, ``omega_m = omega_m0``, ``theta_e = theta_e0``. They are
set by :meth:`Pmsm.reset`, and also by :meth:`Pmsm.validate` as long as no step has been
taken since construction or reset (so an FMU can set them as parameters during
initialisation). To change the (locked) speed later, set ``omega_m`` directly.

Parameters
----------
============ ======== ========= ================================================================
name         unit     default   source
============ ======== ========= ================================================================
Vdc          V        700       [Liu] Table I (``V_d``)
Rs           ohm      0.1379    [Liu] Table I
Ld           H        19.43e-3  [Liu] Table I (``L_s^d = L_s^q``)
Lq           H        19.43e-3  [Liu] Table I
psi_pm       Wb       0.42675   [Liu] Table I; peak phase flux linkage (our reading, above)
p            1        3         [Liu] Table I (pole pairs; an integer >= 1)
J            kg m^2   0.01      [Liu] Table I
B            N m s    0.0       our choice: viscous friction (N m s/rad), not in the paper
speed_locked bool     False     our choice: True holds omega_m (constant-speed tests)
omega_m0     rad/s    0.0       our choice: initial (or locked) mechanical speed
theta_e0     rad      0.0       our choice: initial electrical angle of the d axis
h_int        s        2.5e-6    our choice: largest internal RK4 step (see Integration)
t_dead       s        0         our choice: per-leg dead time (0 to 1 ms); the paper has none
============ ======== ========= ================================================================
"""
from __future__ import annotations

import math

from plants.frames import clarke_amplitude, inverse_clarke_amplitude, inverse_park
from plants.params import ParameterError, check_range, check_whole
from plants.switching import CountedSwitches, TWO_LEVEL_STATES, TwoLevelSwitchCounter, phase_voltages, shortened

_TWO_PI = 2.0 * math.pi
_R3 = 0.5 * math.sqrt(3.0)

# Dead time: leg modes, and the per-step guard (each event ends a dead time, blocks a diode
# or lets one conduct, a few per leg and dead time; the sub-steps come on top).
_ON, _LO, _HI, _FL = 0, 1, 2, 3   # as commanded; lower diode; upper diode; floating
_NO_DEAD = (0.0, 0.0, 0.0)
_ALL_ON = (_ON, _ON, _ON)
_MAX_EVENTS = 24
_XTOL = 1e-15   # s: event times are located to this on the sub-step's RK4 solution
_VTOL = 1e-9    # of Vdc: a floating leg this close to a rail is on it, not past it (round-off)
_ITOL = 1e-12   # A: a diode current this far on the wrong side is round-off, not a reversal


def _wrap(theta):
    """``theta`` mod 2 pi in [0, 2 pi)."""
    t = theta % _TWO_PI
    return 0.0 if t >= _TWO_PI else t  # a tiny negative theta rounds to 2 pi


class Pmsm(CountedSwitches):
    """Two-level VSI + PMSM (star, floating neutral) + rigid shaft, integrated with RK4.

    Parameters
    ----------
    Vdc : float
        DC-link voltage, V (> 0).
    Rs : float
        Stator resistance per phase, ohm (>= 0).
    Ld, Lq : float
        d- and q-axis inductances, H (> 0).
    psi_pm : float
        Magnet flux linkage, peak per phase, Wb (>= 0).
    p : int
        Pole pairs (integer >= 1; a float with an integer value is accepted).
    J : float
        Inertia, kg m^2 (> 0).
    B : float
        Viscous friction, N m s/rad (>= 0).
    speed_locked : bool
        Hold ``omega_m`` constant (``TL``, ``B``, ``J`` then have no effect).
    omega_m0 : float
        Initial mechanical speed, rad/s (the held speed when locked).
    theta_e0 : float
        Initial electrical angle of the d axis from phase a, rad.
    h_int : float
        Largest internal RK4 step, s (> 0).
    t_dead : float
        Dead time per leg, s (0 to 1e-3; 0: ideal switches).

    Attributes
    ----------
    Vdc, Rs, Ld, Lq, psi_pm, p, J, B, speed_locked, omega_m0, theta_e0, h_int, t_dead
        Plain attributes; whoever changes them between steps calls :meth:`validate`, which
        also recomputes the derived constants the step uses.
    id, iq : float
        dq stator currents, A (state; amplitude-invariant, peak phase amperes).
    omega_m : float
        Mechanical speed, rad/s (state).
    theta_e : float
        Electrical angle of the d axis from the alpha (phase a) axis, rad, in [0, 2 pi)
        (state).
    ia, ib, ic : float
        Phase currents, A (read-only, from the state; they sum to zero).
    omega_e : float
        Electrical speed ``p omega_m``, rad/s (read-only).
    Te : float
        Electromagnetic torque, N m (read-only, from the state).
    van, vbn, vcn : float
        Phase voltages to the neutral during the last step, V (zero before the first step).
    dead_an, dead_bn, dead_cn : float
        What the dead time took from them since the start, V s (zero without dead time).
    gates : tuple of 3 int
        Last applied gate state (read-only).
    n_on, n_com : list of 6 int
        Turn-ons and commutations of S1..S6 (read-only; new lists after :meth:`reset`).

    Raises
    ------
    plants.params.ParameterError
        From :meth:`validate`, for a parameter out of range.
    """

    def __init__(self, Vdc=700.0, Rs=0.1379, Ld=19.43e-3, Lq=19.43e-3, psi_pm=0.42675, p=3,
                 J=0.01, B=0.0, speed_locked=False, omega_m0=0.0, theta_e0=0.0, h_int=2.5e-6,
                 t_dead=0.0):
        self.Vdc = Vdc
        self.Rs = Rs
        self.Ld = Ld
        self.Lq = Lq
        self.psi_pm = psi_pm
        self.p = p
        self.J = J
        self.B = B
        self.speed_locked = speed_locked
        self.omega_m0 = omega_m0
        self.theta_e0 = theta_e0
        self.h_int = h_int
        self.t_dead = t_dead
        self._sw = TwoLevelSwitchCounter()
        self._fresh = False
        self.validate()
        self.reset()

    # -- parameters ----------------------------------------------------------------------
    def validate(self):
        """Check the parameters, store them as floats (``p`` as int), precompute constants.

        Accepted: ``Vdc > 0``, ``Rs >= 0``, ``Ld > 0``, ``Lq > 0``, ``psi_pm >= 0``, ``p`` an
        integer >= 1, ``J > 0``, ``B >= 0``, ``h_int > 0``, ``0 <= t_dead <= 1e-3``,
        ``speed_locked`` a bool (or 0/1),
        ``omega_m0`` and ``theta_e0`` finite. Before the first step since construction or
        :meth:`reset`, also sets ``omega_m = omega_m0`` and ``theta_e = theta_e0``.

        Raises
        ------
        plants.params.ParameterError
            Naming the parameter and the accepted range.
        """
        self.Vdc = check_range("Vdc", self.Vdc, 0.0, lo_open=True, unit="V")
        self.Rs = check_range("Rs", self.Rs, 0.0, unit="ohm")
        self.Ld = check_range("Ld", self.Ld, 0.0, lo_open=True, unit="H")
        self.Lq = check_range("Lq", self.Lq, 0.0, lo_open=True, unit="H")
        self.psi_pm = check_range("psi_pm", self.psi_pm, 0.0, unit="Wb")
        self.p = check_whole("p", self.p)
        self.J = check_range("J", self.J, 0.0, lo_open=True, unit="kg m^2")
        self.B = check_range("B", self.B, 0.0, unit="N m s/rad")
        self.h_int = check_range("h_int", self.h_int, 0.0, lo_open=True, unit="s")
        self.t_dead = check_range("t_dead", self.t_dead, 0.0, 1e-3, unit="s")
        self._dead = shortened(getattr(self, "_dead", _NO_DEAD), getattr(self, "_t_dead_set", 0.0),
                               self.t_dead)
        self._mode = tuple(_ON if d == 0.0 else md      # a leg whose dead time is over is on
                           for d, md in zip(self._dead, getattr(self, "_mode", _ALL_ON)))
        self._t_dead_set = self.t_dead
        if self.speed_locked not in (True, False):  # also accepts 0/1 and numpy bools
            raise ParameterError("speed_locked", self.speed_locked, "{False, True}")
        self.speed_locked = bool(self.speed_locked)
        self.omega_m0 = check_range("omega_m0", self.omega_m0, -math.inf, math.inf,
                                    lo_open=True, hi_open=True, unit="rad/s")
        self.theta_e0 = check_range("theta_e0", self.theta_e0, -math.inf, math.inf,
                                    lo_open=True, hi_open=True, unit="rad")
        self._precompute()
        if self._fresh:
            self.omega_m = self.omega_m0
            self.theta_e = _wrap(self.theta_e0)

    def _precompute(self):
        Vdc, Rs, Ld, Lq, psi, J = self.Vdc, self.Rs, self.Ld, self.Lq, self.psi_pm, self.J
        p = float(self.p)
        # di_d/dt = vd/Ld - rd i_d + cd w i_q ;  di_q/dt = vq/Lq - rq i_q - w (cq i_d + eq)
        self._rd = Rs / Ld
        self._rq = Rs / Lq
        self._cd = p * Lq / Ld
        self._cq = p * Ld / Lq
        self._eq = p * psi / Lq
        # dw/dt = i_q (kt1 + kt2 i_d) - bj w - TL/J
        self._kt1 = 1.5 * p * psi / J
        self._kt2 = 1.5 * p * (Ld - Lq) / J
        self._bj = self.B / J
        self._iJ = 1.0 / J
        self._pf = p
        # Per gate state: phase voltages, and alpha-beta voltage over Ld and over Lq.
        table = {}
        for s in TWO_LEVEL_STATES:
            van, vbn, vcn = phase_voltages(*s, Vdc)
            va, vb = clarke_amplitude(van, vbn, vcn)
            table[s] = (van, vbn, vcn, va / Ld, vb / Ld, va / Lq, vb / Lq)
        self._vtab = table
        self._h_key = math.nan  # NaN never compares equal: substeps recomputed at next step

    def _set_step(self, h):
        if not 0.0 < h < math.inf:
            raise ValueError(f"step h = {h!r} s must be > 0 and finite")
        # The relative 1e-12 absorbs the representation error of decimal values: 1e-5 / 1e-6
        # is 10.000000000000002 in floats (and above 10 even for the exact binary values).
        n = max(1, math.ceil(h / self.h_int * (1.0 - 1e-12)))
        self._n = n
        self._hs = h / n
        self._h_key = h

    # -- state ---------------------------------------------------------------------------
    def reset(self):
        """Zero currents, ``omega_m = omega_m0``, ``theta_e = theta_e0``, gates (0, 0, 0),
        zero voltages and counters; no leg in dead time."""
        self.id = self.iq = 0.0
        self.omega_m = self.omega_m0
        self.theta_e = _wrap(self.theta_e0)
        self.van = self.vbn = self.vcn = 0.0
        self.dead_an = self.dead_bn = self.dead_cn = 0.0
        self._dead = _NO_DEAD      # dead time left per leg, s
        self._mode = _ALL_ON       # per leg: _ON, _LO, _HI (a diode conducts) or _FL (floats)
        self._sw.reset()
        self._fresh = True

    @property
    def omega_e(self):
        return self.p * self.omega_m

    @property
    def Te(self):
        return 1.5 * self.p * (self.psi_pm + (self.Ld - self.Lq) * self.id) * self.iq

    def phase_currents(self):
        """``(ia, ib, ic)`` in A from ``id, iq, theta_e`` (inverse Park, inverse Clarke)."""
        return inverse_clarke_amplitude(*inverse_park(self.id, self.iq, self.theta_e))

    @property
    def ia(self):
        return self.phase_currents()[0]

    @property
    def ib(self):
        return self.phase_currents()[1]

    @property
    def ic(self):
        return self.phase_currents()[2]

    # -- stepping ------------------------------------------------------------------------
    def step(self, gates, TL, h):
        """Hold ``gates`` for ``h`` seconds against load torque ``TL`` and advance the state.

        Parameters
        ----------
        gates : sequence of 3 int
            (Sa, Sb, Sc), each 0 or 1 (ints, bools, numpy integers, or floats equal to 0/1
            are accepted and stored as int).
        TL : float
            Load torque, N m, motor convention (``J dw/dt = Te - TL - B w``); ignored when
            ``speed_locked``.
        h : float
            Step, s (> 0), split into ``ceil(h / h_int)`` equal RK4 substeps (with dead
            time, also at its ends and events).

        Raises
        ------
        ValueError
            For a gate value other than 0/1 (naming the leg) or ``h <= 0``; the state and
            the counters are then unchanged.
        """
        if h != self._h_key:
            self._set_step(h)
        tlj = TL * self._iJ  # before the gates: a bad TL leaves the counters untouched
        sw = self._sw
        prev = sw.gates   # the command before this step (edges start dead times)
        if type(gates) is not tuple or gates != prev:
            gates = sw.apply(gates)
        if self.t_dead > 0.0 and (gates != prev or self._dead != _NO_DEAD):
            try:   # the state is written at its end: a failure leaves it, and the counters, as they were
                self._step_dead(gates, prev, tlj, h)
            except BaseException:
                sw.undo(prev)
                raise
            return
        self._ideal(gates, tlj, h, self._n, self._hs)

    def _ideal(self, gates, tlj, h, n, hs):
        """``h`` seconds with every leg as commanded: ``n`` RK4 substeps of ``hs``."""
        van, vbn, vcn, uad, ubd, uaq, ubq = self._vtab[gates]
        h2 = 0.5 * hs
        rd = self._rd
        rq = self._rq
        cd = self._cd
        cq = self._cq
        eq = self._eq
        pf = self._pf
        i_d = self.id
        i_q = self.iq
        w = self.omega_m
        th = self.theta_e
        cos = math.cos
        sin = math.sin
        if self.speed_locked:
            cdw = cd * w
            cqw = cq * w
            eqw = eq * w
            dth = pf * w * hs
            dth2 = 0.5 * dth
            h6 = hs / 6.0
            c1 = cos(th)
            s1 = sin(th)
            th0 = th
            for k in range(1, n + 1):
                # Angles from the step's start, not accumulated: no round-off walk in theta.
                t4 = th0 + k * dth
                cm = cos(t4 - dth2)
                sm = sin(t4 - dth2)
                c4 = cos(t4)
                s4 = sin(t4)
                ud = uad * cm + ubd * sm  # stages 2 and 3 share the midpoint angle
                uq = ubq * cm - uaq * sm
                a1 = uad * c1 + ubd * s1 - rd * i_d + cdw * i_q
                b1 = ubq * c1 - uaq * s1 - rq * i_q - cqw * i_d - eqw
                d = i_d + h2 * a1
                q = i_q + h2 * b1
                a2 = ud - rd * d + cdw * q
                b2 = uq - rq * q - cqw * d - eqw
                d = i_d + h2 * a2
                q = i_q + h2 * b2
                a3 = ud - rd * d + cdw * q
                b3 = uq - rq * q - cqw * d - eqw
                d = i_d + hs * a3
                q = i_q + hs * b3
                a4 = uad * c4 + ubd * s4 - rd * d + cdw * q
                b4 = ubq * c4 - uaq * s4 - rq * q - cqw * d - eqw
                i_d += h6 * (a1 + 2.0 * (a2 + a3) + a4)
                i_q += h6 * (b1 + 2.0 * (b2 + b3) + b4)
                c1 = c4
                s1 = s4
            th = th0 + pf * w * h  # exactly p w h, to one rounding
        else:
            kt1 = self._kt1
            kt2 = self._kt2
            bj = self._bj
            h2p = h2 * pf
            hsp = hs * pf
            h6 = hs / 6.0
            h6p = h6 * pf
            th0 = th
            dth = 0.0  # angle advanced since the step's start: small, so it rounds finely
            for _ in range(n):
                th = th0 + dth
                c = cos(th)
                s = sin(th)
                a1 = uad * c + ubd * s - rd * i_d + cd * w * i_q
                b1 = ubq * c - uaq * s - rq * i_q - w * (cq * i_d + eq)
                m1 = i_q * (kt1 + kt2 * i_d) - bj * w - tlj
                d = i_d + h2 * a1
                q = i_q + h2 * b1
                w2 = w + h2 * m1
                t = th + h2p * w
                c = cos(t)
                s = sin(t)
                a2 = uad * c + ubd * s - rd * d + cd * w2 * q
                b2 = ubq * c - uaq * s - rq * q - w2 * (cq * d + eq)
                m2 = q * (kt1 + kt2 * d) - bj * w2 - tlj
                d = i_d + h2 * a2
                q = i_q + h2 * b2
                w3 = w + h2 * m2
                t = th + h2p * w2
                c = cos(t)
                s = sin(t)
                a3 = uad * c + ubd * s - rd * d + cd * w3 * q
                b3 = ubq * c - uaq * s - rq * q - w3 * (cq * d + eq)
                m3 = q * (kt1 + kt2 * d) - bj * w3 - tlj
                d = i_d + hs * a3
                q = i_q + hs * b3
                w4 = w + hs * m3
                t = th + hsp * w3
                c = cos(t)
                s = sin(t)
                a4 = uad * c + ubd * s - rd * d + cd * w4 * q
                b4 = ubq * c - uaq * s - rq * q - w4 * (cq * d + eq)
                m4 = q * (kt1 + kt2 * d) - bj * w4 - tlj
                i_d += h6 * (a1 + 2.0 * (a2 + a3) + a4)
                i_q += h6 * (b1 + 2.0 * (b2 + b3) + b4)
                dth += h6p * (w + 2.0 * (w2 + w3) + w4)
                w += h6 * (m1 + 2.0 * (m2 + m3) + m4)
            self.omega_m = w
            th = th0 + dth
        self.id = i_d
        self.iq = i_q
        t = th % _TWO_PI
        self.theta_e = 0.0 if t >= _TWO_PI else t
        self.van = van
        self.vbn = vbn
        self.vcn = vcn
        self._fresh = False

    # -- dead time -------------------------------------------------------------------------
    def _rates(self, i_d, i_q, w, th, mode, u, tlj):
        """Right side at one RK stage with the legs in ``mode``; ``u`` holds the known leg
        voltages to N (``None`` for a floating leg, solved here so that its current stays
        zero). Returns ``(di_d/dt, di_q/dt, domega_m/dt, u)`` with every leg voltage."""
        c = math.cos(th)
        s = math.sin(th)
        cs = (c, -0.5 * c + _R3 * s, -0.5 * c - _R3 * s)    # cos(theta_e - phi_x)
        sn = (s, -0.5 * s - _R3 * c, -0.5 * s + _R3 * c)    # sin(theta_e - phi_x)
        Ld, Lq = self.Ld, self.Lq
        fl = [x for x in range(3) if mode[x] == _FL]
        if fl:
            u = [0.0 if v is None else v for v in u]
            vd = (2.0 / 3.0) * (cs[0] * u[0] + cs[1] * u[1] + cs[2] * u[2])
            vq = (-2.0 / 3.0) * (sn[0] * u[0] + sn[1] * u[1] + sn[2] * u[2])
            a = vd / Ld - self._rd * i_d + self._cd * w * i_q
            b = vq / Lq - self._rq * i_q - w * (self._cq * i_d + self._eq)
            we = self._pf * w
            # di_x/dt = g_x + sum over floating y of M_xy u_y (linear in the leg voltages)
            g = [cs[x] * a - sn[x] * b - we * (sn[x] * i_d + cs[x] * i_q) for x in range(3)]

            def m(x, y):
                return (2.0 / 3.0) * (cs[x] * cs[y] / Ld + sn[x] * sn[y] / Lq)
            if len(fl) == 1:
                x, = fl
                u[x] = -g[x] / m(x, x)
            else:   # two or three float: no current; with three, leg a's level is free
                x, y = fl[-2:]
                mxx, mxy, myy = m(x, x), m(x, y), m(y, y)
                det = mxx * myy - mxy * mxy   # > 0: the two phases are 2 pi / 3 apart
                u[x] = (-g[x] * myy + g[y] * mxy) / det
                u[y] = (-g[y] * mxx + g[x] * mxy) / det
                if len(fl) == 3:   # centred in the DC link: the diodes see the extremes
                    u_shift = 0.5 * (self.Vdc - max(u) - min(u))
                    u = [v + u_shift for v in u]
        vd = (2.0 / 3.0) * (cs[0] * u[0] + cs[1] * u[1] + cs[2] * u[2])
        vq = (-2.0 / 3.0) * (sn[0] * u[0] + sn[1] * u[1] + sn[2] * u[2])
        a = vd / Ld - self._rd * i_d + self._cd * w * i_q
        b = vq / Lq - self._rq * i_q - w * (self._cq * i_d + self._eq)
        dw = 0.0 if self.speed_locked else i_q * (self._kt1 + self._kt2 * i_d) - self._bj * w - tlj
        return a, b, dw, u

    def _piece(self, x0, th0, dt, mode, u, tlj):
        """One RK4 step of ``dt`` from ``x0 = (i_d, i_q, omega_m, angle since th0)`` with the
        legs in ``mode``. Returns the new state and the integral of the phase voltages
        ``u_x - mean(u)`` over ``dt`` (RK4's weights on the stage values)."""
        i_d, i_q, w, dth = x0
        pf = self._pf
        h2 = 0.5 * dt
        a1, b1, m1, u1 = self._rates(i_d, i_q, w, th0 + dth, mode, u, tlj)
        w2 = w + h2 * m1
        a2, b2, m2, u2 = self._rates(i_d + h2 * a1, i_q + h2 * b1, w2, th0 + dth + h2 * pf * w,
                                     mode, u, tlj)
        w3 = w + h2 * m2
        a3, b3, m3, u3 = self._rates(i_d + h2 * a2, i_q + h2 * b2, w3, th0 + dth + h2 * pf * w2,
                                     mode, u, tlj)
        w4 = w + dt * m3
        a4, b4, m4, u4 = self._rates(i_d + dt * a3, i_q + dt * b3, w4, th0 + dth + dt * pf * w3,
                                     mode, u, tlj)
        h6 = dt / 6.0
        x1 = (i_d + h6 * (a1 + 2.0 * (a2 + a3) + a4), i_q + h6 * (b1 + 2.0 * (b2 + b3) + b4),
              w + h6 * (m1 + 2.0 * (m2 + m3) + m4), dth + h6 * pf * (w + 2.0 * (w2 + w3) + w4))
        area = []
        for k in range(3):
            uk = (u1[k] + 2.0 * (u2[k] + u3[k]) + u4[k]) - (
                sum(u1) + 2.0 * (sum(u2) + sum(u3)) + sum(u4)) / 3.0
            area.append(h6 * uk)
        return x1, area

    def _phase_current(self, x, state, th):
        """``i_x`` of leg ``x`` from ``state = (i_d, i_q, ...)`` at angle ``th``."""
        t = th - (0.0, _TWO_PI / 3.0, -_TWO_PI / 3.0)[x]
        return math.cos(t) * state[0] - math.sin(t) * state[1]

    def _known(self, gates, mode):
        Vdc = self.Vdc
        return [Vdc * gates[x] if mode[x] == _ON else 0.0 if mode[x] == _LO
                else Vdc if mode[x] == _HI else None for x in range(3)]

    def _settle(self, state, th, gates, mode, tlj):
        """Modes at a point where something changed: a floating leg whose voltage would
        leave ``[0, Vdc]`` conducts through the diode of that rail instead (the extreme
        one first; the others are solved again)."""
        for _ in range(3):
            fl = [x for x in range(3) if mode[x] == _FL]
            if not fl:
                return
            u = self._rates(state[0], state[1], state[2], th, mode,
                            self._known(gates, mode), tlj)[3]
            over = max(fl, key=lambda x: max(-u[x], u[x] - self.Vdc))
            tol = _VTOL * self.Vdc
            if -tol <= u[over] <= self.Vdc + tol:
                return
            mode[over] = _LO if u[over] < 0.0 else _HI

    def _violation(self, x, state, th, gates, mode, tlj):
        """How far leg ``x`` is past what its mode allows (> 0: an event happened): a
        diode's current of the wrong sign, a floating leg's voltage outside the DC link (by
        more than round-off: a floating leg whose conducting neighbours sit on one rail,
        with no back-EMF, is on that rail within a few ulp, and must stay floating)."""
        if mode[x] == _LO:
            return -self._phase_current(x, state, th) - _ITOL
        if mode[x] == _HI:
            return self._phase_current(x, state, th) - _ITOL
        u = self._rates(state[0], state[1], state[2], th, mode, self._known(gates, mode), tlj)[3]
        return max(-u[x], u[x] - self.Vdc) - _VTOL * self.Vdc

    def _step_dead(self, gates, cmd, tlj, h):
        """One step of ``h`` with dead time (``cmd``: the gates commanded before ``gates``).

        A leg whose command changed is off for ``t_dead`` (carried into later steps when
        longer), then follows its command. While off, the diode of the current's direction
        conducts (``i_x > 0``: the lower one, ``v_xN = 0``; ``i_x < 0``: the upper one,
        ``v_xN = Vdc``). A current that reaches zero leaves the leg floating: its voltage is
        whatever keeps its current zero (solved at every RK stage, linear in the leg voltage
        for any ``Ld``, ``Lq``; with no neutral wire the other two phases carry ``+-i``), until
        that voltage would leave ``[0, Vdc]`` (the back-EMF pushing against a rail): then
        that rail's diode conducts. Two floating legs leave no current.

        The step is cut at the sub-steps of :meth:`_set_step` and at every dead-time end;
        within a piece the modes are fixed and RK4 integrates as in the ideal case. An
        event inside a piece (a diode current reaching zero, a floating voltage reaching a
        rail) is located with ``scipy.optimize.brentq`` on the piece's RK4 solution, to
        ``_XTOL``, the piece is cut there and the modes change."""
        from scipy.optimize import brentq   # only with dead time: the ideal path stays light

        dead, mode = list(self._dead), list(self._mode)
        th0 = self.theta_e
        state = (self.id, self.iq, self.omega_m, 0.0)
        for x in range(3):
            if gates[x] != cmd[x]:   # a commanded edge: the leg is off for t_dead from now
                dead[x] = self.t_dead
                i = self._phase_current(x, state, th0)
                mode[x] = _LO if i > 0.0 else _HI if i < 0.0 else _FL
        self._settle(state, th0, gates, mode, tlj)
        n, hs = self._n, self._hs
        area = [0.0, 0.0, 0.0]
        t, k, events = 0.0, 1, 0
        while t < h:
            if dead == [0.0, 0.0, 0.0]:   # every leg as commanded again: the ideal path
                self._rest_ideal(gates, tlj, h, t, state, th0, area)
                return
            t_grid = h if k >= n else k * hs
            dt = t_grid - t
            snap = 1e-15 * h   # a dead time ending within this of the grid ends on it
            for x in range(3):
                if 0.0 < dead[x] < dt - snap:
                    dt = dead[x]
            u = self._known(gates, mode)
            new, inc = self._piece(state, th0, dt, mode, u, tlj)
            late = [x for x in range(3) if mode[x] != _ON
                    and self._violation(x, new, th0 + new[3], gates, mode, tlj) > 0.0]
            hit = None
            if late:
                events += 1
                if events > _MAX_EVENTS:
                    raise RuntimeError(f"dead time: more than {_MAX_EVENTS} events in one "
                                       f"step of {h!r} s")
                for x in late:
                    def f(tau, x=x):
                        end = self._piece(state, th0, tau, mode, u, tlj)[0]
                        return self._violation(x, end, th0 + end[3], gates, mode, tlj)
                    lo = 0.0
                    if not f(lo) < 0.0:   # on the edge at the start (a mode just entered)
                        lo = next((dt * 2.0 ** -j for j in range(40, 0, -1)
                                   if f(dt * 2.0 ** -j) < 0.0), None)
                    # None: it leaves at once (e.g. floating from a zero current while
                    # the back-EMF already pulls the leg below its rail)
                    tau = 0.0 if lo is None else brentq(f, lo, dt, xtol=_XTOL)
                    if hit is None or tau < hit[0]:
                        hit = (tau, x)
            if hit is not None:
                dt = hit[0]
                new, inc = self._piece(state, th0, dt, mode, u, tlj)
            state = new
            th = th0 + state[3]
            if hit is None and dt == t_grid - t:
                t, k = t_grid, k + 1
            else:
                t += dt
            if hit is not None:   # the event first, in the modes it was found in
                x = hit[1]
                if mode[x] in (_LO, _HI):   # the diode blocks: the leg floats from here
                    mode[x] = _FL
                else:                        # the floating leg reached a rail: its diode
                    u_x = self._rates(state[0], state[1], state[2], th, mode,
                                      self._known(gates, mode), tlj)[3][x]
                    mode[x] = _LO if u_x < 0.5 * self.Vdc else _HI
            state = self._project(state, th, mode)   # floating currents to exactly 0
            ended = False
            for x in range(3):   # then the dead times that end here: those legs as commanded
                area[x] += inc[x]
                if dead[x] > 0.0:
                    dead[x] = dead[x] - dt if dead[x] - dt > 1e-15 * h else 0.0
                    if dead[x] == 0.0:
                        mode[x], ended = _ON, True
            if hit is not None or ended:   # a leg's voltage jumped: the floating ones move
                self._settle(state, th, gates, mode, tlj)
        self._write_state(state, th0)
        self._write_outputs(gates, area, h, h)
        self._dead, self._mode = tuple(dead), tuple(mode)
        self._fresh = False

    def _rest_ideal(self, gates, tlj, h, t, state, th0, area):
        """The step's last ``h - t`` with every leg as commanded (the dead times over), on
        the ideal path (sub-steps of at most ``h_int`` over that rest); the outputs over the
        whole step from ``area``, the integral of the phase voltages until ``t``."""
        self._write_state(state, th0)
        rest = h - t
        n = max(1, math.ceil(rest / self.h_int * (1.0 - 1e-12)))
        self._ideal(gates, tlj, rest, n, rest / n)
        self._write_outputs(gates, area, t, h)
        self._dead, self._mode = _NO_DEAD, _ALL_ON

    def _write_state(self, state, th0):
        """``state = (i_d, i_q, omega_m, angle since th0)`` into the plant (angle wrapped)."""
        i_d, i_q, w, dth = state
        self.id, self.iq = i_d, i_q
        if not self.speed_locked:
            self.omega_m = w
        th = (th0 + dth) % _TWO_PI
        self.theta_e = 0.0 if th >= _TWO_PI else th

    def _write_outputs(self, gates, area, t, h):
        """The mean phase voltages over the step of ``h``: ``area`` (their integral) until
        ``t``, the commanded gates' voltages after it; and what the dead time took."""
        ideal = self._vtab[gates][:3]
        rest = h - t
        self.van, self.vbn, self.vcn = ((a + v * rest) / h for a, v in zip(area, ideal))
        self.dead_an += ideal[0] * t - area[0]
        self.dead_bn += ideal[1] * t - area[1]
        self.dead_cn += ideal[2] * t - area[2]

    def _project(self, state, th, mode):
        """Floating currents back to exactly zero (RK4 keeps them there to its own order)."""
        fl = [x for x in range(3) if mode[x] == _FL]
        if not fl:
            return state
        if len(fl) > 1:
            return (0.0, 0.0) + tuple(state[2:])
        t = th - (0.0, _TWO_PI / 3.0, -_TWO_PI / 3.0)[fl[0]]
        c, s = math.cos(t), math.sin(t)
        i = c * state[0] - s * state[1]   # (c, -s) is a unit vector: one step removes i_x
        return (state[0] - i * c, state[1] + i * s) + tuple(state[2:])

    def outputs(self):
        """State, derived quantities, voltages of the last step and counters.

        Returns
        -------
        dict
            Keys ``ia, ib, ic, id, iq`` (A), ``theta_e`` (rad, in [0, 2 pi)), ``omega_m``,
            ``omega_e`` (rad/s), ``Te`` (N m), ``van, vbn, vcn`` (V), ``dead_an, dead_bn,
            dead_cn`` (V s), ``n_on, n_com``
            (lists of 6 int, copies).
        """
        ia, ib, ic = self.phase_currents()
        return {"ia": ia, "ib": ib, "ic": ic, "id": self.id, "iq": self.iq,
                "theta_e": self.theta_e, "omega_m": self.omega_m, "omega_e": self.omega_e,
                "Te": self.Te, "van": self.van, "vbn": self.vbn, "vcn": self.vcn,
                "dead_an": self.dead_an, "dead_bn": self.dead_bn, "dead_cn": self.dead_cn,
                "n_on": list(self.n_on), "n_com": list(self.n_com)}
