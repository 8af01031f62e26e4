"""Validation of the numbers a record is built from; each failure names its field.

Plain Python, no numba: the config layer must import quickly and alone.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError

__all__ = ["four", "pair", "scalar", "whole_periods"]


def _has_text(value) -> bool:
    """True for a string or bytes, or a sequence holding one: numbers must not be quoted."""
    if isinstance(value, (str, bytes)):
        return True
    return isinstance(value, (list, tuple)) and any(isinstance(v, (str, bytes)) for v in value)


def pair(name: str, value, *, positive: bool = False, nonnegative: bool = False):
    """Return ``value`` as a tuple of two finite floats, or raise naming ``name``."""
    if _has_text(value):
        raise ParameterError(f"expected two numbers, got {value!r}", field=name)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"expected two numbers, got {value!r}", field=name) from None
    if arr.shape != (2,):
        raise ParameterError(f"expected two numbers, got shape {arr.shape}", field=name)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"values must be finite, got {arr.tolist()}", field=name)
    if positive and np.any(arr <= 0):
        raise ParameterError(f"values must be > 0, got {arr.tolist()}", field=name)
    if nonnegative and np.any(arr < 0):
        raise ParameterError(f"values must be >= 0, got {arr.tolist()}", field=name)
    return (float(arr[0]), float(arr[1]))


def scalar(name: str, value, *, positive: bool = False, nonnegative: bool = False) -> float:
    """Return ``value`` as a finite float, or raise naming ``name``."""
    if _has_text(value):
        raise ParameterError(f"expected a number, got {value!r}", field=name)
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"expected a number, got {value!r}", field=name) from None
    if isinstance(value, bool) or not math.isfinite(x):
        raise ParameterError(f"expected a finite number, got {value!r}", field=name)
    if positive and x <= 0:
        raise ParameterError(f"must be > 0, got {x}", field=name)
    if nonnegative and x < 0:
        raise ParameterError(f"must be >= 0, got {x}", field=name)
    return x


def four(name: str, value) -> tuple[float, float, float, float]:
    """One number or four (the paper's offsets of one kind, in m) as four floats."""
    if _has_text(value):
        raise ParameterError(f"expected a number or 4 numbers (m), got {value!r}", field=f"muscles.{name}")
    arr = np.broadcast_to(np.asarray(value, dtype=float), (4,)) if np.ndim(value) == 0 else None
    if arr is None:
        arr = np.asarray(value, dtype=float)
        if arr.shape != (4,):
            raise ParameterError(f"expected a number or 4 numbers, got {value!r}", field=f"muscles.{name}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError("values must be finite", field=f"muscles.{name}")
    return tuple(float(a) for a in arr)


def whole_periods(name: str, value: float, period: float, *, allow_zero: bool) -> int:
    """``value`` (s) as a whole number of control periods of ``period`` s, or raise naming ``name``."""
    n = round(value / period)
    if abs(n * period - value) > 1e-9 * max(1.0, abs(value)) or (n == 0 and not allow_zero):
        raise ParameterError(
            f"{value!r} s is not a whole number of control periods (sim.control_period = {period!r} s)",
            field=name,
        )
    return int(n)
