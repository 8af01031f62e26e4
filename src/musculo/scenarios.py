"""Scenarios: a task, a plant, an estimate, controllers and simulation settings.

One registry (:data:`REGISTRY`) holds the paper's scenarios; the command line,
the reproduction and the tests all read it. A scenario can also be a TOML file
with the same keys as :meth:`Scenario.to_dict` (see the README), optionally
starting from a registered scenario with ``base = "swing-up"``.

Every scenario is validated when built: unknown keys, unreachable targets, a
delay that is not a whole number of control periods, and bad numbers are
reported with the name of the field.
"""

from __future__ import annotations

import copy
import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from .controllers import KINDS, ControllerConfig
from .model import GeometryError, inverse_kinematics
from .params import ArmParameters, Estimate, Muscle, MuscleGeometry, ParameterError, _pair, _scalar

__all__ = [
    "REGISTRY",
    "ScenarioError",
    "SimSettings",
    "Task",
    "Scenario",
    "load_scenario",
    "register",
    "scenario_from_dict",
]


class ScenarioError(ParameterError):
    """A scenario or configuration file is invalid; the message names the field."""


@dataclass(frozen=True)
class Task:
    """Where the arm starts and where it must go.

    Attributes
    ----------
    x0 : (float, float)
        Initial end-point position in m; the arm rests there before t = 0.
    xd : (float, float)
        Desired end-point position in m.
    duration : float
        Simulated time in s.
    """

    x0: tuple[float, float] = (-0.2, 0.2)
    xd: tuple[float, float] = (0.0, 0.4)
    duration: float = 10.0

    def __post_init__(self):
        object.__setattr__(self, "x0", _pair("task.x0", self.x0))
        object.__setattr__(self, "xd", _pair("task.xd", self.xd))
        object.__setattr__(self, "duration", _scalar("task.duration", self.duration, positive=True))


@dataclass(frozen=True)
class SimSettings:
    """Sampling and integration.

    Attributes
    ----------
    control_period : float
        Controller sample period Ts in s (zero-order hold between samples).
    substeps : int
        RK4 steps of the plant per control period; dt = Ts / substeps.
    max_speed : float
        A joint speed above this (rad/s) marks the run as diverged.
    """

    control_period: float = 0.001
    substeps: int = 1
    max_speed: float = 100.0

    def __post_init__(self):
        object.__setattr__(
            self,
            "control_period",
            _scalar("sim.control_period", self.control_period, positive=True),
        )
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) or self.substeps < 1:
            raise ScenarioError(f"sim.substeps: must be a whole number >= 1, got {self.substeps!r}")
        object.__setattr__(self, "max_speed", _scalar("sim.max_speed", self.max_speed, positive=True))


def _whole_periods(name: str, value: float, period: float, *, allow_zero: bool) -> int:
    n = round(value / period)
    if abs(n * period - value) > 1e-9 * max(1.0, abs(value)) or (n == 0 and not allow_zero):
        raise ScenarioError(
            f"{name} = {value!r} s is not a whole number of control periods "
            f"(sim.control_period = {period!r} s)"
        )
    return int(n)


@dataclass(frozen=True)
class Scenario:
    """Everything one simulation needs except the choice of controller.

    ``controllers`` holds at most one :class:`ControllerConfig` per kind;
    :meth:`controller` picks one. The first is the default.
    """

    name: str = "custom"
    task: Task = field(default_factory=Task)
    arm: ArmParameters = field(default_factory=ArmParameters)
    muscles: MuscleGeometry | None = None
    estimate: Estimate = field(default_factory=Estimate)
    controllers: tuple[ControllerConfig, ...] = (ControllerConfig(),)
    sim: SimSettings = field(default_factory=SimSettings)
    description: str = ""

    def __post_init__(self):
        if self.muscles is None:
            object.__setattr__(self, "muscles", MuscleGeometry.paper(length1=self.arm.length[0]))
        ctrls = tuple(self.controllers)
        if not ctrls:
            raise ScenarioError("controller: a scenario needs at least one controller")
        kinds = [c.kind for c in ctrls]
        if len(set(kinds)) != len(kinds):
            raise ScenarioError(f"controllers: at most one per kind, got {kinds}")
        object.__setattr__(self, "controllers", ctrls)
        for c in ctrls:
            _whole_periods("controller.delay", c.delay, self.sim.control_period, allow_zero=True)
        _whole_periods("task.duration", self.task.duration, self.sim.control_period, allow_zero=False)
        for key in ("x0", "xd"):
            try:
                inverse_kinematics(self.arm, getattr(self.task, key), name=f"task.{key}")
            except GeometryError as exc:
                raise ScenarioError(str(exc)) from None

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
            raise ScenarioError(f"controller: unknown kind {kind!r}; known kinds: {KINDS}")
        raise ScenarioError(
            f"controller: scenario {self.name!r} has no {kind!r} controller; "
            f"it defines {self.controller_kinds}"
        )

    def n_samples(self) -> int:
        """Number of control periods in the run (rows recorded = this + 1)."""
        return _whole_periods("task.duration", self.task.duration, self.sim.control_period, allow_zero=False)

    def delay_samples(self, kind: str | None = None) -> int:
        """The controller's delay T as a number of control periods."""
        return _whole_periods(
            "controller.delay", self.controller(kind).delay, self.sim.control_period, allow_zero=True
        )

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
                    creatable = (depth == 0 and part == "muscles") or (
                        depth == 1 and parts[0] == "controllers" and part in KINDS
                    )
                    if not creatable:
                        raise ScenarioError(f"override {key!r}: unknown key {part!r}")
                    node[part] = {}
                node = node[part]
                if not isinstance(node, dict):
                    raise ScenarioError(f"override {key!r}: {part!r} holds a value, not a table")
            node[parts[-1]] = value
        return scenario_from_dict(data)


# --------------------------------------------------------------------------
# parsing
# --------------------------------------------------------------------------

_SECTIONS = {
    "task": Task,
    "arm": ArmParameters,
    "estimate": Estimate,
    "sim": SimSettings,
}
_TOP_KEYS = {"name", "description", "base", "controller", "controllers", "muscles", *_SECTIONS}
_PAPER_OFFSETS = ("a", "b", "d", "h", "u", "s")


def _build(cls, section: str, data: Any):
    if not isinstance(data, Mapping):
        raise ScenarioError(f"[{section}]: expected a table, got {type(data).__name__}")
    allowed = [f.name for f in fields(cls)]
    for key in data:
        if key not in allowed:
            raise ScenarioError(
                f"unknown key '{section}.{key}'; allowed in [{section}]: {', '.join(allowed)}"
            )
    values = dict(data)
    if cls is SimSettings and "substeps" in values and isinstance(values["substeps"], float):
        if not values["substeps"].is_integer():
            raise ScenarioError(f"sim.substeps: must be a whole number >= 1, got {values['substeps']!r}")
        values["substeps"] = int(values["substeps"])
    if cls is ControllerConfig and "alpha_max" in values and values["alpha_max"] is not None:
        if isinstance(values["alpha_max"], float) and math.isinf(values["alpha_max"]):
            values["alpha_max"] = None  # alpha_max = inf means no limit
    try:
        return cls(**values)
    except ParameterError as exc:
        msg = str(exc)
        if cls is ControllerConfig and section != "controller":
            msg = msg.replace("controller.", f"{section}.", 1)
        raise ScenarioError(msg) from None
    except TypeError as exc:  # pragma: no cover - guarded by the key check above
        raise ScenarioError(f"[{section}]: {exc}") from None


def _muscles(data: Any, arm: ArmParameters) -> MuscleGeometry:
    if not isinstance(data, Mapping):
        raise ScenarioError("[muscles]: expected a table")
    keys = set(data)
    if "sites" in keys:
        if keys - {"sites"}:
            raise ScenarioError(
                f"[muscles]: give either 'sites' or the paper offsets {_PAPER_OFFSETS}, not both"
            )
        sites = data["sites"]
        if not isinstance(sites, list):
            raise ScenarioError("muscles.sites: expected a list of tables")
        allowed = ("name", "origin_body", "origin", "insertion_body", "insertion")
        out = []
        for i, site in enumerate(sites):
            if not isinstance(site, Mapping):
                raise ScenarioError(f"muscles.sites[{i}]: expected a table")
            for key in site:
                if key not in allowed:
                    raise ScenarioError(
                        f"unknown key 'muscles.sites[{i}].{key}'; allowed: {', '.join(allowed)}"
                    )
            missing = [k for k in allowed if k not in site and k != "name"]
            if missing:
                raise ScenarioError(f"muscles.sites[{i}]: missing {', '.join(missing)}")
            try:
                out.append(
                    Muscle(
                        site.get("name", f"muscle{i + 1}"),
                        site["origin_body"],
                        site["origin"],
                        site["insertion_body"],
                        site["insertion"],
                    )
                )
            except ParameterError as exc:
                raise ScenarioError(f"muscles.sites[{i}]: {exc}") from None
        try:
            return MuscleGeometry(tuple(out))
        except ParameterError as exc:
            raise ScenarioError(str(exc)) from None
    for key in keys:
        if key not in _PAPER_OFFSETS:
            raise ScenarioError(
                f"unknown key 'muscles.{key}'; allowed in [muscles]: "
                f"sites, or {', '.join(_PAPER_OFFSETS)} (m)"
            )
    try:
        return MuscleGeometry.paper(length1=arm.length[0], **dict(data))
    except ParameterError as exc:
        raise ScenarioError(str(exc)) from None


def _merge(base: dict, over: Mapping) -> dict:
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict) and key != "muscles":
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def scenario_from_dict(data: Mapping[str, Any], *, name: str | None = None) -> Scenario:
    """Build a validated :class:`Scenario` from nested data (a parsed TOML file).

    ``[controller]`` defines one controller; ``[controllers.KIND]`` tables
    define several. ``base = "NAME"`` starts from a registered scenario, whose
    values the file then overrides.
    """
    if not isinstance(data, Mapping):
        raise ScenarioError("scenario: expected a table at the top level")
    for key in data:
        if key not in _TOP_KEYS:
            raise ScenarioError(
                f"unknown key '{key}' at the top level; allowed: {', '.join(sorted(_TOP_KEYS))}"
            )
    if "controller" in data and "controllers" in data:
        raise ScenarioError("give either [controller] or [controllers.KIND] tables, not both")
    data = dict(data)
    if "base" in data:
        base_name = data.pop("base")
        if base_name not in REGISTRY:
            raise ScenarioError(f"base: unknown scenario {base_name!r}; registered: {', '.join(REGISTRY)}")
        base = REGISTRY[base_name]().to_dict()
        if "controller" in data:
            ctrl = data.pop("controller")
            kind = ctrl.get("kind", "proposed") if isinstance(ctrl, Mapping) else None
            given = base["controllers"].get(kind, {})
            data["controllers"] = {kind: _merge(given, ctrl)}
            base.pop("controllers")
        data = _merge(base, data)

    sections = {}
    for key, cls in _SECTIONS.items():
        sections[key] = _build(cls, key, data.get(key, {}))
    muscles = _muscles(data["muscles"], sections["arm"]) if "muscles" in data else None

    ctrls: list[ControllerConfig] = []
    if "controller" in data:
        ctrls.append(_build(ControllerConfig, "controller", data["controller"]))
    elif "controllers" in data:
        table = data["controllers"]
        if not isinstance(table, Mapping) or not table:
            raise ScenarioError("[controllers]: expected tables [controllers.KIND]")
        for kind, ctrl in table.items():
            if kind not in KINDS:
                raise ScenarioError(f"unknown key 'controllers.{kind}'; controller kinds: {', '.join(KINDS)}")
            if not isinstance(ctrl, Mapping):
                raise ScenarioError(f"[controllers.{kind}]: expected a table")
            if ctrl.get("kind", kind) != kind:
                raise ScenarioError(f"controllers.{kind}.kind: must be {kind!r}, got {ctrl['kind']!r}")
            ctrls.append(_build(ControllerConfig, f"controllers.{kind}", {**ctrl, "kind": kind}))
    else:
        ctrls.append(ControllerConfig())

    scenario_name = name or data.get("name", "custom")
    description = data.get("description", "")
    if not isinstance(scenario_name, str) or not isinstance(description, str):
        raise ScenarioError("name, description: expected strings")
    return Scenario(
        name=scenario_name,
        description=description,
        controllers=tuple(ctrls),
        muscles=muscles,
        **sections,
    )


def load_scenario(name_or_path: str | Path | Scenario) -> Scenario:
    """A registered scenario by name, or a scenario read from a TOML file."""
    if isinstance(name_or_path, Scenario):
        return name_or_path
    key = str(name_or_path)
    if key in REGISTRY:
        return REGISTRY[key]()
    path = Path(key)
    if path.suffix.lower() == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError(f"scenario file {key!r} does not exist")
        try:
            with path.open("rb") as fh:
                data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
        return scenario_from_dict(data, name=data.get("name", path.stem))
    raise ScenarioError(
        f"unknown scenario {key!r}: not a registered name ({', '.join(REGISTRY)}) nor a TOML file"
    )


# --------------------------------------------------------------------------
# the registry
# --------------------------------------------------------------------------

#: Registered scenarios: name -> function building the scenario.
REGISTRY: dict[str, Callable[[], Scenario]] = {}


def register(name: str):
    """Decorator adding a scenario factory to :data:`REGISTRY`."""

    def deco(factory: Callable[[], Scenario]):
        if name in REGISTRY:
            raise ValueError(f"scenario {name!r} is registered twice")
        REGISTRY[name] = factory
        return factory

    return deco


_SWING_UP_PID = dict(kp=(1.7, 1.7), kv=(0.8, 0.8), ki=(4.0, 4.0), delay=0.3)
_SWING_DOWN_PID = dict(kp=(22.0, 22.0), kv=(3.6, 3.6), ki=(14.0, 14.0), delay=0.3)


@register("swing-up")
def swing_up() -> Scenario:
    """Paper sec. 4.1, Tables 4 and 5."""
    return Scenario(
        name="swing-up",
        description="Swing-up under gravity (paper sec. 4.1, Tab. 4-5, Fig. 3-6)",
        task=Task(x0=(-0.2, 0.2), xd=(0.0, 0.4), duration=10.0),
        controllers=(
            ControllerConfig(kind="proposed", gamma=125.0, **_SWING_UP_PID),
            ControllerConfig(kind="feedforward", gamma=150.0, **_SWING_UP_PID),
            ControllerConfig(kind="feedback", gamma=0.0, **_SWING_UP_PID),
        ),
    )


@register("swing-down")
def swing_down() -> Scenario:
    """Paper sec. 4.2, Tables 6 and 7."""
    return Scenario(
        name="swing-down",
        description="Swing-down under gravity (paper sec. 4.2, Tab. 6-7, Fig. 7-10)",
        task=Task(x0=(0.2, 0.4), xd=(-0.2, 0.2), duration=10.0),
        controllers=(
            ControllerConfig(kind="proposed", gamma=110.0, **_SWING_DOWN_PID),
            ControllerConfig(kind="feedforward", gamma=150.0, **_SWING_DOWN_PID),
            ControllerConfig(kind="feedback", gamma=0.0, **_SWING_DOWN_PID),
        ),
    )


@register("swing-up-limit")
def swing_up_limit() -> Scenario:
    """Paper sec. 4.3: swing-up with alpha_max = 130 N (v for the proposed controller)."""
    return Scenario(
        name="swing-up-limit",
        description="Swing-up with output limit 130 N (paper sec. 4.3, Fig. 11-14)",
        task=Task(x0=(-0.2, 0.2), xd=(0.0, 0.4), duration=10.0),
        controllers=(
            ControllerConfig(
                kind="proposed", gamma=125.0, alpha_max=130.0, saturation="scale", **_SWING_UP_PID
            ),
            ControllerConfig(
                kind="feedforward", gamma=150.0, alpha_max=130.0, saturation="clip", **_SWING_UP_PID
            ),
            ControllerConfig(
                kind="feedback", gamma=0.0, alpha_max=130.0, saturation="scale", **_SWING_UP_PID
            ),
        ),
    )


#: The scenarios of the paper, in its order; each is run with these controllers.
PAPER_SCENARIOS = ("swing-up", "swing-down", "swing-up-limit")
PAPER_CONTROLLERS = ("proposed", "feedforward")
