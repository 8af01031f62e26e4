"""Runs on a plant: :func:`simulate` (one) and :func:`simulate_many` (a batch).

Both take the plant as one value (:class:`~musculo.run.plant.Plant`, or the
words ``"builtin"`` and ``"mujoco"``); the built-in runs go to the compiled
kernel of :mod:`musculo.sim`, in SIMD lanes where they can, and MuJoCo runs
one ``MjData`` per thread.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from ..config.controller import ControllerConfig
from ..config.scenario import Scenario
from ..sim.batch import BatchResult, check_overrides
from ..sim.pipeline import run_overrides
from ..sim.prepare import resolve
from ..sim.result import Result
from .plant import Plant

__all__ = ["simulate", "simulate_many"]


def simulate(
    scenario: Scenario | str,
    controller: str | ControllerConfig | None = None,
    *,
    plant: Plant | str = "builtin",
) -> Result:
    """Simulate one scenario with one controller and return its :class:`Result`.

    Parameters
    ----------
    scenario : Scenario or str
        A scenario, a registered name (``"swing-up"``) or a TOML path.
    controller : str or ControllerConfig, optional
        ``"proposed"``, ``"feedforward"`` or ``"feedback"`` (the scenario's
        controller of that kind), or a :class:`ControllerConfig`. Default:
        the scenario's first controller.
    plant : Plant or {"builtin", "mujoco"}
        What is simulated: the built-in arm, or MuJoCo (needs the ``mujoco``
        extra) stepping the scenario's exported arm (``"mujoco"``) or a
        user's model (``Plant.mujoco("arm.xml", end_site="tip")``), with the
        same sampling, delay and recording.

    Returns
    -------
    Result
        The recorded time series. A run that diverges returns with
        ``result.diverged`` set and ``result.reason`` saying why; it does not
        raise.

    Raises
    ------
    ScenarioError, ParameterError, GeometryError, PlantError
        For a scenario, controller or plant that cannot run, naming the field.
    """
    plant = Plant.planar_of(plant)
    scenario, ctrl = resolve(scenario, controller)
    return plant.prepare(scenario, ctrl).run()


def simulate_many(
    scenario: Scenario | str,
    overrides: Sequence[Mapping[str, Any]],
    controller: str = "proposed",
    *,
    trajectories: bool = False,
    workers: int | None = None,
    progress: Callable[[int, int], Any] | None = None,
    plant: Plant | str = "builtin",
) -> BatchResult:
    """Simulate one scenario once per override, in parallel; one metrics row per override.

    Parameters
    ----------
    scenario : Scenario or str
        The base scenario: a :class:`~musculo.Scenario`, a registered name or
        a TOML path.
    overrides : list of dict
        One dict per run, keyed like the TOML file with dotted names
        (``"estimate.mass"``, ``"controller.kp"``, ``"task.x0"``,
        ``"arm.mass"``, ``"controller.delay"`` in s, ...); ``controller.KEY``
        addresses the controller of kind ``controller``. ``{}`` is the base
        scenario itself.
    controller : str
        The controller kind every run uses: ``"proposed"``, ``"feedforward"``
        or ``"feedback"``.
    trajectories : bool
        Also return every run's full :class:`~musculo.Result` in
        ``.results`` (memory: runs x samples).
    workers : int, optional
        Number of threads (cores); default all that numba uses.
    progress : callable, optional
        Called as ``progress(done, total)`` after each block of runs, once
        every run is prepared (checked), in this thread.
    plant : Plant or {"builtin", "mujoco"}
        As for :func:`simulate`. Built-in runs of one shape go side by side
        in SIMD lanes; MuJoCo runs step their own ``MjData`` of the one
        model, one run per thread. On a user's model an override of the
        scenario's ``arm`` or ``muscles`` is refused (the model is the plant).

    Returns
    -------
    BatchResult
        One row per override, in order: the override's keys and values, the
        metrics of :meth:`musculo.Result.metrics` and ``reason``. A diverged
        run has ``diverged=True`` and its ``reason``; it does not stop the
        others. Each row's metrics equal those of :func:`simulate` of that
        override on the same plant.

    Raises
    ------
    ScenarioError
        For the first bad override (unknown key, wrong shape, a delay that is
        negative or not a whole number of periods, an unreachable target...),
        naming its index in the list and the key, as soon as preparing the
        runs reaches it. The first runs start in lanes while the others are
        prepared (:mod:`musculo.sim.pipeline`); a batch refused so returns
        nothing and says only its error: no note, no progress.

    Warns
    -----
    SetupNote, SetupWarning
        What preparing the runs says (a user model's timestep replaced, the
        masses the controller believes, a tension limit too low), each once
        for the batch and followed by the number of runs it concerns
        (``(40 of 40 runs)``); a number that differs between the runs is
        given as its range (``masses [1.3 to 1.7, 0.9] kg``). A batch refused
        for a bad override says only its error.
    """
    plant = Plant.planar_of(plant)
    items = check_overrides(overrides)
    return run_overrides(
        scenario,
        items,
        controller,
        plant=plant.source,
        trajectories=trajectories,
        workers=workers,
        progress=progress,
    )
