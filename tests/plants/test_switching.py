"""Two-level switching table against paper 002, Table I."""
import math

import numpy as np
import pytest

from plants.frames import clarke_amplitude
from plants.switching import (LOWER, TWO_LEVEL_STATES, UPPER, commutations, phase_voltages,
                              two_level_voltage_vectors)

VDC = 520.0
S3 = math.sqrt(3.0) / 3.0
# 002, Table I, written out as printed (V = v_alpha + j v_beta, in units of Vdc).
TABLE_I = [
    ((0, 0, 0), 0),
    ((1, 0, 0), 2 / 3),
    ((1, 1, 0), 1 / 3 + 1j * S3),
    ((0, 1, 0), -1 / 3 + 1j * S3),
    ((0, 1, 1), -2 / 3),
    ((0, 0, 1), -1 / 3 - 1j * S3),
    ((1, 0, 1), 1 / 3 - 1j * S3),
    ((1, 1, 1), 0),
]


def test_states_in_table_i_order():
    assert TWO_LEVEL_STATES == tuple(s for s, _ in TABLE_I)
    assert len(set(TWO_LEVEL_STATES)) == 8


def test_vectors_match_table_i():
    vectors = two_level_voltage_vectors(VDC)
    assert len(vectors) == 8
    for (va, vb), (_, v) in zip(vectors, TABLE_I):
        v = VDC * complex(v)
        assert va == pytest.approx(v.real, abs=1e-12 * VDC)  # round-off
        assert vb == pytest.approx(v.imag, abs=1e-12 * VDC)  # round-off
    # The zero vectors are exactly zero, so V0 and V7 tie exactly in any cost.
    assert vectors[0] == (0.0, 0.0) and vectors[7] == (0.0, 0.0)


@pytest.mark.parametrize("state", TWO_LEVEL_STATES)
def test_phase_voltages(state):
    van, vbn, vcn = phase_voltages(*state, VDC)
    assert van + vbn + vcn == pytest.approx(0.0, abs=1e-12 * VDC)  # round-off
    # Clarke of the load phase voltages is the Table I vector.
    j = TWO_LEVEL_STATES.index(state)
    assert clarke_amplitude(van, vbn, vcn) == pytest.approx(two_level_voltage_vectors(VDC)[j], abs=1e-12 * VDC)
    # Independent route: leg voltages minus the neutral voltage of eq. 4-6 summed.
    v_xN = np.array(state) * VDC
    np.testing.assert_allclose((van, vbn, vcn), v_xN - v_xN.mean(), atol=1e-12 * VDC)  # round-off
    # Levels of a two-level star load: 0, +-Vdc/3, +-2Vdc/3.
    for v in (van, vbn, vcn):
        assert min(abs(v - k * VDC / 3) for k in (-2, -1, 0, 1, 2)) < 1e-12 * VDC


def test_commutations():
    assert commutations((0, 0, 0), (1, 1, 1)) == 3
    assert commutations((1, 1, 0), (1, 1, 1)) == 1
    assert commutations((1, 1, 0), (0, 0, 0)) == 2
    assert commutations((0, 1, 0), (0, 1, 0)) == 0
    # Adjacent active vectors differ by one leg.
    for j in range(1, 7):
        assert commutations(TWO_LEVEL_STATES[j], TWO_LEVEL_STATES[j % 6 + 1]) == 1


def test_switch_indices():
    assert UPPER == (0, 1, 2) and LOWER == (3, 4, 5)  # S1..S3 upper, S4..S6 lower (002, eq. 1-3)
