"""Exact local stability of the sampled, delayed loop: equilibrium, map, spectrum, margin (SPEC sec. 10).

The loop the kernel simulates is a map over one control period Ts: the
plant integrated with the output held, the controller acting on the view of
D = T / Ts samples earlier and on the error integral (a left sum). Near its
equilibrium it is a linear map of finite dimension whose eigenvalues decide
stability and give the decay rate, with no approximation of the delay.

:func:`stability` finds that equilibrium, linearises and reads the spectrum,
one module a step:

1. **Equilibrium** (:mod:`.equilibrium`, :func:`loop_equilibrium`): the arm
   at rest, the integral at its steady value, by Newton's method on the
   period map itself.
2. **Linearisation** (:mod:`.linearise`, :func:`linearise`): central
   differences of the compiled period map and control law
   (:mod:`musculo.sim.loop_maps`, built from the kernel's own functions):
   A = dPhi/ds, B = dPhi/du, C = du/ds_{k-D}, C0 = du/ds_k, E = du/dz,
   P = de/ds_{k-D}.
3. **The map** ds_{k+1} = (A + B C0) ds_k + B C ds_{k-D} + B E dz_k,
   dz_{k+1} = dz_k + Ts P ds_{k-D}, over X_k = (ds_k, ..., ds_{k-D}, dz_k):
   exactly the linearisation of the kernel's recursion, index for index
   (the controller at sample k sees sample k - D, uses z_k, and z_{k+1}
   adds the error of sample k - D). Integral components whose Ki is 0 do
   not feed back and are left out (their eigenvalue 1 belongs to no motion
   of the arm), and a controller without feedback has no delayed part.
   Its spectrum (:mod:`.margin`): :class:`musculo.analysis.delay_map.DelayMap`,
   at one delay (:class:`StabilityResult`, :mod:`.result`) or at every delay
   at once (:class:`DelayMargin`).

:func:`stability_chart` (:mod:`.chart`) gives the verdict over a grid of two
overrides.

When the map is not differentiable at the equilibrium the verdict is
**one-sided**: a limit that switches there (a tension exactly at 0 N or at
alpha_max, v at its threshold: found when the finite-difference stencil
changes which limits act), and always with Hill-type muscles, whose
activation time constant switches at ctrl = act (tau_act rising, tau_deact
falling; SPEC sec. 4b), which holds at every rest. For Hill-type muscles
both sides are analysed (every activation rising, every one falling: the
derivative of the rate is taken with one time constant for both
directions, the same equations otherwise), and the verdict is "stable"
only when both are (the loop itself is piecewise linear there, each muscle
on its own side: the simulated decays of the tests lie between the two
sides' rates, which is observed, not proven). For a limit that switches
at the equilibrium the central differences give the mean of its two
sides, and the verdict is not decisive; ``one_sided_reason`` says which
limit. A limit that acts strictly (a muscle held at 0 N whose
demand is below zero, v < 1 with one largest demand) leaves the map smooth
near the equilibrium: the verdict is two-sided, and holds for
perturbations small enough to keep those limits as they are; the result
lists them with their margins.

The map is that of SPEC sec. 6: a camera frame at every sample, no noise.
A camera period longer than Ts or camera or muscle noise (sec. 11) is
refused, naming its field (:func:`check_plain_camera`).
"""

from __future__ import annotations

from ...config.controller import ControllerConfig
from ...config.scenario import Scenario
from ...errors import ParameterError
from ...run.plant import Plant
from ...sim.prepare import resolve
from .analyse import analyse as _analyse
from .analyse import check_plain_camera
from .chart import (
    MAX_CHART_AXIS,
    ChartEstimate,
    StabilityChart,
    chart_estimate,
    check_chart,
    stability_chart,
)
from .equilibrium import STEPS, LoopEquilibrium, loop_equilibrium
from .linearise import Linearisation, linearise
from .margin import DEFAULT_MAX_DELAY_S, MAX_DELAY_SAMPLES, DelayMargin, max_samples, search_margin
from .result import StabilityResult, verdict

__all__ = [
    "DEFAULT_MAX_DELAY_S",
    "MAX_CHART_AXIS",
    "MAX_DELAY_SAMPLES",
    "STEPS",
    "ChartEstimate",
    "DelayMargin",
    "Linearisation",
    "LoopEquilibrium",
    "StabilityChart",
    "StabilityResult",
    "chart_estimate",
    "check_chart",
    "check_plain_camera",
    "delay_margin",
    "linearise",
    "loop_equilibrium",
    "stability",
    "stability_chart",
]

def stability(
    scenario: Scenario | str,
    controller: str | ControllerConfig | None = None,
    *,
    margin: bool = False,
    max_delay: float | None = None,
    plant: Plant | str = "builtin",
) -> StabilityResult:
    """The local stability of ``scenario``'s closed loop at its equilibrium (see the module docstring).

    Parameters
    ----------
    scenario : Scenario or str
        A scenario, a registered name or a TOML path; ideal or Hill-type
        muscles.
    controller : str or ControllerConfig, optional
        The controller (default the scenario's first).
    margin : bool
        Also search the delay margin (:func:`delay_margin`).
    max_delay : float, optional
        With ``margin``: the longest delay searched, s (default
        :data:`DEFAULT_MAX_DELAY_S`).
    plant : Plant or {"builtin", "mujoco"}
        The plant whose loop is linearised, as for :func:`musculo.simulate`:
        the built-in arm, or a MuJoCo model (the scenario's arm exported, or
        a user's model in its own plane of motion), whose period map is
        ``mj_step`` over the substeps (:mod:`musculo.mujoco.plant_maps`).

    Returns
    -------
    StabilityResult
        With ``found=False`` and a reason when the loop has no equilibrium.

    Raises
    ------
    ParameterError
        For a camera period or noise (:func:`check_plain_camera`), a
        ``max_delay`` that is not a positive number of s or spans more than
        :data:`MAX_DELAY_SAMPLES` periods, or a delay whose map is too large
        to read (field ``controller.delay``).

    Examples
    --------
    >>> import musculo
    >>> r = musculo.stability("swing-down")
    >>> r.stable, round(r.decay_time_s, 1)  # s: the slowest mode, the integral's, at T = 0.3 s
    (True, 13.7)
    >>> musculo.stability("swing-down", margin=True, max_delay=2.0).margin.margin_s  # 1 ms samples
    0.565
    """
    source = Plant.planar_of(plant).source
    sc, ctrl = resolve(scenario, controller)
    period = sc.sim.control_period
    upto = max_samples(max_delay, period) if margin else 0
    a = _analyse(sc, ctrl, source)
    D = ctrl.delay_samples(period)
    found = a.equilibrium.found
    return verdict(a, D, search_margin(a.maps, a.loop.feedback, a.period, upto) if margin and found else None)


def delay_margin(
    scenario: Scenario | str,
    controller: str | ControllerConfig | None = None,
    *,
    max_delay: float | None = None,
    plant: Plant | str = "builtin",
) -> DelayMargin:
    """The delays (whole samples, up to ``max_delay`` s) at which the scenario's equilibrium is stable.

    The equilibrium and its linearisation do not depend on the delay (at
    rest the delayed view is the current one); the number of unstable
    eigenvalues at every delay comes from the count without delay and the
    frequencies where the loop's gain crosses 1
    (:meth:`~musculo.analysis.delay_map.DelayMap.unstable_counts`), so the
    whole range costs about as much as one delay.

    Parameters
    ----------
    scenario, controller : as for :func:`stability`.
    max_delay : float, optional
        The longest delay searched, s (default :data:`DEFAULT_MAX_DELAY_S`).
    plant : Plant or {"builtin", "mujoco"}
        The plant, as for :func:`stability`.

    Returns
    -------
    DelayMargin

    Raises
    ------
    ParameterError
        For a ``max_delay`` that is not a positive number of s, or that spans
        more than :data:`MAX_DELAY_SAMPLES` periods (field ``max_delay``); or,
        with no field to blame, when the loop has no equilibrium.
    """
    source = Plant.planar_of(plant).source
    sc, ctrl = resolve(scenario, controller)
    upto = max_samples(max_delay, sc.sim.control_period)
    a = _analyse(sc, ctrl, source)
    if not a.equilibrium.found:
        raise ParameterError(f"no equilibrium: {a.equilibrium.reason}")
    return search_margin(a.maps, a.loop.feedback, a.period, upto)
