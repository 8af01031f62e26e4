"""Hill-type muscles: MuJoCo's muscle model (SPEC sec. 4b).

The force-length, force-velocity and passive curves and the activation
dynamics are those of MuJoCo's ``mju_muscleGain``, ``mju_muscleBias`` and
``mju_muscleDynamics`` (without smoothing), written with the same arithmetic
so that the two agree to rounding: each division by a constant is a product
with its reciprocal, computed once per run, except the normalisation of the
length, which is the correctly rounded quotient itself (:func:`_quotient`).
Per muscle j the parameters are one row of a packed (m, :data:`N_PACKED`)
array (:func:`hill_parameters`): the parameters :data:`HILL_COLUMNS` and the
constants derived from them (:func:`complete`).

* L0 = (hi - lo) / (r1 - r0), L = r0 + (len - lo) / L0, V = vel / (L0 vmax);
* tension = F0 (FL(L) FV(V) act + FP(L)) in N, pulling;
* d act/dt = (ctrl - act) / tau, tau = tau_act (0.5 + 1.5 act) if ctrl > act,
  else tau_deact / (0.5 + 1.5 act) (act clamped to [0, 1] in tau).

The activations are part of the plant's state: :func:`_hill_step` is the
classical RK4 step of the state [theta, dtheta, act] with the commands held,
each activation clamped to [0, 1] after the step as MuJoCo does with
``actlimited``. As elsewhere in :mod:`musculo.physics` the ``_`` functions
are the compiled core and the public ones validate and call them.
"""

from __future__ import annotations

import math
import warnings
from functools import lru_cache

import llvmlite.ir as llvm_ir
import numpy as np
from numba.core import types as nb_types
from numba.core.extending import intrinsic, overload

from .._jit import jit
from ..config.hill import HillMuscles
from ..config.params import ArmParameters, MuscleGeometry
from ..errors import ParameterError, SetupWarning
from .dynamics import _accel, _geometry

__all__ = [
    "DERIVED_COLUMNS",
    "HILL_COLUMNS",
    "N_HILL",
    "N_PACKED",
    "complete",
    "activation_rate",
    "check_length_range",
    "default_length_range",
    "hill_parameters",
    "muscle_curves",
    "muscle_tension",
    "muscle_command",
]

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

_MINVAL = 1e-15  # MuJoCo's mjMINVAL


@intrinsic
def _fma(typingctx, a, b, c):
    """a * b + c with one rounding (LLVM's llvm.fma.f64)."""
    sig = nb_types.float64(nb_types.float64, nb_types.float64, nb_types.float64)

    def codegen(context, builder, signature, args):
        f64 = llvm_ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [f64], llvm_ir.FunctionType(f64, [f64, f64, f64]))
        return builder.call(fn, args)

    return sig, codegen


def _quotient(n, d, inv):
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


@overload(_quotient)
def _quotient_compiled(n, d, inv):
    def impl(n, d, inv):
        q = n * inv
        return _fma(_fma(-q, d, n), inv, q)

    return impl


@jit(inline="always")
def _terms(p, j, length, vel):
    """(F0 FL(L) FV(V), F0 FP(L)) of muscle j at ``length`` (m) and ``vel`` (m/s), in N.

    The active force at full activation and the passive force: the negatives
    of MuJoCo's mju_muscleGain and mju_muscleBias, term for term; each
    division by a constant other than L0 is a product with its reciprocal
    (:func:`complete`), which changes the result by a few units in the last
    place (the normalised length L, on which the steep passive force hangs,
    is computed exactly as MuJoCo does). FL and FP share one test of L
    against their knots, and F0 fpmax / 2 and F0 fpmax are constants of the
    run: the products are those of MuJoCo's expressions, in their order.
    """
    L = p[j, R0] + _quotient(length - p[j, LO], p[j, KL0], p[j, INV_L0])
    V = vel * p[j, INV_V]
    if V <= -1.0:
        FV = 0.0
    elif V <= 0.0:
        FV = (V + 1.0) * (V + 1.0)
    else:
        y = p[j, KY]
        if V <= y:
            FV = p[j, FVMAX] - (y - V) * (y - V) * p[j, INV_Y]
        else:
            FV = p[j, FVMAX]
    if L <= 1.0:
        passive = 0.0
        if L < p[j, LMIN]:
            FL = 0.0
        elif L <= p[j, KA]:
            x = (L - p[j, LMIN]) * p[j, INV_A]
            FL = 0.5 * x * x
        else:
            x = (1.0 - L) * p[j, INV_1A]
            FL = 1.0 - 0.5 * x * x
    elif L <= p[j, KB]:
        x = (L - 1.0) * p[j, INV_B1]
        FL = 1.0 - 0.5 * x * x
        passive = p[j, KFP2] * x * x
    else:
        x = (L - p[j, KB]) * p[j, INV_B1]
        passive = p[j, KFP] * (0.5 + x)
        if L <= p[j, LMAX]:
            x = (p[j, LMAX] - L) * p[j, INV_LB]
            FL = 0.5 * x * x
        else:
            FL = 0.0
    return p[j, F0] * FL * FV, passive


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
    L0 = (p[:, HI] - p[:, LO]) / np.maximum(_MINVAL, p[:, R1] - p[:, R0])
    a = 0.5 * (p[:, LMIN] + 1.0)
    b = 0.5 * (1.0 + p[:, LMAX])
    y = p[:, FVMAX] - 1.0
    out[:, KL0] = np.maximum(_MINVAL, L0)
    out[:, INV_V] = 1.0 / np.maximum(_MINVAL, L0 * p[:, VMAX])
    out[:, KA] = a
    out[:, KB] = b
    out[:, INV_A] = 1.0 / np.maximum(_MINVAL, a - p[:, LMIN])
    out[:, INV_1A] = 1.0 / np.maximum(_MINVAL, 1.0 - a)
    out[:, INV_B1] = 1.0 / np.maximum(_MINVAL, b - 1.0)
    out[:, INV_LB] = 1.0 / np.maximum(_MINVAL, p[:, LMAX] - b)
    out[:, KY] = y
    out[:, INV_Y] = 1.0 / np.maximum(_MINVAL, y)
    out[:, INV_TA] = 1.0 / np.maximum(_MINVAL, p[:, TAU_ACT])
    out[:, INV_TD] = 1.0 / np.maximum(_MINVAL, p[:, TAU_DEACT])
    out[:, INV_L0] = 1.0 / out[:, KL0]
    out[:, KFP2] = p[:, F0] * p[:, FPMAX] * 0.5
    out[:, KFP] = p[:, F0] * p[:, FPMAX]
    return out


@jit(inline="always")
def _rate_held(p, j, ctrlclamp, act):
    """d act/dt (1/s) of muscle j for a command already in [0, 1] (see :func:`_rate`).

    tau = tau_act (0.5 + 1.5 act) if ctrl > act, else tau_deact / (0.5 + 1.5
    act), act clamped to [0, 1] in tau; the time constants enter as their
    reciprocals (:func:`complete`).
    """
    actclamp = min(max(act, 0.0), 1.0)
    dctrl = ctrlclamp - act
    scale = 0.5 + 1.5 * actclamp
    if dctrl > 0.0:
        return dctrl * p[j, INV_TA] / scale
    return dctrl * scale * p[j, INV_TD]


@jit(inline="always")
def _rate(p, j, ctrl, act):
    """d act/dt of muscle j (1/s): MuJoCo's mju_muscleDynamics without smoothing."""
    return _rate_held(p, j, min(max(ctrl, 0.0), 1.0), act)


@jit(inline="always")
def _command(mode, force, desired, active, passive):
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
def _sampled(p, mode, first, j, desired, active, passive, u, act, alpha, ctrl_rec, act_rec, k):
    """Muscle j at control sample ``k``: its command, and the sample's records.

    ``desired`` is the controller's tension (N), ``active`` and ``passive``
    F0 FL FV and F0 FP there (N). Writes the command to ``u[j]`` and
    ``ctrl_rec[k, j]``, on the ``first`` sample also to the activation
    ``act[j]``, the activation to ``act_rec[k, j]`` and the produced tension
    to ``alpha[k, j]``. Returns (command, activation, 1 if the desired
    tension is infeasible else 0).
    """
    uj, bad = _command(mode, p[j, F0], desired, active, passive)
    u[j] = uj
    ctrl_rec[k, j] = uj
    if first:
        act[j] = uj
    aj = act[j]
    act_rec[k, j] = aj
    alpha[k, j] = active * aj + passive
    return uj, aj, bad


@jit(inline="always")
def _first_stage(p, j, active, passive, uj, aj, work):
    """The first RK4 stage of muscle j: tension and activation rate into ``work`` (m, N_WORK).

    Columns W_TENSION and W_RATE, the rate also to W_TOTAL, the first term
    of the rates' RK4 sum, for :func:`_hill_step`; ``uj`` is the command,
    ``aj`` the activation.
    """
    work[j, W_TENSION] = active * aj + passive
    r = _rate_held(p, j, uj, aj)
    work[j, W_RATE] = r
    work[j, W_TOTAL] = r


@jit(inline="always")
def _hill_sample(p, mode, first, desired, q, W, w1, w2, u, act, alpha, ctrl_rec, act_rec, k, work):
    """The muscles at control sample ``k``: commands ``u``, produced tensions ``alpha[k]``.

    ``desired`` (m,) are the controller's tensions (N), ``q`` and ``W`` the
    muscle lengths and moment arms at the sample and ``(w1, w2)`` the joint
    speeds (rad/s): each muscle's velocity is -W^T dtheta. On the ``first``
    sample each activation ``act`` is set to its command. The commands and
    activations are also recorded in ``ctrl_rec[k]`` and ``act_rec[k]``
    (:func:`_sampled`). Returns the number of muscles whose desired tension
    is infeasible there.

    The tensions and activation rates at the sample are also the first RK4
    stage of the period, left in ``work`` (m, N_WORK) for :func:`_hill_step`
    (:func:`_first_stage`; the kernel's ``u`` and ``act`` are that scratch's
    columns W_CMD and W_ACT).
    """
    bad = 0
    for j in range(q.shape[0]):
        vel = -(W[0, j] * w1 + W[1, j] * w2)
        active, passive = _terms(p, j, q[j], vel)
        uj, aj, b = _sampled(
            p, mode, first, j, desired[j], active, passive, u, act, alpha, ctrl_rec, act_rec, k
        )
        bad += b
        _first_stage(p, j, active, passive, uj, aj, work)
    return bad


@jit(_nrt=False)
def _hill_commands(p, mode, first, desired, active, passive, u, act, alpha, ctrl_rec, act_rec, k):
    """:func:`_hill_sample` for a plant that computes the curves itself (a MuJoCo model).

    ``active`` and ``passive`` (m,) are F0 FL FV and F0 FP at the sample, N.
    """
    bad = 0
    for j in range(active.shape[0]):
        bad += _sampled(
            p, mode, first, j, desired[j], active[j], passive[j], u, act, alpha, ctrl_rec, act_rec, k
        )[2]
    return bad


@jit(_nrt=False)
def _hill_state(p, q, W, w1, w2, work):
    """The first RK4 stage at a state that is not a sample (:func:`_first_stage`).

    ``q`` and ``W`` hold the muscle geometry at the state, ``(w1, w2)`` the
    joint speeds (rad/s); the commands W_CMD and activations W_ACT of
    ``work`` are those of the step.
    """
    for j in range(q.shape[0]):
        vel = -(W[0, j] * w1 + W[1, j] * w2)
        active, passive = _terms(p, j, q[j], vel)
        _first_stage(p, j, active, passive, work[j, W_CMD], work[j, W_ACT], work)


@jit(_nrt=False)
def _hill_step(arm, sites, p, state, dt, q, W, trig, work):
    """One classical RK4 step of [theta, dtheta, act] of length ``dt`` (s), commands held.

    ``work`` (m, N_WORK) holds per muscle the tension, the activation rate,
    the rates' RK4 sum, the command in [0, 1] and the activation (columns
    W_TENSION ... W_ACT). On entry ``W`` and ``trig`` hold the geometry at
    ``state`` and the first three columns the first stage there
    (:func:`_hill_sample` or :func:`_hill_state`). After the step every
    activation is clamped to [0, 1] (MuJoCo's ``actlimited`` muscle
    activation).

    The shape is that of :func:`musculo.physics.dynamics._rk4_step_at` with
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
    a1, a2 = _accel(arm, s2, c2, c1, c12, w1, w2, tau1, tau2)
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
        c1, _, c2, s2, c12, _ = _geometry(arm, sites, p1, p2, q, W)
        tau1 = 0.0
        tau2 = 0.0
        for j in range(m):
            stage = work[j, W_ACT] + c * work[j, W_RATE]
            w0j = W[0, j]
            w1j = W[1, j]
            vel = -(w0j * v1 + w1j * v2)
            active, passive = _terms(p, j, q[j], vel)
            t = active * stage + passive
            tau1 += w0j * t
            tau2 += w1j * t
            r = _rate_held(p, j, work[j, W_CMD], stage)
            work[j, W_RATE] = r
            work[j, W_TOTAL] += weight * r
        a1, a2 = _accel(arm, s2, c2, c1, c12, v1, v2, tau1, tau2)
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


@jit
def _length_range(arm, sites, n, out):
    """Min and max of each muscle's length (m) over theta1, theta2 in [0, pi], n x n grid."""
    m = sites.shape[0]
    q = np.empty(m)
    W = np.empty((2, m))
    for j in range(m):
        out[j, 0] = math.inf
        out[j, 1] = -math.inf
    for a in range(n):
        th1 = math.pi * a / (n - 1)
        for b in range(n):
            th2 = math.pi * b / (n - 1)
            _geometry(arm, sites, th1, th2, q, W)
            for j in range(m):
                if q[j] < out[j, 0]:
                    out[j, 0] = q[j]
                if q[j] > out[j, 1]:
                    out[j, 1] = q[j]


@jit
def _length_extremes(arm, sites, theta, out):
    """Min and max of each muscle's length (m) over the postures ``theta`` (n, 2), rad."""
    m = sites.shape[0]
    q = np.empty(m)
    W = np.empty((2, m))
    for j in range(m):
        out[j, 0] = math.inf
        out[j, 1] = -math.inf
    for k in range(theta.shape[0]):
        _geometry(arm, sites, theta[k, 0], theta[k, 1], q, W)
        for j in range(m):
            if q[j] < out[j, 0]:
                out[j, 0] = q[j]
            if q[j] > out[j, 1]:
                out[j, 1] = q[j]


#: A muscle leaves its length range when it goes beyond it by more than this
#: share of the range's width: the default range is the extreme of a 181 x 181
#: grid, which the lengths between its points pass by some 1e-5 of the width.
LENGTH_RANGE_SLACK = 1e-3

# --------------------------------------------------------------------------
# public, validated
# --------------------------------------------------------------------------


@lru_cache(maxsize=64)
def _cached_range(arm_bytes: bytes, sites_bytes: bytes, m: int) -> np.ndarray:
    out = np.empty((m, 2))
    _length_range(np.frombuffer(arm_bytes), np.frombuffer(sites_bytes).reshape(m, 6), 181, out)
    out.setflags(write=False)
    return out


def default_length_range(arm: ArmParameters, muscles: MuscleGeometry) -> np.ndarray:
    """(m, 2) min and max length of each muscle (m) over theta1, theta2 in [0, pi].

    The grid has 181 x 181 postures, end points included (SPEC sec. 4b).
    """
    sites = muscles.packed()
    return _cached_range(arm.packed().tobytes(), sites.tobytes(), sites.shape[0]).copy()


def hill_parameters(hill: HillMuscles, arm: ArmParameters, muscles: MuscleGeometry) -> np.ndarray:
    """The packed (m, N_PACKED) parameters of every muscle, as the kernel reads them.

    Columns :data:`HILL_COLUMNS`, then :data:`DERIVED_COLUMNS`
    (:func:`complete`). A length range not given is :func:`default_length_range`.

    Raises
    ------
    ParameterError
        (field ``muscles.hill.lengthrange``) for a given length range that
        none of the muscle's lengths over theta1, theta2 in [0, pi] reaches.
    """
    m = len(muscles)
    out = np.empty((m, N_HILL))
    reach = default_length_range(arm, muscles)
    ranges = reach if hill.lengthrange is None else np.array(hill.lengthrange)
    for j in range(m):
        (lo, hi), (shortest, longest) = ranges[j], reach[j]
        if hi < shortest or lo > longest:
            raise ParameterError(
                f"[{lo:g}, {hi:g}] m for muscle {muscles.names[j]!r}, which is {shortest:.4g} to "
                f"{longest:.4g} m long over theta1, theta2 in [0, pi]: the arm never brings it into "
                "its length range",
                field="muscles.hill.lengthrange",
            )
    for j, row in enumerate(hill.per_muscle(m)):
        out[j] = row
        out[j, LO], out[j, HI] = ranges[j]
    return complete(out)


def check_length_range(params, arm: ArmParameters, muscles: MuscleGeometry, theta) -> None:
    """Warn when the muscles, at the postures ``theta`` (n, 2) in rad, leave their length ranges.

    ``params`` are the packed parameters the run used (:func:`hill_parameters`).
    Outside [lo, hi] a muscle's normalised length leaves the range (r0, r1)
    its curves are placed on; its force is still MuJoCo's, but the set-up
    no longer means what the table says (and no desired tension need be
    infeasible there). Checked after a run, from its recorded postures: one
    pass of the muscle geometry over the samples (the kernel's own
    geometry), about a millisecond for 10 s at 1 ms; a check before the run
    would need the joint path, which only the run gives.

    Warns
    -----
    SetupWarning
        (field ``muscles.hill.lengthrange``) naming the muscle that goes
        furthest beyond its range by more than LENGTH_RANGE_SLACK of its
        width, the lengths it took and the range, and how many others did.
    """
    p = _params(params)
    th = np.ascontiguousarray(theta, dtype=np.float64)
    if th.ndim != 2 or th.shape[1] != 2 or th.shape[0] == 0:
        raise ParameterError(f"expected shape (n, 2), got {th.shape}", field="theta")
    th = th[np.all(np.isfinite(th), axis=1)]
    if not len(th):
        return
    sites = muscles.packed()
    if sites.shape[0] != p.shape[0]:
        raise ParameterError(f"{p.shape[0]} muscles' parameters for {sites.shape[0]} muscles", field="params")
    seen = np.empty((sites.shape[0], 2))
    _length_extremes(arm.packed(), sites, th, seen)
    lo, hi = p[:, LO], p[:, HI]
    beyond = np.maximum(lo - seen[:, 0], seen[:, 1] - hi) / (hi - lo)
    out = np.flatnonzero(beyond > LENGTH_RANGE_SLACK)
    if not len(out):
        return
    j = int(out[np.argmax(beyond[out])])
    others = f" (and {len(out) - 1} other muscle{'s' if len(out) > 2 else ''})" if len(out) > 1 else ""
    warnings.warn(
        SetupWarning(
            f"muscle {muscles.names[j]!r} is {seen[j, 0]:.4g} to {seen[j, 1]:.4g} m long over the run, "
            f"outside its length range [{lo[j]:.4g}, {hi[j]:.4g}] m{others}: there its normalised length "
            f"leaves [{p[j, R0]:g}, {p[j, R1]:g}], where the curves are placed",
            field="muscles.hill.lengthrange",
        ),
        stacklevel=4,  # the code that built the Result of the run
    )


def _vector(name, value, m):
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(m, float(arr))
    if arr.shape != (m,) or not np.all(np.isfinite(arr)):
        raise ParameterError(f"expected {m} finite numbers, got {value!r}", field=name)
    return np.ascontiguousarray(arr)


def _params(params) -> np.ndarray:
    p = np.ascontiguousarray(params, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] not in (N_HILL, N_PACKED):
        raise ParameterError(
            f"expected shape (m, {N_HILL}) or (m, {N_PACKED}), got {p.shape}", field="params"
        )
    return complete(p)


@jit
def _curves(p, length, vel, out):
    for j in range(p.shape[0]):
        out[j, 0], out[j, 1] = _terms(p, j, length[j], vel[j])


@jit
def _rates(p, ctrl, act, out):
    for j in range(p.shape[0]):
        out[j] = _rate(p, j, ctrl[j], act[j])


@jit
def _commands(p, mode, desired, active, passive, out):
    for j in range(p.shape[0]):
        out[j] = _command(mode, p[j, F0], desired[j], active[j], passive[j])[0]


def muscle_curves(params, length, velocity) -> tuple[np.ndarray, np.ndarray]:
    """(F0 FL FV, F0 FP) of every muscle at its length (m) and velocity (m/s), in N.

    ``params`` is a packed (m, N_HILL) array from :func:`hill_parameters`.
    """
    p = _params(params)
    m = p.shape[0]
    out = np.empty((m, 2))
    _curves(p, _vector("length", length, m), _vector("velocity", velocity, m), out)
    return out[:, 0].copy(), out[:, 1].copy()


def muscle_tension(params, length, velocity, activation) -> np.ndarray:
    """Tension F0 (FL(L) FV(V) act + FP(L)) of every muscle, in N (>= 0, pulling)."""
    p = _params(params)
    act = _vector("activation", activation, p.shape[0])
    active, passive = muscle_curves(p, length, velocity)
    return active * act + passive


def activation_rate(params, ctrl, activation) -> np.ndarray:
    """d act/dt of every muscle (1/s) for commands ``ctrl`` and activations ``activation``."""
    p = _params(params)
    m = p.shape[0]
    out = np.empty(m)
    _rates(p, _vector("ctrl", ctrl, m), _vector("activation", activation, m), out)
    return out


def muscle_command(params, desired, length, velocity, mapping: str = "inverse") -> np.ndarray:
    """The commands in [0, 1] the controller sends for desired tensions (N) (SPEC sec. 4b)."""
    if mapping not in ("inverse", "proportional"):
        raise ParameterError(f"must be 'inverse' or 'proportional', got {mapping!r}", field="mapping")
    p = _params(params)
    m = p.shape[0]
    active, passive = muscle_curves(p, length, velocity)
    out = np.empty(m)
    mode = INVERSE if mapping == "inverse" else PROPORTIONAL
    _commands(p, mode, _vector("desired", desired, m), active, passive, out)
    return out
