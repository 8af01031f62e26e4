"""Hill-type muscles: MuJoCo's muscle model (SPEC sec. 4b).

The force-length, force-velocity and passive curves and the activation
dynamics are those of MuJoCo's ``mju_muscleGain``, ``mju_muscleBias`` and
``mju_muscleDynamics`` (without smoothing), written with the same arithmetic
so that the two agree to rounding: each division by a constant is a product
with its reciprocal, computed once per run, except the normalisation of the
length, which is the correctly rounded quotient itself
(:func:`musculo.physics._hill.quotient`).
Per muscle j the parameters are one row of a packed (m, :data:`N_PACKED`)
array (:func:`hill_parameters`): the parameters :data:`HILL_COLUMNS` and the
constants derived from them (:func:`complete`).

* L0 = (hi - lo) / (r1 - r0), L = r0 + (len - lo) / L0, V = vel / (L0 vmax);
* tension = F0 (FL(L) FV(V) act + FP(L)) in N, pulling;
* d act/dt = (ctrl - act) / tau, tau = tau_act (0.5 + 1.5 act) if ctrl > act,
  else tau_deact / (0.5 + 1.5 act) (act clamped to [0, 1] in tau).

The activations are part of the plant's state:
:func:`musculo.physics._hill.hill_step` is the classical RK4 step of the
state [theta, dtheta, act] with the commands held, each activation clamped
to [0, 1] after the step as MuJoCo does with ``actlimited``. As elsewhere in
:mod:`musculo.physics` the compiled core is a private module
(:mod:`musculo.physics._hill`, which also defines the packed layout) and the
functions here validate and call it.
"""

from __future__ import annotations

import warnings
from functools import lru_cache

import numpy as np

from ..config.hill_params import HillMuscles
from ..config.params import ArmParameters, MuscleGeometry
from ..errors import ParameterError, SetupWarning
from ._hill import (
    DERIVED_COLUMNS,
    HI,
    HILL_COLUMNS,
    INVERSE,
    LO,
    N_HILL,
    N_PACKED,
    PROPORTIONAL,
    R0,
    R1,
    commands_rows,
    complete,
    curves_rows,
    length_extremes,
    length_range_grid,
    rates_rows,
)

__all__ = [
    "DERIVED_COLUMNS",
    "HILL_COLUMNS",
    "N_HILL",
    "N_PACKED",
    "complete",
    "activation_rate",
    "check_length_range",
    "default_length_range",
    "hill_parameters",
    "muscle_curves",
    "muscle_tension",
    "muscle_command",
    "muscle_slopes",
]

#: A muscle leaves its length range when it goes beyond it by more than this
#: share of the range's width: the default range is the extreme of a 181 x 181
#: grid, which the lengths between its points pass by some 1e-5 of the width.
LENGTH_RANGE_SLACK = 1e-3

# --------------------------------------------------------------------------
# public, validated
# --------------------------------------------------------------------------


@lru_cache(maxsize=64)
def _cached_range(arm_bytes: bytes, sites_bytes: bytes, m: int) -> np.ndarray:
    out = np.empty((m, 2))
    length_range_grid(np.frombuffer(arm_bytes), np.frombuffer(sites_bytes).reshape(m, 6), 181, out)
    out.setflags(write=False)
    return out


def default_length_range(arm: ArmParameters, muscles: MuscleGeometry) -> np.ndarray:
    """(m, 2) min and max length of each muscle (m) over theta1, theta2 in [0, pi].

    The grid has 181 x 181 postures, end points included (SPEC sec. 4b).
    """
    sites = muscles.packed()
    return _cached_range(arm.packed().tobytes(), sites.tobytes(), sites.shape[0]).copy()


def hill_parameters(hill: HillMuscles, arm: ArmParameters, muscles: MuscleGeometry) -> np.ndarray:
    """The packed (m, N_PACKED) parameters of every muscle, as the kernel reads them.

    Columns :data:`HILL_COLUMNS`, then :data:`DERIVED_COLUMNS`
    (:func:`complete`). A length range not given is :func:`default_length_range`.

    Raises
    ------
    ParameterError
        (field ``muscles.hill.lengthrange``) for a given length range that
        none of the muscle's lengths over theta1, theta2 in [0, pi] reaches.
    """
    m = len(muscles)
    out = np.empty((m, N_HILL))
    reach = default_length_range(arm, muscles)
    ranges = reach if hill.lengthrange is None else np.array(hill.lengthrange)
    for j in range(m):
        (lo, hi), (shortest, longest) = ranges[j], reach[j]
        if hi < shortest or lo > longest:
            raise ParameterError(
                f"[{lo:g}, {hi:g}] m for muscle {muscles.names[j]!r}, which is {shortest:.4g} to "
                f"{longest:.4g} m long over theta1, theta2 in [0, pi]: the arm never brings it into "
                "its length range",
                field="muscles.hill.lengthrange",
            )
    for j, row in enumerate(hill.per_muscle(m)):
        out[j] = row
        out[j, LO], out[j, HI] = ranges[j]
    return complete(out)


def check_length_range(params, arm: ArmParameters, muscles: MuscleGeometry, theta) -> None:
    """Warn when the muscles, at the postures ``theta`` (n, 2) in rad, leave their length ranges.

    ``params`` are the packed parameters the run used (:func:`hill_parameters`).
    Outside [lo, hi] a muscle's normalised length leaves the range (r0, r1)
    its curves are placed on; its force is still MuJoCo's, but the set-up
    no longer means what the table says (and no desired tension need be
    infeasible there). Checked after a run, from its recorded postures: one
    pass of the muscle geometry over the samples (the kernel's own
    geometry), about a millisecond for 10 s at 1 ms; a check before the run
    would need the joint path, which only the run gives.

    Warns
    -----
    SetupWarning
        (field ``muscles.hill.lengthrange``) naming the muscle that goes
        furthest beyond its range by more than LENGTH_RANGE_SLACK of its
        width, the lengths it took and the range, and how many others did.
    """
    p = _params(params)
    th = np.ascontiguousarray(theta, dtype=np.float64)
    if th.ndim != 2 or th.shape[1] != 2 or th.shape[0] == 0:
        raise ParameterError(f"expected shape (n, 2), got {th.shape}", field="theta")
    th = th[np.all(np.isfinite(th), axis=1)]
    if not len(th):
        return
    sites = muscles.packed()
    if sites.shape[0] != p.shape[0]:
        raise ParameterError(f"{p.shape[0]} muscles' parameters for {sites.shape[0]} muscles", field="params")
    seen = np.empty((sites.shape[0], 2))
    length_extremes(arm.packed(), sites, th, seen)
    lo, hi = p[:, LO], p[:, HI]
    beyond = np.maximum(lo - seen[:, 0], seen[:, 1] - hi) / (hi - lo)
    out = np.flatnonzero(beyond > LENGTH_RANGE_SLACK)
    if not len(out):
        return
    j = int(out[np.argmax(beyond[out])])
    others = f" (and {len(out) - 1} other muscle{'s' if len(out) > 2 else ''})" if len(out) > 1 else ""
    warnings.warn(
        SetupWarning(
            f"muscle {muscles.names[j]!r} is {seen[j, 0]:.4g} to {seen[j, 1]:.4g} m long over the run, "
            f"outside its length range [{lo[j]:.4g}, {hi[j]:.4g}] m{others}: there its normalised length "
            f"leaves [{p[j, R0]:g}, {p[j, R1]:g}], where the curves are placed",
            field="muscles.hill.lengthrange",
        ),
        stacklevel=4,  # the code that built the Result of the run
    )


def _vector(name, value, m):
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(m, float(arr))
    if arr.shape != (m,) or not np.all(np.isfinite(arr)):
        raise ParameterError(f"expected {m} finite numbers, got {value!r}", field=name)
    return np.ascontiguousarray(arr)


def _params(params) -> np.ndarray:
    p = np.ascontiguousarray(params, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] not in (N_HILL, N_PACKED):
        raise ParameterError(
            f"expected shape (m, {N_HILL}) or (m, {N_PACKED}), got {p.shape}", field="params"
        )
    return complete(p)


def muscle_curves(params, length, velocity) -> tuple[np.ndarray, np.ndarray]:
    """(F0 FL FV, F0 FP) of every muscle at its length (m) and velocity (m/s), in N.

    ``params`` is a packed (m, N_HILL) array from :func:`hill_parameters`.
    """
    p = _params(params)
    m = p.shape[0]
    out = np.empty((m, 2))
    curves_rows(p, _vector("length", length, m), _vector("velocity", velocity, m), out)
    return out[:, 0].copy(), out[:, 1].copy()


def muscle_tension(params, length, velocity, activation) -> np.ndarray:
    """Tension F0 (FL(L) FV(V) act + FP(L)) of every muscle, in N (>= 0, pulling)."""
    p = _params(params)
    act = _vector("activation", activation, p.shape[0])
    active, passive = muscle_curves(p, length, velocity)
    return active * act + passive


def activation_rate(params, ctrl, activation) -> np.ndarray:
    """d act/dt of every muscle (1/s) for commands ``ctrl`` and activations ``activation``."""
    p = _params(params)
    m = p.shape[0]
    out = np.empty(m)
    rates_rows(p, _vector("ctrl", ctrl, m), _vector("activation", activation, m), out)
    return out


def muscle_command(params, desired, length, velocity, mapping: str = "inverse") -> np.ndarray:
    """The commands in [0, 1] the controller sends for desired tensions (N) (SPEC sec. 4b)."""
    if mapping not in ("inverse", "proportional"):
        raise ParameterError(f"must be 'inverse' or 'proportional', got {mapping!r}", field="mapping")
    p = _params(params)
    m = p.shape[0]
    active, passive = muscle_curves(p, length, velocity)
    out = np.empty(m)
    mode = INVERSE if mapping == "inverse" else PROPORTIONAL
    commands_rows(p, mode, _vector("desired", desired, m), active, passive, out)
    return out


def muscle_slopes(params, length) -> tuple[np.ndarray, np.ndarray]:
    """d(F0 FL)/d len and d(F0 FP)/d len of every muscle at its length (m), at rest: N/m.

    The derivatives of the force-length and passive curves of
    :func:`muscle_curves` (piecewise quadratic in the normalised length L,
    so their slopes are piecewise linear), divided by L0 = dlen/dL. At a
    knot the slope of the segment the curves evaluate there is taken.
    """
    from ._hill import F0, FPMAX, KA, KB, KL0, LMAX, LMIN

    p = _params(params)
    m = p.shape[0]
    lengths = _vector("length", length, m)
    active = np.empty(m)
    passive = np.empty(m)
    for j in range(m):
        r = p[j]
        L = r[3] + (lengths[j] - r[LO]) / r[KL0]  # R0 + (len - lo) / L0, as muscle_curves
        lmin, a, b, lmax = r[LMIN], r[KA], r[KB], r[LMAX]
        if L <= 1.0:
            dp = 0.0
            if L < lmin:
                da = 0.0
            elif L <= a:
                da = (L - lmin) / (a - lmin) ** 2
            else:
                da = (1.0 - L) / (1.0 - a) ** 2
        elif L <= b:
            x = (L - 1.0) / (b - 1.0)
            da = -x / (b - 1.0)
            dp = r[FPMAX] * x / (b - 1.0)
        else:
            dp = r[FPMAX] / (b - 1.0)
            da = -(lmax - L) / (lmax - b) ** 2 if L <= lmax else 0.0
        active[j] = r[F0] * da / r[KL0]
        passive[j] = r[F0] * dp / r[KL0]
    return active, passive
