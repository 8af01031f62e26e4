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

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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

__all__ = ["MujocoRun", "MujocoSource", "prepare_mujoco", "simulate_mujoco"]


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

    def __init__(
        self, mujoco, model, *, own_geometry: bool, muscle_names, ctrl_per_newton, tendons=(), site=0
    ):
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


@dataclass(frozen=True, eq=False)
class MujocoSource:
    """MuJoCo as the plant of one run or of many (a sweep, the atlas, tuning, basin maps).

    Build it with :meth:`load`, which reads and checks a user's model once;
    :meth:`prepare` then packs each run. It pickles with the compiled model
    in it, so the chunks of a sweep on a dask cluster carry the model to the
    workers, which need not see the file.

    Attributes
    ----------
    path : str or None
        The user's MJCF file; None: each run's scenario arm, exported by
        :func:`musculo.mujoco.mjcf.export_mjcf`.
    end_site : str or None
        The user model's end-point site (default ``"end_point"``).
    allow_horizontal : bool
        Run a user model whose gravity is not in the plane of its hinges.
    compiled : mujoco.MjModel or None
        The user's model as MuJoCo compiled it from ``path``.
    """

    path: str | None = None
    end_site: str | None = None
    allow_horizontal: bool = False
    compiled: Any = None
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    name = "mujoco"

    @classmethod
    def load(cls, model: str | Path | None = None, end_site: str | None = None, *, allow_horizontal=False):
        """The source of a user's ``model`` file (checked now), or of the exported arm (``model`` None)."""
        require_mujoco()
        if model is None:
            if end_site not in (None, END_SITE):
                raise PlantError(
                    f"the exported arm's end point is {END_SITE!r}; got {end_site!r} without a model",
                    field="end_site",
                )
            if allow_horizontal:
                raise PlantError("only with a user model", field="allow_horizontal")
            return cls()
        site = END_SITE if end_site is None else end_site
        user = UserModel(model, site, allow_horizontal=allow_horizontal)  # every check, once
        return cls(str(model), site, bool(allow_horizontal), user.model)

    def __getstate__(self):
        return {k: getattr(self, k) for k in ("path", "end_site", "allow_horizontal", "compiled")}

    def __setstate__(self, state):
        for k, v in state.items():
            object.__setattr__(self, k, v)
        object.__setattr__(self, "_cache", {})

    @property
    def own_geometry(self) -> bool:
        """True for a user's model: the scenario's ``arm`` and ``muscles`` are not the plant."""
        return self.path is not None

    def describe(self) -> dict:
        """The columns that tell this plant's runs apart from the built-in plant's in a results file."""
        return {"plant": self.name, "model": self.path or "exported"}

    def prepare(
        self, scenario: Scenario, controller: ControllerConfig, *, uf=None, theta0=None
    ) -> PreparedRun:
        """Pack one validated run (a pair from :func:`musculo.sim.prepare.resolve`) on this plant.

        ``uf`` (N) and ``theta0`` (rad) replace the run's feed-forward tensions
        and initial posture, as for :func:`musculo.sim.prepare.prepare`.
        """
        mujoco = require_mujoco()
        dt = scenario.sim.control_period / scenario.sim.substeps
        if self.path is None:
            xml = export_mjcf(scenario)
            compiled = self._cache.get(("exported", xml, dt))
            if compiled is None:
                compiled = mujoco.MjModel.from_xml_string(xml)
                prepare_model(mujoco, compiled, dt)
                self._cache[("exported", xml, dt)] = compiled
            n = len(scenario.muscles)
            plant = MujocoRun(
                mujoco,
                compiled,
                own_geometry=False,
                muscle_names=scenario.muscles.names,
                ctrl_per_newton=np.full(n, -1.0),
            )
            return prepare(scenario, controller, uf=uf, theta0=theta0, plant=plant)
        if scenario.estimate.kinematic:
            raise PlantError(
                "a user's model is its own geometry: believed link lengths or muscle sites describe "
                "the built-in arm; drop them or run the exported arm (no model)",
                field="estimate.length, estimate.muscles",
            )
        user = self._cache.get(("user", dt))
        if user is None:
            user = UserModel(
                self.path,
                self.end_site,
                timestep=dt,
                allow_horizontal=self.allow_horizontal,
                compiled=self.compiled,
            )
            self._cache[("user", dt)] = user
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
        if uf is None:
            uf = user.feedforward(scenario.estimate, controller, scenario.task.xd)
        if theta0 is None:
            theta0 = user.inverse_kinematics(scenario.task.x0, name="task.x0")
        return prepare(
            scenario, controller, uf=uf, theta0=theta0, hill=user.hill if user.is_hill else None, plant=plant
        )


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
    source = MujocoSource.load(model, end_site, allow_horizontal=allow_horizontal)
    return source.prepare(scenario, controller)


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
