"""The scenario: a task, a plant, an estimate, controllers and simulation settings.

A :class:`Scenario` is validated when built, and its dict form
(:meth:`Scenario.to_dict`) is the scenario file's schema
(:mod:`musculo.config.schema`); :meth:`Scenario.with_overrides` makes
variants from dotted keys as a sweep gives them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from ..errors import MusculoError, ScenarioError
from .checks import whole_periods
from .controller import KINDS, ControllerConfig
from .hill import HillMuscles
from .params import ArmParameters, Estimate, MuscleGeometry
from .schema import scenario_fields
from .task import SimSettings, Task

__all__ = ["Scenario"]


@dataclass(frozen=True)
class Scenario:
    """Everything one simulation needs except the choice of controller.

    ``controllers`` holds at most one :class:`ControllerConfig` per kind;
    :meth:`controller` picks one. The first is the default. ``hill``, when
    given, makes every muscle a Hill-type muscle (SPEC sec. 4b); ``None``
    keeps the paper's ideal tension sources.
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

    def __post_init__(self):
        if self.muscles is None:
            object.__setattr__(self, "muscles", MuscleGeometry.paper(length1=self.arm.length[0]))
        ctrls = tuple(self.controllers)
        if not ctrls:
            raise ScenarioError("a scenario needs at least one controller", field="controller")
        kinds = [c.kind for c in ctrls]
        if len(set(kinds)) != len(kinds):
            raise ScenarioError(f"at most one per kind, got {kinds}", field="controllers")
        object.__setattr__(self, "controllers", ctrls)
        for c in ctrls:
            c.delay_samples(self.sim.control_period)
            if c.activation is not None and self.hill is None:
                raise ScenarioError(
                    f"{c.activation!r} needs Hill-type muscles: add a [muscles.hill] table",
                    field="controller.activation",
                )
        if self.hill is not None:
            self.hill.check_count(len(self.muscles))
        self.n_samples()
        for key in ("x0", "xd"):
            self.arm.check_reach(getattr(self.task, key), name=f"task.{key}")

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
            raise ScenarioError(f"unknown kind {kind!r}; known kinds: {KINDS}", field="controller")
        raise ScenarioError(
            f"scenario {self.name!r} has no {kind!r} controller; it defines {self.controller_kinds}",
            field="controller",
        )

    def n_samples(self) -> int:
        """Number of control periods in the run (rows recorded = this + 1)."""
        return whole_periods("task.duration", self.task.duration, self.sim.control_period, allow_zero=False)

    # -- dictionaries (the TOML schema) -------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The scenario as nested plain data, keyed as in a TOML file.

        ``muscles`` is left out when it is the paper's geometry for this arm,
        so that a changed ``arm.length`` carries the paper muscles along.
        """

        def plain(obj):
            out = {}
            for f in fields(obj):
                value = getattr(obj, f.name)
                if value is None:
                    continue
                out[f.name] = list(value) if isinstance(value, tuple) else value
            return out

        out = {
            "name": self.name,
            "description": self.description,
            "task": plain(self.task),
            "arm": plain(self.arm),
            "muscles": {
                "sites": [
                    {
                        "name": m.name,
                        "origin_body": m.origin_body,
                        "origin": list(m.origin),
                        "insertion_body": m.insertion_body,
                        "insertion": list(m.insertion),
                    }
                    for m in self.muscles.muscles
                ]
            },
            "estimate": plain(self.estimate),
            "controllers": {c.kind: plain(c) for c in self.controllers},
            "sim": plain(self.sim),
        }
        if self.muscles == MuscleGeometry.paper(length1=self.arm.length[0]):
            # omitted = the paper's geometry, which follows the link length L1
            del out["muscles"]
        if self.hill is not None:
            out.setdefault("muscles", {})["hill"] = self.hill.to_dict()
        return out

    def with_overrides(self, overrides: Mapping[str, Any], controller: str | None = None) -> Scenario:
        """A copy with dotted-key overrides, e.g. ``{"estimate.mass": [1.5, 1.0]}``.

        Keys are those of the TOML file; ``controller.KEY`` addresses the
        controller of kind ``controller`` (default: the first). Unknown keys
        are an error naming the key.
        """
        data = self.to_dict()
        kind = self.controller(controller).kind
        for key, value in overrides.items():
            parts = str(key).split(".")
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
                        raise ScenarioError(f"unknown key {part!r}", field=f"override {key!r}")
                    node[part] = {}
                node = node[part]
                if not isinstance(node, dict):
                    raise ScenarioError(f"{part!r} holds a value, not a table", field=f"override {key!r}")
            node[parts[-1]] = value
        try:
            return Scenario(**scenario_fields(data))
        except MusculoError as exc:
            # report a controller's field as the override key addresses it
            inner = f"controllers.{kind}."
            if exc.field and exc.field.startswith(inner):
                raise exc.at("controller." + exc.field[len(inner) :]) from None
            raise
