"""Unipolar phase-shifted PWM (paper 001, section III.C.2): carriers, duty, spectrum."""
import math

import numpy as np
import pytest

from controllers.pspwm import PsPwm
from plants.params import ParameterError

N, FC = 3, 250.0


def sample(pwm, v_of_t, t):
    """u_i(t) on a time grid, shape (len(t), n)."""
    return np.array([pwm.switching_functions(v_of_t(tk), tk) for tk in t])


def test_carrier_definition():
    pwm = PsPwm(N, FC)
    T = 1 / FC
    assert pwm.carriers(0.0)[0] == pytest.approx(-1.0, abs=1e-12)
    assert pwm.carriers(T / 2)[0] == pytest.approx(1.0, abs=1e-12)
    assert pwm.carriers(T / 4)[0] == pytest.approx(0.0, abs=1e-12)
    assert pwm.phases == pytest.approx((0.0, math.pi / 3, 2 * math.pi / 3))
    # Carrier i lags carrier 1 by (i-1)/(2n) of a period.
    for t in np.linspace(0, 2 * T, 37):
        c = pwm.carriers(t)
        for i in range(N):
            assert c[i] == pytest.approx(pwm.carriers(t - i * T / (2 * N))[0], abs=1e-9)


@pytest.mark.parametrize("v", [-1.0, -0.83, -0.4, 0.0, 0.1, 0.5, 0.75, 0.99, 1.0])
def test_mean_switching_function_equals_reference(v):
    pwm = PsPwm(N, FC)
    M = 20000
    t = (np.arange(M) + 0.5) / M / FC  # one carrier period, midpoint grid
    u = sample(pwm, lambda _: v, t)
    # At most 4 edges per cell and period, each misplaced by at most one grid cell.
    assert np.all(np.abs(u.mean(axis=0) - v) <= 4.0 / M)
    # Gates: leg A high a fraction (1+v)/2, leg B (1-v)/2.
    g = np.array([pwm.gates(v, tk) for tk in t])
    assert np.all(np.abs(g[:, 0::2].mean(axis=0) - (1 + v) / 2) <= 2.0 / M)
    assert np.all(np.abs(g[:, 1::2].mean(axis=0) - (1 - v) / 2) <= 2.0 / M)
    # Each leg turns on and off once per carrier period (fewer at the limits +-1, 0 for A/B).
    edges = np.abs(np.diff(np.vstack([g, g[:1]]), axis=0)).sum(axis=0)
    assert np.all(edges <= 2)
    if abs(v) < 1:
        assert np.all(edges[0::2] == 2) and np.all(edges[1::2] == 2)


@pytest.mark.parametrize("fc", [250.0, 350.0])
def test_harmonics_of_sum_around_2n_fc(fc):
    """v_ref = 0.75 sin(2 pi 50 t) (Table 2's cell voltage), one 20 ms window: each cell's
    spectrum is clustered at 2 f_c, the sum's at 2 n f_c (001, section IV.A, Fig. 6c)."""
    pwm = PsPwm(N, fc)
    M = 2 ** 17
    t = (np.arange(M) + 0.5) * (0.02 / M)
    u = sample(pwm, lambda tk: 0.75 * math.sin(2 * math.pi * 50 * tk), t)
    spec_cell = np.abs(np.fft.rfft(u, axis=0)) * 2 / M  # bin h = harmonic h of 50 Hz
    spec_sum = np.abs(np.fft.rfft(u.sum(axis=1))) * 2 / M
    h_c = int(round(fc / 50))
    # Fundamental: natural-sampled PWM reproduces the reference (grid resolution ~1e-4).
    assert np.allclose(spec_cell[1], 0.75, atol=2e-3)
    assert spec_sum[1] == pytest.approx(N * 0.75, abs=5e-3)
    hi_cell = 2 + np.argmax(spec_cell[2:200], axis=0)
    hi_sum = 2 + np.argmax(spec_sum[2:200])
    print(f"f_c = {fc}: largest cell harmonics {hi_cell.tolist()} (2 f_c = {2 * h_c}), "
          f"sum {hi_sum} (2 n f_c = {2 * N * h_c}), amplitude {spec_sum[hi_sum]:.3f}")
    # Sidebands of a carrier cluster lie at odd multiples of 50 Hz from its centre, their
    # spread growing with the modulation index (Bessel orders): the sum's, with index
    # n * 0.75, peaks at +-5 and +-7 (0.217, 0.153 p.u. here), the cells' at +-1.
    assert np.all(np.abs(hi_cell - 2 * h_c) <= 2)
    assert abs(hi_sum - 2 * N * h_c) <= 8
    # Most of the sum's harmonic energy up to 4 n f_c lies within +-10 of 2 n f_c.
    e = spec_sum[2:4 * N * h_c] ** 2
    centre = 2 * N * h_c - 2
    assert e[centre - 10:centre + 11].sum() > 0.5 * e.sum()
    # The cells' cluster at 2 f_c cancels in the sum (phase shift pi/n): below 1 % of a
    # cell's own (what is left is time-grid quantisation, ~1e-3). (At 4 f_c the wide
    # sidebands of the sum's 2 n f_c cluster already reach in, so only 2 f_c is checked.)
    band = slice(2 * h_c - 3, 2 * h_c + 4)
    assert spec_sum[band].max() < 0.01 * spec_cell[band, 0].max()
    # Baseband clean up to the first surviving cluster (its sidebands reach -7, -9).
    assert spec_sum[2:2 * N * h_c - 10].max() < 0.01 * spec_sum[1]


def test_vector_reference_and_errors():
    pwm = PsPwm(2, 100.0)
    assert pwm.switching_functions((1.0, -1.0), 1e-3) == (1, -1)
    assert pwm.switching_functions((0.0, 0.0), 1.23e-3) == (0, 0)
    with pytest.raises(ValueError):
        pwm.switching_functions((0.1, 0.2, 0.3), 0.0)
    with pytest.raises(ParameterError):
        PsPwm(3, 0.0)
    with pytest.raises(ValueError):
        PsPwm(0, 250.0)
