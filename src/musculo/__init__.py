"""musculo: set-point control of a musculoskeletal arm under gravity.

A two-link arm in the vertical plane driven by six muscles, and the
controller of "Set-Point Control of a Musculoskeletal System Under Gravity by
a Combination of Feed-Forward and Feedback Manners Considering Output
Limitation of Muscular Forces": internal-force feed-forward with gravity
compensation from estimated masses, a task-space PID on a delayed camera, and
the output-limit scale v.

>>> import musculo
>>> result = musculo.simulate("swing-up", controller="proposed")
>>> result.metrics()["final_error_m"] < 0.005  # m: within 5 mm of x_d after 10 s
True
>>> musculo.simulate("swing-up", "feedforward").metrics()["final_error_m"] > 0.010
True
"""

from .batch import simulate_many
from .controllers import ControllerConfig, feedforward_input
from .model import GeometryError
from .params import ArmParameters, Estimate, Muscle, MuscleGeometry, ParameterError
from .result import Result
from .scenarios import REGISTRY, Scenario, ScenarioError, SimSettings, Task, load_scenario
from .simulator import simulate

__version__ = "0.1.0"

__all__ = [
    "ArmParameters",
    "ControllerConfig",
    "Estimate",
    "GeometryError",
    "Muscle",
    "MuscleGeometry",
    "ParameterError",
    "REGISTRY",
    "Result",
    "Scenario",
    "ScenarioError",
    "SimSettings",
    "Task",
    "feedforward_input",
    "load_scenario",
    "simulate",
    "simulate_many",
]
