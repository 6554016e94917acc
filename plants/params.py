"""Parameter validation shared by every plant and controller core.

A core checks its physical parameters with :func:`check_range`; the FMU wrappers turn the
:class:`ParameterError` into an FMI error status at ``exitInitializationMode`` with the
message as the FMU's log, so the user reads which parameter is wrong and what range is
accepted. Knows nothing of FMI.
"""
from __future__ import annotations

import math


class ParameterError(ValueError):
    """A physical parameter outside its accepted range."""

    def __init__(self, name: str, value: float, accepted: str, unit: str = ""):
        self.name = name
        self.value = value
        self.accepted = accepted
        u = f" {unit}" if unit else ""
        super().__init__(f"parameter {name} = {value!r}{u} is outside the accepted range {accepted}{u}")


def check_range(name: str, value: float, lo: float = -math.inf, hi: float = math.inf,
                unit: str = "", lo_open: bool = False, hi_open: bool = False) -> float:
    """Return ``float(value)`` or raise :class:`ParameterError` naming the range.

    ``lo_open``/``hi_open`` exclude the bound itself (``R > 0`` is ``lo=0, lo_open=True``).
    NaN is always rejected.
    """
    v = float(value)
    below = v <= lo if lo_open else v < lo
    above = v >= hi if hi_open else v > hi
    if math.isnan(v) or below or above:
        left = "(" if lo_open or lo == -math.inf else "["
        right = ")" if hi_open or hi == math.inf else "]"
        raise ParameterError(name, value, f"{left}{lo:g}, {hi:g}{right}", unit)
    return v


def check_whole(name: str, value, lo: int = 1) -> int:
    """Return ``int(value)`` for a whole number ``>= lo`` (pole pairs, cells, horizons),
    or raise :class:`ParameterError` naming it."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and v >= lo and v == int(v)):
        raise ParameterError(name, value, "{" + f"{lo}, {lo + 1}, {lo + 2}, ..." + "}")
    return int(v)
