"""One run's equilibrium and linear maps: what does not depend on the delay.

In two steps, so that a chart can take the first in the calling thread and
the second in its workers: :func:`set_up` checks and prepares the run and
its loop (where a set-up says its notes, as warnings), :func:`solve` finds
the equilibrium and linearises each side (no warnings: numbers only).
:func:`check_plain_camera` refuses the camera and noise of SPEC sec. 11.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...config.controller import ControllerConfig
from ...config.scenario import Scenario
from ...errors import ParameterError
from ...sim.loop_maps import BuiltinLoop, LoopMaps
from ...sim.prepare import prepare
from ..delay_map import DelayMap
from .equilibrium import LoopEquilibrium, holding_reason, loop_equilibrium, start_posture
from .linearise import limits_acting, linearise

__all__ = ["Analysis", "SetUp", "analyse", "check_plain_camera", "set_up", "solve"]


@dataclass(frozen=True, eq=False)
class SetUp:
    """A run prepared for the analysis: its loop's maps, the posture to start from, x_d, the plant."""

    run: Any
    loop: LoopMaps
    start: np.ndarray
    plant: dict[str, str]


@dataclass(frozen=True, eq=False)
class Analysis:
    """What does not depend on the delay: the equilibrium, the linear map(s), the limits."""

    run: Any
    loop: LoopMaps
    equilibrium: LoopEquilibrium
    maps: dict[str, DelayMap]
    limits: tuple[str, ...]
    one_sided_reason: str
    steps: dict[str, float]
    plant: dict[str, str] = field(default_factory=lambda: {"plant": "builtin", "model": ""})

    @property
    def period(self) -> float:
        """Ts, s."""
        return float(self.run.settings["period"])


def check_plain_camera(scenario: Scenario, controller: ControllerConfig) -> None:
    """Refuse a loop whose camera or muscles are those of SPEC sec. 11: the map is that of sec. 6.

    The period map and control law (:mod:`musculo.sim.loop_maps`) take a frame
    at every sample and draw no noise: a camera period Tc > Ts makes the loop
    periodic over Tc / Ts samples (not one map), and noise leaves no
    equilibrium. Without feedback the controller has no camera, so only the
    muscles' noise counts.

    Parameters
    ----------
    scenario : Scenario
        The scenario whose loop is analysed.
    controller : ControllerConfig
        Its controller.

    Raises
    ------
    ParameterError
        Naming ``controller.camera_period``, ``controller.camera_noise``,
        ``controller.camera_velocity_noise`` or ``muscles.noise``.
    """
    period = scenario.sim.control_period
    if controller.uses_feedback:
        frames = controller.frame_samples(period)
        if frames > 1:
            raise ParameterError(
                f"a frame every {frames} control periods ({controller.camera_period:g} s): the stability "
                f"analysis's map takes one every period (Ts = {period:g} s); leave it unset",
                field="controller.camera_period",
            )
        for key in ("camera_noise", "camera_velocity_noise"):
            value = getattr(controller, key)
            if value:
                raise ParameterError(
                    f"{value:g}: the stability analysis linearises the noiseless loop; set it to 0",
                    field=f"controller.{key}",
                )
    if scenario.muscle_noise:
        raise ParameterError(
            f"{scenario.muscle_noise:g}: the stability analysis linearises the noiseless loop; set it to 0",
            field="muscles.noise",
        )


def set_up(scenario: Scenario, controller: ControllerConfig, source=None) -> SetUp:
    """Check and prepare one run on the built-in plant, or on ``source`` (a MuJoCo source).

    Raises
    ------
    MusculoError
        For the camera and noise of SPEC sec. 11 (:func:`check_plain_camera`)
        and whatever a run of the scenario would refuse.
    """
    check_plain_camera(scenario, controller)
    if source is None:
        run = prepare(scenario, controller)
        loop = BuiltinLoop(run)
    else:
        run = source.prepare(scenario, controller)
        loop = source.loop(run)
    plant = {"plant": "builtin", "model": ""} if source is None else source.describe()
    return SetUp(run, loop, start_posture(run.scenario, controller, loop, source), plant)


def solve(s: SetUp) -> Analysis:
    """The equilibrium of a prepared run and the linear map of each side there."""
    run, loop = s.run, s.loop
    eq = loop_equilibrium(
        loop,
        start=s.start,
        target=np.asarray(run.scenario.task.xd),
        uf_holds=lambda v: holding_reason(run, loop, v),
    )
    if not eq.found:
        return Analysis(run, loop, eq, {}, (), "", {}, s.plant)
    sides = loop.sides(eq.state)
    maps = {}
    switching: set[str] = set()
    steps: dict[str, float] = {}
    for name, side in sides.items():
        lin = linearise(side, eq)
        maps[name] = lin.delay_map()
        switching.update(lin.switching)
        steps = lin.steps
    reasons = []
    if switching:
        reasons.append("a limit switches at the equilibrium (" + ", ".join(sorted(switching)) + ")")
    reasons += list(loop.kinks(eq.state))
    if len(sides) > 1:
        reasons.append(
            "the Hill activation's time constant switches at ctrl = act (rising: tau_act, falling: "
            "tau_deact); verdict of both sides"
        )
    return Analysis(run, loop, eq, maps, limits_acting(loop, eq), "; ".join(reasons), steps, s.plant)


def analyse(scenario: Scenario, controller: ControllerConfig, source=None) -> Analysis:
    """:func:`set_up` then :func:`solve`: the equilibrium and linear maps of one run."""
    return solve(set_up(scenario, controller, source))
