"""The config layer: frozen records, the scenario file's schema, the registry, loading.

Plain Python over numpy: importing it compiles nothing and loads no numba.
Bottom to top: :mod:`.checks` (number validation), :mod:`.params` (arm,
muscles, estimate), :mod:`.hill` (Hill-type muscles), :mod:`.controller`,
:mod:`.task`, :mod:`.schema` (tables to records), :mod:`.scenario`,
:mod:`.registry`, :mod:`.load`.
"""

from .chain import ChainController, ChainEstimate, ChainScenario, ChainTask
from .controller import KINDS, SATURATIONS, ControllerConfig
from .hill_params import ACTIVATIONS, HillMuscles
from .load import load_scenario, scenario_from_dict
from .params import BODIES, ArmParameters, Estimate, Muscle, MuscleGeometry
from .registry import PAPER_CONTROLLERS, PAPER_SCENARIOS, REGISTRY, register
from .scenario import Scenario
from .task import SimSettings, Task

__all__ = [
    "ChainController",
    "ChainEstimate",
    "ChainScenario",
    "ChainTask",
    "ACTIVATIONS",
    "BODIES",
    "KINDS",
    "PAPER_CONTROLLERS",
    "PAPER_SCENARIOS",
    "REGISTRY",
    "SATURATIONS",
    "ArmParameters",
    "ControllerConfig",
    "Estimate",
    "HillMuscles",
    "Muscle",
    "MuscleGeometry",
    "Scenario",
    "SimSettings",
    "Task",
    "load_scenario",
    "register",
    "scenario_from_dict",
]
