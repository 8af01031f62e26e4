"""Compiled Hill-type muscles (SPEC sec. 4b) and the packed layout of their parameters.

The model, its curves and why its arithmetic is written as it is are
described in :mod:`musculo.physics.hill`, which validates input and calls
these. The packed parameters are defined here, where they are packed
(:func:`complete`): one row per muscle, the columns :data:`HILL_COLUMNS`
then :data:`DERIVED_COLUMNS`.
"""

from __future__ import annotations

import math

import llvmlite.ir as llvm_ir
import numpy as np
from numba.core import types as nb_types
from numba.core.extending import intrinsic, overload

from .._jit import jit
from ._dynamics import (
    accel,
    accel_lanes,
    geometry,
    geometry_lengths_lanes,
    rk4_add_lanes,
    rk4_finish_lanes,
    rk4_point_lanes,
    rk4_stage,
    rk4_start_lanes,
)

#: Columns of the packed Hill parameters, one row per muscle (N, m, dimensionless, s).
HILL_COLUMNS = (
    "force",
    "lo",
    "hi",
    "range0",
    "range1",
    "lmin",
    "lmax",
    "vmax",
    "fpmax",
    "fvmax",
    "tau_act",
    "tau_deact",
)
N_HILL = len(HILL_COLUMNS)
F0, LO, HI, R0, R1, LMIN, LMAX, VMAX, FPMAX, FVMAX, TAU_ACT, TAU_DEACT = range(N_HILL)
#: Constants derived from the parameters, once per run, appended to each row
#: (:func:`complete`): the curves' knots and the reciprocals of their divisors.
DERIVED_COLUMNS = (
    "L0",
    "1/(L0 vmax)",
    "a",
    "b",
    "1/(a-lmin)",
    "1/(1-a)",
    "1/(b-1)",
    "1/(lmax-b)",
    "y",
    "1/y",
    "1/tau_act",
    "1/tau_deact",
    "1/L0",
    "F0 fpmax/2",
    "F0 fpmax",
)
N_PACKED = N_HILL + len(DERIVED_COLUMNS)
(KL0, INV_V, KA, KB, INV_A, INV_1A, INV_B1, INV_LB, KY, INV_Y, INV_TA, INV_TD, INV_L0, KFP2, KFP) = range(
    N_HILL, N_PACKED
)
#: Columns of the (m, N_WORK) scratch of a Hill-muscle step, one row per muscle:
#: tension (N), activation rate (1/s), the rates' RK4 sum, command, activation.
W_TENSION, W_RATE, W_TOTAL, W_CMD, W_ACT = range(5)
N_WORK = 5
#: The activation mappings of ``controller.activation``, as the kernel codes them.
INVERSE, PROPORTIONAL = 0, 1

MINVAL = 1e-15  # MuJoCo's mjMINVAL


@intrinsic
def fma(typingctx, a, b, c):
    """a * b + c with one rounding (LLVM's llvm.fma.f64)."""
    sig = nb_types.float64(nb_types.float64, nb_types.float64, nb_types.float64)

    def codegen(context, builder, signature, args):
        f64 = llvm_ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [f64], llvm_ir.FunctionType(f64, [f64, f64, f64]))
        return builder.call(fn, args)

    return sig, codegen


def quotient(n, d, inv):
    """n / d, correctly rounded, given ``inv``, the correctly rounded 1 / d.

    Run uncompiled it is the division itself. Compiled it is Markstein's
    correction of the product with the reciprocal: q = n inv, r = n - q d
    (exact, by a fused multiply-add), n / d = q + r inv rounded once, which
    is the correctly rounded quotient for finite n, d and a quotient in the
    normal range (a test checks it against the division). It takes a
    multiplication and two fused multiply-adds, which pipeline, where a
    division occupies the divider for several cycles.
    """
    return n / d


@overload(quotient)
def quotient_compiled(n, d, inv):
    def impl(n, d, inv):
        q = n * inv
        return fma(fma(-q, d, n), inv, q)

    return impl


@jit(inline="always")
def lane_curve_constants(p, i):
    """What the curves of entry i of ``p`` (N_PACKED, k) read, loaded at once, for :func:`curves_of`.

    (F0, LO, R0, KL0, INV_L0, INV_V, KY, FVMAX, INV_Y, LMIN, KA, INV_A,
    INV_1A, KB, INV_B1, KFP2, KFP, LMAX, INV_LB). ``p`` has the parameters
    on its first axis: the lanes' layout (N_PACKED, m n), muscle by run, or
    a run's (m, N_PACKED) transposed (:func:`curve_constants`).
    """
    return (
        p[F0, i], p[LO, i], p[R0, i], p[KL0, i], p[INV_L0, i], p[INV_V, i], p[KY, i], p[FVMAX, i],
        p[INV_Y, i], p[LMIN, i], p[KA, i], p[INV_A, i], p[INV_1A, i], p[KB, i], p[INV_B1, i],
        p[KFP2, i], p[KFP, i], p[LMAX, i], p[INV_LB, i],
    )  # fmt: skip


@jit(inline="always")
def curve_constants(p, j):
    """:func:`lane_curve_constants` of muscle j of a run's packed parameters ``p`` (m, N_PACKED)."""
    return lane_curve_constants(p.T, j)


@jit(inline="always")
def curves_of(k, length, vel):
    """(F0 FL(L) FV(V), F0 FP(L)) of a muscle with constants ``k`` (:func:`curve_constants`), in N.

    ``length`` in m, ``vel`` in m/s. The active force at full activation and
    the passive force: the negatives of MuJoCo's mju_muscleGain and
    mju_muscleBias, term for term; each division by a constant other than L0
    is a product with its reciprocal (:func:`complete`), which changes the
    result by a few units in the last place (the normalised length L, on
    which the steep passive force hangs, is computed exactly as MuJoCo does).
    FL and FP share one test of L against their knots, and F0 fpmax / 2 and
    F0 fpmax are constants of the run: the products are those of MuJoCo's
    expressions, in their order.

    The constants arrive loaded, so that the branches below only choose
    between values: a loop over runs side by side then compiles to vector
    code (a branch that loads cannot be turned into a selection).
    """
    f0, lo, r0, kl0, inv_l0, inv_v, ky, fvmax, inv_y, lmin = k[:10]
    ka, inv_a, inv_1a, kb, inv_b1, kfp2, kfp, lmax, inv_lb = k[10:]
    L = r0 + quotient(length - lo, kl0, inv_l0)
    V = vel * inv_v
    if V <= -1.0:
        FV = 0.0
    elif V <= 0.0:
        FV = (V + 1.0) * (V + 1.0)
    else:
        y = ky
        if V <= y:
            FV = fvmax - (y - V) * (y - V) * inv_y
        else:
            FV = fvmax
    if L <= 1.0:
        passive = 0.0
        if L < lmin:
            FL = 0.0
        elif L <= ka:
            x = (L - lmin) * inv_a
            FL = 0.5 * x * x
        else:
            x = (1.0 - L) * inv_1a
            FL = 1.0 - 0.5 * x * x
    elif L <= kb:
        x = (L - 1.0) * inv_b1
        FL = 1.0 - 0.5 * x * x
        passive = kfp2 * x * x
    else:
        x = (L - kb) * inv_b1
        passive = kfp * (0.5 + x)
        if L <= lmax:
            x = (lmax - L) * inv_lb
            FL = 0.5 * x * x
        else:
            FL = 0.0
    return f0 * FL * FV, passive


@jit(inline="always")
def curves_at(p, j, length, vel):
    """(F0 FL(L) FV(V), F0 FP(L)) of muscle j at ``length`` (m), ``vel`` (m/s), in N (:func:`curves_of`)."""
    return curves_of(curve_constants(p, j), length, vel)


def complete(params) -> np.ndarray:
    """The (m, N_HILL) parameters with their derived constants appended: (m, N_PACKED).

    The knots and divisors are MuJoCo's expressions (mjMINVAL guards
    included); an array that already has them is returned as a copy.
    """
    p = np.array(params, dtype=np.float64, ndmin=2)
    if p.shape[1] == N_PACKED:
        return p
    out = np.empty((p.shape[0], N_PACKED))
    out[:, :N_HILL] = p
    L0 = (p[:, HI] - p[:, LO]) / np.maximum(MINVAL, p[:, R1] - p[:, R0])
    a = 0.5 * (p[:, LMIN] + 1.0)
    b = 0.5 * (1.0 + p[:, LMAX])
    y = p[:, FVMAX] - 1.0
    out[:, KL0] = np.maximum(MINVAL, L0)
    out[:, INV_V] = 1.0 / np.maximum(MINVAL, L0 * p[:, VMAX])
    out[:, KA] = a
    out[:, KB] = b
    out[:, INV_A] = 1.0 / np.maximum(MINVAL, a - p[:, LMIN])
    out[:, INV_1A] = 1.0 / np.maximum(MINVAL, 1.0 - a)
    out[:, INV_B1] = 1.0 / np.maximum(MINVAL, b - 1.0)
    out[:, INV_LB] = 1.0 / np.maximum(MINVAL, p[:, LMAX] - b)
    out[:, KY] = y
    out[:, INV_Y] = 1.0 / np.maximum(MINVAL, y)
    out[:, INV_TA] = 1.0 / np.maximum(MINVAL, p[:, TAU_ACT])
    out[:, INV_TD] = 1.0 / np.maximum(MINVAL, p[:, TAU_DEACT])
    out[:, INV_L0] = 1.0 / out[:, KL0]
    out[:, KFP2] = p[:, F0] * p[:, FPMAX] * 0.5
    out[:, KFP] = p[:, F0] * p[:, FPMAX]
    return out


@jit(inline="always")
def rate_of(inv_ta, inv_td, ctrlclamp, act):
    """d act/dt (1/s) for a command already in [0, 1], given 1/tau_act and 1/tau_deact (1/s).

    tau = tau_act (0.5 + 1.5 act) if ctrl > act, else tau_deact / (0.5 + 1.5
    act), act clamped to [0, 1] in tau; the time constants enter as their
    reciprocals (:func:`complete`).
    """
    actclamp = min(max(act, 0.0), 1.0)
    dctrl = ctrlclamp - act
    scale = 0.5 + 1.5 * actclamp
    if dctrl > 0.0:
        return dctrl * inv_ta / scale
    return dctrl * scale * inv_td


@jit(inline="always")
def lane_rate_held(p, i, ctrlclamp, act):
    """:func:`rate_of` of entry i of ``p`` (N_PACKED, k) (see :func:`lane_curve_constants`)."""
    return rate_of(p[INV_TA, i], p[INV_TD, i], ctrlclamp, act)


@jit(inline="always")
def rate_held(p, j, ctrlclamp, act):
    """d act/dt (1/s) of muscle j for a command already in [0, 1] (:func:`rate_of`; see :func:`rate`)."""
    return lane_rate_held(p.T, j, ctrlclamp, act)


@jit(inline="always")
def rate(p, j, ctrl, act):
    """d act/dt of muscle j (1/s): MuJoCo's mju_muscleDynamics without smoothing."""
    return rate_held(p, j, min(max(ctrl, 0.0), 1.0), act)


@jit(inline="always")
def command(mode, force, desired, active, passive):
    """The command in [0, 1] for a desired tension (N); and 1 if it is infeasible, else 0.

    ``mode`` INVERSE: (desired - passive) / max(active, 1e-9), clipped;
    PROPORTIONAL: desired / F0, clipped. Infeasible: the desired tension lies
    below the passive force or above the force at full activation.
    """
    if mode == PROPORTIONAL:
        u = desired / force
    else:
        u = (desired - passive) / max(active, 1e-9)
    u = min(max(u, 0.0), 1.0)
    bad = 1 if (desired < passive or desired > active + passive) else 0
    return u, bad


@jit(inline="always")
def sampled(p, mode, first, j, desired, active, passive, u, act, alpha, ctrl_rec, act_rec, k):
    """Muscle j at control sample ``k``: its command, and the sample's records.

    ``desired`` is the controller's tension (N), ``active`` and ``passive``
    F0 FL FV and F0 FP there (N). Writes the command to ``u[j]`` and
    ``ctrl_rec[k, j]``, on the ``first`` sample also to the activation
    ``act[j]``, the activation to ``act_rec[k, j]`` and the produced tension
    to ``alpha[k, j]``. Returns (command, activation, 1 if the desired
    tension is infeasible else 0).
    """
    uj, bad = command(mode, p[j, F0], desired, active, passive)
    u[j] = uj
    ctrl_rec[k, j] = uj
    if first:
        act[j] = uj
    aj = act[j]
    act_rec[k, j] = aj
    alpha[k, j] = active * aj + passive
    return uj, aj, bad


@jit(inline="always")
def first_stage(p, j, active, passive, uj, aj, work):
    """The first RK4 stage of muscle j: tension and activation rate into ``work`` (m, N_WORK).

    Columns W_TENSION and W_RATE, the rate also to W_TOTAL, the first term
    of the rates' RK4 sum, for :func:`hill_step`; ``uj`` is the command,
    ``aj`` the activation.
    """
    work[j, W_TENSION] = active * aj + passive
    r = rate_held(p, j, uj, aj)
    work[j, W_RATE] = r
    work[j, W_TOTAL] = r


@jit(inline="always")
def hill_sample(p, mode, first, desired, q, W, w1, w2, u, act, alpha, ctrl_rec, act_rec, k, work):
    """The muscles at control sample ``k``: commands ``u``, produced tensions ``alpha[k]``.

    ``desired`` (m,) are the controller's tensions (N), ``q`` and ``W`` the
    muscle lengths and moment arms at the sample and ``(w1, w2)`` the joint
    speeds (rad/s): each muscle's velocity is -W^T dtheta. On the ``first``
    sample each activation ``act`` is set to its command. The commands and
    activations are also recorded in ``ctrl_rec[k]`` and ``act_rec[k]``
    (:func:`sampled`). Returns the number of muscles whose desired tension
    is infeasible there.

    The tensions and activation rates at the sample are also the first RK4
    stage of the period, left in ``work`` (m, N_WORK) for :func:`hill_step`
    (:func:`first_stage`; the kernel's ``u`` and ``act`` are that scratch's
    columns W_CMD and W_ACT).
    """
    bad = 0
    for j in range(q.shape[0]):
        vel = -(W[0, j] * w1 + W[1, j] * w2)
        active, passive = curves_at(p, j, q[j], vel)
        uj, aj, b = sampled(
            p, mode, first, j, desired[j], active, passive, u, act, alpha, ctrl_rec, act_rec, k
        )
        bad += b
        first_stage(p, j, active, passive, uj, aj, work)
    return bad


@jit(_nrt=False)
def hill_commands(p, mode, first, desired, active, passive, u, act, alpha, ctrl_rec, act_rec, k):
    """:func:`hill_sample` for a plant that computes the curves itself (a MuJoCo model).

    ``active`` and ``passive`` (m,) are F0 FL FV and F0 FP at the sample, N.
    """
    bad = 0
    for j in range(active.shape[0]):
        bad += sampled(
            p, mode, first, j, desired[j], active[j], passive[j], u, act, alpha, ctrl_rec, act_rec, k
        )[2]
    return bad


@jit(_nrt=False)
def hill_state(p, q, W, w1, w2, work):
    """The first RK4 stage at a state that is not a sample (:func:`first_stage`).

    ``q`` and ``W`` hold the muscle geometry at the state, ``(w1, w2)`` the
    joint speeds (rad/s); the commands W_CMD and activations W_ACT of
    ``work`` are those of the step.
    """
    for j in range(q.shape[0]):
        vel = -(W[0, j] * w1 + W[1, j] * w2)
        active, passive = curves_at(p, j, q[j], vel)
        first_stage(p, j, active, passive, work[j, W_CMD], work[j, W_ACT], work)


@jit(_nrt=False)
def hill_step(arm, sites, p, state, dt, q, W, trig, work):
    """One classical RK4 step of [theta, dtheta, act] of length ``dt`` (s), commands held.

    ``work`` (m, N_WORK) holds per muscle the tension, the activation rate,
    the rates' RK4 sum, the command in [0, 1] and the activation (columns
    W_TENSION ... W_ACT). On entry ``W`` and ``trig`` hold the geometry at
    ``state`` and the first three columns the first stage there
    (:func:`hill_sample` or :func:`hill_state`). After the step every
    activation is clamped to [0, 1] (MuJoCo's ``actlimited`` muscle
    activation).

    The shape is that of :func:`musculo.physics._dynamics.rk4_step_at` with
    the activations added; it is compiled apart from the kernel (not
    inlined), where it runs faster.
    """
    m = q.shape[0]
    t1, t2, w1, w2 = state[0], state[1], state[2], state[3]
    tau1 = 0.0
    tau2 = 0.0
    for j in range(m):
        tau1 += W[0, j] * work[j, W_TENSION]
        tau2 += W[1, j] * work[j, W_TENSION]
    c1, _, c2, s2, c12, _ = trig
    a1, a2 = accel(arm, s2, c2, c1, c12, w1, w2, tau1, tau2)
    h = 0.5 * dt
    v1, v2 = w1, w2
    sum_v1, sum_v2 = w1, w2
    sum_a1, sum_a2 = a1, a2
    for st in range(3):
        c = h if st < 2 else dt
        weight = 2.0 if st < 2 else 1.0
        p1 = t1 + c * v1
        p2 = t2 + c * v2
        v1 = w1 + c * a1
        v2 = w2 + c * a2
        c1, _, c2, s2, c12, _ = geometry(arm, sites, p1, p2, q, W)
        tau1 = 0.0
        tau2 = 0.0
        for j in range(m):
            stage = work[j, W_ACT] + c * work[j, W_RATE]
            w0j = W[0, j]
            w1j = W[1, j]
            vel = -(w0j * v1 + w1j * v2)
            active, passive = curves_at(p, j, q[j], vel)
            t = active * stage + passive
            tau1 += w0j * t
            tau2 += w1j * t
            r = rate_held(p, j, work[j, W_CMD], stage)
            work[j, W_RATE] = r
            work[j, W_TOTAL] += weight * r
        a1, a2 = accel(arm, s2, c2, c1, c12, v1, v2, tau1, tau2)
        sum_v1 += weight * v1
        sum_v2 += weight * v2
        sum_a1 += weight * a1
        sum_a2 += weight * a2
    s = dt / 6.0
    state[0] = t1 + s * sum_v1
    state[1] = t2 + s * sum_v2
    state[2] = w1 + s * sum_a1
    state[3] = w2 + s * sum_a2
    for j in range(m):
        work[j, W_ACT] = min(max(work[j, W_ACT] + s * work[j, W_TOTAL], 0.0), 1.0)


# --------------------------------------------------------------------------
# the same, for n runs side by side (the batch's lanes)
# --------------------------------------------------------------------------
# As in musculo.physics._dynamics: the runs on the last axis, every loop over
# runs innermost, the arithmetic per run that of the functions above (the same
# helpers), so that each run gets the bits it gets alone. The lanes' arrays
# are C-ordered with exactly n runs: the parameters ``p`` (N_PACKED, m, n), the
# scratch ``work`` (N_LANE_WORK, m, n) (per muscle and run the columns of the
# one-run scratch, then the muscle's velocity), the lengths ``q`` (m, n) and
# moment arms ``W`` (2, m, n). What is computed muscle by muscle and run by
# run runs as one loop over the m n pairs (:func:`_flat`): a loop over the n
# runs of one muscle is too short for the vector code LLVM makes of it, which
# first tests that the many arrays it reads and writes do not overlap.

#: Rows of the lanes' (N_LANE_WORK, m, n) muscle scratch: those of the one-run
#: scratch (W_TENSION ... W_ACT), then W_VEL, each muscle's velocity (m/s).
W_VEL = N_WORK
N_LANE_WORK = N_WORK + 1


@jit(inline="always")
def _flat(a):
    """A C-ordered array (m, n) as (m n,): the same memory."""
    return a.reshape(a.shape[0] * a.shape[1])


@jit(inline="always")
def _flat_rows(a):
    """A C-ordered array (k, m, n) as (k, m n): the same memory."""
    return a.reshape((a.shape[0], a.shape[1] * a.shape[2]))


@jit(inline="always")
def _velocities(W, w1, w2, work, m, n):
    """Each muscle's velocity -W^T dtheta (m/s) of runs 0..n-1 into ``work[W_VEL]``."""
    for j in range(m):
        for l in range(n):
            work[W_VEL, j, l] = -(W[0, j, l] * w1[l] + W[1, j, l] * w2[l])


@jit(_nrt=False)
def hill_sample_lanes(p, mode, first, desired, q, W, w1, w2, work, produced, flags, bad):
    """:func:`hill_sample` of the n runs of the lanes: commands, activations, first RK4 stage in ``work``.

    ``desired`` (m, n) are the controllers' tensions (N), ``q`` and ``W`` the
    muscle geometry at the sample, ``w1``, ``w2`` (n,) the joint speeds
    (rad/s). Writes the produced tensions (N) to ``produced`` (m, n) and
    each run's number of infeasible muscles to ``bad`` (n,) (``flags`` (m, n)
    is integer scratch).
    """
    m, n = q.shape
    _velocities(W, w1, w2, work, m, n)
    pf, wf, qf, df, tf, ff = (
        _flat_rows(p),
        _flat_rows(work),
        _flat(q),
        _flat(desired),
        _flat(produced),
        _flat(flags),
    )
    for i in range(m * n):
        active, passive = curves_of(lane_curve_constants(pf, i), qf[i], wf[W_VEL, i])
        uj, b = command(mode, pf[F0, i], df[i], active, passive)
        wf[W_CMD, i] = uj
        aj = uj if first else wf[W_ACT, i]
        wf[W_ACT, i] = aj
        tf[i] = active * aj + passive
        ff[i] = b
    for i in range(m * n):
        wf[W_TENSION, i] = tf[i]
        r = lane_rate_held(pf, i, wf[W_CMD, i], wf[W_ACT, i])
        wf[W_RATE, i] = r
        wf[W_TOTAL, i] = r
    for l in range(n):
        bad[l] = 0
    for j in range(m):
        for l in range(n):
            bad[l] += flags[j, l]


@jit(_nrt=False)
def hill_state_lanes(p, q, W, w1, w2, work):
    """:func:`hill_state` of the n runs of the lanes (see :func:`hill_sample_lanes`)."""
    m, n = q.shape
    _velocities(W, w1, w2, work, m, n)
    pf, wf, qf = _flat_rows(p), _flat_rows(work), _flat(q)
    for i in range(m * n):
        active, passive = curves_of(lane_curve_constants(pf, i), qf[i], wf[W_VEL, i])
        aj = wf[W_ACT, i]
        wf[W_TENSION, i] = active * aj + passive
        r = lane_rate_held(pf, i, wf[W_CMD, i], aj)
        wf[W_RATE, i] = r
        wf[W_TOTAL, i] = r


@jit(_nrt=False)
def hill_stage_lanes(p, q, W, v1, v2, c, weight, work, tau1, tau2):
    """The muscles' part of an RK4 stage of :func:`hill_step` for the n runs of the lanes.

    At the stage's geometry ``q``, ``W`` and joint speeds ``v1``, ``v2``
    (n,), with activations act + c rate: the joint torques into ``tau1``,
    ``tau2`` (n,), the stage's rates into ``work`` and, times ``weight``,
    into the rates' RK4 sum. The stage's tensions are left in
    ``work[W_TENSION]`` (N), summed into the torques muscle by muscle, as
    :func:`hill_step` sums them.
    """
    m, n = q.shape
    _velocities(W, v1, v2, work, m, n)
    pf, wf, qf = _flat_rows(p), _flat_rows(work), _flat(q)
    for i in range(m * n):
        stage = wf[W_ACT, i] + c * wf[W_RATE, i]
        active, passive = curves_of(lane_curve_constants(pf, i), qf[i], wf[W_VEL, i])
        wf[W_TENSION, i] = active * stage + passive
        r = lane_rate_held(pf, i, wf[W_CMD, i], stage)
        wf[W_RATE, i] = r
        wf[W_TOTAL, i] += weight * r
    for l in range(n):
        tau1[l] = 0.0
        tau2[l] = 0.0
    for j in range(m):
        for l in range(n):
            tau1[l] += W[0, j, l] * work[W_TENSION, j, l]
            tau2[l] += W[1, j, l] * work[W_TENSION, j, l]


@jit(_nrt=False)
def hill_step_lanes(arm, sites, p, state, dt, q, W, trig, work, rk):
    """:func:`hill_step` of the n runs of the lanes: ``state`` (4, n), commands held.

    On entry ``q``, ``W`` and ``trig`` (6, n) hold the geometry at the state
    and ``work`` its first stage (:func:`hill_sample_lanes` or
    :func:`hill_state_lanes`); ``rk`` is (N_RK4_WORK, n) scratch (the steps
    of :func:`~musculo.physics._dynamics.rk4_step_lanes`, the stages'
    derivatives with the activations).
    """
    a1, a2, p1, p2, v1, v2, tau1, tau2 = rk[0], rk[1], rk[2], rk[3], rk[4], rk[5], rk[10], rk[11]
    m, n = q.shape
    rk4_start_lanes(arm, trig, W, work[W_TENSION], state, rk, n)
    for st in range(3):
        c, weight = rk4_stage(st, dt)
        rk4_point_lanes(state, rk, c, n)
        geometry_lengths_lanes(arm, sites, p1, p2, trig, q, W, n)
        hill_stage_lanes(p, q, W, v1, v2, c, weight, work, tau1, tau2)
        accel_lanes(arm, trig, tau1, tau2, v1, v2, a1, a2, n)
        rk4_add_lanes(rk, weight, n)
    s = rk4_finish_lanes(state, rk, dt, n)
    wf = _flat_rows(work)
    for i in range(m * n):
        wf[W_ACT, i] = min(max(wf[W_ACT, i] + s * wf[W_TOTAL, i], 0.0), 1.0)


@jit
def length_range_grid(arm, sites, n, out):
    """Min and max of each muscle's length (m) over theta1, theta2 in [0, pi], n x n grid."""
    theta = np.empty((n * n, 2))
    for a in range(n):
        for b in range(n):
            theta[a * n + b, 0] = math.pi * a / (n - 1)
            theta[a * n + b, 1] = math.pi * b / (n - 1)
    length_extremes(arm, sites, theta, out)


@jit
def length_extremes(arm, sites, theta, out):
    """Min and max of each muscle's length (m) over the postures ``theta`` (n, 2), rad."""
    m = sites.shape[0]
    q = np.empty(m)
    W = np.empty((2, m))
    for j in range(m):
        out[j, 0] = math.inf
        out[j, 1] = -math.inf
    for k in range(theta.shape[0]):
        geometry(arm, sites, theta[k, 0], theta[k, 1], q, W)
        for j in range(m):
            if q[j] < out[j, 0]:
                out[j, 0] = q[j]
            if q[j] > out[j, 1]:
                out[j, 1] = q[j]


@jit
def curves_rows(p, length, vel, out):
    for j in range(p.shape[0]):
        out[j, 0], out[j, 1] = curves_at(p, j, length[j], vel[j])


@jit
def rates_rows(p, ctrl, act, out):
    for j in range(p.shape[0]):
        out[j] = rate(p, j, ctrl[j], act[j])


@jit
def commands_rows(p, mode, desired, active, passive, out):
    for j in range(p.shape[0]):
        out[j] = command(mode, p[j, F0], desired[j], active[j], passive[j])[0]
