"""Units of scenario variables: ``--set Ts=100us`` is ``--set Ts=100e-6`` when ``Ts`` is in s.

A config declares a variable's unit in its ``[units]`` table (``Ts = "s"``); a value given with
a suffix is converted to that unit. SI prefixes (n, u or µ, m, k, M) are powers of ten applied
in decimal arithmetic, so ``100us`` gives the float nearest 100e-6, as ``100e-6`` does: the
same :class:`~cosim.engine.config.Config`, the same ticks. ``rpm`` (for rad/s) and ``deg``
(for rad) are float factors, 2 pi / 60 and pi / 180. A suffix of another dimension, or an
unknown one, is a ``ValueError`` the config loader turns into a ConfigError. Plain numbers
are SI (the declared unit).

The units are the ones our FMUs declare (``fmus._slave``): s, Hz, A, V, Ohm, H, F, W, Wb,
N.m, rad, rad/s, kg.m2, N.m.s/rad, N.m/rad and 1 (dimensionless).
"""
from __future__ import annotations

import math
import re
from decimal import Decimal, DecimalException

_PREFIXES = {"n": -9, "u": -6, "µ": -6, "μ": -6, "m": -3, "": 0, "k": 3, "M": 6}   # µ: micro sign; μ: Greek mu
_PREFIXED = ("s", "Hz", "A", "V", "Ohm", "H", "F", "W", "Wb", "N.m")
#: declared unit -> {suffix: factor to the declared unit} (Decimal: exact; float: not)
SUFFIXES: dict[str, dict[str, Decimal | float]] = {
    u: {p + u: Decimal(10) ** e for p, e in _PREFIXES.items()} for u in _PREFIXED}
SUFFIXES["Ohm"].update({p + "Ω": Decimal(10) ** e for p, e in _PREFIXES.items()})
SUFFIXES["N.m"].update({p + "Nm": Decimal(10) ** e for p, e in _PREFIXES.items()})
SUFFIXES["rad/s"] = {"rad/s": Decimal(1), "rpm": 2 * math.pi / 60}
SUFFIXES["rad"] = {"rad": Decimal(1), "deg": math.pi / 180}
for _u in ("kg.m2", "N.m.s/rad", "N.m/rad", "1"):
    SUFFIXES[_u] = {_u: Decimal(1)} if _u != "1" else {}
UNITS = tuple(SUFFIXES)

_QUANTITY = re.compile(r"\s*([+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)\s*([^0-9\s.+-].*?)\s*")


def split(text: str) -> tuple[str, str] | None:
    """``"100us"`` -> ``("100", "us")``; None if ``text`` is not a number with a suffix."""
    m = _QUANTITY.fullmatch(text)
    return (m.group(1), m.group(2)) if m else None


def convert(number: str, suffix: str, unit: str) -> float:
    """``number`` in ``suffix`` as a float in ``unit``; ValueError naming what fits."""
    table = SUFFIXES[unit]
    if suffix in table:
        factor = table[suffix]
        try:
            value = float(Decimal(number) * factor) if isinstance(factor, Decimal) else float(number) * factor
        except (DecimalException, OverflowError):
            value = math.inf
        if not math.isfinite(value):
            raise ValueError(f"{number}{suffix} overflows (beyond the largest float, 1.8e308 {unit})")
        return value
    others = [u for u, t in SUFFIXES.items() if suffix in t]
    fits = ", ".join(k for k in table if not k.startswith("μ")) or "none: a plain number"   # one micro in the list
    if others:
        raise ValueError(f"{suffix} is a unit of {others[0]}, not of {unit} (write {fits})")
    raise ValueError(f"unknown unit {suffix!r} (in {unit}, write {fits})")
