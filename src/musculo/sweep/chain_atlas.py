"""An atlas of permissible mass and centre-of-mass errors on a chain arm: :func:`run_chain_atlas`.

At each error rate r, ``samples`` controllers believe every body (each body
of the model with a mass and a name) wrong, body by body, in the vocabulary
of the planar atlas (:mod:`musculo.sweep.atlas`: every estimate is the true
value times (1 + u), u uniform in [-r, r]):

* its mass (and inertia) times a factor 1 + u drawn from [1 - r, 1 + r]
  (``estimate.mass_scale.BODY``);
* its centre of mass at (1 + u') times its true offset from the body's
  frame, u' drawn on its own from [-r, r]: the offset is MuJoCo's
  ``body_ipos`` (m, in the body's frame; the body's origin is usually its
  joint), so the believed point moves along the line from the body's origin
  through the true one, as the planar atlas scales a link's centre-of-mass
  distance from its joint. ``estimate.com.BODY`` is the believed point
  [x, y, z] (m, in the body's frame, as :class:`~musculo.config.chain.ChainEstimate`
  reads it), ``com_scale.BODY`` its factor 1 + u'. A body whose centre of
  mass is at its origin has nothing to scale and is believed where it is.

The draws are seeded by the atlas's seed and the draw's index (rate by
rate, sample by sample), so a draw is the same wherever and whenever it
runs, and rate 0 is the model itself. Every run is a row of a chain sweep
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

__all__ = ["ChainAtlas", "draw", "drawn_bodies", "run_chain_atlas"]


@dataclass(frozen=True, eq=False)
class ChainAtlas:
    """The share of runs that hold, per mass-error rate and controller.

    Attributes
    ----------
    scenario, model : str
    rates : tuple of float
        The error rates r (factors in [1 - r, 1 + r] per body, on its mass and its centre of mass's offset).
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


def drawn_bodies(chain) -> tuple[tuple[str, ...], np.ndarray]:
    """The bodies whose mass and centre of mass an atlas draws, and their true centre-of-mass offsets.

    Parameters
    ----------
    chain : ChainModel

    Returns
    -------
    (names, offsets)
        Every body of the model with a mass and a name, in the model's
        order, and (bodies, 3) their centres of mass in their own frames
        (``body_ipos``), m.
    """
    model = chain.model
    ids = [b for b in range(1, model.nbody) if model.body_mass[b] > 0 and model.body(b).name]
    return tuple(model.body(b).name for b in ids), np.array([model.body_ipos[b] for b in ids], dtype=float)


def draw(seed: int, index: int, rate: float, bodies: int) -> tuple[np.ndarray, np.ndarray]:
    """One draw of an atlas: per body its mass factor and its centre of mass's factor, each in [1 - r, 1 + r].

    Parameters
    ----------
    seed : int
        The atlas's seed.
    index : int
        The draw's index (rate by rate, sample by sample), whatever the controllers and delays.
    rate : float
        The error rate r.
    bodies : int
        How many bodies (:func:`drawn_bodies`).

    Returns
    -------
    (mass, com) : two (bodies,) arrays
        Exactly 1 at rate 0. The mass factors come first from the draw's
        generator, so they are the same whether or not the centres of mass are drawn.
    """
    rng = np.random.default_rng([int(seed), int(index)])
    mass = rng.uniform(1 - rate, 1 + rate, bodies)
    com = rng.uniform(1 - rate, 1 + rate, bodies)
    return mass, com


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
    bodies, offsets = drawn_bodies(chain)
    overrides, labels = [], []
    index = 0
    for r in rates:
        for s in range(samples):
            mass, com = draw(seed, index, r, len(bodies))
            errors = {f"estimate.mass_scale.{b}": float(f) for b, f in zip(bodies, mass, strict=True)}
            points = {
                f"estimate.com.{b}": (offsets[i] * com[i]).tolist() for i, b in enumerate(bodies)
            }
            scales = {f"com_scale.{b}": float(f) for b, f in zip(bodies, com, strict=True)}
            for k in kinds:
                overrides.append({"controller.kind": k, **errors, **points})
                labels.append({"error_rate": r, "sample": s, **scales})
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
