"""Muscle geometry: lengths, moment arms and their pseudo-inverse (SPEC sec. 3, eq. 4-9).

Each muscle is a straight line between two sites, each fixed to a body; the
moment arms W = -(dq/dtheta)^T come from the site velocities, analytically.
As in :mod:`musculo.physics.kinematics`, the ``_`` functions are compiled
and the public ones validate and call them.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit
from ..config.params import ArmParameters, MuscleGeometry
from ..errors import GeometryError, ParameterError
from .kinematics import L1, _theta, _trig, jacobian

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

# ``_muscles`` runs in every RK4 stage and is inlined into its callers.


@jit(inline="always")
def _site(body, lx, ly, c1, s1, c12, s12, ex, ey):
    """World position of a site and its derivatives with respect to theta.

    ``(lx, ly)`` is the site in the frame of ``body`` (0 world, 1 link 1,
    2 link 2), ``(ex, ey)`` the elbow. Returns (x, y, dx/dth1, dy/dth1,
    dx/dth2, dy/dth2) in m and m/rad.
    """
    if body == 0.0:
        return lx, ly, 0.0, 0.0, 0.0, 0.0
    if body == 1.0:
        wx = c1 * lx - s1 * ly
        wy = s1 * lx + c1 * ly
        return wx, wy, -wy, wx, 0.0, 0.0
    rx = c12 * lx - s12 * ly
    ry = s12 * lx + c12 * ly
    wx = ex + rx
    wy = ey + ry
    return wx, wy, -wy, wx, -ry, rx


@jit(inline="always")
def _muscles(arm, sites, c1, s1, c12, s12, q, W):
    """Muscle lengths q (eq. 4) and moment arms W = -(dq/dtheta)^T (eq. 5).

    Each site's world position and its derivative with respect to theta come
    from the body it is fixed to (:func:`_site`); dq_j/dtheta is the unit
    vector along the muscle dotted with the relative site velocity. Writes
    ``q`` (n,) in m and ``W`` (2, n) in m.
    """
    ex = arm[L1] * c1
    ey = arm[L1] * s1
    for j in range(sites.shape[0]):
        px, py, a1x, a1y, a2x, a2y = _site(sites[j, 0], sites[j, 1], sites[j, 2], c1, s1, c12, s12, ex, ey)
        qx, qy, b1x, b1y, b2x, b2y = _site(sites[j, 3], sites[j, 4], sites[j, 5], c1, s1, c12, s12, ex, ey)
        # vector insertion -> origin and its derivative (origin minus insertion)
        dx = px - qx
        dy = py - qy
        length = math.sqrt(dx * dx + dy * dy)
        q[j] = length
        W[0, j] = -(dx * (a1x - b1x) + dy * (a1y - b1y)) / length
        W[1, j] = -(dx * (a2x - b2x) + dy * (a2y - b2y)) / length


@jit(inline="always")
def _site_curvature(body, lx, ly, c1, s1, c12, s12, ex, ey):
    """Second derivatives of a site's world position with respect to theta.

    Arguments as for :func:`_site`; returns (d2x/dth1^2, d2y/dth1^2,
    d2x/dth1dth2, d2y/dth1dth2, d2x/dth2^2, d2y/dth2^2) in m/rad^2. A site
    on link 1 turns with theta1 about the shoulder; one on link 2 turns with
    theta1 + theta2 about the elbow, which itself turns with theta1.
    """
    if body == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if body == 1.0:
        wx = c1 * lx - s1 * ly
        wy = s1 * lx + c1 * ly
        return -wx, -wy, 0.0, 0.0, 0.0, 0.0
    rx = c12 * lx - s12 * ly
    ry = s12 * lx + c12 * ly
    return -(ex + rx), -(ey + ry), -rx, -ry, -rx, -ry


@jit
def _muscle_hessians(arm, sites, c1, s1, c12, s12, hess):
    """Second derivatives of the muscle lengths, d2q_j/dtheta_k dtheta_l, into (n, 2, 2) ``hess``.

    With d = origin - insertion, q = |d| and d_k = dd/dtheta_k:
    d2q/dtheta_k dtheta_l = (d_k . d_l + d . d_kl) / q - (d . d_k)(d . d_l) / q^3.
    The joint stiffness of constant tensions alpha is sum_j alpha_j hess[j]
    (plus the gravity term), since tau = W alpha = -sum_j alpha_j dq_j/dtheta.
    Units: m/rad^2.
    """
    ex = arm[L1] * c1
    ey = arm[L1] * s1
    for j in range(sites.shape[0]):
        px, py, a1x, a1y, a2x, a2y = _site(sites[j, 0], sites[j, 1], sites[j, 2], c1, s1, c12, s12, ex, ey)
        qx, qy, b1x, b1y, b2x, b2y = _site(sites[j, 3], sites[j, 4], sites[j, 5], c1, s1, c12, s12, ex, ey)
        pa = _site_curvature(sites[j, 0], sites[j, 1], sites[j, 2], c1, s1, c12, s12, ex, ey)
        pb = _site_curvature(sites[j, 3], sites[j, 4], sites[j, 5], c1, s1, c12, s12, ex, ey)
        dx = px - qx
        dy = py - qy
        d1x = a1x - b1x
        d1y = a1y - b1y
        d2x = a2x - b2x
        d2y = a2y - b2y
        q = math.sqrt(dx * dx + dy * dy)
        g1 = dx * d1x + dy * d1y
        g2 = dx * d2x + dy * d2y
        q3 = q * q * q
        h11 = (d1x * d1x + d1y * d1y + dx * (pa[0] - pb[0]) + dy * (pa[1] - pb[1])) / q - g1 * g1 / q3
        h12 = (d1x * d2x + d1y * d2y + dx * (pa[2] - pb[2]) + dy * (pa[3] - pb[3])) / q - g1 * g2 / q3
        h22 = (d2x * d2x + d2y * d2y + dx * (pa[4] - pb[4]) + dy * (pa[5] - pb[5])) / q - g2 * g2 / q3
        hess[j, 0, 0] = h11
        hess[j, 0, 1] = h12
        hess[j, 1, 0] = h12
        hess[j, 1, 1] = h22


@jit
def _site_positions(arm, sites, theta, out):
    """World positions of every muscle's origin and insertion, for each posture.

    ``theta`` (n, 2) rad; writes ``out`` (n, m, 4) = [ox, oy, ix, iy] in m.
    """
    for i in range(theta.shape[0]):
        c1 = math.cos(theta[i, 0])
        s1 = math.sin(theta[i, 0])
        c12 = math.cos(theta[i, 0] + theta[i, 1])
        s12 = math.sin(theta[i, 0] + theta[i, 1])
        ex = arm[L1] * c1
        ey = arm[L1] * s1
        for j in range(sites.shape[0]):
            for end in range(2):
                k = 3 * end
                p = _site(sites[j, k], sites[j, k + 1], sites[j, k + 2], c1, s1, c12, s12, ex, ey)
                out[i, j, 2 * end] = p[0]
                out[i, j, 2 * end + 1] = p[1]


@jit(_nrt=False)
def _force_to_tension(W, Jm, Jhat):
    """J_hat = W+ J^T with W+ = W^T (W W^T)^-1 (eq. 7-9); writes (n, 2) ``Jhat``.

    Returns det(W W^T) so the caller can detect a singular posture.
    """
    n = W.shape[1]
    a00 = 0.0
    a01 = 0.0
    a11 = 0.0
    for j in range(n):
        a00 += W[0, j] * W[0, j]
        a01 += W[0, j] * W[1, j]
        a11 += W[1, j] * W[1, j]
    det = a00 * a11 - a01 * a01
    inv00 = a11 / det
    inv01 = -a01 / det
    inv11 = a00 / det
    # M = (W W^T)^-1 J^T
    m00 = inv00 * Jm[0, 0] + inv01 * Jm[0, 1]
    m01 = inv00 * Jm[1, 0] + inv01 * Jm[1, 1]
    m10 = inv01 * Jm[0, 0] + inv11 * Jm[0, 1]
    m11 = inv01 * Jm[1, 0] + inv11 * Jm[1, 1]
    for j in range(n):
        Jhat[j, 0] = W[0, j] * m00 + W[1, j] * m10
        Jhat[j, 1] = W[0, j] * m01 + W[1, j] * m11
    return det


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
    _muscles(arm.packed(), sites, *_trig(_theta(theta)), q, W)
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
    _muscle_hessians(arm.packed(), muscles.packed(), *_trig(th), hess)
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
    _site_positions(arm.packed(), muscles.packed(), np.ascontiguousarray(th), out)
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
    _force_to_tension(W, jacobian(arm, th), out)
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
