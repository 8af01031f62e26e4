"""The closed loop as two maps over one control period: what the stability analysis linearises.

The compiled loop (:func:`musculo.sim._loop.closed_loop`) does three
things at control sample k (SPEC sec. 6):

* the controller sees the view of sample k - D (the camera's delay line;
  before t = T it sees sample 0) and the error integral z_k, and computes
  the tensions; with Hill-type muscles they become commands at the
  current (undelayed) muscle lengths and velocities (SPEC sec. 4b);
* the integral takes its left-sum step z_{k+1} = z_k + Ts (x_{k-D} - x_d);
* the plant is integrated over one period with the output held.

This module writes those steps as functions of a state vector, so that an
analysis can differentiate them, and builds them ONLY from the compiled
functions the kernel calls, in the order it calls them (no second model of
the arm):

* :meth:`BuiltinLoop.period_map` (compiled: :func:`_period_ideal`,
  :func:`_period_hill`): one period of the plant from a state with the
  output held, all substeps, exactly as the kernel integrates it; the
  state is (theta1, theta2, dtheta1, dtheta2) and, with Hill-type
  muscles, the m activations after them;
* :meth:`BuiltinLoop.control` (compiled: :func:`_control_ideal`,
  :func:`_control_hill`): what the controller sends at a sample from the
  delayed state, the integral and the current state: the tensions (N) for
  ideal muscles, the commands in [0, 1] for Hill-type ones; also the
  desired tensions, v, the pull-only clips and the delayed end-point error
  the integral sums;
* :meth:`PreparedLoop.iterate` (compiled: :func:`_iterate`): the kernel's
  recursion from any history of D + 1 states and any integral (the kernel
  itself always starts at rest at x0 with z = 0), for checking a
  linearisation against the nonlinear loop.

Ideal and Hill-type muscles have separate compiled functions, so that
analysing the paper's ideal arm compiles no Hill code.

:class:`LoopMaps` is the interface an analysis reads (the period map, the
control law, the state's layout). :class:`PreparedLoop` holds what every
plant's loop of one prepared run shares (the layout, the rest state, the
demand); :class:`BuiltinLoop` implements the rest for the built-in arm, and
:class:`musculo.mujoco.plant_maps.MujocoLoop` for a MuJoCo model, with a period
map made of ``mj_step`` calls and the same control law on the model's own
measurement (:func:`control_at_view` is the part both share).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .._jit import jit
from ..errors import ParameterError

# The compiled pieces of the kernel, in one place.
from ..physics._dynamics import geometry, rk4_step_at
from ..physics._hill import (
    N_HILL,
    N_WORK,
    TAU_ACT,
    TAU_DEACT,
    W_ACT,
    W_CMD,
    complete,
    hill_sample,
    hill_state,
    hill_step,
)
from ..physics._kinematics import end_point_at, jacobian_at
from ..physics.kinematics import end_point, inverse_kinematics
from ._control_law import believed_jhat, control_law, view
from .prepare import PreparedRun
from .record import HILL

__all__ = ["BuiltinLoop", "LoopMaps", "PreparedLoop", "builtin_loop", "control_at_view"]

#: Columns of the control maps' ``info`` rows: v, pull-only clips,
#: the delayed end-point error (m) the integral sums.
C_V, C_CLIPS, C_EX, C_EY = range(4)
N_CONTROL = 4
#: u_f is raised by this (N) to read the demand below zero through the same control law.
DEMAND_SHIFT = 1e4


# --------------------------------------------------------------------------
# compiled
# --------------------------------------------------------------------------


@jit
def _period_ideal(s, arm, sites, states, inputs, out):
    """One control period of the plant with ideal muscles for each row: ``out[r]`` from ``states[r]``.

    ``states`` (R, 4): theta (rad), dtheta (rad/s); ``inputs`` (R, m): the
    tensions held (N). ``s.substeps`` RK4 steps of ``s.period / s.substeps``
    s each, the geometry at each step's start computed by the same function
    as in the kernel.
    """
    m = sites.shape[0]
    q = np.empty(m)
    W = np.empty((2, m))
    x = np.empty(4)
    substeps = s.substeps
    dt = s.period / substeps
    for r in range(states.shape[0]):
        for i in range(4):
            x[i] = states[r, i]
        a = inputs[r]
        for _ in range(substeps):
            trig = geometry(arm, sites, x[0], x[1], q, W)
            rk4_step_at(arm, sites, a, x, dt, q, W, trig)
        for i in range(4):
            out[r, i] = x[i]


@jit
def _period_hill(s, arm, sites, hill, states, inputs, out):
    """:func:`_period_ideal` with Hill-type muscles: states (R, 4 + m) end with the activations.

    ``inputs`` are the commands in [0, 1]. The first stage of every step is
    :func:`musculo.physics.hill.hill_state`, which computes what the
    kernel's :func:`musculo.physics.hill.hill_sample` leaves for the first
    step of a period (the same expressions on the same numbers).
    """
    m = sites.shape[0]
    q = np.empty(m)
    W = np.empty((2, m))
    x = np.empty(4)
    work = np.zeros((m, N_WORK))
    substeps = s.substeps
    dt = s.period / substeps
    for r in range(states.shape[0]):
        for i in range(4):
            x[i] = states[r, i]
        for j in range(m):
            work[j, W_CMD] = inputs[r, j]
            work[j, W_ACT] = states[r, 4 + j]
        for _ in range(substeps):
            trig = geometry(arm, sites, x[0], x[1], q, W)
            hill_state(hill, q, W, x[2], x[3], work)
            hill_step(arm, sites, hill, x, dt, q, W, trig, work)
        for i in range(4):
            out[r, i] = x[i]
        for j in range(m):
            out[r, 4 + j] = work[j, W_ACT]


@jit(inline="always")
def control_at_view(s, uf, arm_hat, sites_hat, seen, xm, Jm, q, W, Jhat, z, desired):
    """The control law on the view of a measured state: tensions into ``desired``, ``z`` stepped in place.

    ``seen`` (th1, th2, dth1, dth2, ...) is the state the camera saw and
    ``xm``, ``Jm``, ``W`` the plant's measurement there (end point, its
    Jacobian, moment arms); :func:`musculo.sim._control_law.view` and, for
    believed kinematics, :func:`~musculo.sim._control_law.believed_jhat`
    (``q``, ``W``, ``Jm`` are then overwritten), then
    :func:`~musculo.sim._control_law.control_law`, as the kernel's
    controller sample takes them. Every plant's control map calls this
    (the built-in :func:`_tensions`, MuJoCo's in :mod:`musculo.mujoco.plant_maps`).
    Returns (v, clips, ex, ey).
    """
    ex, ey, vx, vy = view(s, xm, Jm, W, seen[2], seen[3], Jhat)
    if s.believed:
        believed_jhat(arm_hat, sites_hat, seen[0], seen[1], q, W, Jm, Jhat)
    v, clips = control_law(s, uf, Jhat, ex, ey, vx, vy, z, desired)
    return v, clips, ex, ey


@jit
def _tensions(s, arm, sites, uf, arm_hat, sites_hat, delayed, z, desired):
    """The controller's tensions (N) from the delayed state and the integral ``z``, stepped in place.

    The camera's view of ``delayed`` is computed as the kernel computes it
    at that sample (its :func:`musculo.physics.dynamics.geometry`,
    end point, Jacobian), then :func:`control_at_view`. Returns (v, clips, ex, ey).
    """
    m = sites.shape[0]
    q = np.empty(m)
    W = np.empty((2, m))
    Jm = np.empty((2, 2))
    Jhat = np.zeros((m, 2))
    xm = np.empty(2)
    if s.feedback:
        c1, s1, _, _, c12, s12 = geometry(arm, sites, delayed[0], delayed[1], q, W)
        end_point_at(arm, c1, s1, c12, s12, xm)
        jacobian_at(arm, c1, s1, c12, s12, Jm)
        return control_at_view(s, uf, arm_hat, sites_hat, delayed, xm, Jm, q, W, Jhat, z, desired)
    v, clips = control_law(s, uf, Jhat, 0.0, 0.0, 0.0, 0.0, z, desired)
    return v, clips, 0.0, 0.0


@jit
def commands_rows(s, arm, sites, hill, desired, current, work, rec):
    """Hill-type muscles: the commands for ``desired`` tensions at the current state, into work[:, W_CMD].

    :func:`musculo.physics.hill.hill_sample` at the current muscle lengths
    and velocities, as the kernel calls it (not on the first sample).
    """
    m = sites.shape[0]
    q = np.empty(m)
    W = np.empty((2, m))
    geometry(arm, sites, current[0], current[1], q, W)
    for j in range(m):
        work[j, W_ACT] = current[4 + j]
    hill_sample(
        hill,
        s.activation,
        False,
        desired,
        q,
        W,
        current[2],
        current[3],
        work[:, W_CMD],
        work[:, W_ACT],
        rec,
        rec,
        rec,
        0,
        work,
    )


@jit
def _control_ideal(s, arm, sites, uf, arm_hat, sites_hat, delayed, z, out, info):
    """What the controller sends at a sample, for each row r, with ideal muscles: the tensions (N).

    ``delayed`` (R, n): the state of sample k - D; ``z`` (R, 2): the error
    integral z_k (m s), left as it is. Writes ``out`` (R, m), the tensions
    after the limit and pull-only rule, and ``info`` (R, N_CONTROL): v,
    pull-only clips, and the delayed error (ex, ey) in m, by which the
    integral steps (z_{k+1} = z_k + Ts e).
    """
    zz = np.empty(2)
    for r in range(delayed.shape[0]):
        zz[0] = z[r, 0]
        zz[1] = z[r, 1]
        v, clips, ex, ey = _tensions(s, arm, sites, uf, arm_hat, sites_hat, delayed[r], zz, out[r])
        info[r, C_V] = v
        info[r, C_CLIPS] = clips
        info[r, C_EX] = ex
        info[r, C_EY] = ey


@jit
def _control_hill(s, arm, sites, uf, arm_hat, sites_hat, hill, delayed, z, current, out, desired, info):
    """:func:`_control_ideal` with Hill-type muscles: ``out`` holds the commands, ``desired`` the tensions.

    ``current`` (R, n) is the state of sample k, whose muscle lengths and
    velocities turn the tensions into commands (:func:`commands_rows`).
    """
    m = sites.shape[0]
    work = np.zeros((m, N_WORK))
    rec = np.empty((1, m))
    zz = np.empty(2)
    for r in range(delayed.shape[0]):
        zz[0] = z[r, 0]
        zz[1] = z[r, 1]
        v, clips, ex, ey = _tensions(s, arm, sites, uf, arm_hat, sites_hat, delayed[r], zz, desired[r])
        commands_rows(s, arm, sites, hill, desired[r], current[r], work, rec)
        for j in range(m):
            out[r, j] = work[j, W_CMD]
        info[r, C_V] = v
        info[r, C_CLIPS] = clips
        info[r, C_EX] = ex
        info[r, C_EY] = ey


@jit
def _iterate(s, arm, sites, uf, arm_hat, sites_hat, hill, history, z0, states, zs):
    """The kernel's recursion from a given past: fills ``states`` (K, n), ``zs`` (K, 2); returns the rows.

    ``history`` (D + 1, n) holds the states of samples -D ... 0, oldest
    first (D = ``s.delay_samples``), ``z0`` the integral at sample 0. At
    sample k the controller sees the state of sample k - D and z_k
    (:func:`_tensions`, which steps z as the kernel does; with Hill-type
    muscles :func:`commands_rows` at the state of sample k), then one period of
    the plant gives sample k + 1. Stops early if the state is no longer finite.
    """
    n = history.shape[1]
    m = sites.shape[0]
    slots = history.shape[0]
    line = history.copy()  # entry k mod (D + 1) holds sample k - D until sample k + 1 replaces it
    work = np.zeros((m, N_WORK))
    rec = np.empty((1, m))
    a = np.empty(m)
    z = z0.copy()
    u = np.empty((1, m))
    cur = np.empty((1, n))
    nxt = np.empty((1, n))
    hill_model = s.muscle_model == HILL
    for i in range(n):
        cur[0, i] = history[slots - 1, i]
    for k in range(states.shape[0]):
        for i in range(n):
            states[k, i] = cur[0, i]
        zs[k, 0] = z[0]
        zs[k, 1] = z[1]
        put = k % slots
        _tensions(s, arm, sites, uf, arm_hat, sites_hat, line[put], z, a)
        if hill_model:
            commands_rows(s, arm, sites, hill, a, cur[0], work, rec)
            for j in range(m):
                u[0, j] = work[j, W_CMD]
            _period_hill(s, arm, sites, hill, cur, u, nxt)
        else:
            for j in range(m):
                u[0, j] = a[j]
            _period_ideal(s, arm, sites, cur, u, nxt)
        finite = True
        for i in range(n):
            line[put, i] = nxt[0, i]  # sample k + 1, seen at sample k + 1 + D
            cur[0, i] = nxt[0, i]
            finite = finite and math.isfinite(nxt[0, i])
        if not finite:
            return k + 1
    return states.shape[0]


# --------------------------------------------------------------------------
# the interface
# --------------------------------------------------------------------------


class LoopMaps(Protocol):
    """A sampled, delayed loop as maps over one control period: what stability analysis reads.

    A plant supplies this and the analysis (:mod:`musculo.analysis.stability`:
    :func:`~musculo.analysis.stability.loop_equilibrium`,
    :func:`~musculo.analysis.stability.linearise`) finds the equilibrium and
    linearises by central differences of these maps alone. The built-in
    arm's is :class:`BuiltinLoop`. A MuJoCo plant's
    (:class:`musculo.mujoco.plant_maps.MujocoLoop`) supplies ``period_map``
    from ``mj_step`` (its substeps, the output held, the activations in its
    ``act``), ``control`` from the same compiled control law on the model's
    own view (end-point site, tendon moment arms), and ``sides`` by changing
    its muscles' activation time constants as :meth:`BuiltinLoop.sides` does.

    Attributes
    ----------
    n_state : int
        Length n of the state: (theta1, theta2, dtheta1, dtheta2) in rad and
        rad/s, then any activation states.
    n_input : int
        Length m of the output the plant holds for a period.
    period : float
        Control period Ts, s.
    delay_samples : int
        D = T / Ts.
    feedback : bool
        The delayed view enters the control law (else D plays no part).
    integral : (2,) bool
        Which components of the integral feed back (Ki > 0, with feedback).
    state_scale : (n,) array
        A typical size of each state coordinate (rad, rad/s, 1): finite
        differences take steps relative to it.
    input_scale : (m,) array
        The same for the output (N, or 1 for commands).
    names : tuple of str
        One name per muscle.
    saturation : int
        The output limit's rule, a :class:`~musculo.sim.record.Saturation` code.
    alpha_max : float
        The tension limit, N (inf without one).
    commands : bool
        The output is muscle commands in [0, 1] (Hill-type muscles), not tensions.
    """

    n_state: int
    n_input: int
    period: float
    delay_samples: int
    feedback: bool
    integral: np.ndarray
    state_scale: np.ndarray
    input_scale: np.ndarray
    names: tuple[str, ...]
    saturation: int
    alpha_max: float
    commands: bool

    def period_map(self, states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """One period of the plant for each row of ``states`` (R, n) with ``inputs`` (R, m) held."""
        ...

    def control(
        self, delayed: np.ndarray, z: np.ndarray, current: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(output (R, m), desired tensions (R, m) in N, info (R, 4): v, clips, ex, ey)."""
        ...

    def demand(self, state: np.ndarray, z: np.ndarray) -> np.ndarray:
        """alpha_bar = u_f + u_b (m,) in N before the limit and pull-only, seen at ``state`` with ``z``."""
        ...

    def rest_state(self, theta, inputs) -> np.ndarray:
        """The state at rest at posture ``theta`` (rad) whose activations hold ``inputs``."""
        ...

    def start(self) -> np.ndarray:
        """The posture (rad) the equilibrium search starts from: the target's."""
        ...

    def end_point(self, theta) -> np.ndarray:
        """The end point (m) at posture ``theta`` (rad)."""
        ...

    def sides(self, state: np.ndarray) -> dict[str, LoopMaps]:
        """The loop's smooth one-sided variants at a rest ``state``: ``{"": self}`` where it is smooth."""
        ...

    def kinks(self, state: np.ndarray) -> tuple[str, ...]:
        """Why the plant itself is not smooth at a rest ``state`` (one sentence each), beyond the limits
        the control law's stencil finds and the kinks :meth:`sides` resolves; () where it is."""
        ...


@dataclass(frozen=True, eq=False)
class PreparedLoop:
    """What every plant's :class:`LoopMaps` of one prepared run shares: the layout, the rest, the demand.

    A plant's loop (:class:`BuiltinLoop`, the MuJoCo plant's
    :class:`musculo.mujoco.plant_maps.MujocoLoop`) adds its compiled
    steps (``_period``, ``_control``, ``_recursion``: the arrays' shapes and
    checks of :meth:`period_map`, :meth:`control` and :meth:`iterate` are
    here), ``start``, ``end_point`` and ``sides``.

    Attributes
    ----------
    run : the :class:`~musculo.sim.prepare.PreparedRun` whose settings,
        arm, sites, u_f and Hill parameters every map reads.
    hill : (m, N_PACKED) array
        The Hill parameters the period map and the commands use; default
        the run's own (an analysis may pass a variant, e.g. with one
        activation time constant for both directions).
    """

    run: PreparedRun
    hill: np.ndarray | None = None
    n_state: int = field(init=False)
    n_input: int = field(init=False)
    period: float = field(init=False)
    delay_samples: int = field(init=False)
    feedback: bool = field(init=False)
    integral: np.ndarray = field(init=False)
    state_scale: np.ndarray = field(init=False)
    input_scale: np.ndarray = field(init=False)
    names: tuple[str, ...] = field(init=False)
    saturation: int = field(init=False)
    alpha_max: float = field(init=False)
    commands: bool = field(init=False)

    def __post_init__(self):
        set_ = object.__setattr__
        run = self.run
        m = run.n_muscles
        s = run.settings
        if self.hill is None:
            set_(self, "hill", run.hill)
        set_(self, "n_state", 4 + (m if run.is_hill else 0))
        set_(self, "n_input", m)
        set_(self, "period", float(s["period"]))
        set_(self, "delay_samples", int(s["delay_samples"]))
        set_(self, "feedback", bool(s["feedback"]))
        set_(self, "integral", np.asarray(s["ki"]) > 0.0 if self.feedback else np.zeros(2, dtype=bool))
        # Hill-type muscles: smaller steps for the speeds and activations, whose curves have a kink in
        # their second derivative at rest (the force-velocity curve at V = 0; the activation's time
        # constant switches with the sign of ctrl - act), which a step h turns into an error of order h
        fine = 1e-2 if run.is_hill else 1.0
        set_(self, "state_scale", np.concatenate([np.ones(2), np.full(self.n_state - 2, fine)]))
        scale = 1e-2 if run.is_hill else max(1.0, float(np.abs(run.uf).max()))
        set_(self, "input_scale", np.full(m, scale))
        names = run.scenario.muscles.names if run.plant is None else tuple(run.plant.muscle_names)
        set_(self, "names", names)
        set_(self, "saturation", int(s["saturation"]))
        set_(self, "alpha_max", float(s["alpha_max"]))
        set_(self, "commands", bool(run.is_hill))

    @property
    def is_hill(self) -> bool:
        return self.run.is_hill

    def rest_state(self, theta, inputs) -> np.ndarray:
        state = np.zeros(self.n_state)
        state[:2] = theta
        if self.is_hill:
            state[4:] = inputs  # at rest each activation equals its command
        return state

    def kinks(self, state) -> tuple[str, ...]:
        """The built-in arm is smooth at rest (its Hill activation's switch is :meth:`sides`'): ()."""
        return ()

    # -- the maps: the shape of their arrays here, the plant's compiled steps in _period, _control and
    # _recursion

    def period_map(self, states, inputs) -> np.ndarray:
        """One period of the plant for each row of ``states`` (R, n) with ``inputs`` (R, m) held."""
        states = np.ascontiguousarray(np.atleast_2d(states), dtype=np.float64)
        inputs = np.ascontiguousarray(np.atleast_2d(inputs), dtype=np.float64)
        out = np.empty_like(states)
        self._period(states, inputs, out)
        return out

    def control(self, delayed, z, current):
        """(output (R, m), desired tensions (R, m) in N, info (R, 4): v, clips, ex, ey) for each row
        of ``delayed`` (R, n), the integral ``z`` (2,) or (R, 2) and the state ``current`` of the sample."""
        delayed = np.ascontiguousarray(np.atleast_2d(delayed), dtype=np.float64)
        R, m = delayed.shape[0], self.n_input
        z = np.ascontiguousarray(np.broadcast_to(z, (R, 2)), dtype=np.float64)
        current = np.ascontiguousarray(np.broadcast_to(current, delayed.shape), dtype=np.float64)
        out = np.empty((R, m))
        desired = np.empty((R, m))
        info = np.empty((R, N_CONTROL))
        self._control(delayed, z, current, out, desired, info)
        return out, desired, info

    def iterate(self, history, z0, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """The loop's recursion for ``steps`` samples from ``history``, oldest first, and ``z0``.

        Parameters
        ----------
        history : (D + 1, n) array
            The states of samples -D ... 0 (rad, rad/s, activations).
        z0 : (2,) array
            The error integral at sample 0, m s.
        steps : int
            How many samples to return.

        Returns
        -------
        (states (K, n), integrals (K, 2))
            K <= ``steps`` (shorter if the state stopped being finite, or
            the plant reported a bad state); row 0 is the last row of
            ``history``.

        Raises
        ------
        ParameterError
            For a ``history`` of another shape (a ValueError too).
        """
        history = np.ascontiguousarray(history, dtype=np.float64)
        if history.shape != (self.delay_samples + 1, self.n_state):
            raise ParameterError(
                f"must be ({self.delay_samples + 1}, {self.n_state}), got {history.shape}", field="history"
            )
        states = np.empty((int(steps), self.n_state))
        zs = np.empty((int(steps), 2))
        k = self._recursion(history, np.asarray(z0, dtype=np.float64).copy(), states, zs)
        return states[:k], zs[:k]

    def _period(self, states, inputs, out) -> None:
        """The plant's compiled period map: ``out[r]`` one period after ``states[r]``, ``inputs[r]`` held."""
        raise NotImplementedError

    def _control(self, delayed, z, current, out, desired, info) -> None:
        """The plant's compiled control map into ``out``, ``desired`` and ``info`` (``z`` left as it is)."""
        raise NotImplementedError

    def _recursion(self, history, z, states, zs) -> int:
        """The plant's compiled recursion: fills ``states`` and ``zs`` from ``history`` and ``z``
        (stepped in place); returns the rows filled."""
        raise NotImplementedError

    def demand(self, state, z) -> np.ndarray:
        """alpha_bar (N) from the same control law with the limit off and u_f raised by a constant.

        With no tension below zero nothing is clipped, and alpha_bar is
        affine in u_f: the constant (:data:`DEMAND_SHIFT`) is taken off again
        (rounding about 1e-12 N).
        """
        run = self.run
        s = run.settings.copy()
        s["saturation"] = 0
        s["alpha_max"] = math.inf
        s["muscle_model"] = 0
        shifted = dataclasses.replace(run, settings=s, uf=run.uf + DEMAND_SHIFT)
        x = np.asarray(state, dtype=np.float64)[None, :4]
        out, _, _ = dataclasses.replace(self, run=shifted).control(x, z, x)
        return out[0] - DEMAND_SHIFT


@dataclass(frozen=True, eq=False)
class BuiltinLoop(PreparedLoop):
    """:class:`LoopMaps` of the built-in arm: the compiled pieces of the kernel, for one prepared run.

    Attributes
    ----------
    run, hill : as for :class:`PreparedLoop`.
    """

    def _period(self, states, inputs, out) -> None:
        r = self.run
        if self.is_hill:
            _period_hill(r.settings, r.arm, r.sites, self.hill, states, inputs, out)
        else:
            _period_ideal(r.settings, r.arm, r.sites, states, inputs, out)

    def _control(self, delayed, z, current, out, desired, info) -> None:
        r = self.run
        args = (r.settings, r.arm, r.sites, r.uf, r.arm_hat, r.sites_hat)
        if self.is_hill:
            _control_hill(*args, self.hill, delayed, z, current, out, desired, info)
        else:
            _control_ideal(*args, delayed, z, out, info)
            desired[:] = out

    def start(self) -> np.ndarray:
        sc = self.run.scenario
        return inverse_kinematics(sc.arm, sc.task.xd, name="task.xd")

    def end_point(self, theta) -> np.ndarray:
        return end_point(self.run.scenario.arm, theta)

    def sides(self, state) -> dict[str, BuiltinLoop]:
        """Ideal muscles: ``{"": self}``. Hill-type: the loop with one activation slope per muscle at rest.

        At rest act = ctrl, where the rate's slope is 1 / (tau_act (0.5 +
        1.5 act)) for a rising command and (0.5 + 1.5 act) / tau_deact for a
        falling one (SPEC sec. 4b): the loop is not differentiable there.
        "activating" gives the falling direction the rising slope at this
        activation (tau_deact -> tau_act (0.5 + 1.5 act)^2), "deactivating"
        the other way round; every other equation is the kernel's.
        """
        if not self.is_hill:
            return {"": self}
        p = np.array(self.hill[:, :N_HILL])
        act = np.clip(np.asarray(state, dtype=np.float64)[4:], 0.0, 1.0)
        scale = 0.5 + 1.5 * act
        rising = p.copy()
        rising[:, TAU_DEACT] = p[:, TAU_ACT] * scale**2
        falling = p.copy()
        falling[:, TAU_ACT] = p[:, TAU_DEACT] / scale**2
        return {
            "activating": BuiltinLoop(self.run, complete(rising)),
            "deactivating": BuiltinLoop(self.run, complete(falling)),
        }

    def _recursion(self, history, z, states, zs) -> int:
        r = self.run
        return _iterate(
            r.settings, r.arm, r.sites, r.uf, r.arm_hat, r.sites_hat, self.hill, history, z, states, zs
        )


def builtin_loop(run: PreparedRun, hill: np.ndarray | None = None) -> BuiltinLoop:
    """The :class:`BuiltinLoop` of a prepared run (optionally with other Hill parameters)."""
    return BuiltinLoop(run, hill)
