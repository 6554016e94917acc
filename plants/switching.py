"""Switching table of the two-level three-phase voltage source inverter.

Shared by the inverter plants and by every controller that enumerates gate states.
Knows nothing of loads, controllers or FMI.

Gate states ([Rojas] eq. 1-3): leg x in {a, b, c} has ``S_x = 1`` when its upper
switch conducts and its lower one is off, ``S_x = 0`` the converse (the two switches of a
leg are complementary, so the state of a leg is one integer). Switch numbering of
[Rojas] Fig. 1: S1, S2, S3 are the upper switches of legs a, b, c; S4, S5, S6 the lower ones.
Counters indexed by switch use positions 0..5 for S1..S6 (:data:`UPPER`, :data:`LOWER`).

Voltage vectors ([Rojas] Table I), amplitude-invariant Clarke of the leg voltages
``v_xN = Vdc S_x`` measured from the negative DC rail N::

    V0 = 0                         (0, 0, 0)
    V1 = 2/3 Vdc                   (1, 0, 0)
    V2 = 1/3 Vdc + j sqrt(3)/3 Vdc (1, 1, 0)
    V3 = -1/3 Vdc + j sqrt(3)/3 Vdc (0, 1, 0)
    V4 = -2/3 Vdc                  (0, 1, 1)
    V5 = -1/3 Vdc - j sqrt(3)/3 Vdc (0, 0, 1)
    V6 = 1/3 Vdc - j sqrt(3)/3 Vdc (1, 0, 1)
    V7 = 0                         (1, 1, 1)

Phase voltages of a star load with floating neutral n (derivation in
:func:`phase_voltages`)::

    v_xn = Vdc (S_x - (S_a + S_b + S_c)/3)

Switch counting (:class:`TwoLevelSwitchCounter`, shared by the two-level inverter plants):
a leg going 0 -> 1 turns its upper switch on and its lower switch off; 1 -> 0 the
converse. ``n_on[k]`` counts turn-ons and ``n_com[k]`` all state changes (on and off) of
switch S(k+1), k = 0..5. The initial state (0, 0, 0) means S4, S5, S6 conduct at t = 0;
that is not counted as a turn-on.
"""
from __future__ import annotations

from plants.frames import clarke_amplitude

#: The 8 gate states (Sa, Sb, Sc), in the order V0..V7 of [Rojas] Table I.
TWO_LEVEL_STATES = (
    (0, 0, 0),
    (1, 0, 0),
    (1, 1, 0),
    (0, 1, 0),
    (0, 1, 1),
    (0, 0, 1),
    (1, 0, 1),
    (1, 1, 1),
)

#: Switch-counter index (0..5 for S1..S6) of the upper switch of legs a, b, c.
UPPER = (0, 1, 2)
#: Switch-counter index of the lower switch of legs a, b, c (S4, S5, S6).
LOWER = (3, 4, 5)

LEG_NAMES = ("Sa", "Sb", "Sc")


def two_level_voltage_vectors(Vdc):
    """Voltage vectors of the 8 states of :data:`TWO_LEVEL_STATES`, amplitude-invariant.

    Parameters
    ----------
    Vdc : float
        DC-link voltage, V.

    Returns
    -------
    tuple of 8 (v_alpha, v_beta)
        In V; ``V1 = (2/3 Vdc, 0)``. The leg voltages ``Vdc S_x`` contain the common-mode
        part ``Vdc (Sa+Sb+Sc)/3`` which the Clarke transform removes, so these are also the
        vectors of the load phase voltages :func:`phase_voltages`.
    """
    return tuple(clarke_amplitude(Vdc * sa, Vdc * sb, Vdc * sc)
                 for sa, sb, sc in TWO_LEVEL_STATES)


def phase_voltages(Sa, Sb, Sc, Vdc):
    """Load phase voltages to the floating neutral n of a star-connected load.

    Adding [Rojas] eq. 4-6 (``v_xN = L di_x/dt + R i_x + v_nN``) over the three phases,
    with ``i_a + i_b + i_c = 0`` (no neutral wire) and equal R, L per phase, gives
    ``v_aN + v_bN + v_cN = 3 v_nN``. With ``v_xN = Vdc S_x`` the load phase voltage is
    ``v_xn = v_xN - v_nN = Vdc (S_x - (S_a + S_b + S_c)/3)``.

    Parameters
    ----------
    Sa, Sb, Sc : int
        Gate states, 0 or 1.
    Vdc : float
        DC-link voltage, V.

    Returns
    -------
    van, vbn, vcn : float
        V; they sum to zero (to round-off).
    """
    vnN = Vdc * (Sa + Sb + Sc) / 3.0
    return Vdc * Sa - vnN, Vdc * Sb - vnN, Vdc * Sc - vnN


def commutations(s_from, s_to):
    """Number of legs whose state differs between two gate states.

    Parameters
    ----------
    s_from, s_to : sequence of 3 int
        Gate states (Sa, Sb, Sc).

    Returns
    -------
    int
        0..3. Each changed leg is one turn-on and one turn-off (two switch commutations).
    """
    return sum(1 for x, y in zip(s_from, s_to) if x != y)


# Equal keys hash equally, so (1.0, 0, 0) or numpy integers also find their int tuple.
_CANONICAL = {s: s for s in TWO_LEVEL_STATES}

# (old, new) -> per changed leg (switch turned on, upper switch, lower switch).
_EDGES = {
    (old, new): tuple((UPPER[x] if new[x] else LOWER[x], UPPER[x], LOWER[x])
                      for x in range(3) if old[x] != new[x])
    for old in TWO_LEVEL_STATES for new in TWO_LEVEL_STATES
}


def check_two_level_gates(gates):
    """Return ``gates`` as one of :data:`TWO_LEVEL_STATES`, or raise ValueError.

    Parameters
    ----------
    gates : sequence of 3
        (Sa, Sb, Sc); ints, bools, numpy integers or floats equal to 0 or 1.

    Returns
    -------
    tuple of 3 int
        The canonical tuple of :data:`TWO_LEVEL_STATES` (ints 0/1).

    Raises
    ------
    ValueError
        Not a sequence, not 3 entries, or an entry other than 0/1 (naming the leg).
    """
    try:
        return _CANONICAL[gates]
    except (KeyError, TypeError):  # unequal to every state, or unhashable (list, array)
        return _checked(gates)


def _checked(gates):
    # The slow path of check_two_level_gates: element by element, naming the bad leg.
    try:
        values = tuple(gates)
    except TypeError:
        raise ValueError(f"gates must be a sequence (Sa, Sb, Sc), got {gates!r}") from None
    if len(values) != 3:
        raise ValueError(f"gates must have 3 entries (Sa, Sb, Sc), got {len(values)}: {gates!r}")
    checked = []
    for leg, s in enumerate(values):
        if s == 1:
            checked.append(1)
        elif s == 0:
            checked.append(0)
        else:
            raise ValueError(f"gate {LEG_NAMES[leg]} = {s!r} is not 0 or 1")
    return _CANONICAL[tuple(checked)]


class TwoLevelSwitchCounter:
    """Applied gate state of a two-level three-phase VSI and its per-switch event counters.

    Counting rule in the module docstring. A plant keeps one instance and calls
    :meth:`apply` with every new gate command. ``apply`` validates; a plant's hot path may
    skip the call when ``type(g) is tuple and g == counter.gates`` (already validated, and no
    leg changes), which is what :class:`plants.vsi_rl.VsiRl` does.

    Attributes
    ----------
    gates : tuple of 3 int
        Last applied state (Sa, Sb, Sc), one of :data:`TWO_LEVEL_STATES`; (0, 0, 0) at start.
    n_on, n_com : list of 6 int
        Turn-ons and state changes of S1..S6 (indices :data:`UPPER`, :data:`LOWER`).
    """

    __slots__ = ("gates", "n_on", "n_com")

    def __init__(self):
        self.reset()

    def reset(self):
        """Gates (0, 0, 0) and zero counters (new lists)."""
        self.gates = (0, 0, 0)
        self.n_on = [0] * 6
        self.n_com = [0] * 6

    def apply(self, gates):
        """Validate ``gates``, count the switch events from :attr:`gates`, store and return it.

        Parameters
        ----------
        gates : sequence of 3
            (Sa, Sb, Sc), as accepted by :func:`check_two_level_gates`.

        Returns
        -------
        tuple of 3 int
            The canonical state now in :attr:`gates`.

        Raises
        ------
        ValueError
            From :func:`check_two_level_gates`; nothing is counted or stored then.
        """
        try:
            new = _CANONICAL.get(gates)
        except TypeError:  # unhashable (a list, an array): checked below
            new = None
        if new is None:
            new = _checked(gates)
        n_on = self.n_on
        n_com = self.n_com
        for on, up, low in _EDGES[self.gates, new]:
            n_on[on] += 1
            n_com[up] += 1
            n_com[low] += 1
        self.gates = new
        return new

    def undo(self, gates):
        """Take back the last :meth:`apply`, which went from ``gates`` to :attr:`gates`: its
        events uncounted, ``gates`` applied again (for a plant whose step failed after it
        counted)."""
        n_on = self.n_on
        n_com = self.n_com
        for on, up, low in _EDGES[gates, self.gates]:
            n_on[on] -= 1
            n_com[up] -= 1
            n_com[low] -= 1
        self.gates = gates


# -- Three-level NPC legs ---------------------------------------------------------------
# A 3L-NPC leg has four switches S1..S4 in series from P to N (S1 outermost at P, S4
# outermost at N), with S1/S3 and S2/S4 complementary. Per phase state s in {-1, 0, 1}
# (N, O, P) the switch pattern (S1, S2, S3, S4) is:
#     P (+1) = (1, 1, 0, 0),  O (0) = (0, 1, 1, 0),  N (-1) = (0, 0, 1, 1)
# A change of state counts, per switch, every switch whose pattern entry changes: P -> O
# is S1 off and S3 on; O -> N is S2 off and S4 on; a direct P <-> N changes all four (both
# middle commutations, S1/S3 and S2/S4: the same counts as P -> O -> N).

#: Switch pattern (S1, S2, S3, S4) of a 3L-NPC leg per phase state s in {-1, 0, 1}.
NPC_SWITCH_PATTERN = {1: (1, 1, 0, 0), 0: (0, 1, 1, 0), -1: (0, 0, 1, 1)}

#: The 27 three-level states (sa, sb, sc), each in {-1, 0, 1}, in lexicographic order.
THREE_LEVEL_STATES = tuple((a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1))

_CANONICAL3 = {s: s for s in THREE_LEVEL_STATES}

# (old, new) -> tuple of (switch index 0..11, turned_on) for every switch that changes;
# switch index = 4 * leg + k for S(k+1) of leg a, b, c.
_EDGES3 = {
    (old, new): tuple(
        (4 * x + k, NPC_SWITCH_PATTERN[new[x]][k] == 1)
        for x in range(3) if old[x] != new[x]
        for k in range(4)
        if NPC_SWITCH_PATTERN[old[x]][k] != NPC_SWITCH_PATTERN[new[x]][k])
    for old in THREE_LEVEL_STATES for new in THREE_LEVEL_STATES
}


def check_three_level_states(states):
    """Return ``states`` as one of :data:`THREE_LEVEL_STATES`, or raise ValueError.

    Parameters
    ----------
    states : sequence of 3
        (sa, sb, sc); ints, numpy integers or floats equal to -1, 0 or 1.

    Returns
    -------
    tuple of 3 int

    Raises
    ------
    ValueError
        Not a sequence, not 3 entries, or an entry other than -1/0/1 (naming the leg).
    """
    try:
        new = _CANONICAL3.get(states)
    except TypeError:  # unhashable (list, array)
        new = None
    if new is not None:
        return new
    try:
        values = tuple(states)
    except TypeError:
        raise ValueError(f"states must be a sequence (sa, sb, sc), got {states!r}") from None
    if len(values) != 3:
        raise ValueError(f"states must have 3 entries (sa, sb, sc), got {len(values)}: {states!r}")
    checked = []
    for leg, s in enumerate(values):
        for level in (-1, 0, 1):
            if s == level:
                checked.append(level)
                break
        else:
            raise ValueError(f"state {LEG_NAMES[leg]} = {s!r} is not -1, 0 or 1")
    return _CANONICAL3[tuple(checked)]


class ThreeLevelSwitchCounter:
    """Applied state of a three-phase 3L-NPC converter and its per-switch event counters.

    Counting rule in the comment above :data:`NPC_SWITCH_PATTERN`. Index ``4 x + k`` is
    switch S(k+1) of leg x (a, b, c = 0, 1, 2), so 12 counters. The initial state is
    (0, 0, 0) (all legs at O: S2, S3 conduct), not counted as turn-ons.

    Attributes
    ----------
    states : tuple of 3 int
        Last applied state (sa, sb, sc).
    n_on, n_com : list of 12 int
        Turn-ons and all state changes (on and off) per switch.
    """

    __slots__ = ("states", "n_on", "n_com")

    def __init__(self):
        self.reset()

    def reset(self):
        """States (0, 0, 0) and zero counters (new lists)."""
        self.states = (0, 0, 0)
        self.n_on = [0] * 12
        self.n_com = [0] * 12

    def apply(self, states):
        """Validate ``states``, count the switch events, store and return the canonical tuple.

        Raises
        ------
        ValueError
            From :func:`check_three_level_states`; nothing is counted or stored then.
        """
        new = check_three_level_states(states)
        n_on = self.n_on
        n_com = self.n_com
        for k, on in _EDGES3[self.states, new]:
            n_com[k] += 1
            if on:
                n_on[k] += 1
        self.states = new
        return new


def shortened(left, was: float, now: float) -> tuple:
    """The dead time ``left`` per leg after ``t_dead`` changed from ``was`` to ``now``
    between steps: the time a leg has been off already counts, so a leg is off for the new
    ``now`` in all (or at once on, if it has been off that long); a longer ``now`` applies
    from the next edge. Shared by the two-level plants."""
    if now >= was:
        return tuple(left)
    return tuple(max(0.0, d - (was - now)) if d > 0.0 else 0.0 for d in left)


class CountedSwitches:
    """Mixin for plants that count their switches with a counter in ``self._sw``
    (e.g. :class:`TwoLevelSwitchCounter`): read-only ``gates``, ``n_on``, ``n_com``."""

    @property
    def gates(self):
        return self._sw.gates

    @property
    def n_on(self):
        return self._sw.n_on

    @property
    def n_com(self):
        return self._sw.n_com


#: For each applied two-level state (Table I index), the 8 states ordered by (leg
#: commutations from it, Table I index): the predictive controllers' tie order, where the
#: first state within the tie tolerance of the minimum cost is the choice.
TIE_ORDER = tuple(
    tuple(sorted(range(8), key=lambda j, p=p: (
        commutations(TWO_LEVEL_STATES[p], TWO_LEVEL_STATES[j]), j)))
    for p in range(8)
)
