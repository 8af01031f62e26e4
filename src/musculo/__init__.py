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

from .config import (
    REGISTRY,
    ArmParameters,
    ChainScenario,
    ControllerConfig,
    Estimate,
    HillMuscles,
    Muscle,
    MuscleGeometry,
    Scenario,
    SimSettings,
    Task,
    load_scenario,
)
from .errors import (
    GeometryError,
    MusculoError,
    MusculoWarning,
    ParameterError,
    PlantError,
    ResultsFileError,
    ScenarioError,
    SetupNote,
    SetupWarning,
    TuningError,
)
from .version import __version__

# The simulation entry points load numba (and compile on first use); they are
# imported when first asked for, so that ``import musculo.config`` stays light.
_LAZY = {
    "Plant": "musculo.run.plant",
    "simulate": "musculo.run.simulation",
    "simulate_many": "musculo.run.simulation",
    "simulate_chain": "musculo.run.chain",
    "chain_design": "musculo.run.chain",
    "chain_controller": "musculo.run.chain",
    "chain_stability": "musculo.run.chain",
    "Result": "musculo.sim.result",
    "Controller": "musculo.sim.realtime",
    "feedforward_input": "musculo.control.feedforward",
    "equilibrium": "musculo.analysis.equilibrium",
    "stability": "musculo.analysis.stability",
    "run_atlas": "musculo.sweep.atlas",
    "tune": "musculo.analysis.tune",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'musculo' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_LAZY])


__all__ = [
    "REGISTRY",
    "ArmParameters",
    "ChainScenario",
    "chain_controller",
    "chain_design",
    "chain_stability",
    "simulate_chain",
    "Controller",
    "ControllerConfig",
    "Estimate",
    "GeometryError",
    "HillMuscles",
    "Muscle",
    "MuscleGeometry",
    "MusculoError",
    "MusculoWarning",
    "ParameterError",
    "Plant",
    "PlantError",
    "Result",
    "ResultsFileError",
    "Scenario",
    "ScenarioError",
    "SetupNote",
    "SetupWarning",
    "SimSettings",
    "Task",
    "TuningError",
    "__version__",
    "equilibrium",
    "feedforward_input",
    "load_scenario",
    "run_atlas",
    "simulate",
    "simulate_many",
    "stability",
    "tune",
]
