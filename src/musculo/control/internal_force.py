"""The internal force k_e of the feed-forward (SPEC sec. 5, eq. 14): gamma [1, ..., 1], given, or "auto".

``internal_force = "auto"`` is an optimisation: over the internal forces of
norm gamma sqrt(n) in the null space of W, the one whose feed-forward field is
stiffest at theta_d (the largest smallest eigenvalue of the stiffness's
symmetric part), with every tension inside its bounds.
:func:`musculo.control.feedforward.feedforward_input` calls it through
:func:`internal_force`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..config.controller import AUTO, ControllerConfig
from ..errors import GeometryError, ParameterError

__all__ = [
    "AUTO_MARGIN",
    "AUTO_STARTS",
    "InternalForce",
    "StiffnessTerms",
    "auto_internal_force",
    "internal_force",
]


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


def _limits(b, lower, upper, gamma):
    """(lo, hi, r): the tensions' bounds at gamma's margin (N; hi None without ``upper``), and the
    right-hand sides r of the constraints A c <= r on the null-space coordinates c."""
    margin = AUTO_MARGIN * float(gamma)
    lo = margin + (np.zeros(len(b)) if lower is None else np.asarray(lower, dtype=float))
    hi = None if upper is None else np.asarray(upper, dtype=float) - margin
    return lo, hi, (b - lo) if hi is None else np.r_[b - lo, hi - b]


def _least_gamma(n: int, rho: float, least_point) -> float | None:
    """The least gamma whose own sphere holds a feasible internal force, rounded up to 4 digits.

    ``least_point(gamma)`` is the least-norm feasible c at gamma's margin, or
    None, computed as the refusal at that gamma computes it. The margin every
    tension keeps grows with gamma (:data:`AUTO_MARGIN`), so rho / sqrt(n)
    alone can fail again by a hair: gamma is raised to the least norm at its
    own margin until the rounded value passes the refusal's own test. None
    when that margin leaves no feasible point, or no gamma passes.
    """
    gamma = rho / math.sqrt(n)
    for _ in range(12):
        digits = 3 - math.floor(math.log10(gamma)) if gamma > 0 else 0
        gamma = math.ceil(gamma * 10**digits) / 10**digits
        c = least_point(gamma)
        if c is None:
            return None
        need = float(np.linalg.norm(c))
        if need <= gamma * math.sqrt(n) * (1.0 + 1e-9):
            return gamma
        gamma = need / math.sqrt(n)
    return None


def _lambda_min(K: np.ndarray) -> float:
    return float(np.linalg.eigvalsh(0.5 * (K + K.T))[0])


def auto_internal_force(
    W_d, g_hat, gamma: float, terms: StiffnessTerms, names=None, *, lower=None, upper=None
) -> InternalForce:
    """The internal force of norm gamma sqrt(n) in the null space of W that makes the stiffest field.

    Among k_e = Z c (Z an orthonormal basis of the null space of W_d,
    ``|c| = gamma sqrt(n)``, the norm of the paper's gamma [1, ..., 1]) with every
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

    Parameters
    ----------
    W_d : (2, n) array_like
        Moment arms at theta_d, m.
    g_hat : (2,) array_like
        Estimated gravity torque at theta_d, N m.
    gamma : float
        The internal-force magnitude of the paper, N: k_e has norm
        gamma sqrt(n), and every tension keeps a margin of
        :data:`AUTO_MARGIN` gamma.
    terms : StiffnessTerms
        ``(K0, H)``: K0 (2, 2) in N m/rad and H (n, 2, 2) in m/rad^2, with the
        field's stiffness K(alpha) = K0 + sum_j alpha_j H[j].
    names : sequence of str, optional
        The muscles' names, for the note and the messages; default ``#0``,
        ``#1``, ...
    lower, upper : (n,) array_like, optional
        The least and most tension each muscle can produce at theta_d, N
        (Hill-type muscles); default 0 and no upper bound.

    Returns
    -------
    InternalForce
        ``how = "auto"``, ``k_e`` (n,) in N, a ``note`` comparing the choice
        with the paper's gamma [1, ..., 1], and ``stiffness_eigs`` (2,), the
        eigenvalues of the stiffness's symmetric part with it, N m/rad.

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
    lo, hi, r = _limits(b, lower, upper, gamma)
    what = "positive" if lower is None and upper is None else "within what the muscles can produce there"
    # the constraints as A c <= r: tensions above lo (and below hi)
    A = -Z if hi is None else np.vstack([-Z, Z])
    Kb = K0 + np.einsum("j,jkl->kl", b, H)
    G = np.einsum("ji,jkl->ikl", Z, H)  # dK/dc_i

    def stiffness(c):
        return Kb + np.einsum("i,ikl->kl", c, G)

    def feasible(c) -> bool:
        return bool(np.all(A @ c <= r + slack))

    def least_point(at_gamma):
        """The feasible c of least norm at ``at_gamma``'s margin (N), or None where none is feasible.

        A point inside the constraints comes from a linear programme in a box
        (max s subject to A c + s <= r); SLSQP then goes to the least norm from
        it, and may stop on a line search at the optimum: its end is used
        whenever it is feasible, else the inside point.
        """
        bound = _limits(b, lower, upper, at_gamma)[2]
        size = float(at_gamma) * math.sqrt(n)
        box = 10.0 * max(size, float(np.abs(b).max()), 1.0)
        lp = linprog(
            np.r_[np.zeros(d), -1.0],
            A_ub=np.hstack([A, np.ones((len(bound), 1))]),
            b_ub=bound,
            bounds=[(-box, box)] * d + [(None, None)],
        )
        if lp.status != 0 or -lp.fun < 0.0:
            return None
        least = minimize(
            lambda c: float(c @ c),
            lp.x[:d],
            jac=lambda c: 2.0 * c,
            constraints=[{"type": "ineq", "fun": lambda c: bound - A @ c, "jac": lambda c: -A}],
            method="SLSQP",
            options={"maxiter": 500, "ftol": 1e-14},
        )
        tolerance = 1e-7 * max(size, 1.0)
        return least.x if bool(np.all(A @ least.x <= bound + tolerance)) else lp.x[:d]

    c_min = least_point(gamma)
    if c_min is None:
        raise GeometryError(
            f"no internal force in the null space of W at x_d keeps every feed-forward tension {what} "
            "(internal_force = 'auto'): another muscle arrangement or target is needed",
            field="muscles",
        )
    inside_jac = np.hstack([-A, np.zeros((len(r), 1))])  # constant: the constraints are linear in c
    inside = {
        "type": "ineq",
        "fun": lambda y: r - A @ y[:d],
        "jac": lambda y: inside_jac.copy(),
    }
    rho = float(np.linalg.norm(c_min))
    if rho > radius * (1.0 + 1e-9):
        named = _least_gamma(n, rho, least_point)
        enough = (
            f"controller.gamma >= {named:g} N"
            if named is not None
            else "and no controller.gamma found leaves one: the margin grows with gamma"
        )
        raise ParameterError(
            f"no internal force of norm gamma sqrt({n}) = {radius:.4g} N keeps every feed-forward tension "
            f"{what} at x_d; the least that does has norm {rho:.4g} N ({enough})",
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

    g11, g22, g12 = G[:, 0, 0], G[:, 1, 1], G[:, 0, 1]
    # the Jacobians are filled in place of np.r_, which cost a fifth of the search
    psd_rows = np.empty((3, d + 1))
    psd_rows[0, :d], psd_rows[1, :d], psd_rows[:2, d] = g11, g22, -1.0

    def psd_jac(y):
        K = stiffness(y[:d])
        a, c = K[0, 0] - y[d], K[1, 1] - y[d]
        out = psd_rows.copy()
        out[2, :d] = g11 * c + a * g22 - 2.0 * K[0, 1] * g12
        out[2, d] = -(a + c)
        return out

    def sphere_jac(y):
        out = np.zeros((1, d + 1))
        out[0, :d] = 2 * y[:d]
        return out

    sphere = {
        "type": "eq",
        "fun": lambda y: np.array([y[:d] @ y[:d] - radius**2]),
        "jac": sphere_jac,
    }
    objective_jac = np.zeros(d + 1)
    objective_jac[d] = -1.0
    best, best_t = None, -math.inf
    scale = max(radius, 1.0)
    for c0 in starts:
        y0 = np.r_[c0, _lambda_min(stiffness(c0))]
        res = minimize(
            lambda y: -y[d],
            y0,
            jac=lambda y: objective_jac.copy(),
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
