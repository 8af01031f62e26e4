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
runs, and rate 0 is the model itself. Each draw runs with each controller
and, for the proposed controller, with each of ``delays`` (default its own):
the feed-forward alone measures nothing, so its run of a draw is the same
under every delay and runs once (its rows' ``delay`` is empty).

Every run is a row of a chain sweep
(:func:`~musculo.sweep.chain_sweep.run_chain_sweep`: designed before any
runs, appended as it finishes, resumable, on local threads or a dask
cluster); the atlas says, per controller,
delay and rate, how many runs **held** the end point within ``tolerance`` of
the target at the end (not diverged), and their median final error. The
**permissible error rate** of a controller and delay is, as in the planar
atlas, the largest rate up to which every rate holds in at least 95 % of
its runs.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config.checks import scalar, whole, whole_periods
from ..errors import MusculoError, ScenarioError
from ..files import write_text
from ..run.chain import chain_plant, chain_scenario
from .atlas import SUCCESS_LEVEL  # a rate is permissible by the planar atlas's rule
from .chain_sweep import MAX_CHAIN_RUNS, run_chain_sweep
from .cluster import CONNECT_TIMEOUT
from .grid import Grid

__all__ = ["MAX_DELAYS", "ChainAtlas", "check_delays", "draw", "drawn_bodies", "run_chain_atlas"]


#: The columns of ``summary.csv``.
SUMMARY_KEYS = ("line", "controller", "delay", "error_rate", "runs", "held", "diverged", "held_share",
                "median_error_m")  # fmt: skip


@dataclass(frozen=True, eq=False)
class ChainAtlas:
    """The share of runs that hold, per controller, delay and error rate.

    Attributes
    ----------
    scenario, model : str
    rates : tuple of float
        The error rates r (factors in [1 - r, 1 + r] per body, on its mass and its centre of mass's offset).
    controllers : tuple of str
    delays : tuple of float
        The delays the proposed controller ran with, s.
    held : dict
        (controller, delay) -> list, per rate, of the share of runs within
        ``tolerance`` at the end; the feed-forward's delay is None (it measures nothing).
    median_error_m : dict
        (controller, delay) -> list, per rate, of the median final error, m (None: no run ended).
    permissible : dict
        (controller, delay) -> the permissible error rate, or None (it fails at the first rate).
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
    delays: tuple
    held: dict
    median_error_m: dict
    permissible: dict
    samples: int
    tolerance: float
    rows: list

    @property
    def lines(self) -> list[tuple[str, float | None]]:
        """The (controller, delay) pairs, in the order of the controllers and delays."""
        return list(self.held)

    @staticmethod
    def label(kind: str, delay: float | None) -> str:
        """How a (controller, delay) pair is named in tables and figures."""
        return kind if delay is None else f"{kind}, T = {delay:g} s"

    def table(self) -> list[dict]:
        """The lines of ``summary.csv``: one per controller, delay and rate, then each permissible rate."""
        out = []
        for kind, delay in self.lines:
            for i, r in enumerate(self.rates):
                mine = [row for row in self.rows if _belongs(row, kind, delay, r)]
                out.append(
                    {
                        "line": "rate",
                        "controller": kind,
                        "delay": delay,
                        "error_rate": r,
                        "runs": len(mine),
                        "held": sum(_held(row, self.tolerance) for row in mine),
                        "diverged": sum(bool(row["diverged"]) for row in mine),
                        "held_share": self.held[kind, delay][i],
                        "median_error_m": self.median_error_m[kind, delay][i],
                    }
                )
        for kind, delay in self.lines:
            out.append(
                {
                    "line": "permissible",
                    "controller": kind,
                    "delay": delay,
                    "error_rate": self.permissible[kind, delay],
                }
            )
        return out

    def summary(self) -> str:
        """Per rate, each controller's (and delay's) share of runs that hold; then the permissible rates."""
        head = (
            f"{self.scenario} on {self.model}: {self.samples} runs per rate, "
            f"held within {1e3 * self.tolerance:g} mm"
        )
        names = [self.label(*key) for key in self.lines]
        width = max(14, *(len(n) for n in names))
        lines = [head, "  rate  " + "  ".join(f"{n:>{width}s}" for n in names)]
        for i, r in enumerate(self.rates):
            cells = [f"{100 * self.held[key][i]:{width - 1}.0f}%" for key in self.lines]
            lines.append(f"  {r:4.2f}  " + "  ".join(cells))
        for key in self.lines:
            rate = self.permissible[key]
            said = "none (fails at the first rate)" if rate is None else f"{100 * rate:g} %"
            lines.append(f"{self.label(*key)}: permissible error rate {said}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON (the runs' rows are in the results file)."""
        return {
            "scenario": self.scenario,
            "model": self.model,
            "rates": list(self.rates),
            "controllers": list(self.controllers),
            "delays_s": list(self.delays),
            "samples": self.samples,
            "tolerance_m": self.tolerance,
            "permissible": [
                {"controller": k, "delay_s": d, "rate": rate} for (k, d), rate in self.permissible.items()
            ],
            "table": self.table(),
        }

    def save(self, folder: str | Path) -> Path:
        """Write ``atlas.json`` and ``summary.csv`` into ``folder`` (created), atomically; the folder."""
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        write_text(out / "atlas.json", json.dumps(self.to_dict(), indent=2) + "\n")
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(SUMMARY_KEYS)
        for line in self.table():
            w.writerow(["" if line.get(k) is None else line.get(k) for k in SUMMARY_KEYS])
        write_text(out / "summary.csv", buf.getvalue())
        return out

    def plot(self, path: str | Path | None = None):
        """The share of runs that hold against the error rate, one line per controller and delay; a Figure."""
        from ..figures.chain import plot_chain_atlas

        return plot_chain_atlas(self, path=path)


def _held(row: dict, tolerance: float) -> bool:
    err = row["final_error_m"]
    return not row["diverged"] and err is not None and math.isfinite(err) and err <= tolerance


def _belongs(row: dict, kind: str, delay: float | None, rate: float) -> bool:
    if row["controller.kind"] != kind or not math.isclose(row["error_rate"], rate):
        return False
    return (
        (row["delay"] is None)
        if delay is None
        else (row["delay"] is not None and math.isclose(row["delay"], delay))
    )


def check_delays(delays, scenario) -> tuple[float, ...]:
    """An atlas's delays, checked before anything runs: distinct, whole control periods, shorter than the run.

    Parameters
    ----------
    delays : sequence of float
        s.
    scenario : ChainScenario

    Returns
    -------
    tuple of float

    Raises
    ------
    ScenarioError
        Naming ``delays``.
    """
    if isinstance(delays, (str, bytes)) or not hasattr(delays, "__len__"):
        raise ScenarioError(f"expected a list of delays in s, got {delays!r}", field="delays")
    if not 0 < len(delays) <= MAX_DELAYS:
        raise ScenarioError(f"expected 1 to {MAX_DELAYS} delays, got {len(delays)}", field="delays")
    period, duration = scenario.sim.control_period, scenario.task.duration
    out = []
    for v in delays:
        try:
            d = scalar("delays", v, nonnegative=True)
            whole_periods("delays", d, period, allow_zero=True)
        except MusculoError as exc:
            raise ScenarioError(exc.problem, field="delays") from None
        if d >= duration:
            raise ScenarioError(
                f"{d:g} s is as long as the run or longer (task.duration = {duration:g} s)", field="delays"
            )
        out.append(d)
    if len(set(out)) != len(out):
        raise ScenarioError(f"expected distinct delays, got {list(delays)}", field="delays")
    return tuple(out)


#: The most delays one atlas runs each draw with.
MAX_DELAYS = 64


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
        generator: they are those an atlas drawing the masses alone drew.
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
    delays: Sequence[float] | None = None,
    tolerance: float = 0.0125,
    chunk: int | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    connect_timeout: float = CONNECT_TIMEOUT,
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
        Draws per rate.
    out : str or Path
        The atlas's folder (``runs.csv``, ``summary.csv``, ``atlas.json``); its runs resume.
    seed : int
    controllers : sequence of str
        "proposed", "feedforward".
    delays : sequence of float, optional
        The proposed controller's measurement delays, s: each draw runs with
        each; distinct, whole numbers of control periods, shorter than
        ``task.duration``, at most :data:`MAX_DELAYS`. Default the
        scenario's ``controller.delay``.
    tolerance : float
        The final error that counts as held, m.
    chunk : int, optional
        Runs per chunk, as for :func:`run_chain_sweep`.
    workers : int, optional
        Local threads; not with a scheduler.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running dask scheduler: the designed runs go
        to its workers chunk by chunk (:func:`run_chain_sweep`); the rows are
        the same as here.
    connect_timeout : float
        Seconds to reach the scheduler and hear it answer.
    progress : bool or callable
        As for :func:`run_chain_sweep`.

    Returns
    -------
    ChainAtlas

    Raises
    ------
    ScenarioError, ParameterError, PlantError, ResultsFileError
        Before anything runs, as :func:`run_chain_sweep`; a bad rate, count,
        controller or delay, named.
    ChunksFailed
        On a cluster, runs whose chunk kept failing (the others' rows are
        kept; the same call runs the missing ones).
    """
    chain = chain_plant(plant).chain
    base = chain_scenario(scenario)
    rates = tuple(scalar(f"error_rates[{i}]", r, nonnegative=True) for i, r in enumerate(error_rates))
    if not rates or any(r > 0.9 for r in rates):
        raise ScenarioError("give error rates in [0, 0.9]", field="error_rates")
    whole("samples", samples, low=1, error=ScenarioError)
    kinds = tuple(controllers)
    if not kinds or any(k not in ("proposed", "feedforward") for k in kinds) or len(set(kinds)) != len(kinds):
        raise ScenarioError(
            f"expected proposed and/or feedforward, each once, got {list(kinds)}", field="controllers"
        )
    given = delays is not None
    delay_list = check_delays(delays, base) if given else (base.controller.delay,)
    tolerance = scalar("tolerance", tolerance, positive=True)
    per_draw = sum(len(delay_list) if k == "proposed" else 1 for k in kinds)
    total = len(rates) * samples * per_draw
    if total > MAX_CHAIN_RUNS:
        raise ScenarioError(f"{total:,} runs; at most {MAX_CHAIN_RUNS:,}", field="samples")
    bodies, offsets = drawn_bodies(chain)
    overrides, labels = [], []
    index = 0
    for r in rates:
        for s in range(samples):
            mass, com = draw(seed, index, r, len(bodies))
            errors = {f"estimate.mass_scale.{b}": float(f) for b, f in zip(bodies, mass, strict=True)}
            points = {f"estimate.com.{b}": (offsets[i] * com[i]).tolist() for i, b in enumerate(bodies)}
            scales = {f"com_scale.{b}": float(f) for b, f in zip(bodies, com, strict=True)}
            for k in kinds:
                for d in delay_list if k == "proposed" else (None,):
                    timing = {"controller.delay": d} if given and d is not None else {}
                    overrides.append({"controller.kind": k, **timing, **errors, **points})
                    labels.append({"error_rate": r, "sample": s, "delay": d, **scales})
            index += 1
    grid = Grid(overrides=overrides, labels=labels, axes=("error_rate",), name="atlas")
    folder = Path(out)
    rows = run_chain_sweep(
        base,
        grid,
        plant=plant,
        out=folder / "runs.csv",
        chunk=chunk,
        workers=workers,
        scheduler=scheduler,
        connect_timeout=connect_timeout,
        progress=progress,
    )
    keys = [(k, d) for k in kinds for d in (delay_list if k == "proposed" else (None,))]
    held, median, permissible = {}, {}, {}
    for kind, delay in keys:
        share, error = {}, {}
        for r in rates:
            mine = [row for row in rows if _belongs(row, kind, delay, r)]
            share[r] = float(np.mean([_held(row, tolerance) for row in mine])) if mine else 0.0
            errs = [row["final_error_m"] for row in mine if row["final_error_m"] is not None]
            error[r] = float(np.median(errs)) if errs else None
        held[kind, delay] = [share[r] for r in rates]
        median[kind, delay] = [error[r] for r in rates]
        # the largest rate up to which every rate holds often enough
        best = None
        for r in sorted(rates):
            if share[r] < SUCCESS_LEVEL:
                break
            best = r
        permissible[kind, delay] = best
    atlas = ChainAtlas(
        scenario=base.name,
        model=Path(chain.path).name,
        rates=rates,
        controllers=kinds,
        delays=delay_list,
        held=held,
        median_error_m=median,
        permissible=permissible,
        samples=samples,
        tolerance=tolerance,
        rows=rows,
    )
    atlas.save(folder)
    return atlas
