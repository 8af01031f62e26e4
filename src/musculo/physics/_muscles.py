"""Compiled muscle geometry on the packed arm and sites (SPEC sec. 3, eq. 4-9).

Each muscle is a straight line between two sites, each fixed to a body; the
moment arms W = -(dq/dtheta)^T come from the site velocities, analytically.
The sites are the (m, 6) array of
:meth:`musculo.config.params.MuscleGeometry.packed` (layout
:data:`musculo.config.params.SITE_LAYOUT`). :mod:`musculo.physics.muscles`
validates input and calls these.

``muscles_at`` runs in every RK4 stage and is inlined into its callers.
"""

from __future__ import annotations

import math

from .._jit import jit
from ..config.params import L1

__all__ = [
    "force_to_tension_at",
    "force_to_tension_lanes",
    "muscle_at",
    "muscle_between",
    "muscle_hessians_at",
    "muscles_lanes",
    "muscles_at",
    "site_at",
    "site_curvature_at",
    "site_positions_rows",
    "tension_map",
]


@jit(inline="always")
def site_at(body, lx, ly, c1, s1, c12, s12, ex, ey):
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
def muscle_at(site, c1, s1, c12, s12, ex, ey):
    """Length q_j (eq. 4) and moment arms (W_1j, W_2j) = -dq_j/dtheta (eq. 5) of one muscle.

    ``site`` is the muscle's row of the packed sites (six numbers; a view
    of any layout), ``(ex, ey)`` the elbow. Returns (q_j, W_1j, W_2j) in m
    (see :func:`muscle_between`).
    """
    return muscle_between(site[0], site[1], site[2], site[3], site[4], site[5], c1, s1, c12, s12, ex, ey)


@jit(inline="always")
def muscle_between(body0, x0, y0, body1, x1, y1, c1, s1, c12, s12, ex, ey):
    """(q_j, W_1j, W_2j) of the muscle from site (x0, y0) on ``body0`` to (x1, y1) on ``body1``.

    Each site's world position and its derivative with respect to theta come
    from the body it is fixed to (:func:`site_at`); dq_j/dtheta is the unit
    vector along the muscle dotted with the relative site velocity. With the
    bodies constants, the compiled code keeps only their branch of
    :func:`site_at`.
    """
    px, py, a1x, a1y, a2x, a2y = site_at(body0, x0, y0, c1, s1, c12, s12, ex, ey)
    qx, qy, b1x, b1y, b2x, b2y = site_at(body1, x1, y1, c1, s1, c12, s12, ex, ey)
    # vector insertion -> origin and its derivative (origin minus insertion)
    dx = px - qx
    dy = py - qy
    length = math.sqrt(dx * dx + dy * dy)
    w1 = -(dx * (a1x - b1x) + dy * (a1y - b1y)) / length
    w2 = -(dx * (a2x - b2x) + dy * (a2y - b2y)) / length
    return length, w1, w2


@jit(inline="always")
def muscles_at(arm, sites, c1, s1, c12, s12, q, W):
    """Muscle lengths q (eq. 4) and moment arms W = -(dq/dtheta)^T (eq. 5), muscle by muscle.

    Writes ``q`` (n,) in m and ``W`` (2, n) in m (see :func:`muscle_at`).
    """
    ex = arm[L1] * c1
    ey = arm[L1] * s1
    for j in range(sites.shape[0]):
        q[j], W[0, j], W[1, j] = muscle_at(sites[j], c1, s1, c12, s12, ex, ey)


@jit(inline="always")
def site_curvature_at(body, lx, ly, c1, s1, c12, s12, ex, ey):
    """Second derivatives of a site's world position with respect to theta.

    Arguments as for :func:`site_at`; returns (d2x/dth1^2, d2y/dth1^2,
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
def muscle_hessians_at(arm, sites, c1, s1, c12, s12, hess):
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
        px, py, a1x, a1y, a2x, a2y = site_at(sites[j, 0], sites[j, 1], sites[j, 2], c1, s1, c12, s12, ex, ey)
        qx, qy, b1x, b1y, b2x, b2y = site_at(sites[j, 3], sites[j, 4], sites[j, 5], c1, s1, c12, s12, ex, ey)
        pa = site_curvature_at(sites[j, 0], sites[j, 1], sites[j, 2], c1, s1, c12, s12, ex, ey)
        pb = site_curvature_at(sites[j, 3], sites[j, 4], sites[j, 5], c1, s1, c12, s12, ex, ey)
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
def site_positions_rows(arm, sites, theta, out):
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
                p = site_at(sites[j, k], sites[j, k + 1], sites[j, k + 2], c1, s1, c12, s12, ex, ey)
                out[i, j, 2 * end] = p[0]
                out[i, j, 2 * end + 1] = p[1]


@jit(inline="always")
def tension_map(a00, a01, a11, j00, j01, j10, j11):
    """(W W^T)^-1 J^T as (m00, m01, m10, m11), and det(W W^T), from W W^T = [[a00, a01], [a01, a11]]."""
    det = a00 * a11 - a01 * a01
    inv00 = a11 / det
    inv01 = -a01 / det
    inv11 = a00 / det
    m00 = inv00 * j00 + inv01 * j01
    m01 = inv00 * j10 + inv01 * j11
    m10 = inv01 * j00 + inv11 * j01
    m11 = inv01 * j10 + inv11 * j11
    return m00, m01, m10, m11, det


@jit(_nrt=False)
def force_to_tension_at(W, Jm, Jhat):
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
    m00, m01, m10, m11, det = tension_map(a00, a01, a11, Jm[0, 0], Jm[0, 1], Jm[1, 0], Jm[1, 1])
    for j in range(n):
        Jhat[j, 0] = W[0, j] * m00 + W[1, j] * m10
        Jhat[j, 1] = W[0, j] * m01 + W[1, j] * m11
    return det


@jit(_nrt=False)
def force_to_tension_lanes(W, Jm, Jhat, work, n):
    """:func:`force_to_tension_at` of runs 0..n-1 side by side (runs on the last axis).

    ``W`` (2, m, n), ``Jm`` (4, n) with rows J00, J01, J10, J11; writes
    ``Jhat`` (m, 2, n); ``work`` (7, n) scratch. Each run gets the bits of
    :func:`force_to_tension_at`; the loops over runs are innermost (vector code).
    """
    a00, a01, a11, m00, m01, m10, m11 = work[0], work[1], work[2], work[3], work[4], work[5], work[6]
    for l in range(n):
        a00[l] = 0.0
        a01[l] = 0.0
        a11[l] = 0.0
    for j in range(W.shape[1]):
        for l in range(n):
            a00[l] += W[0, j, l] * W[0, j, l]
            a01[l] += W[0, j, l] * W[1, j, l]
            a11[l] += W[1, j, l] * W[1, j, l]
    for l in range(n):
        m00[l], m01[l], m10[l], m11[l], _ = tension_map(
            a00[l], a01[l], a11[l], Jm[0, l], Jm[1, l], Jm[2, l], Jm[3, l]
        )
    for j in range(W.shape[1]):
        for l in range(n):
            Jhat[j, 0, l] = W[0, j, l] * m00[l] + W[1, j, l] * m10[l]
            Jhat[j, 1, l] = W[0, j, l] * m01[l] + W[1, j, l] * m11[l]


@jit(inline="always")
def _muscle_lanes(body0, body1, arm, sites, j, trig, W, q, alpha, tau1, tau2, n, torques, lengths):
    """Muscle j of runs 0..n-1 (sites on ``body0``, ``body1`` in every run): W (and q), or its torques."""
    for l in range(n):
        c1 = trig[0, l]
        s1 = trig[1, l]
        l1 = arm[L1, l]
        length, w1, w2 = muscle_between(
            body0, sites[j, 1, l], sites[j, 2, l], body1, sites[j, 4, l], sites[j, 5, l],
            c1, s1, trig[4, l], trig[5, l], l1 * c1, l1 * s1,
        )  # fmt: skip
        if torques:
            tau1[l] += w1 * alpha[j, l]
            tau2[l] += w2 * alpha[j, l]
        else:
            W[0, j, l] = w1
            W[1, j, l] = w2
            if lengths:
                q[j, l] = length


@jit(inline="always")
def muscles_lanes(arm, sites, trig, W, q, alpha, tau1, tau2, n, torques, lengths):
    """:func:`muscles_at` of runs 0..n-1 (runs on the last axis) whose sites sit on the same bodies.

    ``arm`` (11, n), ``sites`` (m, 6, n), ``trig`` (6, n) the rows of
    :func:`musculo.physics._trig.angles`. With ``torques`` False writes
    the moment arms ``W`` (2, m, n) (``alpha``, ``tau1``, ``tau2`` unused);
    with ``torques`` True (a constant at the call) adds W alpha to ``tau1``,
    ``tau2`` (n,) instead, muscle by muscle as
    :func:`musculo.physics._dynamics.accel_at` does, and writes no W (which
    must still be a 3-d array). With ``lengths`` True (and ``torques``
    False; a constant at the call) also the lengths ``q`` (m, n), m, which
    ideal muscles do not need (``q`` is then unwritten, any 2-d array).

    Every run's muscle j must have its sites on the same two bodies (the
    batch groups runs so): the loop over runs is compiled for the bodies of
    run 0, so that the three muscle kinds of the paper's arm run without
    :func:`site_at`'s other branches (vector code, half the time).
    """
    for j in range(sites.shape[0]):
        body0 = sites[j, 0, 0]
        body1 = sites[j, 3, 0]
        if body0 == 0.0 and body1 == 1.0:
            _muscle_lanes(0.0, 1.0, arm, sites, j, trig, W, q, alpha, tau1, tau2, n, torques, lengths)
        elif body0 == 1.0 and body1 == 2.0:
            _muscle_lanes(1.0, 2.0, arm, sites, j, trig, W, q, alpha, tau1, tau2, n, torques, lengths)
        elif body0 == 0.0 and body1 == 2.0:
            _muscle_lanes(0.0, 2.0, arm, sites, j, trig, W, q, alpha, tau1, tau2, n, torques, lengths)
        else:
            _muscle_lanes(body0, body1, arm, sites, j, trig, W, q, alpha, tau1, tau2, n, torques, lengths)
