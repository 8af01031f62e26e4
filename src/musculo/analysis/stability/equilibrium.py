"""The closed loop's equilibrium: the arm at rest, the integral at its steady value (SPEC sec. 10).

With an integral term (Ki > 0) the end point sits at x_d exactly and z_e
makes the torques balance the true gravity; without one, the tensions of
the feed-forward (and of Kp at the offset) hold it where they balance (for
the feed-forward alone, the equilibrium of
:func:`musculo.analysis.equilibrium.equilibrium`, from which the search
starts). Solved by Newton's method on the period map itself
(:func:`loop_equilibrium`): unknowns theta (and z), equations "one period
from rest leaves the speeds at 0" (and "the integral stops": x = x_d), with
the activations of Hill-type muscles at their commands. Where no steady
integral exists (an output limit too low to hold x_d), the result says so.
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...config.controller import ControllerConfig
from ...config.scenario import Scenario
from ...control.feedforward import holding_tension
from ...physics import _rest_solver as rest_solver
from ...physics.dynamics import gravity_torque
from ...physics.muscles import moment_arms
from ...run.plant import Plant
from ...sim.loop_maps import C_EX, C_EY, C_V, LoopMaps
from ._surface import draw, plain, save_text

__all__ = ["EQ_MAX_ITER", "EQ_TOL_ERROR", "EQ_TOL_SPEED", "INTEGRAL_SCALE", "STEPS", "LoopEquilibrium",
           "loop_equilibrium"]  # fmt: skip

#: Central-difference steps, relative to each coordinate's scale (:class:`~musculo.sim.loop_maps.LoopMaps`):
#: theta (rad), dtheta (rad/s), activations, the output (N or command), the integral (m s).
STEPS = {"state": 1e-5, "input": 1e-5, "integral": 1e-5}
#: Smallest scale of the integral's step, m s.
INTEGRAL_SCALE = 1e-2
#: Newton's method on the equilibrium: iterations, and the residual accepted.
EQ_MAX_ITER = 60
EQ_TOL_SPEED = 1e-13  # rad/s gained over one period from rest
EQ_TOL_ERROR = 1e-12  # m, end point from x_d where the integral acts


@dataclass(frozen=True)
class LoopEquilibrium:
    """Where the closed loop rests: posture, integral, output.

    Attributes
    ----------
    found : bool
        An equilibrium with theta2 in (0, pi) was found; if not, ``reason``
        says why and the other fields describe the last iterate.
    reason : str
    theta : (2,) array, rad
    z : (2,) array, m s: the integral (0 for a component with Ki = 0).
    x : (2,) array, m: the end point; ``error_m`` = |x - x_d|.
    state : (n,) array: theta, dtheta = 0, and the activations (Hill).
    output : (m,) array: the tensions held (N), or the commands (Hill).
    tensions : (m,) array, N: the controller's tensions after the limit and pull-only.
    demand : (m,) array, N: alpha_bar = u_f + u_b before the limit and pull-only.
    v : float: the output-limit scale (1 without it).
    integral : (2,) bool: which components of the integral feed back.
    how : str: what was solved.
    iterations : int
    residual : (float, float): the speed gained over one period from rest (rad/s)
        and the end-point error where the integral acts (m).
    """

    found: bool
    reason: str
    theta: np.ndarray
    z: np.ndarray
    x: np.ndarray
    error_m: float
    state: np.ndarray
    output: np.ndarray
    tensions: np.ndarray
    demand: np.ndarray
    v: float
    integral: np.ndarray
    how: str
    iterations: int
    residual: tuple[float, float]

    def summary(self) -> str:
        """One line for the terminal: the posture (deg), the integral (m s), the offset from x_d (mm)."""
        if not self.found:
            return f"no equilibrium: {self.reason}"
        th = np.degrees(self.theta).round(3).tolist()
        return (
            f"equilibrium: theta = {th} deg, z = {self.z.round(6).tolist()} m s, "
            f"{1e3 * self.error_m:.3g} mm from x_d ({self.how})"
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON, SI units (rad, m s, m, N)."""
        return {f.name: plain(getattr(self, f.name)) for f in dataclasses.fields(self)}

    def save(self, folder: str | Path) -> Path:
        """Write ``equilibrium.json`` into ``folder`` (created), atomically; return the folder."""
        return save_text(folder, "equilibrium.json", json.dumps(self.to_dict(), indent=2) + "\n")

    def plot(self, path: str | Path | None = None):
        """The tension each muscle holds against its demand (N); a Figure, saved at ``path`` if given."""
        return draw("plot_equilibrium", self, path)


def _rest(loop: LoopMaps, theta, z) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(state, output, desired, info) at rest at ``theta`` with integral ``z``; activations = commands."""
    s = loop.rest_state(theta, np.zeros(loop.n_input))
    u, desired, info = loop.control(s, z, s)
    s = loop.rest_state(theta, u[0])
    return s, u[0], desired[0], info[0]


def _residuals(loop: LoopMaps, ys: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Rows of [speed gained over one period from rest (2), error where the integral acts]."""
    R = ys.shape[0]
    z = np.zeros((R, 2))
    z[:, mask] = ys[:, 2:]
    states = np.zeros((R, loop.n_state))
    states[:, :2] = ys[:, :2]
    u, _, info = loop.control(states, z, states)
    if loop.n_state > 4:
        states[:, 4:] = u  # at rest every activation equals its command
    nxt = loop.period_map(states, u)
    err = info[:, [C_EX, C_EY]][:, mask]
    return np.hstack([nxt[:, 2:4], err])


def start_posture(
    scenario: Scenario, controller: ControllerConfig, loop: LoopMaps, source=None
) -> np.ndarray:
    """The posture Newton's method starts from (rad): theta_d, or the feed-forward field's equilibrium.

    The field is that of the plant's arm: the built-in one (also the
    exported arm's), or a user's MuJoCo model (``source``). Its set-up says
    again what the run's own set-up said: those notes are not repeated.
    """
    if np.asarray(loop.integral).any() or not controller.uses_feedforward:
        return loop.start()
    from ..equilibrium import equilibrium

    own = source is not None and source.own_geometry
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the run's own set-up said it already
        eq = equilibrium(scenario, controller, plant=Plant.of(source) if own else "builtin")
    return eq.theta_e if eq.found else loop.start()


def holding_reason(run, loop: LoopMaps, v_last: float) -> str:
    """Why Newton's method found no steady integral, when the output limit explains it ("" otherwise).

    The least peak tension that holds x_d against the plant's own gravity
    (the built-in arm's, or a user model's), against ``controller.alpha_max``;
    ``v_last`` is the output-limit scale of the last iterate.
    """
    sc, ctrl = run.scenario, run.controller
    if ctrl.alpha_max is None:
        return ""
    theta_d = loop.start()
    user = getattr(loop, "user", None)
    if user is not None:
        W, g = user.moment_arms(theta_d), user.gravity(theta_d)
    else:
        W, g = moment_arms(sc.arm, sc.muscles, theta_d), gravity_torque(sc.arm, theta_d)
    need = holding_tension(W, g)
    if need > ctrl.alpha_max:
        return (
            f"no steady integral exists: holding x_d against gravity needs a peak tension of {need:.4g} N "
            f"with pull-only muscles, above alpha_max = {ctrl.alpha_max:g} N"
        )
    if v_last < 1.0:
        return (
            f"Newton's method on the period map finds no steady integral: the output limit scales every "
            f"tension there (v = {v_last:.4g}), and the tensions the controller can send within alpha_max = "
            f"{ctrl.alpha_max:g} N may not hold x_d (pull-only tensions of any balance need at least "
            f"{need:.4g} N)"
        )
    return ""


class _LoopProblem:
    """The loop's rest as a problem of :func:`musculo.physics._rest_solver.newton` (run as Python).

    The unknowns are the posture and the integral's steady components, y =
    (theta, z[mask]); the residual is the period map's drift there
    (:func:`_residuals`), its Jacobian a central difference (:data:`STEPS`)
    taken where the solver asks for a direction. The merit weighs speeds by
    the period and the integral by 1e3; a step is cut to 0.5 rad in theta.
    """

    def __init__(self, loop: LoopMaps, mask: np.ndarray):
        self.loop, self.mask = loop, mask
        self.n = 2 + int(mask.sum())
        self.weight = np.concatenate([np.full(2, 1.0 / loop.period), np.full(self.n - 2, 1e3)])
        self.at = None

    def residual(self, y):
        return _residuals(self.loop, y[None], self.mask)[0]

    def linearise(self, y):
        self.at = y  # the stencil is taken when a direction is asked for

    def direction(self, res, d):
        y, n = self.at, self.n
        h = np.empty(n)
        h[:2] = STEPS["state"]
        h[2:] = STEPS["integral"] * np.maximum(np.abs(y[2:]), INTEGRAL_SCALE)
        stencil = np.repeat(y[None], 2 * n, axis=0)
        for i in range(n):
            stencil[2 * i, i] += h[i]
            stencil[2 * i + 1, i] -= h[i]
        rows = _residuals(self.loop, stencil, self.mask)
        J = ((rows[0::2] - rows[1::2]) / (2.0 * h)[:, None]).T
        try:
            step = np.linalg.solve(J, res)
        except np.linalg.LinAlgError:
            return False
        if not np.all(np.isfinite(step)):
            return False
        d[:] = -step
        return True

    def merit(self, res):
        return float(np.linalg.norm(res * self.weight))

    def step_size(self, d):
        return float(np.abs(d[:2]).max())

    def converged(self, res, size):
        return bool(np.all(np.abs(res[:2]) <= EQ_TOL_SPEED) and np.all(np.abs(res[2:]) <= EQ_TOL_ERROR))

    def stalled(self, res, size):
        # no decrease: accept only a point already at rounding
        return bool(size < 1e-6 * (1.0 + size) and np.all(np.abs(res[:2]) <= 1e3 * EQ_TOL_SPEED))

    def within(self, y, wide):
        return True  # the reachable postures are judged with the reason below


def loop_equilibrium(loop: LoopMaps, *, start=None, target=None, uf_holds=None) -> LoopEquilibrium:
    """The closed loop's equilibrium by Newton's method on ``loop``'s maps (see the module docstring).

    Parameters
    ----------
    loop : LoopMaps
    start : (2,) array, optional
        The posture to start from (rad); default ``loop.start()``.
    target : (2,) array, optional
        x_d (m), for the reported error; default the end point at ``loop.start()``.
    uf_holds : callable, optional
        ``uf_holds(v) -> str``: why no steady integral exists, asked with the
        output-limit scale v of the last iterate only when Newton's method fails.

    Returns
    -------
    LoopEquilibrium
        With ``found=False`` and a reason when Newton's method finds no rest.
    """
    mask = np.asarray(loop.integral, dtype=bool)
    r = int(mask.sum())
    y = np.zeros(2 + r)
    y[:2] = loop.start() if start is None else start
    # the one damped Newton of the static fields, on the period map's residuals
    status, y, res, _, it = rest_solver.newton(_LoopProblem(loop, mask), y, EQ_MAX_ITER, 30, 0.5)
    ok = status == rest_solver.FOUND
    z = np.zeros(2)
    z[mask] = y[2:]
    state, output, desired, info = _rest(loop, y[:2], z)
    demand = loop.demand(state, z)
    how = (
        "integral at its steady value, x = x_d"
        if mask.all()
        else "integral at its steady value where Ki > 0"
        if r
        else "no integral: the tensions balance where they hold the arm"
    )
    reason = ""
    if not ok:
        reason = (
            uf_holds(float(info[C_V])) if uf_holds is not None else ""
        ) or "Newton's method on the period map finds no rest with a steady integral near x_d"
    elif not (1e-6 < y[1] < math.pi - 1e-6):
        ok, reason = False, "the rest found lies outside the reachable postures (theta2 in (0, pi))"
    x = loop.end_point(y[:2])
    xd = loop.end_point(loop.start()) if target is None else np.asarray(target, dtype=float)
    return LoopEquilibrium(
        found=bool(ok),
        reason=reason,
        theta=y[:2].copy(),
        z=z,
        x=x,
        error_m=float(np.hypot(*(x - xd))),
        state=state,
        output=output,
        tensions=desired,
        demand=demand,
        v=float(info[C_V]),
        integral=mask.copy(),
        how=how,
        iterations=int(it),
        residual=(float(np.abs(res[:2]).max()), float(np.abs(res[2:]).max()) if r else 0.0),
    )
