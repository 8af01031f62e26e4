"""Runs on a plant: :func:`simulate` (one) and :func:`simulate_many` (a batch).

This layer sits above both plants: the built-in compiled kernel
(:mod:`musculo.sim`) and MuJoCo (:mod:`musculo.mujoco`, imported only when
asked for). :func:`plant_source` turns the user's words (``plant="mujoco"``,
``model=...``) into what the lower layers take: None for the built-in
plant, or a plant source whose ``prepare(scenario, controller)`` packs a run
(:class:`musculo.mujoco.plant.MujocoSource`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .config.controller import ControllerConfig
from .config.scenario import Scenario
from .errors import PlantError
from .sim import batch
from .sim.prepare import prepare, resolve
from .sim.result import Result

__all__ = ["MODEL_SETTINGS", "PLANTS", "plant_source", "simulate", "simulate_many"]

#: The plants a run can use.
PLANTS = ("builtin", "mujoco")


#: What a user's MuJoCo model may be given with (``model_settings`` of :func:`plant_source`).
MODEL_SETTINGS = ("axis_tolerance", "end_offset", "model_options")


def plant_source(
    plant: str = "builtin",
    model: str | Path | None = None,
    end_site: str | None = None,
    allow_horizontal: bool = False,
    **model_settings,
):
    """The plant of ``plant`` as the lower layers take it: None (built-in) or a MuJoCo source.

    A user's ``model`` file is read and checked here, once.
    ``model_settings`` are :data:`MODEL_SETTINGS`: ``axis_tolerance`` (deg,
    the largest angle between its hinge axes, default 10), ``end_offset``
    (the end point in the frame of the elbow's body, 3 floats in m) and
    ``model_options`` (keep its timestep and integrator), as for
    :meth:`musculo.mujoco.plant.MujocoSource.load`.

    Raises
    ------
    PlantError
        For an unknown plant, or ``model``, ``end_site``, ``allow_horizontal``
        and the model settings where they mean nothing.
    """
    if not isinstance(plant, str) and hasattr(plant, "prepare"):
        if model is not None or end_site is not None or allow_horizontal or model_settings:
            raise PlantError("a plant source carries its own model and settings", field="model, end_site")
        return plant  # already a source (MujocoSource.load)
    if not isinstance(plant, str) or plant not in PLANTS:
        raise PlantError(f"must be 'builtin' or 'mujoco', got {plant!r}", field="plant")
    for key in model_settings:
        if key not in MODEL_SETTINGS:
            raise PlantError(f"unknown; a model takes {', '.join(MODEL_SETTINGS)}", field=key)
    given = [k for k, v in model_settings.items() if v is not None and v is not False]
    if plant == "builtin":
        if model is not None or end_site is not None:
            raise PlantError("only with plant='mujoco'", field="model, end_site")
        if allow_horizontal or given:
            field = "allow_horizontal" if allow_horizontal else given[0]
            raise PlantError("only with a user model (plant='mujoco', model=...)", field=field)
        return None
    if (allow_horizontal or given) and model is None:
        field = "allow_horizontal" if allow_horizontal else given[0]
        raise PlantError("only with a user model (plant='mujoco', model=...)", field=field)
    from .mujoco.plant import MujocoSource

    settings = {k: v for k, v in model_settings.items() if v is not None}
    return MujocoSource.load(model, end_site, allow_horizontal=allow_horizontal, **settings)


def simulate(
    scenario: Scenario | str,
    controller: str | ControllerConfig | None = None,
    *,
    plant: str = "builtin",
    model: str | None = None,
    end_site: str | None = None,
    allow_horizontal: bool = False,
    **model_settings,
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
    plant : {"builtin", "mujoco"} or a plant source
        Integrate the built-in model, or step MuJoCo (needs the ``mujoco``
        extra) with the same sampling, delay and recording; or a source
        already loaded (:func:`plant_source`).
    model, end_site : str, optional
        With ``plant="mujoco"``: a user's MJCF file and the name of its
        end-point site; default: the scenario's arm exported to MJCF.
    allow_horizontal : bool
        With ``model``: run it even if its gravity is not in the plane of its
        hinges (refused by default).
    **model_settings
        With ``model``: ``axis_tolerance``, ``end_offset``, ``model_options``
        (see :func:`plant_source`).

    Returns
    -------
    Result
        The recorded time series. A run that diverges returns with
        ``result.diverged`` set and ``result.reason`` saying why; it does not
        raise.
    """
    source = plant_source(plant, model, end_site, allow_horizontal, **model_settings)
    scenario, ctrl = resolve(scenario, controller)
    if source is None:
        return prepare(scenario, ctrl).run()
    return source.prepare(scenario, ctrl).run()


def simulate_many(
    scenario: Scenario | str,
    overrides: Sequence[Mapping[str, Any]],
    controller: str = "proposed",
    *,
    trajectories: bool = False,
    workers: int | None = None,
    progress: Callable[[int, int], Any] | None = None,
    plant: str = "builtin",
    model: str | None = None,
    end_site: str | None = None,
    allow_horizontal: bool = False,
    **model_settings,
) -> batch.BatchResult:
    """Simulate one scenario once per override, in parallel; one metrics row per override.

    The arguments are those of :func:`musculo.sim.batch.simulate_many`, and
    ``plant``, ``model``, ``end_site``, ``allow_horizontal`` and the model settings as for
    :func:`simulate`: with ``plant="mujoco"`` every run steps its own
    ``MjData`` of the one model, one run per thread. On a user's ``model``
    an override of the scenario's ``arm`` or ``muscles`` is refused (the
    model is the plant).

    Returns
    -------
    BatchResult
        One row per override, in order; each row's metrics equal those of
        :func:`simulate` of that override on the same plant.
    """
    source = plant_source(plant, model, end_site, allow_horizontal, **model_settings)
    return batch.simulate_many(
        scenario,
        overrides,
        controller,
        trajectories=trajectories,
        workers=workers,
        progress=progress,
        plant=source,
    )
