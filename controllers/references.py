"""Reference generators for the current controllers.

Time is always an argument: nothing here reads a clock. Knows nothing of plants or FMI.

:class:`SineRef3` is a balanced three-phase sinusoid (positive sequence)::

    theta(t) = theta0 + 2 pi f (t - t0)
    i_a*(t) = A sin(theta)
    i_b*(t) = A sin(theta - 2 pi/3)
    i_c*(t) = A sin(theta + 2 pi/3)

and its amplitude-invariant alpha-beta vector (:func:`plants.frames.clarke_amplitude` of
the above)::

    i_alpha* = A sin(theta),   i_beta* = -A cos(theta)

The amplitude ``A`` may change at any time (a step of the reference is intended). The
frequency may change during a run with the phase continuous at the instant of change:
:meth:`SineRef3.set_frequency` takes that instant and re-anchors ``(t0, theta0)`` there.
"""
from __future__ import annotations

import math

from plants.params import check_range

_TWO_PI = 2.0 * math.pi
_TWO_PI_3 = _TWO_PI / 3.0
_SIN_120 = math.sqrt(3.0) / 2.0


class SineRef3:
    """Balanced three-phase sinusoidal reference with phase-continuous frequency changes.

    Parameters
    ----------
    amplitude : float
        Peak phase value ``A`` (A for a current reference). Plain attribute.
    frequency : float
        ``f``, Hz (>= 0). Read-only attribute: change it with :meth:`set_frequency`.
    phase : float
        ``theta(0)``, rad.

    Notes
    -----
    The anchor ``(t0, theta0)`` starts at ``(0, phase)``. Evaluating at ``t < t0`` (after a
    frequency change) extrapolates with the new frequency; callers evaluate forward.
    """

    def __init__(self, amplitude, frequency, phase=0.0):
        self.amplitude = float(amplitude)
        self._f = check_range("frequency", frequency, 0.0, unit="Hz")
        self._w = _TWO_PI * self._f
        self._t0 = 0.0
        self._theta0 = float(phase)

    @property
    def frequency(self):
        """Frequency ``f``, Hz (set with :meth:`set_frequency`)."""
        return self._f

    def set_frequency(self, frequency, t):
        """Change the frequency at time ``t`` keeping ``theta`` continuous there.

        Parameters
        ----------
        frequency : float
            New frequency, Hz (>= 0).
        t : float
            Instant of the change, s.

        Raises
        ------
        plants.params.ParameterError
            For a negative or NaN frequency.
        """
        f = check_range("frequency", frequency, 0.0, unit="Hz")
        # Wrapping keeps theta0 small, so long runs do not lose phase resolution.
        self._theta0 = math.fmod(self.theta(t), _TWO_PI)
        self._t0 = float(t)
        self._f = f
        self._w = _TWO_PI * f

    def theta(self, t):
        """Phase angle ``theta(t)`` of phase a, rad."""
        return self._theta0 + self._w * (t - self._t0)

    def abc(self, t):
        """Phase references at time ``t``.

        Returns
        -------
        a, b, c : float
        """
        th = self._theta0 + self._w * (t - self._t0)
        A = self.amplitude
        s = math.sin(th)
        c = math.cos(th)
        # sin(th -+ 2pi/3) by the addition theorem: two trig calls instead of three.
        return A * s, A * (-0.5 * s - _SIN_120 * c), A * (-0.5 * s + _SIN_120 * c)

    def alpha_beta(self, t):
        """Amplitude-invariant alpha-beta reference at time ``t``.

        Returns
        -------
        alpha, beta : float
            ``A sin(theta)``, ``-A cos(theta)``.
        """
        th = self._theta0 + self._w * (t - self._t0)
        A = self.amplitude
        return A * math.sin(th), -A * math.cos(th)
