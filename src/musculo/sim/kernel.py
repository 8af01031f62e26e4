"""The closed loop: sampled controller, camera delay line, RK4 plant (SPEC sec. 6).

At each control sample t_k = k Ts the controller sees the state measured at
t_k - T (before t = 0 the arm rests at x0), computes the tensions and holds
them for one period, during which the plant is integrated by classical RK4
with ``substeps`` steps.

The camera's view of each sample is computed from the same trigonometry and
muscle geometry as the first RK4 stage of that period, and kept in the delay
line of :func:`musculo.sim.control._camera`. :func:`_closed_loop` is the one
compiled kernel; :func:`musculo.sim.prepare.prepare` builds its inputs.

With Hill-type muscles (``s.muscle_model`` HILL, SPEC sec. 4b) one branch
turns the desired tensions into muscle commands at the sample and integrates
[theta, dtheta, act] instead (:func:`musculo.physics.hill._hill_sample`,
:func:`musculo.physics.hill._hill_step`); the ideal muscles' path is the
paper's, unchanged.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit
from ..physics.dynamics import _geometry, _rk4_step_at
from ..physics.hill import N_WORK, W_ACT, W_CMD, _hill_sample, _hill_state, _hill_step
from ..physics.kinematics import _end_point, _jacobian
from .control import _believed_jhat, _camera, _control_law, _delay_line, _view
from .record import FINISHED, HILL, NON_FINITE, TOO_FAST

__all__: list[str] = []


@jit
def _closed_loop(s, arm, sites, uf, theta, dtheta, alpha, v, arm_hat, sites_hat, hill, ctrl, act):
    """Run the sampled, delayed closed loop of settings ``s``; fill the record in place.

    Parameters
    ----------
    s : one record of :data:`musculo.sim.record.RUN_DTYPE`.
    arm, sites : packed ArmParameters and MuscleGeometry.
    uf : (m,) feed-forward tensions, N.
    theta, dtheta : (rows, 2) record of the state at each sample.
    alpha : (rows, m), v : (rows,) record of the controller output: with
        Hill-type muscles alpha holds the tensions the muscles produce.
    arm_hat, sites_hat : packed arm and sites the controller believes; read
        only when ``s.believed`` (estimated kinematics, SPEC sec. 5).
    hill : (m, N_PACKED) packed Hill parameters (:mod:`musculo.physics.hill`),
        read only when ``s.muscle_model`` is HILL.
    ctrl, act : (rows, m) record of the muscle commands and activations
        (Hill-type muscles; (0, m) otherwise).

    Returns
    -------
    status : a :class:`musculo.sim.record.Status` value.
    rows : number of valid rows in the record.
    clips : number of (sample, muscle) tensions set to 0 by the pull-only rule.
    infeasible : number of (sample, muscle) desired tensions outside what the
        Hill-type muscle could produce there (0 for ideal muscles).
    """
    rows = theta.shape[0]
    m = sites.shape[0]
    q = np.empty(m)
    W = np.empty((2, m))
    Jm = np.empty((2, 2))
    Jhat = np.zeros((m, 2))
    xm = np.empty(2)
    line = _delay_line(s, m)
    z = np.zeros(2)
    a = np.empty(m)
    state = np.empty(4)
    state[0] = s.theta0[0]
    state[1] = s.theta0[1]
    state[2] = 0.0
    state[3] = 0.0
    substeps = s.substeps
    dt = s.period / substeps
    max_speed = s.max_speed
    feedback = s.feedback
    delay = s.delay_samples
    believed = s.believed
    qb = np.empty(m)
    Wb = np.empty((2, m))
    Jb = np.empty((2, 2))
    # the view the controller gets: zero without feedback
    ex = ey = vx = vy = 0.0
    clips = 0
    # Hill-type muscles (SPEC sec. 4b): commands, activations, scratch
    hill_model = s.muscle_model == HILL
    work = np.zeros((m, N_WORK))
    u = work[:, W_CMD]
    activation = work[:, W_ACT]
    infeasible = 0
    for k in range(rows):
        theta[k, 0] = state[0]
        theta[k, 1] = state[1]
        dtheta[k, 0] = state[2]
        dtheta[k, 1] = state[3]
        # trigonometry and muscles at the sample: what the camera sees now,
        # and the first RK4 stage of this period
        trig = _geometry(arm, sites, state[0], state[1], q, W)
        if feedback:
            c1, s1, _, _, c12, s12 = trig
            _end_point(arm, c1, s1, c12, s12, xm)
            _jacobian(arm, c1, s1, c12, s12, Jm)
            ex, ey, vx, vy = _view(s, xm, Jm, W, state[2], state[3], Jhat)
            if believed:
                _believed_jhat(arm_hat, sites_hat, state[0], state[1], qb, Wb, Jb, Jhat)
            ex, ey, vx, vy = _camera(line, k, delay, ex, ey, vx, vy, Jhat)
        vk, c = _control_law(s, uf, Jhat, ex, ey, vx, vy, z, a)
        clips += c
        v[k] = vk
        if hill_model:
            infeasible += _hill_sample(
                hill,
                s.activation,
                k == 0,
                a,
                q,
                W,
                state[2],
                state[3],
                u,
                activation,
                alpha,
                ctrl,
                act,
                k,
                work,
            )
            if k == rows - 1:
                break
            for i in range(substeps):
                if i > 0:
                    trig = _geometry(arm, sites, state[0], state[1], q, W)
                    _hill_state(hill, q, W, state[2], state[3], work)
                _hill_step(arm, sites, hill, state, dt, q, W, trig, work)
        else:
            for j in range(m):
                alpha[k, j] = a[j]
            if k == rows - 1:
                break
            for i in range(substeps):
                if i > 0:
                    trig = _geometry(arm, sites, state[0], state[1], q, W)
                _rk4_step_at(arm, sites, a, state, dt, q, W, trig)
        if not (
            math.isfinite(state[0])
            and math.isfinite(state[1])
            and math.isfinite(state[2])
            and math.isfinite(state[3])
        ):
            return NON_FINITE, k + 1, clips, infeasible
        if abs(state[2]) > max_speed or abs(state[3]) > max_speed:
            return TOO_FAST, k + 1, clips, infeasible
    return FINISHED, rows, clips, infeasible
