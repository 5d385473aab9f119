"""Validation of law and design parameters: a number, finite, > 0, >= 0.

Each helper returns the value as a float or raises :class:`viip.errors.ParameterError`
naming the parameter (its label), the value and what is allowed, with the unit.
"""

from __future__ import annotations

import math

from ..errors import ParameterError


def number(label: str, value, unit: str) -> float:
    """``value`` as a float (NaN and inf pass: the other helpers decide)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{label}: got {value!r}; must be a finite number ({unit})") from None
    return x


def _fmt(x: float, unit: str) -> str:
    return f"{x!r} {unit}".rstrip()


def finite(label: str, value, unit: str) -> float:
    x = number(label, value, unit)
    if not math.isfinite(x):
        raise ParameterError(f"{label}: got {_fmt(x, unit)}; must be finite")
    return x


def positive(label: str, value, unit: str) -> float:
    x = number(label, value, unit)
    if not (math.isfinite(x) and x > 0.0):
        raise ParameterError(f"{label}: got {_fmt(x, unit)}; must be finite and > 0")
    return x


def nonnegative(label: str, value, unit: str) -> float:
    x = number(label, value, unit)
    if not (math.isfinite(x) and x >= 0.0):
        raise ParameterError(f"{label}: got {_fmt(x, unit)}; must be finite and >= 0")
    return x
