"""What the controller computes before a run (SPEC sec. 5, eq. 13-15), for every plant.

* :func:`feedforward_input` computes the constant feed-forward vector u_f
  (eq. 13-15) once, before a run, from the controller's *estimated* masses;
  :func:`internal_force_feedforward` is its formula for any plant's geometry;
* :func:`check_feedforward` refuses a u_f that asks a muscle to push and
  warns when the limit cannot hold the target (:func:`holding_tension`,
  :func:`positive_internal_force`).

What it computes at every sample is compiled, in
:mod:`musculo.sim._controller`: one controller sample that every plant's
loop calls.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from ..config.controller import ControllerConfig
from ..config.params import ArmParameters, Estimate, MuscleGeometry
from ..errors import GeometryError, ParameterError, SetupWarning
from ..physics.dynamics import gravity_torque
from ..physics.kinematics import inverse_kinematics
from ..physics.muscles import check_rank, moment_arms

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
