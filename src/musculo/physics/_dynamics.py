"""Compiled rigid-body dynamics of the two-link arm on the packed arm (SPEC sec. 4).

    H(theta) ddtheta + c(theta, dtheta) + B dtheta + g(theta) = W(theta) alpha

The right-hand side and the classical RK4 step the closed loop integrates;
:mod:`musculo.physics.dynamics` validates input and calls these.
"""

from __future__ import annotations

from .._jit import jit
from ..config.params import B1, B2, I1, I2, L1, LG1, LG2, M1, M2, G
from ._muscles import muscles_at, muscles_lanes
from ._trig import angles, beyond_range, posture_trig, sincos, sincos_near

__all__ = [
    "accel",
    "accel_at",
    "accel_lanes",
    "derivative",
    "geometry",
    "gravity_at",
    "gravity_potential_at",
    "gravity_stiffness_at",
    "inertia_at",
    "rk4_point",
    "rk4_stage",
    "rk4_step",
    "rk4_step_at",
    "rk4_add_lanes",
    "rk4_finish_lanes",
    "rk4_point_lanes",
    "rk4_start_lanes",
    "rk4_step_lanes",
    "geometry_lanes",
    "geometry_lengths_lanes",
    "trig_lanes",
]


@jit
def inertia_at(arm, c2):
    """Entries H11, H12, H22 of the inertia matrix (kg m^2)."""
    m2 = arm[M2]
    lg2 = arm[LG2]
    l1 = arm[L1]
    h22 = arm[I2] + m2 * lg2 * lg2
    h12 = h22 + m2 * l1 * lg2 * c2
    h11 = arm[I1] + arm[M1] * arm[LG1] * arm[LG1] + h22 + m2 * (l1 * l1 + 2.0 * l1 * lg2 * c2)
    return h11, h12, h22


@jit
def gravity_at(arm, mass1, mass2, com1, com2, c1, c12):
    """Gravity torque g (eq. 15) for the given masses and centres of mass (N m)."""
    g = arm[G]
    t2 = mass2 * com2 * g * c12
    return (mass1 * com1 + mass2 * arm[L1]) * g * c1 + t2, t2


@jit
def gravity_potential_at(arm, mass1, mass2, com1, com2, s1, s12):
    """Gravitational potential (J) whose gradient is :func:`gravity_at`; zero with both links horizontal."""
    return arm[G] * (mass1 * com1 * s1 + mass2 * (arm[L1] * s1 + com2 * s12))


@jit
def gravity_stiffness_at(arm, mass1, mass2, com1, com2, s1, s12):
    """dg/dtheta of :func:`gravity_at`: entries (dg1/dth1, dg1/dth2 = dg2/dth1, dg2/dth2) in N m/rad."""
    g = arm[G]
    k2 = -mass2 * com2 * g * s12
    return -(mass1 * com1 + mass2 * arm[L1]) * g * s1 + k2, k2, k2


@jit
def accel(arm, s2, c2, c1, c12, dth1, dth2, tau1, tau2):
    """Joint accelerations for applied joint torque (tau1, tau2) in N m."""
    h11, h12, h22 = inertia_at(arm, c2)
    h = arm[M2] * arm[L1] * arm[LG2] * s2
    g1, g2 = gravity_at(arm, arm[M1], arm[M2], arm[LG1], arm[LG2], c1, c12)
    r1 = tau1 + h * (2.0 * dth1 * dth2 + dth2 * dth2) - arm[B1] * dth1 - g1
    r2 = tau2 - h * dth1 * dth1 - arm[B2] * dth2 - g2
    det = h11 * h22 - h12 * h12
    return (h22 * r1 - h12 * r2) / det, (h11 * r2 - h12 * r1) / det


# The per-stage functions below are inlined into their callers when compiled:
# a call between compiled functions passes every array as its own bundle of
# fields and counts references on them, which cost as much as the muscle
# geometry itself. Inlining changes no arithmetic.


@jit(inline="always")
def geometry(arm, sites, th1, th2, q, W):
    """Trigonometry of a posture and its muscles: writes ``q`` (m) and ``W`` (m).

    Returns (c1, s1, c2, s2, c12, s12), the cosines and sines of theta1,
    theta2 and theta1 + theta2 (the last by angle addition,
    :func:`~musculo.physics._trig.angles`;
    cos and sin by :func:`musculo.physics._trig.sincos`).
    """
    trig = posture_trig(th1, th2)
    muscles_at(arm, sites, trig[0], trig[1], trig[4], trig[5], q, W)
    return trig


@jit(inline="always")
def accel_at(arm, W, trig, alpha, dth1, dth2):
    """ddtheta (rad/s^2) at a posture whose :func:`geometry` gave ``trig`` and ``W``."""
    c1, _, c2, s2, c12, _ = trig
    tau1 = 0.0
    tau2 = 0.0
    for j in range(alpha.shape[0]):
        tau1 += W[0, j] * alpha[j]
        tau2 += W[1, j] * alpha[j]
    return accel(arm, s2, c2, c1, c12, dth1, dth2, tau1, tau2)


@jit(inline="always")
def derivative(arm, sites, alpha, th1, th2, dth1, dth2, q, W):
    """Right-hand side of the plant ODE with tensions ``alpha`` held: ddtheta."""
    trig = geometry(arm, sites, th1, th2, q, W)
    return accel_at(arm, W, trig, alpha, dth1, dth2)


@jit(inline="always")
def rk4_step(arm, sites, alpha, state, dt, q, W):
    """One classical RK4 step of length ``dt`` (s) on state [th1, th2, dth1, dth2]."""
    trig = geometry(arm, sites, state[0], state[1], q, W)
    rk4_step_at(arm, sites, alpha, state, dt, q, W, trig)


@jit(inline="always")
def rk4_stage(stage, dt):
    """(c, weight) of RK4 stage 2, 3 or 4 (``stage`` 0, 1, 2): its point t + c k, its weight in the sum."""
    if stage < 2:
        return 0.5 * dt, 2.0
    return dt, 1.0


@jit(inline="always")
def rk4_point(t1, t2, w1, w2, v1, v2, a1, a2, c):
    """The state (p1, p2, v1, v2) at which an RK4 stage evaluates, from the last stage's (v, a)."""
    return t1 + c * v1, t2 + c * v2, w1 + c * a1, w2 + c * a2


@jit(inline="always")
def rk4_step_at(arm, sites, alpha, state, dt, q, W, trig):
    """:func:`rk4_step` when ``W`` and ``trig`` already hold the geometry at ``state``.

    The closed loop computes that geometry once per sample for both the
    camera and the first stage.
    """
    t1, t2, w1, w2 = state[0], state[1], state[2], state[3]
    a1, a2 = accel_at(arm, W, trig, alpha, w1, w2)
    # stages 2-4 as one loop, so the right-hand side is compiled once; the
    # weighted sums are accumulated in the order of the textbook formula
    # w + 2 k2 + 2 k3 + k4, which keeps every rounding as it was
    v1, v2 = w1, w2
    sum_v1, sum_v2 = w1, w2
    sum_a1, sum_a2 = a1, a2
    for stage in range(3):
        c, weight = rk4_stage(stage, dt)
        p1, p2, v1, v2 = rk4_point(t1, t2, w1, w2, v1, v2, a1, a2, c)
        a1, a2 = derivative(arm, sites, alpha, p1, p2, v1, v2, q, W)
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
# the same, for n runs side by side (the batch's lanes)
# --------------------------------------------------------------------------
# Every array below has the runs on its last axis (``x[..., l]`` is run l's),
# and every loop over runs is innermost, with the same arithmetic per run as
# the functions above (the same helpers), so that LLVM compiles each such
# loop to vector code and each run gets the bits it gets alone. Loops over
# muscles stay outside the loops over runs.


@jit(_nrt=False)
def trig_lanes(th1, th2, trig, n):
    """The trigonometry (:func:`~musculo.physics._trig.angles`) of runs 0..n-1 into ``trig`` (6, n).

    One pass of the polynomial for every run (vector code), then the rare
    runs with an angle beyond its range (a run far diverged) again one by
    one: the bits of :func:`geometry`'s trigonometry.
    """
    big = False
    for l in range(n):
        c1, s1 = sincos_near(th1[l])
        c2, s2 = sincos_near(th2[l])
        trig[0, l], trig[1, l], trig[2, l], trig[3, l], trig[4, l], trig[5, l] = angles(c1, s1, c2, s2)
        big |= beyond_range(th1[l]) | beyond_range(th2[l])
    if big:
        for l in range(n):
            if beyond_range(th1[l]) or beyond_range(th2[l]):
                c1, s1 = sincos(th1[l])
                c2, s2 = sincos(th2[l])
                trig[0, l], trig[1, l], trig[2, l], trig[3, l], trig[4, l], trig[5, l] = angles(
                    c1, s1, c2, s2
                )


@jit(_nrt=False)
def geometry_lanes(arm, sites, th1, th2, trig, W, n):
    """:func:`geometry` of runs 0..n-1: ``trig`` (6, n) and the moment arms ``W`` (2, m, n).

    ``arm`` (11, n) and ``sites`` (m, 6, n) are the runs' packed arm and
    sites, whose muscles' sites sit on the same bodies in every run
    (:func:`~musculo.physics._muscles.muscles_lanes`). (The lengths q are not
    kept: ideal muscles do not need them.)
    """
    trig_lanes(th1, th2, trig, n)
    muscles_lanes(
        arm, sites, trig, W, W[0], W[0], W[0, 0], W[0, 0], n, False, False
    )  # (q, alpha, tau unused)


@jit(_nrt=False)
def geometry_lengths_lanes(arm, sites, th1, th2, trig, q, W, n):
    """:func:`geometry_lanes` with the muscle lengths ``q`` (m, n), m, kept: :func:`geometry`'s q and W."""
    trig_lanes(th1, th2, trig, n)
    muscles_lanes(arm, sites, trig, W, q, W[0], W[0, 0], W[0, 0], n, False, True)  # (alpha, tau unused)


@jit(inline="always")
def accel_lanes(arm, trig, tau1, tau2, dth1, dth2, a1, a2, n):
    """:func:`accel` of runs 0..n-1 at ``trig`` with joint torques ``tau1``, ``tau2``, into a1, a2."""
    for l in range(n):
        a1[l], a2[l] = accel(
            arm[:, l], trig[3, l], trig[2, l], trig[0, l], trig[4, l], dth1[l], dth2[l], tau1[l], tau2[l]
        )


@jit(_nrt=False)
def _derivative_lanes(arm, sites, alpha, th1, th2, dth1, dth2, trig, tau1, tau2, a1, a2, n):
    """:func:`derivative` of runs 0..n-1: the torques W alpha muscle by muscle, W itself not kept."""
    trig_lanes(th1, th2, trig, n)
    for l in range(n):
        tau1[l] = 0.0
        tau2[l] = 0.0
    muscles_lanes(arm, sites, trig, sites, alpha, alpha, tau1, tau2, n, True, False)  # (no W, q: unwritten)
    accel_lanes(arm, trig, tau1, tau2, dth1, dth2, a1, a2, n)


#: Rows of the (N_RK4_WORK, n) scratch of :func:`rk4_step_lanes` (and of
#: :func:`musculo.physics._hill.hill_step_lanes`): a1, a2, p1, p2, v1, v2, the
#: sums of v1, v2, a1, a2, and tau1, tau2.
N_RK4_WORK = 12


@jit(inline="always")
def rk4_start_lanes(arm, trig, W, alpha, state, work, n):
    """The first RK4 stage of runs 0..n-1 at ``state`` with tensions ``alpha`` (m, n), into ``work``.

    The torques W alpha muscle by muscle, the accelerations, and the sums'
    first terms; ``W`` and ``trig`` hold the geometry at the state.
    """
    a1, a2, v1, v2, sum_v1, sum_v2, sum_a1, sum_a2, tau1, tau2 = (
        work[0], work[1], work[4], work[5], work[6], work[7], work[8], work[9], work[10], work[11]
    )  # fmt: skip
    for l in range(n):
        tau1[l] = 0.0
        tau2[l] = 0.0
    for j in range(alpha.shape[0]):
        for l in range(n):
            tau1[l] += W[0, j, l] * alpha[j, l]
            tau2[l] += W[1, j, l] * alpha[j, l]
    accel_lanes(arm, trig, tau1, tau2, state[2], state[3], a1, a2, n)
    for l in range(n):
        v1[l] = state[2, l]
        v2[l] = state[3, l]
        sum_v1[l] = state[2, l]
        sum_v2[l] = state[3, l]
        sum_a1[l] = a1[l]
        sum_a2[l] = a2[l]


@jit(inline="always")
def rk4_point_lanes(state, work, c, n):
    """The point (p1, p2, v1, v2) in ``work`` at which the next stage evaluates (:func:`rk4_point`)."""
    a1, a2, p1, p2, v1, v2 = work[0], work[1], work[2], work[3], work[4], work[5]
    for l in range(n):
        p1[l], p2[l], v1[l], v2[l] = rk4_point(
            state[0, l], state[1, l], state[2, l], state[3, l], v1[l], v2[l], a1[l], a2[l], c
        )


@jit(inline="always")
def rk4_add_lanes(work, weight, n):
    """A stage's (v, a) in ``work``, times ``weight``, added to the sums."""
    a1, a2, v1, v2, sum_v1, sum_v2, sum_a1, sum_a2 = (
        work[0], work[1], work[4], work[5], work[6], work[7], work[8], work[9]
    )  # fmt: skip
    for l in range(n):
        sum_v1[l] += weight * v1[l]
        sum_v2[l] += weight * v2[l]
        sum_a1[l] += weight * a1[l]
        sum_a2[l] += weight * a2[l]


@jit(inline="always")
def rk4_finish_lanes(state, work, dt, n):
    """The step of length ``dt`` (s) from the sums in ``work`` applied to ``state``; returns dt / 6."""
    sum_v1, sum_v2, sum_a1, sum_a2 = work[6], work[7], work[8], work[9]
    s = dt / 6.0
    for l in range(n):
        state[0, l] = state[0, l] + s * sum_v1[l]
        state[1, l] = state[1, l] + s * sum_v2[l]
        state[2, l] = state[2, l] + s * sum_a1[l]
        state[3, l] = state[3, l] + s * sum_a2[l]
    return s


@jit(_nrt=False)
def rk4_step_lanes(arm, sites, alpha, state, dt, W, trig, work, n):
    """:func:`rk4_step_at` for runs 0..n-1: ``state`` (4, n), tensions ``alpha`` (m, n) held.

    On entry ``W`` (2, m, n) and ``trig`` (6, n) hold the geometry at the
    state (:func:`geometry_lanes`); ``work`` is (N_RK4_WORK, n) scratch.
    """
    a1, a2, p1, p2, v1, v2, tau1, tau2 = (
        work[0],
        work[1],
        work[2],
        work[3],
        work[4],
        work[5],
        work[10],
        work[11],
    )
    rk4_start_lanes(arm, trig, W, alpha, state, work, n)
    for stage in range(3):
        c, weight = rk4_stage(stage, dt)
        rk4_point_lanes(state, work, c, n)
        _derivative_lanes(arm, sites, alpha, p1, p2, v1, v2, trig, tau1, tau2, a1, a2, n)
        rk4_add_lanes(work, weight, n)
    rk4_finish_lanes(state, work, dt, n)
