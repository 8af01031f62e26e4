"""Exact local stability of the sampled, delayed loop: equilibrium, map, spectrum, margin (SPEC sec. 10).

The loop the kernel simulates is a map over one control period Ts: the
plant integrated with the output held, the controller acting on the view of
D = T / Ts samples earlier and on the error integral (a left sum). Near its
equilibrium it is a linear map of finite dimension whose eigenvalues decide
stability and give the decay rate, with no approximation of the delay.

:func:`stability` finds that equilibrium, linearises and reads the spectrum:

1. **Equilibrium** (:func:`loop_equilibrium`): the arm at rest, the
   integral at its steady value. With an integral term (Ki > 0) the end
   point sits at x_d exactly and z_e makes the torques balance the true
   gravity; without one, the tensions of the feed-forward (and of Kp at the
   offset) hold it where they balance (for the feed-forward alone, the
   equilibrium of :func:`musculo.analysis.equilibrium.equilibrium`, from
   which the search starts). Solved by Newton's method on the period map
   itself: unknowns theta (and z), equations "one period from rest leaves
   the speeds at 0" (and "the integral stops": x = x_d), with the
   activations of Hill-type muscles at their commands. Where no steady
   integral exists (an output limit too low to hold x_d), the result says so.
2. **Linearisation** (:func:`linearise`): central differences of the
   compiled period map and control law (:mod:`musculo.sim.loop_maps`, built
   from the kernel's own functions), one coordinate at a time with the
   steps of :data:`STEPS`: A = dPhi/ds, B = dPhi/du, C = du/ds_{k-D},
   C0 = du/ds_k (Hill commands read the current muscle lengths and
   velocities), E = du/dz, P = de/ds_{k-D} (the integral's step). The
   output limit v, the clip and pull-only are differentiated where they act
   (a muscle held at 0 N has no derivative; v scales the derivative).
3. **The map** ds_{k+1} = (A + B C0) ds_k + B C ds_{k-D} + B E dz_k,
   dz_{k+1} = dz_k + Ts P ds_{k-D}, over X_k = (ds_k, ..., ds_{k-D}, dz_k):
   exactly the linearisation of the kernel's recursion, index for index
   (the controller at sample k sees sample k - D, uses z_k, and z_{k+1}
   adds the error of sample k - D). Integral components whose Ki is 0 do
   not feed back and are left out (their eigenvalue 1 belongs to no motion
   of the arm), and a controller without feedback has no delayed part.
   Its spectrum: :class:`musculo.analysis.delay_map.DelayMap`.

When the map is not differentiable at the equilibrium the verdict is
**one-sided**: a limit that switches there (a tension exactly at 0 N or at
alpha_max, v at its threshold: found when the finite-difference stencil
changes which limits act), and always with Hill-type muscles, whose
activation time constant switches at ctrl = act (tau_act rising, tau_deact
falling; SPEC sec. 4b), which holds at every rest. For Hill-type muscles
both sides are analysed (every activation rising, every one falling: the
derivative of the rate is taken with one time constant for both
directions, the same equations otherwise), and the verdict is "stable"
only when both are (the loop itself is piecewise linear there, each muscle
on its own side: the simulated decays of the tests lie between the two
sides' rates, which is observed, not proven). For a limit that switches
at the equilibrium the central differences give the mean of its two
sides, and the verdict is not decisive; ``one_sided_reason`` says which
limit. A limit that acts strictly (a muscle held at 0 N whose
demand is below zero, v < 1 with one largest demand) leaves the map smooth
near the equilibrium: the verdict is two-sided, and holds for
perturbations small enough to keep those limits as they are; the result
lists them with their margins.

The map is that of SPEC sec. 6: a camera frame at every sample, no noise.
A camera period longer than Ts or camera or muscle noise (sec. 11) is
refused, naming its field (:func:`check_plain_camera`).

decay_time_s is -Ts / ln rho for rho < 1 and None otherwise (an unstable
loop has growth_time_s = Ts / ln rho instead; a JSON file cannot hold inf).
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..config.controller import ControllerConfig
from ..config.scenario import Scenario
from ..control.feedforward import holding_tension
from ..errors import MusculoError, ParameterError
from ..files import write_text
from ..physics.dynamics import gravity_torque
from ..physics.muscles import moment_arms
from ..run.plant import Plant
from ..sim.loop_maps import C_EX, C_EY, C_V, BuiltinLoop, LoopMaps
from ..sim.prepare import prepare, resolve
from ..sim.record import Saturation
from .delay_map import DelayMap, Spectrum

__all__ = [
    "CHART_TIME_LIMIT_S",
    "DEFAULT_MAX_DELAY_S",
    "MAX_DELAY_SAMPLES",
    "STEPS",
    "MAX_CHART_AXIS",
    "DelayMargin",
    "Linearisation",
    "LoopEquilibrium",
    "StabilityChart",
    "StabilityResult",
    "chart_axis",
    "check_chart",
    "check_plain_camera",
    "delay_margin",
    "linearise",
    "loop_equilibrium",
    "stability",
    "stability_chart",
]

#: Central-difference steps, relative to each coordinate's scale (:class:`~musculo.sim.loop_maps.LoopMaps`):
#: theta (rad), dtheta (rad/s), activations, the output (N or command), the integral (m s).
STEPS = {"state": 1e-5, "input": 1e-5, "integral": 1e-5}
#: Smallest scale of the integral's step, m s.
INTEGRAL_SCALE = 1e-2
#: The longest delay :func:`delay_margin` searches by default, s.
DEFAULT_MAX_DELAY_S = 30.0
#: The most delay samples a margin search may span (checked before anything is computed).
MAX_DELAY_SAMPLES = 10_000_000
#: Eigenvalues reported.
N_DOMINANT = 6
#: Newton's method on the equilibrium: iterations, and the residual accepted.
EQ_MAX_ITER = 60
EQ_TOL_SPEED = 1e-13  # rad/s gained over one period from rest
EQ_TOL_ERROR = 1e-12  # m, end point from x_d where the integral acts


# --------------------------------------------------------------------------
# equilibrium
# --------------------------------------------------------------------------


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


def _start(scenario: Scenario, controller: ControllerConfig, loop: LoopMaps, mask, source=None) -> np.ndarray:
    """The posture Newton's method starts from: theta_d, or the feed-forward field's equilibrium.

    The field is that of the plant's arm: the built-in one (also the
    exported arm's), or a user's MuJoCo model (``source``).
    """
    if mask.any() or not controller.uses_feedforward:
        return loop.start()
    from .equilibrium import equilibrium

    own = source is not None and source.own_geometry
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the run's own set-up said it already
        eq = equilibrium(scenario, controller, plant=Plant.of(source) if own else "builtin")
    return eq.theta_e if eq.found else loop.start()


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
    """
    mask = np.asarray(loop.integral, dtype=bool)
    r = int(mask.sum())
    y = np.zeros(2 + r)
    y[:2] = loop.start() if start is None else start
    h = np.empty(2 + r)
    weight = np.concatenate([np.full(2, 1.0 / loop.period), np.full(r, 1e3)])

    def merit(res):
        return float(np.linalg.norm(res * weight))

    res = _residuals(loop, y[None], mask)[0]
    it = 0
    ok = False
    while it < EQ_MAX_ITER:
        it += 1
        if not np.all(np.isfinite(res)):
            break
        if np.all(np.abs(res[:2]) <= EQ_TOL_SPEED) and np.all(np.abs(res[2:]) <= EQ_TOL_ERROR):
            ok = True
            break
        h[:2] = STEPS["state"]
        h[2:] = STEPS["integral"] * np.maximum(np.abs(y[2:]), INTEGRAL_SCALE)
        stencil = np.repeat(y[None], 2 * (2 + r), axis=0)
        for i in range(2 + r):
            stencil[2 * i, i] += h[i]
            stencil[2 * i + 1, i] -= h[i]
        rows = _residuals(loop, stencil, mask)
        J = ((rows[0::2] - rows[1::2]) / (2.0 * h)[:, None]).T
        try:
            step = np.linalg.solve(J, res)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(step)):
            break
        size = float(np.abs(step[:2]).max())
        if size > 0.5:
            step *= 0.5 / size
        base = merit(res)
        lam = 1.0
        for _ in range(30):
            trial = y - lam * step
            tres = _residuals(loop, trial[None], mask)[0]
            if np.all(np.isfinite(tres)) and merit(tres) < base:
                break
            lam *= 0.5
        else:
            # no decrease: accept only a point already at rounding
            ok = merit(res) < 1e-6 * (1.0 + base) and np.all(np.abs(res[:2]) <= 1e3 * EQ_TOL_SPEED)
            break
        y, res = trial, tres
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


# --------------------------------------------------------------------------
# linearisation
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Linearisation:
    """The loop's derivatives at its equilibrium (SPEC sec. 10), by central differences.

    Attributes
    ----------
    A : (n, n): d(one period)/d(state), the output held.
    B : (n, m): d(one period)/d(output).
    C : (m, n): d(output)/d(state of sample k - D) (the camera's view).
    C0 : (m, n): d(output)/d(state of sample k) (Hill commands; zero for ideal muscles).
    E : (m, r): d(output)/d(integral), the components that feed back.
    P : (r, n): d(end-point error of sample k - D)/d(state), those components.
    period : Ts, s.
    steps : the central-difference step of each kind of coordinate, in its units.
    switching : tuple of str
        Limits that change within the stencil (the map has a kink there).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    C0: np.ndarray
    E: np.ndarray
    P: np.ndarray
    period: float
    steps: dict[str, float] = field(default_factory=dict)
    switching: tuple[str, ...] = ()

    def delay_map(self) -> DelayMap:
        """The loop's linear map: A + B C0, B C, B E, P with the integral's gain Ts."""
        return DelayMap(self.A + self.B @ self.C0, self.B @ self.C, self.B @ self.E, self.P, self.period)


def _pattern(loop: LoopMaps, desired: np.ndarray, info: np.ndarray, output: np.ndarray) -> np.ndarray:
    """Which limits act, per row: v < 1, each tension at 0 N or at alpha_max, each command at 0 or 1."""
    cols = [info[:, C_V] < 1.0, desired <= 0.0]
    if loop.saturation == Saturation.CLIP:
        cols.append(desired >= loop.alpha_max)
    if loop.commands:
        cols += [output <= 0.0, output >= 1.0]
    return np.column_stack(cols)


def linearise(loop: LoopMaps, eq: LoopEquilibrium, *, scale: float = 1.0) -> Linearisation:
    """Central differences of ``loop``'s period map and control law at ``eq``, steps :data:`STEPS` x scale."""
    n, m = loop.n_state, loop.n_input
    mask = eq.integral
    s, u, z = eq.state, eq.output, eq.z
    hs = STEPS["state"] * scale * np.asarray(loop.state_scale, dtype=float)
    hu = STEPS["input"] * scale * np.asarray(loop.input_scale, dtype=float)
    hz = STEPS["integral"] * scale * np.maximum(np.abs(z), INTEGRAL_SCALE)

    # the plant: one period with the output held
    states = np.repeat(s[None], 2 * (n + m), axis=0)
    inputs = np.repeat(u[None], 2 * (n + m), axis=0)
    for i in range(n):
        states[2 * i, i] += hs[i]
        states[2 * i + 1, i] -= hs[i]
    for j in range(m):
        inputs[2 * (n + j), j] += hu[j]
        inputs[2 * (n + j) + 1, j] -= hu[j]
    out = loop.period_map(states, inputs)
    d = out[0::2] - out[1::2]
    A = (d[:n] / (2.0 * hs)[:, None]).T
    B = (d[n:] / (2.0 * hu)[:, None]).T

    # the controller: the delayed view, the current state (Hill), the integral
    k = 2 * (2 * n + 2)
    delayed = np.repeat(s[None], k, axis=0)
    current = np.repeat(s[None], k, axis=0)
    zz = np.repeat(z[None], k, axis=0)
    for i in range(n):
        delayed[2 * i, i] += hs[i]
        delayed[2 * i + 1, i] -= hs[i]
        current[2 * (n + i), i] += hs[i]
        current[2 * (n + i) + 1, i] -= hs[i]
    for a in range(2):
        zz[2 * (2 * n + a), a] += hz[a]
        zz[2 * (2 * n + a) + 1, a] -= hz[a]
    rows = np.vstack([s[None], delayed])
    cur = np.vstack([s[None], current])
    zs = np.vstack([z[None], zz])
    y, desired, info = loop.control(rows, zs, cur)
    dy = y[1::2] - y[2::2]
    de = info[1::2, [C_EX, C_EY]] - info[2::2, [C_EX, C_EY]]
    C = (dy[:n] / (2.0 * hs)[:, None]).T
    C0 = (dy[n : 2 * n] / (2.0 * hs)[:, None]).T if n > 4 else np.zeros((m, n))
    E = (dy[2 * n :] / (2.0 * hz)[:, None]).T[:, mask]
    P = (de[:n] / (2.0 * hs)[:, None]).T[mask]
    if not loop.feedback:
        C = np.zeros((m, n))
        E = np.zeros((m, 0))
        P = np.zeros((0, n))

    pattern = _pattern(loop, desired, info, y)
    switching = tuple(
        sorted({_limit_name(loop, c) for c in np.nonzero(np.any(pattern != pattern[0], axis=0))[0]})
    )
    kinds = ("theta_rad", "dtheta_rad_s")
    steps = {kinds[0]: float(hs[0]), kinds[1]: float(hs[2])}
    if n > 4:
        steps["activation"] = float(hs[4])
    steps["command" if n > 4 else "tension_N"] = float(hu[0])
    steps["integral_m_s"] = float(hz.min())
    return Linearisation(A, B, C, C0, E, P, float(loop.period), steps, switching)


def _limit_name(loop: LoopMaps, column: int) -> str:
    names = ["v (the output limit's scale)"] + [f"pull-only on {name}" for name in loop.names]
    if loop.saturation == Saturation.CLIP:
        names += [f"the clip at alpha_max on {name}" for name in loop.names]
    if loop.commands:
        names += [f"the command of {name} at 0" for name in loop.names]
        names += [f"the command of {name} at 1" for name in loop.names]
    return names[column]


# --------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------


def _plain(v):
    if isinstance(v, np.ndarray):
        if np.iscomplexobj(v):
            return [[float(c.real), float(c.imag)] for c in v.ravel()]
        return v.tolist()
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    if isinstance(v, complex):
        return [v.real, v.imag]
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


@dataclass(frozen=True)
class DelayMargin:
    """The delays (whole samples) at which the equilibrium is stable, searched from 0 to ``searched``.

    Attributes
    ----------
    margin_samples : int or None
        The largest D such that the loop is stable at every delay 0 ... D;
        None when it is unstable without delay.
    margin_s : float or None
        The same in s (D Ts).
    searched : int
        The longest delay searched, samples; ``searched_s`` in s.
    beyond : bool
        No delay in the range destabilises the loop (the margin is at least ``searched``).
    returns : bool
        Stability returns at a longer delay in the range after it was lost.
    windows : tuple of (int, int)
        Every range of delays [first, last] (samples) in which the loop is stable.
    crossings_hz : tuple of float
        The frequencies (Hz) at which eigenvalues cross the unit circle as the
        delay grows (where the loop's gain crosses 1); none: the delay never
        changes stability.
    period : Ts, s.
    lost_hz : float or None
        The frequency (Hz) of the pair that leaves the unit disk just beyond
        the margin (None if none does in the range).
    """

    margin_samples: int | None
    searched: int
    beyond: bool
    returns: bool
    windows: tuple[tuple[int, int], ...]
    crossings_hz: tuple[float, ...]
    period: float
    lost_hz: float | None = None

    @property
    def margin_s(self) -> float | None:
        return None if self.margin_samples is None else self.margin_samples * self.period

    @property
    def searched_s(self) -> float:
        return self.searched * self.period

    def describe(self) -> str:
        """One line for the terminal."""
        if self.margin_samples is None:
            head = "unstable without delay"
        elif self.beyond:
            head = f"stable at every delay up to {self.searched_s:g} s ({self.searched} samples) searched"
        else:
            head = f"delay margin {self.margin_s:.4g} s ({self.margin_samples} samples)"
            if self.lost_hz is not None:
                head += f", lost to a {self.lost_hz:.3g} Hz oscillation"
        if self.returns:
            later = [w for w in self.windows if self.margin_samples is None or w[0] > self.margin_samples + 1]
            shown = ", ".join(f"{a * self.period:.4g}-{b * self.period:.4g} s" for a, b in later[:4])
            head += f"; stability returns at longer delays ({shown}{', ...' if len(later) > 4 else ''})"
        elif not self.beyond:
            head += f"; it does not return at longer delays up to {self.searched_s:g} s"
        return head

    def to_dict(self) -> dict[str, Any]:
        out = {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}
        out["margin_s"] = self.margin_s
        out["searched_s"] = self.searched_s
        return out


def _margin_from_counts(counts: np.ndarray, crossings_hz, period: float) -> DelayMargin:
    stable = counts == 0
    windows = []
    i = 0
    N = len(counts)
    while i < N:
        if stable[i]:
            j = i
            while j + 1 < N and stable[j + 1]:
                j += 1
            windows.append((int(i), int(j)))
            i = j + 1
        else:
            i += 1
    if not stable[0]:
        margin = None
    else:
        margin = windows[0][1]
    beyond = bool(stable.all())
    returns = len(windows) > (1 if stable[0] else 0)
    return DelayMargin(margin, N - 1, beyond, bool(returns), tuple(windows), tuple(crossings_hz), period)


@dataclass(frozen=True)
class StabilityResult:
    """The local stability of a scenario's closed loop at its equilibrium (SPEC sec. 10).

    Attributes
    ----------
    scenario, controller : str
        The scenario's name and the controller's kind.
    delay_samples : int
        D = T / Ts; ``delay_s`` is T, ``period_s`` Ts.
    equilibrium : LoopEquilibrium
    found : bool
        An equilibrium exists (else ``reason`` says why, and nothing below is computed).
    spectral_radius : float or None
        rho, the largest modulus of the map's eigenvalues (with Hill-type
        muscles, the larger of the two sides).
    stable : bool
        rho < 1: every small perturbation decays.
    decay_time_s : float or None
        -Ts / ln rho, the time a perturbation takes to shrink by e (s), for a
        stable loop; None otherwise.
    growth_time_s : float or None
        Ts / ln rho for an unstable loop (its fastest growth, s); None otherwise.
    unstable : int
        Eigenvalues outside the unit circle.
    eigenvalues : (k,) complex array
        The dominant eigenvalues, largest modulus first, one per conjugate pair.
    frequencies_hz : (k,) array
        arg(lambda) / (2 pi Ts) of each.
    dimension : int
        Of the map: n (D + 1) + r (n without feedback: the delay then plays no part).
    delay_enters : bool
        The delayed view enters the control law.
    limits : tuple of str
        The limits acting at the equilibrium, with their margins.
    one_sided : bool
        The map is not differentiable at the equilibrium; ``one_sided_reason`` says why.
    sides : dict
        With Hill-type muscles: the spectral radius of each side
        ("activating", "deactivating").
    method : str
        How the spectrum was read (dense, or certified shift-invert Arnoldi).
    bound : float or None
        No eigenvalue's modulus exceeds this (certified).
    steps : dict
        The central-difference steps.
    margin : DelayMargin or None
        With ``margin=True``.
    plant : str
        ``"builtin"`` or ``"mujoco"``: whose period map was linearised.
    model : str
        With ``plant="mujoco"``: the user's model file, or ``"exported"``
        (the scenario's arm exported to MJCF).
    """

    scenario: str
    controller: str
    delay_samples: int
    delay_s: float
    period_s: float
    equilibrium: LoopEquilibrium
    found: bool
    reason: str = ""
    spectral_radius: float | None = None
    stable: bool = False
    decay_time_s: float | None = None
    growth_time_s: float | None = None
    unstable: int = 0
    eigenvalues: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))
    frequencies_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    dimension: int = 0
    delay_enters: bool = True
    limits: tuple[str, ...] = ()
    one_sided: bool = False
    one_sided_reason: str = ""
    sides: dict[str, float] = field(default_factory=dict)
    method: str = ""
    bound: float | None = None
    steps: dict[str, float] = field(default_factory=dict)
    margin: DelayMargin | None = None
    plant: str = "builtin"
    model: str = ""

    def summary(self) -> str:
        """A few lines for the terminal."""
        head = f"{self.scenario} / {self.controller}, T = {self.delay_s:g} s ({self.delay_samples} samples)"
        if self.plant != "builtin":
            head += f", plant {self.plant} ({self.model or 'exported'})"
        eq = self.equilibrium
        if not self.found:
            return f"{head}\nno equilibrium: {self.reason}"
        th = np.degrees(eq.theta).round(3).tolist()
        lines = [
            head,
            f"equilibrium: theta = {th} deg, z = {eq.z.round(6).tolist()} m s, "
            f"{1e3 * eq.error_m:.3g} mm from x_d ({eq.how})",
        ]
        verdict = (
            "STABLE" if self.stable else f"UNSTABLE ({self.unstable} eigenvalues outside the unit circle)"
        )
        rho = f"spectral radius {self.spectral_radius:.9f}"
        if self.stable:
            lines.append(f"{verdict}: {rho}, decay time {self.decay_time_s:.4g} s")
        else:
            lines.append(f"{verdict}: {rho}, growth time {self.growth_time_s:.4g} s")
        if not self.delay_enters:
            lines.append("no feedback: the delay plays no part")
        for lam, f in list(zip(self.eigenvalues, self.frequencies_hz, strict=True))[:4]:
            t = -self.period_s / math.log(abs(lam)) if abs(lam) < 1 else math.inf
            lines.append(f"  eigenvalue |{abs(lam):.9f}| at {f:.4g} Hz (decay {t:.4g} s)")
        lines += [f"limit: {text}" for text in self.limits]
        if self.one_sided:
            lines.append(f"one-sided: {self.one_sided_reason}")
        if self.margin is not None:
            lines.append(self.margin.describe())
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON: complex numbers as [re, im], SI units."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "equilibrium":
                value = {g.name: _plain(getattr(value, g.name)) for g in dataclasses.fields(value)}
            elif f.name == "margin":
                value = None if value is None else value.to_dict()
            else:
                value = _plain(value)
            out[f.name] = value
        return out

    def save(self, out_dir: str | Path) -> Path:
        """Write ``stability.json`` into ``out_dir`` (created); return its path."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        return write_text(out / "stability.json", json.dumps(self.to_dict(), indent=2) + "\n")

    def plot(self, path: str | Path | None = None):
        """The eigenvalues near the unit circle (and the unstable count over the delay); a Figure."""
        from ..figures.stability import plot_stability

        return plot_stability(self, path=path)


# --------------------------------------------------------------------------
# the analysis
# --------------------------------------------------------------------------


def _limits(loop: LoopMaps, eq: LoopEquilibrium) -> tuple[str, ...]:
    """The limits acting at the equilibrium, each with its margin."""
    names = loop.names
    out = []
    alpha_max = loop.alpha_max
    if loop.saturation == Saturation.SCALE and eq.v < 1.0:
        j = int(np.argmax(eq.demand))
        out.append(
            f"v = {eq.v:.6f}: the largest demand ({names[j]}, {eq.demand[j]:.4g} N) is above alpha_max "
            f"= {alpha_max:g} N by {eq.demand[j] - alpha_max:.4g} N; every tension is scaled"
        )
    if loop.saturation == Saturation.CLIP:
        for j in np.nonzero(eq.demand >= alpha_max)[0]:
            out.append(f"{names[j]} clipped at alpha_max = {alpha_max:g} N (demand {eq.demand[j]:.4g} N)")
    for j in np.nonzero(eq.tensions <= 0.0)[0]:
        raw = eq.demand[j] * (eq.v if loop.saturation == Saturation.SCALE else 1.0)
        out.append(f"pull-only holds {names[j]} at 0 N (its demand is {raw:.4g} N)")
    if loop.commands:
        for j in np.nonzero((eq.output <= 0.0) | (eq.output >= 1.0))[0]:
            out.append(
                f"the command of {names[j]} is clipped at {eq.output[j]:g} (the tension asked is infeasible)"
            )
    return tuple(out)


def _holding_reason(run, loop: LoopMaps, v_last: float) -> str:
    """Why Newton's method found no steady integral, when the output limit explains it.

    The least peak tension that holds x_d against the plant's own gravity
    (the built-in arm's, or a user model's).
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


@dataclass(frozen=True, eq=False)
class _Analysis:
    """What does not depend on the delay: the equilibrium, the linear map(s), the limits."""

    run: Any
    loop: LoopMaps
    equilibrium: LoopEquilibrium
    maps: dict[str, DelayMap]
    limits: tuple[str, ...]
    one_sided_reason: str
    steps: dict[str, float]
    plant: dict[str, str] = field(default_factory=lambda: {"plant": "builtin", "model": ""})


def check_plain_camera(scenario: Scenario, controller: ControllerConfig) -> None:
    """Refuse a loop whose camera or muscles are those of SPEC sec. 11: the map is that of sec. 6.

    The period map and control law (:mod:`musculo.sim.loop_maps`) take a frame
    at every sample and draw no noise: a camera period Tc > Ts makes the loop
    periodic over Tc / Ts samples (not one map), and noise leaves no
    equilibrium. Without feedback the controller has no camera, so only the
    muscles' noise counts.

    Raises
    ------
    ParameterError
        Naming ``controller.camera_period``, ``controller.camera_noise``,
        ``controller.camera_velocity_noise`` or ``muscles.noise``.
    """
    period = scenario.sim.control_period
    if controller.uses_feedback:
        frames = controller.frame_samples(period)
        if frames > 1:
            raise ParameterError(
                f"a frame every {frames} control periods ({controller.camera_period:g} s): the stability "
                f"analysis's map takes one every period (Ts = {period:g} s); leave it unset",
                field="controller.camera_period",
            )
        for key in ("camera_noise", "camera_velocity_noise"):
            value = getattr(controller, key)
            if value:
                raise ParameterError(
                    f"{value:g}: the stability analysis linearises the noiseless loop; set it to 0",
                    field=f"controller.{key}",
                )
    if scenario.muscle_noise:
        raise ParameterError(
            f"{scenario.muscle_noise:g}: the stability analysis linearises the noiseless loop; set it to 0",
            field="muscles.noise",
        )


def _analyse(scenario: Scenario, controller: ControllerConfig, source=None) -> _Analysis:
    """Equilibrium and linear maps of one run: on the built-in plant, or on ``source`` (a MuJoCo source).

    Refuses the camera and noise of SPEC sec. 11 (:func:`check_plain_camera`).
    """
    check_plain_camera(scenario, controller)
    if source is None:
        run = prepare(scenario, controller)
        loop = BuiltinLoop(run)
    else:
        run = source.prepare(scenario, controller)
        loop = source.loop(run)
    mask = np.asarray(loop.integral)
    eq = loop_equilibrium(
        loop,
        start=_start(run.scenario, controller, loop, mask, source),
        target=np.asarray(run.scenario.task.xd),
        uf_holds=lambda v: _holding_reason(run, loop, v),
    )
    plant = {"plant": "builtin", "model": ""} if source is None else source.describe()
    if not eq.found:
        return _Analysis(run, loop, eq, {}, (), "", {}, plant)
    sides = loop.sides(eq.state)
    maps = {}
    switching: set[str] = set()
    steps: dict[str, float] = {}
    for name, side in sides.items():
        lin = linearise(side, eq)
        maps[name] = lin.delay_map()
        switching.update(lin.switching)
        steps = lin.steps
    reasons = []
    if switching:
        reasons.append("a limit switches at the equilibrium (" + ", ".join(sorted(switching)) + ")")
    reasons += list(loop.kinks(eq.state))
    if len(sides) > 1:
        reasons.append(
            "the Hill activation's time constant switches at ctrl = act (rising: tau_act, falling: "
            "tau_deact); verdict of both sides"
        )
    return _Analysis(run, loop, eq, maps, _limits(loop, eq), "; ".join(reasons), steps, plant)


def _result(a: _Analysis, delay: int, margin: DelayMargin | None = None, guesses=None) -> StabilityResult:
    run = a.run
    period = float(run.settings["period"])
    base = dict(
        scenario=run.scenario.name,
        controller=run.controller.kind,
        delay_samples=int(delay),
        delay_s=delay * period,
        period_s=period,
        equilibrium=a.equilibrium,
        **a.plant,
    )
    if not a.equilibrium.found:
        return StabilityResult(found=False, reason=a.equilibrium.reason, **base)
    feedback = a.loop.feedback
    D = int(delay) if feedback else 0
    spectra: dict[str, Spectrum] = {name: m.dominant(D, guesses=guesses) for name, m in a.maps.items()}
    worst = max(spectra, key=lambda k: spectra[k].radius)
    sp = spectra[worst]
    rho = sp.radius
    ev = sp.eigenvalues
    ev = ev[ev.imag >= 0.0][:N_DOMINANT]
    stable = all(s.unstable == 0 for s in spectra.values())
    return StabilityResult(
        found=True,
        spectral_radius=rho,
        stable=bool(stable),
        decay_time_s=(-period / math.log(rho)) if stable and rho < 1.0 else None,
        growth_time_s=(period / math.log(rho)) if rho > 1.0 else None,
        unstable=max(s.unstable for s in spectra.values()),
        eigenvalues=ev,
        frequencies_hz=np.angle(ev) / (2.0 * math.pi * period),
        dimension=next(iter(a.maps.values())).size(D),
        delay_enters=feedback,
        limits=a.limits,
        one_sided=bool(a.one_sided_reason),
        one_sided_reason=a.one_sided_reason,
        sides={k: s.radius for k, s in spectra.items()} if len(spectra) > 1 else {},
        method=sp.method + ("" if sp.certified else " (not certified)"),
        bound=sp.bound,
        steps=a.steps,
        margin=margin,
        **base,
    )


def _max_samples(max_delay: float | None, period: float) -> int:
    limit = DEFAULT_MAX_DELAY_S if max_delay is None else max_delay
    if (
        isinstance(limit, bool)
        or not isinstance(limit, (int, float))
        or not math.isfinite(limit)
        or limit <= 0
    ):
        raise ParameterError(f"must be a number of s > 0, got {max_delay!r}", field="max_delay")
    samples = limit / period
    if samples > MAX_DELAY_SAMPLES:
        raise ParameterError(
            f"{limit:g} s is {samples:.3g} control periods, more than the {MAX_DELAY_SAMPLES:,} a search "
            "may span",
            field="max_delay",
        )
    return max(1, int(math.floor(samples + 1e-9)))


def _margin(a: _Analysis, upto: int) -> DelayMargin:
    period = float(a.run.settings["period"])
    counts = None
    hz: list[float] = []
    outward: list[tuple[float, float]] = []  # (delay, Hz) of every pair leaving the unit disk
    for m in a.maps.values():
        if a.loop.feedback:
            c = m.unstable_counts(upto)
            for x in m.crossings():
                hz.append(x.omega / (2 * math.pi * period))
                if x.direction > 0:
                    outward += [(float(d), hz[-1]) for d in x.delays(upto)]
        else:
            c = np.full(upto + 1, int(np.sum(np.abs(m.eigenvalues(0)) > 1.0)))
        counts = c if counts is None else np.maximum(counts, c)
    out = _margin_from_counts(counts, sorted(set(round(h, 12) for h in hz)), period)
    if out.margin_samples is not None and not out.beyond:
        beyond = [(d, f) for d, f in outward if out.margin_samples < d <= out.margin_samples + 1]
        if beyond:
            out = dataclasses.replace(out, lost_hz=min(beyond)[1])
    return out


def stability(
    scenario: Scenario | str,
    controller: str | ControllerConfig | None = None,
    *,
    margin: bool = False,
    max_delay: float | None = None,
    plant: Plant | str = "builtin",
) -> StabilityResult:
    """The local stability of ``scenario``'s closed loop at its equilibrium (see the module docstring).

    Parameters
    ----------
    scenario : Scenario or str
        A scenario, a registered name or a TOML path; ideal or Hill-type
        muscles.
    controller : str or ControllerConfig, optional
        The controller (default the scenario's first).
    margin : bool
        Also search the delay margin (:func:`delay_margin`).
    max_delay : float, optional
        With ``margin``: the longest delay searched, s (default
        :data:`DEFAULT_MAX_DELAY_S`).
    plant : Plant or {"builtin", "mujoco"}
        The plant whose loop is linearised, as for :func:`musculo.simulate`:
        the built-in arm, or a MuJoCo model (the scenario's arm exported, or
        a user's model in its own plane of motion), whose period map is
        ``mj_step`` over the substeps (:mod:`musculo.mujoco.plant_maps`).

    Returns
    -------
    StabilityResult
        With ``found=False`` and a reason when the loop has no equilibrium.

    Examples
    --------
    >>> import musculo
    >>> r = musculo.stability("swing-down")
    >>> r.stable, round(r.decay_time_s, 1)  # s: the slowest mode, the integral's, at T = 0.3 s
    (True, 13.7)
    >>> musculo.stability("swing-down", margin=True, max_delay=2.0).margin.margin_samples  # 1 ms samples
    565
    """
    source = Plant.of(plant).source
    sc, ctrl = resolve(scenario, controller)
    period = sc.sim.control_period
    upto = _max_samples(max_delay, period) if margin else 0
    a = _analyse(sc, ctrl, source)
    D = ctrl.delay_samples(period)
    found = a.equilibrium.found
    return _result(a, D, _margin(a, upto) if margin and found else None)


def delay_margin(
    scenario: Scenario | str,
    controller: str | ControllerConfig | None = None,
    *,
    max_delay: float | None = None,
    plant: Plant | str = "builtin",
) -> DelayMargin:
    """The delays (whole samples, up to ``max_delay`` s) at which the scenario's equilibrium is stable.

    ``plant`` is the plant, as for :func:`stability`.

    The equilibrium and its linearisation do not depend on the delay (at
    rest the delayed view is the current one); the number of unstable
    eigenvalues at every delay comes from the count without delay and the
    frequencies where the loop's gain crosses 1
    (:meth:`~musculo.analysis.delay_map.DelayMap.unstable_counts`), so the
    whole range costs about as much as one delay.

    Raises
    ------
    ParameterError
        For a ``max_delay`` that is not a positive number of s, or that spans
        more than :data:`MAX_DELAY_SAMPLES` periods; or (field ``equilibrium``)
        when the loop has no equilibrium.
    """
    source = Plant.of(plant).source
    sc, ctrl = resolve(scenario, controller)
    upto = _max_samples(max_delay, sc.sim.control_period)
    a = _analyse(sc, ctrl, source)
    if not a.equilibrium.found:
        raise ParameterError(f"no equilibrium: {a.equilibrium.reason}", field="equilibrium")
    return _margin(a, upto)


# --------------------------------------------------------------------------
# charts over two overrides
# --------------------------------------------------------------------------

#: The most values one chart axis may hold (checked before anything is computed).
MAX_CHART_AXIS = 200
#: The longest a chart may take by default, s (:func:`stability_chart`'s ``time_limit``).
CHART_TIME_LIMIT_S = 300.0
#: The chart.csv columns after the two axes.
CHART_COLUMNS = (
    "found",
    "stable",
    "spectral_radius",
    "decay_time_s",
    "growth_time_s",
    "unstable",
    "one_sided",
    "reason",
)


@dataclass(frozen=True)
class StabilityChart:
    """The local stability over a grid of two scalar overrides (e.g. the delay and gamma).

    Attributes
    ----------
    scenario, controller : str
    x_key, y_key : str
        The overridden keys, dotted as in a TOML file (``controller.delay``);
        a key whose value is a pair (``controller.kp``) gets the number in both.
    x, y : (nx,), (ny,) arrays
        The values along each axis.
    found, stable, one_sided : (ny, nx) bool arrays
        An equilibrium exists; it is locally stable; the verdict is one-sided.
    spectral_radius, decay_time_s, growth_time_s : (ny, nx) arrays
        NaN where undefined (no equilibrium; not stable; not unstable).
    unstable : (ny, nx) int array
    reasons : dict
        (iy, ix) -> why a point has no verdict (no equilibrium, or the set-up refused).
    own : (float, float) or None
        The scenario's own values of the two keys.
    plant, model : str
        As in :class:`StabilityResult`.
    elapsed_s : float
        How long the chart took, s.
    """

    scenario: str
    controller: str
    x_key: str
    y_key: str
    x: np.ndarray
    y: np.ndarray
    found: np.ndarray
    stable: np.ndarray
    spectral_radius: np.ndarray
    decay_time_s: np.ndarray
    growth_time_s: np.ndarray
    unstable: np.ndarray
    one_sided: np.ndarray
    reasons: dict = field(default_factory=dict)
    own: tuple[float, float] | None = None
    plant: str = "builtin"
    model: str = ""
    elapsed_s: float = 0.0

    def summary(self) -> str:
        total = self.found.size
        stable = int(self.stable.sum())
        none = int((~self.found).sum())
        on = "" if self.plant == "builtin" else f" on {self.plant} ({self.model or 'exported'})"
        text = (
            f"{self.scenario} / {self.controller}{on}: {len(self.x)} x {len(self.y)} chart over {self.x_key} "
            f"and {self.y_key}: {stable} of {total} points stable, {total - stable - none} unstable, "
            f"{none} without a verdict"
        )
        if stable:
            d = self.decay_time_s[self.stable]
            text += f"; decay times {np.nanmin(d):.3g} - {np.nanmax(d):.3g} s"
        if self.elapsed_s:
            text += f" (computed in {self.elapsed_s:.3g} s)"
        return text

    def rows(self) -> list[dict[str, Any]]:
        out = []
        for iy, yv in enumerate(self.y):
            for ix, xv in enumerate(self.x):
                out.append(
                    {
                        self.x_key: float(xv),
                        self.y_key: float(yv),
                        "found": bool(self.found[iy, ix]),
                        "stable": bool(self.stable[iy, ix]),
                        "spectral_radius": float(self.spectral_radius[iy, ix]),
                        "decay_time_s": float(self.decay_time_s[iy, ix]),
                        "growth_time_s": float(self.growth_time_s[iy, ix]),
                        "unstable": int(self.unstable[iy, ix]),
                        "one_sided": bool(self.one_sided[iy, ix]),
                        "reason": self.reasons.get((iy, ix), ""),
                    }
                )
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "controller": self.controller,
            "x_key": self.x_key,
            "y_key": self.y_key,
            "own": None if self.own is None else list(self.own),
            "plant": self.plant,
            "model": self.model,
            "elapsed_s": self.elapsed_s,
            "rows": [{k: _plain(v) for k, v in row.items()} for row in self.rows()],
        }

    def write_csv(self, path: str | Path) -> Path:
        """One row per point: the two values, then :data:`CHART_COLUMNS` (empty where undefined)."""
        import csv
        import io

        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow([self.x_key, self.y_key, *CHART_COLUMNS])
        for row in self.rows():
            cells = []
            for k in (self.x_key, self.y_key, *CHART_COLUMNS):
                v = row[k]
                cells.append(
                    "" if isinstance(v, float) and math.isnan(v) else repr(v) if isinstance(v, float) else v
                )
            w.writerow(cells)
        return write_text(path, buf.getvalue())

    def save(self, out_dir: str | Path) -> Path:
        """Write ``chart.csv`` into ``out_dir`` (created); return its path."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        return self.write_csv(out / "chart.csv")

    def plot(self, path: str | Path | None = None):
        """The stable region, the decay time as colour, the scenario's own point; a Figure."""
        from ..figures.stability import plot_chart

        return plot_chart(self, path=path)


def chart_axis(text: str, field: str = "--chart") -> tuple[str, np.ndarray]:
    """Parse ``KEY=A:B:N`` (N values from A to B, both included) or ``KEY=v1,v2,...`` into (key, values).

    N is a whole number from 1 to :data:`MAX_CHART_AXIS`, checked before any value is made.

    >>> chart_axis("controller.delay=0:0.6:4")
    ('controller.delay', array([0. , 0.2, 0.4, 0.6]))
    """
    key, sep, rhs = str(text).partition("=")
    key = key.strip()
    if not sep or not key or not rhs.strip():
        raise ParameterError(f"expected KEY=A:B:N or KEY=v1,v2,..., got {text!r}", field=field)
    parts = rhs.split(":")
    try:
        if len(parts) == 3:
            a, b = float(parts[0]), float(parts[1])
            n = float(parts[2])
            if not (n == int(n) and 1 <= n <= MAX_CHART_AXIS):
                raise ParameterError(
                    f"{text!r}: N must be a whole number from 1 to {MAX_CHART_AXIS}, got {parts[2]!r}",
                    field=field,
                )
            values = np.linspace(a, b, int(n))
        elif len(parts) == 1:
            items = [v for v in rhs.split(",") if v.strip()]
            if not 1 <= len(items) <= MAX_CHART_AXIS:
                raise ParameterError(f"{text!r}: give 1 to {MAX_CHART_AXIS} values", field=field)
            values = np.array([float(v) for v in items])
        else:
            raise ValueError
    except ParameterError:  # a ValueError too: its own message, not the generic one
        raise
    except ValueError:
        raise ParameterError(
            f"{text!r}: expected KEY=A:B:N or KEY=v1,v2,... with numbers", field=field
        ) from None
    if not np.all(np.isfinite(values)):
        raise ParameterError(f"{text!r}: the values must be finite numbers", field=field)
    return key, values


def _current(scenario: Scenario, kind: str, key: str):
    data = scenario.to_dict()
    parts = key.split(".")
    if parts[0] == "controller":
        parts = ["controllers", kind, *parts[1:]]
    node: Any = data
    for part in parts:
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _override(scenario: Scenario, kind: str, key: str, value: float) -> Any:
    """The override of ``key`` for one chart value: the number, or it twice for a key that holds a pair."""
    now = _current(scenario, kind, key)
    if isinstance(now, (list, tuple)) and len(now) == 2:
        return [float(value), float(value)]
    return float(value)


def _own(scenario: Scenario, kind: str, key: str) -> float | None:
    now = _current(scenario, kind, key)
    if isinstance(now, (list, tuple)) and now:
        now = now[0]
    return float(now) if isinstance(now, (int, float)) and not isinstance(now, bool) else None


def stability_chart(
    scenario: Scenario | str,
    controller: str | ControllerConfig | None = None,
    *,
    x: tuple[str, Any],
    y: tuple[str, Any],
    workers: int | None = None,
    time_limit: float | None = CHART_TIME_LIMIT_S,
    plant: Plant | str = "builtin",
) -> StabilityChart:
    """:func:`stability` at every point of a grid over two scalar overrides.

    Parameters
    ----------
    scenario, controller : as for :func:`stability`.
    x, y : (key, values)
        A dotted key (``"controller.delay"``, ``"controller.gamma"``,
        ``"controller.kp"``: a pair gets the value twice) and its values (at
        most :data:`MAX_CHART_AXIS` each); :func:`chart_axis` parses the
        command line's ``KEY=A:B:N``.
    workers : int, optional
        Threads (default: the cores, at most 2 per row of work); the compiled
        parts release the interpreter. On MuJoCo each thread has its own
        copy of the plant source (its models and data).
    time_limit : float or None
        The longest the chart may take, s (None: no limit). The first job
        (a row of a chart over the delay, else a point) is timed before the
        others start, and a second one too if the first alone predicts more
        (it may have compiled); if the faster of them times the jobs left,
        over the threads, exceeds the limit, the chart is refused with its
        estimate (a ParameterError, field ``time_limit``).
    plant : Plant or {"builtin", "mujoco"}
        The plant, as for :func:`stability`.

    Notes
    -----
    The equilibrium and the linear map do not depend on the delay, so a
    chart over ``controller.delay`` linearises once per value of the other
    key, and polishes the eigenvalues of one delay from those of the last
    (Newton's method on det T(lambda), each certified as the dominant ones).
    A point whose set-up is refused (e.g. a gamma that makes u_f push) or
    that has no equilibrium gets no verdict, and its reason.
    """
    import os
    import threading
    import time
    from concurrent.futures import ThreadPoolExecutor

    limit = _time_limit(time_limit)
    source = Plant.of(plant).source
    sc, ctrl = resolve(scenario, controller)
    kind = ctrl.kind
    (xk, xv), (yk, yv) = check_chart(sc, kind, x, y)
    started = time.perf_counter()
    local = threading.local()

    def own_source():
        """This thread's copy of the plant source (None: the built-in plant)."""
        if source is None:
            return None
        mine = getattr(local, "source", None)
        if mine is None:
            mine = local.source = source.fresh()
        return mine

    delay_key = "controller.delay"
    if delay_key in (xk, yk):
        outer_key, outer = (yk, yv) if xk == delay_key else (xk, xv)
        delays = xv if xk == delay_key else yv
    else:
        outer_key, outer, delays = None, None, None
    ny, nx = len(yv), len(xv)
    found = np.zeros((ny, nx), dtype=bool)
    stable = np.zeros((ny, nx), dtype=bool)
    one_sided = np.zeros((ny, nx), dtype=bool)
    rho = np.full((ny, nx), np.nan)
    decay = np.full((ny, nx), np.nan)
    growth = np.full((ny, nx), np.nan)
    unstable = np.zeros((ny, nx), dtype=np.int64)
    reasons: dict = {}

    def put(iy, ix, res: StabilityResult | None, reason: str = ""):
        if res is None or not res.found:
            reasons[iy, ix] = reason or (res.reason if res is not None else "")
            return
        found[iy, ix] = True
        stable[iy, ix] = res.stable
        one_sided[iy, ix] = res.one_sided
        rho[iy, ix] = res.spectral_radius
        unstable[iy, ix] = res.unstable
        if res.decay_time_s is not None:
            decay[iy, ix] = res.decay_time_s
        if res.growth_time_s is not None:
            growth[iy, ix] = res.growth_time_s

    def where(i_outer, i_delay):
        if outer_key == xk:
            return i_delay, i_outer
        return i_outer, i_delay

    def row(i_outer):
        """One value of the other key: one analysis, every delay."""
        over = {outer_key: _override(sc, kind, outer_key, outer[i_outer])}
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                variant = sc.with_overrides(over, controller=kind)
                vc = variant.controller(kind)
                a = _analyse(variant, vc, own_source())
        except MusculoError as exc:
            for i in range(len(delays)):
                put(*where(i_outer, i), None, str(exc))
            return
        guesses = None
        for i in np.argsort(delays):
            try:
                D = _delay_samples(variant, vc, float(delays[i]))
                res = _result(a, D, guesses=guesses)
            except MusculoError as exc:
                put(*where(i_outer, i), None, str(exc))
                continue
            put(*where(i_outer, i), res)
            if res.found and res.delay_enters:
                guesses = res.eigenvalues

    def point(iy, ix):
        over = {xk: _override(sc, kind, xk, xv[ix]), yk: _override(sc, kind, yk, yv[iy])}
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                variant = sc.with_overrides(over, controller=kind)
                mine = own_source()
                put(iy, ix, stability(variant, kind, plant=Plant.of(mine)))
        except MusculoError as exc:
            put(iy, ix, None, str(exc))

    if outer_key is not None:
        jobs = [lambda i=i: row(i) for i in range(len(outer))]
    else:
        jobs = [lambda iy=iy, ix=ix: point(iy, ix) for iy in range(ny) for ix in range(nx)]
    threads = max(1, int(workers if workers is not None else min(2, os.cpu_count() or 1)))
    # time the first job (and a second, if the first may have compiled) before the others start
    done = 0
    fastest = math.inf
    while done < min(2, len(jobs)):
        t0 = time.perf_counter()
        jobs[done]()
        fastest = min(fastest, time.perf_counter() - t0)
        done += 1
        left = len(jobs) - done
        estimate = fastest * math.ceil(left / min(threads, max(left, 1)))
        if limit is None or estimate <= limit:
            break
        if done == 2:
            used = min(threads, left)
            raise ParameterError(
                f"this {nx} x {ny} chart would take about {estimate + time.perf_counter() - started:.3g} s "
                f"({len(jobs)} {'rows' if outer_key is not None else 'points'} of {fastest:.3g} s each, "
                f"measured, on {used} thread{'s' if used > 1 else ''}), more than the limit of {limit:g} s; "
                "give fewer values, or a longer time limit",
                field="time_limit",
            )
    with ThreadPoolExecutor(max_workers=threads) as pool:
        list(pool.map(lambda job: job(), jobs[done:]))
    own = (_own(sc, kind, xk), _own(sc, kind, yk))
    return StabilityChart(
        scenario=sc.name,
        controller=kind,
        x_key=xk,
        y_key=yk,
        x=xv,
        y=yv,
        found=found,
        stable=stable,
        spectral_radius=rho,
        decay_time_s=decay,
        growth_time_s=growth,
        unstable=unstable,
        one_sided=one_sided,
        reasons=reasons,
        own=None if None in own else (own[0], own[1]),
        plant=source.describe()["plant"] if source is not None else "builtin",
        model=source.describe()["model"] if source is not None else "",
        elapsed_s=time.perf_counter() - started,
    )


def _time_limit(value) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise ParameterError(f"must be a number of s > 0, or None, got {value!r}", field="time_limit")
    return float(value)


def check_chart(scenario: Scenario, kind: str, x, y) -> tuple[tuple[str, np.ndarray], tuple[str, np.ndarray]]:
    """The two axes of a chart, checked: sizes, finite values, two different keys, and every value overrides.

    Every value of each axis (with the other axis at its first) must make a
    scenario, so an unknown key or a value a run would refuse (a negative
    delay, one that is not a whole number of periods; a camera period or
    noise, :func:`check_plain_camera`) is reported at once, before anything
    is computed.
    """
    axes = []
    for name, (key, values) in (("x", x), ("y", y)):
        vals = np.asarray(values, dtype=np.float64).ravel()
        if not 1 <= vals.size <= MAX_CHART_AXIS or not np.all(np.isfinite(vals)):
            raise ParameterError(f"give 1 to {MAX_CHART_AXIS} finite values for {key!r}", field=name)
        axes.append((str(key), vals))
    (xk, xv), (yk, yv) = axes
    if xk == yk:
        raise ParameterError(f"both axes override {xk!r}", field="y")
    for key, vals, other, first in ((xk, xv, yk, yv[0]), (yk, yv, xk, xv[0])):
        for v in vals:
            over = {key: _override(scenario, kind, key, v), other: _override(scenario, kind, other, first)}
            variant = scenario.with_overrides(over, controller=kind)
            check_plain_camera(variant, variant.controller(kind))
    return (xk, xv), (yk, yv)


def _delay_samples(scenario: Scenario, controller: ControllerConfig, delay: float) -> int:
    """The delay in samples (whole periods, refused otherwise), as a run would take it."""
    c = dataclasses.replace(controller, delay=delay)
    return c.delay_samples(scenario.sim.control_period)
