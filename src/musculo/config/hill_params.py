"""Hill-type muscle parameters: the ``[muscles.hill]`` table (SPEC sec. 4b).

A scenario with a :class:`HillMuscles` record drives every muscle through
MuJoCo's muscle model instead of as an ideal tension source. Plain Python:
the curves themselves are in :mod:`musculo.physics.hill`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .checks import MAX_FORCE_N, _has_text, show

__all__ = ["ACTIVATIONS", "KEYS", "MAX_FORCE", "MAX_FORCE_FACTOR", "HillMuscles", "muscle_problem"]

#: How the controller turns desired tensions into muscle commands.
ACTIVATIONS = ("inverse", "proportional")
#: The parameters of one Hill-type muscle, as the ``[muscles.hill]`` table names them.
KEYS = ("force", "lengthrange", "range", "lmin", "lmax", "vmax", "fpmax", "fvmax", "timeconst")
#: The largest peak isometric force F0 (N) a muscle may have: the bound of every
#: force of a set-up (:data:`musculo.config.checks.MAX_FORCE_N`).
MAX_FORCE = MAX_FORCE_N
#: ``fpmax`` and ``fvmax`` scale F0 (the passive force at lmax, the force at high
#: lengthening speed): at most this many F0.
MAX_FORCE_FACTOR = 100.0


def muscle_problem(*, step: float | None = None, **values) -> tuple[str, str] | None:
    """What makes one muscle's Hill parameters describe no muscle: ``(key, problem)``, or None.

    The one check of Hill-type muscle parameters, for a ``[muscles.hill]``
    table (:class:`HillMuscles`) and a MuJoCo model's muscle actuators
    (:mod:`musculo.mujoco.model_checks`) alike. ``values`` are any of :data:`KEYS`
    for one muscle (SPEC sec. 4b): ``force`` F0 (N), ``lengthrange`` (lo, hi)
    (m), ``range`` (r0, r1), ``lmin``, ``lmax``, ``vmax`` (L0/s), ``fpmax``,
    ``fvmax`` (F0) and ``timeconst`` (tau_act, tau_deact) (s). ``range`` is
    checked against ``lmin`` and ``lmax`` when they are given too, and the
    time constants against ``step``, the integration step (s), when given.

    Refused: F0 <= 0 or above :data:`MAX_FORCE`; a length range or a range
    that is not increasing or holds a length <= 0; lmin outside [0, 1),
    lmax <= 1; vmax <= 0; fpmax outside [0, MAX_FORCE_FACTOR], fvmax outside
    [1, MAX_FORCE_FACTOR]; a range wholly at or below lmin or at or above
    lmax (the force-length curve is zero over all of it: the muscle could
    never pull actively); a time constant <= 0 or shorter than the
    integration step (the activation's rate reaches 2 / tau, and its RK4 step
    is stable only for steps up to 2.79 / (2 / tau) = 1.39 tau: the bound
    keeps a margin).
    """
    v = values

    def bad(key, problem):
        return key, problem

    if "force" in v and not 0 < v["force"] <= MAX_FORCE:
        return bad("force", f"must be > 0 and at most {MAX_FORCE:g} N (F0), got {v['force']:g}")
    if "lengthrange" in v:
        lo, hi = v["lengthrange"]
        if not 0 < lo < hi:
            return bad(
                "lengthrange", f"each [lo, hi] needs 0 < lo < hi (muscle lengths, m), got [{lo:g}, {hi:g}]"
            )
    if "range" in v:
        r0, r1 = v["range"]
        if not 0 < r0 < r1:
            return bad("range", f"needs 0 < r0 < r1 (normalised lengths), got [{r0:g}, {r1:g}]")
    if "lmin" in v and not 0 <= v["lmin"] < 1:
        return bad("lmin", f"must be >= 0 and < 1, got {v['lmin']:g}")
    if "lmax" in v and not v["lmax"] > 1:
        return bad("lmax", f"must be > 1, got {v['lmax']:g}")
    if "vmax" in v and not v["vmax"] > 0:
        return bad("vmax", f"must be > 0 (optimal lengths per second), got {v['vmax']:g}")
    if "fpmax" in v and not 0 <= v["fpmax"] <= MAX_FORCE_FACTOR:
        return bad("fpmax", f"must be >= 0 and at most {MAX_FORCE_FACTOR:g} (F0), got {v['fpmax']:g}")
    if "fvmax" in v and not 1 <= v["fvmax"] <= MAX_FORCE_FACTOR:
        return bad("fvmax", f"must be >= 1 and at most {MAX_FORCE_FACTOR:g} (F0), got {v['fvmax']:g}")
    if "range" in v:
        r0, r1 = v["range"]
        if "lmax" in v and r0 >= v["lmax"]:
            return bad(
                "range",
                f"[{r0:g}, {r1:g}] lies at or beyond lmax = {v['lmax']:g}, where the force-length curve "
                "is zero: the muscle could never pull actively",
            )
        if "lmin" in v and r1 <= v["lmin"]:
            return bad(
                "range",
                f"[{r0:g}, {r1:g}] lies at or below lmin = {v['lmin']:g}, where the force-length curve "
                "is zero: the muscle could never pull actively",
            )
    if "timeconst" in v:
        ta, td = v["timeconst"]
        if not (ta > 0 and td > 0):
            return bad("timeconst", f"must be > 0 (s), got [{ta:g}, {td:g}]")
        if step is not None and min(ta, td) < step:
            return bad(
                "timeconst",
                f"[{ta:g}, {td:g}] s: a time constant shorter than the integration step ({step:g} s, "
                "sim.control_period / sim.substeps) is more than the step can follow (the activation's "
                "RK4 step is unstable beyond 1.39 time constants); raise sim.substeps",
            )
    return None


def _numbers(name: str, value, *, width: int):
    """One value (width 1: a number; 2: a pair) or one per muscle, as a float tuple (or tuples)."""
    what = "a number" if width == 1 else "two numbers"
    if _has_text(value) or (isinstance(value, (list, tuple)) and any(_has_text(v) for v in value)):
        raise ParameterError(f"expected {what} or one per muscle, got {show(value)}", field=name)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"expected {what} or one per muscle, got {show(value)}", field=name) from None
    if isinstance(value, bool) or not np.all(np.isfinite(arr)):
        raise ParameterError(f"values must be finite, got {show(value)}", field=name)
    single = arr.ndim == (0 if width == 1 else 1)
    if width == 2 and arr.shape[-1:] != (2,):
        raise ParameterError(f"expected {what} or one pair per muscle, got {show(value)}", field=name)
    if not single and arr.ndim != (1 if width == 1 else 2):
        raise ParameterError(f"expected {what} or one per muscle, got {show(value)}", field=name)
    if single:
        return float(arr) if width == 1 else (float(arr[0]), float(arr[1]))
    if width == 1:
        return tuple(float(a) for a in arr)
    return tuple((float(a), float(b)) for a, b in arr)


def _width(key: str) -> int:
    """1 for the fields holding a number per muscle, 2 for those holding a pair."""
    return 2 if key in ("lengthrange", "range", "timeconst") else 1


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
        Peak isometric force F0, N (0 < F0 <= :data:`MAX_FORCE`).
    lengthrange : list of (lo, hi) or None
        Each muscle's length range, m (0 < lo < hi); ``None``: its minimum
        and maximum length over theta1, theta2 in [0, pi] (181 x 181 grid).
        It must overlap the lengths the muscle takes there; a run whose
        muscles leave it is warned about (:func:`musculo.physics.hill.check_length_range`).
    range : (float, float)
        Normalised lengths (r0, r1) that ``lengthrange`` maps to
        (dimensionless, 0 < r0 < r1, not wholly outside (lmin, lmax)).
    lmin, lmax : float
        Normalised lengths where the force-length curve falls to zero
        (0 <= lmin < 1 < lmax).
    vmax : float
        Shortening velocity at which the force vanishes, in optimal lengths L0
        per second (> 0).
    fpmax : float
        Passive force at lmax, in units of F0 (0 to :data:`MAX_FORCE_FACTOR`).
    fvmax : float
        Force at high lengthening velocity, in units of F0 (1 to :data:`MAX_FORCE_FACTOR`).
    timeconst : (float, float)
        Activation and deactivation time constants (tau_act, tau_deact), s
        (> 0, and in a scenario at least the integration step).

    Every check is :func:`muscle_problem`'s, the same a MuJoCo model's
    muscle actuators pass.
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
                    f"expected one [lo, hi] pair per muscle (m), got {show(self.lengthrange)}",
                    field="muscles.hill.lengthrange",
                )
            set_(self, "lengthrange", lr)

        # each value alone here; range against lmin and lmax, per muscle, once the count is known (check)
        for key in KEYS:
            value = getattr(self, key)
            if value is None:
                continue
            for one in _each(value, _width(key)):
                found = muscle_problem(**{key: one})
                if found:
                    raise ParameterError(found[1], field=f"muscles.hill.{found[0]}")
        counts = {
            len(_each(getattr(self, key), _width(key))) for key in KEYS if getattr(self, key) is not None
        }
        if len(counts - {1}) <= 1:  # else the scenario names the list of the wrong length (check_count)
            self.check(max(counts))

    def check_count(self, m: int) -> None:
        """Raise naming the field when a per-muscle list does not hold ``m`` entries."""
        for key in KEYS:
            width = _width(key)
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

    def check(self, m: int, *, step: float | None = None) -> None:
        """Raise naming the field unless these parameters describe ``m`` muscles (:func:`muscle_problem`).

        The per-muscle lists must hold one value or ``m``; each muscle's
        range is checked against its lmin and lmax, and, with ``step``, the
        integration step (s), its time constants against the step.
        """
        self.check_count(m)
        for row in self.per_muscle(m):
            pairs = (row[0], (row[1], row[2]), (row[3], row[4]), *row[5:10], (row[10], row[11]))
            values = dict(zip(KEYS, pairs, strict=True))
            if self.lengthrange is None:
                del values["lengthrange"]
            found = muscle_problem(step=step, **values)
            if found:
                raise ParameterError(found[1], field=f"muscles.hill.{found[0]}")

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
