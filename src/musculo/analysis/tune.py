"""Choosing gains the way the paper did: a given 5 % settling time, least force.

The paper's gains "were chosen such that the 5 % settling times of all the
results were equal". :func:`tune` does that step for any scenario: it
searches gamma, K_p, K_v and K_i of one controller (diagonal gains, equal x
and y entries unless ``full``) for gains that

1. settle to x_d (5 % band, SPEC sec. 9) at the target time S within 2 %,
2. end the run within ``tolerance`` of x_d, without diverging,
3. keep every tension under alpha_max when the controller has a limit,

and, among those, have the least peak tension.

The search has three stages, all seeded: a scrambled Sobol design over the
box (a quarter of the budget, plus the scenario's own gains), then CMA-ES
(pycma, :mod:`cma`) from the two best design points that lie apart, then a
last CMA-ES with a small step from the best run so far. Coordinates are the
logarithms of the gains scaled to the unit box. Settling time is a step
function of the gains (a bump of the error that just crosses the band moves
it by a whole oscillation), so the search ranks, it does not differentiate:
every candidate that meets 1-3 ranks above every one that does not; feasible
ones rank by peak tension, the others by how far they miss (the relative
settling-time miss beyond 2 % plus the final error beyond the tolerance).
CMA-ES uses ranks only, so this ordering is all it needs. The settling time
itself is the 1 ms sample at which the error last leaves the band, fine
enough against the 2 % window (18 ms at 0.9 s). Each generation is one batch
through :func:`musculo.sim.batch.run_prepared`, in parallel on all cores.
The seed fixes every random draw, so the same seed and arguments give the
same gains; the answer is always a run the search made, never an
interpolation.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..config.bounds import TUNE_MATCHES, TUNE_MIN_BUDGET, TUNE_POPULATION
from ..config.checks import MAX_RUNS, SEED_LIMIT, scalar, whole
from ..config.checks import seed as check_seed
from ..config.controller import ControllerConfig
from ..config.dump import scenario_toml
from ..config.load import load_scenario
from ..config.scenario import Scenario
from ..errors import MusculoError, ParameterError, TuningError
from ..files import write_text
from ..run.plant import Plant
from ..sim.batch import ROW_KEYS, run_prepared
from ..sim.prepare import prepare, resolve

__all__ = ["MATCHES", "SETTLING_TOLERANCE", "SearchBox", "Tuning", "TuningError", "tune"]

#: The settling time counts as reached within this fraction of the target.
SETTLING_TOLERANCE = 0.02
#: ``match`` choices: the controller whose own settling time becomes the target.
MATCHES = TUNE_MATCHES
#: Candidates per generation of CMA-ES.
POPULATION = TUNE_POPULATION
#: The smallest budget: the first stage's least design (one generation) and the scenario's own gains.
MIN_BUDGET = TUNE_MIN_BUDGET
#: Share of the budget spent on the space-filling first stage.
DESIGN_SHARE = 0.25
#: Local CMA-ES searches, from the best first-stage points in turn.
LOCAL_SEARCHES = 2
#: Initial step of each local search, in the unit box.
LOCAL_SIGMA = 0.1
#: Starting points of the local searches are this far apart at least (largest coordinate, unit box).
START_DISTANCE = 0.25
#: Share of the budget left after the design kept for the last search, from the best run.
POLISH_SHARE = 0.34
#: Initial step of that last search.
POLISH_SIGMA = 0.03
#: Rank offset of a candidate that misses a criterion (above any peak tension in N).
_MISS = 1e9


@dataclass(frozen=True)
class SearchBox:
    """Bounds of the searched gains, each ``(low, high)`` with ``0 < low < high``.

    The search is uniform in the logarithm of each gain.

    Attributes
    ----------
    gamma : internal force, N.
    kp : K_p, N/m.
    kv : K_v, N s/m.
    ki : K_i, N/(m s).
    """

    gamma: tuple[float, float] = (10.0, 1000.0)
    kp: tuple[float, float] = (0.1, 200.0)
    kv: tuple[float, float] = (0.05, 50.0)
    ki: tuple[float, float] = (0.01, 200.0)

    def __post_init__(self):
        for name in ("gamma", "kp", "kv", "ki"):
            value = getattr(self, name)
            try:
                lo, hi = (scalar(f"box.{name}", v, positive=True) for v in value)
            except TypeError:
                raise ParameterError(f"expected (low, high), got {value!r}", field=f"box.{name}") from None
            if not lo < hi:
                raise ParameterError(f"needs low < high, got ({lo}, {hi})", field=f"box.{name}")
            object.__setattr__(self, name, (lo, hi))


_GAINS = ("kp", "kv", "ki")


class _Space:
    """Unit box <-> gains: each coordinate is log(value) scaled to [0, 1].

    The coordinates are gamma (unless the controller has no feed-forward),
    then K_p, K_v, K_i: one number each, or x and y apart when ``full``.
    """

    def __init__(self, box: SearchBox, full: bool, with_gamma: bool = True):
        self.full = full
        self.with_gamma = with_gamma
        gains = [f"{g}_{axis}" for g in _GAINS for axis in "xy"] if full else list(_GAINS)
        self.names = (["gamma"] if with_gamma else []) + gains
        bounds = [getattr(box, n.split("_")[0]) for n in self.names]
        self.lo = np.log([b[0] for b in bounds])
        self.hi = np.log([b[1] for b in bounds])

    def values(self, z) -> np.ndarray:
        return np.exp(self.lo + (self.hi - self.lo) * np.clip(np.asarray(z, dtype=float), 0.0, 1.0))

    def unit(self, controller: ControllerConfig) -> np.ndarray:
        if self.full:
            raw = [getattr(controller, g)[i] for g in _GAINS for i in (0, 1)]
        else:
            raw = [float(np.mean(getattr(controller, g))) for g in _GAINS]
        if self.with_gamma:
            raw = [controller.gamma, *raw]
        logs = np.log(np.maximum(raw, 1e-300))
        return np.clip((logs - self.lo) / (self.hi - self.lo), 0.0, 1.0)

    def gains(self, values) -> dict[str, Any]:
        """``ControllerConfig`` keyword arguments of one point."""
        v = [float(x) for x in values]
        out = {"gamma": v.pop(0)} if self.with_gamma else {}
        for g in _GAINS:
            x = v.pop(0)
            out[g] = (x, v.pop(0)) if self.full else (x, x)
        return out


@dataclass(frozen=True)
class _Criteria:
    target_s: float
    tolerance_m: float
    alpha_max: float | None
    duration_s: float

    def miss(self, row: Mapping[str, Any]) -> float:
        """How far one run misses the criteria (0: it meets them all)."""
        if row["diverged"]:
            return 200.0 if str(row.get("reason", "")).startswith("refused") else 100.0
        ts = row["settling_time_s"]
        if ts is None:  # never settles: worse than any run that does
            ts_miss = self.duration_s / self.target_s + (row["steady_state_error_m"] or 1.0)
        else:
            ts_miss = abs(ts - self.target_s) / self.target_s
        out = max(0.0, ts_miss - SETTLING_TOLERANCE)
        out += max(0.0, row["final_error_m"] / self.tolerance_m - 1.0)
        if self.alpha_max is not None:
            out += max(0.0, row["peak_force_N"] / self.alpha_max - 1.0 - 1e-12)
        return out

    def rank(self, row: Mapping[str, Any]) -> float:
        miss = self.miss(row)
        return row["peak_force_N"] if miss == 0.0 else _MISS + miss


@dataclass(frozen=True)
class Tuning:
    """What :func:`tune` found.

    Attributes
    ----------
    scenario : Scenario
        The input scenario with the tuned controller in place of the old one
        (the other controllers unchanged), named ``<name>-tuned``.
    controller : ControllerConfig
        The tuned controller.
    target_s : float
        The 5 % settling time asked for, s.
    metrics : dict
        The tuned run's metrics (:meth:`musculo.Result.metrics`).
    evaluations : int
        Simulations run by the search.
    feasible : int
        How many of them met every criterion.
    wall_time_s : float
        Duration of the search, s.
    settings : dict
        The arguments of the search (match, tolerance, seed, budget, box, ...).
    history : tuple of dict
        Every run of the search in order: its ``gamma``, ``kp``, ``kv``, ``ki``
        and metrics (not written to ``tuning.json``).
    """

    scenario: Scenario
    controller: ControllerConfig
    target_s: float
    metrics: dict
    evaluations: int
    feasible: int
    wall_time_s: float
    settings: dict = field(default_factory=dict)
    history: tuple[dict, ...] = field(default=(), repr=False, compare=False)

    @property
    def settling_time_s(self) -> float:
        return self.metrics["settling_time_s"]

    @property
    def final_error_m(self) -> float:
        return self.metrics["final_error_m"]

    @property
    def peak_force_N(self) -> float:
        return self.metrics["peak_force_N"]

    def summary(self) -> str:
        """Two lines for a terminal: the gains found, and what they reach at what cost."""
        c = self.controller
        ts = "n/a" if self.settling_time_s is None else f"{self.settling_time_s:.3f} s"
        return (
            f"{c.kind}: gamma = {c.gamma:.4g} N, Kp = {c.kp[0]:.4g}/{c.kp[1]:.4g} N/m, "
            f"Kv = {c.kv[0]:.4g}/{c.kv[1]:.4g} N s/m, Ki = {c.ki[0]:.4g}/{c.ki[1]:.4g} N/(m s)\n"
            f"settling {ts} (target {self.target_s:.3f} s), final error "
            f"{self.final_error_m * 1e3:.2f} mm, peak tension {self.peak_force_N:.1f} N, "
            f"{self.evaluations} runs in {self.wall_time_s:.1f} s"
        )

    def plot(self, *, path: str | Path | None = None, title: str | None = None):
        """The search, run by run (:func:`musculo.figures.tune.plot_search`)."""
        from ..figures.tune import plot_search

        return plot_search(self, path=path, title=title)

    def to_dict(self) -> dict[str, Any]:
        """The content of ``tuning.json``: gains, what they reach, and the search's cost."""
        c = self.controller
        return {
            "scenario": self.scenario.name,
            "controller": c.kind,
            "gains": {"gamma": c.gamma, "kp": list(c.kp), "kv": list(c.kv), "ki": list(c.ki)},
            "target_settling_time_s": self.target_s,
            "settling_time_s": self.settling_time_s,
            "final_error_m": self.final_error_m,
            "peak_force_N": self.peak_force_N,
            "metrics": self.metrics,
            "evaluations": self.evaluations,
            "feasible_evaluations": self.feasible,
            "wall_time_s": self.wall_time_s,
            "settings": self.settings,
        }

    def save(self, folder: str | Path) -> Path:
        """Write ``tuned.toml`` (a complete scenario file) and ``tuning.json`` into ``folder``; returns it."""
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        s = self.settings
        how = f"musculo tune {s.get('source', self.scenario.name)}" + (
            f" --match {s['match']}" if s.get("match") else f" --settling-time {self.target_s:g}"
        )
        header = (
            f"Gains found by `{how} --seed {s.get('seed')}` (musculo {s.get('version')}):\n"
            f"5 % settling time {self.settling_time_s:.3f} s (target {self.target_s:.3f} s), "
            f"final error {self.final_error_m * 1e3:.2f} mm, peak tension {self.peak_force_N:.1f} N."
        )
        write_text(out / "tuned.toml", scenario_toml(self.scenario, header))
        write_text(out / "tuning.json", json.dumps(self.to_dict(), indent=2) + "\n")
        return out


def _target(scenario: Scenario, settling_time, match, kind, source=None) -> float:
    if (settling_time is None) == (match is None):
        raise ParameterError("give either a settling time or a controller to match, not both", field="match")
    if match is not None:
        if match not in MATCHES:
            raise ParameterError(f"must be one of {', '.join(MATCHES)}, got {match!r}", field="match")
        if match == kind:
            raise ParameterError(f"cannot match the tuned controller {kind!r} itself", field="match")
        sc, ref_ctrl = resolve(scenario, scenario.controller(match).kind)
        ref = (prepare(sc, ref_ctrl) if source is None else source.prepare(sc, ref_ctrl)).run().metrics()
        if ref["diverged"] or ref["settling_time_own_s"] is None:
            raise TuningError(
                f"the {match} controller never settles, so there is no settling time to match", field="match"
            )
        return float(ref["settling_time_own_s"])
    s = scalar("settling_time", settling_time, positive=True)
    if s >= scenario.task.duration:
        raise ParameterError(
            f"must be shorter than the run (task.duration = {scenario.task.duration:g} s), got {s:g}",
            field="settling_time",
        )
    return s


def _evaluate(base: Scenario, kind: str, space: _Space, points, source=None) -> list[dict]:
    """One generation: every point as a run, all in one parallel batch.

    A point whose gains make a set-up that cannot mean anything (a gamma too
    small for every u_f tension to pull) is not run: its row is refused, and
    ranks below every run.
    """
    runs = []
    rows: list[dict | None] = []
    for z in points:
        gains = space.gains(space.values(z))
        controllers = tuple(
            dataclasses.replace(c, **gains) if c.kind == kind else c for c in base.controllers
        )
        sc = dataclasses.replace(base, controllers=controllers)
        try:
            ctl = sc.controller(kind)
            runs.append(prepare(sc, ctl) if source is None else source.prepare(sc, ctl))
            rows.append(None)
        except MusculoError as exc:
            rows.append(
                {**dict.fromkeys(ROW_KEYS), "diverged": True, "pull_clips": 0, "reason": f"refused: {exc}"}
            )
    ran = iter(run_prepared(runs)) if runs else iter(())
    return [row if row is not None else next(ran) for row in rows]


def tune(
    scenario: Scenario | str,
    settling_time: float | None = None,
    *,
    match: str | None = None,
    controller: str = "proposed",
    full: bool = False,
    tolerance: float = 0.002,
    seed: int = 0,
    budget: int = 1500,
    box: SearchBox | None = None,
    progress: Callable[[str], Any] | None = None,
    plant: Plant | str = "builtin",
) -> Tuning:
    """Gains that settle at a given time with the least peak tension (see the module docstring).

    Parameters
    ----------
    scenario : Scenario or str
        A scenario, registered name or TOML path; its controller of kind
        ``controller`` is tuned and its gains are where the search starts.
    settling_time : float, optional
        The 5 % settling time to reach, in s.
    match : str, optional
        ``"feedforward"``: take the target from the scenario's feed-forward
        controller, its 5 % settling time to its own end point (as the paper
        compared them). Give ``settling_time`` or ``match``, not both.
    controller : str
        Kind of the controller to tune (one with feedback).
    full : bool
        Search separate x and y entries of K_p, K_v, K_i (7 numbers, not 4).
    tolerance : float
        Largest final error, m.
    seed : int
        Seed of the search, a whole number in [0, 2**32); the same seed and
        arguments give the same gains.
    budget : int
        Most simulations to run, from one generation and the scenario's own
        gains (:data:`MIN_BUDGET`, 17) to :data:`~musculo.config.checks.MAX_RUNS`.
    box : SearchBox, optional
        Bounds of the gains; default :class:`SearchBox()`.
    progress : callable, optional
        Receives a line about once a second and one at the end.
    plant : Plant or {"builtin", "mujoco"}
        The plant of every run, as for :func:`musculo.simulate` (on MuJoCo,
        one run per thread).

    Returns
    -------
    Tuning
        The tuned scenario and controller, the run's metrics and the search's cost.

    Raises
    ------
    TuningError
        No gains in the box met every criterion within the budget (the
        message gives the closest run); nothing is returned.
    ParameterError
        Bad arguments: a settling time not in (0, duration), a negative
        tolerance, a budget under one generation, a controller without feedback.
    """
    start = time.perf_counter()
    name = str(scenario) if isinstance(scenario, (str, Path)) else getattr(scenario, "name", "custom")
    base = load_scenario(scenario)
    ctrl = base.controller(controller)
    if not ctrl.uses_feedback:
        raise ParameterError(f"a {ctrl.kind!r} controller has no gains to tune", field="controller")
    if ctrl.internal_force is not None and ctrl.internal_force != "auto":
        raise ParameterError(
            "the search tunes gamma, which a given internal force ignores; drop it, or use 'auto' "
            "(whose norm gamma sets)",
            field="controller.internal_force",
        )
    tol = scalar("tolerance", tolerance, positive=True)
    seed = check_seed("seed", seed)
    budget = whole("budget", budget, low=MIN_BUDGET, high=MAX_RUNS)
    box = SearchBox() if box is None else box
    if not isinstance(box, SearchBox):
        raise ParameterError(f"expected a SearchBox, got {type(box).__name__}", field="box")
    source = Plant.planar_of(plant).source
    target = _target(base, settling_time, match, ctrl.kind, source)
    criteria = _Criteria(target, tol, ctrl.alpha_max, base.task.duration)
    space = _Space(box, full, with_gamma=ctrl.uses_feedforward)

    import cma
    from scipy.stats import qmc

    evaluations = feasible = 0
    best = None  # (rank, values, row)
    history: list[dict] = []
    last_report = -math.inf

    reported = -1  # the evaluations the last line reported

    def report(final: bool = False) -> None:
        nonlocal last_report, reported
        now = time.perf_counter()
        if progress is None or (not final and now - last_report < 1.0) or evaluations == reported:
            return
        last_report, reported = now, evaluations
        r = best[2]
        ts = "never" if r["settling_time_s"] is None else f"{r['settling_time_s']:.3f} s"
        err = "n/a" if r["final_error_m"] is None else f"{r['final_error_m'] * 1e3:.2f} mm"
        found = best[0] < _MISS
        state = f"best peak {r['peak_force_N']:.1f} N" if found else "no gains meet the criteria yet"
        progress(
            f"tune: {evaluations}/{budget} runs, {now - start:.1f} s: {state} "
            f"(settling {ts} for {target:.3f} s, final error {err}, {feasible} feasible)"
        )

    def run(points) -> list[float]:
        nonlocal evaluations, feasible, best
        rows = _evaluate(base, ctrl.kind, space, points, source)
        ranks = [criteria.rank(r) for r in rows]
        for z, r in zip(points, rows, strict=True):
            history.append({**space.gains(space.values(z)), **r})
        evaluations += len(points)
        feasible += sum(r < _MISS for r in ranks)
        i = int(np.argmin(ranks))
        if best is None or ranks[i] < best[0]:
            best = (ranks[i], space.values(points[i]), rows[i])
        report()
        return ranks

    # stage 1: the scenario's own gains and a scrambled Sobol design over the box
    power = max(int(math.log2(POPULATION)), int(math.log2(max(budget * DESIGN_SHARE, 1))))
    design = qmc.Sobol(len(space.names), seed=np.random.default_rng(seed)).random_base2(power)
    design = np.vstack([space.unit(ctrl), design])
    design_ranks = run(design)
    # stage 2: CMA-ES from the best design points in turn, each with a share of what is left;
    # stage 3: one more from the best run so far, with a smaller step, to close in on it
    order = np.argsort(design_ranks, kind="stable")
    polish = int(POLISH_SHARE * (budget - evaluations))
    starts: list[tuple[np.ndarray, float]] = []
    for i in order:  # the best design points, each at least START_DISTANCE from those taken
        if len(starts) == LOCAL_SEARCHES:
            break
        if all(np.max(np.abs(design[i] - z)) >= START_DISTANCE for z, _ in starts):
            starts.append((design[i], LOCAL_SIGMA))
    for restart in range(len(starts) + 1):
        if restart < len(starts):
            x0, sigma = starts[restart]
            share = (budget - polish - evaluations) // (len(starts) - restart)
        else:
            x0, sigma = space.unit(ControllerConfig(kind=ctrl.kind, **space.gains(best[1]))), POLISH_SIGMA
            share = budget - evaluations
        stop_at = min(budget, evaluations + max(POPULATION, share))
        if stop_at - evaluations < POPULATION:
            continue
        options = {
            # each search its own seed, in the range cma accepts (and never 0, "seed from the clock")
            "seed": 1 + (seed * 1000 + restart) % (SEED_LIMIT - 1),
            "popsize": POPULATION,
            "bounds": [0.0, 1.0],
            "verbose": -9,
        }
        es = cma.CMAEvolutionStrategy(list(x0), sigma, options)
        while not es.stop() and stop_at - evaluations >= POPULATION:
            points = es.ask()
            es.tell(points, run(points))
    report(final=True)

    r = best[2]
    if best[0] >= _MISS:
        ts = "never" if r["settling_time_s"] is None else f"{r['settling_time_s']:.3f} s"
        err = "n/a (diverged)" if r["final_error_m"] is None else f"{r['final_error_m'] * 1e3:.2f} mm"
        raise TuningError(
            f"no gains in the search box settle in {target:.3f} s within {SETTLING_TOLERANCE:.0%} "
            f"(a 5 % settling time from {target * (1 - SETTLING_TOLERANCE):.3f} to "
            f"{target * (1 + SETTLING_TOLERANCE):.3f} s) with a final error under {tol * 1e3:g} mm"
            + (f" and tensions under {ctrl.alpha_max:g} N" if ctrl.alpha_max is not None else "")
            + f" ({evaluations} runs; closest: settling {ts}, final error {err}; "
            f"camera delay {ctrl.delay:g} s)",
            field="settling_time",
        )

    from ..version import __version__

    tuned = dataclasses.replace(ctrl, **space.gains(best[1]))
    how = f"--match {match}" if match else f"--settling-time {target:g}"
    scenario_out = dataclasses.replace(
        base,
        name=f"{base.name}-tuned",
        description=(
            f"{base.name} with {ctrl.kind} gains tuned by `musculo tune {name} {how} --seed {seed}` "
            f"to a 5 % settling time of {target:.3f} s"
        ),
        controllers=tuple(tuned if c.kind == ctrl.kind else c for c in base.controllers),
    )
    wall = time.perf_counter() - start
    settings = {
        "source": name,
        "match": match,
        "controller": ctrl.kind,
        "full": bool(full),
        "tolerance_m": tol,
        "settling_tolerance": SETTLING_TOLERANCE,
        "seed": int(seed),
        "budget": int(budget),
        "box": dataclasses.asdict(box),
        "optimiser": f"Sobol design then CMA-ES (cma {cma.__version__}), population {POPULATION}",
        "version": __version__,
    }
    metrics = {k: r[k] for k in ROW_KEYS if k != "reason"}
    return Tuning(
        scenario_out, tuned, target, metrics, evaluations, feasible, wall, settings, history=tuple(history)
    )
