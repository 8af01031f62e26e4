"""The registry of scenarios: the paper's three, and any a user registers.

The command line, the reproduction and the tests all read :data:`REGISTRY`.
"""

from __future__ import annotations

from collections.abc import Callable

from ..errors import ScenarioError
from .controller import ControllerConfig
from .scenario import Scenario
from .task import Task

__all__ = ["PAPER_CONTROLLERS", "PAPER_SCENARIOS", "REGISTRY", "register"]


#: Registered scenarios: name -> function building the scenario.
REGISTRY: dict[str, Callable[[], Scenario]] = {}


def register(name: str):
    """Decorator adding a scenario factory to :data:`REGISTRY`.

    Parameters
    ----------
    name : str
        The name the scenario is registered under (as given to
        :func:`~musculo.config.load.load_scenario` and the command line).

    Returns
    -------
    callable
        The decorator: it takes a factory (a function of no arguments
        returning a :class:`~musculo.Scenario`), registers it
        under ``name`` and returns it unchanged.

    Raises
    ------
    ScenarioError
        (field ``name``) raised by the decorator, when it is applied, if
        ``name`` is registered already.
    """

    def deco(factory: Callable[[], Scenario]):
        if name in REGISTRY:
            raise ScenarioError(f"scenario {name!r} is registered twice", field="name")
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


#: Swing-down gains found by ``musculo tune swing-down --match feedforward --seed 0``
#: (the 5 % settling time of the feed-forward controller to its own end point, 0.885 s,
#: within 2 %; final error under 2 mm; least peak tension among the runs the search
#: tried). tests/analysis/test_tune.py re-checks that they still meet those criteria.
_SWING_DOWN_TUNED = dict(
    gamma=721.4123815972154,
    kp=(48.72113571402756, 48.72113571402756),
    kv=(2.1884256201934447, 2.1884256201934447),
    ki=(0.06940617920378203, 0.06940617920378203),
)


@register("swing-down-tuned")
def swing_down_tuned() -> Scenario:
    """The swing-down with proposed-controller gains tuned as the paper describes (claim 6)."""
    paper = swing_down()
    proposed = ControllerConfig(kind="proposed", delay=0.3, **_SWING_DOWN_TUNED)
    return Scenario(
        name="swing-down-tuned",
        description="Swing-down with gains tuned to the feed-forward settling time "
        "(`musculo tune swing-down --match feedforward --seed 0`)",
        task=paper.task,
        controllers=(proposed, *paper.controllers[1:]),
    )


#: The scenarios of the paper, in its order; each is run with these controllers.
PAPER_SCENARIOS = ("swing-up", "swing-down", "swing-up-limit")
PAPER_CONTROLLERS = ("proposed", "feedforward")
