"""The feed-forward of an arm of n joints and m muscles: u_f, a balance, the stiffest internal force.

The planar arm's feed-forward (:mod:`musculo.control.feedforward`) in n
dimensions, for any plant that supplies its moment arms and loads (a MuJoCo
arm with n independent joint coordinates z, n from 1 to about 30, and m
muscles, m up to about 70). Pure maths: numpy and scipy, and cvxpy for the
stiffest internal force.

Conventions. The tensions u (m,), N, give the joint torques tau = W u, with W
(n, m) the moment arms, m (W = -dl/dz, l the muscle lengths; a row of a
sliding joint is dimensionless and its torque a force in N: read "N m" as
"N" and "N m/rad" as "N/m" there). At the target posture the muscles must
supply g (n,), N m (gravity and springs, computed by the caller; for the
controller its estimate g_hat): the balance is W u = g. Each tension has
bounds lo <= u <= hi (for a muscle of MuJoCo: its passive force at the target
length and that plus its full active force; for an ideal tension source 0
and a cap, or inf). The stiffness of the feed-forward at the target is
affine in the tensions, K(u) = K0 + sum_i u_i Ku[i], N m/rad (K = -d tau_net/dz,
see :func:`stiffness_terms_from_muscles`), not symmetric in general: what
resists a small displacement dz is its symmetric part S(u) = (K + K^T) / 2.

* :func:`feedforward_tensions`: u_f = (I - W+ W) k_e + W+ g_hat for a given
  internal force k_e; :func:`balance_residual`: how far a u is from W u = g.
* :func:`balance`: tensions within their bounds that balance g, with the most
  margin to the bounds, or a :class:`BalanceError` naming the joints whose
  torque cannot be reached.
* :func:`best_internal_force`: the balanced tensions within the bounds that
  maximise the smallest eigenvalue of S(u) (a semi-definite programme), as a
  :class:`StiffnessOptimum`.
* :func:`stiffness_terms_from_muscles`: K0 and Ku from the muscles' curves
  with activations held.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import MusculoError, ParameterError, PlantError

__all__ = [
    "TIED",
    "WEAK_COMPONENT",
    "BalanceError",
    "StiffnessOptimum",
    "balance",
    "balance_residual",
    "best_internal_force",
    "feedforward_tensions",
    "stiffness_terms_from_muscles",
]

#: A joint belongs to the weak directions when its component in them is at least this, 1.
WEAK_COMPONENT = 0.3
#: Eigenvalues within this share of the spectrum's largest magnitude of the smallest are tied with it, 1.
TIED = 1e-5
#: The balance is feasible when the least normalised margin is at least minus this (rounding), 1.
_MARGIN_TOL = 1e-9
#: A joint's torque counts as out of reach above this share of the load's scale, 1.
_SHORT_TOL = 1e-7
#: Solver output outside the bounds by at most this share of a tension's range is rounding, 1.
_ROUNDING = 1e-9
_LINPROG = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
#: The conic solvers' tolerances, on the scaled problem (tensions over their ranges, S over its norm).
_OPTIONS = {
    "CLARABEL": {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9},
    "SCS": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 200_000},
}


class BalanceError(MusculoError):
    """No tensions within their bounds balance the load: ``joints`` names the joints out of reach.

    Parameters
    ----------
    problem, field : str
        As for :class:`~musculo.errors.MusculoError`: what is wrong, and the offending input.
    joints : tuple of str, optional
        The joints whose torque cannot be reached, the largest shortfall first.
    shortfall : (n,) array, optional
        Per joint, the part of the load no tensions within the bounds supply, N m
        (the least total, in the sense of the sum of magnitudes; positive where
        the muscles fall short of a positive load).
    """

    def __init__(self, problem: str, *, field: str | None = None, joints=(), shortfall=None):
        super().__init__(problem, field=field)
        self.joints = tuple(joints)
        self.shortfall = None if shortfall is None else np.asarray(shortfall, dtype=float)

    def at(self, field: str | None) -> BalanceError:
        """The same problem, reported under another field name, with its joints and shortfall.

        Parameters
        ----------
        field : str or None
            The new field name.

        Returns
        -------
        BalanceError
        """
        err = BalanceError(self.problem, field=field, joints=self.joints, shortfall=self.shortfall)
        err.__cause__ = self.__cause__
        return err

    def __reduce__(self):
        return _rebuild_balance, (self.problem, self.field, self.joints, self.shortfall)


def _rebuild_balance(problem, field, joints, shortfall):
    return BalanceError(problem, field=field, joints=joints, shortfall=shortfall)


# -- input checks -------------------------------------------------------------------------------------------


def _array(value, field: str, ndim: int, what: str, *, allow_inf: bool = False) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"expected {what}, got {type(value).__name__}", field=field) from None
    if arr.ndim != ndim:
        raise ParameterError(f"expected {what}, got an array of shape {arr.shape}", field=field)
    bad = np.isnan(arr) | (np.isinf(arr) if not allow_inf else np.isneginf(arr))
    if bad.any():
        raise ParameterError(f"{int(bad.sum())} entries are not finite numbers", field=field)
    return arr


def _moment_arms(W) -> np.ndarray:
    W = _array(W, "W", 2, "an (n, m) array of moment arms (n joints, m muscles)")
    if W.shape[0] == 0 or W.shape[1] == 0:
        raise ParameterError(f"needs at least one joint and one muscle, got shape {W.shape}", field="W")
    return W


def _vector(value, field: str, size: int, of: str, *, allow_inf: bool = False) -> np.ndarray:
    arr = _array(value, field, 1, f"a vector of {size} numbers, one per {of}", allow_inf=allow_inf)
    if arr.size != size:
        raise ParameterError(f"{arr.size} numbers for the {size} {of}s of W", field=field)
    return arr


def _names(names, size: int, field: str, default: str) -> list[str]:
    if names is None:
        return [f"{default}[{k}]" for k in range(size)]
    names = [str(x) for x in names]
    if len(names) != size:
        raise ParameterError(f"{len(names)} names for {size} {field.split('_')[0]}s", field=field)
    return names


def _bounds(lo, hi, m: int, muscles: list[str]) -> tuple[np.ndarray, np.ndarray]:
    lo = _vector(lo, "lo", m, "muscle")
    hi = _vector(hi, "hi", m, "muscle", allow_inf=True)
    below = np.flatnonzero(hi < lo)
    if below.size:
        listed = ", ".join(muscles[i] for i in below[:5]) + (", ..." if below.size > 5 else "")
        raise ParameterError(f"below lo for {below.size} muscle(s): {listed}", field="hi")
    return lo, hi


def _pinv(W: np.ndarray) -> np.ndarray:
    return np.linalg.pinv(W, rcond=1e-12)


# -- u_f ----------------------------------------------------------------------------------------------------


def feedforward_tensions(W, g_hat, k_e) -> np.ndarray:
    """u_f = (I - W+ W) k_e + W+ g_hat: the internal force's part of k_e that does no work, and the load's.

    W+ is the Moore-Penrose pseudo-inverse, so a W of any rank is accepted;
    when g_hat is not in the range of W, u_f balances its projection on it
    (:func:`balance_residual` says by how much it misses).

    Parameters
    ----------
    W : (n, m) array_like
        Moment arms at the target posture, m.
    g_hat : (n,) array_like
        The (estimated) load the muscles must supply at the target, N m.
    k_e : (m,) array_like
        The internal force, N.

    Returns
    -------
    (m,) ndarray
        The feed-forward tensions u_f, N.

    Raises
    ------
    ParameterError
        (field ``W``, ``g_hat`` or ``internal_force``) for an input of the wrong
        shape or with entries that are not finite.
    """
    W = _moment_arms(W)
    n, m = W.shape
    g = _vector(g_hat, "g_hat", n, "joint")
    k = _vector(k_e, "internal_force", m, "muscle")
    W_pinv = _pinv(W)
    return k - W_pinv @ (W @ k) + W_pinv @ g


def balance_residual(W, u, g) -> float:
    """|W u - g|: by how much the tensions u miss the balance, N m (Euclidean norm over the joints).

    Parameters
    ----------
    W : (n, m) array_like
        Moment arms, m.
    u : (m,) array_like
        Tensions, N.
    g : (n,) array_like
        The load the muscles must supply, N m.

    Returns
    -------
    float
        The norm of W u - g, N m.

    Raises
    ------
    ParameterError
        (field ``W``, ``u`` or ``g``) for an input of the wrong shape or not finite.
    """
    W = _moment_arms(W)
    n, m = W.shape
    return float(np.linalg.norm(W @ _vector(u, "u", m, "muscle") - _vector(g, "g", n, "joint")))


# -- the balance --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Balanced:
    """A balance and its scaling: u (m,) N, the least normalised margin, the scales s (m,) N, the free set."""

    u: np.ndarray
    margin: float
    scale: np.ndarray
    free: np.ndarray


def _scales(W, g, lo, hi) -> np.ndarray:
    """Each tension's scale, N: its range hi - lo, or a typical tension where hi is inf (0 where fixed)."""
    span = hi - lo
    finite = np.isfinite(span)
    if finite.all():
        return span
    typical = float(np.max(span[finite & (span > 0)], initial=0.0))
    if typical == 0.0:
        typical = float(np.max(np.abs(_pinv(W) @ (g - W @ lo)), initial=0.0))
    if typical == 0.0:
        typical = max(float(np.max(np.abs(lo))), 1.0)
    return np.where(finite, span, typical)


def _balance(W, g, lo, hi, joints, field) -> _Balanced:
    """The balanced tensions that maximise the least margin to the bounds, each over its scale (an LP).

    Maximise t subject to W u = g, u - lo >= t s and hi - u >= t s (finite hi),
    t <= 1/2, over u and a free t: the balance within the bounds exists when
    the optimal t is not negative (to :data:`_MARGIN_TOL`, whose excursions,
    at most that share of a range, are clipped).
    """
    from scipy.optimize import linprog

    n, m = W.shape
    s = _scales(W, g, lo, hi)
    free = np.flatnonzero(s > 0)
    b = g - W @ lo
    A = W[:, free] * s[free]
    q = free.size
    if q:
        rows = np.linalg.norm(A, axis=1)
        live = rows > 0
        A_eq = np.c_[A[live] / rows[live, None], np.zeros(int(live.sum()))]
        b_eq = b[live] / rows[live]
        capped = np.flatnonzero(np.isfinite(hi[free]))
        eye = np.eye(q)
        A_ub = np.r_[np.c_[-eye, np.ones(q)], np.c_[eye[capped], np.ones(capped.size)]]
        b_ub = np.r_[np.zeros(q), np.ones(capped.size)]
        c = np.zeros(q + 1)
        c[-1] = -1.0
        res = linprog(
            c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq if live.any() else None, b_eq=b_eq if live.any() else None,
            bounds=[(None, None)] * q + [(None, 0.5)], method="highs", options=_LINPROG,
        )
        zero_rows_ok = bool(np.all(np.abs(b[~live]) <= _SHORT_TOL * _load_scale(W, g, s)))
        if res.status == 0 and zero_rows_ok and -res.fun >= -_MARGIN_TOL:
            u = lo.copy()
            u[free] = np.clip(lo[free] + s[free] * res.x[:q], lo[free], hi[free])  # by rounding at most
            return _Balanced(u, float(-res.fun), s, free)
    elif np.all(np.abs(b) <= _SHORT_TOL * _load_scale(W, g, s)):
        return _Balanced(lo.copy(), 0.0, s, free)
    raise _out_of_reach(W, g, lo, hi, s, joints, field)


def _load_scale(W, g, s) -> float:
    """The load's scale, N m: the largest load, or the largest torque a tension's scale gives."""
    return max(float(np.max(np.abs(g))), float(np.max(np.abs(W) * np.where(s > 0, s, 0.0))), 1e-300)


def _out_of_reach(W, g, lo, hi, s, joints, field) -> BalanceError:
    """The BalanceError naming the joints whose load stays out of reach in the least-shortfall LP.

    Minimise the sum over the joints of |r_j| subject to W u + r = g and
    lo <= u <= hi: the joints with r_j != 0 are those the muscles cannot
    balance (where one joint's muscles cannot reach its load, all of the
    shortfall is there).
    """
    from scipy.optimize import linprog

    n, m = W.shape
    free = np.flatnonzero(s > 0)
    q = free.size
    G = _load_scale(W, g, s)
    b = (g - W @ lo) / G
    A = W[:, free] * s[free] / G
    upper = np.where(np.isfinite(hi[free]), 1.0, np.inf)
    c = np.r_[np.zeros(q), np.ones(2 * n)]
    A_eq = np.c_[A, np.eye(n), -np.eye(n)]
    bounds = [(0.0, None if math.isinf(x) else x) for x in upper] + [(0.0, None)] * (2 * n)
    res = linprog(c, A_eq=A_eq, b_eq=b, bounds=bounds, method="highs", options=_LINPROG)
    if res.status != 0:  # cannot happen for a feasible LP with a bounded objective; say it plainly
        return BalanceError(
            f"no tensions within their bounds balance the load ({res.message.strip()})", field=field
        )
    short = G * (res.x[q : q + n] - res.x[q + n :])
    order = [j for j in np.argsort(-np.abs(short)) if abs(short[j]) > _SHORT_TOL * G]
    if not order:
        return BalanceError("no tensions within their bounds balance the load (by rounding)", field=field)
    parts = [f"{joints[j]} ({abs(short[j]):.3g} of its {g[j]:.3g} N m)" for j in order[:6]]
    more = f" and {len(order) - 6} more" if len(order) > 6 else ""
    return BalanceError(
        "no tensions within their bounds balance the load: out of reach at " + ", ".join(parts) + more,
        field=field, joints=[joints[j] for j in order], shortfall=short,
    )


def balance(W, g, lo, hi, *, joint_names=None, muscle_names=None) -> np.ndarray:
    """Tensions within their bounds that balance the load, W u = g, with the most margin to the bounds.

    A linear programme (scipy's HiGHS): among the balanced tensions, those
    that maximise the smallest margin to a bound, each margin divided by its
    tension's range hi - lo (where hi is inf, by a typical tension: the
    largest finite range, else the largest least-norm tension), up to half the
    range. Tensions with lo = hi are held there.

    Parameters
    ----------
    W : (n, m) array_like
        Moment arms at the target posture, m.
    g : (n,) array_like
        The load the muscles must supply there, N m.
    lo, hi : (m,) array_like
        The least and most tension of each muscle, N; hi may be inf.
    joint_names : sequence of str, optional
        The joints' names, for the messages; default ``z[0]``, ``z[1]``, ...
    muscle_names : sequence of str, optional
        The muscles' names, for the messages; default ``u[0]``, ``u[1]``, ...

    Returns
    -------
    (m,) ndarray
        The tensions, N: W u = g to rounding, lo <= u <= hi.

    Raises
    ------
    ParameterError
        (field ``W``, ``g``, ``lo``, ``hi``, ``joint_names`` or ``muscle_names``)
        for an input of the wrong shape, not finite, or hi below lo.
    BalanceError
        (field ``g``) when no tensions within the bounds balance the load; it
        names the joints whose torque is out of reach and by how much.
    """
    W = _moment_arms(W)
    n, m = W.shape
    g = _vector(g, "g", n, "joint")
    joints = _names(joint_names, n, "joint_names", "z")
    muscles = _names(muscle_names, m, "muscle_names", "u")
    lo, hi = _bounds(lo, hi, m, muscles)
    return _balance(W, g, lo, hi, joints, "g").u


# -- the stiffest internal force ----------------------------------------------------------------------------


@dataclass(frozen=True)
class StiffnessOptimum:
    """The balanced tensions within their bounds whose feed-forward is stiffest at the target.

    Attributes
    ----------
    tensions : (m,) ndarray
        u*, N: W u* = g_hat to rounding, lo <= u* <= hi.
    internal_force : (m,) ndarray
        k_e = u* - W+ g_hat, N, so that ``feedforward_tensions(W, g_hat, k_e)``
        gives u* back.
    lam_min : float
        The smallest eigenvalue of S(u*) = (K(u*) + K(u*)^T) / 2, N m/rad: the
        largest over the feasible tensions (to the solver's tolerance); negative
        when no internal force makes the stiffness positive definite.
    weak_direction : (n,) ndarray
        Its unit eigenvector, 1 (signed so that its largest component is
        positive); one of several when ``multiplicity`` > 1.
    weak_joints : tuple of str
        The joints whose component in the weak directions (the norm of their
        row in the ``multiplicity`` eigenvectors of the smallest eigenvalues)
        is at least :data:`WEAK_COMPONENT`, the largest first.
    eigenvalues : (n,) ndarray
        All eigenvalues of S(u*), ascending, N m/rad.
    multiplicity : int
        How many eigenvalues are tied with the smallest (within :data:`TIED`
        of the largest magnitude): the optimum of the semi-definite programme
        often raises several together, and then no single direction is the
        weakest.
    solver : str
        The cvxpy solver that found it (``"CLARABEL"``, ``"SCS"``), or ``"none"``
        when the balance leaves no freedom (W has full column rank) or the
        stiffness does not depend on the tensions.
    status : str
        The solver's status (``"optimal"``, ``"optimal_inaccurate"``), with
        ``", pulled inside the bounds"`` when its answer was moved back along the
        segment to the balance of most margin.
    """

    tensions: np.ndarray
    internal_force: np.ndarray
    lam_min: float
    weak_direction: np.ndarray
    weak_joints: tuple[str, ...]
    eigenvalues: np.ndarray
    multiplicity: int
    solver: str
    status: str

    @property
    def positive(self) -> bool:
        """Whether the stiffness's symmetric part is positive definite at u* (lam_min > 0)."""
        return self.lam_min > 0.0

    def _weakest(self) -> str:
        return ", ".join(self.weak_joints) if self.weak_joints else "no single joint"

    def summary(self) -> str:
        """One line: the smallest eigenvalue (how many tie), where it is weakest, the tensions, the solver.

        Returns
        -------
        str
        """
        u = self.tensions
        return (
            f"stiffest balanced feed-forward: smallest eigenvalue {self.lam_min:.4g} N m/rad"
            + (f" ({self.multiplicity} tied)" if self.multiplicity > 1 else "")
            + ", weakest along "
            f"{self._weakest()}; tensions {u.min():.4g} to {u.max():.4g} N ({self.solver}, {self.status})"
        )

    def refusal(self) -> str:
        """Why a caller that needs a positive definite stiffness refuses, in one line; empty when positive.

        Returns
        -------
        str
        """
        if self.positive:
            return ""
        return (
            "no internal force within the tensions' bounds makes the stiffness positive definite: best "
            f"smallest eigenvalue {self.lam_min:.3g} N m/rad, weakest along {self._weakest()}"
        )


def _cvxpy():
    try:
        import cvxpy
    except ImportError:
        raise PlantError(
            'the stiffest internal force needs cvxpy: pip install "musculo[convex]"', field="solver"
        ) from None
    return cvxpy


def _solvers(cp, solver) -> list[str]:
    installed = cp.installed_solvers()
    if solver is not None:
        name = str(solver).upper()
        if name not in installed:
            raise ParameterError(
                f"{solver!r} is not an installed cvxpy solver (installed: {', '.join(installed)})",
                field="solver",
            )
        return [name]
    chosen = [s for s in ("CLARABEL", "SCS") if s in installed]
    if not chosen:
        raise PlantError('cvxpy has neither CLARABEL nor SCS: pip install "musculo[convex]"', field="solver")
    return chosen


def _sdp(cp, names, S_p, M, N_s, x_p, capped):
    """max t s.t. S_p + sum_k y_k M_k - t I >= 0, 0 <= x_p + N_s y (<= 1 if ``capped``): (y, status, solver).

    Everything is already scaled: S_p and M by the stiffness's scale, x the
    tensions over their scales.
    """
    n = S_p.shape[0]
    r = M.shape[0]
    y = cp.Variable(r)
    t = cp.Variable()
    X = S_p + cp.reshape(M.reshape(r, n * n).T @ y, (n, n), order="C")
    x = x_p + N_s @ y
    constraints = [X - t * np.eye(n) >> 0, x >= 0]
    if capped.size:
        constraints.append(x[capped] <= 1)
    problem = cp.Problem(cp.Maximize(t), constraints)
    failures = []
    for name in names:
        options = _OPTIONS.get(name, {})
        try:
            with warnings.catch_warnings():  # "may be inaccurate": the status says so
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=name, **options)
        except cp.error.SolverError as exc:
            failures.append(f"{name}: {str(exc).splitlines()[0]}")
            continue
        if problem.status in ("unbounded", "unbounded_inaccurate"):
            raise ParameterError(
                "the smallest stiffness eigenvalue grows without bound with the internal force: "
                "give finite upper bounds on the tensions",
                field="hi",
            )
        if problem.status in ("optimal", "optimal_inaccurate") and y.value is not None:
            return np.asarray(y.value, dtype=float), problem.status, name
        failures.append(f"{name}: {problem.status}")
    raise PlantError(f"the stiffness optimisation failed ({'; '.join(failures)})", field="solver")


def _inside(u, u_p, lo, hi, s) -> tuple[np.ndarray, bool]:
    """u with rounding-level excursions out of the bounds clipped, or pulled back towards u_p if larger."""
    tol = _ROUNDING * np.where(s > 0, s, 1.0)
    over = np.maximum(lo - u, u - hi)
    if np.all(over <= tol):
        return np.clip(u, lo, hi), False
    d = u - u_p
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(d > 0, (hi - u_p) / d, np.where(d < 0, (lo - u_p) / d, np.inf))
    theta = float(np.clip(np.min(room), 0.0, 1.0))
    return np.clip(u_p + theta * d, lo, hi), True


def best_internal_force(
    W, g_hat, lo, hi, K0, Ku, *, joint_names=None, muscle_names=None, solver=None, headroom=1.0
) -> StiffnessOptimum:
    """The balanced tensions within their bounds that make the feed-forward stiffest at the target.

    Maximises the smallest eigenvalue of S(u) = (K(u) + K(u)^T) / 2, K(u) =
    K0 + sum_i u_i Ku[i], over W u = g_hat and lo <= u <= hi: the semi-definite
    programme max s subject to S(u) - s I positive semi-definite, solved with
    cvxpy (CLARABEL, else SCS). It is posed in the null space of W, u = u_p +
    D N y, with u_p the balance of most margin (:func:`balance`), D the
    tensions' scales (their ranges) and N an orthonormal basis of the null
    space of W D, and with S divided by its scale, so that tensions of
    thousands of N and stiffnesses of a few N m/rad are equally well posed.
    The optimum is reported even when negative: :attr:`StiffnessOptimum.positive`
    and :meth:`StiffnessOptimum.refusal` are for the caller that needs a
    positive definite stiffness. Its ``lam_min`` is the eigenvalue of the
    returned tensions, computed afresh.

    Parameters
    ----------
    W : (n, m) array_like
        Moment arms at the target posture, m.
    g_hat : (n,) array_like
        The (estimated) load the muscles must supply there, N m.
    lo, hi : (m,) array_like
        The least and most tension of each muscle there, N; hi may be inf
        (then the optimum must be bounded by the other muscles).
    K0 : (n, n) array_like
        The stiffness at zero tension, N m/rad.
    Ku : (m, n, n) array_like
        Its change per newton of each tension, N m/rad/N = m/rad.
    joint_names : sequence of str, optional
        The joints' names, for ``weak_joints`` and the messages; default ``z[0]``, ...
    muscle_names : sequence of str, optional
        The muscles' names, for the messages; default ``u[0]``, ...
    solver : str, optional
        A cvxpy solver's name; default CLARABEL, falling back to SCS.
    headroom : float, optional
        The share of each range hi - lo the tensions may use, in (0, 1]: the
        upper bounds become lo + headroom (hi - lo) (infinite ones stay
        infinite), 1. Default 1, the bounds as given.

    Returns
    -------
    StiffnessOptimum
        The tensions u*, the internal force k_e = u* - W+ g_hat, the smallest
        eigenvalue of S(u*) and its direction.

    Raises
    ------
    ParameterError
        (field ``W``, ``g_hat``, ``lo``, ``hi``, ``K0``, ``Ku``, ``headroom``,
        ``solver``, ``joint_names`` or ``muscle_names``) for an input of the wrong
        shape or not finite, hi below lo, a solver not installed, or (``hi``)
        a smallest eigenvalue that grows without bound.
    BalanceError
        (field ``g_hat``) when no tensions within the bounds balance the load.
    PlantError
        (field ``solver``) when cvxpy is not installed
        (``pip install "musculo[convex]"``) or no solver finds the optimum.
    """
    from scipy.linalg import null_space

    W = _moment_arms(W)
    n, m = W.shape
    g = _vector(g_hat, "g_hat", n, "joint")
    joints = _names(joint_names, n, "joint_names", "z")
    muscles = _names(muscle_names, m, "muscle_names", "u")
    lo, hi = _bounds(lo, hi, m, muscles)
    K0 = _array(K0, "K0", 2, f"an ({n}, {n}) stiffness matrix")
    if K0.shape != (n, n):
        raise ParameterError(f"shape {K0.shape}, expected ({n}, {n}) for the {n} joints of W", field="K0")
    Ku = _array(Ku, "Ku", 3, f"an ({m}, {n}, {n}) array, one stiffness matrix per muscle")
    if Ku.shape != (m, n, n):
        raise ParameterError(f"shape {Ku.shape}, expected ({m}, {n}, {n}) for the W given", field="Ku")
    try:
        headroom = float(headroom)
    except (TypeError, ValueError):
        raise ParameterError(f"expected a number in (0, 1], got {headroom!r}", field="headroom") from None
    if not 0.0 < headroom <= 1.0:
        raise ParameterError(f"{headroom:g} is not in (0, 1]", field="headroom")
    if headroom < 1.0:
        hi = np.where(np.isfinite(hi), lo + headroom * (hi - lo), hi)
    cp = _cvxpy()
    names = _solvers(cp, solver)

    start = _balance(W, g, lo, hi, joints, "g_hat")
    u_p, s, free = start.u, start.scale, start.free
    S0 = 0.5 * (K0 + K0.T)
    Su = 0.5 * (Ku + Ku.transpose(0, 2, 1))
    S_p = S0 + np.tensordot(u_p, Su, axes=1)
    N_s = null_space(W[:, free] * s[free]) if free.size else np.zeros((0, 0))
    D = np.zeros((m, N_s.shape[1]))
    D[free] = s[free, None] * N_s
    M = np.einsum("ir,ijk->rjk", D, Su)
    scale = max(float(np.linalg.norm(S_p, 2)), max((float(np.linalg.norm(Mk, 2)) for Mk in M), default=0.0))
    used, status, u = "none", "optimal", u_p
    if D.shape[1] and np.max(np.abs(M), initial=0.0) > 1e-14 * scale:
        x_p = (u_p[free] - lo[free]) / s[free]
        capped = np.flatnonzero(np.isfinite(hi[free]))
        y, status, used = _sdp(cp, names, S_p / scale, M / scale, N_s, x_p, capped)
        u, pulled = _inside(u_p + D @ y, u_p, lo, hi, s)
        if pulled:
            status += ", pulled inside the bounds"
    lam, vec = np.linalg.eigh(S0 + np.tensordot(u, Su, axes=1))
    v = vec[:, 0]
    v = v if v[np.argmax(np.abs(v))] >= 0 else -v
    tied = int(np.sum(lam - lam[0] <= TIED * np.max(np.abs(lam))))
    weight = np.linalg.norm(vec[:, :tied], axis=1)
    weak = tuple(joints[j] for j in np.argsort(-weight, kind="stable") if weight[j] >= WEAK_COMPONENT)
    return StiffnessOptimum(
        tensions=u, internal_force=u - _pinv(W) @ g, lam_min=float(lam[0]), weak_direction=v,
        weak_joints=weak, eigenvalues=lam, multiplicity=tied, solver=used, status=status,
    )


# -- the stiffness terms ------------------------------------------------------------------------------------


def stiffness_terms_from_muscles(W, dW, dA_dl, A, P, dP_dl, Kg) -> tuple[np.ndarray, np.ndarray]:
    """K0 and Ku of K(u) = K0 + sum_i u_i Ku[i], the stiffness at the target with the activations held.

    Muscle i's tension is t_i(l) = a_i A_i(l) + P_i(l) (A_i its active force at
    full activation, P_i its passive force), its activation held at the
    a_i = (u_i - P_i) / A_i that gives t_i = u_i at the target; the torque is
    tau = W(z) t(l(z)) with dl/dz = -W^T, and tau_net = tau - g(z). Then
    K = -d tau_net/dz = -sum_i t_i dW_i + W diag(dt_i/dl_i) W^T + dg/dz with
    dt_i/dl_i = (u_i - P_i) A'_i / A_i + P'_i, affine in u:

        K0    = Kg + sum_i (P'_i - P_i A'_i / A_i) w_i w_i^T
        Ku[i] = -dW[i] + (A'_i / A_i) w_i w_i^T

    (w_i the column i of W). An ideal tension source has A' = P = P' = 0 (and
    any A > 0).

    Parameters
    ----------
    W : (n, m) array_like
        Moment arms at the target, m.
    dW : (m, n, n) array_like
        Their gradient: ``dW[i, :, k]`` = d W[:, i] / dz_k, m/rad.
    dA_dl : (m,) array_like
        A'_i, the slope of each muscle's full active force with its length, N/m.
    A : (m,) array_like
        A_i, each muscle's full active force at the target length, N (> 0).
    P : (m,) array_like
        P_i, its passive force there, N.
    dP_dl : (m,) array_like
        P'_i, the passive force's slope, N/m.
    Kg : (n, n) array_like
        dg/dz, the stiffness of the load itself (gravity and springs), N m/rad.

    Returns
    -------
    K0 : (n, n) ndarray
        N m/rad.
    Ku : (m, n, n) ndarray
        m/rad.

    Raises
    ------
    ParameterError
        (field ``W``, ``dW``, ``dA_dl``, ``A``, ``P``, ``dP_dl`` or ``Kg``) for an
        input of the wrong shape or not finite, or an A that is not positive.
    """
    W = _moment_arms(W)
    n, m = W.shape
    dW = _array(dW, "dW", 3, f"an ({m}, {n}, {n}) array, one gradient of a moment-arm column per muscle")
    if dW.shape != (m, n, n):
        raise ParameterError(f"shape {dW.shape}, expected ({m}, {n}, {n}) for the W given", field="dW")
    dA = _vector(dA_dl, "dA_dl", m, "muscle")
    A = _vector(A, "A", m, "muscle")
    if np.any(A <= 0):
        raise ParameterError(f"{int(np.sum(A <= 0))} muscle(s) with no active force (A <= 0)", field="A")
    P = _vector(P, "P", m, "muscle")
    dP = _vector(dP_dl, "dP_dl", m, "muscle")
    Kg = _array(Kg, "Kg", 2, f"an ({n}, {n}) matrix")
    if Kg.shape != (n, n):
        raise ParameterError(f"shape {Kg.shape}, expected ({n}, {n}) for the {n} joints of W", field="Kg")
    outer = np.einsum("ji,ki->ijk", W, W)
    K0 = Kg + np.tensordot(dP - P * dA / A, outer, axes=1)
    Ku = -dW + (dA / A)[:, None, None] * outer
    return K0, Ku
