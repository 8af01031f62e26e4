"""Validation of the numbers a record is built from; each failure names its field.

Plain Python, no numba: the config layer must import quickly and alone.
"""

from __future__ import annotations

import json
import math

import numpy as np

from ..errors import ParameterError

__all__ = ["choices", "four", "pair", "scalar", "show", "whole_periods"]


def _toml(value) -> str:
    """``value`` written as in a TOML file: booleans, double-quoted strings, arrays for tuples too."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, (np.integer, np.floating)):
        value = value.item()
    return repr(value)


def show(value, limit: int = 60) -> str:
    """``value`` as a message shows it: as a TOML file writes it, on one line, at most ``limit`` characters.

    Tuples are arrays, strings double-quoted, booleans ``true``/``false``: what the user typed.
    """
    text = " ".join(_toml(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def choices(options) -> str:
    """The allowed strings as a file writes them: ``"scale", "clip" or "none"``."""
    quoted = [_toml(str(o)) for o in options]
    return quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " or " + quoted[-1]


def _not_number(v) -> bool:
    """True for what must not pass as a number: text (numbers must not be quoted) and booleans."""
    return isinstance(v, (str, bytes, bool, np.bool_))


def _has_text(value) -> bool:
    """True for text or a boolean, or a sequence holding one (``true`` is not 1.0 m)."""
    if _not_number(value):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "bUSO" and any(_not_number(v) for v in value.ravel().tolist())
    return isinstance(value, (list, tuple)) and any(_not_number(v) for v in value)


def _plain_pair(value):
    """Two finite Python floats (the common case, checked without numpy), else None."""
    if type(value) in (tuple, list) and len(value) == 2:
        a, b = value
        if type(a) is float and type(b) is float and math.isfinite(a) and math.isfinite(b):
            return (a, b)
    return None


def pair(name: str, value, *, positive: bool = False, nonnegative: bool = False):
    """Return ``value`` as a tuple of two finite floats, or raise naming ``name``."""
    fast = _plain_pair(value)
    if fast is not None and (fast[0] > 0 and fast[1] > 0 if positive else True):
        if not nonnegative or (fast[0] >= 0 and fast[1] >= 0):
            return fast
    if _has_text(value):
        raise ParameterError(f"expected two numbers, got {show(value)}", field=name)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"expected two numbers, got {show(value)}", field=name) from None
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
    if (
        type(value) is float
        and math.isfinite(value)
        and (value > 0 or not positive)
        and (value >= 0 or not nonnegative)
    ):
        return value
    if _has_text(value):
        raise ParameterError(f"expected a number, got {show(value)}", field=name)
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"expected a number, got {show(value)}", field=name) from None
    if isinstance(value, bool) or not math.isfinite(x):
        raise ParameterError(f"expected a finite number, got {show(value)}", field=name)
    if positive and x <= 0:
        raise ParameterError(f"must be > 0, got {x}", field=name)
    if nonnegative and x < 0:
        raise ParameterError(f"must be >= 0, got {x}", field=name)
    return x


def four(name: str, value) -> tuple[float, float, float, float]:
    """One number or four (the paper's offsets of one kind, in m) as four floats."""
    if type(value) is float and math.isfinite(value):
        return (value, value, value, value)
    if (
        type(value) in (tuple, list)
        and len(value) == 4
        and all(type(v) is float and math.isfinite(v) for v in value)
    ):
        return tuple(value)
    if _has_text(value):
        raise ParameterError(
            f"expected a number or 4 numbers (m), got {show(value)}", field=f"muscles.{name}"
        )
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(
            f"expected a number or 4 numbers (m), got {show(value)}", field=f"muscles.{name}"
        ) from None
    if arr.shape == ():
        arr = np.broadcast_to(arr, (4,))
    if arr.shape != (4,):
        raise ParameterError(f"expected a number or 4 numbers, got {show(value)}", field=f"muscles.{name}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError("values must be finite", field=f"muscles.{name}")
    return tuple(float(a) for a in arr)


def whole_periods(name: str, value: float, period: float, *, allow_zero: bool) -> int:
    """``value`` (s) as a whole number of control periods of ``period`` s, or raise naming ``name``."""
    ratio = value / period
    if not math.isfinite(ratio) or abs(ratio) > 2.0**53:
        raise ParameterError(
            f"{show(value)} s is too many control periods of {period!r} s (sim.control_period)", field=name
        )
    n = round(ratio)
    if abs(n * period - value) > 1e-9 * max(1.0, abs(value)) or (n == 0 and not allow_zero):
        raise ParameterError(
            f"{show(value)} s is not a whole number of control periods (sim.control_period = {period!r} s)",
            field=name,
        )
    return int(n)
