"""An atlas of permissible mass errors on a chain arm: :func:`run_chain_atlas`.

At each error rate r, ``samples`` controllers believe every body's mass
wrong by a factor drawn uniformly from [1 - r, 1 + r], body by body (seeded
by the atlas's seed and the run's index, so a run is the same wherever and
whenever it runs). Every run is a row of a chain sweep
(:func:`~musculo.sweep.chain_sweep.run_chain_sweep`: designed before any
runs, appended as it finishes, resumable); the atlas says, per rate and
controller, how many runs held the end point within ``tolerance`` of the
target at the end, and their median final error.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config.checks import scalar, whole
from ..errors import ScenarioError
from ..files import write_text
from ..run.chain import chain_plant, chain_scenario
from .chain_sweep import MAX_CHAIN_RUNS, run_chain_sweep
from .grid import Grid

__all__ = ["ChainAtlas", "run_chain_atlas"]


@dataclass(frozen=True, eq=False)
class ChainAtlas:
    """The share of runs that hold, per mass-error rate and controller.

    Attributes
    ----------
    scenario, model : str
    rates : tuple of float
        The error rates r (a factor in [1 - r, 1 + r] per body).
    controllers : tuple of str
    held : dict
        controller -> list, per rate, of the share of runs within ``tolerance`` at the end.
    median_error_m : dict
        controller -> list, per rate, of the median final error, m.
    samples : int
    tolerance : float
        m.
    rows : list of dict
        Every run's row.
    """

    scenario: str
    model: str
    rates: tuple
    controllers: tuple
    held: dict
    median_error_m: dict
    samples: int
    tolerance: float
    rows: list

    def summary(self) -> str:
        """A table: per rate, each controller's share of runs that hold."""
        head = (
            f"{self.scenario} on {self.model}: {self.samples} runs per rate, "
            f"held within {1e3 * self.tolerance:g} mm"
        )
        lines = [head, "  rate  " + "  ".join(f"{c:>14s}" for c in self.controllers)]
        for i, r in enumerate(self.rates):
            cells = [f"{100 * self.held[c][i]:13.0f}%" for c in self.controllers]
            lines.append(f"  {r:4.2f}  " + "  ".join(cells))
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON (the runs' rows are in the results file)."""
        return {
            "scenario": self.scenario,
            "model": self.model,
            "rates": list(self.rates),
            "controllers": list(self.controllers),
            "held": self.held,
            "median_error_m": self.median_error_m,
            "samples": self.samples,
            "tolerance_m": self.tolerance,
        }

    def save(self, folder: str | Path) -> Path:
        """Write ``atlas.json`` into ``folder`` (created), atomically; the folder."""
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        write_text(out / "atlas.json", json.dumps(self.to_dict(), indent=2) + "\n")
        return out

    def plot(self, path: str | Path | None = None):
        """The share of runs that hold against the error rate, one line per controller; a Figure."""
        from ..figures.chain import plot_chain_atlas

        return plot_chain_atlas(self, path=path)


def run_chain_atlas(
    scenario,
    *,
    plant,
    error_rates: Sequence[float],
    samples: int,
    out: str | Path,
    seed: int = 0,
    controllers: Sequence[str] = ("proposed", "feedforward"),
    tolerance: float = 0.0125,
    workers: int | None = None,
    progress=True,
) -> ChainAtlas:
    """The atlas of the module's docstring, its runs in ``out``/runs.csv.

    Parameters
    ----------
    scenario : ChainScenario, str or Path
    plant : Plant
        A chain plant.
    error_rates : sequence of float
        Each in [0, 0.9].
    samples : int
        Runs per rate and controller.
    out : str or Path
        The atlas's folder (``runs.csv``, ``atlas.json``); its runs resume.
    seed : int
    controllers : sequence of str
        "proposed", "feedforward".
    tolerance : float
        The final error that counts as held, m.
    workers : int, optional
        Local threads.
    progress : bool or callable
        As for :func:`run_chain_sweep`.

    Returns
    -------
    ChainAtlas

    Raises
    ------
    ScenarioError, ParameterError, PlantError, ResultsFileError
        Before anything runs, as :func:`run_chain_sweep`; a bad rate, count or controller, named.
    """
    chain = chain_plant(plant).chain
    base = chain_scenario(scenario)
    rates = tuple(scalar(f"error_rates[{i}]", r, nonnegative=True) for i, r in enumerate(error_rates))
    if not rates or any(r > 0.9 for r in rates):
        raise ScenarioError("give error rates in [0, 0.9]", field="error_rates")
    whole("samples", samples, low=1, error=ScenarioError)
    kinds = tuple(controllers)
    if not kinds or any(k not in ("proposed", "feedforward") for k in kinds):
        raise ScenarioError(f"expected proposed and/or feedforward, got {list(kinds)}", field="controllers")
    tolerance = scalar("tolerance", tolerance, positive=True)
    total = len(rates) * samples * len(kinds)
    if total > MAX_CHAIN_RUNS:
        raise ScenarioError(f"{total:,} runs; at most {MAX_CHAIN_RUNS:,}", field="samples")
    model = chain.model
    bodies = [
        model.body(b).name for b in range(1, model.nbody) if model.body_mass[b] > 0 and model.body(b).name
    ]
    overrides, labels = [], []
    index = 0
    for r in rates:
        for s in range(samples):
            rng = np.random.default_rng([int(seed), index])
            factors = rng.uniform(1 - r, 1 + r, len(bodies))
            errors = {f"estimate.mass_scale.{b}": float(f) for b, f in zip(bodies, factors, strict=True)}
            for k in kinds:
                overrides.append({"controller.kind": k, **errors})
                labels.append({"error_rate": r, "sample": s})
            index += 1
    grid = Grid(overrides=overrides, labels=labels, axes=("error_rate",), name="atlas")
    folder = Path(out)
    rows = run_chain_sweep(
        base, grid, plant=plant, out=folder / "runs.csv", workers=workers, progress=progress
    )
    held, median = {}, {}
    for k in kinds:
        held[k], median[k] = [], []
        for r in rates:
            mine = [row for row in rows if row["controller.kind"] == k and math.isclose(row["error_rate"], r)]
            ok = [
                not row["diverged"] and row["final_error_m"] is not None and row["final_error_m"] <= tolerance
                for row in mine
            ]
            held[k].append(float(np.mean(ok)) if ok else 0.0)
            errs = [row["final_error_m"] for row in mine if row["final_error_m"] is not None]
            median[k].append(float(np.median(errs)) if errs else None)
    atlas = ChainAtlas(
        scenario=base.name,
        model=Path(chain.path).name,
        rates=rates,
        controllers=kinds,
        held=held,
        median_error_m=median,
        samples=samples,
        tolerance=tolerance,
        rows=rows,
    )
    atlas.save(folder)
    return atlas
