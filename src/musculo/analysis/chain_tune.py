"""Gains for a chain arm: :func:`tune_chain`, a CMA-ES search of Kp, Kv, Ki that settles by a time.

The feed-forward does not depend on the gains, so it is designed once; each
candidate (Kp, Kv, Ki), one gain for every axis, searched in log10 inside a
box, is a run of the compiled chain loop with the scenario's delay. A
candidate's cost is its end point's error at the end (m) when it is within
``tolerance`` of the target from ``settling_time`` on, else 1 plus the
largest error after ``settling_time`` (a diverged run costs 10). The best
candidate found is run again and reported with its metrics.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config.bounds import CHAIN_TUNE_BUDGETS
from ..config.checks import scalar, whole
from ..config.checks import seed as check_seed
from ..errors import ScenarioError, TuningError
from ..files import write_text
from ..run.chain import chain_plant, chain_scenario

__all__ = ["BOX", "BUDGETS", "ChainTuning", "tune_chain"]

#: The search box of log10 Kp, Kv, Ki (task feedback: N/m, N s/m, N/(m s); joint: per rad).
BOX = ((-1.0, 3.5), (-2.0, 2.5), (-2.0, 3.0))
#: The least and most runs a chain's search may be given (two generations of six; a chain run is slow).
BUDGETS = CHAIN_TUNE_BUDGETS


@dataclass(frozen=True, eq=False)
class ChainTuning:
    """The gains found for a chain scenario, and what they do.

    Attributes
    ----------
    scenario, model : str
    kp, kv, ki : float
        The gains (one for every axis).
    cost : float
        Their cost (the final error, m, when they settle).
    settled : bool
        Whether they keep the end point within ``tolerance`` from ``settling_time`` on.
    settling_time, tolerance : float
        s, m.
    metrics : dict
        The best run's metrics.
    evaluations : int
    """

    scenario: str
    model: str
    kp: float
    kv: float
    ki: float
    cost: float
    settled: bool
    settling_time: float
    tolerance: float
    metrics: dict
    evaluations: int

    def summary(self) -> str:
        """One line: the gains and what they do."""
        verdict = "settles" if self.settled else "does NOT settle"
        return (
            f"{self.scenario} on {self.model}: Kp {self.kp:.4g}, Kv {self.kv:.4g}, Ki {self.ki:.4g} "
            f"{verdict} "
            f"within {1e3 * self.tolerance:g} mm by {self.settling_time:g} s; final error "
            f"{1e3 * self.metrics['final_error_m']:.3g} mm ({self.evaluations} runs)"
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON, SI units."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    def save(self, folder: str | Path) -> Path:
        """Write ``tuning.json`` into ``folder`` (created), atomically; the folder."""
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        write_text(out / "tuning.json", json.dumps(self.to_dict(), indent=2, default=float) + "\n")
        return out

    def plot(self, path: str | Path | None = None):
        """The gains as three bars (log scale); a matplotlib Figure."""
        from ..figures.chain import plot_chain_tuning

        return plot_chain_tuning(self, path=path)


def _cost(result, settling_time: float, tolerance: float) -> float:
    if result.diverged:
        return 10.0
    e = result.error()
    late = e[result.t >= settling_time - 1e-12]
    if len(late) and float(np.max(late)) <= tolerance:
        return float(e[-1])
    return 1.0 + float(np.max(late)) if len(late) else 10.0


def tune_chain(
    scenario,
    plant,
    settling_time: float,
    *,
    tolerance: float = 0.0125,
    seed: int = 0,
    budget: int = 120,
    progress=None,
) -> ChainTuning:
    """Search the gains of a chain scenario's proposed controller (see the module's docstring).

    Parameters
    ----------
    scenario : ChainScenario, str or Path
    plant : Plant
        A chain plant.
    settling_time : float
        From this time on the end point must stay within ``tolerance``, s (inside the duration).
    tolerance : float
        m.
    seed : int
        The search's seed: the same seed gives the same gains.
    budget : int
        Runs at most, 12 to 100,000.
    progress : callable, optional
        Called with (runs done, budget).

    Returns
    -------
    ChainTuning

    Raises
    ------
    ScenarioError
        Bad arguments, or the feed-forward alone (no gains to tune), named.
    TuningError
        When no gains in the box settle within the budget (the best is said).
    """
    import cma

    from ..mujoco.chain_run import prepare_chain

    chain = chain_plant(plant).chain
    base = chain_scenario(scenario)
    if base.controller.kind != "proposed":
        raise ScenarioError("the feed-forward alone has no gains to tune", field="controller.kind")
    settling_time = scalar("settling_time", settling_time, positive=True)
    if not settling_time < base.task.duration:
        raise ScenarioError(f"must be below the duration, {base.task.duration:g} s", field="settling_time")
    tolerance = scalar("tolerance", tolerance, positive=True)
    budget = whole("budget", budget, low=BUDGETS[0], high=BUDGETS[1], error=ScenarioError)
    seed = check_seed("seed", seed)
    prepared = prepare_chain(chain, base)  # the design, once
    d = len(prepared.control.yd)
    runs = 0
    best = (math.inf, None)

    def evaluate(x) -> float:
        nonlocal runs, best
        kp, kv, ki = (10.0 ** float(v) for v in x)
        control = prepared.control._replace(kp=np.full(d, kp), kv=np.full(d, kv), ki=np.full(d, ki))
        result = dataclasses.replace(prepared, control=control).run()
        cost = _cost(result, settling_time, tolerance)
        runs += 1
        if cost < best[0]:
            best = (cost, (kp, kv, ki, result))
        if progress is not None:
            progress(runs, budget)
        return cost

    lo = [b[0] for b in BOX]
    hi = [b[1] for b in BOX]
    start = [
        math.log10(max(base.controller.kp[0], 1e-9)),
        math.log10(max(base.controller.kv[0], 1e-9)),
        math.log10(max(base.controller.ki[0], 1e-9)),
    ]
    start = [min(max(v, a), b) for v, a, b in zip(start, lo, hi, strict=True)]
    options = {"bounds": [lo, hi], "seed": seed + 1, "verbose": -9, "popsize": 6, "maxfevals": budget}
    es = cma.CMAEvolutionStrategy(start, 0.5, options)
    while not es.stop() and runs + es.popsize <= budget:
        xs = es.ask()
        es.tell(xs, [evaluate(x) for x in xs])
    cost, found = best
    kp, kv, ki, result = found
    settled = cost < 1.0
    tuning = ChainTuning(
        scenario=base.name,
        model=Path(chain.path).name,
        kp=kp,
        kv=kv,
        ki=ki,
        cost=cost,
        settled=settled,
        settling_time=settling_time,
        tolerance=tolerance,
        metrics=result.metrics(),
        evaluations=runs,
    )
    if not settled:
        raise TuningError(
            f"no gains in the box settle within {1e3 * tolerance:g} mm by {settling_time:g} s "
            f"in {runs} runs; "
            f"the best: {tuning.summary()}",
            field="settling_time",
        )
    return tuning
