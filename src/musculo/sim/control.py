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
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..config.controller import AUTO, ControllerConfig
from ..config.params import ArmParameters, Estimate, MuscleGeometry
from ..errors import GeometryError, ParameterError, SetupNote, SetupWarning
from ..physics.dynamics import gravity_stiffness, gravity_torque
from ..physics.kinematics import inverse_kinematics
from ..physics.muscles import check_rank, moment_arms, muscle_length_hessians, muscle_lengths

__all__ = [
    "InternalForce",
    "feedforward_part",
    "auto_internal_force",
    "check_feedforward",
    "feedforward_input",
    "holding_tension",
    "internal_force",
    "internal_force_feedforward",
    "positive_internal_force",
]


def internal_force_feedforward(W_d: np.ndarray, g_hat: np.ndarray, gamma: float, k_e=None) -> np.ndarray:
    """u_f = (I - W+ W) k_e + W+ g_hat with k_e = gamma [1, ..., 1] (eq. 13-14), or the ``k_e`` given.

    Parameters
    ----------
    W_d : (2, n) moment arms at the desired posture, m.
    g_hat : (2,) estimated gravity torque at the desired posture, N m.
    gamma : internal-force magnitude, N.
    k_e : (n,) internal force, N, optional; default gamma [1, ..., 1].

    Any plant's geometry can supply ``W_d`` and ``g_hat`` (the built-in arm,
    or a MuJoCo model's tendons and gravity forces).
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


#: ``internal_force = "auto"`` keeps every u_f tension at least this share of gamma, N/N.
AUTO_MARGIN = 1e-3
#: Starting points of the ``"auto"`` search besides the two constructed ones (seeded, fixed).
AUTO_STARTS = 6


@dataclass(frozen=True)
class InternalForce:
    """The internal force k_e a controller uses at theta_d (eq. 14), and how it was chosen.

    Attributes
    ----------
    k_e : (n,) array, N.
    how : str
        ``"gamma"`` (gamma [1, ..., 1]), ``"given"`` (``controller.internal_force``)
        or ``"auto"``.
    note : str
        For ``"auto"``: one line saying what was chosen; else empty.
    stiffness_eigs : (2,) array or None
        For ``"auto"``: the eigenvalues of the stiffness at theta_d with it, N m/rad.
    """

    k_e: np.ndarray
    how: str
    note: str = ""
    stiffness_eigs: np.ndarray | None = None


#: The feed-forward's stiffness at theta_d as an affine function of the tensions:
#: ``(K0, H)`` with K(alpha) = K0 + sum_j alpha_j H[j], N m/rad and m/rad^2.
StiffnessTerms = tuple[np.ndarray, np.ndarray]


def internal_force(
    W_d: np.ndarray,
    g_hat: np.ndarray,
    controller: ControllerConfig,
    names,
    stiffness: Callable[[], StiffnessTerms] | None = None,
    bounds: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None,
) -> InternalForce:
    """The k_e of ``controller`` at theta_d: gamma [1, ..., 1], ``internal_force`` as given, or ``"auto"``.

    ``stiffness`` gives the stiffness terms at theta_d, ``bounds`` (Hill-type
    muscles) the least and most tension each muscle can produce there (N);
    they are called for ``"auto"`` only (:func:`auto_internal_force`).

    Raises
    ------
    ParameterError
        (field ``controller.internal_force``) for a vector of the wrong
        length, or an ``"auto"`` that finds no all-positive u_f.
    GeometryError
        (field ``muscles``) when no internal force at all keeps every tension positive.
    """
    n = W_d.shape[1]
    given = controller.internal_force
    if given is None:
        return InternalForce(np.full(n, float(controller.gamma)), "gamma")
    if given == AUTO:
        if stiffness is None:
            raise ParameterError(
                "needs the stiffness of the plant's field", field="controller.internal_force"
            )
        lower, upper = (None, None) if bounds is None else bounds()
        return auto_internal_force(W_d, g_hat, controller.gamma, stiffness(), names, lower=lower, upper=upper)
    if len(given) != n:
        raise ParameterError(
            f"{len(given)} numbers for {n} muscles ({', '.join(names)})", field="controller.internal_force"
        )
    return InternalForce(np.array(given, dtype=float), "given")


def _lambda_min(K: np.ndarray) -> float:
    return float(np.linalg.eigvalsh(0.5 * (K + K.T))[0])


def auto_internal_force(
    W_d, g_hat, gamma: float, terms: StiffnessTerms, names=None, *, lower=None, upper=None
) -> InternalForce:
    """The internal force of norm gamma sqrt(n) in the null space of W that makes the stiffest field.

    Among k_e = Z c (Z an orthonormal basis of the null space of W_d, |c| =
    gamma sqrt(n), the norm of the paper's gamma [1, ..., 1]) with every
    tension of u_f = k_e + W+ g_hat at least AUTO_MARGIN gamma above zero (or
    above ``lower``, and as far below ``upper``: with Hill-type muscles, the
    tensions they can produce there, from the passive force to full
    activation), the one that maximises the smallest eigenvalue of K(u_f) =
    K0 + sum_j u_f_j H_j (the field's stiffness at theta_d, ``terms``). K is
    affine in c, its smallest eigenvalue concave; the sphere makes the
    problem non-convex, so it is solved (SLSQP, as max t subject to K - t I
    positive semi-definite) from a feasible point built from the least-norm
    feasible u_f, from the paper's direction and from AUTO_STARTS seeded
    directions, and the best feasible end is kept.

    Raises
    ------
    GeometryError
        (field ``muscles``) when the null space holds no such u_f at all.
    ParameterError
        (field ``controller.internal_force``) when none of norm gamma sqrt(n)
        exists (the least norm that has one is named) or none is found.
    """
    from scipy.linalg import null_space
    from scipy.optimize import linprog, minimize

    W = np.asarray(W_d, dtype=float)
    n = W.shape[1]
    K0, H = (np.asarray(t, dtype=float) for t in terms)
    names = list(names) if names is not None else [f"#{j}" for j in range(n)]
    W_pinv = W.T @ np.linalg.inv(W @ W.T)
    b = W_pinv @ np.asarray(g_hat, dtype=float)
    Z = null_space(W)
    d = Z.shape[1]
    radius = float(gamma) * math.sqrt(n)
    margin = AUTO_MARGIN * float(gamma)
    slack = 1e-7 * max(radius, 1.0)  # the solver's tolerance on the constraints, N
    lo = margin + (np.zeros(n) if lower is None else np.asarray(lower, dtype=float))
    hi = None if upper is None else np.asarray(upper, dtype=float) - margin
    what = "positive" if lower is None and upper is None else "within what the muscles can produce there"
    # the constraints as A c <= r: tensions above lo (and below hi)
    A = -Z if hi is None else np.vstack([-Z, Z])
    r = (b - lo) if hi is None else np.r_[b - lo, hi - b]
    Kb = K0 + np.einsum("j,jkl->kl", b, H)
    G = np.einsum("ji,jkl->ikl", Z, H)  # dK/dc_i

    def stiffness(c):
        return Kb + np.einsum("i,ikl->kl", c, G)

    def feasible(c) -> bool:
        return bool(np.all(A @ c <= r + slack))

    # a point inside the constraints, in a box: max s subject to A c + s <= r
    box = 10.0 * max(radius, float(np.abs(b).max()), 1.0)
    lp = linprog(
        np.r_[np.zeros(d), -1.0],
        A_ub=np.hstack([A, np.ones((len(r), 1))]),
        b_ub=r,
        bounds=[(-box, box)] * d + [(None, None)],
    )
    if lp.status != 0 or -lp.fun < 0.0:
        raise GeometryError(
            f"no internal force in the null space of W at x_d keeps every feed-forward tension {what} "
            "(internal_force = 'auto'): another muscle arrangement or target is needed",
            field="muscles",
        )
    inside = {
        "type": "ineq",
        "fun": lambda y: r - A @ y[:d],
        "jac": lambda y: np.hstack([-A, np.zeros((len(r), 1))]),
    }
    least = minimize(
        lambda c: float(c @ c),
        lp.x[:d],
        jac=lambda c: 2.0 * c,
        constraints=[{"type": "ineq", "fun": lambda c: r - A @ c, "jac": lambda c: -A}],
        method="SLSQP",
        options={"maxiter": 500, "ftol": 1e-14},
    )
    # SLSQP may stop on a line search at the optimum: its end is used whenever it is feasible
    c_min = least.x if feasible(least.x) else lp.x[:d]
    rho = float(np.linalg.norm(c_min))
    if rho > radius * (1.0 + 1e-9):
        raise ParameterError(
            f"no internal force of norm gamma sqrt({n}) = {radius:.4g} N keeps every feed-forward tension "
            f"{what} at x_d; the least that does has norm {rho:.4g} N (controller.gamma >= "
            f"{rho / math.sqrt(n):.4g} N)",
            field="controller.internal_force",
        )
    starts = []
    # from the least-norm point along a direction in which every tension grows, out to the sphere
    up = linprog(
        np.r_[np.zeros(d), -1.0],
        A_ub=np.hstack([-Z, np.ones((n, 1))]),
        b_ub=np.zeros(n),
        bounds=[(-1.0, 1.0)] * d + [(None, None)],
    )
    if up.status == 0 and -up.fun > 1e-12:
        u = up.x[:d]
        # |c_min + s u| = radius, s >= 0
        qa, qb, qc = u @ u, 2.0 * c_min @ u, c_min @ c_min - radius**2
        s_ = (-qb + math.sqrt(max(qb * qb - 4 * qa * qc, 0.0))) / (2 * qa)
        starts.append(c_min + s_ * u)
    paper = Z.T @ np.ones(n)
    if np.linalg.norm(paper) > 1e-12:
        starts.append(paper * (radius / np.linalg.norm(paper)))
    rng = np.random.default_rng(0)
    for _ in range(AUTO_STARTS):
        v = rng.standard_normal(d)
        starts.append(v * (radius / np.linalg.norm(v)))

    def psd(y):
        K = stiffness(y[:d])
        t = y[d]
        return np.array([K[0, 0] - t, K[1, 1] - t, (K[0, 0] - t) * (K[1, 1] - t) - K[0, 1] ** 2])

    def psd_jac(y):
        K = stiffness(y[:d])
        a, c = K[0, 0] - y[d], K[1, 1] - y[d]
        g11, g22, g12 = G[:, 0, 0], G[:, 1, 1], G[:, 0, 1]
        return np.array(
            [
                np.r_[g11, -1.0],
                np.r_[g22, -1.0],
                np.r_[g11 * c + a * g22 - 2.0 * K[0, 1] * g12, -(a + c)],
            ]
        )

    sphere = {
        "type": "eq",
        "fun": lambda y: np.array([y[:d] @ y[:d] - radius**2]),
        "jac": lambda y: np.r_[2 * y[:d], 0.0][None, :],
    }
    best, best_t = None, -math.inf
    scale = max(radius, 1.0)
    for c0 in starts:
        y0 = np.r_[c0, _lambda_min(stiffness(c0))]
        res = minimize(
            lambda y: -y[d],
            y0,
            jac=lambda y: np.r_[np.zeros(d), -1.0],
            constraints=[sphere, inside, {"type": "ineq", "fun": psd, "jac": psd_jac}],
            method="SLSQP",
            options={"maxiter": 300, "ftol": 1e-12},
        )
        for c in (res.x[:d], c0):
            ok = feasible(c) and abs(np.linalg.norm(c) - radius) <= 1e-7 * scale
            if ok:
                t = _lambda_min(stiffness(c))
                if t > best_t:
                    best, best_t = c, t
    if best is None:
        raise ParameterError(
            f"found no internal force of norm {radius:.4g} N that keeps every feed-forward tension {what} "
            "at x_d; try another gamma",
            field="controller.internal_force",
        )
    k_e = Z @ best
    uf = k_e + b
    eigs = np.linalg.eigvalsh(0.5 * (stiffness(best) + stiffness(best).T))
    paper_uf = (np.eye(n) - W_pinv @ W) @ np.full(n, float(gamma)) + b
    paper_eigs = np.linalg.eigvalsh(K0 + np.einsum("j,jkl->kl", paper_uf, H))
    below = paper_uf - (lo - margin)
    if np.all(below >= 0.0) and (hi is None or np.all(paper_uf <= hi + margin)):
        paper = f"the paper's gamma [1, ..., 1]: {np.round(paper_eigs, 3).tolist()}"
    elif np.any(below < 0.0):
        j = int(np.argmin(below))
        floor = "push" if lower is None else f"fall below the {lo[j] - margin:.4g} N it produces there"
        paper = f"the paper's gamma [1, ..., 1] makes {names[j]!r} {floor} ({paper_uf[j]:.4g} N)"
    else:
        j = int(np.argmax(paper_uf - hi))
        paper = (
            f"the paper's gamma [1, ..., 1] asks {names[j]!r} for more than it can produce "
            f"({paper_uf[j]:.4g} N)"
        )
    note = (
        f"internal_force = 'auto' chose k_e = {np.round(k_e, 2).tolist()} N "
        f"(norm {radius:.4g} N = gamma sqrt({n})): u_f = {np.round(uf, 2).tolist()} N, stiffness "
        f"eigenvalues at theta_d {np.round(eigs, 3).tolist()} N m/rad ({paper})"
    )
    return InternalForce(k_e, "auto", note, eigs)


def feedforward_part(controller: ControllerConfig) -> ControllerConfig:
    """The feed-forward part of ``controller`` as a controller of its own.

    Kind ``"feedforward"`` with the same gamma, internal force, output limit
    and saturation rule: what the arm gets from u_f when the feedback term is
    zero.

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
