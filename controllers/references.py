"""Reference generators for the current controllers.

Time is always an argument: nothing here reads a clock. Knows nothing of plant models or FMI.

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


class SineReferenceParameters:
    """Mixin: the tunable ``I_ref`` (peak, A) and ``f_ref`` (Hz) of a controller that owns a
    :class:`SineRef3`-like ``self.reference``.

    ``I_ref`` takes effect at once. A new ``f_ref`` is held as pending and applied at the
    controller's next sample (:meth:`_apply_pending_frequency` at its ``t_k``), with the
    reference phase continuous there: an FMU sets parameters between steps, so the next
    sample instant is the instant of the change. The controller's ``validate()`` calls
    :meth:`_check_reference_parameters`.
    """

    _f_pending = None

    @property
    def I_ref(self):
        """Peak of the current reference, A (takes effect immediately)."""
        return self.reference.amplitude

    @I_ref.setter
    def I_ref(self, value):
        self.reference.amplitude = value

    @property
    def f_ref(self):
        """Frequency of the current reference, Hz (takes effect at the next sample)."""
        return self.reference.frequency if self._f_pending is None else self._f_pending

    @f_ref.setter
    def f_ref(self, value):
        self._f_pending = value

    def _check_reference_parameters(self):
        self.reference.amplitude = check_range("I_ref", self.I_ref, 0.0, unit="A")
        if self._f_pending is not None:
            self._f_pending = check_range("f_ref", self._f_pending, 0.0, unit="Hz")

    def _apply_pending_frequency(self, t) -> bool:
        """Apply a pending ``f_ref`` at ``t``; True if there was one."""
        if self._f_pending is None:
            return False
        self.reference.set_frequency(self._f_pending, t)
        self._f_pending = None
        return True
