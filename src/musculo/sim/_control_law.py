"""One controller sample, compiled once, for every plant (SPEC sec. 5-6, 11; eq. 10-18).

At control sample k the plant has measured the posture; the camera takes a
frame of it every ``frame_samples`` samples (every sample by default), stores
it in its delay line, and the controller acts on the newest frame taken at
least D = T / Ts samples earlier:

* :func:`view` is what the camera sees at a posture (end point, velocity,
  J_hat), and :func:`believed_jhat` J_hat when the controller believes other
  kinematics than the plant's (SPEC sec. 5);
* :func:`camera` is the camera and its delay line (:func:`take_frame`,
  :func:`frame_seen`): a frame with its noise (:func:`noisy_frame`, SPEC
  sec. 11), and the frame the controller acts on (before t = T, the rest
  posture);
* :func:`control_law` turns the seen frame and the error integral into
  tensions (:func:`desired_tensions`), with the output limit v, the clip and
  the pull-only rule (:func:`limit_tensions`), and steps the integral
  (:func:`integrate`); the muscles' noise (:func:`noisy_tensions`) enters
  between the first two;
* :func:`controller_sample` is those in order, the one entry every plant's
  loop (:func:`musculo.sim._loop.closed_loop`) calls. Its state between
  samples is one :class:`ControllerState`.

A run without the camera and noise of SPEC sec. 11 (frame_samples 1, no
noise) takes the same arithmetic as before they existed, to the bit, and
draws nothing. The noise is a function of (seed, sample, draw)
(:mod:`musculo.sim._random`): per sample the frame's end point takes draws
0 and 1, its velocity 2 and 3, the tensions 4, 5, ... (frame, then muscles).

With Hill-type muscles the desired tensions then become muscle commands
(:func:`musculo.physics._hill.hill_sample`, or
:func:`~musculo.physics._hill.hill_commands` for a plant that computes the
muscle curves itself).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from .._jit import jit
from ..physics._dynamics import geometry, geometry_lanes
from ..physics._kinematics import jacobian_at, jacobian_of
from ..physics._muscles import force_to_tension_at, force_to_tension_lanes
from ._random import normal_pair
from .record import CLIP, SCALE, VIEW_WIDTH

__all__ = [
    "ControllerState",
    "LaneControllerState",
    "believed_jhat",
    "camera",
    "control_law",
    "controller_lanes",
    "controller_sample",
    "controller_state",
    "delay_line",
    "desired_tensions",
    "feedforward_output",
    "frame_seen",
    "integrate",
    "lane_controller_state",
    "limit_tensions",
    "noisy_frame",
    "noisy_tensions",
    "take_frame",
    "view",
]

#: What the controller keeps between samples, and its scratch (arrays, SI units):
#: ``line`` the camera's delay line (:func:`delay_line`); ``z`` (2,) the end-point
#: error integral, m s; ``jhat`` (m, 2) J_hat of the view acted on; ``tension``
#: (m,) the tensions of the last sample, N; ``q`` (m,), ``W`` (2, m), ``J`` (2, 2)
#: scratch for the believed kinematics; ``last`` (2,) the (noisy) end point of the
#: camera's last frame, m, for a velocity from its frames.
ControllerState = namedtuple("ControllerState", ["line", "z", "jhat", "tension", "q", "W", "J", "last"])


@jit
def controller_state(s, n_muscles):
    """A fresh :class:`ControllerState` for a run of settings ``s``: empty line, zero integral."""
    m = n_muscles
    return ControllerState(
        delay_line(s, m),
        np.zeros(2),
        np.zeros((m, 2)),
        np.empty(m),
        np.empty(m),
        np.empty((2, m)),
        np.empty((2, 2)),
        np.zeros(2),
    )


@jit
def delay_line(s, n_muscles):
    """An empty delay line for a run of settings ``s``: the frames still to be acted on, with feedback.

    ceil(D / P) + 1 frames (D = T / Ts, P = Tc / Ts): D + 1 with a frame
    every sample; one without feedback. Each frame (a row):
    :data:`~musculo.sim.record.VIEW_WIDTH` numbers, the end point (2), its
    velocity (2) and the posture (2), then J_hat row by row (n x 2).
    """
    P = s.frame_samples
    if not s.feedback:
        slots = 1
    elif P <= 1:
        slots = s.delay_samples + 1
    else:
        slots = (s.delay_samples + P - 1) // P + 1
    return np.zeros((slots, VIEW_WIDTH + 2 * n_muscles))


# The per-sample helpers allocate nothing and are IR-inlined into the loop,
# which is compiled without reference counting (see musculo.sim._loop.run_loop).


@jit(inline="always")
def view(s, xm, Jm, W, dth1, dth2, Jhat):
    """What the camera sees at a posture: returns (ex, ey, vx, vy), writes J_hat.

    The end-point error x - x_d (m) and velocity J dtheta (m/s) from the end
    point ``xm``, its Jacobian ``Jm`` and the speeds; J_hat = W+ J^T into
    ``Jhat``, all at the current (undelayed) posture.
    """
    force_to_tension_at(W, Jm, Jhat)
    return seen(xm[0], xm[1], s.xd[0], s.xd[1], Jm[0, 0], Jm[0, 1], Jm[1, 0], Jm[1, 1], dth1, dth2)


@jit(inline="always")
def seen(x, y, xd, yd, j00, j01, j10, j11, dth1, dth2):
    """(ex, ey, vx, vy): the end-point error x - x_d (m) and velocity J dtheta (m/s) of a view."""
    return x - xd, y - yd, j00 * dth1 + j01 * dth2, j10 * dth1 + j11 * dth2


@jit(inline="always")
def pid(kp, kv, ki, e, v, z):
    """One axis of the PID force Kp e + Kv v + Ki z (N)."""
    return kp * e + kv * v + ki * z


@jit(inline="always")
def tension_of(uf, jh0, jh1, f0, f1):
    """One muscle's alpha_bar = u_f - J_hat (f0, f1) (eq. 11, 16), N."""
    return uf - (jh0 * f0 + jh1 * f1)


@jit(inline="always")
def believed_jhat(arm_hat, sites_hat, th1, th2, q, W, Jm, Jhat):
    """J_hat = W+ J^T at the measured posture with the kinematics the controller believes.

    ``arm_hat`` and ``sites_hat`` are the packed believed arm and muscle sites
    (SPEC sec. 5, estimated kinematics); ``q``, ``W``, ``Jm`` are scratch
    arrays of the shapes of the true ones. Overwrites ``Jhat``.
    """
    c1, s1, _, _, c12, s12 = geometry(arm_hat, sites_hat, th1, th2, q, W)
    jacobian_at(arm_hat, c1, s1, c12, s12, Jm)
    force_to_tension_at(W, Jm, Jhat)


@jit(inline="always")
def frame_due(s, k):
    """Whether the camera takes a frame at sample ``k`` (every ``s.frame_samples`` samples).

    ``frame_samples`` 0 (a record made by ``np.zeros``) or 1: every sample.
    """
    P = s.frame_samples
    return P <= 1 or k % P == 0


# The noisy camera and muscles are calls, not inlined: they run only when the
# noise is on, and their draws inlined into the loop would double its compile time.


@jit(_nrt=False)
def noisy_frame(s, c, k, x, y, vx, vy):
    """The frame of sample ``k`` as a camera with noise reports it (SPEC sec. 11): (x, y, vx, vy).

    The end point (m) gets N(0, camera_noise^2) in x and y (draws 0, 1 of
    sample k). Its velocity (m/s) is then, with ``velocity_from_frames``,
    the difference to the camera's last frame (``c.last``) over Tc, zero at
    the first frame (the history is at rest); otherwise the measured one
    with N(0, velocity_noise^2) (draws 2, 3), if any.
    """
    seed = s.seed
    if s.camera_noise > 0.0:
        nx, ny = normal_pair(seed, k, 0)
        x += s.camera_noise * nx
        y += s.camera_noise * ny
    last = c.last
    if s.velocity_from_frames:
        if k == 0:
            vx = 0.0
            vy = 0.0
        else:
            tc = s.period * s.frame_samples
            vx = (x - last[0]) / tc
            vy = (y - last[1]) / tc
    elif s.velocity_noise > 0.0:
        nx, ny = normal_pair(seed, k, 1)
        vx += s.velocity_noise * nx
        vy += s.velocity_noise * ny
    last[0] = x
    last[1] = y
    return x, y, vx, vy


@jit(inline="always")
def take_frame(s, c, k, x, y, vx, vy, th1, th2, Jhat):
    """Store the frame of sample ``k`` (a frame sample) in the delay line ``c.line``.

    ``(x, y)`` the end point (m), ``(vx, vy)`` its velocity (m/s), ``(th1, th2)``
    the posture (rad) and ``Jhat`` J_hat there; with noise (SPEC sec. 11) the
    end point and velocity as :func:`noisy_frame` makes them. Frame
    j = k / P goes to row j mod (rows of the line).
    """
    if s.camera_noise > 0.0 or s.velocity_noise > 0.0:
        x, y, vx, vy = noisy_frame(s, c, k, x, y, vx, vy)
    line = c.line
    P = s.frame_samples
    j = k if P <= 1 else k // P
    put = j % line.shape[0]
    line[put, 0] = x
    line[put, 1] = y
    line[put, 2] = vx
    line[put, 3] = vy
    line[put, 4] = th1
    line[put, 5] = th2
    for i in range(Jhat.shape[0]):
        line[put, VIEW_WIDTH + 2 * i] = Jhat[i, 0]
        line[put, VIEW_WIDTH + 1 + 2 * i] = Jhat[i, 1]


@jit(inline="always")
def frame_seen(s, c, k, Jhat):
    """The frame the controller acts on at sample ``k``: returns (x, y, vx, vy, th1, th2), writes J_hat.

    The newest frame taken at or before t_k - T (sample k - D), held between
    frames; before t = T, the first frame (the arm resting at x0: the
    history is constant). Its J_hat is written into ``Jhat``.
    """
    line = c.line
    D = s.delay_samples
    P = s.frame_samples
    j = 0
    if k >= D:
        j = k - D if P <= 1 else (k - D) // P
    get = j % line.shape[0]
    for i in range(Jhat.shape[0]):
        Jhat[i, 0] = line[get, VIEW_WIDTH + 2 * i]
        Jhat[i, 1] = line[get, VIEW_WIDTH + 1 + 2 * i]
    return line[get, 0], line[get, 1], line[get, 2], line[get, 3], line[get, 4], line[get, 5]


@jit(inline="always")
def camera(inputs, c, k, xm, Jm, W, state):
    """The camera at sample ``k`` (SPEC sec. 6, 11): a frame if one is due, and the frame acted on.

    The plant measured the end point ``xm`` (m), its Jacobian ``Jm``, the
    moment arms ``W`` and ``state`` [th1, th2, dth1, dth2] now. Returns the
    seen frame (:func:`frame_seen`): its end point (m), velocity (m/s) and
    posture (rad), its J_hat in ``c.jhat``.
    """
    s = inputs.settings
    jhat = c.jhat
    if frame_due(s, k):
        # a frame holds the end point itself; the error is taken when it is seen
        _, _, vx, vy = view(s, xm, Jm, W, state[2], state[3], jhat)
        if s.believed:
            believed_jhat(inputs.arm_hat, inputs.sites_hat, state[0], state[1], c.q, c.W, c.J, jhat)
        take_frame(s, c, k, xm[0], xm[1], vx, vy, state[0], state[1], jhat)
    return frame_seen(s, c, k, jhat)


@jit(inline="always")
def desired_tensions(s, uf, Jhat, ex, ey, vx, vy, z, alpha):
    """alpha_bar = u_f - J_hat (Kp dx + Kv dx' + Ki z) (eq. 11, 16) into ``alpha``; returns its largest.

    ``(ex, ey)`` is the delayed end-point error x(t-T) - x_d (m), ``(vx, vy)``
    the delayed end-point velocity (m/s), ``Jhat`` the (n, 2) J_hat at the
    delayed posture, ``z`` the error integral (m s); the gains are fields of
    the settings record ``s``.
    """
    f0 = pid(s.kp[0], s.kv[0], s.ki[0], ex, vx, z[0])
    f1 = pid(s.kp[1], s.kv[1], s.ki[1], ey, vy, z[1])
    n = uf.shape[0]
    peak = -math.inf
    for j in range(n):
        a = tension_of(uf[j], Jhat[j, 0], Jhat[j, 1], f0, f1)
        alpha[j] = a
        if a > peak:
            peak = a
    return peak


@jit(_nrt=False)
def noisy_tensions(s, k, alpha):
    """The muscles' noise (SPEC sec. 11): alpha_i += N(0, (c alpha_i)^2), c = ``s.muscle_noise``.

    Draws 4, 5, ... of sample ``k``, one per muscle. Returns the largest
    tension after it.
    """
    c = s.muscle_noise
    n = alpha.shape[0]
    for i in range(0, n, 2):
        a, b = normal_pair(s.seed, k, 2 + i // 2)
        alpha[i] += c * alpha[i] * a
        if i + 1 < n:
            alpha[i + 1] += c * alpha[i + 1] * b
    peak = -math.inf
    for i in range(n):
        if alpha[i] > peak:
            peak = alpha[i]
    return peak


@jit(inline="always")
def limit_tensions(s, alpha, peak):
    """The output limit and pull only on ``alpha`` (largest ``peak``); returns (v, clips).

    Output limit (eq. 10, 18): with SCALE, if max alpha_bar >= alpha_max every
    tension is scaled by v = alpha_max / max alpha_bar; with CLIP each is
    clipped at alpha_max. Pull only (eq. 12): negative tensions become 0 and
    are counted in ``clips``.
    """
    n = alpha.shape[0]
    alpha_max = s.alpha_max
    v = 1.0
    if s.saturation == SCALE:
        if peak >= alpha_max:
            v = alpha_max / peak
            for j in range(n):
                alpha[j] *= v
    elif s.saturation == CLIP:
        for j in range(n):
            if alpha[j] > alpha_max:
                alpha[j] = alpha_max
    clips = 0
    for j in range(n):
        if alpha[j] < 0.0:
            alpha[j] = 0.0
            clips += 1
    return v, clips


@jit(inline="always")
def integrate(s, z, ex, ey):
    """The integral's left-sum step, z_{k+1} = z_k + Ts (x(t_k - T) - x_d): sample k used z_k."""
    z[0] += s.period * ex
    z[1] += s.period * ey


@jit(inline="always")
def control_law(s, uf, Jhat, ex, ey, vx, vy, z, alpha):
    """One controller sample: writes tensions into ``alpha``, steps ``z``; returns (v, clips).

    :func:`desired_tensions`, :func:`limit_tensions`, :func:`integrate`: the
    delayed error ``(ex, ey)`` (m), velocity ``(vx, vy)`` (m/s), J_hat
    ``Jhat`` and integral ``z`` (m s) to the tensions (N), without noise.
    """
    peak = desired_tensions(s, uf, Jhat, ex, ey, vx, vy, z, alpha)
    v, clips = limit_tensions(s, alpha, peak)
    integrate(s, z, ex, ey)
    return v, clips


@jit(inline="always")
def controller_sample(inputs, c, k, xm, Jm, W, state):
    """The controller at sample ``k``: the tensions into ``c.tension``; returns (v, pull-only clips).

    ``inputs`` is the run's :class:`~musculo.sim.record.Inputs` (settings,
    u_f, believed arm and sites), ``c`` its :class:`ControllerState`. The
    plant measured, at this sample, the posture and joint speeds ``state``
    [th1, th2, dth1, dth2] (rad, rad/s), the end point ``xm`` (m), its
    Jacobian ``Jm`` (m/rad) and the moment arms ``W`` (m); ``xm`` and ``Jm``
    are read only with feedback. Without feedback the controller sees
    nothing and J_hat stays zero: alpha = u_f (with the muscles' noise), limited.

    Inlined into its caller, which is compiled without reference counting
    (:func:`musculo.sim._loop.run_loop`): there the bundles cost nothing.
    """
    s = inputs.settings
    ex = ey = vx = vy = 0.0
    if s.feedback:
        x, y, vx, vy, _, _ = camera(inputs, c, k, xm, Jm, W, state)
        ex = x - s.xd[0]
        ey = y - s.xd[1]
    alpha = c.tension
    peak = desired_tensions(s, inputs.uf, c.jhat, ex, ey, vx, vy, c.z, alpha)
    if s.muscle_noise > 0.0:
        peak = noisy_tensions(s, k, alpha)
    v, clips = limit_tensions(s, alpha, peak)
    integrate(s, c.z, ex, ey)
    return v, clips


@jit
def feedforward_output(s, uf, alpha):
    """The tensions ``alpha`` the controller of settings ``s`` sends with no feedback: u_f limited.

    The one control law (:func:`control_law`) with a zero feedback term;
    returns (v, pull-only clips).
    """
    m = uf.shape[0]
    Jhat = np.zeros((m, 2))
    z = np.zeros(2)
    return control_law(s, uf, Jhat, 0.0, 0.0, 0.0, 0.0, z, alpha)


# --------------------------------------------------------------------------
# the same, for n runs side by side (the batch's lanes)
# --------------------------------------------------------------------------
# Arrays with the runs on the last axis; the per-run arithmetic is that of
# the functions above, through the same helpers, with the loops over runs
# innermost (vector code): see musculo.physics._dynamics.geometry_lanes.

#: What the controllers of n runs keep between samples, runs on the last axis:
#: ``line`` (D + 1 or 1, 4 + 2 m, n) the delay lines, D the longest of the runs'
#: delays (each entry a view: ex, ey, vx, vy, then J_hat row by row); ``span`` (2,)
#: the shortest and longest delay, samples; ``then`` (4 + 2 m, n) the views the
#: runs act on at a sample, each D_l samples old, and ``slot`` (n,) their slots
#: (when the delays differ);
#: ``z`` (2, n); ``jhat`` (m, 2, n) and ``seen``
#: (4, n) zeros, the view without feedback; ``tension`` (m, n), N; ``v`` (n,)
#: the output-limit factor and ``clips`` (n,) the pull-only clips of the last
#: sample; ``work`` (9, n), ``trig`` (6, n), ``W`` (2, m, n), ``J`` (4, n)
#: scratch (the believed kinematics).
LaneControllerState = namedtuple(
    "LaneControllerState",
    ["line", "span", "then", "slot", "z", "jhat", "tension", "v", "clips", "seen", "work", "trig", "W", "J"],
)


@jit
def lane_controller_state(s, delays, n_muscles, n):
    """A fresh :class:`LaneControllerState` for ``n`` runs of shared settings ``s``.

    ``delays`` (n,) are the runs' camera delays in samples: the line holds the longest.
    """
    m = n_muscles
    span = np.array([delays[:n].min(), delays[:n].max()])
    slots = span[1] + 1 if s.feedback else 1
    return LaneControllerState(
        np.zeros((slots, 4 + 2 * m, n)),
        span,
        np.zeros((4 + 2 * m, n)),
        np.zeros(n, dtype=np.int64),
        np.zeros((2, n)),
        np.zeros((m, 2, n)),
        np.empty((m, n)),
        np.empty(n),
        np.zeros(n, dtype=np.int64),
        np.zeros((4, n)),
        np.empty((9, n)),
        np.empty((6, n)),
        np.empty((2, m, n)),
        np.empty((4, n)),
    )


@jit(_nrt=False)
def controller_lanes(lanes, c, k, xm, Jm, W, state, n):
    """:func:`controller_sample` of runs 0..n-1 at sample ``k``: tensions into ``c.tension``.

    ``lanes`` is the runs' :class:`~musculo.sim.record.Lanes` (the settings
    they share, and per run on the last axis the rest); ``c`` their
    :class:`LaneControllerState`; ``xm`` (2, n), ``Jm`` (4, n), ``W``
    (2, m, n) and ``state`` (4, n) what the plant measured. Writes ``c.v``
    and ``c.clips`` (the pull-only clips of this sample).
    """
    s = lanes.settings
    m = W.shape[1]
    e = c.seen  # zeros: without feedback the controller sees nothing
    jhat = c.jhat
    if s.feedback:
        # the camera's delay line (camera()) holds the views themselves: the view
        # of this sample is written into its slot, the control law reads the
        # view of D samples ago from its slot
        slots = c.line.shape[0]
        now = c.line[k % slots]
        jhat_now = now[4:].reshape((m, 2, n))
        for l in range(n):
            now[0, l], now[1, l], now[2, l], now[3, l] = seen(
                xm[0, l], xm[1, l], lanes.xd[0, l], lanes.xd[1, l],
                Jm[0, l], Jm[1, l], Jm[2, l], Jm[3, l], state[2, l], state[3, l],
            )  # fmt: skip
        if s.believed:
            geometry_lanes(lanes.arm_hat, lanes.sites_hat, state[0], state[1], c.trig, c.W, n)
            J = c.J
            trig = c.trig
            for l in range(n):
                J[0, l], J[1, l], J[2, l], J[3, l] = jacobian_of(
                    lanes.arm_hat[:, l], trig[0, l], trig[1, l], trig[4, l], trig[5, l]
                )
            force_to_tension_lanes(c.W, J, jhat_now, c.work, n)
        else:
            force_to_tension_lanes(W, Jm, jhat_now, c.work, n)
        # each run's view of D_l samples ago: one slot of the line when the runs share
        # their delay, else each run's own slot (the line holds the longest delay)
        shortest, longest = c.span[0], c.span[1]
        if shortest == longest:
            then = c.line[(k - longest) % slots if k >= longest else 0]
        else:
            then, slot = c.then, c.slot
            for l in range(n):
                delay = lanes.delay_samples[l]
                slot[l] = (k - delay) % slots if k >= delay else 0
            for i in range(4 + 2 * m):
                for l in range(n):
                    then[i, l] = c.line[slot[l], i, l]
        e = then[:4]
        jhat = then[4:].reshape((m, 2, n))
    _control_law_lanes(s, lanes, jhat, e, c, n)


@jit(inline="always")
def _control_law_lanes(s, lanes, jhat, e, c, n):
    """:func:`control_law` of runs 0..n-1 (the limit's kind shared, its value per run)."""
    alpha = c.tension
    z = c.z
    v = c.v
    clips = c.clips
    f0, f1, peak = c.work[0], c.work[1], c.work[2]
    kp, kv, ki = lanes.kp, lanes.kv, lanes.ki
    m = alpha.shape[0]
    for l in range(n):
        f0[l] = pid(kp[0, l], kv[0, l], ki[0, l], e[0, l], e[2, l], z[0, l])
        f1[l] = pid(kp[1, l], kv[1, l], ki[1, l], e[1, l], e[3, l], z[1, l])
        peak[l] = -math.inf
    for j in range(m):
        for l in range(n):
            a = tension_of(lanes.uf[j, l], jhat[j, 0, l], jhat[j, 1, l], f0[l], f1[l])
            alpha[j, l] = a
            peak[l] = a if a > peak[l] else peak[l]
    alpha_max = lanes.alpha_max
    saturation = s.saturation
    # the limit, then the pull-only rule, one muscle at a time (each tension
    # goes through the same operations, in the same order, as in control_law)
    for l in range(n):
        clips[l] = 0
        v[l] = 1.0
        if saturation == SCALE:
            v[l] = alpha_max[l] / peak[l] if peak[l] >= alpha_max[l] else 1.0
    for j in range(m):
        for l in range(n):
            a = alpha[j, l]
            if saturation == SCALE:
                a *= v[l]  # a * 1.0 is a: scaling every run, limited or not, changes no bit
            elif saturation == CLIP:
                a = alpha_max[l] if a > alpha_max[l] else a
            negative = a < 0.0
            alpha[j, l] = 0.0 if negative else a
            clips[l] += negative
    period = s.period
    for l in range(n):
        z[0, l] += period * e[0, l]
        z[1, l] += period * e[1, l]
