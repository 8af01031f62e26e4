"""What the controller computes (SPEC sec. 5-6, eq. 10-18), for every plant.

* :func:`feedforward_input` computes the constant feed-forward vector u_f
  (eq. 13-15) once, before a run, from the controller's *estimated* masses;
* :func:`_view` is what the camera sees at a posture (error, velocity, J_hat),
  and :func:`_believed_jhat` J_hat when the controller believes other
  kinematics than the plant's;
* :func:`_camera` is the camera's delay line: it stores that view at a
  sample and hands back the one of D = T / Ts samples earlier;
* :func:`_control_law` turns the delayed view and the error integral into
  tensions, with the output limit and the pull-only rule, and steps the
  integral.

Both plants (the compiled kernel and the MuJoCo loop) call these three.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from .._jit import jit
from ..config.controller import ControllerConfig
from ..config.params import ArmParameters, Estimate, MuscleGeometry
from ..errors import GeometryError, ParameterError, SetupWarning
from ..physics.dynamics import _geometry, gravity_torque
from ..physics.kinematics import _jacobian, inverse_kinematics
from ..physics.muscles import _force_to_tension, check_rank, moment_arms
from .record import CLIP, SCALE

__all__ = [
    "check_feedforward",
    "feedforward_input",
    "holding_tension",
    "internal_force_feedforward",
    "positive_internal_force",
]


def internal_force_feedforward(W_d: np.ndarray, g_hat: np.ndarray, gamma: float) -> np.ndarray:
    """u_f = (I - W+ W) k_e + W+ g_hat with k_e = gamma [1, ..., 1] (eq. 13-14).

    Parameters
    ----------
    W_d : (2, n) moment arms at the desired posture, m.
    g_hat : (2,) estimated gravity torque at the desired posture, N m.
    gamma : internal-force magnitude, N.

    Any plant's geometry can supply ``W_d`` and ``g_hat`` (the built-in arm,
    or a MuJoCo model's tendons and gravity forces).
    """
    n = W_d.shape[1]
    W_pinv = W_d.T @ np.linalg.inv(W_d @ W_d.T)
    return (np.eye(n) - W_pinv @ W_d) @ np.full(n, float(gamma)) + W_pinv @ g_hat


def feedforward_input(
    arm: ArmParameters,
    muscles: MuscleGeometry,
    estimate: Estimate,
    controller: ControllerConfig,
    xd,
    *,
    check: bool = True,
) -> np.ndarray:
    """The constant feed-forward tensions u_f in N (eq. 13-15) for the built-in arm.

    u_f = (I - W+(th_d) W(th_d)) k_e + W+(th_d) g_hat(th_d), th_d = IK(x_d),
    with g_hat from the estimated masses and centres of mass. All of it is
    computed with the kinematics the controller believes (SPEC sec. 5):
    ``estimate.length`` and ``estimate.muscles`` where given, else the true
    ``arm`` and ``muscles``. Zero for the feedback-only controller.

    With ``check`` (the default, as every run uses it) a set-up that cannot
    mean anything is refused or warned about (:func:`check_feedforward`);
    an analysis that maps such set-ups asks for ``check=False``.
    """
    if not controller.uses_feedforward:
        return np.zeros(len(muscles))
    if estimate.length is not None:
        arm = dataclasses.replace(arm, length=estimate.length)
    if estimate.muscles is not None:
        muscles = estimate.muscles
    th_d = inverse_kinematics(arm, xd, name="task.xd")
    W_d = moment_arms(arm, muscles, th_d)
    check_rank(W_d, th_d)
    g_hat = gravity_torque(arm, th_d, mass=estimate.mass, com=estimate.com)
    uf = internal_force_feedforward(W_d, g_hat, controller.gamma)
    if check:
        g_true = (
            gravity_torque(arm, th_d) if controller.alpha_max is not None else None
        )  # for the warning only
        try:
            check_feedforward(uf, W_d, g_hat, controller, muscles.names, g_hold=g_true)
        except GeometryError as exc:
            if not estimate.kinematic:
                raise
            # the arrangement that cannot hold an internal force is the one the controller believes
            raise exc.at("estimate.muscles" if estimate.muscles is not None else "estimate.length") from None
    return uf


def positive_internal_force(W_d: np.ndarray) -> bool:
    """True if the null space of ``W_d`` (2, n) holds an all-positive vector (an internal force).

    Solved as a linear programme: maximise t subject to W k = 0,
    k_j >= t, sum k = 1 (scipy's HiGHS); the arrangement can hold an internal
    force exactly when t > 0.
    """
    from scipy.optimize import linprog

    n = W_d.shape[1]
    cost = np.zeros(n + 1)
    cost[-1] = -1.0  # maximise t
    a_eq = np.zeros((3, n + 1))
    a_eq[:2, :n] = W_d
    a_eq[2, :n] = 1.0
    a_ub = np.hstack([-np.eye(n), np.ones((n, 1))])  # t - k_j <= 0
    res = linprog(
        cost, A_ub=a_ub, b_ub=np.zeros(n), A_eq=a_eq, b_eq=[0.0, 0.0, 1.0], bounds=[(0, None)] * (n + 1)
    )
    return bool(res.status == 0 and -res.fun > 1e-9)


def holding_tension(W_d: np.ndarray, torque: np.ndarray) -> float:
    """The smallest peak tension (N) of pull-only muscles whose joint torque W alpha is ``torque`` (N m).

    min max_j alpha_j over alpha >= 0 with W alpha = torque: the torques of
    tensions in [0, A] fill the zonogon A sum_j [0, w_j], whose edges are
    normal to the columns w_j of W, so A* = max over those normals y of
    (y . torque) / sum_j max(0, y . w_j). ``inf`` when no pull-only tensions
    give ``torque``.
    """
    W = np.asarray(W_d, dtype=float)
    tau = np.asarray(torque, dtype=float)
    if not np.any(tau):
        return 0.0
    rot = np.array([-W[1], W[0]])  # each column w_j turned by 90 degrees: an edge normal
    normals = np.hstack([rot, -rot]).T  # (2n, 2), both senses
    push = normals @ tau
    pushing = push > 1e-12 * np.abs(normals).max(axis=1) * np.abs(tau).max()
    if not pushing.any():
        return 0.0
    support = np.maximum(normals[pushing] @ W, 0.0).sum(axis=1)
    if np.any(support <= 0.0):
        return math.inf
    return float(np.max(push[pushing] / support))


def check_feedforward(uf, W_d, g_hat, controller: ControllerConfig, names, *, g_hold=None) -> None:
    """Refuse a u_f that asks a muscle to push; warn when alpha_max cannot hold the target.

    Called once per run where u_f is computed (a few small array operations;
    the linear programme of :func:`positive_internal_force` only on the way
    to an error).

    Parameters
    ----------
    uf : (n,) feed-forward tensions at x_d, N; ``W_d`` (2, n) moment arms there, m.
    g_hat : (2,) the estimated gravity torque u_f compensates, N m.
    controller : gives ``gamma`` and ``alpha_max``.
    names : the muscles' names, for the message.
    g_hold : (2,) the true gravity torque at x_d (N m), for the alpha_max
        warning; default ``g_hat``.

    Raises
    ------
    GeometryError
        (field ``muscles``) when no all-positive internal force exists at x_d.
    ParameterError
        (field ``controller.gamma``) when u_f has a negative tension a larger
        gamma would lift, or that only another arrangement can.

    Warns
    -----
    SetupWarning
        (field ``controller.alpha_max``) when alpha_max is below the peak
        tension that holding x_d against gravity needs with pull-only muscles.
    """
    uf = np.asarray(uf, dtype=float)
    tol = 1e-9 * max(1.0, float(np.abs(uf).max()))
    if np.any(uf < -tol):
        j = int(np.argmin(uf))
        what = f"the feed-forward tension u_f of muscle {names[j]!r} at x_d is {uf[j]:.4g} N"
        what += ", but muscles only pull"
        if not positive_internal_force(W_d):
            raise GeometryError(
                f"{what}; and this arrangement cannot hold an internal force at all (no all-positive "
                "tensions in the null space of W at x_d): another muscle arrangement is needed",
                field="muscles",
            )
        n = len(uf)
        W_pinv = W_d.T @ np.linalg.inv(W_d @ W_d.T)
        p = (np.eye(n) - W_pinv @ W_d) @ np.ones(n)  # d u_f / d gamma
        b = W_pinv @ np.asarray(g_hat, dtype=float)
        low = uf < -tol
        if np.all(p[low] > 1e-12):
            gamma_min = float(np.max(-b[low] / p[low]))
            raise ParameterError(
                f"{what} (gamma = {controller.gamma:g} N); a gamma above {gamma_min:.4g} N would make "
                "every u_f tension positive, or use another muscle arrangement",
                field="controller.gamma",
            )
        raise ParameterError(
            f"{what} (gamma = {controller.gamma:g} N); the internal force gamma (I - W+W) [1..1] does "
            "not lift that muscle, so no gamma helps: use another muscle arrangement",
            field="controller.gamma",
        )
    if controller.alpha_max is not None:
        need = holding_tension(W_d, g_hat if g_hold is None else g_hold)
        if controller.alpha_max < need:
            warnings.warn(
                SetupWarning(
                    f"{controller.alpha_max:g} N is below the {need:.4g} N peak tension that holding x_d "
                    "against gravity needs (pull-only muscles): the arm cannot stay at the target",
                    field="controller.alpha_max",
                ),
                stacklevel=3,
            )


@jit
def _delay_line(s, n_muscles):
    """An empty delay line for a run of settings ``s``: D + 1 entries with feedback, else one.

    Each entry: end-point error (2), velocity (2), J_hat row by row (n x 2).
    """
    slots = s.delay_samples + 1 if s.feedback else 1
    return np.zeros((slots, 4 + 2 * n_muscles))


# The per-sample helpers allocate nothing: compiled without reference counting
# (see musculo.physics.kinematics). They are called, not inlined: numba's IR
# inlining of them made the kernel a third slower.


@jit(_nrt=False)
def _view(s, xm, Jm, W, dth1, dth2, Jhat):
    """What the camera sees at a posture: returns (ex, ey, vx, vy), writes J_hat.

    The end-point error x - x_d (m) and velocity J dtheta (m/s) from the end
    point ``xm``, its Jacobian ``Jm`` and the speeds; J_hat = W+ J^T into
    ``Jhat``, all at the current (undelayed) posture.
    """
    _force_to_tension(W, Jm, Jhat)
    ex = xm[0] - s.xd[0]
    ey = xm[1] - s.xd[1]
    vx = Jm[0, 0] * dth1 + Jm[0, 1] * dth2
    vy = Jm[1, 0] * dth1 + Jm[1, 1] * dth2
    return ex, ey, vx, vy


@jit(_nrt=False)
def _believed_jhat(arm_hat, sites_hat, th1, th2, q, W, Jm, Jhat):
    """J_hat = W+ J^T at the measured posture with the kinematics the controller believes.

    ``arm_hat`` and ``sites_hat`` are the packed believed arm and muscle sites
    (SPEC sec. 5, estimated kinematics); ``q``, ``W``, ``Jm`` are scratch
    arrays of the shapes of the true ones. Overwrites ``Jhat``.
    """
    c1, s1, _, _, c12, s12 = _geometry(arm_hat, sites_hat, th1, th2, q, W)
    _jacobian(arm_hat, c1, s1, c12, s12, Jm)
    _force_to_tension(W, Jm, Jhat)


@jit(_nrt=False)
def _camera(line, k, delay, ex, ey, vx, vy, Jhat):
    """The camera's delay line at sample ``k`` (SPEC sec. 6): store a view, return an old one.

    Stores the view of sample k (``ex, ey, vx, vy`` and ``Jhat``) in entry
    k mod (D + 1) of ``line`` (D = ``delay`` samples), then returns the view
    of sample k - D, its J_hat written into ``Jhat``. Before t = T the
    controller sees sample 0, the arm resting at x0: the history is constant.
    """
    slots = line.shape[0]
    m = Jhat.shape[0]
    put = k % slots
    line[put, 0] = ex
    line[put, 1] = ey
    line[put, 2] = vx
    line[put, 3] = vy
    for j in range(m):
        line[put, 4 + 2 * j] = Jhat[j, 0]
        line[put, 5 + 2 * j] = Jhat[j, 1]
    get = (k - delay) % slots if k >= delay else 0
    for j in range(m):
        Jhat[j, 0] = line[get, 4 + 2 * j]
        Jhat[j, 1] = line[get, 5 + 2 * j]
    return line[get, 0], line[get, 1], line[get, 2], line[get, 3]


@jit(_nrt=False)
def _control_law(s, uf, Jhat, ex, ey, vx, vy, z, alpha):
    """One controller sample: writes tensions into ``alpha``, steps ``z``; returns (v, clips).

    ``(ex, ey)`` is the delayed end-point error x(t-T) - x_d (m), ``(vx, vy)``
    the delayed end-point velocity (m/s), ``Jhat`` the (n, 2) J_hat at the
    delayed posture, ``z`` the error integral (m s); the gains and the limit
    are fields of the settings record ``s``.

    alpha_bar = u_f - J_hat (Kp dx + Kv dx' + Ki z) (eq. 11, 16). Output limit
    (eq. 10, 18): with SCALE, if max alpha_bar >= alpha_max every tension is
    scaled by v = alpha_max / max alpha_bar; with CLIP each is clipped at
    alpha_max. Pull only (eq. 12): negative tensions become 0 and are
    counted in ``clips``. Then the integral takes its left-sum step,
    z_{k+1} = z_k + Ts (x(t_k - T) - x_d): sample k used z_k.
    """
    f0 = s.kp[0] * ex + s.kv[0] * vx + s.ki[0] * z[0]
    f1 = s.kp[1] * ey + s.kv[1] * vy + s.ki[1] * z[1]
    n = uf.shape[0]
    peak = -math.inf
    for j in range(n):
        a = uf[j] - (Jhat[j, 0] * f0 + Jhat[j, 1] * f1)
        alpha[j] = a
        if a > peak:
            peak = a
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
    z[0] += s.period * ex
    z[1] += s.period * ey
    return v, clips
