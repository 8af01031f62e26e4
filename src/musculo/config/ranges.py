"""One grammar for the values of a swept or charted key, as the command line writes them.

Three forms, each read one way only:

* ``A..B/N``: N evenly spaced values from A to B, both ends included
  (``0..1/5`` is 0, 0.25, 0.5, 0.75, 1; the values of numpy's ``linspace``);
* ``A..B+S``: from A in steps of S up to B, B included when it falls on a
  step (within 1e-9 of a step: ``0..0.3+0.1`` is 0, 0.1, 0.2, 0.3);
* ``v1,v2,...``: the values as listed (for a sweep's ``--grid`` any JSON
  values, so ``[1.5,1.0],[1.7,0.95]`` is two pairs).

The colon form ``A:B:X`` of earlier versions (X a step for ``--grid``, a
count for ``--chart``) is refused in one line that gives the two new forms,
so that no text is read in two ways. A range's size is known from A, B and
N or S, and bounded before any value is made. Every refusal is a
:class:`~musculo.errors.ScenarioError` naming the field (the option).

Plain Python: no numba, nothing compiled.

>>> parse_values("0..1/5", "--chart")
[0.0, 0.25, 0.5, 0.75, 1.0]
>>> parse_values("100..200+50", "--grid")
[100.0, 150.0, 200.0]
>>> parse_axis("estimate.mass=[1.5,1.0],[1.7,0.95]", "--grid", items="json")
('estimate.mass', [[1.5, 1.0], [1.7, 0.95]])
>>> parse_values("100:200:50", "--grid", old="step")
Traceback (most recent call last):
...
musculo.errors.ScenarioError: --grid: '100:200:50': A:B:X is no longer read; write 100..200+50 (a step) \
or 100..200/3 (a count)
"""

from __future__ import annotations

import json
import math

from ..errors import ScenarioError
from .checks import MAX_RUNS

__all__ = ["FORMS", "RANGE_TOLERANCE", "parse_axis", "parse_values"]

#: The forms, as help texts quote them.
FORMS = "A..B/N (N values from A to B, both included), A..B+S (from A in steps of S up to B) or v1,v2,..."
#: How close to a step B may fall and still be included, in steps.
RANGE_TOLERANCE = 1e-9
#: Digits a stepped value is rounded to, so that 0.1 + 0.2 is written 0.3.
_STEP_DIGITS = 10


def _number(text: str, what: str, whole: str, field: str | None) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ScenarioError(
            f"{whole!r}: {what} must be a number, got {text.strip()!r}", field=field
        ) from None
    if not math.isfinite(value):
        raise ScenarioError(f"{whole!r}: {what} must be a finite number, got {text.strip()!r}", field=field)
    return value


def _bound(count: float, whole: str, limit: int, field: str | None) -> int:
    """Refuse more than ``limit`` values, before any is made."""
    if not count <= limit:  # NaN too
        shown = (
            f"{count:,.0f}"
            if count < 1e12
            else f"{count:.3g}"
            if math.isfinite(count)
            else "unboundedly many"
        )
        raise ScenarioError(
            f"{whole!r} would be {shown} values, more than the limit of {limit:,}", field=field
        )
    return int(count)


def _step_separator(rest: str) -> int:
    """Where the ``+`` before S stands in ``B+S`` (not the sign of an exponent), or -1."""
    for i in range(len(rest) - 1, 0, -1):
        if rest[i] == "+" and rest[i - 1] not in "eE":
            return i
    return -1


def _colon(text: str, shown: str, field: str | None, old: str | None) -> ScenarioError:
    """The refusal of an old ``A:B:X``, giving the new forms (the same values, where they can be said)."""
    parts = [p.strip() for p in text.split(":")]
    a, b, x = (parts + ["", "", ""])[:3] if len(parts) == 3 else ("A", "B", "X")
    try:
        lo, hi, n = float(a), float(b), float(x)
        ok = all(map(math.isfinite, (lo, hi, n))) and n > 0
    except ValueError:
        ok = False
    if ok and old == "step" and hi > lo:
        count = math.floor((hi - lo) / n + RANGE_TOLERANCE) + 1
        forms = f"{a}..{b}+{x} (a step)" + (f" or {a}..{b}/{count} (a count)" if 2 <= count < 1e12 else "")
    elif ok and old == "count" and n == int(n) and n >= 2:
        forms = f"{a}..{b}/{int(n)} (a count) or {a}..{b}+{(hi - lo) / (n - 1):.10g} (a step)"
    else:
        forms = ""
    return ScenarioError(
        f"{shown!r}: A:B:X is no longer read; write "
        + (forms or "A..B+S (from A in steps of S up to B) or A..B/N (N values from A to B)"),
        field=field,
    )


def _range(text: str, a_text: str, rest: str, field: str | None, limit: int) -> list[float]:
    if "/" in rest:
        b_text, _, n_text = rest.rpartition("/")
        a = _number(a_text, "A", text, field)
        b = _number(b_text, "B", text, field)
        n = _number(n_text, "N", text, field)
        if n != int(n) or n < 1:
            raise ScenarioError(
                f"{text!r}: N must be a whole number >= 1, got {n_text.strip()!r}", field=field
            )
        n = _bound(n, text, limit, field)
        if n == 1:
            if a != b:
                raise ScenarioError(
                    f"{text!r}: one value cannot include both ends; write {a_text.strip()}", field=field
                )
            return [a]
        step = (b - a) / (n - 1)
        values = [i * step + a for i in range(n)]  # as numpy's linspace: i * step + A, the last one B
        values[-1] = b
        return values
    at = _step_separator(rest)
    if at < 0:
        raise ScenarioError(f"{text!r}: a range is A..B/N or A..B+S", field=field)
    a = _number(a_text, "A", text, field)
    b = _number(rest[:at], "B", text, field)
    s = _number(rest[at + 1 :], "S", text, field)
    if not s > 0:
        raise ScenarioError(f"{text!r}: the step S must be > 0", field=field)
    if b < a:
        raise ScenarioError(f"{text!r}: A..B+S needs B >= A (A..B/N counts down)", field=field)
    steps = (b - a) / s + RANGE_TOLERANCE
    _bound(math.floor(steps) + 1.0 if math.isfinite(steps) else steps, text, limit, field)
    return [round(a + i * s, _STEP_DIGITS) for i in range(math.floor(steps) + 1)]


def parse_values(
    text: str,
    field: str | None,
    *,
    limit: int = MAX_RUNS,
    items: str = "numbers",
    old: str | None = None,
) -> list:
    """The values a text of the grammar names: ``A..B/N``, ``A..B+S`` or ``v1,v2,...``.

    Parameters
    ----------
    text : str
        The values as typed.
    field : str or None
        The option the text was given to (``"--grid"``), named by every error.
    limit : int
        The most values; a range's size is checked before any value is made.
    items : {"numbers", "json"}
        What a list holds: finite numbers (floats), or any JSON values (a
        sweep's overrides: ``[1.5,1.0],[1.7,0.95]``, whole numbers kept whole).
    old : {"step", "count"}, optional
        What X meant in the refused ``A:B:X`` of this option, so that the
        refusal gives the new forms of the same values.

    Returns
    -------
    list
        The values in order: floats from a range, as listed from a list.

    Raises
    ------
    ScenarioError
        Naming ``field``: an empty or malformed text, a value that is not a
        finite number, a range whose size exceeds ``limit``, ``A:B:X``.
    """
    return _values(str(text), str(text), field, limit, items, old)


def _values(text: str, shown: str, field: str | None, limit: int, items: str, old: str | None) -> list:
    """:func:`parse_values` of ``text``; errors quote ``shown`` (the whole option)."""
    body = text.strip()
    if not body:
        raise ScenarioError(f"expected values: {FORMS}, got {shown!r}", field=field)
    literal = body.startswith(("[", "{", '"'))
    if ":" in body and not literal:
        raise _colon(body, shown, field, old)
    a_text, dots, rest = body.partition("..")
    if dots and not literal:
        return _range(shown, a_text, rest, field, limit)
    if items == "json":
        try:
            values = json.loads(f"[{body}]")
        except (json.JSONDecodeError, RecursionError):
            raise ScenarioError(
                f"{shown!r}: expected comma-separated numbers or [a,b] pairs, A..B/N or A..B+S", field=field
            ) from None
    else:
        values = [_number(part, "each value", shown, field) for part in body.split(",") if part.strip()]
    if not values:
        raise ScenarioError(f"expected values: {FORMS}, got {shown!r}", field=field)
    _bound(len(values), shown, limit, field)
    return values


def parse_axis(
    text: str,
    field: str | None,
    *,
    limit: int = MAX_RUNS,
    items: str = "numbers",
    old: str | None = None,
) -> tuple[str, list]:
    """``KEY=VALUES`` as ``(key, values)``: a dotted key, then values of :func:`parse_values`.

    Parameters
    ----------
    text : str
        ``KEY=VALUES`` as typed, e.g. ``controller.delay=0..0.6/13``.
    field, limit, items, old
        As for :func:`parse_values`.

    Returns
    -------
    (str, list)
        The key and its values.

    Raises
    ------
    ScenarioError
        Naming ``field``, as :func:`parse_values`; also a text without ``=``
        or without a key.
    """
    key, sep, rhs = str(text).partition("=")
    key = key.strip()
    if not sep or not key or not rhs.strip():
        raise ScenarioError(
            f"expected KEY=VALUES, e.g. controller.delay=0..0.6+0.05, got {text!r}", field=field
        )
    return key, _values(rhs, str(text), field, limit, items, old)
