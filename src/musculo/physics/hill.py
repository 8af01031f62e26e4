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

from functools import lru_cache

import numpy as np

from ..config.hill import HillMuscles
from ..config.params import ArmParameters, MuscleGeometry
from ..errors import ParameterError
from ._hill import (
    DERIVED_COLUMNS,
    HI,
    HILL_COLUMNS,
    INVERSE,
    LO,
    N_HILL,
    N_PACKED,
    PROPORTIONAL,
    commands_rows,
    complete,
    curves_rows,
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
    "default_length_range",
    "hill_parameters",
    "muscle_curves",
    "muscle_tension",
    "muscle_command",
    "muscle_slopes",
]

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
    """
    m = len(muscles)
    out = np.empty((m, N_HILL))
    ranges = default_length_range(arm, muscles) if hill.lengthrange is None else np.array(hill.lengthrange)
    for j, row in enumerate(hill.per_muscle(m)):
        out[j] = row
        out[j, LO], out[j, HI] = ranges[j]
    return complete(out)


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
