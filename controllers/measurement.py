"""Imperfect measurement of one scalar signal: additive Gaussian noise, then quantisation.

A controller that is to see realistic sensors (current transducers with noise, an encoder
or ADC with a finite resolution) passes each measured value through a
:class:`Measurement` before it uses it. Reproducible: the noise comes from a seeded
generator of its own, so a run is deterministic given the seed and independent of any
other random number use in the process. Knows nothing of converters, controllers or FMI.

Model (our choice; the papers do not model sensors)::

    y = q * floor((x + n) / q + 1/2)      n ~ N(0, noise_rms^2), q = quantum

``noise_rms = 0`` skips the noise and ``quantum = 0`` skips the quantisation (the value
passes through unchanged when both are 0). The rounding is to the nearest multiple of
``q``, a half going up (``floor(. + 1/2)``) whatever the sign of ``x``: no banker's
rounding, so the quantisation error is uniform in ``(-q/2, q/2]``.

Parameters
----------
========= ============ ======= ==============================================
name      unit         default source
========= ============ ======= ==============================================
noise_rms signal's     0       our choice: standard deviation of the noise
quantum   signal's     0       our choice: resolution (ADC LSB, encoder step)
seed      -            0       our choice: seed of the generator
stream    -            ""      our choice: name of the stream (one per channel)
========= ============ ======= ==============================================

Each ``(seed, stream)`` pair seeds its own :class:`random.Random` (string seeding is
deterministic across processes and Python versions 3.2+), so the current and speed
channels of one controller are independent streams of one ``seed``. ``random.Random``
is used rather than a numpy ``Generator``: a scalar draw is several times cheaper, which
matters at one draw per phase per 12.5 us sample.
"""
from __future__ import annotations

import math
import random

from plants.params import check_range


class Measurement:
    """Additive Gaussian noise then quantisation of a float, reproducible by seed.

    Parameters
    ----------
    noise_rms : float
        Standard deviation of the additive noise, in the signal's unit (>= 0).
    quantum : float
        Quantisation step, in the signal's unit (>= 0; 0 means none).
    seed : int
        Seed of the noise generator.
    stream : str
        Name of the stream, so that several channels of one seed are independent.

    Attributes
    ----------
    active : bool
        False when both ``noise_rms`` and ``quantum`` are 0 (the value passes through).
    """

    def __init__(self, noise_rms=0.0, quantum=0.0, seed=0, stream=""):
        self.noise_rms = noise_rms
        self.quantum = quantum
        self.seed = seed
        self.stream = stream
        self.validate()
        self.reset()

    def validate(self):
        """Check the parameters; keeps the generator's state (a running stream goes on).

        Raises
        ------
        plants.params.ParameterError
            ``noise_rms >= 0``, ``quantum >= 0``.
        """
        self.noise_rms = check_range("noise_rms", self.noise_rms, 0.0)
        self.quantum = check_range("quantum", self.quantum, 0.0)
        self.seed = int(self.seed)
        self.stream = str(self.stream)
        self.active = self.noise_rms > 0.0 or self.quantum > 0.0

    def reset(self):
        """Restart the noise stream from its seed."""
        self._rng = random.Random(f"{self.seed}/{self.stream}")

    def __call__(self, x):
        """The measured value of ``x`` (float)."""
        if not self.active:
            return x
        if self.noise_rms > 0.0:
            x = x + self._rng.gauss(0.0, self.noise_rms)
        q = self.quantum
        if q > 0.0:
            x = q * math.floor(x / q + 0.5)
        return x
