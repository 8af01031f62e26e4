"""Running an arm of any chain of joints: :func:`simulate_chain` and :func:`chain_design` (SPEC sec. 13).

A chain plant is :meth:`musculo.Plant.mujoco` of a model that is not a
planar two-hinge arm (or of any model, with ``hold=`` given); a chain
scenario is a :class:`~musculo.config.chain.ChainScenario` or its TOML file.

>>> import musculo
>>> plant = musculo.Plant.mujoco("myoarm_reach.xml", end_site="IFtip", hold="off-chain")  # doctest: +SKIP
>>> musculo.simulate_chain("reach.toml", plant).summary()  # doctest: +SKIP
"""

from __future__ import annotations

from pathlib import Path

from ..config.chain import ChainScenario
from ..errors import PlantError
from .plant import Plant

__all__ = [
    "chain_controller",
    "chain_design",
    "chain_plant",
    "chain_scenario",
    "chain_stability",
    "simulate_chain",
]


def chain_plant(plant) -> Plant:
    """``plant`` as a chain plant, or a one-line refusal.

    Parameters
    ----------
    plant : Plant
        A plant made by :meth:`Plant.mujoco` of a chain model.

    Returns
    -------
    Plant

    Raises
    ------
    PlantError
        For a plant that is not a chain.
    """
    plant = Plant.of(plant)
    if not plant.is_chain:
        raise PlantError(
            "a chain scenario runs on a chain model: Plant.mujoco(model) of a model that is not a planar "
            "two-hinge arm, or Plant.mujoco(model, hold=()) for any model",
            field="plant",
        )
    return plant


def chain_scenario(scenario) -> ChainScenario:
    """``scenario`` as a :class:`ChainScenario`: itself, or the TOML file it names.

    Parameters
    ----------
    scenario : ChainScenario, str or Path

    Returns
    -------
    ChainScenario

    Raises
    ------
    ScenarioError
        For a file that is missing or not a chain scenario.
    """
    if isinstance(scenario, ChainScenario):
        return scenario
    if isinstance(scenario, (str, Path)):
        return ChainScenario.load(scenario)
    raise PlantError(f"expected a ChainScenario or its file, got {type(scenario).__name__}", field="scenario")


def simulate_chain(scenario, plant):
    """Run a chain scenario on a chain plant: validate, design the feed-forward, run the compiled loop.

    Parameters
    ----------
    scenario : ChainScenario, str or Path
        The scenario, or its TOML file.
    plant : Plant
        A chain plant (:meth:`Plant.mujoco`).

    Returns
    -------
    musculo.mujoco.chain_result.ChainResult
        A run that diverges says so in its ``status``.

    Raises
    ------
    PlantError, ParameterError, ScenarioError
        For a set-up that cannot run, in one line naming the field.
    """
    from ..mujoco.chain_run import prepare_chain

    return prepare_chain(chain_plant(plant).chain, chain_scenario(scenario)).run()


def chain_design(scenario, plant):
    """The feed-forward a chain scenario holds at its target: postures, u_f, its stiffness, weak joints.

    Parameters
    ----------
    scenario : ChainScenario, str or Path
    plant : Plant
        A chain plant.

    Returns
    -------
    musculo.mujoco.chain_run.ChainDesign

    Raises
    ------
    PlantError, ParameterError, ScenarioError
        As :func:`simulate_chain`.
    """
    from ..mujoco.chain_run import design

    return design(chain_plant(plant).chain, chain_scenario(scenario))


def chain_controller(scenario, plant):
    """The chain scenario's controller as a real-time component, one sample per ``step(z, dz)``.

    Parameters
    ----------
    scenario : ChainScenario, str or Path
    plant : Plant
        A chain plant: its model is the controller's geometry.

    Returns
    -------
    musculo.mujoco.chain_live.ChainLiveController

    Raises
    ------
    PlantError, ParameterError, ScenarioError
        As :func:`simulate_chain`.
    """
    from ..mujoco.chain_live import ChainLiveController

    return ChainLiveController(chain_plant(plant).chain, chain_scenario(scenario))


def chain_stability(scenario, plant, **options):
    """The exact local stability of the chain scenario's sampled, delayed loop at its equilibrium.

    Parameters
    ----------
    scenario : ChainScenario, str or Path
    plant : Plant
        A chain plant.
    **options
        ``modes`` and ``method`` of :func:`musculo.mujoco.chain_stability.chain_stability`.

    Returns
    -------
    musculo.mujoco.chain_stability.ChainStability

    Raises
    ------
    PlantError, ParameterError, ScenarioError
        As :func:`simulate_chain`.
    """
    from ..mujoco.chain_stability import chain_stability as analyse

    return analyse(chain_plant(plant).chain, chain_scenario(scenario), **options)
