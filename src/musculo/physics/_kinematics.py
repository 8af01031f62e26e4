"""Compiled kinematics of the two-link arm on the packed arm (SPEC sec. 1-2).

The functions here work on the flat array of
:meth:`musculo.config.params.ArmParameters.packed` (indices
:data:`musculo.config.params.L1` ...) and on the cosines and sines of a
posture; :mod:`musculo.physics.kinematics` validates input and calls them.

Speed (none of this changes the arithmetic): the functions here run once per
control sample and allocate nothing, so they are compiled without numba's
reference counting (``_nrt=False``, as numba does for its own helpers),
which would otherwise count references on every array at every call.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit
from ..config.params import L1, L2
from ._trig import angles, sincos_rows

__all__ = [
    "end_point_at",
    "end_point_of",
    "end_point_rows",
    "inverse_kinematics_at",
    "jacobian_at",
    "jacobian_of",
    "moving_end_point",
]


@jit(inline="always")
def end_point_of(arm, c1, s1, c12, s12):
    """End-point position (x, y) in m (eq. 1) from the link angles' cosines and sines."""
    return arm[L1] * c1 + arm[L2] * c12, arm[L1] * s1 + arm[L2] * s12


@jit(inline="always")
def jacobian_of(arm, c1, s1, c12, s12):
    """End-point Jacobian J (eq. 2) as (J00, J01, J10, J11), m/rad."""
    return -arm[L1] * s1 - arm[L2] * s12, -arm[L2] * s12, arm[L1] * c1 + arm[L2] * c12, arm[L2] * c12


@jit(_nrt=False)
def end_point_at(arm, c1, s1, c12, s12, out):
    """End-point position (eq. 1) from the link angles' cosines and sines, into ``out`` (2,)."""
    out[0], out[1] = end_point_of(arm, c1, s1, c12, s12)


@jit(_nrt=False)
def jacobian_at(arm, c1, s1, c12, s12, out):
    """End-point Jacobian J (eq. 2), written into the 2x2 ``out``."""
    out[0, 0], out[0, 1], out[1, 0], out[1, 1] = jacobian_of(arm, c1, s1, c12, s12)


@jit(inline="always")
def inverse_kinematics_at(arm, x, y):
    """Joint angles (th1, th2) reaching the end point (x, y), m, on the branch th2 in [0, pi].

    No check of reach: outside the annulus the elbow's cosine is clipped to
    [-1, 1] (the caller checks; :func:`musculo.physics.kinematics.inverse_kinematics`).
    """
    l1 = arm[L1]
    l2 = arm[L2]
    r2 = x * x + y * y
    c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    th2 = math.acos(min(1.0, max(-1.0, c2)))
    th1 = math.atan2(y, x) - math.atan2(l2 * math.sin(th2), l1 + l2 * math.cos(th2))
    return th1, th2


@jit
def end_point_rows(arm, theta, dtheta, x, dx):
    """End-point position and velocity for every recorded row.

    The trigonometry is the closed loop's (:func:`musculo.physics._dynamics.geometry`:
    cos and sin of theta1 and theta2, theta1 + theta2 by angle addition), so
    these are the end points the camera saw; the cosines and sines come first,
    for all rows at once (:func:`musculo.physics._trig.sincos_rows`, vector code).
    """
    n = theta.shape[0]
    t = np.empty((6, n))
    for i in range(n):
        t[0, i] = theta[i, 0]
        t[1, i] = theta[i, 1]
    sincos_rows(t[0], t[2], t[3])
    sincos_rows(t[1], t[4], t[5])
    for i in range(n):
        c1, s1, _, _, c12, s12 = angles(t[2, i], t[3, i], t[4, i], t[5, i])
        x[i, 0], x[i, 1], dx[i, 0], dx[i, 1] = moving_end_point(
            arm, c1, s1, c12, s12, dtheta[i, 0], dtheta[i, 1]
        )


@jit(inline="always")
def moving_end_point(arm, c1, s1, c12, s12, dth1, dth2):
    """(x, y, dx, dy): the end point (m) and its velocity J dtheta (m/s) at a posture's trigonometry."""
    x, y = end_point_of(arm, c1, s1, c12, s12)
    j00, j01, j10, j11 = jacobian_of(arm, c1, s1, c12, s12)
    return x, y, j00 * dth1 + j01 * dth2, j10 * dth1 + j11 * dth2
