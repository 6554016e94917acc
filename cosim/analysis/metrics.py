"""Figures of merit of a recorded run: THD, fundamental error, RMS error, switching
frequency, settling time and overshoot.

Each metric is defined once here so every scenario and every paper table is computed
the same way. The functions take numpy arrays (a recorded signal, its time axis) and
return floats. This module knows nothing of FMI, files or the config: the caller picks
the signals, the fundamental frequency and the window, and stores the results under
unit-suffixed keys (``thd_h50_pct``, ``fsw_device_hz``, ...).

Definitions
-----------
Steady-state window. A record ``t_k = t_0 + k dt`` (``k = 0 .. n-1``, uniform) holds
both of its end points, ``t_0`` and ``t_stop``. The window for ``P`` periods of ``f1``
is the ``N = P M`` samples of the half-open interval ``[t_stop - P/f1, t_stop)``, with
``M = 1/(f1 dt)`` samples per period, which must be a whole number. The last sample
(``t_stop``) is left out so that the window lasts exactly ``N dt = P/f1`` seconds,
which is what the DFT below assumes, and so that, when ``t_stop`` is a whole number of
periods, the window starts on a whole period and phases measured from the window's
first sample equal phases measured from ``t = 0``.

Spectrum. For a window ``x[n]``, ``n = 0 .. N-1``, with ``X[k] = sum_n x[n]
exp(-j 2 pi k n / N)`` (``numpy.fft.rfft``), the single-sided phasor of bin ``k`` (at
``f_k = k / (N dt)``) is::

    c_0     = X[0] / N                   (DC: the mean, not doubled)
    c_k     = 2 X[k] / N,   0 < k < N/2
    c_{N/2} = X[N/2] / N                 (Nyquist bin, N even: not doubled)

so that ``x[n] = sum_k |c_k| cos(2 pi f_k n dt + angle(c_k))`` exactly (cosine
reference, time from the window's first sample). ``spectrum`` returns ``|c_k|``, the
peak amplitude. The window is rectangular: valid, without leakage, because it holds a
whole number of periods of ``f1``, so ``f1`` and its harmonics fall on bins
``k1 = P``, ``h k1`` -- provided the signal's fundamental IS ``f1``. One that is off by
``delta`` bins leaks out of its bin (``delta = 0.07`` alone gives THD_full = 13 %, see
below), so THD_H and THD_full check the fundamental's frequency first.

Mean square per bin (Parseval, ``mean(x^2) = sum_k S_k``)::

    S_0 = |c_0|^2,   S_k = |c_k|^2 / 2  (0 < k < N/2),   S_{N/2} = |c_{N/2}|^2

Fundamental phasor: ``X_1 = c_{k1}``, so ``x ~ |X_1| cos(2 pi f1 t + angle(X_1))``.

THD over harmonics 2..H (``thd``, percent; H = 50 by default)::

    THD_H = 100 sqrt( sum_{h=2..H, h k1 <= N/2} S_{h k1} ) / sqrt(S_{k1})

which is ``100 sqrt(sum_h |X_h|^2) / |X_1|`` whenever the harmonics lie below Nyquist.
Harmonics above the Nyquist frequency ``1/(2 dt)`` are not in the record and are
ignored (a record sampled too slowly under-reports THD_H). Interharmonic bins are not
counted.

Full-band THD (``thd_full``, percent): every bin except DC and the fundamental, up to
Nyquist, interharmonics and the switching band included::

    THD_full = 100 sqrt( sum_{k != 0, k1} S_k ) / sqrt(S_{k1})
             = 100 sqrt( rms_ac^2 - rms_1^2 ) / rms_1

with ``rms_ac^2 = mean((x - mean(x))^2)`` and ``rms_1 = |X_1| / sqrt(2)``. The bin sum
is what is computed (the difference form cancels when THD is small).

Fundamental frequency in the window (``fundamental_frequency``, Hz). With the DFT
``X[k]`` (unnormalised, as above) and ``W(nu) = sum_{n=0}^{N-1} exp(j 2 pi nu n / N)
= exp(j pi nu (N-1)/N) sin(pi nu) / sin(pi nu / N)`` (``W(0) = N``), a sinusoid at ``k1 +
delta`` bins, ``x[n] = a e^{j 2 pi (k1 + delta) n/N} + conj(a) e^{-j 2 pi (k1 + delta)
n/N}``, has::

    X[k1 + m] = a W(delta - m) + conj(a) W(-2 k1 - delta - m)

Without the second (image) term, with ``beta = pi/N``, each neighbour gives ``delta``
exactly::

    r_+ = Re(X[k1+1] e^{-j beta} / X[k1]) = sin(beta delta) / sin(beta (delta - 1))
    r_- = Re(X[k1-1] e^{+j beta} / X[k1]) = sin(beta delta) / sin(beta (delta + 1))
    delta_+ = atan2(-r_+ sin beta, 1 - r_+ cos beta) / beta
    delta_- = atan2( r_- sin beta, 1 - r_- cos beta) / beta

The image term is removed by iteration: with the estimate ``(delta_+ + delta_-)/2``,
solve ``X[k1] = a W(delta) + conj(a) W(-2 k1 - delta)`` for ``a`` (2 x 2, real), subtract
``conj(a) W(-2 k1 - delta - m)`` from ``X[k1 + m]`` (m = -1, 0, 1) and recompute both
sides, until ``delta`` changes by less than 1e-13 bins (at most 100 times; for a pure
sinusoid within half a bin of ``k1`` the result is exact to 1e-13 bins, ``k1 >= 1``;
for ``k1 = 1`` the lower neighbour is the DC bin). Then::

    delta_hat = delta_+ or delta_-, the smaller in magnitude, if both have the same sign;
                0 otherwise
    f1_measured = (k1 + delta_hat) / (N dt)

A frequency offset leaks into both neighbours of ``k1`` with the pattern above; what the
two neighbours do not agree on is not read as drift: a component in one neighbour only,
an amplitude modulation (a pair of equal sidebands at ``k1 +- 1``: opposite signs of
``delta_+-``), and every component on another bin (harmonics, a sideband at ``k1 +- 2``
bins: zero at ``k1 +- 1``). A phase or frequency modulation whose sidebands sit at
``k1 +- 1`` (one modulation period per window) cannot be told from drift on three bins.

Drift leakage (``drift_leakage``, percent). The sinusoid ``s[n] = 2 Re(a e^{j 2 pi (k1 +
delta_hat) n / N})`` (``a`` fitted as above at ``delta_hat``) is the fundamental as
measured; ``L_H = THD_H(s)`` and ``L_full = THD_full(s)``, on the same window, are the
parts of the figures its own leakage makes. ``thd`` and ``thd_full`` refuse a figure
``F`` (``DriftError``, a MetricError naming f1_measured and ``L``) when::

    L > 1e-3 %   and   L^2 > 0.02 F^2

i.e. when the drift carries more than 2 % of the distortion power, so that it inflates
the figure by more than 1 % (``F / sqrt(F^2 - L^2) > 1.01``, leakage and distortion added
in power); the floor keeps round-off (``delta_hat ~ 1e-15``) from refusing an exact
sinusoid. For small ``delta``, ``L_full ~ 100 pi |delta| / sqrt(3)`` % (181 % per bin:
0.002 bins of offset already give 0.36 %). ``L_H`` is the leakage into the harmonic bins:
there the tone's and its image's parts, ``(sin(pi delta)/pi) |e^{j phi}/((h-1) k1) -
e^{-j phi}/((h+1) k1)|`` of the amplitude at bin ``h k1`` (``phi = angle(a)``; small
``delta``, ``N >> h k1``), partly cancel, so ``L_H`` is between ``73 |delta| / k1`` % (``phi = 0``) and ``186 |delta| / k1`` %
(``phi = pi/2``) for H = 50. A signal whose fundamental drifts needs a
window of whole periods of its actual frequency (e.g. a speed held constant); resampling
on the rotor angle is the other remedy. A drift accepted by the rule still moves each
harmonic ``h`` by ``h delta_hat`` bins, which lowers its bin by ``(pi h delta_hat)^2 / 6``
relative (below 1 % for ``h delta_hat < 0.08``).

RMS and RMS error (``rms``, ``rms_error``)::

    rms(x) = sqrt(mean(x^2)),    e = rms(x - ref)

Paper 002's ``e_s`` is ``rms_error`` of the phase current against its reference over the
steady-state window.

Fundamental magnitude and phase error (``magnitude_phase_error``)::

    mag_err_pct   = 100 (|X_1| - |R_1|) / |R_1|
    phase_err_deg = angle(X_1) - angle(R_1), in degrees, wrapped to (-180, 180]

``X_1``, ``R_1`` the fundamental phasors of the signal and of its reference on the same
window; a positive phase error means the signal leads its reference.

Switching frequency per device (``switching_frequency``), from per-device event
counters read at the start and the end of an interval of ``T`` seconds::

    f = (1/n_dev) sum_i (count_end_i - count_start_i) / T

With turn-on counters this is ``fsw_device_hz`` (``1/Ts`` for symmetric PWM at one
pulse per ``Ts``); with counters of every state change it is
``commutations_device_hz`` (twice the former; paper 001 counts this way).

The same from recorded two-level leg states (``leg_switching_frequency``), for a plant
that has no counters: each change of a leg's state turns one of its two devices on, so
over ``T`` seconds of ``n_leg`` legs with ``c_j`` changes each::

    f = (1/(2 n_leg)) sum_j c_j / T

When the record holds every state the legs took (a record step that divides the
controller's sample time) it equals ``fsw_device_hz`` up to the changes at the interval's
two ends: a row at a sample time holds the new command, which a plant's counters count
from the next row on, so the two differ by at most one change per leg at each end, ``1/T``
at most. A record step longer than the time between two changes misses some, and the
figure is then low.

Settling time (``settling_time``) after a step at ``t_step`` from ``initial`` to
``final``: the time, measured from ``t_step``, after which ``y`` stays inside the band
``|y - final| <= band |final - initial|`` until the end of the record. The crossing
between the last sample outside the band and the next one is linearly interpolated.
It is 0 if no sample from ``t_step`` on is outside the band, and ``inf`` if the last
sample is outside (the record ends unsettled). A NaN sample counts as outside the band.

Overshoot (``overshoot``): the largest excursion beyond ``final`` in the direction of the
step, over the samples from ``t_step`` on::

    d = max_k s (y_k - final),   s = sign(final - initial)
    pct_of_step  = 100 max(d, 0) / |final - initial|
    pct_of_final = 100 max(d, 0) / |final|

The sampled peak can miss the true peak by up to ``max|y''| dt^2 / 8``.
"""
from __future__ import annotations

import cmath
import math
import numbers

import numpy as np

__all__ = [
    "MetricError",
    "DriftError",
    "sample_interval",
    "steady_window",
    "spectrum",
    "fundamental",
    "thd",
    "thd_full",
    "fundamental_frequency",
    "drift_leakage",
    "rms",
    "rms_error",
    "magnitude_phase_error",
    "switching_frequency",
    "leg_switching_frequency",
    "settling_time",
    "overshoot",
]

# A period (or window) must be a whole number of samples to this relative precision;
# the slack absorbs round-off in t_k = k * tick and in text round trips of the record.
_WHOLE_RTOL = 1e-6
# Sample spacing must be uniform to this relative precision.
_UNIFORM_RTOL = 1e-6
# A fundamental RMS below this fraction of the signal RMS is round-off, not signal.
_ROUNDOFF = 1e-12
# Drift guard (module docstring): a THD is refused when the fundamental's own leakage L
# exceeds _DRIFT_FLOOR_PCT and carries more than _DRIFT_SHARE of the distortion power.
_DRIFT_SHARE = 0.02
_DRIFT_FLOOR_PCT = 1e-3
# The image iteration of the frequency estimate stops at this change in delta (bins).
_DRIFT_ITER_TOL = 1e-13
_DRIFT_ITER_MAX = 100


class MetricError(ValueError):
    """A metric cannot be computed from the data given (says what was expected)."""


class DriftError(MetricError):
    """A THD refused by the drift rule: the signal's fundamental is off the window's ``f1``."""


# --- input checks -------------------------------------------------------------------

def _signal(x, name: str = "x") -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise MetricError(f"{name} must be 1-D, got shape {a.shape}")
    if a.size < 2:
        raise MetricError(f"{name} needs at least 2 samples, got {a.size}")
    bad = int(np.count_nonzero(~np.isfinite(a)))
    if bad:
        raise MetricError(f"{name} must be finite, got {bad} NaN/inf sample(s) of {a.size}")
    return a


def _positive(v, name: str) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise MetricError(f"{name} must be a positive number, got {v!r}") from None
    if not (math.isfinite(f) and f > 0.0):
        raise MetricError(f"{name} must be a positive finite number, got {v!r}")
    return f


def _finite(v, name: str) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise MetricError(f"{name} must be a number, got {v!r}") from None
    if not math.isfinite(f):
        raise MetricError(f"{name} must be finite, got {v!r}")
    return f


def _whole(v, name: str, minimum: int) -> int:
    if isinstance(v, bool) or not isinstance(v, numbers.Integral):
        raise MetricError(f"{name} must be an integer >= {minimum}, got {v!r}")
    if v < minimum:
        raise MetricError(f"{name} must be an integer >= {minimum}, got {v}")
    return int(v)


def _time_axis(t, name: str = "t") -> np.ndarray:
    a = np.asarray(t, dtype=float)
    if a.ndim != 1:
        raise MetricError(f"{name} must be 1-D, got shape {a.shape}")
    if a.size < 2:
        raise MetricError(f"{name} needs at least 2 samples, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise MetricError(f"{name} must be finite")
    if not np.all(np.diff(a) > 0.0):
        k = int(np.argmin(np.diff(a) > 0.0))
        raise MetricError(
            f"{name} must be strictly increasing, got {name}[{k}] = {a[k]:g} s, "
            f"{name}[{k + 1}] = {a[k + 1]:g} s")
    return a


def _bin_of(f1: float, n: int, dt: float) -> int:
    """Index of the DFT bin at ``f1`` for a window of ``n`` samples at ``dt``."""
    periods = f1 * n * dt
    k = round(periods)
    if k < 1 or abs(periods - k) > _WHOLE_RTOL * periods:
        raise MetricError(
            f"f1 = {f1:g} Hz is not on an FFT bin: the window of {n} samples at "
            f"dt = {dt:g} s lasts {n * dt:g} s = {periods:.6g} periods; need a whole "
            f"number of periods (use steady_window)")
    if 2 * k >= n:
        raise MetricError(
            f"f1 = {f1:g} Hz must lie below the Nyquist frequency {0.5 / dt:g} Hz "
            f"of dt = {dt:g} s")
    return k


def _phasors(x: np.ndarray) -> np.ndarray:
    """Single-sided cosine-referenced phasors ``c_k``, shape ``(n//2 + 1,)``."""
    n = x.size
    c = np.fft.rfft(x) / n
    c[1:] *= 2.0
    if n % 2 == 0:
        c[-1] /= 2.0
    return c


def _mean_squares(c: np.ndarray, n: int) -> np.ndarray:
    """Mean square ``S_k`` carried by each bin (Parseval), shape of ``c``."""
    s = 0.5 * np.abs(c) ** 2
    s[0] *= 2.0
    if n % 2 == 0:
        s[-1] *= 2.0
    return s


# --- window and spectrum ------------------------------------------------------------

def sample_interval(t) -> float:
    """Sample interval of a uniformly sampled time axis.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, s, strictly increasing, ``n >= 2``.

    Returns
    -------
    dt : float
        ``(t[-1] - t[0]) / (n - 1)``, s.

    Raises
    ------
    MetricError
        If ``t`` is not 1-D, too short, not increasing, or not uniform to 1e-6 of ``dt``.
    """
    a = _time_axis(t)
    dt = (a[-1] - a[0]) / (a.size - 1)
    dev = np.abs(np.diff(a) - dt)
    k = int(np.argmax(dev))
    if dev[k] > _UNIFORM_RTOL * dt:
        raise MetricError(
            f"t must be uniformly sampled (dt = {dt:g} s), got t[{k + 1}] - t[{k}] = "
            f"{a[k + 1] - a[k]:g} s")
    return float(dt)


def steady_window(t, f1, periods) -> slice:
    """The last ``periods`` whole fundamental periods of a record.

    The window is the ``N = periods * M`` samples in ``[t[-1] - periods/f1, t[-1])``,
    ``M = 1/(f1 dt)`` samples per period (``N`` must be whole, ``M`` need not): it ends
    just before the last sample, so that
    it lasts exactly ``N dt = periods/f1`` (see the module docstring).

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, s, uniform, including both end points of the record.
    f1 : float
        Fundamental frequency, Hz.
    periods : int
        Number of whole periods, ``>= 1``.

    Returns
    -------
    window : slice
        ``slice(n - 1 - N, n - 1)``; apply it to ``t`` and to every signal of the record.

    Raises
    ------
    MetricError
        If the window is not a whole number of samples (to 1e-6 relative), if ``f1`` is
        not below the Nyquist frequency, or if the record lasts less than
        ``periods/f1``.
    """
    f1 = _positive(f1, "f1")
    periods = _whole(periods, "periods", 1)
    dt = sample_interval(t)
    n = np.asarray(t).size
    per = 1.0 / (f1 * dt)
    # the DFT needs the window, not each period, to be a whole number of samples:
    # 60 Hz at 80 kHz is 1333.3 samples a period but 4000 in three periods
    win = periods * per
    need = round(win)
    if need < 1 or abs(win - need) > _WHOLE_RTOL * win:
        raise MetricError(
            f"{periods} period(s) of {f1:g} Hz must be a whole number of samples, got "
            f"{win:.6g} samples at dt = {dt:g} s")
    if per < 3:
        raise MetricError(
            f"need at least 3 samples per period of {f1:g} Hz (below Nyquist), got {per:.3g} "
            f"at dt = {dt:g} s")
    if n - 1 < need:
        raise MetricError(
            f"need {periods} whole periods of {f1:g} Hz ({periods / f1:g} s) of record, "
            f"got {(n - 1) * dt:g} s")
    return slice(n - 1 - need, n - 1)


def spectrum(x, dt) -> tuple[np.ndarray, np.ndarray]:
    """Single-sided peak-amplitude spectrum of a window.

    Parameters
    ----------
    x : array_like, shape (N,)
        Window of a signal, a whole number of fundamental periods (rectangular window).
    dt : float
        Sample interval, s.

    Returns
    -------
    freqs_hz : ndarray, shape (N//2 + 1,)
        Bin frequencies ``k / (N dt)``, Hz.
    amplitude : ndarray, shape (N//2 + 1,)
        Peak amplitude ``|c_k|`` of each bin, in the unit of ``x``; DC and the Nyquist
        bin are not doubled.
    """
    x = _signal(x)
    dt = _positive(dt, "dt")
    return np.fft.rfftfreq(x.size, dt), np.abs(_phasors(x))


def fundamental(x, dt, f1) -> complex:
    """Phasor of the ``f1`` component of a window.

    Parameters
    ----------
    x : array_like, shape (N,)
        Window holding a whole number of periods of ``f1``.
    dt : float
        Sample interval, s.
    f1 : float
        Fundamental frequency, Hz.

    Returns
    -------
    X1 : complex
        Peak amplitude ``|X1|`` and phase ``angle(X1)`` (rad) in the cosine convention
        ``x ~ |X1| cos(2 pi f1 t + angle(X1))``, ``t`` from the window's first sample.

    Raises
    ------
    MetricError
        If ``f1`` does not fall on a bin (the window is not whole periods) or is not
        below Nyquist.
    """
    x = _signal(x)
    dt = _positive(dt, "dt")
    f1 = _positive(f1, "f1")
    k1 = _bin_of(f1, x.size, dt)
    return complex(_phasors(x)[k1])


def _thd_parts(x, dt, f1):
    x = _signal(x)
    dt = _positive(dt, "dt")
    f1 = _positive(f1, "f1")
    k1 = _bin_of(f1, x.size, dt)
    s = _mean_squares(_phasors(x), x.size)
    total = float(s.sum())
    # A fundamental at round-off level (a signal with no f1 content) gives a
    # meaningless THD of ~1e16 %: refuse it.
    if not s[k1] > _ROUNDOFF ** 2 * total:
        raise MetricError(
            f"THD needs a non-zero fundamental at {f1:g} Hz, got RMS "
            f"{math.sqrt(s[k1]):.3g} against a signal RMS of {math.sqrt(total):.3g}")
    return s, k1


def _thd_h_of(s, k1, h_max) -> float:
    bins = np.arange(2, h_max + 1) * k1
    bins = bins[bins < s.size]
    return float(100.0 * math.sqrt(float(s[bins].sum()) / s[k1]))


def _thd_full_of(s, k1) -> float:
    # Summing the other bins, rather than subtracting the fundamental from the total,
    # keeps a small THD accurate.
    rest = float(s[1:k1].sum() + s[k1 + 1:].sum())
    return float(100.0 * math.sqrt(rest / s[k1]))


def thd(x, dt, f1, max_harmonic=50, *, check_drift=True) -> float:
    """Total harmonic distortion over harmonics 2..``max_harmonic``, percent.

    Parameters
    ----------
    x : array_like, shape (N,)
        Window holding a whole number of periods of ``f1``.
    dt : float
        Sample interval, s.
    f1 : float
        Fundamental frequency, Hz.
    max_harmonic : int, optional
        Highest harmonic order counted, ``>= 2`` (default 50).
    check_drift : bool, optional
        Refuse the figure when the signal's own fundamental is off ``f1`` enough for its
        leakage to inflate it (default True; see the module docstring).

    Returns
    -------
    thd_pct : float
        ``100 sqrt(sum_{h=2..H} S_{h k1}) / sqrt(S_{k1})``: harmonic bins only;
        harmonics above the Nyquist frequency ``1/(2 dt)`` are ignored (not in the
        record), interharmonics are not counted.

    Raises
    ------
    MetricError
        For a window that is not whole periods of ``f1``, a zero fundamental, or (with
        ``check_drift``) a fundamental whose leakage ``L_H`` exceeds the drift rule
        (:class:`DriftError`).
    """
    h_max = _whole(max_harmonic, "max_harmonic", 2)
    s, k1 = _thd_parts(x, dt, f1)
    value = _thd_h_of(s, k1, h_max)
    if check_drift:
        _check_drift(x, dt, f1, k1, value, f"THD_{h_max}", lambda ms: _thd_h_of(ms, k1, h_max))
    return value


def thd_full(x, dt, f1, *, check_drift=True) -> float:
    """Full-band total harmonic distortion up to the Nyquist frequency, percent.

    Parameters
    ----------
    x : array_like, shape (N,)
        Window holding a whole number of periods of ``f1``.
    dt : float
        Sample interval, s.
    f1 : float
        Fundamental frequency, Hz.
    check_drift : bool, optional
        Refuse the figure when the signal's own fundamental is off ``f1`` enough for its
        leakage to inflate it (default True; see the module docstring).

    Returns
    -------
    thd_pct : float
        ``100 sqrt(sum_{k != 0, k1} S_k) / sqrt(S_{k1})`` over every bin up to Nyquist
        (harmonics, interharmonics, switching band), which equals
        ``100 sqrt(rms_ac^2 - rms_1^2) / rms_1`` (Parseval).

    Raises
    ------
    MetricError
        As :func:`thd`, with ``L_full`` for the drift rule.
    """
    s, k1 = _thd_parts(x, dt, f1)
    value = _thd_full_of(s, k1)
    if check_drift:
        _check_drift(x, dt, f1, k1, value, "THD_full", lambda ms: _thd_full_of(ms, k1))
    return value


# --- the fundamental's actual frequency in the window ---------------------------------

def _w(nu: float, n: int) -> complex:
    """``W(nu) = sum_{k=0}^{n-1} exp(j 2 pi nu k / n)``, the DFT of a tone ``nu`` bins away."""
    sn = math.sin(math.pi * nu / n)
    if abs(sn) < 1e-9:  # nu (nearly) a multiple of n: sum directly
        return complex(np.exp(2j * np.pi * nu * np.arange(n) / n).sum())
    return cmath.exp(1j * math.pi * nu * (n - 1) / n) * (math.sin(math.pi * nu) / sn)


def _drift(x: np.ndarray, k1: int) -> tuple[float, complex]:
    """``(delta_hat, a)``: the fundamental's offset from bin ``k1`` in bins, and its
    complex amplitude (``x ~ 2 Re(a e^{j 2 pi (k1 + delta_hat) n / N})``); module docstring."""
    n = x.size
    spec = np.fft.rfft(x)
    raw = [complex(spec[k]) if k < spec.size else complex(np.conj(spec[n - k]))
           for k in (k1 - 1, k1, k1 + 1)]
    beta = math.pi / n
    cb, sb, eb = math.cos(beta), math.sin(beta), cmath.exp(1j * beta)

    def sides(y):
        rp = (y[2] / eb / y[1]).real
        rm = (y[0] * eb / y[1]).real
        return (math.atan2(-rp * sb, 1.0 - rp * cb) / beta,
                math.atan2(rm * sb, 1.0 - rm * cb) / beta)

    def amplitude(d):
        # X[k1] = a p + conj(a) q, a = u + j v: u (p + q) + j v (p - q), real 2 x 2
        p, q = _w(d, n), _w(-2 * k1 - d, n)
        A, B = p + q, p - q
        det = A.real * B.real + A.imag * B.imag
        if det == 0.0:
            return raw[1] / p
        u = (raw[1].real * B.real + raw[1].imag * B.imag) / det
        v = (raw[1].imag * A.real - raw[1].real * A.imag) / det
        return complex(u, v)

    y = raw
    prev = math.nan
    for _ in range(_DRIFT_ITER_MAX):
        dp, dm = sides(y)
        d = 0.5 * (dp + dm)
        if abs(d - prev) <= _DRIFT_ITER_TOL:
            break
        prev = d
        ac = amplitude(d).conjugate()
        y = [raw[i] - ac * _w(-2 * k1 - d - m, n) for i, m in enumerate((-1, 0, 1))]
    delta = (dp if abs(dp) <= abs(dm) else dm) if dp * dm > 0.0 else 0.0
    return delta, amplitude(delta)


def _drift_sine(x: np.ndarray, k1: int) -> tuple[float, np.ndarray]:
    """``(delta_hat, s)``: the offset and the measured fundamental as a sampled sinusoid."""
    delta, a = _drift(x, k1)
    k = np.arange(x.size)
    return delta, 2.0 * (a * np.exp(2j * np.pi * (k1 + delta) * k / x.size)).real


def _check_drift(x, dt, f1, k1, value, name, figure):
    x = _signal(x)
    delta, sine = _drift_sine(x, k1)
    if delta == 0.0:
        return
    leak = figure(_mean_squares(_phasors(sine), x.size))
    if leak > _DRIFT_FLOOR_PCT and leak * leak > _DRIFT_SHARE * value * value:
        n = x.size
        raise DriftError(
            f"the fundamental is at {(k1 + delta) / (n * dt):.6g} Hz, {delta:+.3g} bins of "
            f"{1.0 / (n * dt):.4g} Hz off the window's f1 = {f1:g} Hz: its own leakage makes "
            f"{name} {leak:.3g} % of the {value:.3g} % computed (more than "
            f"{100 * _DRIFT_SHARE:g} % of the distortion power); the window must be whole "
            f"periods of the signal's actual fundamental (hold the speed, or resample on the "
            f"rotor angle)")


def fundamental_frequency(x, dt, f1) -> float:
    """The fundamental's actual frequency in a window of whole periods of ``f1``, Hz.

    Parameters
    ----------
    x : array_like, shape (N,)
        Window holding a whole number of periods of the nominal ``f1``.
    dt : float
        Sample interval, s.
    f1 : float
        Nominal fundamental frequency, Hz (the window's bin ``k1``).

    Returns
    -------
    f1_measured_hz : float
        ``(k1 + delta_hat) / (N dt)``: ``delta_hat`` the offset from bin ``k1`` that both
        neighbours of the fundamental agree on (module docstring), exact for a sinusoid
        within one bin of ``k1``; ``f1`` itself when they do not agree.

    Raises
    ------
    MetricError
        If ``f1`` is not on a bin of the window, or the fundamental is zero.
    """
    s, k1 = _thd_parts(x, dt, f1)
    x = _signal(x)
    delta, _ = _drift(x, k1)
    return float((k1 + delta) / (x.size * _positive(dt, "dt")))


def drift_leakage(x, dt, f1, max_harmonic=50) -> tuple[float, float]:
    """The parts of THD_H and THD_full that the fundamental's own leakage makes, percent.

    Parameters
    ----------
    x, dt, f1, max_harmonic
        As for :func:`thd`.

    Returns
    -------
    leak_h_pct, leak_full_pct : float
        ``THD_H(s)`` and ``THD_full(s)`` of the sinusoid ``s`` at
        :func:`fundamental_frequency` with the fundamental's fitted amplitude and phase,
        on the same window (module docstring); 0 to round-off when the fundamental is on
        its bin.
    """
    h_max = _whole(max_harmonic, "max_harmonic", 2)
    _, k1 = _thd_parts(x, dt, f1)
    x = _signal(x)
    _, sine = _drift_sine(x, k1)
    ms = _mean_squares(_phasors(sine), x.size)
    return _thd_h_of(ms, k1, h_max), _thd_full_of(ms, k1)


# --- errors against a reference -----------------------------------------------------

def rms(x) -> float:
    """Root mean square ``sqrt(mean(x^2))``.

    Parameters
    ----------
    x : array_like, shape (n,)

    Returns
    -------
    float
        In the unit of ``x``.
    """
    x = _signal(x)
    return float(math.sqrt(float(np.mean(x * x))))


def rms_error(x, ref) -> float:
    """RMS of the tracking error ``x - ref``.

    Parameters
    ----------
    x : array_like, shape (n,)
        Signal.
    ref : array_like, shape (n,) or scalar
        Its reference (a constant reference may be given as a scalar).

    Returns
    -------
    float
        ``sqrt(mean((x - ref)^2))``, in the unit of ``x``.
    """
    x = _signal(x)
    r = np.asarray(ref, dtype=float)
    if r.ndim == 0:
        r = np.full_like(x, float(r))
    r = _signal(r, "ref")
    if r.shape != x.shape:
        raise MetricError(f"ref must have the shape of x {x.shape}, got {r.shape}")
    return rms(x - r)


def magnitude_phase_error(x, ref, dt, f1) -> tuple[float, float]:
    """Fundamental magnitude and phase error of a signal against its reference.

    Parameters
    ----------
    x, ref : array_like, shape (N,)
        Signal and reference on the same window, a whole number of periods of ``f1``.
    dt : float
        Sample interval, s.
    f1 : float
        Fundamental frequency, Hz.

    Returns
    -------
    mag_err_pct : float
        ``100 (|X1| - |R1|) / |R1|``.
    phase_err_deg : float
        ``angle(X1) - angle(R1)`` in degrees, wrapped to (-180, 180]; positive when
        ``x`` leads ``ref``.
    """
    x = _signal(x)
    r = _signal(ref, "ref")
    if r.shape != x.shape:
        raise MetricError(f"ref must have the shape of x {x.shape}, got {r.shape}")
    x1 = fundamental(x, dt, f1)
    r1 = fundamental(r, dt, f1)
    if abs(r1) == 0.0:
        raise MetricError(f"ref needs a non-zero fundamental at {f1:g} Hz, got 0")
    mag = 100.0 * (abs(x1) - abs(r1)) / abs(r1)
    d = math.degrees(math.atan2((x1 * r1.conjugate()).imag, (x1 * r1.conjugate()).real))
    d = -((180.0 - d) % 360.0 - 180.0)  # wrap to (-180, 180]
    return float(mag), float(d)


# --- switching ----------------------------------------------------------------------

def _counts(c, name: str) -> np.ndarray:
    a = np.asarray(c)
    if a.ndim != 1 or a.size == 0:
        raise MetricError(f"{name} must be 1-D with one count per device, got shape {a.shape}")
    if a.dtype.kind in "iu":
        return a.astype(np.int64)
    try:
        f = a.astype(float)
    except (TypeError, ValueError):
        raise MetricError(f"{name} must hold integer counts, got dtype {a.dtype}") from None
    if not np.all(np.isfinite(f)) or not np.all(f == np.round(f)):
        raise MetricError(f"{name} must hold integer counts, got {a.tolist()}")
    return f.astype(np.int64)


def switching_frequency(counts_start, counts_end, duration) -> float:
    """Mean event rate per device from event counters, Hz.

    Parameters
    ----------
    counts_start, counts_end : array_like of int, shape (n_devices,)
        Each device's cumulative event counter at the start and at the end of the
        interval (turn-on events for ``fsw_device_hz``, all state changes for
        ``commutations_device_hz``).
    duration : float
        Length of the interval, s.

    Returns
    -------
    float
        ``mean(counts_end - counts_start) / duration``, events per device per second.

    Raises
    ------
    MetricError
        If the shapes differ, counts are not integers, a counter decreases, or
        ``duration <= 0``.
    """
    a = _counts(counts_start, "counts_start")
    b = _counts(counts_end, "counts_end")
    if a.shape != b.shape:
        raise MetricError(
            f"counts_end must have the shape of counts_start {a.shape}, got {b.shape}")
    duration = _positive(duration, "duration")
    d = b - a
    if np.any(d < 0):
        i = int(np.argmax(d < 0))
        raise MetricError(
            f"event counters must not decrease, got device {i}: {a[i]} -> {b[i]}")
    return float(d.mean() / duration)


def leg_switching_frequency(states, duration) -> float:
    """Turn-ons per device per second of two-level legs from their recorded states.

    Parameters
    ----------
    states : array_like, shape (N, n_leg)
        The legs' states (0/1) at the record's rows over the interval, first row at its
        start.
    duration : float
        The interval, s (> 0).

    Returns
    -------
    float
        Hz: the changes of all legs over ``2 n_leg duration`` (module docstring).

    Raises
    ------
    MetricError
        For fewer than 2 rows, NaN states or ``duration <= 0``.
    """
    x = np.asarray(states, dtype=float)
    if x.ndim != 2 or x.shape[0] < 2 or x.shape[1] < 1:
        raise MetricError(f"states must be (rows >= 2, legs >= 1), got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise MetricError("states must be finite")
    duration = _positive(duration, "duration")
    changes = np.count_nonzero(np.diff(x, axis=0), axis=0)
    return float(changes.sum() / (2 * x.shape[1] * duration))


# --- step response ------------------------------------------------------------------

def _step_data(t, y, t_step, final, initial):
    t = _time_axis(t)
    y = np.asarray(y, dtype=float)
    if y.shape != t.shape:
        raise MetricError(f"y must have the shape of t {t.shape}, got {y.shape}")
    t_step = _finite(t_step, "t_step")
    final = _finite(final, "final")
    initial = _finite(initial, "initial")
    step = final - initial
    if step == 0.0:
        raise MetricError(f"final must differ from initial, got both {final:g}")
    after = t >= t_step
    if not np.any(after):
        raise MetricError(
            f"need samples at or after t_step = {t_step:g} s, record ends at {t[-1]:g} s")
    return t[after], y[after], t_step, final, step


def settling_time(t, y, t_step, final, initial, band=0.05) -> float:
    """Settling time of a step response into a band around its final value, s.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, s, strictly increasing.
    y : array_like, shape (n,)
        Response; NaN samples count as outside the band.
    t_step : float
        Time of the step, s.
    final, initial : float
        Target value after the step and value before it (``final != initial``).
    band : float, optional
        Half-width of the band as a fraction of ``|final - initial|`` (default 0.05).

    Returns
    -------
    float
        Time from ``t_step`` after which ``|y - final| <= band |final - initial|``
        holds to the end of the record, the last crossing linearly interpolated
        between samples; 0 if no sample from ``t_step`` on is outside the band;
        ``inf`` if the last sample is outside (the record ends unsettled).
    """
    band = _positive(band, "band")
    t, y, t_step, final, step = _step_data(t, y, t_step, final, initial)
    tol = band * abs(step)
    with np.errstate(invalid="ignore"):
        inside = np.abs(y - final) <= tol  # NaN compares False: outside
    if inside.all():
        return 0.0
    if not inside[-1]:
        return math.inf
    j = int(np.flatnonzero(~inside)[-1])
    t_in = t[j + 1]
    if math.isfinite(y[j]):
        edge = final + math.copysign(tol, y[j] - final)
        # y[j] is outside and y[j+1] inside, so the edge lies between them.
        frac = (y[j] - edge) / (y[j] - y[j + 1])
        t_in = t[j] + frac * (t[j + 1] - t[j])
    return float(max(t_in - t_step, 0.0))


def overshoot(t, y, t_step, final, initial) -> tuple[float, float]:
    """Overshoot of a step response beyond its final value.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, s, strictly increasing.
    y : array_like, shape (n,)
        Response; NaN samples are skipped (they cannot be a peak).
    t_step : float
        Time of the step, s.
    final, initial : float
        Target value after the step and value before it (``final != initial``).

    Returns
    -------
    pct_of_step : float
        Peak excursion beyond ``final`` in the step direction, in % of
        ``|final - initial|``; 0 if ``y`` never passes ``final``.
    pct_of_final : float
        The same excursion in % of ``|final|`` (``inf`` if ``final == 0`` and there is
        an excursion).
    """
    t, y, t_step, final, step = _step_data(t, y, t_step, final, initial)
    finite = np.isfinite(y)
    if not finite.any():
        raise MetricError(f"y has no finite sample at or after t_step = {t_step:g} s")
    d = float(np.max(math.copysign(1.0, step) * (y[finite] - final)))
    if d <= 0.0:
        return 0.0, 0.0
    of_final = math.inf if final == 0.0 else 100.0 * d / abs(final)
    return 100.0 * d / abs(step), of_final
