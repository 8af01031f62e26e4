"""MuJoCo as the plant of musculo's sampled, delayed closed loop.

:func:`simulate_mujoco` runs the loop of :func:`musculo.sim.kernel.closed_loop`
step for step, with MuJoCo in place of the built-in RK4 plant: the same
compiled controller (:func:`musculo.sim.control.view`,
:func:`~musculo.sim.control.camera`, the camera's delay line, and
:func:`~musculo.sim.control.control_law`), the same
zero-order hold over the control period Ts and the same record, one row
per control sample including t = 0. MuJoCo integrates with its classical
RK4 at timestep Ts / ``sim.substeps``: ``substeps`` calls of ``mj_step``
per sample.

Two kinds of plant model:

* the scenario's own arm (the default), exported by
  :func:`musculo.mujoco.mjcf.export_mjcf`. The controller's geometry (end
  point, J, moment arms W) comes from :mod:`musculo.physics` at the
  measured posture, which MuJoCo shares joint for joint.
* a user's planar MJCF model (:class:`~musculo.mujoco.user_model.UserModel`),
  whose geometry all comes from MuJoCo.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ..config.controller import ControllerConfig
from ..config.scenario import Scenario
from ..errors import PlantError
from ..physics._hill import N_WORK, hill_commands, hill_sample
from ..physics._kinematics import end_point_at, jacobian_at
from ..physics._muscles import muscles_at
from ..sim._controller import camera, control_law, delay_line, view
from ..sim.prepare import PreparedRun, prepare
from ..sim.record import FINISHED, NON_FINITE, TOO_FAST, Record
from ..sim.result import Result
from .mjcf import END_SITE, export_mjcf, prepare_model, require_mujoco
from .user_model import UserModel

__all__ = ["prepare_mujoco", "simulate_mujoco"]


class _Deferred:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs

    def run(self):
        return simulate_mujoco(*self.args, **self.kwargs)


def prepare_mujoco(*args, **kwargs):
    return _Deferred(*args, **kwargs)


class _ExportedArm:
    """The scenario's own arm in MuJoCo; the controller's geometry from musculo's model."""

    def __init__(self, mujoco, scenario: Scenario, timestep: float):
        self.model = mujoco.MjModel.from_xml_string(export_mjcf(scenario))
        prepare_model(mujoco, self.model, timestep)
        self.n_muscles = len(scenario.muscles)
        self.muscle_names = scenario.muscles.names
        self.ctrl_per_newton = np.full(self.n_muscles, -1.0)
        self.is_hill = scenario.hill is not None
        self._arm = scenario.arm.packed()
        self._sites = scenario.muscles.packed()
        self._q = np.empty(self.n_muscles)

    @property
    def lengths(self) -> np.ndarray:
        """Muscle lengths (m) at the posture of the last :meth:`geometry` call."""
        return self._q

    def geometry(self, theta, x, J, W):
        """End point ``x`` (m), Jacobian ``J`` and moment arms ``W`` (m) at ``theta``."""
        c1 = math.cos(theta[0])
        s1 = math.sin(theta[0])
        c12 = math.cos(theta[0] + theta[1])
        s12 = math.sin(theta[0] + theta[1])
        end_point_at(self._arm, c1, s1, c12, s12, x)
        jacobian_at(self._arm, c1, s1, c12, s12, J)
        muscles_at(self._arm, self._sites, c1, s1, c12, s12, self._q, W)

    #: the exported arm's muscle curves are musculo's own (the kernel's)
    muscle_terms = None


def simulate_mujoco(
    scenario: Scenario,
    controller: ControllerConfig,
    model: str | Path | None = None,
    end_site: str | None = None,
    *,
    allow_horizontal: bool = False,
) -> Result:
    """Run the closed loop with MuJoCo as the plant (``simulate(..., plant="mujoco")``).

    Parameters
    ----------
    scenario, controller : a validated pair (:func:`musculo.sim.prepare.resolve`).
    model : str or Path, optional
        A user's MJCF file (see :class:`UserModel`); default: the scenario's
        arm exported by :func:`musculo.mujoco.mjcf.export_mjcf`. With a user
        model the scenario's ``arm`` and ``muscles`` are not used for the
        plant or the controller (the scenario must still be valid, so its arm
        must reach ``x0`` and ``xd``); its ``estimate`` gives g_hat.
    end_site : str, optional
        The user model's end-point site; default ``"end_point"``.
    allow_horizontal : bool
        Run a user model whose gravity is not in the plane of its hinges
        (refused by default: see :class:`UserModel`).

    Returns
    -------
    Result
        ``plant = "mujoco"``; ``theta``, ``dtheta`` are MuJoCo's qpos, qvel.
        ``x``, ``dx`` come from musculo's kinematics for the exported arm and
        from the MuJoCo site for a user model. A run whose state becomes
        non-finite or whose joint speed exceeds ``sim.max_speed`` stops with
        ``reason`` set; it does not raise.
    """
    if scenario.estimate.kinematic:
        raise PlantError(
            "the MuJoCo plant runs the controller with the true kinematics; "
            "estimated link lengths or muscle sites need plant='builtin'",
            field="estimate.length, estimate.muscles",
        )
    mujoco = require_mujoco()
    dt = scenario.sim.control_period / scenario.sim.substeps
    if model is None:
        if end_site not in (None, END_SITE):
            raise PlantError(
                f"the exported arm's end point is {END_SITE!r}; got {end_site!r} without a model",
                field="end_site",
            )
        plant = _ExportedArm(mujoco, scenario, dt)
        run = prepare(scenario, controller)
    else:
        plant = UserModel(
            model, END_SITE if end_site is None else end_site, timestep=dt, allow_horizontal=allow_horizontal
        )
        if scenario.hill is not None and not plant.is_hill:
            raise PlantError(
                "the scenario has Hill-type muscles ([muscles.hill]) but the model's actuators are "
                "motors; give the model muscle actuators or drop the table",
                field=plant.label,
            )
        run = prepare(
            scenario,
            controller,
            uf=plant.feedforward(scenario.estimate, controller, scenario.task.xd),
            theta0=plant.inverse_kinematics(scenario.task.x0, name="task.x0"),
            hill=plant.hill if plant.is_hill else None,
        )
    status, rows, clips, infeasible, record = _run(mujoco, plant, run)
    theta, dtheta, x, dx, alpha, v, ctrl_rec, act_rec = record
    run = dataclasses.replace(run, plant=_Named(plant.muscle_names))
    return run.result(
        Record(theta, dtheta, x, dx, alpha, v, ctrl_rec, act_rec),
        status=status,
        rows=rows,
        clips=clips,
        infeasible=infeasible,
    )


class _Named:
    name = "mujoco"
    measures_end_point = True

    def __init__(self, names):
        self.muscle_names = names


def _run(mujoco, plant, run: PreparedRun):
    """The loop of :func:`musculo.sim.kernel.closed_loop`, with MuJoCo stepping the plant.

    At each sample the plant's geometry gives the end point, J and W at the
    measured posture; the compiled camera puts that view in its delay line
    and the control law computes the tensions from the view of the sample
    D = T / Ts earlier.
    """
    model = plant.model
    data = mujoco.MjData(model)
    s = run.settings
    m = plant.n_muscles
    rows = run.rows
    theta = np.empty((rows, 2))
    dtheta = np.empty((rows, 2))
    x = np.empty((rows, 2))
    dx = np.empty((rows, 2))
    alpha = np.empty((rows, m))
    v = np.empty(rows)
    J = np.empty((2, 2))
    W = np.empty((2, m))
    line = delay_line(s, m)
    Jhat = np.zeros((m, 2))
    z = np.zeros(2)
    feedback, delay = bool(s["feedback"]), int(s["delay_samples"])
    ex = ey = vx = vy = 0.0
    a = np.empty(m)
    uf = run.uf
    max_speed, substeps = float(s["max_speed"]), int(s["substeps"])
    qpos, qvel, ctrl = data.qpos, data.qvel, data.ctrl
    hill = plant.is_hill and run.is_hill
    mode, params = int(s["activation"]), run.hill
    ctrl_rec = np.empty((rows if hill else 0, m))
    act_rec = np.empty((rows if hill else 0, m))
    u = np.zeros(m)
    work = np.empty((m, N_WORK))
    infeasible = 0
    # MuJoCo sets a non-finite or huge control to 0 with this warning, where the
    # built-in plant would diverge
    bad_ctrl = data.warning[int(mujoco.mjtWarning.mjWARN_BADCTRL)]
    qpos[:] = s["theta0"]
    qvel[:] = 0.0
    clips = 0
    record = (theta, dtheta, x, dx, alpha, v, ctrl_rec, act_rec)
    for k in range(rows):
        theta[k] = qpos
        dtheta[k] = qvel
        plant.geometry(theta[k], x[k], J, W)
        w1, w2 = dtheta[k]
        dx[k, 0] = J[0, 0] * w1 + J[0, 1] * w2
        dx[k, 1] = J[1, 0] * w1 + J[1, 1] * w2
        if feedback:
            ex, ey, vx, vy = view(s, x[k], J, W, w1, w2, Jhat)
            ex, ey, vx, vy = camera(line, k, delay, ex, ey, vx, vy, Jhat)
        vk, c = control_law(s, uf, Jhat, ex, ey, vx, vy, z, a)
        clips += c
        v[k] = vk
        if hill:
            if plant.muscle_terms is None:
                q = plant.lengths
                infeasible += hill_sample(
                    params, mode, k == 0, a, q, W, w1, w2, u, data.act, alpha, ctrl_rec, act_rec, k, work
                )
            else:
                active, passive = plant.muscle_terms(theta[k], dtheta[k])
                infeasible += hill_commands(
                    params, mode, k == 0, a, active, passive, u, data.act, alpha, ctrl_rec, act_rec, k
                )
        else:
            alpha[k] = a
        if k == rows - 1:
            break
        if hill:
            ctrl[:] = u
        else:
            np.multiply(a, plant.ctrl_per_newton, out=ctrl)
        warned = bad_ctrl.number
        for _ in range(substeps):
            mujoco.mj_step(model, data)
        w1, w2 = qvel
        if not math.isfinite(qpos[0] + qpos[1] + w1 + w2) or bad_ctrl.number != warned:
            return NON_FINITE, k + 1, clips, infeasible, record
        if abs(w1) > max_speed or abs(w2) > max_speed:
            return TOO_FAST, k + 1, clips, infeasible, record
    return FINISHED, rows, clips, infeasible, record
