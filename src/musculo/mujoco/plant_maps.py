"""The closed loop with MuJoCo as the plant, as the two maps over one control period stability reads.

:mod:`musculo.sim.loop_maps` writes the sampled, delayed loop as a period map
and a control law over a state vector (:class:`~musculo.sim.loop_maps.LoopMaps`),
so that :mod:`musculo.analysis.stability` can find its equilibrium and
differentiate it. :class:`MujocoLoop` is that interface for a MuJoCo model
(the scenario's arm exported, or a user's), built ONLY from the MuJoCo
plant's own compiled steps (:mod:`musculo.mujoco._plant_steps`), which the
simulation runs:

* :meth:`MujocoLoop.period_map` (:func:`_period`): the state (theta,
  dtheta and, with muscle actuators, the activations) is written into an
  ``MjData`` (``qpos``, ``qvel``, ``act``), then the plant's
  :func:`~musculo.sim._loop.advance` writes ``ctrl`` (tensions times
  ``ctrl_per_newton`` for motors, the commands for muscles), calls
  ``mj_step`` ``substeps`` times and reads the state back, as in a run;
* :meth:`MujocoLoop.control` (:func:`_control`): the plant's
  :func:`~musculo.sim._loop.observe` at the delayed state (for a user's
  model MuJoCo's end-point site projected onto the plane of motion, its
  Jacobian, the tendons' lengths and moment arms; for the exported arm
  musculo's geometry at that posture, as in a run), then the control law
  (:func:`musculo.sim.loop_maps.control_at_view`, the built-in loop's too);
  with muscles the plant's :func:`~musculo.sim._loop.muscle_sample` at the
  current state turns the tensions into commands;
* :meth:`MujocoLoop.iterate` (:func:`_iterate`): the recursion of those two
  from any history and integral, to check the linearisation against the
  nonlinear loop.

What carries memory between periods. A period starts from ``qpos``,
``qvel`` and ``act`` alone: :class:`MujocoLoop` refuses a model whose
physics state has more (MuJoCo's ``mjSTATE_FULLPHYSICS`` minus the time:
actuator or sensor history, plugin state, plasticity) and a model that may
put a tree to sleep at rest (``mjENBL_SLEEP``). ``time`` advances but
enters no force of a model without plugins or callbacks. The constraint
solver's warm start (``qacc_warmstart``) is read only when constraints act
(contacts, joint limits at their range, equality constraints); each period
of the maps starts from the same (zero) warm start, so every row of a
finite-difference stencil is a function of its state and output alone, and
a rest where constraints act is reported (:meth:`MujocoLoop.kinks`: the
map has a kink there). ``ctrl`` is written every period; ``qfrc_applied``,
``xfrc_applied`` and mocap bodies are never touched by the loop.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections import namedtuple
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._jit import jit
from ..errors import PlantError
from ..physics._hill import N_WORK, W_CMD
from ..physics.kinematics import end_point, inverse_kinematics
from ..sim._control_law import control_law
from ..sim._loop import advance, muscle_sample, observe
from ..sim.loop_maps import C_CLIPS, C_EX, C_EY, C_V, PreparedLoop, control_at_view
from ..sim.prepare import PreparedRun
from ..sim.record import HILL

__all__ = ["MujocoLoop", "mujoco_loop"]

# --------------------------------------------------------------------------
# compiled
# --------------------------------------------------------------------------

#: Scratch of one row of the maps: the geometry at a sample (q, W, xm, Jm, Jhat), the state handed to
#: the plant's steps, records the steps write a row of (x, dx; alpha, ctrl, act), the Hill work array,
#: its commands ``u`` (a column of ``work``) and activations, the output held.
_Scratch = namedtuple(
    "_Scratch",
    ["q", "W", "xm", "Jm", "Jhat", "state", "x_rec", "dx_rec", "work", "u", "act", "rec", "alpha"],
)
#: The record row the steps write (a sample after the first: activations are not reset to commands).
_ROW = 1


@jit
def _scratch(m):
    work = np.zeros((m, N_WORK))
    return _Scratch(
        np.empty(m),
        np.empty((2, m)),
        np.empty(2),
        np.empty((2, 2)),
        np.zeros((m, 2)),
        np.empty(4),
        np.zeros((2, 2)),
        np.zeros((2, 2)),
        work,
        work[:, W_CMD],
        np.empty(m),
        np.zeros((2, m)),
        np.empty(m),
    )


@jit(inline="always")
def _pose(plant, row, state):
    """Write the posture and speeds of ``row`` into the plant's data and ``state``."""
    for i in range(2):
        plant.qpos[i] = row[i]
        plant.qvel[i] = row[2 + i]
        state[i] = row[i]
        state[2 + i] = row[2 + i]


@jit(inline="always")
def _period_row(inputs, plant, warmstart, row, output, out, c):
    """One control period of the plant from state ``row`` with ``output`` held; the next state into ``out``.

    Returns False (``out`` NaN) if MuJoCo reported a bad state or control.
    """
    s, arm, sites, uf, arm_hat, sites_hat, hill = inputs
    q, W, xm, Jm, Jhat, state, x_rec, dx_rec, work, u, act, rec, alpha = c
    m = uf.shape[0]
    n = row.shape[0]
    _pose(plant, row, state)
    for j in range(n - 4):
        plant.act[j] = row[4 + j]
    for i in range(warmstart.shape[0]):
        warmstart[i] = 0.0
    for j in range(m):
        alpha[j] = output[j]
        work[j, W_CMD] = output[j]
    trig = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # the MuJoCo plant's advance reads no geometry
    ok = advance(plant, s, arm, sites, hill, alpha, state, q, W, trig, work)
    for i in range(4):
        out[i] = state[i] if ok else math.nan
    for j in range(n - 4):
        out[4 + j] = plant.act[j] if ok else math.nan
    return ok


@jit(inline="always")
def _control_row(inputs, plant, delayed, z, current, output, desired, c):
    """What the controller sends at a sample from the delayed state, the integral ``z`` (stepped in place)
    and the current state; returns (v, clips, ex, ey).

    ``desired`` gets the tensions (N), ``output`` what the plant holds: the
    tensions, or with muscles the commands at the current state.
    """
    s, arm, sites, uf, arm_hat, sites_hat, hill = inputs
    q, W, xm, Jm, Jhat, state, x_rec, dx_rec, work, u, act, rec, alpha = c
    m = uf.shape[0]
    if s.feedback:
        _pose(plant, delayed, state)
        observe(plant, s, arm, sites, state, _ROW, q, W, xm, Jm, x_rec, dx_rec)
        v, clips, ex, ey = control_at_view(s, uf, arm_hat, sites_hat, state, xm, Jm, q, W, Jhat, z, desired)
    else:
        v, clips = control_law(s, uf, Jhat, 0.0, 0.0, 0.0, 0.0, z, desired)
        ex = ey = 0.0
    if s.muscle_model == HILL:
        _pose(plant, current, state)
        observe(plant, s, arm, sites, state, _ROW, q, W, xm, Jm, x_rec, dx_rec)
        for j in range(m):
            act[j] = current[4 + j]
        muscle_sample(plant, s, hill, _ROW, desired, q, W, state, u, act, rec, rec, rec, work)
        for j in range(m):
            output[j] = u[j]
    else:
        for j in range(m):
            output[j] = desired[j]
    return v, clips, ex, ey


@jit
def _period(inputs, plant, warmstart, states, outputs, out):
    """:func:`_period_row` for each row: ``out[r]``, one period after ``states[r]``, ``outputs[r]`` held."""
    c = _scratch(inputs.uf.shape[0])
    for r in range(states.shape[0]):
        _period_row(inputs, plant, warmstart, states[r], outputs[r], out[r], c)


@jit
def _control(inputs, plant, delayed, z, current, out, desired, info):
    """:func:`_control_row` for each row r (``z[r]`` left as it is); ``info[r]``: v, clips, ex, ey."""
    c = _scratch(inputs.uf.shape[0])
    zz = np.empty(2)
    for r in range(delayed.shape[0]):
        zz[0] = z[r, 0]
        zz[1] = z[r, 1]
        v, clips, ex, ey = _control_row(inputs, plant, delayed[r], zz, current[r], out[r], desired[r], c)
        info[r, C_V] = v
        info[r, C_CLIPS] = clips
        info[r, C_EX] = ex
        info[r, C_EY] = ey


@jit
def _iterate(inputs, plant, warmstart, history, z0, states, zs):
    """The loop's recursion from a given past, as :func:`musculo.sim.loop_maps._iterate` on the built-in arm.

    ``history`` (D + 1, n) holds the states of samples -D ... 0, oldest
    first, ``z0`` the integral at sample 0; fills ``states`` (K, n) and
    ``zs`` (K, 2) and returns the rows (fewer if the state stopped being
    finite or MuJoCo reported a bad state).
    """
    n = history.shape[1]
    m = inputs.uf.shape[0]
    slots = history.shape[0]
    line = history.copy()  # entry k mod (D + 1) holds sample k - D until sample k + 1 replaces it
    c = _scratch(m)
    z = z0.copy()
    u = np.empty(m)
    desired = np.empty(m)
    cur = history[slots - 1].copy()
    nxt = np.empty(n)
    for k in range(states.shape[0]):
        for i in range(n):
            states[k, i] = cur[i]
        zs[k, 0] = z[0]
        zs[k, 1] = z[1]
        put = k % slots
        _control_row(inputs, plant, line[put], z, cur, u, desired, c)
        _period_row(inputs, plant, warmstart, cur, u, nxt, c)
        finite = True
        for i in range(n):
            line[put, i] = nxt[i]  # sample k + 1, seen at sample k + 1 + D
            cur[i] = nxt[i]
            finite = finite and math.isfinite(nxt[i])
        if not finite:
            return k + 1
    return states.shape[0]


# --------------------------------------------------------------------------
# the interface
# --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class MujocoLoop(PreparedLoop):
    """:class:`~musculo.sim.loop_maps.LoopMaps` of a MuJoCo plant: its compiled steps, for one prepared run.

    Attributes
    ----------
    run : a :class:`~musculo.sim.prepare.PreparedRun` whose ``plant`` is a
        :class:`~musculo.mujoco.plant.MujocoRun` (from
        :meth:`~musculo.mujoco.plant.MujocoSource.prepare`).
    hill : as for :class:`~musculo.sim.loop_maps.PreparedLoop`.
    user : :class:`~musculo.mujoco.user_model.UserModel` or None
        A user's model, whose inverse kinematics and end point
        :meth:`start` and :meth:`end_point` are; None for the exported arm
        (the scenario's own kinematics).
    model : mujoco.MjModel, optional
        The model the period map steps; default the run's (:meth:`sides`
        passes copies with other activation time constants).

    Each loop steps its own ``MjData``: one loop serves one thread.

    Raises
    ------
    PlantError
        For a model whose state between periods is more than qpos, qvel and
        act, or that lets trees sleep (see the module docstring).
    """

    user: Any = None
    model: Any = None
    _data: Any = field(init=False, repr=False)
    _bundle: Any = field(init=False, repr=False)

    def __post_init__(self):
        super().__post_init__()
        set_ = object.__setattr__
        plant = self.run.plant
        if plant is None or not hasattr(plant, "bundle"):
            raise PlantError("the run's plant is not a MuJoCo model", field="plant")
        if self.model is None:
            set_(self, "model", plant.model)
        else:
            plant = plant.with_model(self.model)
        mujoco = plant.mujoco
        m = self.model
        _check_state(mujoco, m, getattr(self.user, "label", "the exported arm"))
        data = mujoco.MjData(m)
        set_(self, "_data", data)
        set_(self, "_bundle", plant.bundle(data))

    # -- the maps ------------------------------------------------------------

    def _period(self, states, inputs, out) -> None:
        _period(self.run.inputs, self._bundle, self._data.qacc_warmstart, states, inputs, out)

    def _control(self, delayed, z, current, out, desired, info) -> None:
        _control(self.run.inputs, self._bundle, delayed, z, current, out, desired, info)

    def _recursion(self, history, z, states, zs) -> int:
        return _iterate(self.run.inputs, self._bundle, self._data.qacc_warmstart, history, z, states, zs)

    # -- the task ------------------------------------------------------------

    def start(self) -> np.ndarray:
        sc = self.run.scenario
        if self.user is None:
            return inverse_kinematics(sc.arm, sc.task.xd, name="task.xd")
        return self.user.target(sc.task, "target")[0]

    def end_point(self, theta) -> np.ndarray:
        if self.user is None:
            return end_point(self.run.scenario.arm, theta)
        return self.user.end_point(theta)

    # -- where the map is not smooth -------------------------------------------

    def sides(self, state) -> dict[str, MujocoLoop]:
        """Motors: ``{"": self}``. Muscles: the model with one activation slope per muscle at rest.

        MuJoCo's muscle activation rate is (ctrl - act) / tau with tau =
        tau_act (0.5 + 1.5 act) for a rising command and tau_deact /
        (0.5 + 1.5 act) for a falling one (``dynprm`` [0] and [1]), switched
        at ctrl = act, where every rest lies. As
        :meth:`musculo.sim.loop_maps.BuiltinLoop.sides`: "activating" gives the
        falling direction the rising slope at this activation (``dynprm[1]``
        -> tau_act (0.5 + 1.5 act)^2), "deactivating" the other way round,
        each in a copy of the model. A muscle whose ``dynprm[2]``
        (MuJoCo's smoothing width of the switch) is positive is smooth there
        and keeps its own constants; if every one is, ``{"": self}``.
        """
        if not self.is_hill:
            return {"": self}
        dyn = np.array(self.model.actuator_dynprm[: self.n_input])
        kinked = dyn[:, 2] <= 0.0
        if not kinked.any():
            return {"": self}
        act = np.clip(np.asarray(state, dtype=np.float64)[4:], 0.0, 1.0)
        scale = 0.5 + 1.5 * act
        out = {}
        for name, col, value in (
            ("activating", 1, dyn[:, 0] * scale**2),
            ("deactivating", 0, dyn[:, 1] / scale**2),
        ):
            model = copy.copy(self.model)
            model.actuator_dynprm[: self.n_input, col] = np.where(kinked, value, dyn[:, col])
            out[name] = dataclasses.replace(self, model=model)
        return out

    def kinks(self, state) -> tuple[str, ...]:
        """What makes the map not smooth at the rest ``state`` beyond the controller's limits.

        MuJoCo's constraints acting there (joint limits at their range,
        contacts, equality constraints: ``nefc`` > 0 at rest): the solver's
        force switches on and off at them.
        """
        mujoco = self.run.plant.mujoco
        d = self._data
        s = np.asarray(state, dtype=np.float64)
        d.qpos[:] = s[:2]
        d.qvel[:] = s[2:4]
        if d.act.size:
            d.act[:] = s[4:]
        mujoco.mj_forward(self.model, d)
        if d.nefc == 0:
            return ()
        types = sorted({mujoco.mjtConstraint(int(t)).name.removeprefix("mjCNSTR_") for t in d.efc_type})
        return (
            f"{d.nefc} MuJoCo constraint rows act at the equilibrium ({', '.join(types)}): their force "
            "switches there",
        )


def _check_state(mujoco, model, label: str) -> None:
    """Refuse a model whose period does not start from qpos, qvel and act alone (module docstring)."""
    full = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS) - 1  # less the time
    own = model.nq + model.nv + model.na
    if full != own:
        raise PlantError(
            f"{label} carries {full - own} state numbers beyond qpos, qvel and act (actuator or sensor "
            "history, plugin state, plasticity); the loop's maps start each period from those three alone",
            field="model",
        )
    if model.opt.enableflags & int(mujoco.mjtEnableBit.mjENBL_SLEEP):
        raise PlantError(
            f"{label} lets trees sleep (enable flag 'sleep'): at rest the arm would stop being integrated; "
            "clear the flag",
            field="model",
        )


def mujoco_loop(run: PreparedRun, user=None) -> MujocoLoop:
    """The :class:`MujocoLoop` of a prepared MuJoCo run (``user``: its user model, if any)."""
    return MujocoLoop(run, user=user)
