"""Muscle geometry: lengths, moment arms and their pseudo-inverse (SPEC sec. 3, eq. 4-9).

Each muscle is a straight line between two sites, each fixed to a body; the
moment arms W = -(dq/dtheta)^T come from the site velocities, analytically.
As in :mod:`musculo.physics.kinematics`, the ``_`` functions are compiled
and the public ones validate and call them.
"""

from __future__ import annotations

import numpy as np

from ..config.params import ArmParameters, MuscleGeometry
from ..errors import GeometryError, ParameterError
from ._muscles import force_to_tension_at, muscle_hessians_at, muscles_at, site_positions_rows
from .kinematics import _theta, _trig, jacobian

__all__ = [
    "check_rank",
    "force_to_tension",
    "moment_arm_pinv",
    "moment_arms",
    "muscle_length_hessians",
    "muscle_lengths",
    "null_space_projector",
    "site_positions",
]

# --------------------------------------------------------------------------
# public, validated
# --------------------------------------------------------------------------


def muscle_lengths(arm: ArmParameters, muscles: MuscleGeometry, theta) -> np.ndarray:
    """Muscle lengths q(theta), shape (n,), in m (eq. 4, erratum applied)."""
    return _muscle_terms(arm, muscles, theta)[0]


def moment_arms(arm: ArmParameters, muscles: MuscleGeometry, theta) -> np.ndarray:
    """Moment-arm matrix W(theta) = -(dq/dtheta)^T, shape (2, n), in m (eq. 5-6).

    Joint torque is ``W @ alpha`` for tensions ``alpha`` >= 0 (N).
    """
    return _muscle_terms(arm, muscles, theta)[1]


def _muscle_terms(arm, muscles, theta):
    sites = muscles.packed()
    q = np.empty(sites.shape[0])
    W = np.empty((2, sites.shape[0]))
    muscles_at(arm.packed(), sites, *_trig(_theta(theta)), q, W)
    if not np.all(q > 0):
        j = int(np.argmin(q))
        at = np.round(np.asarray(theta, dtype=float), 6).tolist()
        raise GeometryError(
            f"muscle {muscles.names[j]!r} has zero length at theta={at}: its origin and insertion coincide",
            field="muscles",
        )
    return q, W


def muscle_length_hessians(arm: ArmParameters, muscles: MuscleGeometry, theta) -> np.ndarray:
    """Second derivatives of the muscle lengths, d2q_j/dtheta_k dtheta_l, shape (n, 2, 2), in m/rad^2.

    The derivative of the moment arms: dW[k, j]/dtheta_l = -hess[j, k, l].
    With constant tensions alpha the muscles' joint stiffness is
    -d(W alpha)/dtheta = sum_j alpha_j hess[j].
    """
    th = _theta(theta)
    _muscle_terms(arm, muscles, th)  # refuses a muscle of zero length
    hess = np.empty((len(muscles), 2, 2))
    muscle_hessians_at(arm.packed(), muscles.packed(), *_trig(th), hess)
    return hess


def site_positions(arm: ArmParameters, muscles: MuscleGeometry, theta) -> np.ndarray:
    """World positions of the muscle sites, in m.

    ``theta`` is one posture (2,) or a trajectory (n, 2); returns (m, 4) or
    (n, m, 4) with columns [origin x, origin y, insertion x, insertion y].
    """
    th = np.asarray(theta, dtype=np.float64)
    single = th.ndim == 1
    if single:
        th = _theta(th)[None, :]
    elif th.ndim != 2 or th.shape[1] != 2 or not np.all(np.isfinite(th)):
        raise ParameterError(
            f"expected (2,) or (n, 2) finite angles (rad), got shape {th.shape}", field="theta"
        )
    out = np.empty((th.shape[0], len(muscles), 4))
    site_positions_rows(arm.packed(), muscles.packed(), np.ascontiguousarray(th), out)
    return out[0] if single else out


def moment_arm_pinv(arm: ArmParameters, muscles: MuscleGeometry, theta) -> np.ndarray:
    """Pseudo-inverse W+ = W^T (W W^T)^-1, shape (n, 2), in 1/m (eq. 7)."""
    W = moment_arms(arm, muscles, theta)
    check_rank(W, theta)
    return W.T @ np.linalg.inv(W @ W.T)


def null_space_projector(arm: ArmParameters, muscles: MuscleGeometry, theta) -> np.ndarray:
    """Projector I - W+ W onto the internal forces (the null space of W), (n, n)."""
    W = moment_arms(arm, muscles, theta)
    check_rank(W, theta)
    return np.eye(W.shape[1]) - W.T @ np.linalg.solve(W @ W.T, W)


def force_to_tension(arm: ArmParameters, muscles: MuscleGeometry, theta) -> np.ndarray:
    """J_hat(theta) = W+ J^T, shape (n, 2): end-point force (N) to tensions (N) (eq. 8-9)."""
    th = _theta(theta)
    W = moment_arms(arm, muscles, th)
    check_rank(W, th)
    out = np.empty((W.shape[1], 2))
    force_to_tension_at(W, jacobian(arm, th), out)
    return out


def check_rank(W, theta) -> None:
    """Raise GeometryError when the moment-arm matrix W (2, n) is singular at theta."""
    s = np.linalg.svd(W, compute_uv=False)
    if s[-1] <= 1e-9 * max(s[0], 1e-300):
        at = np.round(np.asarray(theta, dtype=float), 6).tolist()
        raise GeometryError(
            f"moment-arm matrix W is singular at theta={at}: "
            "the muscles cannot produce every joint torque there",
            field="muscles",
        )
