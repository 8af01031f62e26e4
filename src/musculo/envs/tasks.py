"""The environments' tasks, registered once: which scenario, which targets.

Each :class:`EnvTask` names a scenario (its arm, muscles, estimate, camera
and noise, duration) and the targets an episode draws from. The Gymnasium
ids ``musculo/NAME-v0`` and the parametrised tests read :data:`TASKS`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ..config.load import load_scenario
from ..config.scenario import Scenario

__all__ = ["CENTER_OUT_RADIUS", "CENTER_OUT_START", "TASKS", "EnvTask", "center_out"]

#: The centre-out task's start (m) and the distance of its 8 targets from it (m).
CENTER_OUT_START = (0.0, 0.3)
CENTER_OUT_RADIUS = 0.1


@dataclass(frozen=True)
class EnvTask:
    """One environment: a scenario and the targets its episodes draw from.

    Attributes
    ----------
    name : the Gymnasium id's name (``musculo/NAME-v0``).
    scenario : a function returning the :class:`~musculo.Scenario`.
    targets : a function of the scenario returning the targets x_d (m), one
        per row; an episode draws one, uniformly.
    description : one line.
    """

    name: str
    scenario: Callable[[], Scenario]
    targets: Callable[[Scenario], tuple[tuple[float, float], ...]]
    description: str


def _own_target(sc: Scenario) -> tuple[tuple[float, float], ...]:
    return (sc.task.xd,)


def center_out() -> Scenario:
    """The centre-out scenario: the swing-down's arm, controller and 0.3 s camera, from (0, 0.3) m, 5 s.

    The vertical, delayed variant of the usual centre-out reaching task:
    gravity acts in the plane of the movement and the camera is 0.3 s late.
    The paper's controller with the swing-down gains reaches each of the 8
    targets within 8 mm in 5 s.
    """
    base = load_scenario("swing-down")
    return base.with_overrides(
        {
            "name": "center-out",
            "description": "8 targets 10 cm around (0, 0.3) m in the vertical plane, camera 0.3 s late",
            "task.x0": list(CENTER_OUT_START),
            "task.xd": [CENTER_OUT_START[0] + CENTER_OUT_RADIUS, CENTER_OUT_START[1]],
            "task.duration": 5.0,
        }
    )


def _center_out_targets(sc: Scenario) -> tuple[tuple[float, float], ...]:
    x0, y0 = sc.task.x0
    return tuple(
        (
            x0 + CENTER_OUT_RADIUS * math.cos(2 * math.pi * i / 8),
            y0 + CENTER_OUT_RADIUS * math.sin(2 * math.pi * i / 8),
        )
        for i in range(8)
    )


#: The registered environments, by name.
TASKS: dict[str, EnvTask] = {
    t.name: t
    for t in (
        EnvTask(
            "SwingUp",
            lambda: load_scenario("swing-up"),
            _own_target,
            "the paper's swing-up: from (-0.2, 0.2) to (0, 0.4) m, 10 s",
        ),
        EnvTask(
            "SwingDown",
            lambda: load_scenario("swing-down"),
            _own_target,
            "the paper's swing-down: from (0.2, 0.4) to (-0.2, 0.2) m, 10 s",
        ),
        EnvTask(
            "CenterOut",
            center_out,
            _center_out_targets,
            "8 targets 10 cm around (0, 0.3) m, vertical plane, gravity, camera 0.3 s late, 5 s",
        ),
    )
}
