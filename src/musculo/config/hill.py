"""Hill-type muscle parameters: the ``[muscles.hill]`` table (SPEC sec. 4b).

A scenario with a :class:`HillMuscles` record drives every muscle through
MuJoCo's muscle model instead of as an ideal tension source. Plain Python:
the curves themselves are in :mod:`musculo.physics.hill`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .checks import _has_text

__all__ = ["ACTIVATIONS", "HillMuscles"]

#: How the controller turns desired tensions into muscle commands.
ACTIVATIONS = ("inverse", "proportional")


def _numbers(name: str, value, *, width: int):
    """One value (width 1: a number; 2: a pair) or one per muscle, as a float tuple (or tuples)."""
    what = "a number" if width == 1 else "two numbers"
    if _has_text(value) or (isinstance(value, (list, tuple)) and any(_has_text(v) for v in value)):
        raise ParameterError(f"expected {what} or one per muscle, got {value!r}", field=name)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"expected {what} or one per muscle, got {value!r}", field=name) from None
    if isinstance(value, bool) or not np.all(np.isfinite(arr)):
        raise ParameterError(f"values must be finite, got {value!r}", field=name)
    single = arr.ndim == (0 if width == 1 else 1)
    if width == 2 and arr.shape[-1:] != (2,):
        raise ParameterError(f"expected {what} or one pair per muscle, got {value!r}", field=name)
    if not single and arr.ndim != (1 if width == 1 else 2):
        raise ParameterError(f"expected {what} or one per muscle, got {value!r}", field=name)
    if single:
        return float(arr) if width == 1 else (float(arr[0]), float(arr[1]))
    if width == 1:
        return tuple(float(a) for a in arr)
    return tuple((float(a), float(b)) for a, b in arr)


def _each(value, width: int):
    """The values of a field as a list (a single value repeated is the caller's job)."""
    if width == 1:
        return [value] if isinstance(value, float) else list(value)
    return [value] if isinstance(value[0], float) else list(value)


@dataclass(frozen=True)
class HillMuscles:
    """MuJoCo's muscle model for every muscle (SPEC sec. 4b); each field one value or one per muscle.

    Attributes
    ----------
    force : float
        Peak isometric force F0, N (> 0).
    lengthrange : list of (lo, hi) or None
        Each muscle's length range, m (lo < hi); ``None``: its minimum and
        maximum length over theta1, theta2 in [0, pi] (181 x 181 grid).
    range : (float, float)
        Normalised lengths (r0, r1) that ``lengthrange`` maps to
        (dimensionless, r0 < r1).
    lmin, lmax : float
        Normalised lengths where the force-length curve falls to zero
        (lmin < 1 < lmax).
    vmax : float
        Shortening velocity at which the force vanishes, in optimal lengths L0
        per second (> 0).
    fpmax : float
        Passive force at lmax, in units of F0 (>= 0).
    fvmax : float
        Force at high lengthening velocity, in units of F0 (>= 1).
    timeconst : (float, float)
        Activation and deactivation time constants (tau_act, tau_deact), s (> 0).
    """

    force: float | tuple[float, ...] = 500.0
    lengthrange: tuple[tuple[float, float], ...] | None = None
    range: tuple[float, float] | tuple[tuple[float, float], ...] = (0.75, 1.05)
    lmin: float | tuple[float, ...] = 0.5
    lmax: float | tuple[float, ...] = 1.6
    vmax: float | tuple[float, ...] = 1.5
    fpmax: float | tuple[float, ...] = 1.3
    fvmax: float | tuple[float, ...] = 1.2
    timeconst: tuple[float, float] | tuple[tuple[float, float], ...] = (0.01, 0.04)

    def __post_init__(self):
        set_ = object.__setattr__
        for key in ("force", "lmin", "lmax", "vmax", "fpmax", "fvmax"):
            set_(self, key, _numbers(f"muscles.hill.{key}", getattr(self, key), width=1))
        for key in ("range", "timeconst"):
            set_(self, key, _numbers(f"muscles.hill.{key}", getattr(self, key), width=2))
        if self.lengthrange is not None:
            lr = _numbers("muscles.hill.lengthrange", self.lengthrange, width=2)
            if isinstance(lr[0], float):
                raise ParameterError(
                    f"expected one [lo, hi] pair per muscle (m), got {self.lengthrange!r}",
                    field="muscles.hill.lengthrange",
                )
            set_(self, "lengthrange", lr)

        def check(key, ok, problem):
            for v in _each(getattr(self, key), 1):
                if not ok(v):
                    raise ParameterError(f"{problem}, got {v}", field=f"muscles.hill.{key}")

        check("force", lambda v: v > 0, "must be > 0 (N)")
        check("lmin", lambda v: v < 1, "must be < 1")
        check("lmax", lambda v: v > 1, "must be > 1")
        check("vmax", lambda v: v > 0, "must be > 0")
        check("fpmax", lambda v: v >= 0, "must be >= 0")
        check("fvmax", lambda v: v >= 1, "must be >= 1")
        for lo, hi in _each(self.range, 2):
            if not lo < hi:
                raise ParameterError(f"must be increasing, got [{lo}, {hi}]", field="muscles.hill.range")
        for ta, td in _each(self.timeconst, 2):
            if not (ta > 0 and td > 0):
                raise ParameterError(f"must be > 0 (s), got [{ta}, {td}]", field="muscles.hill.timeconst")
        for lo, hi in self.lengthrange or ():
            if not lo < hi:
                raise ParameterError(
                    f"each [lo, hi] needs lo < hi (m), got [{lo}, {hi}]", field="muscles.hill.lengthrange"
                )

    def check_count(self, m: int) -> None:
        """Raise naming the field when a per-muscle list does not hold ``m`` entries."""
        for key, width in (
            ("force", 1),
            ("lengthrange", 2),
            ("range", 2),
            ("lmin", 1),
            ("lmax", 1),
            ("vmax", 1),
            ("fpmax", 1),
            ("fvmax", 1),
            ("timeconst", 2),
        ):
            value = getattr(self, key)
            if value is None:
                continue
            values = _each(value, width)
            allowed = {m} if key == "lengthrange" else {1, m}
            if len(values) not in allowed:
                raise ParameterError(
                    f"expected {'' if key == 'lengthrange' else 'one value or '}{m} (one per muscle), "
                    f"got {len(values)}",
                    field=f"muscles.hill.{key}",
                )

    def per_muscle(self, m: int) -> list[list[float]]:
        """Rows [F0, lo, hi, r0, r1, lmin, lmax, vmax, fpmax, fvmax, tau_act, tau_deact].

        ``lo`` and ``hi`` are NaN when ``lengthrange`` is not given.
        """
        self.check_count(m)

        def at(key, width, j):
            values = _each(getattr(self, key), width)
            return values[0] if len(values) == 1 else values[j]

        rows = []
        for j in range(m):
            lo, hi = self.lengthrange[j] if self.lengthrange is not None else (float("nan"),) * 2
            r0, r1 = at("range", 2, j)
            ta, td = at("timeconst", 2, j)
            rows.append(
                [
                    at("force", 1, j),
                    lo,
                    hi,
                    r0,
                    r1,
                    at("lmin", 1, j),
                    at("lmax", 1, j),
                    at("vmax", 1, j),
                    at("fpmax", 1, j),
                    at("fvmax", 1, j),
                    ta,
                    td,
                ]
            )
        return rows

    def to_dict(self) -> dict:
        """The record as the ``[muscles.hill]`` table (lists, ``lengthrange`` left out when None)."""

        def plain(v):
            if isinstance(v, tuple):
                return [plain(x) for x in v]
            return v

        out = {
            key: plain(getattr(self, key))
            for key in (
                "force",
                "lengthrange",
                "range",
                "lmin",
                "lmax",
                "vmax",
                "fpmax",
                "fvmax",
                "timeconst",
            )
        }
        if out["lengthrange"] is None:
            del out["lengthrange"]
        return out
