"""The environments' compiled step: many arms, each one control period per call, in a parallel loop.

No second plant or camera: each arm is advanced by the built-in plant's
:func:`~musculo.sim._loop.plant_advance` (RK4, the action held over the period),
measured by its :func:`~musculo.sim._loop.plant_observe`, and seen through the one
camera of :mod:`musculo.sim._control_law` (:func:`~musculo.sim._control_law.camera`:
the delay line, the frame period and the camera's noise of SPEC sec. 6 and
11), exactly as in :func:`musculo.sim._loop.closed_loop`. What a closed loop's
controller sample computes from the seen frame, a policy computes here: the
action comes in from outside.

One call of :func:`step_arms` steps every arm in a ``prange``; an arm whose
episode ended at the previous call is reset instead (Gymnasium's "next step"
autoreset). :func:`step_arm` is one arm, for the single environment.
"""

from __future__ import annotations

import math
from collections import namedtuple

from numba import prange

from .._jit import jit
from ..physics._hill import W_ACT, W_CMD, hill_state
from ..sim._control_law import ControllerState, camera
from ..sim._loop import BuiltinPlant, plant_advance, plant_observe
from ..sim._random import normal_pair
from ..sim.record import HILL, Inputs

__all__ = ["Arms", "EnvParams", "N_CAMERA", "observation_size", "step_arm", "step_arms"]

#: The arms of an environment, one row each (N arms, m muscles), SI units:
#:
#: * ``settings`` (N,) :data:`~musculo.sim.record.RUN_DTYPE`: start, target, delay,
#:   camera, noise and seed of each arm's episode;
#: * ``arm``, ``sites``, ``arm_hat``, ``sites_hat``, ``hill``: the packed plant and
#:   what the camera's J_hat believes, shared by every arm;
#: * ``state`` (N, 4) [th1, th2, dth1, dth2]; ``k`` (N,) the sample;
#:   ``line``, ``last``, ``jhat``, ``cq``, ``cW``, ``cJ``: each arm's camera
#:   (the :class:`~musculo.sim._control_law.ControllerState` arrays it uses);
#: * ``q`` (N, m), ``W`` (N, 2, m), ``trig`` (N, 6), ``xm`` (N, 2), ``Jm`` (N, 2, 2):
#:   the geometry at the sample, which the next period's first RK4 stage uses;
#: * ``work`` (N, m, N_WORK): Hill-type muscles' commands and activations;
#:   ``tension`` (N, m) the tensions (or commands) applied over the last period;
#: * ``reset`` (N,) bool: start a new episode at the next call.
Arms = namedtuple(
    "Arms",
    [
        "settings",
        "arm",
        "sites",
        "arm_hat",
        "sites_hat",
        "hill",
        "state",
        "k",
        "line",
        "last",
        "jhat",
        "cq",
        "cW",
        "cJ",
        "q",
        "W",
        "trig",
        "xm",
        "Jm",
        "work",
        "tension",
        "reset",
    ],
)

#: What every arm of an environment shares: ``bound`` the largest action (N, or 1
#: for Hill commands), ``effort`` the weight of the effort term of the reward,
#: ``horizon`` the samples of an episode, ``proprioception`` whether the
#: observation holds the arm's own state too.
EnvParams = namedtuple("EnvParams", ["bound", "effort", "horizon", "proprioception"])

#: Numbers of the camera's part of an observation: the seen frame's end point
#: (2, m), velocity (2, m/s) and posture (2, rad), then the target x_d (2, m).
N_CAMERA = 8


def observation_size(n_muscles: int, proprioception: bool, hill: bool) -> int:
    """The length of an observation: camera, target; with proprioception the state (4), Hill muscles (2 m)."""
    if not proprioception:
        return N_CAMERA
    return N_CAMERA + 4 + (2 * n_muscles if hill else 0)


_PLANT = BuiltinPlant(0)


@jit(inline="always")
def _see(b, i, s, k, obs, proprioception):
    """Measure arm ``i`` at sample ``k`` and write its observation; returns the trigonometry."""
    state = b.state[i]
    q = b.q[i]
    W = b.W[i]
    xm = b.xm[i]
    Jm = b.Jm[i]
    none = b.xm[i:i]
    trig = plant_observe(_PLANT, s, b.arm, b.sites, state, k, q, W, xm, Jm, none, none)
    c = ControllerState(b.line[i], xm, b.jhat[i], q, b.cq[i], b.cW[i], b.cJ[i], b.last[i])
    inputs = Inputs(s, b.arm, b.sites, q, b.arm_hat, b.sites_hat, b.hill)
    x, y, vx, vy, th1, th2 = camera(inputs, c, k, xm, Jm, W, state)
    obs[0] = x
    obs[1] = y
    obs[2] = vx
    obs[3] = vy
    obs[4] = th1
    obs[5] = th2
    obs[6] = s.xd[0]
    obs[7] = s.xd[1]
    if proprioception:
        for j in range(4):
            obs[8 + j] = state[j]
        if s.muscle_model == HILL:
            m = q.shape[0]
            for j in range(m):
                obs[12 + j] = q[j]
                obs[12 + m + j] = -(W[0, j] * state[2] + W[1, j] * state[3])
    return trig


@jit(_nrt=False)
def step_arm(b, i, actions, obs, reward, terminated, truncated, p):
    """Arm ``i``: a new episode if it is due, else one control period under ``actions[i]``.

    Writes row ``i`` of the observations ``obs`` and entry ``i`` of
    ``reward``, ``terminated`` (the arm diverged: its state is not finite or
    a joint turns faster than ``sim.max_speed``; the observation is then the
    last finite one) and ``truncated`` (the episode's ``horizon`` samples
    are done).

    The reward of a period is -|x - x_d| / |x0 - x_d| (the true end point at
    the period's end) - effort * mean_i (a_i / bound)^2 (the action a as
    applied, within [0, bound]). A diverged arm's last reward is minus the
    samples left in the episode, counting this one: never better than an
    arm that stays where it started.
    """
    s = b.settings[i]
    state = b.state[i]
    trig_row = b.trig[i]
    terminated[i] = False
    truncated[i] = False
    starts = b.reset[i]
    if starts:
        b.reset[i] = False
        state[0] = s.theta0[0]
        state[1] = s.theta0[1]
        state[2] = 0.0
        state[3] = 0.0
        b.line[i][:, :] = 0.0
        b.work[i][:, :] = 0.0
        k = 0
        effort = 0.0
    else:
        k = b.k[i]
        effort = _act(b, i, s, k, actions[i], p.bound)
        trig = (trig_row[0], trig_row[1], trig_row[2], trig_row[3], trig_row[4], trig_row[5])
        plant_advance(_PLANT, s, b.arm, b.sites, b.hill, b.tension[i], state, b.q[i], b.W[i], trig, b.work[i])
        k += 1
        if not (
            math.isfinite(state[0])
            and math.isfinite(state[1])
            and math.isfinite(state[2])
            and math.isfinite(state[3])
        ):
            b.k[i] = k
            terminated[i] = True
            b.reset[i] = True
            reward[i] = -float(p.horizon - k + 1)
            return
    b.k[i] = k
    # measure the arm at the new sample, show it to the camera: the observation
    trig = _see(b, i, s, k, obs[i], p.proprioception)
    for j in range(6):
        trig_row[j] = trig[j]
    if starts:
        reward[i] = 0.0
        return
    xm = b.xm[i]
    dist = math.sqrt((xm[0] - s.xd[0]) ** 2 + (xm[1] - s.xd[1]) ** 2)
    start = math.sqrt((s.x0[0] - s.xd[0]) ** 2 + (s.x0[1] - s.xd[1]) ** 2)
    reward[i] = -dist / start - p.effort * effort / b.tension.shape[1]
    if abs(state[2]) > s.max_speed or abs(state[3]) > s.max_speed:
        terminated[i] = True
        reward[i] = -float(p.horizon - k + 1)
    elif k >= p.horizon:
        truncated[i] = True
    if terminated[i] or truncated[i]:
        b.reset[i] = True


@jit(inline="always")
def _act(b, i, s, k, a, bound):
    """Apply the action ``a`` of arm ``i`` at sample ``k``: clipped, with the muscles' noise; returns effort.

    Into ``b.tension[i]`` (tensions, N) or, with Hill-type muscles, the
    commands held over the period (``b.work[i]``, whose activations start at
    the first command) with the first RK4 stage at the sample.
    """
    alpha = b.tension[i]
    m = alpha.shape[0]
    effort = 0.0
    for j in range(m):
        u = min(max(a[j], 0.0), bound)
        alpha[j] = u
        effort += (u / bound) * (u / bound)
    if s.muscle_noise > 0.0:
        # signal-dependent noise on the action (draws 4, 5, ... as in a closed loop), then its bounds again
        c = s.muscle_noise
        for j in range(0, m, 2):
            n0, n1 = normal_pair(s.seed, k, 2 + j // 2)
            alpha[j] = min(max(alpha[j] + c * alpha[j] * n0, 0.0), bound)
            if j + 1 < m:
                alpha[j + 1] = min(max(alpha[j + 1] + c * alpha[j + 1] * n1, 0.0), bound)
    if s.muscle_model == HILL:
        work = b.work[i]
        state = b.state[i]
        for j in range(m):
            work[j, W_CMD] = alpha[j]
            if k == 0:
                work[j, W_ACT] = alpha[j]
        hill_state(b.hill, b.q[i], b.W[i], state[2], state[3], work)
    return effort


@jit(_nrt=False)
def step_range(b, start, stop, actions, obs, reward, terminated, truncated, p):
    """Arms ``start`` to ``stop`` - 1, one after the other: :func:`step_arm` each."""
    for i in range(start, stop):
        step_arm(b, i, actions, obs, reward, terminated, truncated, p)


#: Arms per task of the parallel loop: each task opens the bundle once (reference
#: counts on its arrays are atomic, and two threads counting on the same arrays
#: at every arm made the loop slower than one thread).
CHUNK = 64


@jit(parallel=True)
def step_arms(b, actions, obs, reward, terminated, truncated, p):
    """Every arm one control period (or a new episode), in parallel over chunks of :data:`CHUNK` arms."""
    n = b.state.shape[0]
    for c in prange((n + CHUNK - 1) // CHUNK):
        step_range(b, c * CHUNK, min(n, (c + 1) * CHUNK), actions, obs, reward, terminated, truncated, p)
