"""Where the feed-forward alone holds the arm: the static equilibrium of its force field.

The feed-forward input u_f (eq. 13-15) is a constant vector of tensions. Held
alone, it makes the joint torque W(theta) alpha, alpha the tensions the
controller actually sends (u_f after the output limit and the pull-only rule,
:func:`musculo.sim._control_law.control_law`). With the *true* gravity torque
g(theta) the arm can rest where

    F(theta) = W(theta) alpha - g(theta) = 0,

and, since alpha is constant, F = -dV/dtheta for the potential
V(theta) = sum_j alpha_j q_j(theta) + (gravitational potential). The joint
stiffness

    K(theta) = -dF/dtheta = sum_j alpha_j d2q_j/dtheta2 + dg/dtheta   (N m/rad)

is the Hessian of V, symmetric, computed analytically from the second
derivatives of the muscle sites (:func:`musculo.physics._muscles.muscle_hessians_at`).
The equilibrium is stable (a strict minimum of V: the viscous arm comes to
rest there from nearby) when K is positive definite.

:func:`equilibrium` solves F = 0 by Newton's method from theta_d = IK(x_d),
the posture u_f was built for; the estimate's gravity error moves the arm to
theta_e != theta_d, an end-point offset |x(theta_e) - x_d|. The reachable
postures are the inverse-kinematics branch theta2 in (0, pi): a solution
beyond it, or none, is reported as "no equilibrium", never as a point.

For the proposed controller the field is that of its feed-forward part (its
gamma, its output limit) alone: where that part holds the arm, and how
stiffly, before the delayed PID adds anything. The PID's integral then has
to remove the offset |x_e - x_d|.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections import namedtuple
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._jit import jit
from ..config.controller import ControllerConfig
from ..config.params import LG1, LG2, M1, M2, ArmParameters
from ..config.scenario import Scenario
from ..control.feedforward import feedforward_input, feedforward_part
from ..errors import ParameterError
from ..files import write_text
from ..physics import _rest_solver as rest_solver
from ..physics._dynamics import gravity_at, gravity_potential_at, gravity_stiffness_at
from ..physics._muscles import muscle_hessians_at, muscles_at
from ..physics._rest_solver import (
    DESCENT,  # noqa: F401  (re-exported: analysis.field reads the method codes here)
    FOUND,
    HALVINGS,
    MAX_ITER,
    MAX_STEP,
    NEWTON,  # noqa: F401
    NO_CONVERGENCE,
    NON_FINITE,
    OUTSIDE,
    SINGULAR,
    WIDEN,
    FieldProblem,
    field_converged,
    field_direction,
    field_stalled,
    field_within,
    min_eig,
    solve,
)
from ..physics.dynamics import gravity_stiffness, gravity_torque
from ..physics.kinematics import end_point, inverse_kinematics, jacobian
from ..run.plant import Plant
from ..sim._control_law import feedforward_output as _feedforward_output
from ..sim._loop import implements
from ..sim.prepare import feedforward_tensions, posed, resolve, run_settings
from ..sim.record import RUN_DTYPE

__all__ = [
    "BUILTIN_BOUNDS",
    "FOUND",
    "HillField",
    "SOLVE_REASONS",
    "Equilibrium",
    "equilibrium",
    "equilibrium_from_terms",
    "feedforward_part",
    "feedforward_tensions",
    "solve_field",
]

#: Postures within this of a straight (theta2 = 0) or fully folded (pi) elbow are singular, rad.
THETA2_MARGIN = 1e-6
#: How the equilibrium was found: Newton's method from theta_d, or descending V from it.
METHODS = ("newton from theta_d", "descent of the potential from theta_d")

#: What each solver status means (empty: an equilibrium was found).
SOLVE_REASONS = {
    FOUND: "",
    NO_CONVERGENCE: "neither Newton's method nor a descent of the potential from theta_d "
    "reaches an equilibrium in the reachable postures",
    SINGULAR: "the stiffness is singular on the way: no equilibrium found",
    NON_FINITE: "the field is not finite on the way (a muscle of zero length)",
    OUTSIDE: "the equilibrium found lies outside the reachable postures (theta2 in (0, pi)): "
    "the arm folds past its straight or fully bent elbow",
}
#: Columns of the solver's output row.
TH1, TH2, F1, F2, K11, K12, K22, ITER, V, CLIPS, METHOD = range(11)
N_OUT = 11

#: Joint intervals (rad) outside which a posture is not reachable: ((lo1, hi1), (lo2, hi2)).
Bounds = tuple[tuple[float, float], tuple[float, float]]
#: The built-in arm's reachable postures, the inverse-kinematics branch theta2 in (0, pi).
BUILTIN_BOUNDS: Bounds = ((-math.inf, math.inf), (THETA2_MARGIN, math.pi - THETA2_MARGIN))
# the same as arrays for the compiled field, and where its descent may pass: theta2 within WIDEN of (0, pi)
_REACH = np.array(BUILTIN_BOUNDS)
_PASSABLE = np.array(((-math.inf, math.inf), (-WIDEN, math.pi + WIDEN)))

_min_eig = min_eig  # the name analysis.field imports


# --------------------------------------------------------------------------
# compiled core: the built-in arm's field as a problem of the shared solver
# --------------------------------------------------------------------------


@jit(inline="always")
def _trig(y):
    """(cos theta1, sin theta1, cos(theta1 + theta2), sin(theta1 + theta2)) of the posture ``y`` (rad)."""
    return math.cos(y[0]), math.sin(y[0]), math.cos(y[0] + y[1]), math.sin(y[0] + y[1])


class BuiltinField(namedtuple("BuiltinField", ["arm", "sites", "alpha", "q", "W", "hess", "k"])):
    """The field of the built-in arm holding constant tensions ``alpha`` (N): the true gravity, ideal muscles.

    A problem of :mod:`musculo.physics._rest_solver` (its steps are
    registered below for compiled code; as methods they serve uncompiled
    runs). ``q`` (m,), ``W`` (2, m) and ``hess`` (m, 2, 2) are scratch for
    the muscle geometry, ``k`` (3,) the kept stiffness (k11, k12, k22), N
    m/rad. Postures are (theta1, theta2) in rad.
    """

    __slots__ = ()

    def residual(self, y):
        """F = W alpha - g (N m) at ``y``."""
        arm = self.arm
        c1, s1, c12, s12 = _trig(y)
        muscles_at(arm, self.sites, c1, s1, c12, s12, self.q, self.W)
        g1, g2 = gravity_at(arm, arm[M1], arm[M2], arm[LG1], arm[LG2], c1, c12)
        r = np.empty(2)
        r[0] = -g1
        r[1] = -g2
        for j in range(self.alpha.shape[0]):
            r[0] += self.W[0, j] * self.alpha[j]
            r[1] += self.W[1, j] * self.alpha[j]
        return r

    def linearise(self, y):
        """K = -dF/dtheta (N m/rad) at ``y`` into ``k``: analytic, from the sites' second derivatives."""
        arm = self.arm
        c1, s1, c12, s12 = _trig(y)
        muscle_hessians_at(arm, self.sites, c1, s1, c12, s12, self.hess)
        k11, k12, k22 = gravity_stiffness_at(arm, arm[M1], arm[M2], arm[LG1], arm[LG2], s1, s12)
        for j in range(self.alpha.shape[0]):
            k11 += self.alpha[j] * self.hess[j, 0, 0]
            k12 += self.alpha[j] * self.hess[j, 0, 1]
            k22 += self.alpha[j] * self.hess[j, 1, 1]
        self.k[0] = k11
        self.k[1] = k12
        self.k[2] = k22

    def stiffness_terms(self):
        return self.k[0], self.k[1], self.k[2]

    def direction(self, r, d):
        return field_direction(self.k[0], self.k[1], self.k[2], r, d, True)

    def merit(self, r):
        return math.sqrt(r[0] * r[0] + r[1] * r[1])

    def step_size(self, d):
        return math.sqrt(d[0] * d[0] + d[1] * d[1])

    def converged(self, r, size):
        return field_converged(size)

    def stalled(self, r, size):
        return field_stalled(size)

    def within(self, y, wide):
        return field_within(_PASSABLE if wide else _REACH, y)

    def potential(self, y):
        """V(theta) = sum_j alpha_j q_j + gravitational potential (J): F = -dV/dtheta."""
        arm = self.arm
        c1, s1, c12, s12 = _trig(y)
        muscles_at(arm, self.sites, c1, s1, c12, s12, self.q, self.W)
        v = gravity_potential_at(arm, arm[M1], arm[M2], arm[LG1], arm[LG2], s1, s12)
        for j in range(self.alpha.shape[0]):
            v += self.alpha[j] * self.q[j]
        return v


# calls, not inlined: the solver calls each step from several places, and inlining them
# all tripled the time a cold cache takes to compile the field (24 s against 8 s)
for _step in rest_solver.STEPS:
    implements(getattr(rest_solver, _step), BuiltinField, inline="never")(getattr(BuiltinField, _step))


@jit
def _solve(arm, sites, alpha, th1, th2, q, W, hess, out):
    """The equilibrium near (th1, th2): :func:`musculo.physics._rest_solver.solve`; returns (status, method).

    Writes the last iterate, its net torque F, stiffness K and the number
    of iterations into ``out`` (columns TH1 ... ITER).
    """
    p = BuiltinField(arm, sites, alpha, q, W, hess, np.empty(3))
    y = np.empty(2)
    y[0] = th1
    y[1] = th2
    status, method, y, r, it = solve(p, y)
    out[TH1] = y[0]
    out[TH2] = y[1]
    out[F1] = r[0]
    out[F2] = r[1]
    out[K11] = p.k[0]
    out[K12] = p.k[1]
    out[K22] = p.k[2]
    out[ITER] = it
    return status, method


@jit
def _equilibria(arm, sites, settings, uf, theta0, out, status):
    """One equilibrium per row: tensions from ``uf[t]`` by the control law, Newton from ``theta0[t]``.

    Serial: a 50 x 50 map takes a fraction of a second, and a parallel loop
    would double the time to compile it, which ``musculo reproduce`` pays
    from a cold cache.

    ``settings`` is a one-record array of RUN_DTYPE (the limit and its rule).
    Writes ``out[t]`` (columns TH1 ... CLIPS) and ``status[t]``.
    """
    m = sites.shape[0]
    for t in range(uf.shape[0]):
        alpha = np.empty(m)
        v, clips = _feedforward_output(settings[0], uf[t], alpha)
        q, W, hess = np.empty(m), np.empty((2, m)), np.empty((m, 2, 2))
        st, method = _solve(arm, sites, alpha, theta0[t, 0], theta0[t, 1], q, W, hess, out[t])
        status[t] = st
        out[t, METHOD] = method
        out[t, V] = v
        out[t, CLIPS] = clips


# --------------------------------------------------------------------------
# public
# --------------------------------------------------------------------------


def _settings(scenario: Scenario, ff: ControllerConfig) -> np.ndarray:
    """The one-record settings array the compiled solvers read (limit, saturation rule)."""
    return np.array([run_settings(scenario, ff, (0.0, 0.0))], dtype=RUN_DTYPE)


@dataclass(frozen=True)
class Equilibrium:
    """The static equilibrium of a feed-forward field, or the reason there is none.

    Attributes
    ----------
    found : bool
        An equilibrium with theta2 in (0, pi) was found; if not, ``reason``
        says why and every posture-valued field is None.
    reason : str
        Empty when found.
    controller : str
        The controller kind whose feed-forward part this is.
    gamma : float
        Its internal-force magnitude, N.
    x_d, theta_d : (2,) arrays
        Target end point (m) and its posture (rad).
    tensions : (n,) array
        The constant tensions held, N (u_f after the limit and pull-only rule).
    uf : (n,) array
        u_f as computed (eq. 13-15), N.
    theta_e, x_e : (2,) arrays or None
        Equilibrium posture (rad) and its end point (m).
    error_m : float or None
        End-point offset |x_e - x_d| in m.
    stiffness : (2, 2) array or None
        Joint stiffness K = -d(W alpha - g)/dtheta at theta_e, N m/rad.
    stiffness_eigs : (2,) array or None
        Eigenvalues of K, ascending, N m/rad.
    endpoint_stiffness : (2, 2) array or None
        K_x = J^-T K J^-1, N/m: the end point's stiffness (no external force
        acts at the equilibrium, so K = J^T K_x J).
    ellipse_axes : (2,) array or None
        Eigenvalues of K_x (N/m), ascending; with ``ellipse_angle`` (rad,
        from +x, of the stiffer axis) the stiffness ellipse.
    stable : bool
        K positive definite: a strict minimum of the potential.
    residual_Nm : float or None
        |W alpha - g| at theta_e, N m.
    pull_only : tuple of str
        Muscles whose u_f is negative and which the pull-only rule holds at
        0 N: the field is then not the one eq. 13 designed.
    limited : str
        How the output limit changed u_f (empty: it did not).
    iterations : int
        Solver iterations.
    method : str
        How it was found: Newton's method from theta_d (the equilibrium
        nearest the target, stable or not) or, where that fails, a descent
        of the potential from theta_d (a minimum the arm can settle in, which
        may lie far from the target).
    internal_force : (n,) array or None
        The k_e of u_f (eq. 14), N; ``internal_force_how`` says how it was
        chosen (``"gamma"``: gamma [1, ..., 1]; ``"given"``; ``"auto"``, with
        ``note`` saying what was chosen).
    model : str
        The user's MuJoCo model whose field this is; empty for the scenario's arm.
    produced : (n,) array or None
        With Hill-type muscles: the tensions the muscles produce at theta_e
        (N), which differ from ``tensions`` where the mapping cannot
        produce them (proportional mapping, or a command at its bound).
    muscle_names : tuple of str
    believed : str
        On a model: what the controller believes of its inertials (g_hat).
    contacts : str
        On a model: the contacts that act at theta_d and their torque, which
        the field includes (:meth:`musculo.mujoco.model_forces.ModelField.contact_text`);
        empty where none act (and then left out of :meth:`to_dict`).
    """

    found: bool
    reason: str
    controller: str
    gamma: float
    x_d: np.ndarray
    theta_d: np.ndarray
    tensions: np.ndarray
    uf: np.ndarray
    theta_e: np.ndarray | None = None
    x_e: np.ndarray | None = None
    error_m: float | None = None
    stiffness: np.ndarray | None = None
    stiffness_eigs: np.ndarray | None = None
    endpoint_stiffness: np.ndarray | None = None
    ellipse_axes: np.ndarray | None = None
    ellipse_angle: float | None = None
    stable: bool = False
    residual_Nm: float | None = None
    pull_only: tuple[str, ...] = ()
    limited: str = ""
    iterations: int = 0
    method: str = ""
    internal_force: np.ndarray | None = None
    internal_force_how: str = "gamma"
    note: str = ""
    model: str = ""
    produced: np.ndarray | None = None
    muscle_names: tuple[str, ...] = ()
    believed: str = ""
    contacts: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON: arrays as lists, SI units."""

        def plain(v):
            if isinstance(v, np.ndarray):
                return v.tolist()
            if isinstance(v, (np.floating, np.integer)):
                return v.item()
            if isinstance(v, tuple):
                return list(v)
            return v

        return {
            f.name: plain(getattr(self, f.name))
            for f in dataclasses.fields(self)
            if f.name != "contacts" or self.contacts
        }

    def save(self, folder: str | Path) -> Path:
        """Write ``equilibrium.json`` (:meth:`to_dict`, indented by two) into ``folder``, atomically.

        Parameters
        ----------
        folder : str or Path
            Created if it does not exist.

        Returns
        -------
        Path
            ``folder``.
        """
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        write_text(folder / "equilibrium.json", json.dumps(self.to_dict(), indent=2) + "\n")
        return folder

    def plot(self, path: str | Path | None = None):
        """The arm at theta_d and at theta_e, and the stiffness ellipse at x_e.

        Drawn by :func:`musculo.figures.equilibrium.plot_equilibrium`.

        Parameters
        ----------
        path : str or Path, optional
            Where to save the figure (its suffix names the format).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..figures.equilibrium import plot_equilibrium

        return plot_equilibrium(self, path=path)

    def summary(self) -> str:
        """A few lines for the terminal."""
        whose = (
            "feed-forward" if self.controller == "feedforward" else f"feed-forward part of {self.controller}"
        )
        force = {"given": "internal force given", "auto": "internal force 'auto'"}.get(
            self.internal_force_how, f"gamma {self.gamma:g} N"
        )
        where = f" on {self.model}" if self.model else ""
        head = f"{whose} ({force}){where}, x_d = {self.x_d.round(4).tolist()} m"
        first = [head] + [line for line in (self.believed, self.contacts, self.note) if line]
        if not self.found:
            return "\n".join([*first, f"no equilibrium: {self.reason}"])
        lines = [
            *first,
            f"theta_e = {np.degrees(self.theta_e).round(3).tolist()} deg "
            f"(theta_d = {np.degrees(self.theta_d).round(3).tolist()} deg)",
            f"x_e = {self.x_e.round(5).tolist()} m, offset {self.error_m * 1e3:.2f} mm ({self.method})",
            f"joint stiffness eigenvalues {self.stiffness_eigs.round(3).tolist()} N m/rad: "
            + ("stable" if self.stable else "UNSTABLE"),
        ]
        if self.stable:
            lines.append(f"end-point stiffness axes {self.ellipse_axes.round(1).tolist()} N/m")
        if self.pull_only:
            lines.append(f"pull-only clip active: {', '.join(self.pull_only)} held at 0 N")
        if self.limited:
            lines.append(self.limited)
        if self.produced is not None:
            lines.append(f"Hill-type muscles produce {np.round(self.produced, 2).tolist()} N there")
        return "\n".join(lines)


def _resolve(scenario, controller):
    sc, ctrl = resolve(scenario, controller)
    feedforward_part(ctrl)
    return sc, ctrl


def _limit_note(ctrl: ControllerConfig, uf: np.ndarray, v: float) -> str:
    if ctrl.alpha_max is None:
        return ""
    if ctrl.saturation == "scale" and v < 1.0:
        return f"output limit: u_f peaks at {uf.max():.1f} N >= {ctrl.alpha_max:g} N, scaled by v = {v:.4f}"
    if ctrl.saturation == "clip" and np.any(uf > ctrl.alpha_max):
        n = int(np.sum(uf > ctrl.alpha_max))
        return f"output limit: {n} tension(s) of u_f clipped at {ctrl.alpha_max:g} N"
    return ""


def _stiffness_from(J: np.ndarray, K: np.ndarray) -> dict[str, Any]:
    eigs = np.linalg.eigvalsh(K)
    Jinv = np.linalg.inv(J)
    Kx = Jinv.T @ K @ Jinv
    Kx = 0.5 * (Kx + Kx.T)
    axes, vecs = np.linalg.eigh(Kx)
    return dict(
        stiffness=K,
        stiffness_eigs=eigs,
        endpoint_stiffness=Kx,
        ellipse_axes=axes,
        ellipse_angle=float(math.atan2(vecs[1, 1], vecs[0, 1])),
        stable=bool(eigs[0] > 0.0),
    )


def equilibrium(
    scenario: Scenario | str,
    controller: str | ControllerConfig = "feedforward",
    *,
    xd=None,
    plant: Plant | str = "builtin",
) -> Equilibrium:
    """The static equilibrium the feed-forward of ``controller`` holds the arm at.

    Parameters
    ----------
    scenario : Scenario or str
        A scenario, a registered name or a TOML path: its true arm and
        muscles, its estimate (for u_f) and its target.
    controller : str or ControllerConfig
        ``"feedforward"`` or ``"proposed"`` (its feed-forward part).
    xd : (2,) array, optional
        Another target end point in m (default the scenario's ``task.xd``).
    plant : Plant or {"builtin", "mujoco"}
        On a user's MuJoCo model (``Plant.mujoco("arm.xml")``): the field on
        that model, from MuJoCo's own forces (:mod:`musculo.mujoco.model_forces`),
        solved by the same steps as for the built-in arm (:func:`solve_field`).
        The built-in arm and the scenario's arm exported to MuJoCo share one
        field: the scenario's.

    With Hill-type muscles (``[muscles.hill]``, or a model's muscle
    actuators) the tensions are those the muscles produce, at each posture,
    for the commands the controller's mapping sends for u_f, and K holds the
    muscles' own force-length stiffness (:class:`HillField`).

    Returns
    -------
    Equilibrium
        With ``found=False`` and a ``reason`` when Newton's method from
        theta_d finds no equilibrium in the reachable postures.

    Raises
    ------
    ParameterError
        For a controller without feed-forward.
    GeometryError
        For a target outside the reachable annulus (field ``xd``).

    Examples
    --------
    >>> import musculo
    >>> eq = musculo.equilibrium("swing-up", "feedforward")
    >>> eq.stable, round(eq.error_m * 1e3, 1)  # mm off x_d, where the 10 s run ends too
    (True, 18.6)
    """
    sc, ctrl = _resolve(scenario, controller)
    plant = Plant.planar_of(plant)
    if plant.own_geometry:
        return _model_equilibrium(sc, ctrl, plant.source, xd)
    if sc.hill is not None:
        return _hill_equilibrium(sc, ctrl, xd)
    sc, target, given, theta_d = _target(sc, xd)
    ff = feedforward_part(ctrl)
    # the field is mapped where a run would be refused too (a pull-only clip, a low limit)
    uf, chosen = feedforward_input(
        sc.arm, sc.muscles, sc.estimate, ff, target, check=False, theta_d=given, details=True
    )
    out = np.empty((1, N_OUT))
    status = np.empty(1, dtype=np.int64)
    _equilibria(
        sc.arm.packed(), sc.muscles.packed(), _settings(sc, ff), uf[None, :], theta_d[None, :], out, status
    )
    alpha, v, _ = feedforward_tensions(sc, ctrl, uf)
    row = out[0]
    K = np.array([[row[K11], row[K12]], [row[K12], row[K22]]])
    return _assemble(
        sc.muscles.names, ctrl, ff, target, theta_d, alpha, uf, v, chosen, int(status[0]), row[METHOD],
        row[[TH1, TH2]], row[[F1, F2]], K, row[ITER],
        end=lambda q: end_point(sc.arm, q), jac=lambda q: jacobian(sc.arm, q),
    )  # fmt: skip


def _target(sc: Scenario, xd):
    """(scenario, x_d (m), the posture given for it or None, theta_d (rad)): the task's target, or ``xd``."""
    if xd is None:
        sc.check_reach()
        sc = posed(sc)
        target, given = sc.task.xd, sc.task.theta_d
    else:
        target, given = sc.arm.check_reach(xd, name="xd"), None
    theta_d = inverse_kinematics(sc.arm, target, name="xd") if given is None else np.array(given)
    return sc, target, given, theta_d


# --------------------------------------------------------------------------
# the same solver for fields given as functions: a MuJoCo model, Hill-type muscles
# --------------------------------------------------------------------------


def solve_field(field, theta_d, bounds: Bounds = BUILTIN_BOUNDS):
    """The equilibrium near ``theta_d`` of a field given as functions: the compiled solver's steps, in Python.

    :func:`musculo.physics._rest_solver.solve` on a
    :class:`~musculo.physics._rest_solver.FieldProblem`: Newton's method on
    F = 0 from theta_d, else a descent of the potential from there,
    polished by Newton's method where the descent ends on a plateau. On the
    built-in arm with ideal muscles it gives what the compiled solver gives
    (a test holds the two together).

    Parameters
    ----------
    field : object
        With ``torque(theta)`` (F, N m), ``stiffness(theta)`` (K =
        -dF/dtheta, symmetric, N m/rad) and ``potential(theta)`` (V with F =
        -dV/dtheta, J); ``theta`` a (2,) array in rad.
    theta_d : (2,) array
        The start, rad.
    bounds : ((lo1, hi1), (lo2, hi2))
        The reachable postures, rad.

    Returns
    -------
    (status, method, theta, F, K, iterations): a solver status (FOUND, ...),
    NEWTON or DESCENT, the last iterate (rad), its net torque and stiffness.
    """
    problem = FieldProblem(field, bounds)
    status, method, th, F, it = solve(problem, np.array(theta_d, dtype=float))
    return status, method, th, F, problem.K, it


_GAUSS = np.polynomial.legendre.leggauss(16)


class HillField:
    """The static field of Hill-type muscles on the built-in arm, for constant desired tensions.

    Each muscle j produces t_j(q) = F0 FL(L) a_j(q) + F0 FP(L) at rest (FV(0)
    = 1), a_j the activation the mapping holds it at: ``"proportional"``
    alpha_j / F0, ``"inverse"`` (alpha_j - F0 FP) / (F0 FL), both clipped to
    [0, 1] (SPEC sec. 4b). So F = W t - g and

        K = sum_j t_j d2q_j/dtheta2 + sum_j (dt_j/dq_j) w_j w_j^T + dg/dtheta,

    the middle term the muscles' own force-length stiffness (analytic,
    :func:`musculo.physics.hill.muscle_slopes`); under the inverse mapping
    it vanishes where the command is not at a bound (the mapping holds the
    tension whatever the length).
    """

    def __init__(self, arm: ArmParameters, muscles, params, desired, mapping: str | None):
        self.arm = arm
        self.muscles = muscles
        self.params = params
        self.desired = np.asarray(desired, dtype=float)
        self.mapping = mapping or "inverse"
        self._reference = None

    def tensions(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Produced tensions (N) and their slopes dt/dq (N/m) at the muscle lengths ``q`` (m)."""
        from ..physics._hill import F0
        from ..physics.hill import muscle_curves, muscle_slopes

        active, passive = muscle_curves(self.params, q, np.zeros(len(q)))
        da, dp = muscle_slopes(self.params, q)
        if self.mapping == "proportional":
            u = self.desired / self.params[:, F0]
        else:
            u = (self.desired - passive) / np.maximum(active, 1e-9)
        a = np.clip(u, 0.0, 1.0)
        slope = da * a + dp
        if self.mapping != "proportional":
            free = (u > 0.0) & (u < 1.0)
            slope = np.where(free, 0.0, slope)
        return active * a + passive, slope

    def torque(self, th) -> np.ndarray:
        from ..physics.muscles import moment_arms, muscle_lengths

        t, _ = self.tensions(muscle_lengths(self.arm, self.muscles, th))
        return moment_arms(self.arm, self.muscles, th) @ t - gravity_torque(self.arm, th)

    def stiffness(self, th) -> np.ndarray:
        from ..physics.muscles import moment_arms, muscle_length_hessians, muscle_lengths

        t, slope = self.tensions(muscle_lengths(self.arm, self.muscles, th))
        W = moment_arms(self.arm, self.muscles, th)
        hess = muscle_length_hessians(self.arm, self.muscles, th)
        K = np.einsum("j,jkl->kl", t, hess) + (W * slope) @ W.T + gravity_stiffness(self.arm, th)
        return 0.5 * (K + K.T)

    def potential(self, th) -> float:
        from ..physics.dynamics import energy
        from ..physics.muscles import muscle_lengths

        q = muscle_lengths(self.arm, self.muscles, th)
        if self._reference is None:
            self._reference = q
        nodes, weights = _GAUSS
        half, mid = 0.5 * (q - self._reference), 0.5 * (q + self._reference)
        v = energy(self.arm, th, (0.0, 0.0))
        for x, w in zip(nodes, weights, strict=True):
            v += float(w * (half * self.tensions(mid + half * x)[0]).sum())
        return v


def _hill_equilibrium(sc: Scenario, ctrl: ControllerConfig, xd) -> Equilibrium:
    """:func:`equilibrium` with the scenario's Hill-type muscles on the built-in arm (:class:`HillField`)."""
    from ..physics.hill import hill_parameters

    sc, target, given, theta_d = _target(sc, xd)
    ff = feedforward_part(ctrl)
    params = hill_parameters(sc.hill, sc.arm, sc.muscles)
    uf, chosen = feedforward_input(
        sc.arm, sc.muscles, sc.estimate, ff, target, check=False, theta_d=given, details=True, hill=params
    )
    alpha, v, _ = feedforward_tensions(sc, ctrl, uf)
    field = HillField(sc.arm, sc.muscles, params, alpha, ctrl.activation)
    status, method, th, F, K, it = solve_field(field, theta_d, BUILTIN_BOUNDS)
    from ..physics.muscles import muscle_lengths

    return _assemble(
        sc.muscles.names, ctrl, ff, target, theta_d, alpha, uf, v, chosen, status, method, th, F, K, it,
        end=lambda q: end_point(sc.arm, q), jac=lambda q: jacobian(sc.arm, q),
        produced=lambda q: field.tensions(muscle_lengths(sc.arm, sc.muscles, q))[0],
    )  # fmt: skip


#: Why a user's model refuses a believed kinematics.
_OWN_GEOMETRY = (
    "a user's model is its own geometry: believed link lengths or muscle sites describe the built-in arm"
)


def _model_equilibrium(sc: Scenario, ctrl: ControllerConfig, source, xd) -> Equilibrium:
    """:func:`equilibrium` on a user's MuJoCo model (:class:`musculo.mujoco.model_forces.ModelField`)."""
    from ..mujoco.model_forces import ModelField
    from ..mujoco.plant import written_arm

    written_arm(sc, source.path)  # the model is the plant: a scenario's [arm] would change nothing
    if sc.estimate.kinematic:
        raise ParameterError(_OWN_GEOMETRY, field="estimate.length, estimate.muscles")
    user = source.user(None)
    if xd is None:
        theta_d, target = user.target(sc.task, "target")
    else:
        theta_d, target = user.inverse_kinematics(xd, name="xd"), np.array(xd, dtype=float)
    ff = feedforward_part(ctrl)
    uf, chosen = user.feedforward(sc.estimate, ff, theta_d, check=False)
    alpha, v, _ = feedforward_tensions(sc, ctrl, uf)
    field = ModelField(user, alpha, ctrl.activation)
    status, method, th, F, K, it = solve_field(field, theta_d, user.branch(theta_d))

    def jac(q):
        J = np.empty((2, 2))
        user.geometry(q, np.empty(2), J, np.empty((2, user.n_muscles)))
        return J

    return _assemble(
        user.muscle_names, ctrl, ff, target, theta_d, alpha, uf, v, chosen, status, method, th, F, K, it,
        end=user.end_point, jac=jac, produced=field.produced if user.is_hill else None, model=source.path,
        believed=user.believed_inertials(sc.estimate)[2], contacts=field.contact_text(theta_d),
    )  # fmt: skip


def _assemble(
    names, ctrl, ff, target, theta_d, alpha, uf, v, chosen, status, method, th, F, K, it, *,
    end, jac, produced=None, model="", believed="", contacts="",
) -> Equilibrium:  # fmt: skip
    """The :class:`Equilibrium` of a :func:`solve_field` result."""
    base = dict(
        controller=ctrl.kind,
        gamma=ctrl.gamma,
        x_d=np.array(target, dtype=float),
        theta_d=np.array(theta_d, dtype=float),
        tensions=alpha,
        uf=uf,
        pull_only=tuple(n for n, u in zip(names, uf, strict=True) if u < 0.0),
        limited=_limit_note(ff, uf, v),
        iterations=int(it),
        method=METHODS[int(method)],
        internal_force=chosen.k_e,
        internal_force_how=chosen.how,
        note=chosen.note,
        model=model or "",
        muscle_names=tuple(names),
        believed=believed,
        contacts=contacts,
    )
    if status != FOUND:
        return Equilibrium(found=False, reason=_reason(status, model), **base)
    theta_e = np.array(th, dtype=float)
    x_e = np.asarray(end(theta_e), dtype=float)
    return Equilibrium(
        found=True,
        reason="",
        theta_e=theta_e,
        x_e=x_e,
        error_m=float(np.hypot(*(x_e - np.asarray(target, dtype=float)))),
        residual_Nm=float(np.hypot(*F)),
        produced=None if produced is None else np.asarray(produced(theta_e)),
        **_stiffness_from(jac(theta_e), K),
        **base,
    )


def _reason(status: int, model: str) -> str:
    if status == OUTSIDE and model:
        return (
            "the equilibrium found lies outside the reachable postures (the joint ranges, or the "
            "branch of theta_d for an unlimited elbow)"
        )
    return SOLVE_REASONS[int(status)]


#: A muscle model as functions of the posture: ``terms(theta) -> (W, hess)``,
#: the moment arms (2, n) in m and d2q/dtheta2 (n, 2, 2) in m/rad^2.
MuscleTerms = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


class _TermsProblem(FieldProblem):
    """Muscles given as formulas (:data:`MuscleTerms`) holding ``alpha`` under the arm's true gravity.

    F and K come from one evaluation of ``terms``; the Newton direction is
    ``np.linalg.solve(K, F)``.
    """

    def __init__(self, arm: ArmParameters, terms: MuscleTerms, alpha):
        super().__init__(None, BUILTIN_BOUNDS)
        self.arm, self.terms, self.alpha = arm, terms, alpha
        self._at = self._K_at = None

    def residual(self, y):
        W, hess = self.terms(y)
        self._at = y
        self._K_at = np.einsum("j,jkl->kl", self.alpha, hess) + gravity_stiffness(self.arm, y)
        return W @ self.alpha - gravity_torque(self.arm, y)

    def linearise(self, y):
        if y is not self._at:
            self.residual(y)
        self.K = self._K_at

    def direction(self, r, d):
        d[:] = np.linalg.solve(self.K, r)
        return True


def equilibrium_from_terms(
    arm: ArmParameters, terms: MuscleTerms, alpha, theta0
) -> tuple[np.ndarray | None, np.ndarray | None, float]:
    """Newton's method as :func:`equilibrium`, for muscles given as formulas, not sites.

    Parameters
    ----------
    arm : ArmParameters
        Its true gravity acts.
    terms : MuscleTerms
        W and the length Hessians at a posture (see :data:`MuscleTerms`).
    alpha : (n,) array
        The constant tensions, N.
    theta0 : (2,) array
        The start, rad.

    Returns
    -------
    (theta_e, K, |F|)
        The posture (rad), its stiffness (N m/rad) and net torque (N m);
        theta_e and K None when no equilibrium with theta2 in (0, pi) is
        found (|F| above the stall tolerance where the steps end). Slower
        than the compiled solver: for single points.
    """
    problem = _TermsProblem(arm, terms, np.asarray(alpha, dtype=np.float64))
    _, th, F, _, _ = rest_solver.newton(
        problem, np.array(theta0, dtype=np.float64), MAX_ITER, HALVINGS, MAX_STEP
    )
    norm = float(np.hypot(*F))
    if not (field_stalled(norm) and problem.within(th, False)):
        return None, None, norm
    return th, problem.K, norm
