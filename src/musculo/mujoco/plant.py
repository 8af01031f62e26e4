"""MuJoCo as the plant of musculo's sampled, delayed closed loop.

:func:`prepare_mujoco` packs a run whose plant is a MuJoCo model; its
:meth:`~musculo.sim.prepare.PreparedRun.run` runs the one compiled loop
(:func:`musculo.sim._loop.closed_loop`) on that model, with the same
controller sample, zero-order hold over the control period Ts and record as
the built-in plant, one row per control sample including t = 0. MuJoCo
integrates with its classical RK4 at timestep Ts / ``sim.substeps``:
``substeps`` calls of ``mj_step`` per sample, made from compiled code
(:mod:`musculo.mujoco._loop`).

Two kinds of plant model:

* the scenario's own arm (the default), exported by
  :func:`musculo.mujoco.mjcf.export_mjcf`. The controller's geometry (end
  point, J, moment arms W) comes from :mod:`musculo.physics` at the
  measured posture, which MuJoCo shares joint for joint; the controller may
  believe other kinematics (``[estimate] length``, ``[estimate.muscles]``)
  exactly as on the built-in plant.
* a user's planar MJCF model (:class:`~musculo.mujoco.user_model.UserModel`),
  whose geometry all comes from MuJoCo.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..config.controller import ControllerConfig
from ..config.scenario import Scenario
from ..errors import PlantError
from ..sim._loop import closed_loop
from ..sim.prepare import PreparedRun, prepare
from ..sim.result import Result
from ._loop import MujocoPlant, functions
from .mjcf import END_SITE, export_mjcf, prepare_model, require_mujoco
from .user_model import UserModel

__all__ = ["MujocoRun", "prepare_mujoco", "simulate_mujoco"]


class MujocoRun:
    """The plant of a :class:`~musculo.sim.prepare.PreparedRun` that MuJoCo steps.

    One compiled MuJoCo model, shared (read only) by every run of it; each
    :meth:`execute` makes its own ``MjData``, so runs may go on in several
    threads at once (MuJoCo and the compiled loop release the GIL).

    Attributes
    ----------
    model : the ``MjModel``, integrated by RK4 at Ts / substeps.
    own_geometry : True for a user's model (geometry from MuJoCo), False for
        the scenario's exported arm (geometry from musculo).
    muscle_names : the actuators' names, in the order of the tensions.
    measures_end_point : whether the record's end point is MuJoCo's site
        (a user's model) or musculo's kinematics of theta (the exported arm).
    """

    name = "mujoco"

    def __init__(self, mujoco, model, *, own_geometry: bool, muscle_names, ctrl_per_newton, tendons=(), site=0):
        self._mujoco = mujoco
        self.model = model
        self.own_geometry = bool(own_geometry)
        self.measures_end_point = self.own_geometry
        self.muscle_names = tuple(muscle_names)
        self._fn = np.array(functions(mujoco), dtype=np.int64)
        self._ctrl_per_newton = np.ascontiguousarray(ctrl_per_newton, dtype=np.float64)
        self._tendons = np.ascontiguousarray(tendons, dtype=np.int64)
        self._site = int(site)
        # the warnings after which MuJoCo changes the state or the control itself
        w = mujoco.mjtWarning
        self._watch = np.array(
            [int(w.mjWARN_BADQPOS), int(w.mjWARN_BADQVEL), int(w.mjWARN_BADQACC), int(w.mjWARN_BADCTRL)],
            dtype=np.int64,
        )

    def bundle(self, data) -> MujocoPlant:
        """The compiled loop's view of this model and ``data`` (an ``MjData`` of it)."""
        m = self.model
        return MujocoPlant(
            m._address,
            data._address,
            self._fn,
            data.qpos,
            data.qvel,
            data.ctrl,
            data.act,
            data.warning.number,
            self._watch,
            self._ctrl_per_newton,
            self.own_geometry,
            self._tendons,
            self._site,
            data.ten_length,
            data.ten_J,
            m.ten_J_rownnz,
            m.ten_J_rowadr,
            m.ten_J_colind,
            data.site_xpos,
            np.zeros((3, m.nv)),
            m.actuator_lengthrange,
            m.actuator_gainprm,
            m.actuator_biasprm,
            m.actuator_acc0,
        )

    def execute(self, inputs, record) -> tuple[int, int, int, int]:
        """Run the compiled closed loop of ``inputs`` on a fresh ``MjData`` into ``record``."""
        data = self._mujoco.MjData(self.model)
        data.qpos[:] = inputs.settings.theta0
        data.qvel[:] = 0.0
        return closed_loop(inputs, record, self.bundle(data))


def prepare_mujoco(
    scenario: Scenario,
    controller: ControllerConfig,
    model: str | Path | None = None,
    end_site: str | None = None,
    *,
    allow_horizontal: bool = False,
) -> PreparedRun:
    """Pack a run whose plant is MuJoCo (``simulate(..., plant="mujoco")``).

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
    PreparedRun
        Its ``plant`` is a :class:`MujocoRun`; :meth:`~PreparedRun.run`
        returns a Result with ``plant = "mujoco"``, ``theta``, ``dtheta``
        MuJoCo's qpos, qvel, and ``x``, ``dx`` from musculo's kinematics for
        the exported arm, from the MuJoCo site for a user model. A run whose
        state becomes non-finite, whose joint speed exceeds
        ``sim.max_speed``, or in which MuJoCo reports a bad control, position,
        velocity or acceleration, stops with ``reason`` set; it does not raise.
    """
    mujoco = require_mujoco()
    dt = scenario.sim.control_period / scenario.sim.substeps
    if model is None:
        if end_site not in (None, END_SITE):
            raise PlantError(
                f"the exported arm's end point is {END_SITE!r}; got {end_site!r} without a model",
                field="end_site",
            )
        compiled = mujoco.MjModel.from_xml_string(export_mjcf(scenario))
        prepare_model(mujoco, compiled, dt)
        n = len(scenario.muscles)
        plant = MujocoRun(
            mujoco,
            compiled,
            own_geometry=False,
            muscle_names=scenario.muscles.names,
            ctrl_per_newton=np.full(n, -1.0),
        )
        return prepare(scenario, controller, plant=plant)
    if scenario.estimate.kinematic:
        raise PlantError(
            "a user's model is its own geometry: believed link lengths or muscle sites describe "
            "the built-in arm; drop them or run the exported arm (no model)",
            field="estimate.length, estimate.muscles",
        )
    user = UserModel(model, END_SITE if end_site is None else end_site, timestep=dt, allow_horizontal=allow_horizontal)
    if scenario.hill is not None and not user.is_hill:
        raise PlantError(
            "the scenario has Hill-type muscles ([muscles.hill]) but the model's actuators are "
            "motors; give the model muscle actuators or drop the table",
            field=user.label,
        )
    plant = MujocoRun(
        mujoco,
        user.model,
        own_geometry=True,
        muscle_names=user.muscle_names,
        ctrl_per_newton=user.ctrl_per_newton,
        tendons=user.tendons,
        site=user.site,
    )
    return prepare(
        scenario,
        controller,
        uf=user.feedforward(scenario.estimate, controller, scenario.task.xd),
        theta0=user.inverse_kinematics(scenario.task.x0, name="task.x0"),
        hill=user.hill if user.is_hill else None,
        plant=plant,
    )


def simulate_mujoco(
    scenario: Scenario,
    controller: ControllerConfig,
    model: str | Path | None = None,
    end_site: str | None = None,
    *,
    allow_horizontal: bool = False,
) -> Result:
    """Run the closed loop with MuJoCo as the plant: :func:`prepare_mujoco`, then ``run()``."""
    return prepare_mujoco(scenario, controller, model, end_site, allow_horizontal=allow_horizontal).run()
