"""What the controller computes before a run (SPEC sec. 5, eq. 13-15), for every plant.

* :func:`feedforward_input` computes the constant feed-forward vector u_f
  (eq. 13-15) once, before a run, from the controller's *estimated* masses;
  :func:`internal_force_feedforward` is its formula for any plant's geometry;
* :func:`check_feedforward` refuses a u_f that asks a muscle to push and
  warns when the limit cannot hold the target (:func:`holding_tension`,
  :func:`positive_internal_force`).

What it computes at every sample is compiled, in
:mod:`musculo.sim._control_law`: one controller sample that every plant's
loop calls.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from ..config.controller import ControllerConfig
from ..config.params import ArmParameters, Estimate, MuscleGeometry
from ..errors import GeometryError, ParameterError, SetupNote, SetupWarning
from ..physics.dynamics import gravity_stiffness, gravity_torque
from ..physics.kinematics import inverse_kinematics
from ..physics.muscles import check_rank, moment_arms, muscle_length_hessians, muscle_lengths
from .internal_force import InternalForce, StiffnessTerms, internal_force

__all__ = [
    "feedforward_part",
    "check_feedforward",
    "feedforward_input",
    "holding_tension",
    "internal_force_feedforward",
    "positive_internal_force",
]


def internal_force_feedforward(W_d: np.ndarray, g_hat: np.ndarray, gamma: float, k_e=None) -> np.ndarray:
    """u_f = (I - W+ W) k_e + W+ g_hat with k_e = gamma [1, ..., 1] (eq. 13-14), or the ``k_e`` given.

    Any plant's geometry can supply ``W_d`` and ``g_hat`` (the built-in arm,
    or a MuJoCo model's tendons and gravity forces).

    Parameters
    ----------
    W_d : (2, n) array
        Moment arms at the desired posture, m.
    g_hat : (2,) array
        Estimated gravity torque at the desired posture, N m.
    gamma : float
        Internal-force magnitude, N.
    k_e : (n,) array, optional
        Internal force, N; default gamma [1, ..., 1].

    Returns
    -------
    (n,) ndarray
        The feed-forward tensions u_f, N.
    """
    n = W_d.shape[1]
    W_pinv, null = _projections(np.ascontiguousarray(W_d, dtype=np.float64))
    k = np.full(n, float(gamma)) if k_e is None else np.asarray(k_e, dtype=float)
    return null @ k + W_pinv @ g_hat


def _projections(W_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """W+ = W^T (W W^T)^-1 and the null-space projector I - W+ W of a (2, n) ``W_d``, remembered.

    The runs of a sweep or an atlas share their target and kinematics (only
    their estimated masses differ), so most of them ask for the W_d of the run
    before: the same arrays, computed once.
    """
    key = (W_d.shape, W_d.tobytes())
    hit = _PROJECTIONS.get(key)
    if hit is None:
        n = W_d.shape[1]
        W_pinv = W_d.T @ np.linalg.inv(W_d @ W_d.T)
        null = np.eye(n) - W_pinv @ W_d
        W_pinv.setflags(write=False)
        null.setflags(write=False)
        hit = _PROJECTIONS[key] = (W_pinv, null)
        if len(_PROJECTIONS) > _REMEMBERED:
            del _PROJECTIONS[next(iter(_PROJECTIONS))]
    return hit


def _target_geometry(
    arm: ArmParameters, muscles: MuscleGeometry, xd, theta_d
) -> tuple[np.ndarray, np.ndarray]:
    """(theta_d, W_d) of the target on ``arm`` with ``muscles``, checked (reach, rank), remembered.

    An unreachable target or a singular W_d raises every time (nothing is
    remembered of it); arguments that are not hashable are not remembered.
    """
    try:
        key = (arm, muscles, xd, theta_d)
        hit = _TARGETS.get(key)
    except TypeError:  # an array for xd: computed each time
        key, hit = None, None
    if hit is None:
        th_d = (
            inverse_kinematics(arm, xd, name="task.xd") if theta_d is None else np.array(theta_d, dtype=float)
        )
        W_d = moment_arms(arm, muscles, th_d)
        check_rank(W_d, th_d)
        if key is None:
            return th_d, W_d
        th_d.setflags(write=False)
        W_d.setflags(write=False)
        hit = _TARGETS[key] = (th_d, W_d)
        if len(_TARGETS) > _REMEMBERED:
            del _TARGETS[next(iter(_TARGETS))]
    return hit


#: How many targets and projections are remembered (the oldest is forgotten first).
_REMEMBERED = 64
_PROJECTIONS: dict = {}
_TARGETS: dict = {}


def feedforward_part(controller: ControllerConfig) -> ControllerConfig:
    """The feed-forward part of ``controller`` as a controller of its own.

    Kind ``"feedforward"`` with the same gamma, internal force, output limit
    and saturation rule: what the arm gets from u_f when the feedback term is
    zero.

    Parameters
    ----------
    controller : ControllerConfig
        A controller with a feed-forward input (``"feedforward"`` or
        ``"proposed"``).

    Returns
    -------
    ControllerConfig
        A copy of ``controller`` of kind ``"feedforward"``.

    Raises
    ------
    ParameterError
        For a controller without feed-forward (``"feedback"``): it has no
        field of its own, only gravity.
    """
    if not controller.uses_feedforward:
        raise ParameterError(
            f"the {controller.kind!r} controller has no feed-forward input, so no internal-force field; "
            "choose 'feedforward' or 'proposed'",
            field="controller",
        )
    return dataclasses.replace(controller, kind="feedforward", saturation=controller.saturation)


def feedforward_input(
    arm: ArmParameters,
    muscles: MuscleGeometry,
    estimate: Estimate,
    controller: ControllerConfig,
    xd,
    *,
    check: bool = True,
    theta_d=None,
    details: bool = False,
    hill=None,
):
    """The constant feed-forward tensions u_f in N (eq. 13-15) for the built-in arm.

    u_f = (I - W+(th_d) W(th_d)) k_e + W+(th_d) g_hat(th_d), th_d = IK(x_d),
    with g_hat from the estimated masses and centres of mass. All of it is
    computed with the kinematics the controller believes (SPEC sec. 5):
    ``estimate.length`` and ``estimate.muscles`` where given, else the true
    ``arm`` and ``muscles``. Zero for the feedback-only controller.

    ``theta_d`` (rad), when given, is the target posture itself (``task.theta_d``).
    With ``details`` the result is (u_f, :class:`InternalForce`): how k_e was chosen.
    ``hill`` (the packed Hill-type muscle parameters, if the muscles are)
    bounds an ``"auto"`` internal force by the tensions the muscles can
    produce at theta_d.

    With ``check`` (the default, as every run uses it) a set-up that cannot
    mean anything is refused or warned about (:func:`check_feedforward`);
    an analysis that maps such set-ups asks for ``check=False``.

    Parameters
    ----------
    arm : ArmParameters
        The true arm (its link lengths are replaced by ``estimate.length``
        where that is given).
    muscles : MuscleGeometry
        The true muscle sites (replaced by ``estimate.muscles`` where given).
    estimate : Estimate
        What the controller believes: masses (kg), centres of mass (m) and
        optionally link lengths and muscle sites.
    controller : ControllerConfig
        Gives ``gamma`` (N), ``internal_force``, ``alpha_max`` (N) and whether
        the controller has a feed-forward input at all.
    xd : (2,) array_like
        Target end point x_d, m; unused when ``theta_d`` is given.
    check : bool, default True
        Refuse or warn about a meaningless set-up (:func:`check_feedforward`)
        and warn with the note of an ``"auto"`` internal force.
    theta_d : (2,) array_like, optional
        Target posture, rad; default the inverse kinematics of ``xd`` on the
        arm the controller believes.
    details : bool, default False
        Also return the :class:`InternalForce` chosen.
    hill : (n, N_PACKED) array, optional
        Packed Hill-type muscle parameters; None for ideal muscles.

    Returns
    -------
    (n,) ndarray or tuple of (ndarray, InternalForce)
        u_f in N (zeros for the feedback-only controller); with ``details``,
        ``(u_f, internal force)`` (``how = "none"`` without feed-forward).

    Raises
    ------
    GeometryError
        (field ``task.xd``) when ``xd`` is out of reach of the believed arm or
        on the border of its workspace; (field ``muscles``) when the moment
        arms W are singular at theta_d, or, from :func:`internal_force` and
        with ``check`` from :func:`check_feedforward`, when no all-positive
        internal force exists there. With an estimate of its own kinematics
        the error of :func:`check_feedforward` names ``estimate.muscles`` or
        ``estimate.length`` instead.
    ParameterError
        (field ``controller.internal_force``) from :func:`internal_force`: a
        ``k_e`` of the wrong length, or an ``"auto"`` that finds none; with
        ``check``, from :func:`check_feedforward`: a u_f that asks a muscle
        to push (field ``controller.gamma`` or ``controller.internal_force``).

    Warns
    -----
    SetupNote
        With ``check``, what an ``"auto"`` internal force chose.
    SetupWarning
        With ``check``, when ``alpha_max`` cannot hold the target.
    """
    if not controller.uses_feedforward:
        zero = np.zeros(len(muscles))
        return (zero, InternalForce(zero, "none")) if details else zero
    if estimate.length is not None:
        arm = dataclasses.replace(arm, length=estimate.length)
    if estimate.muscles is not None:
        muscles = estimate.muscles
    th_d, W_d = _target_geometry(arm, muscles, xd, theta_d)
    mass, com = estimate.planar(arm)
    g_hat = gravity_torque(arm, th_d, mass=mass, com=com)

    def stiffness() -> StiffnessTerms:
        # what the controller believes: its arm, sites and masses
        return gravity_stiffness(arm, th_d, mass=mass, com=com), muscle_length_hessians(arm, muscles, th_d)

    def producible():
        from ..physics.hill import muscle_curves

        active, passive = muscle_curves(hill, muscle_lengths(arm, muscles, th_d), np.zeros(len(muscles)))
        return passive, active + passive

    chosen = internal_force(
        W_d, g_hat, controller, muscles.names, stiffness, None if hill is None else producible
    )
    uf = internal_force_feedforward(W_d, g_hat, controller.gamma, chosen.k_e)
    if check and chosen.note:
        warnings.warn(SetupNote(chosen.note, field="controller.internal_force"), stacklevel=2)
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
    return (uf, chosen) if details else uf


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


def _pushing(uf: np.ndarray) -> tuple[bool, float]:
    """Whether a tension of ``uf`` (N) is below ``-tol``, and ``tol = 1e-9 max(1, max |u_f|)`` (N).

    A few numbers: Python's min and max answer quicker than numpy's
    reductions, with the same floats; with a NaN, numpy's way (a NaN is
    no push, and leaves ``tol`` at 1e-9).
    """
    values = uf.ravel().tolist()
    if values and all(v == v for v in values):
        tol = 1e-9 * max(1.0, -min(values), max(values))
        return min(values) < -tol, tol
    tol = 1e-9 * max(1.0, float(np.abs(uf).max()))
    return bool(np.any(uf < -tol)), tol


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
    pushing, tol = _pushing(uf)
    if pushing:
        j = int(np.argmin(uf))
        what = f"the feed-forward tension u_f of muscle {names[j]!r} at x_d is {uf[j]:.4g} N"
        what += ", but muscles only pull"
        if not positive_internal_force(W_d):
            raise GeometryError(
                f"{what}; and this arrangement cannot hold an internal force at all (no all-positive "
                "tensions in the null space of W at x_d): another muscle arrangement is needed",
                field="muscles",
            )
        if controller.internal_force is not None:
            raise ParameterError(
                f"{what} with this k_e; choose another, or internal_force = 'auto'",
                field="controller.internal_force",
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
                "every u_f tension positive, or choose the internal force (internal_force = 'auto'), or use "
                "another muscle arrangement",
                field="controller.gamma",
            )
        raise ParameterError(
            f"{what} (gamma = {controller.gamma:g} N); the internal force gamma (I - W+W) [1..1] does "
            "not lift that muscle, so no gamma helps; another internal force in the null space may: "
            "internal_force = 'auto' looks for one",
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
