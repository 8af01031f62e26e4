"""The local stability over a grid of two scalar overrides: :func:`stability_chart`.

A chart is a list of jobs: one per value of the other key when one axis is
``controller.delay`` (the equilibrium and the linear map do not depend on
the delay: one analysis, then every delay, each polished from the last),
else one per point. The jobs' set-ups (the overridden scenario checked and
prepared, where a set-up says its notes as warnings) are made in the
calling thread, a batch at a time while no worker runs, and their notes
said once each after the chart; the workers solve and read spectra, which
warn of nothing. :func:`chart_estimate` times a job and says how long the
chart will take; ``progress`` follows it point by point.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import math
import os
import threading
import time
import warnings
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...config.bounds import MAX_CHART_AXIS
from ...config.controller import ControllerConfig
from ...config.scenario import Scenario
from ...errors import MusculoError, ParameterError, SetupNote
from ...run.plant import Plant
from ...sim.prepare import resolve
from ._surface import draw, plain, save_text
from .analyse import check_plain_camera, set_up, solve
from .result import StabilityResult, verdict

__all__ = [
    "CHART_COLUMNS",
    "MAX_CHART_AXIS",
    "ChartEstimate",
    "StabilityChart",
    "chart_estimate",
    "check_chart",
    "stability_chart",
]

#: The chart.csv columns after the two axes.
CHART_COLUMNS = (
    "found",
    "stable",
    "spectral_radius",
    "decay_time_s",
    "growth_time_s",
    "unstable",
    "one_sided",
    "reason",
)
#: Jobs set up in the calling thread per worker thread before the workers take them.
BATCH_PER_THREAD = 4
#: Distinct set-up notes a chart says after it is done; the rest are counted in one more note.
MAX_NOTES = 10
#: The verdict's fields a chart holds per point (None: left at NaN).
VERDICT_FIELDS = ("stable", "one_sided", "spectral_radius", "unstable", "decay_time_s", "growth_time_s")
#: The key whose axis makes a chart of rows (one analysis, every delay).
DELAY_KEY = "controller.delay"


@dataclass(frozen=True)
class StabilityChart:
    """The local stability over a grid of two scalar overrides (e.g. the delay and gamma).

    Attributes
    ----------
    scenario, controller : str
    x_key, y_key : str
        The overridden keys, dotted as in a TOML file (``controller.delay``);
        a key whose value is a pair (``controller.kp``) gets the number in both.
    x, y : (nx,), (ny,) arrays
        The values along each axis.
    found, stable, one_sided : (ny, nx) bool arrays
        An equilibrium exists; it is locally stable; the verdict is one-sided.
    spectral_radius, decay_time_s, growth_time_s : (ny, nx) arrays
        NaN where undefined (no equilibrium; not stable; not unstable).
    unstable : (ny, nx) int array
    reasons : dict
        (iy, ix) -> why a point has no verdict (no equilibrium, or the set-up refused).
    own : (float, float) or None
        The scenario's own values of the two keys.
    plant, model : str
        As in :class:`StabilityResult`.
    elapsed_s : float
        How long the chart took, s.
    """

    scenario: str
    controller: str
    x_key: str
    y_key: str
    x: np.ndarray
    y: np.ndarray
    found: np.ndarray
    stable: np.ndarray
    spectral_radius: np.ndarray
    decay_time_s: np.ndarray
    growth_time_s: np.ndarray
    unstable: np.ndarray
    one_sided: np.ndarray
    reasons: dict = field(default_factory=dict)
    own: tuple[float, float] | None = None
    plant: str = "builtin"
    model: str = ""
    elapsed_s: float = 0.0

    def summary(self) -> str:
        """One line for the terminal: how many points are stable, unstable, without a verdict."""
        total = self.found.size
        stable = int(self.stable.sum())
        none = int((~self.found).sum())
        on = "" if self.plant == "builtin" else f" on {self.plant} ({self.model or 'exported'})"
        text = (
            f"{self.scenario} / {self.controller}{on}: {len(self.x)} x {len(self.y)} chart over {self.x_key} "
            f"and {self.y_key}: {stable} of {total} points stable, {total - stable - none} unstable, "
            f"{none} without a verdict"
        )
        if stable:
            d = self.decay_time_s[self.stable]
            text += f"; decay times {np.nanmin(d):.3g} - {np.nanmax(d):.3g} s"
        if self.elapsed_s:
            text += f" (computed in {self.elapsed_s:.3g} s)"
        return text

    def rows(self) -> list[dict[str, Any]]:
        """One dict per point, y outer, x inner: the two values, then :data:`CHART_COLUMNS`."""
        out = []
        for iy, yv in enumerate(self.y):
            for ix, xv in enumerate(self.x):
                out.append(
                    {
                        self.x_key: float(xv),
                        self.y_key: float(yv),
                        "found": bool(self.found[iy, ix]),
                        "stable": bool(self.stable[iy, ix]),
                        "spectral_radius": float(self.spectral_radius[iy, ix]),
                        "decay_time_s": float(self.decay_time_s[iy, ix]),
                        "growth_time_s": float(self.growth_time_s[iy, ix]),
                        "unstable": int(self.unstable[iy, ix]),
                        "one_sided": bool(self.one_sided[iy, ix]),
                        "reason": self.reasons.get((iy, ix), ""),
                    }
                )
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON: the keys, the scenario's own point, and one dict per point."""
        return {
            "scenario": self.scenario,
            "controller": self.controller,
            "x_key": self.x_key,
            "y_key": self.y_key,
            "own": None if self.own is None else list(self.own),
            "plant": self.plant,
            "model": self.model,
            "elapsed_s": self.elapsed_s,
            "rows": [{k: plain(v) for k, v in row.items()} for row in self.rows()],
        }

    def csv_text(self) -> str:
        """One row per point: the two values, then :data:`CHART_COLUMNS` (empty where undefined)."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow([self.x_key, self.y_key, *CHART_COLUMNS])
        for row in self.rows():
            cells = []
            for k in (self.x_key, self.y_key, *CHART_COLUMNS):
                v = row[k]
                cells.append(
                    "" if isinstance(v, float) and math.isnan(v) else repr(v) if isinstance(v, float) else v
                )
            w.writerow(cells)
        return buf.getvalue()

    def save(self, folder: str | Path) -> Path:
        """Write ``chart.csv`` into ``folder`` (created), atomically; return the folder."""
        return save_text(folder, "chart.csv", self.csv_text())

    def plot(self, path: str | Path | None = None):
        """The stable region, the decay time as colour, the scenario's own point; a Figure."""
        return draw("plot_chart", self, path)


@dataclass(frozen=True)
class ChartEstimate:
    """How long a chart will take, from one or two of its jobs timed (:func:`chart_estimate`).

    The first job of a chart may compile; the faster of two stands for every
    job, and the jobs are shared evenly by the threads.

    Attributes
    ----------
    nx, ny : int
        The chart's size.
    jobs : int
        Its units of work: rows (one per value of the other key, when one
        axis is ``controller.delay``) or points; ``per`` says which.
    per : str
        ``"rows"`` or ``"points"``.
    job_s : float
        The faster of the jobs timed, s.
    threads : int
        The threads the chart would use.
    seconds : float
        The estimate for the whole chart, s: ``job_s`` x the jobs per thread.
    """

    nx: int
    ny: int
    jobs: int
    per: str
    job_s: float
    threads: int
    seconds: float

    def summary(self) -> str:
        """One line for the terminal."""
        return (
            f"a {self.nx} x {self.ny} chart: {self.jobs} {self.per} of about {self.job_s:.3g} s each on "
            f"{self.threads} thread{'s' if self.threads > 1 else ''}, about {self.seconds:.3g} s"
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON (s)."""
        return dataclasses.asdict(self)


def _current(scenario: Scenario, kind: str, key: str):
    data = scenario.to_dict()
    parts = key.split(".")
    if parts[0] == "controller":
        parts = ["controllers", kind, *parts[1:]]
    node: Any = data
    for part in parts:
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _override(scenario: Scenario, kind: str, key: str, value: float) -> Any:
    """The override of ``key`` for one chart value: the number, or it twice for a key that holds a pair."""
    now = _current(scenario, kind, key)
    if isinstance(now, (list, tuple)) and len(now) == 2:
        return [float(value), float(value)]
    return float(value)


def _own(scenario: Scenario, kind: str, key: str) -> float | None:
    now = _current(scenario, kind, key)
    if isinstance(now, (list, tuple)) and now:
        now = now[0]
    return float(now) if isinstance(now, (int, float)) and not isinstance(now, bool) else None


def _axis(name: str, axis) -> tuple[str, np.ndarray]:
    """One axis ``(key, values)``: its size checked before its values are read into an array."""
    if isinstance(axis, (str, bytes)) or not hasattr(axis, "__len__") or len(axis) != 2:
        raise ParameterError(f"expected a pair (key, values), got {axis!r:.80}", field=name)
    key, values = str(axis[0]), axis[1]
    if isinstance(values, (int, float, np.number)) and not isinstance(values, bool):
        values = [values]
    if isinstance(values, np.ndarray):
        size = int(values.size)
    else:
        size = len(values) if hasattr(values, "__len__") and not isinstance(values, (str, bytes)) else None
    if size is None or not 1 <= size <= MAX_CHART_AXIS:
        shown = "no sequence" if size is None else f"{size:,} values"
        raise ParameterError(f"give 1 to {MAX_CHART_AXIS} finite values, got {shown}", field=key)
    try:
        vals = np.asarray(values, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise ParameterError(f"give 1 to {MAX_CHART_AXIS} finite numbers", field=key) from None
    if not 1 <= vals.size <= MAX_CHART_AXIS or not np.all(np.isfinite(vals)):
        raise ParameterError(f"give 1 to {MAX_CHART_AXIS} finite values, got {vals.size:,}", field=key)
    return key, vals


def check_chart(scenario: Scenario, kind: str, x, y) -> tuple[tuple[str, np.ndarray], tuple[str, np.ndarray]]:
    """The two axes of a chart, checked: sizes, finite values, two different keys, and every value overrides.

    Every value of each axis (with the other axis at its first) must make a
    scenario, so an unknown key or a value a run would refuse (a negative
    delay, one that is not a whole number of periods; a camera period or
    noise, :func:`check_plain_camera`) is reported at once, before anything
    is computed.

    Parameters
    ----------
    scenario : Scenario
    kind : str
        The controller's kind.
    x, y : (key, values)
        A dotted key and at most :data:`MAX_CHART_AXIS` values (their count
        checked before they are read).

    Returns
    -------
    ((str, array), (str, array))

    Raises
    ------
    ParameterError
        Naming the key whose values are refused (``x`` or ``y`` for an axis
        that is not a pair).
    ScenarioError
        For an unknown key.
    """
    (xk, xv), (yk, yv) = _axis("x", x), _axis("y", y)
    if xk == yk:
        raise ParameterError("both axes override it: give two different keys", field=xk)
    for key, vals, other, first in ((xk, xv, yk, yv[0]), (yk, yv, xk, xv[0])):
        for v in vals:
            over = {key: _override(scenario, kind, key, v), other: _override(scenario, kind, other, first)}
            variant = scenario.with_overrides(over, controller=kind)
            check_plain_camera(variant, variant.controller(kind))
    return (xk, xv), (yk, yv)


def _time_limit(value) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise ParameterError(f"must be a number of s > 0, or None, got {value!r}", field="time_limit")
    return float(value)


def _delay_samples(scenario: Scenario, controller: ControllerConfig, delay: float) -> int:
    """The delay in samples (whole periods, refused otherwise), as a run would take it."""
    c = dataclasses.replace(controller, delay=delay)
    return c.delay_samples(scenario.sim.control_period)


# --------------------------------------------------------------------------
# the plan: jobs, their set-up in the calling thread, their work in the workers
# --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Job:
    """One unit of a chart: the overrides, and its cells (iy, ix, delay or None), in the order solved."""

    over: dict
    cells: tuple[tuple[int, int, float | None], ...]


@dataclass(frozen=True, eq=False)
class _Plan:
    scenario: Scenario
    kind: str
    x: tuple[str, np.ndarray]
    y: tuple[str, np.ndarray]
    jobs: list[_Job]
    per: str
    threads: int
    source: Any

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.y[1]), len(self.x[1])


def _plan(scenario, controller, x, y, workers, plant) -> _Plan:
    source = Plant.planar_of(plant).source
    sc, ctrl = resolve(scenario, controller)
    kind = ctrl.kind
    (xk, xv), (yk, yv) = check_chart(sc, kind, x, y)
    jobs = []
    if DELAY_KEY in (xk, yk):
        delays, (ok, outer) = (xv, (yk, yv)) if xk == DELAY_KEY else (yv, (xk, xv))
        for io_ in range(len(outer)):
            # (iy, ix, delay), by increasing delay: the other key's index is ix when it is the x axis
            cells = tuple(
                ((int(i), io_) if ok == xk else (io_, int(i))) + (float(delays[i]),)
                for i in np.argsort(delays)
            )
            jobs.append(_Job({ok: _override(sc, kind, ok, outer[io_])}, cells))
        per = "rows"
    else:
        for iy in range(len(yv)):
            for ix in range(len(xv)):
                over = {xk: _override(sc, kind, xk, xv[ix]), yk: _override(sc, kind, yk, yv[iy])}
                jobs.append(_Job(over, ((iy, ix, None),)))
        per = "points"
    threads = max(1, int(workers if workers is not None else min(2, os.cpu_count() or 1)))
    return _Plan(sc, kind, (xk, xv), (yk, yv), jobs, per, threads, source)


class _Notes:
    """The set-ups' warnings, recorded in the calling thread and said once each when the chart is done."""

    def __init__(self):
        self.seen: dict[tuple[type, str], Warning] = {}

    @contextlib.contextmanager
    def listen(self):
        """Record the warnings of the block (in the calling thread, while no worker runs)."""
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            yield
        for w in caught:
            message = w.message if isinstance(w.message, Warning) else w.category(str(w.message))
            self.seen.setdefault((w.category, str(w.message)), message)

    def say(self) -> None:
        notes = list(self.seen.values())
        for message in notes[:MAX_NOTES]:
            warnings.warn(message, stacklevel=3)
        if len(notes) > MAX_NOTES:
            warnings.warn(
                SetupNote(f"and {len(notes) - MAX_NOTES} more set-up notes at other points of the chart"),
                stacklevel=3,
            )


def _prepare(plan: _Plan, job: _Job, source):
    """The set-up of one job (calling thread): (variant, controller, SetUp), or why it is refused."""
    try:
        variant = plan.scenario.with_overrides(job.over, controller=plan.kind)
        vc = variant.controller(plan.kind)
        return variant, vc, set_up(variant, vc, source)
    except MusculoError as exc:
        return str(exc)


def _work(prepared, job: _Job) -> list[tuple[int, int, StabilityResult | None, str]]:
    """The verdicts of one job's cells (a worker): (iy, ix, result or None, reason)."""
    if isinstance(prepared, str):
        return [(iy, ix, None, prepared) for iy, ix, _ in job.cells]
    variant, vc, s = prepared
    a = solve(s)
    out = []
    guesses = None
    for iy, ix, delay in job.cells:
        try:
            if delay is None:
                D = vc.delay_samples(variant.sim.control_period)
            else:
                D = _delay_samples(variant, vc, delay)
            res = verdict(a, D, guesses=guesses)
        except MusculoError as exc:
            out.append((iy, ix, None, str(exc)))
            continue
        out.append((iy, ix, res, ""))
        if res.found and res.delay_enters:
            guesses = res.eigenvalues
    return out


class _Runner:
    """Runs a plan's jobs: set-ups in the calling thread, the work on ``threads`` threads."""

    def __init__(self, plan: _Plan, notes: _Notes):
        self.plan = plan
        self.notes = notes
        n = plan.threads
        # each thread's work on MuJoCo uses its own copy of the source (its models and data), one at a time
        self.sources = [None if plan.source is None else plan.source.fresh() for _ in range(n)]
        self.locks = [
            threading.Lock() if plan.source is not None else contextlib.nullcontext() for _ in range(n)
        ]

    def set_up(self, indices, slot=lambda k: k % 1):
        with self.notes.listen():
            jobs = self.plan.jobs
            return [_prepare(self.plan, jobs[i], self.sources[slot(k)]) for k, i in enumerate(indices)]

    def run_here(self, i: int):
        """Job ``i`` entirely in the calling thread, with the first source copy."""
        (prepared,) = self.set_up([i])
        return _work(prepared, self.plan.jobs[i])

    def run_rest(self, indices, pool, done: Callable[[list], None]) -> None:
        n = self.plan.threads
        batch = n * BATCH_PER_THREAD
        for start in range(0, len(indices), batch):
            chunk = indices[start : start + batch]
            prepared = self.set_up(chunk, slot=lambda k: k % n)
            futures = [
                pool.submit(self._locked, k % n, p, self.plan.jobs[i])
                for k, (i, p) in enumerate(zip(chunk, prepared, strict=True))
            ]
            for fut in as_completed(futures):
                done(fut.result())

    def _locked(self, slot, prepared, job):
        with self.locks[slot]:
            return _work(prepared, job)


def _timed(plan: _Plan, runner: _Runner, done: Callable[[list], None], *, limit=None, both=False):
    """Run the first job (and a second, if the first may have compiled) in the calling thread, timed.

    Returns (jobs run, the faster time, s). The second job is run when
    ``both`` is asked for, or when the first alone predicts more than
    ``limit`` s for the jobs left over the threads; if the faster of the
    two still does, the chart is refused with its estimate.
    """
    started = time.perf_counter()
    jobs, threads = plan.jobs, plan.threads
    ny, nx = plan.shape
    ran, fastest = 0, math.inf
    while ran < min(2, len(jobs)):
        t0 = time.perf_counter()
        done(runner.run_here(ran))
        fastest = min(fastest, time.perf_counter() - t0)
        ran += 1
        left = len(jobs) - ran
        estimate = fastest * math.ceil(left / min(threads, max(left, 1)))
        if not both and (limit is None or estimate <= limit):
            break
        if limit is None or estimate <= limit:
            continue
        if ran == 2:
            used = min(threads, left)
            raise ParameterError(
                f"this {nx} x {ny} chart would take about {estimate + time.perf_counter() - started:.3g} s "
                f"({len(jobs)} {plan.per} of {fastest:.3g} s each, measured, on {used} "
                f"thread{'s' if used > 1 else ''}), more than the limit of {limit:g} s; "
                "give fewer values, or a longer time limit",
                field="time_limit",
            )
    return ran, fastest


def chart_estimate(
    scenario: Scenario | str, controller: str | ControllerConfig | None = None, *,
    x: tuple[str, Any], y: tuple[str, Any], workers: int | None = None, plant: Plant | str = "builtin",
) -> ChartEstimate:  # fmt: skip
    """How long :func:`stability_chart` with the same arguments will take, from its first jobs timed.

    The axes are checked as the chart checks them; then the first job (a
    row of a chart over the delay, else a point) is run and timed, and a
    second one too when there is one (the first may have compiled): the
    faster, times the jobs per thread, is the estimate. The jobs timed are
    not kept: the chart runs them again.

    Parameters
    ----------
    scenario, controller, x, y, workers, plant : as for :func:`stability_chart`.

    Returns
    -------
    ChartEstimate
        Its ``summary()`` is one line to print before the chart is run.

    Raises
    ------
    ParameterError, ScenarioError
        As :func:`check_chart`.
    """
    plan = _plan(scenario, controller, x, y, workers, plant)
    notes = _Notes()
    runner = _Runner(plan, notes)
    _, fastest = _timed(plan, runner, lambda cells: None, both=True)
    notes.say()
    ny, nx = plan.shape
    per_thread = math.ceil(len(plan.jobs) / plan.threads)
    return ChartEstimate(nx, ny, len(plan.jobs), plan.per, fastest, plan.threads, fastest * per_thread)


def stability_chart(
    scenario: Scenario | str,
    controller: str | ControllerConfig | None = None,
    *,
    x: tuple[str, Any],
    y: tuple[str, Any],
    workers: int | None = None,
    time_limit: float | None = None,
    plant: Plant | str = "builtin",
    progress: Callable[[int, int], Any] | None = None,
) -> StabilityChart:
    """:func:`~musculo.analysis.stability.stability` at every point of a grid over two scalar overrides.

    Parameters
    ----------
    scenario, controller : as for :func:`~musculo.analysis.stability.stability`.
    x, y : (key, values)
        A dotted key (``"controller.delay"``, ``"controller.gamma"``,
        ``"controller.kp"``: a pair gets the value twice) and its values (at
        most :data:`MAX_CHART_AXIS` each, counted before they are read).
    workers : int, optional
        Threads (default: the cores, at most 2); the compiled parts release
        the interpreter. On MuJoCo each thread has its own copy of the plant
        source (its models and data).
    time_limit : float or None
        None (the default): no limit. Else the longest the chart may take,
        s: the first job (a row of a chart over the delay, else a point) is
        timed before the others start, and a second one too if the first
        alone predicts more (it may have compiled); if the faster of them
        times the jobs left, over the threads, exceeds the limit, the chart
        is refused with its estimate (:func:`chart_estimate` gives the
        estimate without refusing).
    plant : Plant or {"builtin", "mujoco"}
        The plant, as for :func:`~musculo.analysis.stability.stability`.
    progress : callable, optional
        ``progress(done, total)``: called in the calling thread each time a
        job finishes, with the points done so far and the chart's points.

    Returns
    -------
    StabilityChart

    Raises
    ------
    ParameterError, ScenarioError
        As :func:`check_chart`; for a ``time_limit`` that is not a number of
        s > 0, or that the chart would exceed (field ``time_limit``).

    Notes
    -----
    The equilibrium and the linear map do not depend on the delay, so a
    chart over ``controller.delay`` linearises once per value of the other
    key, and polishes the eigenvalues of one delay from those of the last
    (Newton's method on det T(lambda), each certified as the dominant ones).
    A point whose set-up is refused (e.g. a gamma that makes u_f push) or
    that has no equilibrium gets no verdict, and its reason. The set-ups'
    notes (warnings) are said once each when the chart is done.
    """
    limit = _time_limit(time_limit)
    plan = _plan(scenario, controller, x, y, workers, plant)
    started = time.perf_counter()
    sc, kind = plan.scenario, plan.kind
    (xk, xv), (yk, yv) = plan.x, plan.y
    ny, nx = plan.shape
    grids = {
        "found": np.zeros((ny, nx), dtype=bool),
        "stable": np.zeros((ny, nx), dtype=bool),
        "one_sided": np.zeros((ny, nx), dtype=bool),
        "spectral_radius": np.full((ny, nx), np.nan),
        "decay_time_s": np.full((ny, nx), np.nan),  # NaN where undefined
        "growth_time_s": np.full((ny, nx), np.nan),
        "unstable": np.zeros((ny, nx), dtype=np.int64),
    }
    reasons: dict = {}
    count = [0]

    def put(cells) -> None:
        for iy, ix, res, reason in cells:
            if res is None or not res.found:
                reasons[iy, ix] = reason or (res.reason if res is not None else "")
                continue
            grids["found"][iy, ix] = True
            for name in VERDICT_FIELDS:
                value = getattr(res, name)
                if value is not None:
                    grids[name][iy, ix] = value
        count[0] += len(cells)
        if progress is not None:
            progress(count[0], nx * ny)

    notes = _Notes()
    runner = _Runner(plan, notes)
    ran, _ = _timed(plan, runner, put, limit=limit)
    with ThreadPoolExecutor(max_workers=plan.threads) as pool:
        runner.run_rest(list(range(ran, len(plan.jobs))), pool, put)
    notes.say()
    own = (_own(sc, kind, xk), _own(sc, kind, yk))
    described = plan.source.describe() if plan.source is not None else {"plant": "builtin", "model": ""}
    return StabilityChart(
        scenario=sc.name,
        controller=kind,
        x_key=xk,
        y_key=yk,
        x=xv,
        y=yv,
        reasons=reasons,
        own=None if None in own else (own[0], own[1]),
        plant=described["plant"],
        model=described["model"],
        elapsed_s=time.perf_counter() - started,
        **grids,
    )
