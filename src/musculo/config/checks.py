"""Validation of the numbers a record is built from; each failure names its field.

Plain Python, no numba: the config layer must import quickly and alone.
"""

from __future__ import annotations

import json
import math

import numpy as np

from ..errors import MusculoError, ParameterError

__all__ = [
    "MAX_FORCE_N",
    "MAX_RUNS",
    "SEED_LIMIT",
    "choices",
    "force",
    "four",
    "pair",
    "run_count",
    "scalar",
    "seed",
    "show",
    "whole",
    "whole_periods",
]

#: The most runs (or grid points) one job may hold: a sweep, an atlas, a field map, a tuning.
MAX_RUNS = 1_000_000
#: The largest muscle force (N) a set-up may name: a Hill-type muscle's F0, a
#: controller's gamma, alpha_max and each internal force k_e_i. A hundred times
#: the strongest human muscle, and far from where products of forces overflow;
#: the paper's forces are 125-150 N, and gamma = 1e300 diverges at t = 0.
MAX_FORCE_N = 1e6
#: Seeds are whole numbers in [0, SEED_LIMIT): what every random generator musculo uses accepts.
SEED_LIMIT = 2**32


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
    """Two finite floats as Python floats (the common case, checked without numpy), else None.

    A list or tuple of floats (``np.float64`` is a float too), or an array
    of two float64; they become Python floats, as the way through numpy
    makes them.
    """
    if type(value) in (tuple, list) and len(value) == 2:
        a, b = value
    elif type(value) is np.ndarray and value.shape == (2,) and value.dtype == np.float64:
        a, b = value.tolist()
    else:
        return None
    if isinstance(a, float) and isinstance(b, float) and math.isfinite(a) and math.isfinite(b):
        return (float(a), float(b))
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


def force(name: str, value, *, positive: bool = False, nonnegative: bool = False) -> float:
    """``value`` (N) as a finite float of magnitude at most :data:`MAX_FORCE_N`, or raise naming ``name``.

    Parameters
    ----------
    name : str
        The field's dotted name.
    value : float
        The force, N.
    positive, nonnegative : bool
        Refuse values <= 0 (< 0).

    Returns
    -------
    float

    Raises
    ------
    ParameterError
        Not a finite number, of the wrong sign, or larger than :data:`MAX_FORCE_N`.
    """
    x = scalar(name, value, positive=positive, nonnegative=nonnegative)
    if abs(x) > MAX_FORCE_N:
        raise ParameterError(f"must be at most {MAX_FORCE_N:.0e} N in magnitude, got {x:.6g} N", field=name)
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
    """``value`` (s) as a whole number of control periods of ``period`` s, or raise naming ``name``.

    The counts found are remembered by the numbers (a scenario asks for each
    of its controllers' delays every time it is built); a refusal is not.
    """
    key = (type(value), value, type(period), period, allow_zero)
    try:
        return _WHOLE_PERIODS[key]
    except KeyError:
        pass
    except TypeError:  # a value that is no key (an array) is refused below
        key = None
    n = _whole_periods(name, value, period, allow_zero=allow_zero)
    if key is not None:
        if len(_WHOLE_PERIODS) >= 1024:
            _WHOLE_PERIODS.clear()
        _WHOLE_PERIODS[key] = n
    return n


#: The counts :func:`whole_periods` found, by (type, value, type, period, allow_zero).
_WHOLE_PERIODS: dict = {}


def _whole_periods(name: str, value: float, period: float, *, allow_zero: bool) -> int:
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


def whole(
    name: str | None,
    value,
    *,
    low: int | None = None,
    high: int | None = None,
    error: type[MusculoError] = ParameterError,
) -> int:
    """``value`` as a Python int in [``low``, ``high``], or raise ``error`` naming ``name``.

    Accepts ints and numpy integers, never booleans, and a float only when it
    is a whole number (``1e4``); ``name`` None raises without a field (the
    caller names it).

    >>> whole("samples", 200, low=1), whole("seed", 1e3, low=0)
    (200, 1000)
    """
    if type(value) is int and (low is None or value >= low) and (high is None or value <= high):
        return value
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise error(f"expected a whole number, got {show(value)}", field=name)
    if isinstance(value, (float, np.floating)) and not (math.isfinite(value) and float(value).is_integer()):
        raise error(f"expected a whole number, got {show(value)}", field=name)
    n = int(value)
    if (low is not None and n < low) or (high is not None and n > high):
        if high is None:
            where = f">= {low:,}"
        elif low is None:
            where = f"<= {high:,}"
        else:
            where = f"from {low:,} to {high:,}"
        raise error(f"must be a whole number {where}, got {show(value)}", field=name)
    return n


def seed(name: str | None, value, *, error: type[MusculoError] = ParameterError) -> int:
    """A seed: a whole number in [0, 2**32) (numpy's and pycma's generators take all of these)."""
    if type(value) is int and 0 <= value < SEED_LIMIT:
        return value
    try:
        return whole(name, value, low=0, high=SEED_LIMIT - 1, error=error)
    except MusculoError as exc:
        raise error(
            f"must be a whole number from 0 to 2**32 - 1 ({SEED_LIMIT - 1:,}), got {show(value)}",
            field=exc.field,
        ) from None


def run_count(
    name: str | None,
    count: float,
    what: str,
    *,
    limit: int = MAX_RUNS,
    error: type[MusculoError] = ParameterError,
) -> int:
    """``count`` runs (or points) as an int, or raise naming ``name`` when more than ``limit``.

    Call it with the count computed from the sizes (a product, a float for
    astronomically many), before anything of that size is allocated.

    >>> run_count("grid", 40 * 40, "a 40 x 40 grid")
    1600
    >>> run_count("grid", 2000 * 2000, "a 2000 x 2000 grid")
    Traceback (most recent call last):
    ...
    musculo.errors.ParameterError: grid: a 2000 x 2000 grid would be 4,000,000 runs, more than ...
    """
    if not count <= limit:  # NaN too
        shown = f"{count:,.0f}" if count < 1e12 else f"{count:.3g}"
        raise error(f"{what} would be {shown} runs, more than the limit of {limit:,}", field=name)
    return int(count)
