"""Arm and muscle geometry: pure functions of the posture theta.

The functions prefixed ``_`` are compiled (numba) and work on the packed
arrays of :class:`~musculo.params.ArmParameters` and
:class:`~musculo.params.MuscleGeometry`; the closed-loop kernel calls them
directly. The public functions below them take the dataclasses, check their
input and call the same compiled code: there is one copy of the physics.

Frames (SPEC sec. 1): world frame at the shoulder, x horizontal, y up;
theta1 from +x, theta2 relative to link 1, counter-clockwise positive.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit
from .params import ArmParameters, MuscleGeometry, ParameterError, _pair

__all__ = [
    "GeometryError",
    "end_point",
    "jacobian",
    "inverse_kinematics",
    "end_point_record",
    "muscle_lengths",
    "site_positions",
    "moment_arms",
    "moment_arm_pinv",
    "null_space_projector",
    "force_to_tension",
]

# Indices into ArmParameters.packed().
L1, L2, M1, M2, LG1, LG2, I1, I2, B1, B2, G = range(11)


class GeometryError(ValueError):
    """A posture or target the model cannot use (out of reach, singular)."""


# --------------------------------------------------------------------------
# compiled core
# --------------------------------------------------------------------------
# Speed (none of this changes the arithmetic): ``_muscles`` runs in every RK4
# stage and is inlined into its callers; the others run once per control
# sample and allocate nothing, so they are compiled without numba's reference
# counting (``_nrt=False``, as numba does for its own helpers), which would
# otherwise count references on every array at every call.


@jit(_nrt=False)
def _end_point(arm, c1, s1, c12, s12, out):
    """End-point position (eq. 1) from the link angles' cosines and sines."""
    out[0] = arm[L1] * c1 + arm[L2] * c12
    out[1] = arm[L1] * s1 + arm[L2] * s12


@jit(_nrt=False)
def _jacobian(arm, c1, s1, c12, s12, out):
    """End-point Jacobian J (eq. 2), written into the 2x2 ``out``."""
    out[0, 0] = -arm[L1] * s1 - arm[L2] * s12
    out[0, 1] = -arm[L2] * s12
    out[1, 0] = arm[L1] * c1 + arm[L2] * c12
    out[1, 1] = arm[L2] * c12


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


@jit
def _end_point_record(arm, theta, dtheta, x, dx):
    """End-point position and velocity for every recorded row."""
    Jm = np.empty((2, 2))
    xm = np.empty(2)
    for i in range(theta.shape[0]):
        c1 = math.cos(theta[i, 0])
        s1 = math.sin(theta[i, 0])
        c12 = math.cos(theta[i, 0] + theta[i, 1])
        s12 = math.sin(theta[i, 0] + theta[i, 1])
        _end_point(arm, c1, s1, c12, s12, xm)
        _jacobian(arm, c1, s1, c12, s12, Jm)
        x[i, 0] = xm[0]
        x[i, 1] = xm[1]
        dx[i, 0] = Jm[0, 0] * dtheta[i, 0] + Jm[0, 1] * dtheta[i, 1]
        dx[i, 1] = Jm[1, 0] * dtheta[i, 0] + Jm[1, 1] * dtheta[i, 1]


# --------------------------------------------------------------------------
# public, validated
# --------------------------------------------------------------------------


def _theta(theta, name: str = "theta") -> np.ndarray:
    return np.array(_pair(name, theta))


def _trig(th):
    return math.cos(th[0]), math.sin(th[0]), math.cos(th[0] + th[1]), math.sin(th[0] + th[1])


def end_point(arm: ArmParameters, theta) -> np.ndarray:
    """End-point position x(theta) in m (eq. 1)."""
    out = np.empty(2)
    _end_point(arm.packed(), *_trig(_theta(theta)), out)
    return out


def jacobian(arm: ArmParameters, theta) -> np.ndarray:
    """End-point Jacobian J(theta), 2x2, in m/rad (eq. 2)."""
    out = np.empty((2, 2))
    _jacobian(arm.packed(), *_trig(_theta(theta)), out)
    return out


def inverse_kinematics(arm: ArmParameters, x, *, name: str = "x") -> np.ndarray:
    """Joint angles reaching end-point ``x`` (m), on the branch theta2 in (0, pi).

    Raises
    ------
    GeometryError
        If ``x`` lies outside the open annulus |L1 - L2| < |x| < L1 + L2: on
        its border the arm is singular, beyond it out of reach. ``name`` is
        the field reported in the message.
    """
    xv = np.array(_pair(name, x))
    l1, l2 = arm.length
    r2 = float(xv @ xv)
    r = math.sqrt(r2)
    inner, outer = arm.reach
    # a margin of 1e-9 m keeps postures with cond(J) ~ 1e9 out
    if not (inner + 1e-9 < r < outer - 1e-9):
        raise GeometryError(
            f"{name} = {xv.tolist()} is at distance {r:.6g} m from the shoulder; "
            f"the arm reaches only {inner:.6g} m < |x| < {outer:.6g} m"
        )
    c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    th2 = math.acos(min(1.0, max(-1.0, c2)))
    th1 = math.atan2(xv[1], xv[0]) - math.atan2(l2 * math.sin(th2), l1 + l2 * math.cos(th2))
    return np.array([th1, th2])


def end_point_record(arm: ArmParameters, theta, dtheta) -> tuple[np.ndarray, np.ndarray]:
    """End-point positions x (m) and velocities dx (m/s) of a recorded (n, 2) trajectory."""
    th = np.ascontiguousarray(theta, dtype=np.float64)
    w = np.ascontiguousarray(dtheta, dtype=np.float64)
    if th.ndim != 2 or th.shape[1] != 2 or w.shape != th.shape:
        raise ParameterError(f"theta, dtheta: expected two (n, 2) arrays, got {th.shape} and {w.shape}")
    x = np.empty_like(th)
    dx = np.empty_like(th)
    _end_point_record(arm.packed(), th, w, x, dx)
    return x, dx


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
        raise GeometryError(
            f"muscle {muscles.names[j]!r} has zero length at theta={list(theta)}: "
            "its origin and insertion coincide"
        )
    return q, W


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
        raise ParameterError(f"theta: expected (2,) or (n, 2) finite angles (rad), got shape {th.shape}")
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
        raise GeometryError(
            f"moment-arm matrix W is singular at theta={list(np.round(theta, 6))}: "
            "the muscles cannot produce every joint torque there"
        )
