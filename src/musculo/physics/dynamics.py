"""Rigid-body dynamics of the two-link arm (SPEC sec. 4).

    H(theta) ddtheta + c(theta, dtheta) + B dtheta + g(theta) = W(theta) alpha

Muscles are ideal tension sources: no activation dynamics, no force-length or
force-velocity terms (the paper's plant). As in :mod:`musculo.physics.kinematics`, the
``_`` functions are the compiled core, the public ones validate and call them.
"""

from __future__ import annotations

import math

import numpy as np

from ..config.params import ArmParameters, MuscleGeometry
from ..errors import ParameterError
from ._dynamics import derivative, gravity_at, gravity_potential_at, gravity_stiffness_at, inertia_at
from .kinematics import _theta, _trig

__all__ = [
    "inertia_matrix",
    "coriolis",
    "gravity_torque",
    "gravity_stiffness",
    "forward_dynamics",
    "energy",
]


# --------------------------------------------------------------------------
# public, validated
# --------------------------------------------------------------------------


def inertia_matrix(arm: ArmParameters, theta) -> np.ndarray:
    """Inertia matrix H(theta), 2x2, in kg m^2."""
    th = _theta(theta)
    h11, h12, h22 = inertia_at(arm.packed(), math.cos(th[1]))
    return np.array([[h11, h12], [h12, h22]])


def coriolis(arm: ArmParameters, theta, dtheta) -> np.ndarray:
    """Centrifugal and Coriolis torque c(theta, dtheta) in N m."""
    th = _theta(theta)
    w = _theta(dtheta, "dtheta")
    h = arm.mass[1] * arm.length[0] * arm.com[1] * math.sin(th[1])
    return np.array([-h * (2.0 * w[0] * w[1] + w[1] ** 2), h * w[0] ** 2])


def gravity_torque(arm: ArmParameters, theta, *, mass=None, com=None) -> np.ndarray:
    """Gravity torque g(theta) in N m (eq. 15).

    ``mass`` and ``com`` replace the arm's own values, which gives the
    controller's estimate g_hat; the link length L1 is always the arm's.
    """
    th = _theta(theta)
    c1, _, c12, _ = _trig(th)
    m = arm.mass if mass is None else mass
    lg = arm.com if com is None else com
    return np.array(gravity_at(arm.packed(), m[0], m[1], lg[0], lg[1], c1, c12))


def gravity_stiffness(arm: ArmParameters, theta, *, mass=None, com=None) -> np.ndarray:
    """Derivative dg/dtheta of the gravity torque (eq. 15), 2x2 and symmetric, in N m/rad.

    ``mass`` and ``com`` as for :func:`gravity_torque`.
    """
    th = _theta(theta)
    _, s1, _, s12 = _trig(th)
    m = arm.mass if mass is None else mass
    lg = arm.com if com is None else com
    k11, k12, k22 = gravity_stiffness_at(arm.packed(), m[0], m[1], lg[0], lg[1], s1, s12)
    return np.array([[k11, k12], [k12, k22]])


def forward_dynamics(arm: ArmParameters, muscles: MuscleGeometry, theta, dtheta, alpha) -> np.ndarray:
    """Joint accelerations ddtheta (rad/s^2) for tensions ``alpha`` (N)."""
    th = _theta(theta)
    w = _theta(dtheta, "dtheta")
    sites = muscles.packed()
    a = np.asarray(alpha, dtype=np.float64)
    if a.shape != (sites.shape[0],):
        raise ParameterError(f"expected {sites.shape[0]} tensions (N), got shape {a.shape}", field="alpha")
    q = np.empty(sites.shape[0])
    W = np.empty((2, sites.shape[0]))
    return np.array(derivative(arm.packed(), sites, a, th[0], th[1], w[0], w[1], q, W))


def energy(arm: ArmParameters, theta, dtheta) -> float:
    """Total mechanical energy (kinetic + gravitational potential) in J.

    The potential is zero with both links horizontal at the shoulder's height.
    """
    th = _theta(theta)
    w = _theta(dtheta, "dtheta")
    H = inertia_matrix(arm, th)
    m1, m2 = arm.mass
    lg1, lg2 = arm.com
    pot = gravity_potential_at(arm.packed(), m1, m2, lg1, lg2, math.sin(th[0]), math.sin(th.sum()))
    return float(0.5 * w @ H @ w + pot)
