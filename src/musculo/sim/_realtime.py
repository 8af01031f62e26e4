"""The compiled step of :class:`musculo.sim.realtime.Controller`: one controller sample, no simulation.

The step is the one control law of :mod:`musculo.sim._control_law`
(:func:`~musculo.sim._control_law.view`, :func:`~musculo.sim._control_law.believed_jhat`,
:func:`~musculo.sim._control_law.desired_tensions`,
:func:`~musculo.sim._control_law.limit_tensions`, :func:`~musculo.sim._control_law.integrate`)
on a measurement the caller hands in, without the camera's delay line: the
measurement is already as late as the world made it.

Speed: numba's dispatcher spends about 0.15 us on every array argument and
several microseconds on a bundle (a tuple of arrays) before a compiled
function starts. The step therefore takes the addresses of its arrays in one
table (an int64 array, its own address passed as a number) and views them
in compiled code (:func:`viewed`): one call from Python costs what a call
with a few numbers costs. The :class:`~musculo.sim.realtime.Controller` owns
the arrays and keeps them alive while the table is used.
"""

from __future__ import annotations

import math

import numpy as np
from numba import carray
from numba.core import types as nb_types
from numba.core.extending import intrinsic

from .._jit import jit
from ..config.params import ARM_LAYOUT, L1, L2, SITE_LAYOUT
from ..physics._dynamics import geometry
from ..physics._hill import F0, N_PACKED, command, curves_at
from ..physics._kinematics import end_point_at, inverse_kinematics_at, jacobian_at
from ._control_law import believed_jhat, desired_tensions, integrate, limit_tensions, view
from .record import CLIP, HILL, RUN_DTYPE

__all__ = [
    "BAD_INPUT",
    "JOINT",
    "OK",
    "TASK",
    "TASK_POSTURE",
    "SLOTS",
    "TOO_SOON",
    "UNREACHABLE",
    "controller_step",
    "controller_step_hill",
]

#: The arrays of a step, in the order of its address table (their shapes, m muscles):
#: settings (1,) RUN_DTYPE; arm (11,), sites (m, 6), uf (m,), arm_hat, sites_hat,
#: hill (m, N_PACKED); z (2,) the integral (m s); clock (4,) [t of the last step
#: (s), its error x - x_d (2, m), steps taken]; jhat (m, 2); tension (m,) N;
#: scalars (1,) [v]; pull_only, clipped (m,) bool; command (m,); infeasible (m,)
#: bool; scratch q (m,), W (2, m), J (2, 2), xm (2,), Jm (2, 2).
SLOTS = (
    "settings",
    "arm",
    "sites",
    "uf",
    "arm_hat",
    "sites_hat",
    "hill",
    "z",
    "clock",
    "jhat",
    "tension",
    "scalars",
    "pull_only",
    "clipped",
    "command",
    "infeasible",
    "q",
    "W",
    "J",
    "xm",
    "Jm",
)
(
    SETTINGS,
    ARM,
    SITES,
    UF,
    ARM_HAT,
    SITES_HAT,
    HILL_PARAMS,
    Z,
    CLOCK,
    JHAT,
    TENSION,
    SCALARS,
    PULL_ONLY,
    CLIPPED,
    COMMAND,
    INFEASIBLE,
    Q,
    WM,
    JB,
    XM,
    JMAT,
) = range(len(SLOTS))
#: The table's last entry: the number of muscles.
MUSCLES = len(SLOTS)

#: What the caller measured: the posture and joint speeds; the end point and its
#: velocity (the posture from the believed arm's inverse kinematics); the end
#: point, its velocity and the posture (a camera that reports all three).
JOINT, TASK, TASK_POSTURE = range(3)

#: What a step returns: done; a measurement that is not finite; a step less than
#: half a control period after the previous one (or before it); an end point the
#: believed arm cannot reach (a task-space step).
OK, BAD_INPUT, TOO_SOON, UNREACHABLE = range(4)

_NO_MUSCLES = np.empty(0)  # no lengths: no Hill commands
_N_ARM = len(ARM_LAYOUT)
_N_SITE = len(SITE_LAYOUT)


@intrinsic
def _voidptr(typingctx, address):
    """The int64 ``address`` as a ``void*`` (for :func:`numba.carray`)."""
    sig = nb_types.voidptr(nb_types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(nb_types.voidptr))

    return sig, codegen


@jit(inline="always")
def viewed(address, shape, dtype):
    """The array of ``shape`` and ``dtype`` at ``address`` (owned by the caller)."""
    return carray(_voidptr(address), shape, dtype)


@jit(inline="always")
def _step(table_address, t, a, b, c, d, e, f, mode, lengths, velocities):
    """One sample of the Controller (see :func:`controller_step`); Hill commands if ``lengths`` has rows."""
    f8 = np.float64
    tab = viewed(table_address, MUSCLES + 1, np.int64)
    m = tab[MUSCLES]
    s = viewed(tab[SETTINGS], 1, RUN_DTYPE)[0]
    arm = viewed(tab[ARM], _N_ARM, f8)
    sites = viewed(tab[SITES], (m, _N_SITE), f8)
    uf = viewed(tab[UF], m, f8)
    arm_hat = viewed(tab[ARM_HAT], _N_ARM, f8)
    sites_hat = viewed(tab[SITES_HAT], (m, _N_SITE), f8)
    z = viewed(tab[Z], 2, f8)
    clock = viewed(tab[CLOCK], 4, f8)
    jhat = viewed(tab[JHAT], (m, 2), f8)
    alpha = viewed(tab[TENSION], m, f8)
    q = viewed(tab[Q], m, f8)
    W = viewed(tab[WM], (2, m), f8)
    J = viewed(tab[JB], (2, 2), f8)
    if not (
        math.isfinite(t)
        and math.isfinite(a)
        and math.isfinite(b)
        and math.isfinite(c)
        and math.isfinite(d)
        and math.isfinite(e)
        and math.isfinite(f)
    ):
        return BAD_INPUT
    if mode == TASK and s.feedback:
        # the posture will come from the believed arm: it must reach the end point
        r = math.sqrt(a * a + b * b)
        if not (abs(arm_hat[L1] - arm_hat[L2]) + 1e-9 < r < arm_hat[L1] + arm_hat[L2] - 1e-9):
            return UNREACHABLE
    period = s.period
    steps = clock[3]
    if steps > 0.0:
        n = math.floor((t - clock[0]) / period + 0.5)
        if not n >= 1.0:
            return TOO_SOON
        if n > 1.0:
            # samples the caller missed: the error held over them, in the left sum
            z[0] += (n - 1.0) * period * clock[1]
            z[1] += (n - 1.0) * period * clock[2]
    ex = ey = vx = vy = 0.0
    if s.feedback:
        if mode == TASK:
            th1, th2 = inverse_kinematics_at(arm_hat, a, b)
            believed_jhat(arm_hat, sites_hat, th1, th2, q, W, J, jhat)
            ex = a - s.xd[0]
            ey = b - s.xd[1]
            vx = c
            vy = d
        else:
            # as the simulated camera sees a posture (the camera of musculo.sim._control_law)
            th1, th2, w1, w2 = (a, b, c, d) if mode == JOINT else (e, f, 0.0, 0.0)
            xm = viewed(tab[XM], 2, f8)
            Jm = viewed(tab[JMAT], (2, 2), f8)
            c1, s1, _, _, c12, s12 = geometry(arm, sites, th1, th2, q, W)
            end_point_at(arm, c1, s1, c12, s12, xm)
            jacobian_at(arm, c1, s1, c12, s12, Jm)
            ex, ey, vx, vy = view(s, xm, Jm, W, w1, w2, jhat)
            if s.believed:
                believed_jhat(arm_hat, sites_hat, th1, th2, q, W, J, jhat)
            if mode == TASK_POSTURE:
                ex = a - s.xd[0]
                ey = b - s.xd[1]
                vx = c
                vy = d
    peak = desired_tensions(s, uf, jhat, ex, ey, vx, vy, z, alpha)
    pull_only = viewed(tab[PULL_ONLY], m, np.bool_)
    clipped = viewed(tab[CLIPPED], m, np.bool_)
    clip = s.saturation == CLIP
    for j in range(m):
        pull_only[j] = alpha[j] < 0.0
        clipped[j] = clip and alpha[j] > s.alpha_max
    v, _ = limit_tensions(s, alpha, peak)
    integrate(s, z, ex, ey)
    clock[0] = t
    clock[1] = ex
    clock[2] = ey
    clock[3] = steps + 1.0
    viewed(tab[SCALARS], 1, f8)[0] = v
    if s.muscle_model == HILL and lengths.shape[0] == m:
        hill = viewed(tab[HILL_PARAMS], (m, N_PACKED), f8)
        u = viewed(tab[COMMAND], m, f8)
        bad = viewed(tab[INFEASIBLE], m, np.bool_)
        for j in range(m):
            active, passive = curves_at(hill, j, lengths[j], velocities[j])
            uj, infeasible = command(s.activation, hill[j, F0], alpha[j], active, passive)
            u[j] = uj
            bad[j] = infeasible == 1
    return OK


@jit
def controller_step(table_address, t, a, b, c, d, e, f, mode):
    """One controller sample on the arrays of the address table at ``table_address``; returns a code.

    ``t`` (s) the sample's time; ``mode`` what was measured: :data:`JOINT`,
    ``(a, b)`` the posture (rad) and ``(c, d)`` the joint speeds (rad/s);
    :data:`TASK`, ``(a, b)`` the end point (m) and ``(c, d)`` its velocity
    (m/s); :data:`TASK_POSTURE`, those and ``(e, f)`` the posture. Writes the
    tensions, v, the pull-only and clip flags; steps the integral and the
    clock. Returns :data:`OK` or why nothing was done.
    """
    return _step(table_address, t, a, b, c, d, e, f, mode, _NO_MUSCLES, _NO_MUSCLES)


@jit
def controller_step_hill(table_address, t, a, b, c, d, e, f, mode, lengths, velocities):
    """:func:`controller_step`, then the Hill-type muscles' commands at ``lengths`` (m) and ``velocities``."""
    return _step(table_address, t, a, b, c, d, e, f, mode, lengths, velocities)
