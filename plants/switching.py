"""Switching table of the two-level three-phase voltage source inverter.

Shared by the inverter plants and by every controller that enumerates gate states.
Knows nothing of loads, controllers or FMI.

Gate states (paper 002, eq. 1-3): leg x in {a, b, c} has ``S_x = 1`` when its upper
switch conducts and its lower one is off, ``S_x = 0`` the converse (the two switches of a
leg are complementary, so the state of a leg is one integer). Switch numbering of paper
002, Fig. 1: S1, S2, S3 are the upper switches of legs a, b, c; S4, S5, S6 the lower ones.
Counters indexed by switch use positions 0..5 for S1..S6 (:data:`UPPER`, :data:`LOWER`).

Voltage vectors (paper 002, Table I), amplitude-invariant Clarke of the leg voltages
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
"""
from __future__ import annotations

from plants.frames import clarke_amplitude

#: The 8 gate states (Sa, Sb, Sc), in the order V0..V7 of paper 002, Table I.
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

    Adding paper 002 eq. 4-6 (``v_xN = L di_x/dt + R i_x + v_nN``) over the three phases,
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
