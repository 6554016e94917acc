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

Outputs ``van, vbn, vcn`` are the phase voltages applied during the last step (exact means
over it). ``ia, ib, ic, omega_e, Te`` are computed from the state when read (inverse Park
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
============ ======== ========= ================================================================
"""
from __future__ import annotations

import math

from plants.frames import clarke_amplitude, inverse_clarke_amplitude, inverse_park
from plants.params import ParameterError, check_range, check_whole
from plants.switching import CountedSwitches, TWO_LEVEL_STATES, TwoLevelSwitchCounter, phase_voltages

_TWO_PI = 2.0 * math.pi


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

    Attributes
    ----------
    Vdc, Rs, Ld, Lq, psi_pm, p, J, B, speed_locked, omega_m0, theta_e0, h_int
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
                 J=0.01, B=0.0, speed_locked=False, omega_m0=0.0, theta_e0=0.0, h_int=2.5e-6):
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
        self._sw = TwoLevelSwitchCounter()
        self._fresh = False
        self.validate()
        self.reset()

    # -- parameters ----------------------------------------------------------------------
    def validate(self):
        """Check the parameters, store them as floats (``p`` as int), precompute constants.

        Accepted: ``Vdc > 0``, ``Rs >= 0``, ``Ld > 0``, ``Lq > 0``, ``psi_pm >= 0``, ``p`` an
        integer >= 1, ``J > 0``, ``B >= 0``, ``h_int > 0``, ``speed_locked`` a bool (or 0/1),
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
        zero voltages and counters."""
        self.id = self.iq = 0.0
        self.omega_m = self.omega_m0
        self.theta_e = _wrap(self.theta_e0)
        self.van = self.vbn = self.vcn = 0.0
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
            Step, s (> 0), split into ``ceil(h / h_int)`` equal RK4 substeps.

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
        if type(gates) is not tuple or gates != sw.gates:
            gates = sw.apply(gates)
        van, vbn, vcn, uad, ubd, uaq, ubq = self._vtab[gates]
        n = self._n
        hs = self._hs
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

    def outputs(self):
        """State, derived quantities, voltages of the last step and counters.

        Returns
        -------
        dict
            Keys ``ia, ib, ic, id, iq`` (A), ``theta_e`` (rad, in [0, 2 pi)), ``omega_m``,
            ``omega_e`` (rad/s), ``Te`` (N m), ``van, vbn, vcn`` (V), ``n_on, n_com``
            (lists of 6 int, copies).
        """
        ia, ib, ic = self.phase_currents()
        return {"ia": ia, "ib": ib, "ic": ic, "id": self.id, "iq": self.iq,
                "theta_e": self.theta_e, "omega_m": self.omega_m, "omega_e": self.omega_e,
                "Te": self.Te, "van": self.van, "vbn": self.vbn, "vcn": self.vcn,
                "n_on": list(self.n_on), "n_com": list(self.n_com)}
