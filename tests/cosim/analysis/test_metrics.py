"""Tests of cosim.analysis.metrics against synthetic signals with known answers."""
import math

import numpy as np
import pytest

from cosim.analysis.metrics import (
    MetricError,
    fundamental,
    magnitude_phase_error,
    overshoot,
    rms,
    rms_error,
    sample_interval,
    settling_time,
    spectrum,
    steady_window,
    switching_frequency,
    thd,
    thd_full,
)

F1 = 50.0
DT = 1e-4            # 200 samples per period of 50 Hz; Nyquist 5 kHz = harmonic 100
PERIODS = 5
N = PERIODS * 200


def window_time(n=N, dt=DT):
    return np.arange(n) * dt


def harmonics(t, parts, f1=F1):
    """Sum of ``amp * cos(2 pi h f1 t + phase)`` for ``(h, amp, phase)`` in parts."""
    return sum(a * np.cos(2 * np.pi * h * f1 * t + p) for h, a, p in parts)


# --- steady_window ------------------------------------------------------------------

def test_steady_window_is_last_whole_periods_before_the_final_sample():
    stop = 0.2
    t = np.arange(round(stop / DT) + 1) * DT     # t = k dt, both end points recorded
    w = steady_window(t, F1, PERIODS)
    assert t[w].size == N
    assert w.stop == t.size - 1                  # the sample at t = stop is left out
    # exact up to round-off of k * dt
    assert t[w][0] == pytest.approx(stop - PERIODS / F1, abs=1e-12)
    assert t[w][-1] + DT == pytest.approx(stop, abs=1e-12)


def test_steady_window_phase_is_referenced_to_a_whole_period():
    # The window starts on a whole period, so its phase equals the phase at t = 0.
    t = np.arange(2001) * DT
    x = 3.0 * np.cos(2 * np.pi * F1 * t + 0.3)
    w = steady_window(t, F1, PERIODS)
    x1 = fundamental(x[w], DT, F1)
    assert abs(x1) == pytest.approx(3.0, rel=1e-12)     # round-off
    assert np.angle(x1) == pytest.approx(0.3, abs=1e-12)  # round-off


def test_steady_window_accepts_a_record_of_exactly_the_window_length():
    t = np.arange(N + 1) * DT                    # lasts exactly 5 periods
    w = steady_window(t, F1, PERIODS)
    assert (w.start, w.stop) == (0, N)


def test_steady_window_too_short_says_what_it_needs():
    t = np.arange(601) * DT                      # 0.06 s
    with pytest.raises(MetricError,
                       match=r"need 5 whole periods of 50 Hz \(0\.1 s\) of record, got 0\.06 s"):
        steady_window(t, F1, PERIODS)


def test_steady_window_rejects_a_window_that_is_not_whole_samples():
    t = np.arange(2001) * 1.5e-4                 # 133.33 samples per period
    with pytest.raises(MetricError, match=r"1 period\(s\) of 50 Hz must be a whole number of samples, got 133\.333"):
        steady_window(t, F1, 1)
    # three periods are 400 samples: a whole window, fine for the DFT though a period is not
    w = steady_window(t, F1, 3)
    assert w.stop - w.start == 400


def test_steady_window_rejects_non_uniform_time_and_bad_periods():
    t = np.arange(2001) * DT
    t[1500] += 0.3 * DT
    with pytest.raises(MetricError, match="uniformly sampled"):
        steady_window(t, F1, PERIODS)
    with pytest.raises(MetricError, match="periods must be an integer >= 1"):
        steady_window(np.arange(2001) * DT, F1, 2.5)


def test_sample_interval_of_a_tick_grid():
    t = np.arange(1001) * 25_000 * 1e-9          # t = k * tick, tick = 1 ns
    assert sample_interval(t) == pytest.approx(25e-6, rel=1e-12)  # round-off


# --- spectrum and fundamental -------------------------------------------------------

def test_spectrum_amplitudes_dc_and_nyquist_not_doubled():
    t = window_time()
    x = 2.0 + harmonics(t, [(1, 10.0, 0.4), (7, 0.5, -1.0)]) + 0.25 * (-1.0) ** np.arange(N)
    f, a = spectrum(x, DT)
    assert f.shape == a.shape == (N // 2 + 1,)
    assert f[PERIODS] == pytest.approx(F1, rel=1e-12)
    assert f[-1] == pytest.approx(0.5 / DT, rel=1e-12)
    # exact: bin-centred synthetic components, round-off
    assert a[0] == pytest.approx(2.0, rel=1e-12)
    assert a[PERIODS] == pytest.approx(10.0, rel=1e-12)
    assert a[7 * PERIODS] == pytest.approx(0.5, rel=1e-12)
    assert a[-1] == pytest.approx(0.25, rel=1e-12)
    others = np.delete(a, [0, PERIODS, 7 * PERIODS, N // 2])
    assert others.max() < 1e-12 * 10.0


def test_fundamental_phase_of_shifted_cosine_and_of_sine():
    t = window_time()
    x1 = fundamental(4.0 * np.cos(2 * np.pi * F1 * t - 1.2), DT, F1)
    assert abs(x1) == pytest.approx(4.0, rel=1e-12)        # round-off
    assert np.angle(x1) == pytest.approx(-1.2, abs=1e-12)  # round-off
    s1 = fundamental(np.sin(2 * np.pi * F1 * t), DT, F1)   # sin = cos(. - 90 deg)
    assert np.degrees(np.angle(s1)) == pytest.approx(-90.0, abs=1e-10)


def test_fundamental_needs_whole_periods():
    t = window_time(N - 37)
    with pytest.raises(MetricError, match="not on an FFT bin"):
        fundamental(np.cos(2 * np.pi * F1 * t), DT, F1)


# --- THD ----------------------------------------------------------------------------

def test_thd_of_known_harmonics():
    t = window_time()
    x = harmonics(t, [(1, 10.0, 0.0), (5, 1.0, 0.7), (7, 0.5, -2.0)])
    expected = math.sqrt(1.0 ** 2 + 0.5 ** 2) / 10.0 * 100.0
    # exact: bin-centred synthetic harmonics, round-off
    assert thd(x, DT, F1) == pytest.approx(expected, rel=1e-12)
    assert thd_full(x, DT, F1) == pytest.approx(expected, rel=1e-12)


def test_harmonic_above_max_counts_only_in_full_band():
    t = window_time()
    x = harmonics(t, [(1, 10.0, 0.0), (5, 1.0, 0.0), (61, 2.0, 0.3)])
    assert thd(x, DT, F1) == pytest.approx(10.0, rel=1e-12)  # round-off
    assert thd(x, DT, F1, max_harmonic=61) == pytest.approx(
        math.sqrt(5.0) / 10.0 * 100.0, rel=1e-12)             # round-off
    assert thd_full(x, DT, F1) == pytest.approx(math.sqrt(5.0) / 10.0 * 100.0, rel=1e-12)


def test_interharmonic_counts_only_in_full_band():
    t = window_time()
    # 2.2 * 50 Hz = 110 Hz is bin 11 of a 5-period window: between harmonics 2 and 3.
    x = harmonics(t, [(1, 10.0, 0.0), (3, 0.3, 0.0), (2.2, 0.4, 1.0)])
    assert thd(x, DT, F1) == pytest.approx(3.0, rel=1e-12)   # round-off
    assert thd_full(x, DT, F1) == pytest.approx(5.0, rel=1e-12)  # sqrt(0.3^2+0.4^2)/10


def test_harmonics_above_nyquist_are_ignored():
    dt = 1 / (F1 * 40)                            # Nyquist = harmonic 20
    t = window_time(PERIODS * 40, dt)
    x = harmonics(t, [(1, 10.0, 0.0), (11, 1.0, 0.0)])
    # harmonic 20 sits on the Nyquist bin; 21..50 do not exist in this record
    assert thd(x, dt, F1) == pytest.approx(10.0, rel=1e-12)


def test_thd_counts_the_second_harmonic():
    # closed form: THD_H = 100 sqrt(sum_{h=2..H} a_h^2) / a_1 for bin-centred harmonics
    t = window_time()
    x = harmonics(t, [(1, 10.0, 0.3), (2, 0.8, -0.5), (3, 0.6, 1.1), (13, 0.4, 2.0)])
    expected = 100.0 * math.sqrt(0.8 ** 2 + 0.6 ** 2 + 0.4 ** 2) / 10.0
    assert thd(x, DT, F1) == pytest.approx(expected, rel=1e-12)            # round-off
    # H = 2, the smallest allowed: the 2nd harmonic alone
    assert thd(x, DT, F1, max_harmonic=2) == pytest.approx(8.0, rel=1e-12)  # round-off
    assert thd(x, DT, F1, max_harmonic=3) == pytest.approx(10.0, rel=1e-12)  # round-off


def test_thd_upper_bound_is_inclusive_of_h_and_exclusive_of_h_plus_one():
    t = window_time()
    # harmonics 50 and 51 lie below Nyquist (harmonic 100 at DT)
    x = harmonics(t, [(1, 10.0, 0.0), (7, 0.3, 0.2), (8, 0.4, -0.7), (50, 1.0, 0.4),
                      (51, 2.0, -1.3)])
    # default H = 50 (thd_h50_pct): the 50th counts, the 51st does not; round-off
    assert thd(x, DT, F1) == pytest.approx(
        100.0 * math.sqrt(0.3 ** 2 + 0.4 ** 2 + 1.0 ** 2) / 10.0, rel=1e-12)
    assert thd(x, DT, F1, max_harmonic=51) == pytest.approx(
        100.0 * math.sqrt(0.3 ** 2 + 0.4 ** 2 + 1.0 ** 2 + 2.0 ** 2) / 10.0, rel=1e-12)
    assert thd(x, DT, F1, max_harmonic=7) == pytest.approx(3.0, rel=1e-12)   # 0.3/10, round-off
    assert thd(x, DT, F1, max_harmonic=8) == pytest.approx(5.0, rel=1e-12)   # 0.5/10, round-off


def test_thd_counts_a_harmonic_on_the_nyquist_bin():
    dt = 1 / (F1 * 40)                            # Nyquist = harmonic 20, bin N/2 (N even)
    t = window_time(PERIODS * 40, dt)
    phase = 0.6
    x = harmonics(t, [(1, 10.0, 0.0), (3, 0.5, 0.0), (20, 1.0, phase)])
    # sampled at Nyquist, a cos(pi n + phase) = a cos(phase) (-1)^n: mean square
    # a^2 cos^2(phase), not a^2 / 2; the fundamental's is a_1^2 / 2. Closed form:
    ms_h = 0.5 ** 2 / 2 + (1.0 * math.cos(phase)) ** 2
    expected = 100.0 * math.sqrt(ms_h / (10.0 ** 2 / 2))
    assert thd(x, dt, F1) == pytest.approx(expected, rel=1e-12)            # round-off
    assert thd(x, dt, F1, max_harmonic=19) == pytest.approx(5.0, rel=1e-12)  # 0.5/10, round-off


@pytest.mark.parametrize("samples_per_period", [200, 201])  # even N (Nyquist bin), odd N
def test_thd_full_is_the_parseval_difference(samples_per_period):
    dt = 1 / (F1 * samples_per_period)
    n = 3 * samples_per_period
    t = window_time(n, dt)
    rng = np.random.default_rng(2)
    x = 1.5 + harmonics(t, [(1, 10.0, 0.2)]) + rng.normal(0.0, 0.8, n)
    rms1 = abs(fundamental(x, dt, F1)) / math.sqrt(2.0)
    rms_ac = math.sqrt(np.mean((x - x.mean()) ** 2))
    parseval = 100.0 * math.sqrt(rms_ac ** 2 - rms1 ** 2) / rms1
    # round-off, amplified ~1/THD^2 (about 100x here) by the subtraction
    assert thd_full(x, dt, F1) == pytest.approx(parseval, rel=1e-10)
    assert thd(x, dt, F1) < thd_full(x, dt, F1)


def test_thd_of_zero_fundamental_is_an_error():
    t = window_time()
    with pytest.raises(MetricError, match="non-zero fundamental"):
        thd(np.cos(2 * np.pi * 3 * F1 * t), DT, F1)   # f1 bin holds round-off only
    with pytest.raises(MetricError, match="non-zero fundamental"):
        thd_full(np.zeros(N), DT, F1)


# --- RMS and fundamental errors -----------------------------------------------------

def test_rms_and_rms_error_of_known_signals():
    t = window_time()
    ref = harmonics(t, [(1, 10.0, 0.0)])
    err = 0.2 + harmonics(t, [(3, 0.5, 0.4)])
    assert rms(ref) == pytest.approx(10.0 / math.sqrt(2.0), rel=1e-12)    # whole periods
    assert rms_error(ref + err, ref) == pytest.approx(
        math.sqrt(0.2 ** 2 + 0.5 ** 2 / 2), rel=1e-12)                  # whole periods
    assert rms_error(np.full(10, 3.0), 2.5) == pytest.approx(0.5, rel=1e-15)  # scalar ref
    with pytest.raises(MetricError, match="shape of x"):
        rms_error(ref, ref[:-1])


def test_magnitude_and_phase_error_between_two_sinusoids():
    t = window_time()
    ref = harmonics(t, [(1, 3.0, 0.5)])
    x = harmonics(t, [(1, 3.03, 0.5 - 0.1), (5, 0.2, 0.0)])
    mag, ph = magnitude_phase_error(x, ref, DT, F1)
    assert mag == pytest.approx(1.0, rel=1e-10)                 # round-off
    assert ph == pytest.approx(-math.degrees(0.1), rel=1e-10)  # x lags ref


def test_phase_error_wraps_to_half_open_interval():
    t = window_time()
    ref = harmonics(t, [(1, 1.0, math.radians(-170.0))])
    x = harmonics(t, [(1, 1.0, math.radians(170.0))])
    assert magnitude_phase_error(x, ref, DT, F1)[1] == pytest.approx(-20.0, abs=1e-9)
    opposite = magnitude_phase_error(-ref, ref, DT, F1)[1]
    assert opposite == pytest.approx(180.0, abs=1e-9)          # +180, never -180


# --- switching frequency ------------------------------------------------------------

def test_switching_frequency_of_known_counts():
    start = [10, 20, 30]
    end = [510, 520, 550]
    # exact: mean of (500, 500, 520) counts over 0.1 s, round-off
    assert switching_frequency(start, end, 0.1) == pytest.approx(15200.0 / 3.0, rel=1e-12)


def test_switching_frequency_symmetric_pwm_turn_ons_and_commutations():
    ts = 100e-6
    periods = 1000
    # one pulse per Ts on each of 6 switches: 1 turn-on and 2 state changes per Ts
    turn_ons = np.full(6, periods)
    changes = np.full(6, 2 * periods)
    assert switching_frequency(np.zeros(6, int), turn_ons, periods * ts) == pytest.approx(
        1 / ts, rel=1e-12)
    assert switching_frequency(np.zeros(6, int), changes, periods * ts) == pytest.approx(
        2 / ts, rel=1e-12)


def test_switching_frequency_rejects_bad_counters():
    with pytest.raises(MetricError, match="must not decrease, got device 1: 20 -> 19"):
        switching_frequency([0, 20], [5, 19], 1.0)
    with pytest.raises(MetricError, match="integer counts"):
        switching_frequency([0.0, 1.5], [2.0, 3.0], 1.0)
    with pytest.raises(MetricError, match="shape of counts_start"):
        switching_frequency([0, 1], [2, 3, 4], 1.0)
    with pytest.raises(MetricError, match="duration must be a positive"):
        switching_frequency([0], [2], 0.0)
    assert switching_frequency(np.array([1.0, 2.0]), np.array([3.0, 6.0]), 2.0) == 1.5


# --- settling time and overshoot ----------------------------------------------------

def first_order_step(dt=1e-5, tau=2e-3, t_step=1e-3 + 0.37e-5, initial=1.0, final=3.0):
    t = np.arange(2001) * dt
    y = np.where(t < t_step, initial,
                 final + (initial - final) * np.exp(-(t - t_step) / tau))
    return t, y, t_step, final, initial, tau


def test_settling_time_of_first_order_step():
    t, y, t_step, final, initial, tau = first_order_step()
    ts = settling_time(t, y, t_step, final, initial, band=0.05)
    dt = t[1] - t[0]
    assert abs(ts - tau * math.log(20.0)) <= dt    # analytic, to within one sample
    # the downward step (mirror image) settles at the same time
    ts_down = settling_time(t, 2 * initial - y, t_step, 2 * initial - final, initial)
    assert ts_down == pytest.approx(ts, rel=1e-9)  # round-off


def test_settling_time_never_leaves_band_is_zero_and_unsettled_is_inf():
    t = np.arange(100) * 1e-3
    assert settling_time(t, np.full(100, 2.01), 0.01, 2.0, 0.0) == 0.0
    y = np.where(t < 0.05, 0.0, 2.0)
    # the jump 0 -> 2 between t = 0.049 and 0.050 crosses the band edge 1.9 at 95 % of
    # the sample interval (linear interpolation); round-off
    assert settling_time(t, y, 0.01, 2.0, 0.0) == pytest.approx(0.03995, abs=1e-12)
    assert settling_time(t, np.zeros(100), 0.01, 2.0, 0.0) == math.inf


def test_settling_time_is_nan_safe():
    t, y, t_step, final, initial, tau = first_order_step()
    ts = settling_time(t, y, t_step, final, initial)
    k_before = np.searchsorted(t, t_step + 0.5 * ts)
    y_nan = y.copy()
    y_nan[k_before] = np.nan                      # during the transient: no effect
    assert settling_time(t, y_nan, t_step, final, initial) == ts
    k_after = np.searchsorted(t, t_step + 1.5 * ts)
    y_nan[k_after] = np.nan                       # after settling: counts as outside
    assert settling_time(t, y_nan, t_step, final, initial) == pytest.approx(
        t[k_after + 1] - t_step, rel=1e-12)
    y_nan[-1] = np.nan                            # ends on NaN: not settled
    assert settling_time(t, y_nan, t_step, final, initial) == math.inf


def second_order_step(t, t_step, zeta, wn):
    """Unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2) from t_step."""
    wd = wn * math.sqrt(1 - zeta ** 2)
    tau = np.maximum(t - t_step, 0.0)
    y = 1 - np.exp(-zeta * wn * tau) / math.sqrt(1 - zeta ** 2) * np.sin(wd * tau + math.acos(zeta))
    return np.where(t < t_step, 0.0, y)


def test_overshoot_of_second_order_step_matches_closed_form():
    zeta, wn, dt = 0.3, 2 * math.pi * 100.0, 1e-5
    t = np.arange(3000) * dt
    t_step = 1e-3 + 0.37 * dt                     # peak falls between samples
    s = second_order_step(t, t_step, zeta, wn)
    mp = math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2))
    # a sample lies within dt/2 of the peak: error <= max|y''| (dt/2)^2 / 2
    resolution = 100.0 * wn ** 2 / math.sqrt(1 - zeta ** 2) * dt ** 2 / 8
    of_step, of_final = overshoot(t, s, t_step, 1.0, 0.0)
    assert 100 * mp - resolution <= of_step <= 100 * mp + 1e-9
    assert of_final == pytest.approx(of_step, rel=1e-12)   # final = step = 1
    # paper 000's torque step 15 -> -25 Nm: a downward step of 40 to a final of 25
    y = 15.0 - 40.0 * s
    of_step, of_final = overshoot(t, y, t_step, -25.0, 15.0)
    assert 100 * mp - resolution <= of_step <= 100 * mp + 1e-9
    assert of_final == pytest.approx(of_step * 40.0 / 25.0, rel=1e-12)  # round-off


def test_overshoot_is_zero_without_excursion_and_nan_is_skipped():
    t, y, t_step, final, initial, tau = first_order_step()
    assert overshoot(t, y, t_step, final, initial) == (0.0, 0.0)
    y = y.copy()
    y[1500] = np.nan
    y[1600] = final + 0.1                         # 5 % of the step of 2, 3.33 % of 3
    of_step, of_final = overshoot(t, y, t_step, final, initial)
    assert of_step == pytest.approx(5.0, rel=1e-12)
    assert of_final == pytest.approx(10.0 / 3.0, rel=1e-12)


def test_step_metrics_reject_degenerate_input():
    t = np.arange(10) * 1.0
    with pytest.raises(MetricError, match="final must differ from initial"):
        settling_time(t, t, 2.0, 1.0, 1.0)
    with pytest.raises(MetricError, match="need samples at or after t_step = 20 s"):
        overshoot(t, t, 20.0, 1.0, 0.0)
    with pytest.raises(MetricError, match="shape of t"):
        overshoot(t, t[:-1], 2.0, 1.0, 0.0)


def test_window_then_thd_excludes_the_start_up_transient():
    t = np.arange(4001) * DT                      # 0.4 s record, both end points
    steady = harmonics(t, [(1, 10.0, 0.0), (5, 1.0, 0.0), (7, 0.5, 0.0)])
    x = steady + np.where(t < 0.15, 5.0 * np.exp(-t / 0.01), 0.0)  # dies before the window
    w = steady_window(t, F1, PERIODS)             # [0.3 s, 0.4 s)
    expected = math.sqrt(1.25) / 10.0 * 100.0
    # exact: bin-centred synthetic harmonics, round-off
    assert thd(x[w], DT, F1) == pytest.approx(expected, rel=1e-12)
    # the first periods hold the transient, whose leakage raises the THD
    assert thd(x[:N], DT, F1) > expected + 0.1


def test_leg_switching_frequency_counts_changes_over_two_devices_per_leg():
    """Two legs over 0.01 s: 4 and 2 changes -> 6 turn-ons of 4 devices -> 150 Hz."""
    from cosim.analysis.metrics import MetricError, leg_switching_frequency

    a = [0, 1, 0, 1, 1, 0]
    b = [1, 1, 0, 0, 1, 1]
    assert leg_switching_frequency(np.column_stack([a, b]), 0.01) == pytest.approx(6 / (2 * 2 * 0.01))
    assert leg_switching_frequency(np.zeros((5, 3)), 1.0) == 0.0
    with pytest.raises(MetricError):
        leg_switching_frequency(np.zeros((1, 3)), 1.0)
    with pytest.raises(MetricError):
        leg_switching_frequency([[0, np.nan], [1, 1]], 1.0)
