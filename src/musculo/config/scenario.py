"""The scenario: a task, a plant, an estimate, controllers and simulation settings.

A :class:`Scenario` is validated when built, and its dict form
(:meth:`Scenario.to_dict`) is the scenario file's schema
(:mod:`musculo.config.schema`); :meth:`Scenario.with_overrides` makes
variants from dotted keys as a sweep gives them.
"""

from __future__ import annotations

import functools
import unicodedata
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

from ..errors import MusculoError, ParameterError, ScenarioError
from .checks import scalar, show, whole_periods
from .controller import KINDS, ControllerConfig, default_saturation
from .hill_params import HillMuscles
from .params import ESTIMATE_FACTOR, WRITABLE_ESTIMATES, ArmParameters, Estimate, MuscleGeometry, check_com
from .schema import TOP_KEYS, TYPES, scenario_fields
from .task import SimSettings, Task

__all__ = ["Scenario"]

#: Keys that :meth:`Scenario.to_dict` leaves out at their defaults (the camera
#: and noise of SPEC sec. 11), so that a scenario that does not use them has the
#: dict form, and the files, it had before they existed.
_LEFT_OUT_AT_DEFAULT = frozenset({"camera_noise", "seed"})


@functools.lru_cache(maxsize=256)
def _one_line(text: str) -> bool:
    """Whether ``text`` has no control character (a line break, a tab, an escape): one line of text."""
    return not any(unicodedata.category(c)[0] == "C" for c in text)


@dataclass(frozen=True)
class Scenario:
    """Everything one simulation needs except the choice of controller.

    ``name`` is a label: any one line of printable text; ``description`` any text.
    Where a name becomes a file or folder name (the command line's default
    output folder ``out/NAME-KIND``), it is made safe first
    (:func:`musculo.files.safe_stem`: ``/``, ``..`` and the like become
    ``-``), so output never lands outside the folder chosen.

    ``controllers`` holds at most one :class:`ControllerConfig` per kind;
    :meth:`controller` picks one. The first is the default. ``hill``, when
    given, makes every muscle a Hill-type muscle (SPEC sec. 4b); ``None``
    keeps the paper's ideal tension sources. ``muscle_noise`` (``[muscles]
    noise``, dimensionless, 0 to 1) is the signal-dependent noise of the
    tensions: each commanded tension alpha_i gets Gaussian noise of standard
    deviation ``muscle_noise * |alpha_i|`` per sample (SPEC sec. 11).

    Attributes
    ----------
    name, description : str
        A one-line label, and any text.
    task : Task
        Start, target and duration (m, rad, s).
    arm : ArmParameters
        The true links: lengths, masses, centres of mass, inertias, viscosity, gravity.
    muscles : MuscleGeometry or None
        The true muscle sites; None: the paper's Table 2.
    estimate : Estimate
        What the controller believes: masses, centres of mass, kinematics.
    controllers : tuple of ControllerConfig
        At most one per kind; the first is the default.
    sim : SimSettings
        Control period (s), substeps, divergence bound (rad/s), seed.
    hill : HillMuscles or None
        Hill-type muscles (SPEC sec. 4b); None: ideal tension sources.
    muscle_noise : float
        Signal-dependent noise of the tensions, dimensionless, 0 to 1.
    """

    name: str = "custom"
    task: Task = field(default_factory=Task)
    arm: ArmParameters = field(default_factory=ArmParameters)
    muscles: MuscleGeometry | None = None
    estimate: Estimate = field(default_factory=Estimate)
    controllers: tuple[ControllerConfig, ...] = (ControllerConfig(),)
    sim: SimSettings = field(default_factory=SimSettings)
    description: str = ""
    hill: HillMuscles | None = None
    muscle_noise: float = 0.0

    def __post_init__(self):
        for key in ("name", "description"):
            text = getattr(self, key)
            if not isinstance(text, str):
                raise ScenarioError(f"expected a string, got {text!r}", field=key)
            if key == "name" and not _one_line(text):
                raise ScenarioError(f"must be one line of printable text, got {text!r}", field=key)
        if self.muscles is None:
            object.__setattr__(self, "muscles", MuscleGeometry.paper(length1=self.arm.length[0]))
        else:
            # the paper's arrangement follows the link length, however the scenario was made
            object.__setattr__(self, "muscles", self.muscles.for_length1(self.arm.length[0]))
        ctrls = tuple(self.controllers)
        if not ctrls:
            raise ScenarioError("a scenario needs at least one controller", field="controller")
        kinds = [c.kind for c in ctrls]
        if len(set(kinds)) != len(kinds):
            raise ScenarioError(f"at most one per kind, got {show(kinds)}", field="controllers")
        object.__setattr__(self, "controllers", ctrls)
        for c in ctrls:
            c.delay_samples(self.sim.control_period)
        if self.hill is not None:
            self.hill.check(len(self.muscles), step=self.sim.control_period / self.sim.substeps)
        noise = scalar("muscles.noise", self.muscle_noise, nonnegative=True)
        if noise > 1.0:
            raise ParameterError(
                f"must be at most 1 (a standard deviation as large as the tension), got {noise!r}",
                field="muscles.noise",
            )
        object.__setattr__(self, "muscle_noise", noise)
        self.n_samples()
        for c in ctrls:
            c.frame_samples(self.sim.control_period)

        check_com("arm.com", self.arm.com, self.arm.length, "arm.length")
        self.muscles.check_reach(self.arm.length)
        self._check_estimate()

    def _check_estimate(self) -> None:
        """The controller's beliefs within what an arm can be (see :data:`~musculo.config.params.SITE_REACH`).

        Believed link lengths and masses at most ESTIMATE_FACTOR times the
        true ones, believed centres of mass within COM_REACH true link
        lengths of their joints (as the true ones; centres of mass given as
        points in a MuJoCo model's body frames are the model's business),
        believed sites within SITE_REACH believed arm spans of their joints.
        """
        est = self.estimate
        for key, true, unit in (("length", self.arm.length, "m"), ("mass", self.arm.mass, "kg")):
            believed = getattr(est, key)
            if believed is None:
                continue
            for i in range(2):
                if believed[i] > ESTIMATE_FACTOR * true[i]:
                    raise ParameterError(
                        f"{believed[i]:.6g} {unit} ({key} of link {i + 1}) is more than "
                        f"{ESTIMATE_FACTOR:g} times the arm's own ({true[i]:.6g} {unit}, arm.{key}[{i}]): "
                        "no estimate of this arm",
                        field=f"estimate.{key}",
                    )
        # against the true links: the atlas's draws (1 + u, |u| < 1) of believed lengths and centres of
        # mass need not be consistent with each other, and stay within this bound
        if est.com_points is None:
            check_com("estimate.com", est.com, self.arm.length, "arm.length")
        if est.muscles is not None:
            if len(est.muscles) != len(self.muscles):
                raise ScenarioError(
                    f"the controller must believe in as many muscles as the plant has ({len(self.muscles)}), "
                    f"got {len(est.muscles)}",
                    field="estimate.muscles",
                )
            est.muscles.check_reach(self.controller_arm.length, table="estimate.muscles")

    def check_reach(self) -> None:
        """Refuse a start or target the scenario's own arm cannot reach (SPEC sec. 1).

        Checked where the built-in arm (or its MJCF export) runs the
        scenario, not when it is built: on a user's MuJoCo model the task is
        in the model's frame and checked against the model's reach. A
        posture (``theta0``, ``theta_d``) is reachable by definition.

        Raises
        ------
        GeometryError
            Naming ``task.x0``, ``task.xd``, or ``estimate.length`` when the
            believed links do not reach x_d.
        """
        for key, angles in (("x0", self.task.theta0), ("xd", self.task.theta_d)):
            if angles is None:
                self.arm.check_reach(getattr(self.task, key), name=f"task.{key}")
        if self.estimate.length is not None and self.task.theta_d is None:
            # the controller computes theta_d = IK(x_d) with the lengths it believes
            self.controller_arm.check_reach(self.task.xd, name="estimate.length")

    # -- what the controller believes (SPEC sec. 5, estimated kinematics) -----

    @property
    def controller_arm(self) -> ArmParameters:
        """The arm as the controller believes it: the true one with ``estimate.length``."""
        if self.estimate.length is None:
            return self.arm
        return replace(self.arm, length=self.estimate.length)

    @property
    def controller_muscles(self) -> MuscleGeometry:
        """The muscle sites the controller believes: ``estimate.muscles``, else the true ones."""
        return self.muscles if self.estimate.muscles is None else self.estimate.muscles

    # -- access ---------------------------------------------------------------

    @property
    def controller_kinds(self) -> tuple[str, ...]:
        return tuple(c.kind for c in self.controllers)

    def controller(self, kind: str | None = None) -> ControllerConfig:
        """The controller of the given kind (default: the scenario's first)."""
        if kind is None:
            return self.controllers[0]
        for c in self.controllers:
            if c.kind == kind:
                return c
        if kind not in KINDS:
            raise ScenarioError(
                f"unknown kind {show(kind)}; known kinds: {', '.join(KINDS)}", field="controller"
            )
        raise ScenarioError(
            f"scenario {show(self.name)} has no {kind} controller; "
            f"it defines {', '.join(self.controller_kinds)}",
            field="controller",
        )

    def check_run(self, controller: ControllerConfig, *, own_arm: bool = True) -> None:
        """Refuse running this scenario with ``controller`` when the pair cannot mean anything.

        Checked per run (not per scenario: a file may hold controllers its
        run does not use): a controller with feedback whose delay is as long
        as the run or longer would never see the arm move. With ``own_arm``
        (the scenario's arm is the plant) also :meth:`check_reach`.

        Raises
        ------
        ParameterError
            Naming ``controller.delay``.
        GeometryError
            From :meth:`check_reach`.
        """
        if own_arm:
            self.check_reach()
            if controller.activation is not None and self.hill is None:
                raise ScenarioError(
                    f"{controller.activation!r} needs Hill-type muscles: add a [muscles.hill] table",
                    field="controller.activation",
                )
        if controller.uses_feedback and controller.delay >= self.task.duration:
            raise ParameterError(
                f"{controller.delay:g} s is as long as the run or longer (task.duration = "
                f"{self.task.duration:g} s): the {controller.kind} controller would never see the arm move",
                field="controller.delay",
            )
        tc = controller.camera_period
        if controller.uses_feedback and tc is not None and controller.delay + tc > self.task.duration:
            raise ParameterError(
                f"{tc:g} s: the camera's second frame would reach the controller only after the run "
                f"(delay {controller.delay:g} s + camera period > task.duration = {self.task.duration:g} s)",
                field="controller.camera_period",
            )

    def n_samples(self) -> int:
        """Number of control periods in the run (rows recorded = this + 1)."""
        return whole_periods("task.duration", self.task.duration, self.sim.control_period, allow_zero=False)

    # -- dictionaries (the TOML schema) -------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The scenario as nested plain data, keyed as in a TOML file.

        ``muscles`` is left out when it is the paper's geometry for this arm,
        and given as the paper's offsets when it was built from other
        offsets, so that a changed ``arm.length`` carries the paper muscles
        along (see :meth:`MuscleGeometry.for_length1`).
        """

        def plain(obj):
            out = {}
            for f in fields(obj):
                value = getattr(obj, f.name)
                if value is None or (f.name in _LEFT_OUT_AT_DEFAULT and value == f.default):
                    continue
                if f.name == "saturation" and obj.alpha_max is None and value == default_saturation(obj.kind):
                    continue  # the kind's own, with no limit to enforce (a file's "clip" there is refused)
                out[f.name] = list(value) if isinstance(value, tuple) else value
            return out

        def sites(geometry):
            return {
                "sites": [
                    {
                        "name": m.name,
                        "origin_body": m.origin_body,
                        "origin": list(m.origin),
                        "insertion_body": m.insertion_body,
                        "insertion": list(m.insertion),
                    }
                    for m in geometry.muscles
                ]
            }

        task = plain(self.task)
        for point, angles in (("x0", "theta0"), ("xd", "theta_d")):
            if angles in task:
                del task[point]  # the posture takes the point's place
        estimate = plain(self.estimate)
        estimate.pop("written", None)
        for key in WRITABLE_ESTIMATES:  # left out stays left out (on a user's model: its own)
            if key not in self.estimate.written:
                estimate.pop(key, None)
        if self.estimate.muscles is not None:
            estimate["muscles"] = sites(self.estimate.muscles)
        out = {
            "name": self.name,
            "description": self.description,
            "task": task,
            "arm": plain(self.arm),
            "muscles": sites(self.muscles),
            "estimate": estimate,
            "controllers": {c.kind: plain(c) for c in self.controllers},
            "sim": plain(self.sim),
        }
        if self.muscles == MuscleGeometry.paper(length1=self.arm.length[0]):
            # omitted = the paper's geometry, which follows the link length L1
            del out["muscles"]
        elif self.muscles.paper_offsets is not None:
            out["muscles"] = self.muscles.offsets_table()
        if self.hill is not None:
            out.setdefault("muscles", {})["hill"] = self.hill.to_dict()
        if self.muscle_noise:
            out.setdefault("muscles", {})["noise"] = self.muscle_noise
        return out

    def with_overrides(self, overrides: Mapping[str, Any], controller: str | None = None) -> Scenario:
        """A copy with dotted-key overrides, e.g. ``{"estimate.mass": [1.5, 1.0]}``.

        Keys are those of the TOML file; ``controller.KEY`` addresses the
        controller of kind ``controller`` (default: the first). Unknown keys
        are an error naming the key; ``overrides`` that is not a mapping (a
        list of pairs) an error naming ``overrides``.
        """
        if not isinstance(overrides, Mapping):
            raise ScenarioError(
                f"expected a mapping of dotted keys to values, e.g. {{'task.duration': 2.0}}, got "
                f"{type(overrides).__name__} {show(overrides)}",
                field="overrides",
            )
        data = self.to_dict()
        kind = self.controller(controller).kind
        for key, value in overrides.items():
            parts = str(key).split(".")
            if len(parts) == 1 and parts[0] in TOP_KEYS - {"name", "description", "base"}:
                raise ScenarioError(
                    "is a table, not a value: override one of its keys (e.g. 'controller.gamma')",
                    field=str(key),
                )
            if parts[0] == "controller":
                parts = ["controllers", kind, *parts[1:]]
            node = data
            for depth, part in enumerate(parts[:-1]):
                if part not in node:
                    # the paper muscles are left out of to_dict; another kind adds a controller
                    creatable = (
                        (depth == 0 and part == "muscles")
                        or (depth == 1 and parts[0] == "controllers" and part in KINDS)
                        or (depth == 1 and parts[0] == "muscles" and part == "hill")
                    )
                    if not creatable:
                        raise ScenarioError(f"unknown key {part!r} in override {key!r}", field=str(key))
                    node[part] = {}
                node = node[part]
                if not isinstance(node, dict):
                    raise ScenarioError(
                        f"{part!r} holds a value, not a table (override {key!r})", field=str(key)
                    )
            table = parts[0] if len(parts) == 2 else "" if len(parts) == 1 else None
            table = "controller" if parts[0] == "controllers" and len(parts) == 3 else table
            allowed = (
                TOP_KEYS
                if table == ""
                else set(TYPES.get(table, ()))
                | ({"sites", "hill", *TYPES["muscles.extra"]} if table == "muscles" else set())
            )
            if table is not None and parts[-1] not in allowed:
                raise ScenarioError(f"unknown key {parts[-1]!r} in override {key!r}", field=str(key))
            node[parts[-1]] = value
            if parts[0] == "task" and len(parts) == 2:
                # a point and a posture name the same start or target: the new one replaces the other
                other = {"x0": "theta0", "theta0": "x0", "xd": "theta_d", "theta_d": "xd"}.get(parts[1])
                node.pop(other, None)
        try:
            return Scenario(**scenario_fields(data))
        except MusculoError as exc:
            # report a controller's field as the override key addresses it
            inner = f"controllers.{kind}."
            if exc.field and exc.field.startswith(inner):
                raise exc.at("controller." + exc.field[len(inner) :]) from None
            raise
