"""Rigid-body dynamics of the two-link arm (SPEC sec. 4).

    H(theta) ddtheta + c(theta, dtheta) + B dtheta + g(theta) = W(theta) alpha

Muscles are ideal tension sources: no activation dynamics, no force-length or
force-velocity terms (the paper's plant). As in :mod:`musculo.physics.kinematics`, the
``_`` functions are the compiled core, the public ones validate and call them.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit
from ..config.params import ArmParameters, MuscleGeometry
from ..errors import ParameterError
from .kinematics import B1, B2, I1, I2, L1, LG1, LG2, M1, M2, G, _theta, _trig
from .muscles import _muscles

__all__ = [
    "inertia_matrix",
    "coriolis",
    "gravity_torque",
    "gravity_stiffness",
    "forward_dynamics",
    "energy",
]


@jit
def _inertia(arm, c2):
    """Entries H11, H12, H22 of the inertia matrix (kg m^2)."""
    m2 = arm[M2]
    lg2 = arm[LG2]
    l1 = arm[L1]
    h22 = arm[I2] + m2 * lg2 * lg2
    h12 = h22 + m2 * l1 * lg2 * c2
    h11 = arm[I1] + arm[M1] * arm[LG1] * arm[LG1] + h22 + m2 * (l1 * l1 + 2.0 * l1 * lg2 * c2)
    return h11, h12, h22


@jit
def _gravity(arm, mass1, mass2, com1, com2, c1, c12):
    """Gravity torque g (eq. 15) for the given masses and centres of mass (N m)."""
    g = arm[G]
    t2 = mass2 * com2 * g * c12
    return (mass1 * com1 + mass2 * arm[L1]) * g * c1 + t2, t2


@jit
def _gravity_potential(arm, mass1, mass2, com1, com2, s1, s12):
    """Gravitational potential (J) whose gradient is :func:`_gravity`; zero with both links horizontal."""
    return arm[G] * (mass1 * com1 * s1 + mass2 * (arm[L1] * s1 + com2 * s12))


@jit
def _gravity_stiffness(arm, mass1, mass2, com1, com2, s1, s12):
    """dg/dtheta of :func:`_gravity`: entries (dg1/dth1, dg1/dth2 = dg2/dth1, dg2/dth2) in N m/rad."""
    g = arm[G]
    k2 = -mass2 * com2 * g * s12
    return -(mass1 * com1 + mass2 * arm[L1]) * g * s1 + k2, k2, k2


@jit
def _accel(arm, s2, c2, c1, c12, dth1, dth2, tau1, tau2):
    """Joint accelerations for applied joint torque (tau1, tau2) in N m."""
    h11, h12, h22 = _inertia(arm, c2)
    h = arm[M2] * arm[L1] * arm[LG2] * s2
    g1, g2 = _gravity(arm, arm[M1], arm[M2], arm[LG1], arm[LG2], c1, c12)
    r1 = tau1 + h * (2.0 * dth1 * dth2 + dth2 * dth2) - arm[B1] * dth1 - g1
    r2 = tau2 - h * dth1 * dth1 - arm[B2] * dth2 - g2
    det = h11 * h22 - h12 * h12
    return (h22 * r1 - h12 * r2) / det, (h11 * r2 - h12 * r1) / det


# The per-stage functions below are inlined into their callers when compiled:
# a call between compiled functions passes every array as its own bundle of
# fields and counts references on them, which cost as much as the muscle
# geometry itself. Inlining changes no arithmetic.


@jit(inline="always")
def _geometry(arm, sites, th1, th2, q, W):
    """Trigonometry of a posture and its muscles: writes ``q`` (m) and ``W`` (m).

    Returns (c1, s1, c2, s2, c12, s12), the cosines and sines of theta1,
    theta2 and theta1 + theta2 (the last by angle addition).
    """
    c1 = math.cos(th1)
    s1 = math.sin(th1)
    c2 = math.cos(th2)
    s2 = math.sin(th2)
    c12 = c1 * c2 - s1 * s2
    s12 = s1 * c2 + c1 * s2
    _muscles(arm, sites, c1, s1, c12, s12, q, W)
    return c1, s1, c2, s2, c12, s12


@jit(inline="always")
def _accel_at(arm, W, trig, alpha, dth1, dth2):
    """ddtheta (rad/s^2) at a posture whose :func:`_geometry` gave ``trig`` and ``W``."""
    c1, _, c2, s2, c12, _ = trig
    tau1 = 0.0
    tau2 = 0.0
    for j in range(alpha.shape[0]):
        tau1 += W[0, j] * alpha[j]
        tau2 += W[1, j] * alpha[j]
    return _accel(arm, s2, c2, c1, c12, dth1, dth2, tau1, tau2)


@jit(inline="always")
def _derivative(arm, sites, alpha, th1, th2, dth1, dth2, q, W):
    """Right-hand side of the plant ODE with tensions ``alpha`` held: ddtheta."""
    trig = _geometry(arm, sites, th1, th2, q, W)
    return _accel_at(arm, W, trig, alpha, dth1, dth2)


@jit(inline="always")
def _rk4_step(arm, sites, alpha, state, dt, q, W):
    """One classical RK4 step of length ``dt`` (s) on state [th1, th2, dth1, dth2]."""
    trig = _geometry(arm, sites, state[0], state[1], q, W)
    _rk4_step_at(arm, sites, alpha, state, dt, q, W, trig)


@jit(inline="always")
def _rk4_step_at(arm, sites, alpha, state, dt, q, W, trig):
    """:func:`_rk4_step` when ``W`` and ``trig`` already hold the geometry at ``state``.

    The closed loop computes that geometry once per sample for both the
    camera and the first stage.
    """
    t1, t2, w1, w2 = state[0], state[1], state[2], state[3]
    a1, a2 = _accel_at(arm, W, trig, alpha, w1, w2)
    # stages 2-4 as one loop, so the right-hand side is compiled once; the
    # weighted sums are accumulated in the order of the textbook formula
    # w + 2 k2 + 2 k3 + k4, which keeps every rounding as it was
    h = 0.5 * dt
    v1, v2 = w1, w2
    sum_v1, sum_v2 = w1, w2
    sum_a1, sum_a2 = a1, a2
    for stage in range(3):
        c = h if stage < 2 else dt
        weight = 2.0 if stage < 2 else 1.0
        p1 = t1 + c * v1
        p2 = t2 + c * v2
        v1 = w1 + c * a1
        v2 = w2 + c * a2
        a1, a2 = _derivative(arm, sites, alpha, p1, p2, v1, v2, q, W)
        sum_v1 += weight * v1
        sum_v2 += weight * v2
        sum_a1 += weight * a1
        sum_a2 += weight * a2
    s = dt / 6.0
    state[0] = t1 + s * sum_v1
    state[1] = t2 + s * sum_v2
    state[2] = w1 + s * sum_a1
    state[3] = w2 + s * sum_a2


# --------------------------------------------------------------------------
# public, validated
# --------------------------------------------------------------------------


def inertia_matrix(arm: ArmParameters, theta) -> np.ndarray:
    """Inertia matrix H(theta), 2x2, in kg m^2."""
    th = _theta(theta)
    h11, h12, h22 = _inertia(arm.packed(), math.cos(th[1]))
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
    return np.array(_gravity(arm.packed(), m[0], m[1], lg[0], lg[1], c1, c12))


def gravity_stiffness(arm: ArmParameters, theta, *, mass=None, com=None) -> np.ndarray:
    """Derivative dg/dtheta of the gravity torque (eq. 15), 2x2 and symmetric, in N m/rad.

    ``mass`` and ``com`` as for :func:`gravity_torque`.
    """
    th = _theta(theta)
    _, s1, _, s12 = _trig(th)
    m = arm.mass if mass is None else mass
    lg = arm.com if com is None else com
    k11, k12, k22 = _gravity_stiffness(arm.packed(), m[0], m[1], lg[0], lg[1], s1, s12)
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
    return np.array(_derivative(arm.packed(), sites, a, th[0], th[1], w[0], w[1], q, W))


def energy(arm: ArmParameters, theta, dtheta) -> float:
    """Total mechanical energy (kinetic + gravitational potential) in J.

    The potential is zero with both links horizontal at the shoulder's height.
    """
    th = _theta(theta)
    w = _theta(dtheta, "dtheta")
    H = inertia_matrix(arm, th)
    m1, m2 = arm.mass
    lg1, lg2 = arm.com
    pot = _gravity_potential(arm.packed(), m1, m2, lg1, lg2, math.sin(th[0]), math.sin(th.sum()))
    return float(0.5 * w @ H @ w + pot)
