"""Scenarios for an arm of any chain of joints (SPEC sec. 13): :class:`ChainScenario`.

A chain scenario is a TOML file with the sections of a planar one, read for
n joints in 3D::

    [task]
    duration = 10.0
    xd = [-0.2, -0.2, 1.2]        # the end point's target, m (world frame)
    [task.theta0]                 # or theta0 = [n angles in joint order], rad
    shoulder_elv = 0.9

    [controller]
    kind = "proposed"             # or "feedforward"
    kp = 15.0                     # one gain, or one per axis (3 for task, n for joint)
    kv = 0.8
    ki = 4.0
    delay = 0.3                   # s
    feedback = "task"             # the end point (task-space PID) or "joint" (joint PID)
    activation = "held"           # or "inverse"
    internal_force = "auto"       # or "zero", or m tensions (N) in the null space
    activation_range = [0.0, 1.0] # "auto" keeps the activations of u_f inside it

    [estimate]
    mass_scale = 1.2              # every body, or a table body -> factor

    [sim]
    control_period = 0.002        # s
    substeps = 2

Joint names and counts are checked against the model when the scenario is
prepared (:mod:`musculo.mujoco.chain_run`); here every value is checked for
what it is, and every size is bounded.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ParameterError, ScenarioError
from .checks import scalar, show
from .task import SimSettings

__all__ = ["MAX_ENTRIES", "ChainController", "ChainEstimate", "ChainScenario", "ChainTask"]

#: The most entries a list or table of a chain scenario may have (joints, muscles, bodies).
MAX_ENTRIES = 256
FEEDBACKS = ("task", "joint")
ACTIVATIONS = ("held", "inverse")
KINDS = ("proposed", "feedforward")


def _numbers(name: str, value, *, positive: bool = False, nonnegative: bool = False) -> tuple[float, ...]:
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__"):
        raise ParameterError(f"expected a list of numbers, got {show(value)}", field=name)
    if not 0 < len(value) <= MAX_ENTRIES:
        raise ParameterError(f"expected 1 to {MAX_ENTRIES} numbers, got {len(value)}", field=name)
    return tuple(
        scalar(f"{name}[{i}]", v, positive=positive, nonnegative=nonnegative) for i, v in enumerate(value)
    )


def _angles(name: str, value):
    """n angles (a tuple) or joint name -> angle (a dict), rad."""
    if value is None:
        return None
    if isinstance(value, Mapping):
        if not 0 < len(value) <= MAX_ENTRIES:
            raise ParameterError(f"expected 1 to {MAX_ENTRIES} joints, got {len(value)}", field=name)
        return {str(k): scalar(f"{name}.{k}", v) for k, v in value.items()}
    return _numbers(name, value)


def _gains(name: str, value) -> tuple[float, ...]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return (scalar(name, value, nonnegative=True),)
    return _numbers(name, value, nonnegative=True)


@dataclass(frozen=True)
class ChainTask:
    """Where a chain arm starts and where it must go.

    Attributes
    ----------
    duration : float
        Simulated time, s.
    theta0 : tuple or dict or None
        The start: n angles in joint order, or joint name -> angle (rad); a
        joint left out starts at the model's default angle.
    theta_d : tuple or dict or None
        The target posture, the same forms; a joint left out keeps its
        ``theta0`` angle. Give it or ``xd``.
    xd : (3,) floats or None
        The end point's target, m (world frame): the target posture is then
        the one inside the joint ranges closest to the start that reaches it.
    """

    duration: float = 10.0
    theta0: tuple | dict | None = None
    theta_d: tuple | dict | None = None
    xd: tuple | None = None

    def __post_init__(self):
        object.__setattr__(self, "duration", scalar("task.duration", self.duration, positive=True))
        object.__setattr__(self, "theta0", _angles("task.theta0", self.theta0))
        object.__setattr__(self, "theta_d", _angles("task.theta_d", self.theta_d))
        if self.xd is not None:
            xd = _numbers("task.xd", self.xd)
            if len(xd) != 3:
                raise ParameterError(f"expected 3 numbers (x, y, z in m), got {len(xd)}", field="task.xd")
            object.__setattr__(self, "xd", xd)
        if (self.xd is None) == (self.theta_d is None):
            raise ScenarioError(
                "give the target as task.xd or as task.theta_d (one of them)", field="task.xd"
            )


@dataclass(frozen=True)
class ChainController:
    """The controller on a chain arm (SPEC sec. 13).

    Attributes
    ----------
    kind : str
        ``"proposed"`` (feed-forward and delayed PID) or ``"feedforward"`` (u_f alone).
    kp, kv, ki : tuple of float
        Gains: one for every axis, or one per axis (3 for task feedback,
        n for joint feedback); N/m, N s/m, N/(m s) (per rad for joints).
    delay : float
        The measurement's delay T, s (a whole number of control periods).
    feedback : str
        ``"task"``: the end point, J_hat = W^+ J^T; ``"joint"``: the joint angles, J_hat = W^+.
    activation : str
        How tensions become activations: ``"held"`` (u_f as the activations
        that give it at the target, held; the feedback converted at the
        current length and speed) or ``"inverse"`` (all of it converted
        every sample: the muscles become tension sources and lose their own
        stiffness).
    internal_force : str or tuple
        ``"auto"`` (the internal force that maximises the stiffness's
        smallest eigenvalue), ``"zero"``, or m tensions k_e (N).
    activation_range : (float, float)
        The activations "auto" keeps u_f's inside, in [0, 1] (headroom for the feedback).
    """

    kind: str = "proposed"
    kp: tuple = (15.0,)
    kv: tuple = (0.8,)
    ki: tuple = (4.0,)
    delay: float = 0.3
    feedback: str = "task"
    activation: str = "held"
    internal_force: str | tuple = "auto"
    activation_range: tuple = (0.0, 1.0)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ParameterError(
                f"expected one of {', '.join(KINDS)}, got {show(self.kind)}", field="controller.kind"
            )
        for key in ("kp", "kv", "ki"):
            object.__setattr__(self, key, _gains(f"controller.{key}", getattr(self, key)))
        object.__setattr__(self, "delay", scalar("controller.delay", self.delay, nonnegative=True))
        if self.feedback not in FEEDBACKS:
            raise ParameterError(
                f"expected one of {', '.join(FEEDBACKS)}, got {show(self.feedback)}",
                field="controller.feedback",
            )
        if self.activation not in ACTIVATIONS:
            raise ParameterError(
                f"expected one of {', '.join(ACTIVATIONS)}, got {show(self.activation)}",
                field="controller.activation",
            )
        force = self.internal_force
        if isinstance(force, str):
            if force not in ("auto", "zero"):
                raise ParameterError(
                    f'expected "auto", "zero" or a list of tensions, got {show(force)}',
                    field="controller.internal_force",
                )
        else:
            object.__setattr__(self, "internal_force", _numbers("controller.internal_force", force))
        bounds = _numbers("controller.activation_range", self.activation_range)
        if len(bounds) != 2:
            raise ParameterError(
                f"expected [low, high], got {len(bounds)} numbers", field="controller.activation_range"
            )
        lo, hi = bounds
        if not 0.0 <= lo < hi <= 1.0:
            raise ParameterError(
                f"expected 0 <= low < high <= 1, got [{lo}, {hi}]", field="controller.activation_range"
            )
        object.__setattr__(self, "activation_range", (lo, hi))

    @property
    def uses_feedback(self) -> bool:
        """Whether the controller measures the arm (the proposed one does)."""
        return self.kind == "proposed"


@dataclass(frozen=True)
class ChainEstimate:
    """What the controller believes of the arm's masses.

    Attributes
    ----------
    mass_scale : float or dict
        The believed mass of every body over its true one, or body name -> factor (others 1).
    com : dict
        Body name -> its believed centre of mass, [x, y, z] in the body's frame, m (others as modelled).
    """

    mass_scale: float | dict = 1.0
    com: dict = field(default_factory=dict)

    def __post_init__(self):
        com = self.com
        if not isinstance(com, Mapping):
            raise ParameterError(
                f"expected a table of body -> [x, y, z], got {show(com)}", field="estimate.com"
            )
        if len(com) > MAX_ENTRIES:
            raise ParameterError(f"at most {MAX_ENTRIES} bodies, got {len(com)}", field="estimate.com")
        points = {}
        for body, point in com.items():
            xyz = _numbers(f"estimate.com.{body}", point)
            if len(xyz) != 3:
                raise ParameterError(
                    f"expected [x, y, z] in m, got {len(xyz)} numbers", field=f"estimate.com.{body}"
                )
            if max(abs(v) for v in xyz) > 10.0:
                raise ParameterError(
                    "a centre of mass more than 10 m from its body", field=f"estimate.com.{body}"
                )
            points[str(body)] = xyz
        object.__setattr__(self, "com", points)
        scale = self.mass_scale
        if isinstance(scale, Mapping):
            if len(scale) > MAX_ENTRIES:
                raise ParameterError(
                    f"at most {MAX_ENTRIES} bodies, got {len(scale)}", field="estimate.mass_scale"
                )
            object.__setattr__(
                self,
                "mass_scale",
                {str(k): scalar(f"estimate.mass_scale.{k}", v, positive=True) for k, v in scale.items()},
            )
        else:
            object.__setattr__(self, "mass_scale", scalar("estimate.mass_scale", scale, positive=True))


_SECTIONS = {
    "task": (ChainTask, {"duration", "theta0", "theta_d", "xd"}),
    "controller": (
        ChainController,
        {"kind", "kp", "kv", "ki", "delay", "feedback", "activation", "internal_force", "activation_range"},
    ),
    "estimate": (ChainEstimate, {"mass_scale", "com"}),
    "sim": (SimSettings, {"control_period", "substeps", "max_speed", "seed"}),
}


@dataclass(frozen=True)
class ChainScenario:
    """A run on a chain arm: task, controller, estimate and sampling.

    Attributes
    ----------
    task : ChainTask
        Required: a chain arm has no default target.
    name : str
    controller : ChainController
    estimate : ChainEstimate
    sim : SimSettings
    """

    task: ChainTask
    name: str = "chain"
    controller: ChainController = field(default_factory=ChainController)
    estimate: ChainEstimate = field(default_factory=ChainEstimate)
    sim: SimSettings = field(default_factory=lambda: SimSettings(control_period=0.002, substeps=2))

    @classmethod
    def from_dict(cls, data: Mapping, *, name: str = "chain") -> ChainScenario:
        """The scenario of nested ``data`` (a parsed TOML file).

        Parameters
        ----------
        data : mapping
            Tables ``task``, ``controller``, ``estimate``, ``sim`` (and ``name``).
        name : str
            Its name, unless ``data`` has one.

        Returns
        -------
        ChainScenario

        Raises
        ------
        ScenarioError
            An unknown table or key, named.
        ParameterError
            A value that cannot be what its key says, named.
        """
        parts = {}
        for key, value in data.items():
            if key in ("name", "description"):
                continue
            if key not in _SECTIONS:
                raise ScenarioError(
                    f"unknown table [{key}] in a chain scenario; known: {', '.join(_SECTIONS)}", field=key
                )
            kind, keys = _SECTIONS[key]
            if not isinstance(value, Mapping):
                raise ScenarioError(f"expected a table, got {show(value)}", field=key)
            unknown = sorted(set(value) - keys)
            if unknown:
                raise ScenarioError(
                    f"unknown key; known: {', '.join(sorted(keys))}", field=f"{key}.{unknown[0]}"
                )
            parts[key] = kind(**value)
        sim = parts.pop("sim", None) or SimSettings(control_period=0.002, substeps=2)
        if "task" not in parts:
            raise ScenarioError("a chain scenario needs a [task] with xd or theta_d", field="task")
        return cls(name=str(data.get("name", name)), sim=sim, **parts)

    def to_dict(self) -> dict:
        """The scenario as nested plain data, as :meth:`from_dict` reads it (tuples as lists)."""

        def plain(v):
            if isinstance(v, tuple):
                return [plain(x) for x in v]
            if isinstance(v, dict):
                return {k: plain(x) for k, x in v.items()}
            return v

        out: dict = {"name": self.name}
        for key, (_, keys) in _SECTIONS.items():
            part = getattr(self, key)
            out[key] = {k: plain(getattr(part, k)) for k in sorted(keys) if getattr(part, k) is not None}
        return out

    def with_overrides(self, overrides: Mapping) -> ChainScenario:
        """A copy with dotted keys replaced: ``controller.ki``, ``estimate.mass_scale.humerus``, ...

        Parameters
        ----------
        overrides : mapping
            Dotted key -> value; a third part names an entry of a table
            (``task.theta_d.elbow``, ``estimate.mass_scale.ulna``).

        Returns
        -------
        ChainScenario

        Raises
        ------
        ScenarioError
            A key the scenario does not have, named.
        ParameterError
            A value that cannot be what its key says, named.
        """
        data = self.to_dict()
        if len(overrides) > MAX_ENTRIES:
            raise ScenarioError(f"at most {MAX_ENTRIES} overrides, got {len(overrides)}", field="overrides")
        for key, value in overrides.items():
            parts = str(key).split(".")
            known = len(parts) in (2, 3) and parts[0] in _SECTIONS and parts[1] in _SECTIONS[parts[0]][1]
            if not known:
                raise ScenarioError(
                    "not a key of a chain scenario (table.key, or table.key.entry for a table's entry)",
                    field=str(key),
                )
            table = data.setdefault(parts[0], {})
            if parts[:2] == ["task", "xd"]:
                table.pop("theta_d", None)
            elif parts[:2] == ["task", "theta_d"]:
                table.pop("xd", None)
            if len(parts) == 2:
                table[parts[1]] = value
                continue
            entry = table.get(parts[1])
            if entry is None or (parts[1] == "mass_scale" and entry == 1.0):
                entry = {}  # a table of its own (every other body: 1)
            if not isinstance(entry, dict):
                raise ScenarioError(
                    f"{parts[0]}.{parts[1]} is {show(entry)} here, not a table of entries", field=str(key)
                )
            table[parts[1]] = {**entry, parts[2]: value}
        return ChainScenario.from_dict(data, name=self.name)

    @classmethod
    def load(cls, path: str | Path) -> ChainScenario:
        """The scenario of the TOML file ``path`` (named for the file).

        Parameters
        ----------
        path : str or Path

        Returns
        -------
        ChainScenario

        Raises
        ------
        ScenarioError
            The file is missing or not TOML (its line and column), or as :meth:`from_dict`.
        """
        path = Path(path)
        if not path.is_file():
            raise ScenarioError("no such file", field=str(path))
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8-sig"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"not a TOML file: {exc}", field=str(path)) from None
        return cls.from_dict(data, name=path.stem)
