"""One run: :func:`simulate` resolves the scenario once and hands it to a plant.

It sits above both plants: the built-in compiled kernel
(:mod:`musculo.sim`) and MuJoCo (:mod:`musculo.mujoco`, imported only when
asked for).
"""

from __future__ import annotations

from .config.controller import ControllerConfig
from .config.scenario import Scenario
from .errors import PlantError
from .sim.prepare import prepare, resolve
from .sim.result import Result

__all__ = ["PLANTS", "simulate"]

#: The plants a run can use.
PLANTS = ("builtin", "mujoco")


def simulate(
    scenario: Scenario | str,
    controller: str | ControllerConfig | None = None,
    *,
    plant: str = "builtin",
    model: str | None = None,
    end_site: str | None = None,
    allow_horizontal: bool = False,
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
    plant : {"builtin", "mujoco"}
        Integrate the built-in model, or step MuJoCo (needs the ``mujoco``
        extra) with the same sampling, delay and recording.
    model, end_site : str, optional
        With ``plant="mujoco"``: a user's MJCF file and the name of its
        end-point site; default: the scenario's arm exported to MJCF.
    allow_horizontal : bool
        With ``model``: run it even if its gravity is not in the plane of its
        hinges (refused by default).

    Returns
    -------
    Result
        The recorded time series. A run that diverges returns with
        ``result.diverged`` set and ``result.reason`` saying why; it does not
        raise.
    """
    if plant not in PLANTS:
        raise PlantError(f"must be 'builtin' or 'mujoco', got {plant!r}", field="plant")
    if plant == "builtin" and (model is not None or end_site is not None):
        raise PlantError("only with plant='mujoco'", field="model, end_site")
    if allow_horizontal and model is None:
        raise PlantError("only with a user model (plant='mujoco', model=...)", field="allow_horizontal")
    scenario, ctrl = resolve(scenario, controller)
    if plant == "mujoco":
        from .mujoco.plant import prepare_mujoco

        return prepare_mujoco(
            scenario, ctrl, model=model, end_site=end_site, allow_horizontal=allow_horizontal
        ).run()
    return prepare(scenario, ctrl).run()
