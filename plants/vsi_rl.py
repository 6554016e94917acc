"""Two-level three-phase VSI feeding a star-connected RL load with floating neutral.

The plant of paper 002 ([Rojas] section II, Fig. 1). Physics only: knows nothing of
controllers or FMI.

Model
-----
Leg voltages to the negative DC rail N are ``v_xN = Vdc S_x`` (eq. 1-3, ideal switches;
dead time below). Per phase (eq. 4-6)::

    v_xN = L di_x/dt + R i_x + v_nN,        x in {a, b, c}

With no neutral wire ``i_a + i_b + i_c = 0``, so ``v_nN = (v_aN + v_bN + v_cN)/3`` and each
phase sees its load phase voltage ``v_xn = Vdc (S_x - (S_a+S_b+S_c)/3)``
(:func:`plants.switching.phase_voltages`)::

    L di_x/dt = v_xn - R i_x

which is eq. 8, ``v = R i + L di/dt``, phase by phase.

Integration
-----------
Exact. The gates are held over a step ``h``, so ``v_xn`` is constant and each phase is a
first-order linear ODE with the closed-form solution::

    i_x(t+h) = v_xn/R + (i_x(t) - v_xn/R) exp(-R h/L)          (R > 0)
    i_x(t+h) = i_x(t) + v_xn h/L                                 (R = 0)

computed as ``i_x e + v_xn g`` with ``e = exp(-R h/L)``, ``g = -expm1(-R h/L)/R`` (or
``h/L``), which covers both cases and keeps full precision for small ``R h/L``. The model
is exact (to round-off) for piecewise-constant gates, whatever ``h``: one big step equals
many small ones. Since ``v_an + v_bn + v_cn = 0``, the sum of the currents decays as
``exp(-R h/L)`` from its initial value, so ``i_a + i_b + i_c = 0`` is preserved (to
round-off) from the zero initial state. ``(e, g)`` are cached per ``(R, L, h)``: a run of
equal steps costs one multiply-add per phase.

Outputs ``van, vbn, vcn`` are the load phase voltages applied during the last step. The
gates are constant within a step, so these are also the exact mean phase voltages over
the step.

Dead time
---------
With ``t_dead > 0`` (default 0: the paper's ideal switches, and the code path and results
of before) a leg whose commanded gate changes turns its conducting switch off at once and
the other on ``t_dead`` later; a new edge within that time restarts it. While both
switches of a leg are off, the phase current flows through a free-wheeling diode: the
lower one (``v_xN = 0``) for ``i_x > 0`` (out of the leg), the upper one (``v_xN = Vdc``)
for ``i_x < 0``. A current that is zero at the edge, or reaches zero in the dead time,
cannot reverse through the diodes: the leg floats, ``i_x`` stays zero until the switch
turns on. With no neutral wire a floating leg removes its phase from the circuit: the
other two carry ``+i`` and ``-i`` in series, the neutral at the mean of their leg voltages,
so ``L di/dt = (v_yN - v_zN)/2 - R i``, the same time constant; the floating phase's
``v_xn`` (across its R and L) is zero. Two floating legs leave no current at all.

The gates given to :meth:`VsiRl.step` stay the commanded states (a controller sees no
difference). Every event is located inside the step in closed form: a dead time ends
``t_dead`` after the step's start (or later, carried over), and a diode-clamped current
``i(t) = v/R + (i0 - v/R) exp(-R t/L)`` reaches zero at ``t = (L/R) log1p(-R i0/v)`` (for
``v`` against ``i0``). Between events every leg voltage is constant, so the exact
exponential of the ideal case applies piecewise and the step stays exact to round-off;
``van, vbn, vcn`` are the exact means, and ``dead_an, dead_bn, dead_cn`` integrate what the
dead time took from the ideal-switch voltages of the commanded gates (the textbook
estimate of its mean magnitude is ``t_dead f_sw Vdc`` in a leg, its fundamental about
``4/pi`` of that, against the current). The switch counters count the commanded edges (a
device turn-on cancelled by an edge back within ``t_dead`` is still counted; our
controllers change a leg at most once per sample, far longer than ``t_dead``).

Switch counters (:class:`plants.switching.TwoLevelSwitchCounter`): ``n_on[k]`` counts
turn-ons and ``n_com[k]`` all state changes (on and off) of switch S(k+1), k = 0..5
(S1..S3 upper, S4..S6 lower switches of legs a, b, c). A leg going 0 -> 1 turns its upper
switch on and its lower switch off; 1 -> 0 the converse. The initial gates (0, 0, 0) mean
S4, S5, S6 conduct at t = 0; that is not counted as a turn-on.

Parameters
----------
====== ==== ======= ====================================================================
name   unit default source
====== ==== ======= ====================================================================
Vdc    V    520     our choice: [Rojas] gives only "Vrms = 220 V, C = 1.9 mF"
                    (section IV.A). A six-pulse diode rectifier on a 220/380 V
                    grid gives between 1.35 x 380 = 513 V (mean, no capacitor) and
                    380 sqrt(2) = 537 V (no load); 520 V is also the value of the
                    paper's reference [15]
R      ohm  10      [Rojas] section IV.A
L      H    10e-3   [Rojas] section IV.A
t_dead s    0       our choice: per-leg dead time (0 to 1 ms); the paper has none
====== ==== ======= ====================================================================
"""
from __future__ import annotations

import math

from plants.params import check_range
from plants.switching import CountedSwitches, TwoLevelSwitchCounter, shortened


_NO_DEAD = (0.0, 0.0, 0.0)
_MAX_EVENTS = 16   # sub-intervals of one step with dead time (7 at most, with margin)


def _zero_time(i0, v, R, L):
    """When ``L di/dt = v - R i`` from ``i0 != 0`` reaches zero: it does if and only if ``v``
    pulls against ``i0`` (the exponential heads for ``v/R``, on the other side of zero);
    None if it never does."""
    if v == 0.0 or (v > 0.0) == (i0 > 0.0):
        return None
    if R > 0.0:   # i0 e + (v/R)(1 - e) = 0  <=>  e = v / (v - R i0)
        return L / R * math.log1p(-R * i0 / v)
    return -i0 * L / v


class VsiRl(CountedSwitches):
    """Two-level VSI + star RL load (floating neutral), integrated exactly.

    Parameters
    ----------
    Vdc : float
        DC-link voltage, V (> 0).
    R : float
        Load resistance per phase, ohm (>= 0).
    L : float
        Load inductance per phase, H (> 0).
    t_dead : float
        Dead time per leg, s (0 to 1e-3; 0: ideal switches).

    Attributes
    ----------
    Vdc, R, L, t_dead : float
        Plain attributes; whoever changes them between steps calls :meth:`validate`.
    ia, ib, ic : float
        Phase currents, A (state; zero at start).
    gates : tuple of 3 int
        Last applied gate state (Sa, Sb, Sc); (0, 0, 0) at start (read-only, from the
        switch counter).
    van, vbn, vcn : float
        Load phase voltages applied during the last step, V (zero before the first step).
    dead_an, dead_bn, dead_cn : float
        What the dead time took from them since the start, V s: the integral of the
        ideal-switch phase voltage of the commanded gates minus the applied one (zero
        without dead time; differences over any interval give its mean there, as the
        switch counters give a switching frequency at any record step).
    n_on, n_com : list of 6 int
        Turn-ons and commutations of S1..S6 (read-only attributes; the lists of the switch
        counter, new lists after :meth:`reset`).

    Raises
    ------
    plants.params.ParameterError
        From :meth:`validate`, for a parameter out of range.
    """

    def __init__(self, Vdc=520.0, R=10.0, L=10e-3, t_dead=0.0):
        self.Vdc = Vdc
        self.R = R
        self.L = L
        self.t_dead = t_dead
        self._sw = TwoLevelSwitchCounter()
        self.validate()
        self.reset()

    def validate(self):
        """Check the parameters (``Vdc > 0``, ``R >= 0``, ``L > 0``, ``0 <= t_dead <= 1e-3``)
        and store them as floats.

        Raises
        ------
        plants.params.ParameterError
            Naming the parameter and the accepted range.
        """
        self.Vdc = check_range("Vdc", self.Vdc, 0.0, lo_open=True, unit="V")
        self.R = check_range("R", self.R, 0.0, unit="ohm")
        self.L = check_range("L", self.L, 0.0, lo_open=True, unit="H")
        self.t_dead = check_range("t_dead", self.t_dead, 0.0, 1e-3, unit="s")
        self._dead = shortened(getattr(self, "_dead", _NO_DEAD), getattr(self, "_t_dead_set", 0.0),
                               self.t_dead)
        self._float = tuple(False if d == 0.0 else f    # a leg whose dead time is over is on
                            for d, f in zip(self._dead, getattr(self, "_float", (False, False, False))))
        self._t_dead_set = self.t_dead
        self._invalidate()

    def reset(self):
        """Zero currents, gates (0, 0, 0), voltages and counters; no leg in dead time."""
        self.ia = self.ib = self.ic = 0.0
        self._sw.reset()
        self._dead = _NO_DEAD            # dead time left per leg, s
        self._float = (False, False, False)
        self.dead_an = self.dead_bn = self.dead_cn = 0.0
        self.van = self.vbn = self.vcn = 0.0
        self._invalidate()
        self._e = self._g = 0.0

    def step(self, gates, h):
        """Hold ``gates`` for ``h`` seconds and advance the currents exactly.

        Parameters
        ----------
        gates : sequence of 3 int
            (Sa, Sb, Sc), each 0 or 1 (ints, bools, numpy integers, or floats equal to 0/1
            are accepted and stored as int).
        h : float
            Step, s (> 0).

        Raises
        ------
        ValueError
            For a gate value other than 0/1 (naming the leg) or ``h <= 0``.
        """
        R = self.R
        L = self.L
        if h != self._h_key or R != self._R_key or L != self._L_key:
            self._update_coefficients(h)
        # Tuples equal to the applied state skip the checks (already validated). Checked
        # after h, so a rejected call leaves currents and counters untouched.
        sw = self._sw
        prev = sw.gates   # the command before this step (edges start dead times)
        if type(gates) is not tuple or gates != prev:
            gates = sw.apply(gates)
        Sa, Sb, Sc = gates
        Vdc = self.Vdc
        vnN = Vdc * (Sa + Sb + Sc) / 3.0
        van = Vdc * Sa - vnN
        vbn = Vdc * Sb - vnN
        vcn = Vdc * Sc - vnN
        e = self._e
        g = self._g
        if self.t_dead > 0.0 and (gates != prev or self._dead != _NO_DEAD):
            try:   # the state is written at its end: a failure leaves it, and the counters, as they were
                self._step_dead(gates, prev, h, (van, vbn, vcn))
            except BaseException:
                sw.undo(prev)
                raise
            return
        self.ia = self.ia * e + van * g
        self.ib = self.ib * e + vbn * g
        self.ic = self.ic * e + vcn * g
        self.van = van
        self.vbn = vbn
        self.vcn = vcn

    # -- dead time -------------------------------------------------------------------------
    def _step_dead(self, gates, cmd, h, ideal):
        """One step of ``h`` with dead time (``cmd``: the gates commanded before ``gates``):
        a leg whose command changed at the step's start is off for ``t_dead`` (carried over
        into later steps if longer), then follows its command. While off, the diode that conducts is set by the sign of the phase current
        (``i > 0``, out of the leg: the lower diode, ``v_xN = 0``; ``i < 0``: the upper one,
        ``v_xN = Vdc``); a current that is zero, or reaches zero, leaves the leg floating
        (its current stays zero) until its dead time ends. With one leg floating the other
        two carry ``+-i`` in series and the load neutral sits at the mean of their leg
        voltages; with two floating, no current flows.

        Between the events (a dead time ending, a clamped current reaching zero, both
        located in closed form) every leg voltage is constant and each current follows its
        exact exponential, so the step is exact to round-off. ``van, vbn, vcn`` are the
        exact mean phase voltages over the step (a floating phase's is 0: no current, no
        voltage across its R and L)."""
        dead, flo = list(self._dead), list(self._float)
        for x in range(3):
            if gates[x] != cmd[x]:   # a commanded edge: the leg is off for t_dead from now
                dead[x], flo[x] = self.t_dead, False
        Vdc, R, L = self.Vdc, self.R, self.L
        i = [self.ia, self.ib, self.ic]
        area = [0.0, 0.0, 0.0]
        t = 0.0
        for _ in range(_MAX_EVENTS):   # 3 dead times ending, 3 zeros, the step's end
            if not t < h:
                break
            v_leg = [0.0, 0.0, 0.0]
            clamped = []
            for x in range(3):
                if dead[x] <= 0.0:   # on, as commanded (a floating leg conducts again)
                    flo[x] = False
                    v_leg[x] = Vdc * gates[x]
                elif not flo[x]:
                    if i[x] == 0.0:
                        flo[x] = True
                    else:   # the free-wheeling diode of the current's direction
                        v_leg[x] = 0.0 if i[x] > 0.0 else Vdc
                        clamped.append(x)
            on = [x for x in range(3) if not flo[x]]
            if len(on) < 2:   # nothing closes a circuit: no current flows
                i = [0.0, 0.0, 0.0]
                v = [0.0, 0.0, 0.0]
            else:
                vnN = sum(v_leg[x] for x in on) / len(on)
                v = [v_leg[x] - vnN if not flo[x] else 0.0 for x in range(3)]
            dt, hit, last = h - t, None, True
            for x in range(3):
                if 0.0 < dead[x] < dt:
                    dt, hit, last = dead[x], None, False
            for x in clamped:   # the clamped current's zero, if it heads there
                tz = _zero_time(i[x], v[x], R, L)
                if tz is not None and tz < dt:
                    dt, hit, last = tz, x, False
            ex = math.exp(-R * dt / L)
            gx = -math.expm1(-R * dt / L) / R if R > 0.0 else dt / L
            for x in range(3):
                if not flo[x]:
                    i[x] = i[x] * ex + v[x] * gx
                    area[x] += v[x] * dt
                if dead[x] > 0.0:
                    dead[x] = dead[x] - dt if dead[x] - dt > 1e-15 * h else 0.0
            if hit is not None:   # the diode blocks: the leg floats from here
                i[hit] = 0.0
                flo[hit] = True
            t = h if last else t + dt
        else:   # pragma: no cover - each event ends a dead time or a current, once
            raise RuntimeError(f"dead time: more than {_MAX_EVENTS} events in one step of {h!r} s")
        for x in range(3):
            if dead[x] <= 0.0:
                flo[x] = False
        self.ia, self.ib, self.ic = i
        self.van, self.vbn, self.vcn = (a / h for a in area)
        self.dead_an += ideal[0] * h - area[0]
        self.dead_bn += ideal[1] * h - area[1]
        self.dead_cn += ideal[2] * h - area[2]
        self._dead, self._float = tuple(dead), tuple(flo)

    def _invalidate(self):
        # NaN never compares equal, so the next step recomputes (e, g); three float keys
        # keep the hot-path check to float comparisons, no tuple built per call.
        self._R_key = self._L_key = self._h_key = math.nan

    def _update_coefficients(self, h):
        if not h > 0.0:
            raise ValueError(f"step h = {h!r} s must be > 0")
        R = self.R
        L = self.L
        x = R * h / L
        self._e = math.exp(-x)
        self._g = -math.expm1(-x) / R if R > 0.0 else h / L
        self._R_key, self._L_key, self._h_key = R, L, h

    def outputs(self):
        """Currents and phase voltages of the last step.

        Returns
        -------
        dict
            Keys ``ia, ib, ic`` (A) and ``van, vbn, vcn`` (V).
        """
        return {"ia": self.ia, "ib": self.ib, "ic": self.ic,
                "van": self.van, "vbn": self.vbn, "vcn": self.vcn}
