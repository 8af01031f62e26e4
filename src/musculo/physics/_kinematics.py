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

__all__ = ["end_point_at", "end_point_rows", "inverse_kinematics_at", "jacobian_at"]


@jit(_nrt=False)
def end_point_at(arm, c1, s1, c12, s12, out):
    """End-point position (eq. 1) from the link angles' cosines and sines."""
    out[0] = arm[L1] * c1 + arm[L2] * c12
    out[1] = arm[L1] * s1 + arm[L2] * s12


@jit(_nrt=False)
def jacobian_at(arm, c1, s1, c12, s12, out):
    """End-point Jacobian J (eq. 2), written into the 2x2 ``out``."""
    out[0, 0] = -arm[L1] * s1 - arm[L2] * s12
    out[0, 1] = -arm[L2] * s12
    out[1, 0] = arm[L1] * c1 + arm[L2] * c12
    out[1, 1] = arm[L2] * c12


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
    """End-point position and velocity for every recorded row."""
    Jm = np.empty((2, 2))
    xm = np.empty(2)
    for i in range(theta.shape[0]):
        c1 = math.cos(theta[i, 0])
        s1 = math.sin(theta[i, 0])
        c12 = math.cos(theta[i, 0] + theta[i, 1])
        s12 = math.sin(theta[i, 0] + theta[i, 1])
        end_point_at(arm, c1, s1, c12, s12, xm)
        jacobian_at(arm, c1, s1, c12, s12, Jm)
        x[i, 0] = xm[0]
        x[i, 1] = xm[1]
        dx[i, 0] = Jm[0, 0] * dtheta[i, 0] + Jm[0, 1] * dtheta[i, 1]
        dx[i, 1] = Jm[1, 0] * dtheta[i, 0] + Jm[1, 1] * dtheta[i, 1]
