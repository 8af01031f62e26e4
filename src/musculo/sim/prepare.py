"""From a scenario and a controller to what the kernel reads, validated once.

:func:`resolve` turns the user's arguments (a scenario or its name, a
controller or its kind) into a checked pair; :func:`prepare` packs one run
into a :class:`PreparedRun`: the settings record (:data:`RUN_DTYPE`), the
packed arm and muscle sites, and u_f. A plant that has its own geometry (a
MuJoCo user model) passes its own u_f and initial posture in.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config.controller import ControllerConfig
from ..config.load import load_scenario
from ..config.scenario import Scenario
from ..control.feedforward import feedforward_input, feedforward_part
from ..physics.hill import N_PACKED, PROPORTIONAL, complete, hill_parameters
from ..physics.kinematics import end_point, end_point_record, inverse_kinematics
from ._control_law import feedforward_output
from ._loop import BUILTIN, closed_loop, muscles_of
from .record import (
    RUN_DTYPE,
    Inputs,
    MuscleModel,
    Record,
    Saturation,
    Status,
    check_run_size,
    empty_record,
    loop_settings,
)
from .result import Result

__all__ = ["PreparedRun", "feedforward_tensions", "posed", "prepare", "resolve"]


def resolve(
    scenario: Scenario | str, controller: str | ControllerConfig | None
) -> tuple[Scenario, ControllerConfig]:
    """The validated scenario and the controller to run it with.

    A free-standing :class:`ControllerConfig` must satisfy the same checks as
    a scenario's (a delay of whole periods, ...): it becomes the scenario's
    only controller.

    Parameters
    ----------
    scenario : Scenario or str
        A scenario, a registered name or a TOML path.
    controller : str, ControllerConfig or None
        The kind of one of the scenario's controllers (``"proposed"``,
        ``"feedforward"``, ``"feedback"``); a free-standing
        :class:`ControllerConfig`; or None for the scenario's first.

    Returns
    -------
    tuple of (Scenario, ControllerConfig)
        The loaded scenario (holding a free-standing controller as its only
        one) and the controller.

    Raises
    ------
    ScenarioError
        From :func:`~musculo.config.load.load_scenario` for a scenario it
        cannot load; (field ``controller``) for an unknown kind, or a kind
        the scenario does not define.
    ParameterError
        From the scenario's checks of a free-standing controller (a delay
        that is not whole control periods, ...), naming the field.
    """
    scenario = load_scenario(scenario)
    if isinstance(controller, ControllerConfig):
        if controller not in scenario.controllers:
            scenario = dataclasses.replace(scenario, controllers=(controller,))
        return scenario, controller
    return scenario, scenario.controller(controller)


def run_settings(scenario: Scenario, controller: ControllerConfig, theta0) -> np.void:
    """The settings record of one run (see :data:`RUN_DTYPE`)."""
    sim = scenario.sim
    period = sim.control_period
    feedback = controller.uses_feedback
    limited = controller.alpha_max is not None
    zeros = (0.0, 0.0)
    values = {
        "x0": scenario.task.x0,
        "xd": scenario.task.xd,
        "theta0": tuple(theta0),
        "kp": controller.kp if feedback else zeros,
        "kv": controller.kv if feedback else zeros,
        "ki": controller.ki if feedback else zeros,
        "period": period,
        "substeps": sim.substeps,
        "delay_samples": controller.delay_samples(period),
        "rows": scenario.n_samples() + 1,
        "alpha_max": float(controller.alpha_max) if limited else math.inf,
        "saturation": Saturation[controller.saturation.upper()] if limited else Saturation.NONE,
        "feedback": feedback,
        "max_speed": sim.max_speed,
        "believed": feedback and believes_other_kinematics(scenario),
        "muscle_model": MuscleModel.IDEAL if scenario.hill is None else MuscleModel.HILL,
        "activation": PROPORTIONAL if controller.activation == "proportional" else 0,
        # the camera and the noise of SPEC sec. 11 (a frame every sample, none drawn, by
        # default); without feedback the controller sees nothing, so has no camera
        "frame_samples": controller.frame_samples(period) if feedback else 1,
        "camera_noise": controller.camera_noise if feedback else 0.0,
        "velocity_noise": (controller.camera_velocity_noise or 0.0) if feedback else 0.0,
        "velocity_from_frames": controller.velocity_from_frames if feedback else False,
        "muscle_noise": scenario.muscle_noise,
        "seed": sim.seed,
    }
    # every field by its name, at once (a record filled field by field took 25 us, this 6);
    # an np.record: its fields are also attributes, as in compiled code, so the
    # kernel runs uncompiled too (NUMBA_DISABLE_JIT=1)
    return np.array([tuple(values[name] for name in RUN_DTYPE.names)], dtype=_RECORD)[0]


#: :data:`RUN_DTYPE` as a dtype of np.record (fields as attributes).
_RECORD = np.dtype((np.record, RUN_DTYPE))


def feedforward_tensions(
    scenario: Scenario, controller: ControllerConfig, uf
) -> tuple[np.ndarray, float, int]:
    """The tensions alpha (N) the feed-forward part of ``controller`` sends for u_f, with v and clips.

    The one control law with no feedback (its output limit and pull-only
    rule); ``v`` is the output-limit scale (1 without it), ``clips`` the
    number of tensions the pull-only rule set to 0.
    """
    ff = feedforward_part(controller)
    alpha = np.empty(len(uf))
    s = np.array([run_settings(scenario, ff, (0.0, 0.0))], dtype=RUN_DTYPE)
    v, clips = feedforward_output(loop_settings(s[0]), np.ascontiguousarray(uf, dtype=np.float64), alpha)
    return alpha, float(v), int(clips)


def believes_other_kinematics(scenario: Scenario) -> bool:
    """Whether the controller's arm or muscle sites differ from the plant's (SPEC sec. 5)."""
    est = scenario.estimate
    if not est.kinematic:
        return False
    return scenario.controller_arm.length != scenario.arm.length or not np.array_equal(
        scenario.controller_muscles.packed(), scenario.muscles.packed()
    )


@dataclass(frozen=True, eq=False)
class PreparedRun:
    """One run, packed for the kernel: built by :func:`prepare`, run by :meth:`run` on its plant.

    Attributes
    ----------
    scenario, controller : what is run.
    settings : the scalar settings, one record of :data:`RUN_DTYPE`.
    arm : (11,) packed :class:`~musculo.ArmParameters`.
    sites : (m, 6) packed :class:`~musculo.MuscleGeometry`.
    uf : (m,) feed-forward tensions, N.
    arm_hat, sites_hat : the packed arm and sites the controller believes
        (the true ones unless the estimate has its own kinematics).
    hill : (m, N_PACKED) packed Hill-type muscle parameters
        (:func:`musculo.physics.hill.hill_parameters`); zeros, and unread,
        for ideal muscles.
    plant : None for the built-in plant; otherwise an object of a plant
        package (a MuJoCo model) with ``name``, ``muscle_names``,
        ``measures_end_point`` and ``execute(inputs, record)``, which runs
        :func:`musculo.sim._loop.closed_loop` on its own plant bundle.
    """

    scenario: Scenario
    controller: ControllerConfig
    settings: np.void
    arm: np.ndarray
    sites: np.ndarray
    uf: np.ndarray
    arm_hat: np.ndarray
    sites_hat: np.ndarray
    hill: np.ndarray
    plant: Any = None

    @property
    def is_hill(self) -> bool:
        """True when the muscles are Hill-type (SPEC sec. 4b)."""
        return int(self.settings["muscle_model"]) == MuscleModel.HILL

    @property
    def rows(self) -> int:
        return int(self.settings["rows"])

    @property
    def n_muscles(self) -> int:
        return int(self.uf.shape[0])

    @property
    def plant_name(self) -> str:
        """``"builtin"``, or the plant's own name (``"mujoco"``)."""
        return "builtin" if self.plant is None else self.plant.name

    @property
    def inputs(self) -> Inputs:
        """What the compiled loop reads, as one :class:`~musculo.sim.record.Inputs` bundle.

        Uncompiled (``NUMBA_DISABLE_JIT=1``) the settings are
        :func:`~musculo.sim.record.loop_settings` of the record: the same values,
        read as plain attributes (an np.record's attribute costs some 3 us,
        a third of an uncompiled run's time).
        """
        settings = loop_settings(self.settings)
        return Inputs(settings, self.arm, self.sites, self.uf, self.arm_hat, self.sites_hat, self.hill)

    def allocate(self) -> Record:
        """An empty :class:`~musculo.sim.record.Record` for this run (rows of every sample)."""
        rows, m = self.rows, self.n_muscles
        ends = rows if self.plant is not None and self.plant.measures_end_point else 0
        muscles = rows if self.is_hill else 0
        return empty_record(rows, m, ends, muscles)

    def execute(self, record: Record) -> tuple[int, int, int, int]:
        """Run the compiled closed loop on this run's plant into ``record`` (from :meth:`allocate`).

        Returns (status, rows recorded, pull-only clips, infeasible Hill tensions).
        """
        if self.plant is None:
            return closed_loop(self.inputs, record, BUILTIN, muscles_of(self.settings))
        return self.plant.execute(self.inputs, record)

    def run(self) -> Result:
        """Allocate, run and return the :class:`Result`."""
        record = self.allocate()
        status, rows, clips, infeasible = self.execute(record)
        return self.result(record, status=status, rows=rows, clips=clips, infeasible=infeasible)

    def result(self, record: Record, *, status: int, rows: int, clips: int, infeasible: int = 0) -> Result:
        """The :class:`Result` of a run of these inputs from the first ``rows`` rows of ``record``.

        The end point comes from the record when the plant measured it, else
        from the built-in arm's kinematics of ``theta``.
        """
        theta, dtheta = record.theta[:rows], record.dtheta[:rows]
        if record.x.shape[0]:
            x, dx = record.x[:rows], record.dx[:rows]
        else:
            x, dx = end_point_record(self.scenario.arm, theta, dtheta)
        return Result(
            scenario=self.scenario,
            controller=self.controller,
            t=np.arange(rows) * float(self.settings["period"]),
            theta=theta,
            dtheta=dtheta,
            x=x,
            dx=dx,
            alpha=record.alpha[:rows],
            v=record.v[:rows],
            pull_clips=int(clips),
            status=Status(int(status)),
            plant=self.plant_name,
            muscle_names=() if self.plant is None else tuple(self.plant.muscle_names),
            ctrl=record.ctrl[:rows] if self.is_hill else None,
            act=record.act[:rows] if self.is_hill else None,
            infeasible=int(infeasible),
        )


def prepare(
    scenario: Scenario,
    controller: ControllerConfig,
    *,
    uf: np.ndarray | None = None,
    theta0=None,
    hill: np.ndarray | None = None,
    plant: Any = None,
    shared: dict | None = None,
) -> PreparedRun:
    """Pack one validated run; ``uf`` and ``theta0`` default to the built-in arm's.

    Parameters
    ----------
    scenario, controller : a pair from :func:`resolve`.
    uf : (m,) array, optional
        Feed-forward tensions in N; default :func:`~musculo.control.feedforward.feedforward_input`.
    theta0 : (2,) array, optional
        Initial posture in rad; default the inverse kinematics of ``task.x0``.
    hill : (m, N_HILL) or (m, N_PACKED) array, optional
        Packed Hill-type muscle parameters; default those of ``scenario.hill``
        on the built-in arm (a MuJoCo user model reads its own).
    plant : optional
        The plant the run steps (see :class:`PreparedRun`); default the
        built-in one.
    shared : dict, optional
        What the runs of one batch share, one dict for all of them
        (:func:`musculo.sim.batch.prepare_runs` passes it): a run on the
        built-in plant with none of ``uf``, ``theta0``, ``hill`` given whose
        :func:`plan_records` are those of a run prepared before takes that
        run's checks, posture, settings and packed arrays (its
        :class:`RunPlan`) and computes only its own feed-forward.

    Returns
    -------
    PreparedRun
        The packed run (with ``scenario`` posed: ``task.x0`` and ``task.xd``
        the end points of ``task.theta0`` and ``task.theta_d`` where those
        are given, on the built-in arm).

    Raises
    ------
    ParameterError
        From :meth:`~musculo.Scenario.check_run` (a feedback delay or camera
        period as long as the run, naming ``controller.delay`` or
        ``controller.camera_period``), for a run too large to allocate
        (``controller.delay`` or ``task.duration``), and from
        :func:`~musculo.control.feedforward.feedforward_input` when ``uf`` is
        computed.
    GeometryError
        A start or target out of reach of the built-in arm (``task.x0``,
        ``task.xd``), or a muscle arrangement that cannot hold the target
        (``muscles``).
    ScenarioError
        (field ``controller.activation``) an activation rule without Hill-type muscles.
    """
    own_arm = not getattr(plant, "own_geometry", False)
    remember = shared is not None and uf is None and theta0 is None and hill is None and plant is None
    records = plan_records(scenario, controller) if remember else ()
    key = _plan_key(records) if remember else None
    plan = shared.get(key) if remember else None
    n_muscles = len(scenario.muscles) if uf is None else len(uf)
    if plan is None:
        scenario.check_run(controller, own_arm=own_arm)
        check_run_size(
            scenario.n_samples() + 1, n_muscles, controller.delay_samples(scenario.sim.control_period)
        )
    if own_arm:
        scenario = posed(scenario)
    # the feed-forward's Hill-type parameters are the run's
    packed_hill = None if plan is None else plan.hill
    if packed_hill is None and uf is None and scenario.hill is not None:
        packed_hill = _hill_array(scenario, n_muscles, hill)
    if uf is None:
        uf = _feedforward(scenario, controller, None if scenario.hill is None else packed_hill)
    if plan is None:
        plan = _plan(scenario, controller, records, theta0, hill, len(uf), packed_hill)
        if remember:
            shared[key] = plan
    return plan.run(scenario, controller, uf, plant)


def _feedforward(scenario: Scenario, controller: ControllerConfig, hill: np.ndarray | None) -> np.ndarray:
    """u_f (N) of a posed run on the built-in arm (:func:`feedforward_input`); ``hill`` its packed muscles."""
    return feedforward_input(
        scenario.arm,
        scenario.muscles,
        scenario.estimate,
        controller,
        scenario.task.xd,
        theta_d=scenario.task.theta_d,
        hill=hill,
    )


def plan_records(scenario: Scenario, controller: ControllerConfig) -> tuple:
    """What a run's :class:`RunPlan` is made of: every value :func:`prepare` reads but the feed-forward's.

    The task, arm, muscles, simulation settings, Hill-type muscles and
    muscle noise of ``scenario``, ``controller``, and the link lengths and
    muscle sites the controller believes; not the believed masses and
    centres of mass, which only the feed-forward reads. Runs whose records
    are the same share their plan (:func:`_plan_key`).
    """
    est = scenario.estimate
    return (
        scenario.task,
        scenario.arm,
        scenario.muscles,
        scenario.sim,
        scenario.hill,
        scenario.muscle_noise,
        controller,
        est.length,
        est.muscles,
    )


def _plan_key(records: tuple) -> tuple:
    """The key of a run's :func:`plan_records`: each one's identity (the records are frozen), but the
    believed link lengths by value (two positive floats, each estimate builds its own pair)."""
    *before, length, sites = records
    return (*map(id, before), length, id(sites))


@dataclass(frozen=True, eq=False)
class RunPlan:
    """What :func:`prepare` computes of a run besides its feed-forward, checked.

    Attributes
    ----------
    records : tuple
        The :func:`plan_records` it is remembered by (kept: while the plan
        is, their identities are theirs), or ().
    settings : np.record of :data:`RUN_DTYPE`
        The run's settings.
    arm, sites, arm_hat, sites_hat, hill : ndarray
        The packed arrays of :class:`PreparedRun`.
    """

    records: tuple
    settings: np.ndarray
    arm: np.ndarray
    sites: np.ndarray
    arm_hat: np.ndarray
    sites_hat: np.ndarray
    hill: np.ndarray

    def run(self, scenario: Scenario, controller: ControllerConfig, uf, plant: Any = None) -> PreparedRun:
        """The :class:`PreparedRun` of ``scenario`` (posed) with u_f ``uf`` (N), the plan's arrays copied."""
        return PreparedRun(
            scenario=scenario,
            controller=controller,
            # a copy of its bytes (a record array's own copy goes field by field: 8 us, this 1)
            settings=np.frombuffer(bytearray(self.settings.tobytes()), dtype=_RECORD)[0],
            arm=self.arm.copy(),
            sites=self.sites.copy(),
            uf=np.ascontiguousarray(uf, dtype=np.float64),
            arm_hat=self.arm_hat.copy(),
            sites_hat=self.sites_hat.copy(),
            hill=self.hill.copy(),
            plant=plant,
        )


def _plan(
    scenario: Scenario,
    controller: ControllerConfig,
    records: tuple,
    theta0,
    hill,
    n_muscles: int,
    packed_hill,
) -> RunPlan:
    """The :class:`RunPlan` of a checked and posed run, remembered by ``records``.

    ``theta0`` and ``hill`` are those given to :func:`prepare`, ``packed_hill``
    the run's Hill-type parameters if already built.
    """
    if theta0 is None:
        theta0 = (
            np.array(scenario.task.theta0)
            if scenario.task.theta0 is not None
            else inverse_kinematics(scenario.arm, scenario.task.x0, name="task.x0")
        )
    settings = run_settings(scenario, controller, theta0)
    if hill is not None:
        settings["muscle_model"] = MuscleModel.HILL
    return RunPlan(
        records=records,
        settings=settings,
        arm=scenario.arm.packed(),
        sites=scenario.muscles.packed(),
        arm_hat=scenario.controller_arm.packed(),
        sites_hat=scenario.controller_muscles.packed(),
        hill=_hill_array(scenario, n_muscles, hill) if packed_hill is None else packed_hill,
    )


def posed(scenario: Scenario, x0=None, xd=None) -> Scenario:
    """``scenario`` with the end points of its postures: ``task.x0``, ``task.xd`` where they are given as
    ``theta0``, ``theta_d`` (the scenario's arm's end point there, or the ``x0``, ``xd`` given, m).

    The same scenario when neither posture is given and no point is passed.
    """
    task = scenario.task
    if x0 is None and task.theta0 is not None:
        x0 = end_point(scenario.arm, task.theta0)
    if xd is None and task.theta_d is not None:
        xd = end_point(scenario.arm, task.theta_d)
    if x0 is None and xd is None:
        return scenario
    new = dataclasses.replace(
        task,
        x0=task.x0 if x0 is None else tuple(float(v) for v in x0),
        xd=task.xd if xd is None else tuple(float(v) for v in xd),
    )
    return dataclasses.replace(scenario, task=new)


def _hill_array(scenario: Scenario, m: int, hill) -> np.ndarray:
    if hill is not None:
        return complete(hill)
    if scenario.hill is None:
        return np.zeros((m, N_PACKED))
    return hill_parameters(scenario.hill, scenario.arm, scenario.muscles)
