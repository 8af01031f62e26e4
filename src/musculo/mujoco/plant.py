"""MuJoCo as the plant of musculo's sampled, delayed closed loop.

:func:`prepare_mujoco` packs a run whose plant is a MuJoCo model; its
:meth:`~musculo.sim.prepare.PreparedRun.run` runs the one compiled loop
(:func:`musculo.sim._loop.closed_loop`) on that model, with the same
controller sample, zero-order hold over the control period Ts and record as
the built-in plant, one row per control sample including t = 0. MuJoCo
integrates with its classical RK4 at timestep Ts / ``sim.substeps``:
``substeps`` calls of ``mj_step`` per sample, made from compiled code
(:mod:`musculo.mujoco._plant_steps`).

Two kinds of plant model:

* the scenario's own arm (the default), exported by
  :func:`musculo.mujoco.mjcf.export_mjcf`. The controller's geometry (end
  point, J, moment arms W) comes from :mod:`musculo.physics` at the
  measured posture, which MuJoCo shares joint for joint; the controller may
  believe other kinematics (``[estimate] length``, ``[estimate.muscles]``)
  exactly as on the built-in plant.
* a user's planar MJCF model (:class:`~musculo.mujoco.user_model.UserModel`),
  whose geometry all comes from MuJoCo, in its own plane of motion.
"""

from __future__ import annotations

import copy
import dataclasses
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..config.controller import ControllerConfig
from ..config.scenario import Scenario
from ..errors import PlantError, SetupNote, SetupWarning
from ..sim._loop import closed_loop, muscles_of
from ..sim.prepare import PreparedRun, feedforward_tensions, posed, prepare
from ..sim.result import Result
from ._plant_steps import MUJOCO_KIND, MujocoPlant, functions
from .mjcf import END_SITE, export_mjcf, prepare_model, require_mujoco
from .model_checks import DEFAULT_AXIS_TOLERANCE
from .user_model import UserModel

__all__ = ["MujocoRun", "MujocoSource", "prepare_mujoco", "simulate_mujoco", "written_arm"]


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
        self,
        mujoco,
        model,
        *,
        own_geometry: bool,
        muscle_names,
        ctrl_per_newton,
        tendons=(),
        site=0,
        origin=(0.0, 0.0, 0.0),
        basis=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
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
        self._origin = np.ascontiguousarray(origin, dtype=np.float64)
        self._basis = np.ascontiguousarray(basis, dtype=np.float64)
        # the warnings after which MuJoCo changes the state or the control itself
        w = mujoco.mjtWarning
        self._watch = np.array(
            [int(w.mjWARN_BADQPOS), int(w.mjWARN_BADQVEL), int(w.mjWARN_BADQACC), int(w.mjWARN_BADCTRL)],
            dtype=np.int64,
        )

    @property
    def mujoco(self):
        """The ``mujoco`` module this plant's model belongs to."""
        return self._mujoco

    def with_model(self, model) -> MujocoRun:
        """This plant with another compiled model of its layout (e.g. other activation time constants)."""
        out = copy.copy(self)
        out.model = model
        return out

    def bundle(self, data) -> MujocoPlant:
        """The compiled loop's view of this model and ``data`` (an ``MjData`` of it)."""
        m = self.model
        return MujocoPlant(
            MUJOCO_KIND,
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
            self._origin,
            self._basis,
        )

    def execute(self, inputs, record) -> tuple[int, int, int, int]:
        """Run the compiled closed loop of ``inputs`` on a fresh ``MjData`` into ``record``."""
        data = self._mujoco.MjData(self.model)
        data.qpos[:] = inputs.settings.theta0
        data.qvel[:] = 0.0
        return closed_loop(inputs, record, self.bundle(data), muscles_of(inputs.settings))


@dataclass(frozen=True, eq=False)
class MujocoSource:
    """MuJoCo as the plant of one run or of many (a sweep, the atlas, tuning, basin maps).

    Build it with :meth:`load`, which reads and checks a user's model once
    (and says once what it found: a SetupNote or SetupWarning per line);
    :meth:`prepare` then packs each run. It pickles with the compiled model
    in it, so the chunks of a sweep on a dask cluster carry the model to the
    workers, which need not see the file.

    Attributes
    ----------
    path : str or None
        The user's MJCF file; None: each run's scenario arm, exported by
        :func:`musculo.mujoco.mjcf.export_mjcf`.
    end_site : str or None
        The user model's end-point site (default ``tip``, else ``end_point``).
    allow_horizontal : bool
        Run a user model whose gravity does not act in its plane of motion.
    compiled : mujoco.MjModel or None
        The user's model as :func:`~musculo.mujoco.model_file.read_model` compiled it.
    axis_tolerance : float
        Largest angle between a user model's hinge axes, deg.
    end_offset : (3,) floats or None
        A user model's end point in the frame of its elbow's body, m.
    model_options : bool
        Keep a user model's timestep and integrator (each control period is
        then a whole number of its timesteps).
    """

    path: str | None = None
    end_site: str | None = None
    allow_horizontal: bool = False
    compiled: Any = None
    axis_tolerance: float = DEFAULT_AXIS_TOLERANCE
    end_offset: tuple | None = None
    model_options: bool = False
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    name = "mujoco"
    _STATE = (
        "path",
        "end_site",
        "allow_horizontal",
        "compiled",
        "axis_tolerance",
        "end_offset",
        "model_options",
    )

    @classmethod
    def load(
        cls,
        model: str | Path | None = None,
        end_site: str | None = None,
        *,
        allow_horizontal: bool = False,
        axis_tolerance: float = DEFAULT_AXIS_TOLERANCE,
        end_offset=None,
        model_options: bool = False,
    ):
        """The source of a user's ``model`` file (checked now), or of the exported arm (``model`` None)."""
        require_mujoco()
        if model is None:
            if end_site not in (None, END_SITE):
                raise PlantError(
                    f"the exported arm's end point is {END_SITE!r}; got {end_site!r} without a model",
                    field="end_site",
                )
            for flag, value, default in (
                ("allow_horizontal", allow_horizontal, False),
                ("axis_tolerance", axis_tolerance, DEFAULT_AXIS_TOLERANCE),
                ("end_offset", end_offset, None),
                ("model_options", model_options, False),
            ):
                if value != default:
                    raise PlantError("only with a user model", field=flag)
            return cls()
        user = UserModel(
            model,
            end_site,
            allow_horizontal=allow_horizontal,
            axis_tolerance=axis_tolerance,
            end_offset=end_offset,
        )  # every check, once
        for message in user.messages:
            warnings.warn(message, stacklevel=3)
        offset = None if end_offset is None else tuple(float(v) for v in end_offset)
        return cls(
            str(model),
            user.end_site,
            bool(allow_horizontal),
            user.model,
            float(axis_tolerance),
            offset,
            bool(model_options),
        )

    def __getstate__(self):
        return {k: getattr(self, k) for k in self._STATE}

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

    def user(self, dt: float | None = None) -> UserModel:
        """The user's model, checked, integrated at ``dt`` (s; None: the file's options), cached."""
        if self.path is None:
            raise PlantError("the exported arm is the scenario's own arm", field="model")
        key = ("user", dt)
        user = self._cache.get(key)
        if user is None:
            user = UserModel(
                self.path,
                self.end_site,
                timestep=dt,
                allow_horizontal=self.allow_horizontal,
                compiled=self.compiled,
                axis_tolerance=self.axis_tolerance,
                model_options=self.model_options,
            )
            self._cache[key] = user
        return user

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
        written_arm(scenario, self.path)
        if scenario.estimate.kinematic:
            raise PlantError(
                "a user's model is its own geometry: believed link lengths or muscle sites describe "
                "the built-in arm; drop them or run the exported arm (no model)",
                field="estimate.length, estimate.muscles",
            )
        scenario = self._with_model_steps(scenario)
        user = self.user(scenario.sim.control_period / scenario.sim.substeps)
        if scenario.hill is not None and not user.is_hill:
            raise PlantError(
                "the scenario has Hill-type muscles ([muscles.hill]) but the model's actuators are "
                "motors; give the model muscle actuators or drop the table",
                field=user.label,
            )
        if controller.activation is not None and not user.is_hill:
            raise PlantError(
                f"{controller.activation!r} maps tensions to muscle commands; "
                "the model's actuators are motors",
                field="controller.activation",
            )
        start, x0 = self._target(user, dt, scenario.task, "start")
        theta_d, xd = self._target(user, dt, scenario.task, "target")
        scenario = posed(scenario, x0, xd)
        theta0 = start if theta0 is None else theta0
        if uf is None:
            uf, _ = user.feedforward(scenario.estimate, controller, theta_d)
            if controller.uses_feedforward:
                said = _figures(user.believed_inertials(scenario.estimate)[2])
                warnings.warn(SetupNote(said, field="estimate"), stacklevel=2)
                self._say_field(user, scenario, controller, uf, theta_d)
        plant = MujocoRun(
            mujoco,
            user.model,
            own_geometry=True,
            muscle_names=user.muscle_names,
            ctrl_per_newton=user.ctrl_per_newton,
            tendons=user.tendons,
            site=user.site,
            origin=user.origin,
            basis=user.basis,
        )
        return prepare(
            scenario,
            controller,
            uf=uf,
            theta0=theta0,
            hill=user.hill if user.is_hill else None,
            plant=plant,
        )

    def loop(self, run: PreparedRun):
        """The loop's maps of a ``run`` this source prepared, for the stability analysis.

        A :class:`~musculo.mujoco.plant_maps.MujocoLoop`: the period map of
        ``mj_step`` and the control law on the plant's own measurement; for a
        user's model its inverse kinematics and end point are the model's.
        """
        from .plant_maps import MujocoLoop

        user = None
        if self.own_geometry:
            user = self.user(float(run.settings["period"]) / int(run.settings["substeps"]))
        return MujocoLoop(run, user=user)

    def fresh(self) -> MujocoSource:
        """A copy with caches of its own (compiled models, the checked user model), for another thread."""
        out = copy.copy(self)
        object.__setattr__(out, "_cache", {})
        return out

    def _with_model_steps(self, scenario: Scenario) -> Scenario:
        """The scenario with the substeps of the model's own timestep (model_options), or as it is.

        Without ``model_options`` the model's timestep and integrator are
        replaced (said once); with it each control period is a whole number
        of the model's timesteps, or the run is refused.
        """
        file_dt, integrator = self.compiled.opt.timestep, int(self.compiled.opt.integrator)
        mujoco = require_mujoco()
        names = {int(v): k.removeprefix("mjINT_") for k, v in mujoco.mjtIntegrator.__members__.items()}
        period = scenario.sim.control_period
        if not self.model_options:
            dt = period / scenario.sim.substeps
            if file_dt != dt or integrator != int(mujoco.mjtIntegrator.mjINT_RK4):
                warnings.warn(
                    SetupNote(
                        f"the model's timestep {file_dt:g} s and integrator {names[integrator]} are "
                        f"replaced by sim.control_period / sim.substeps = {dt:g} s and RK4, as the closed "
                        "loop integrates "
                        "(keep them: model_options=True, --model-options)",
                        field=f"model {self.path!r}",
                    ),
                    stacklevel=3,
                )
            return scenario
        n = round(period / file_dt)
        if n < 1 or abs(n * file_dt - period) > 1e-9 * period:
            raise PlantError(
                f"{period:g} s is not a whole number of the model's timestep {file_dt:g} s, which "
                "model_options (--model-options) keeps",
                field="sim.control_period",
            )
        if n != scenario.sim.substeps:
            scenario = dataclasses.replace(scenario, sim=dataclasses.replace(scenario.sim, substeps=int(n)))
        return scenario

    def _target(self, user, dt, task, which: str):
        """``user.target(task, which)``, computed once per point or posture of a batch (the same bits)."""
        given = (task.x0, task.theta0) if which == "start" else (task.xd, task.theta_d)
        key = ("target", which, dt, given)
        if key not in self._cache:
            self._cache[key] = user.target(task, which)
        theta, x = self._cache[key]
        return np.array(theta, copy=True), (np.array(x, copy=True) if isinstance(x, np.ndarray) else x)

    def _say_field(self, user, scenario, controller, uf, theta_d) -> None:
        """Warn when contacts act at theta_d, and when the feed-forward's field is not stable there.

        The contacts' line names each pair (bodies and geoms) and their
        torque: the arm comes to rest where they and the field balance
        (:mod:`musculo.mujoco.model_forces`), not at theta_d. Runs of a batch
        with the same u_f, target and mapping share the check: it is made once
        and said for each.
        """
        key = (
            "field",
            np.asarray(uf, dtype=float).tobytes(),
            np.asarray(theta_d, dtype=float).tobytes(),
            controller.activation,
            controller.internal_force is not None,
            scenario.sim.control_period / scenario.sim.substeps,
        )
        said = self._cache.get(key)
        if said is None:
            said = self._cache[key] = self._check_field(user, scenario, controller, uf, theta_d)
        for warning in said:
            warnings.warn(warning, stacklevel=3)

    def _check_field(self, user, scenario, controller, uf, theta_d) -> list:
        """The warnings of :meth:`_say_field` (contacts at theta_d, a field not stable there), unsaid."""
        from .model_forces import ModelField

        said = []
        alpha, _, _ = feedforward_tensions(scenario, controller, uf)
        field = ModelField(user, alpha, controller.activation)
        contacts = field.contact_text(theta_d)
        if contacts:
            said.append(
                SetupWarning(
                    contacts + f"; the arm rests where they balance it (musculo field --model {self.path})",
                    field=f"model {self.path!r}",
                )
            )
        K = field.stiffness(theta_d)
        eigs = np.linalg.eigvalsh(K)
        if eigs[0] > 0.0:
            return said
        which = "controller.internal_force" if controller.internal_force is not None else "controller.gamma"
        said.append(
            SetupWarning(
                f"the feed-forward's field is not stable at x_d: its joint stiffness there has eigenvalues "
                f"{np.round(eigs, 3).tolist()} N m/rad (not positive definite), so u_f pushes the arm away "
                "and only the feedback can hold it (musculo field --model says more)",
                field=which,
            )
        )
        return said


#: A decimal number in a message (not part of a word): 1.4009999999999998, -0.25, 1e-05.
_DECIMAL = re.compile(r"(?<![\w.])-?\d+(?:\.\d+(?:[eE][-+]?\d+)?|[eE][-+]?\d+)(?!\w)")


def _figures(text: str, digits: int = 4) -> str:
    """``text`` with each decimal number in it to ``digits`` significant figures (masses, kg; points, m).

    ``[1.4009999999999998, 1.0]`` becomes ``[1.401, 1.0]``: a number the
    user computed says what it means, not its last bits.
    """
    return _DECIMAL.sub(lambda m: repr(float(f"{float(m.group()):.{digits}g}") + 0.0), text)


def written_arm(scenario: Scenario, path: str) -> None:
    """Refuse a scenario whose ``[arm]`` is not the default arm's, on a user's model at ``path``.

    On a user's model the model is the plant: the scenario's link lengths,
    masses, inertias, viscosities and gravity describe the built-in arm and
    would change nothing. The arm counts as written where it differs from
    :class:`~musculo.config.params.ArmParameters`' defaults (every
    registered scenario's arm), or where the scenario records the keys its
    ``[arm]`` table named (``scenario.written``, a set of dotted keys).

    Raises
    ------
    PlantError
        Naming ``arm.KEY``, the first key written.
    """
    from ..config.params import ArmParameters

    recorded = getattr(scenario, "written", None)
    default = ArmParameters()
    keys = [f.name for f in dataclasses.fields(ArmParameters)]
    if recorded is not None:
        given = [k for k in keys if f"arm.{k}" in recorded]
    else:
        given = [k for k in keys if getattr(scenario.arm, k) != getattr(default, k)]
    if given:
        raise PlantError(
            f"the plant is the model {path!r}, whose own links, masses and joints move the arm: the "
            f"scenario's [arm] describes the built-in arm and would change nothing; drop it "
            f"(or run the built-in or exported arm)",
            field=f"arm.{given[0]}",
        )


def prepare_mujoco(
    scenario: Scenario,
    controller: ControllerConfig,
    model: str | Path | None = None,
    end_site: str | None = None,
    *,
    allow_horizontal: bool = False,
    **options,
) -> PreparedRun:
    """Pack a run whose plant is MuJoCo (``simulate(..., plant="mujoco")``).

    Parameters
    ----------
    scenario, controller : a validated pair (:func:`musculo.sim.prepare.resolve`).
    model : str or Path, optional
        A user's MJCF file (see :class:`UserModel`); default: the scenario's
        arm exported by :func:`musculo.mujoco.mjcf.export_mjcf`. With a user
        model the scenario's ``arm`` and ``muscles`` are not used for the
        plant or the controller; its task is in the model's task frame and
        checked against the model's reach and joint ranges; its ``estimate``
        gives g_hat (:meth:`UserModel.believed_inertials`).
    end_site : str, optional
        The user model's end-point site; default ``tip``, else ``end_point``.
    allow_horizontal : bool
        Run a user model whose gravity does not act in its plane of motion
        (refused by default: see :class:`UserModel`).
    **options
        ``axis_tolerance`` (deg), ``end_offset`` (3 floats, m) and
        ``model_options`` (bool), as for :meth:`MujocoSource.load`.

    Returns
    -------
    PreparedRun
        Its ``plant`` is a :class:`MujocoRun`; :meth:`~PreparedRun.run`
        returns a Result with ``plant = "mujoco"``, ``theta``, ``dtheta``
        MuJoCo's qpos, qvel, and ``x``, ``dx`` from musculo's kinematics for
        the exported arm, from the MuJoCo site (task frame) for a user model.
        A run whose state becomes non-finite, whose joint speed exceeds
        ``sim.max_speed``, or in which MuJoCo reports a bad control, position,
        velocity or acceleration, stops with ``reason`` set; it does not raise.
    """
    source = MujocoSource.load(model, end_site, allow_horizontal=allow_horizontal, **options)
    return source.prepare(scenario, controller)


def simulate_mujoco(
    scenario: Scenario,
    controller: ControllerConfig,
    model: str | Path | None = None,
    end_site: str | None = None,
    *,
    allow_horizontal: bool = False,
    **options,
) -> Result:
    """Run the closed loop with MuJoCo as the plant: :func:`prepare_mujoco`, then ``run()``."""
    return prepare_mujoco(
        scenario, controller, model, end_site, allow_horizontal=allow_horizontal, **options
    ).run()
