"""Clarke/Park transforms: round trips, amplitude and power invariance."""
import math

import numpy as np
import pytest

from plants.frames import (clarke_amplitude, clarke_power, inverse_clarke_amplitude,
                           inverse_clarke_power, inverse_park, park)

RNG = np.random.default_rng(20240602)


def _balanced(A, theta):
    return (A * np.sin(theta), A * np.sin(theta - 2 * np.pi / 3), A * np.sin(theta + 2 * np.pi / 3))


def _zero_sequence_free(n):
    x = RNG.normal(size=(3, n))
    return tuple(x - x.mean(axis=0))


@pytest.mark.parametrize("forward, inverse", [(clarke_amplitude, inverse_clarke_amplitude),
                                              (clarke_power, inverse_clarke_power)])
def test_clarke_round_trip_zero_sequence_free(forward, inverse):
    abc = _zero_sequence_free(1000)
    back = inverse(*forward(*abc))
    np.testing.assert_allclose(back, abc, rtol=0, atol=1e-14)  # round-off


@pytest.mark.parametrize("forward, inverse", [(clarke_amplitude, inverse_clarke_amplitude),
                                              (clarke_power, inverse_clarke_power)])
def test_clarke_drops_zero_sequence(forward, inverse):
    abc = np.array(_zero_sequence_free(100))
    z = RNG.normal(size=100)
    ab_with = forward(*(abc + z))
    np.testing.assert_allclose(ab_with, forward(*abc), rtol=0, atol=1e-14)  # round-off
    # Inverse of forward(abc) gives abc without its zero sequence.
    np.testing.assert_allclose(inverse(*ab_with), abc, rtol=0, atol=1e-14)  # round-off


def test_alpha_beta_round_trip():
    al, be = RNG.normal(size=(2, 1000))
    for forward, inverse in [(clarke_amplitude, inverse_clarke_amplitude),
                             (clarke_power, inverse_clarke_power)]:
        np.testing.assert_allclose(forward(*inverse(al, be)), (al, be), rtol=0, atol=1e-14)  # round-off


def test_amplitude_invariant_keeps_peak():
    theta = np.linspace(0, 2 * np.pi, 97)
    A = 7.3
    al, be = clarke_amplitude(*_balanced(A, theta))
    np.testing.assert_allclose(np.hypot(al, be), A, rtol=1e-14)  # round-off
    # Phase a lies on the alpha axis: alpha = A sin(theta), beta = -A cos(theta).
    np.testing.assert_allclose(al, A * np.sin(theta), atol=1e-14 * A)  # round-off
    np.testing.assert_allclose(be, -A * np.cos(theta), atol=1e-14 * A)  # round-off


def test_power_invariant_scales_peak_by_sqrt_3_2():
    theta = np.linspace(0, 2 * np.pi, 97)
    al, be = clarke_power(*_balanced(1.0, theta))
    np.testing.assert_allclose(np.hypot(al, be), math.sqrt(1.5), rtol=1e-14)  # closed form


def test_power_invariant_preserves_power():
    # One set zero-sequence free (star load current), the other arbitrary (leg voltages).
    i = np.array(_zero_sequence_free(500))
    v = RNG.normal(scale=300.0, size=(3, 500))
    p_abc = (v * i).sum(axis=0)
    va, vb = clarke_power(*v)
    ia, ib = clarke_power(*i)
    np.testing.assert_allclose(va * ia + vb * ib, p_abc, rtol=0, atol=1e-10 * 300)  # round-off


def test_amplitude_invariant_power_factor_3_2():
    i = np.array(_zero_sequence_free(500))
    v = np.array(_zero_sequence_free(500))
    va, vb = clarke_amplitude(*v)
    ia, ib = clarke_amplitude(*i)
    np.testing.assert_allclose(1.5 * (va * ia + vb * ib), (v * i).sum(axis=0), atol=1e-13)  # round-off


def test_floats_in_floats_out():
    out = clarke_amplitude(1.0, -0.5, -0.5) + clarke_power(1.0, 2.0, 3.0) + park(1.0, 2.0, 0.3)
    assert all(type(x) is float for x in out)
    assert clarke_amplitude(1.0, -0.5, -0.5) == pytest.approx((1.0, 0.0), abs=1e-15)  # round-off


def test_park_round_trip_and_rotation():
    al, be, th = RNG.normal(size=(3, 1000)) * [[10.0], [10.0], [7.0]]
    d, q = park(al, be, th)
    np.testing.assert_allclose(inverse_park(d, q, th), (al, be), atol=1e-13)  # round-off
    np.testing.assert_allclose(np.hypot(d, q), np.hypot(al, be), rtol=1e-13)  # rotation: norm kept
    # A vector at angle theta lands on the d axis.
    d1, q1 = park(np.cos(th), np.sin(th), th)
    np.testing.assert_allclose(d1, 1.0, rtol=1e-14)  # round-off
    np.testing.assert_allclose(q1, 0.0, atol=1e-14)  # round-off
    # Float path agrees with the array path.
    assert park(float(al[0]), float(be[0]), float(th[0])) == pytest.approx((d[0], q[0]), rel=1e-15)
