"""Many closed-loop runs at once, in parallel on all cores.

:func:`simulate_many` takes one scenario and a list of overrides keyed like
the TOML file (``{"estimate.mass": [1.5, 1.0], "controller.delay": 0.25}``),
builds and validates every variant first, then runs them all with a numba
``prange`` over runs in :func:`_batch`, which calls the one kernel
:func:`musculo.sim._loop.closed_loop` and the compiled metrics
:func:`musculo.sim.metrics._metrics` for each run: the physics is the same code
as :func:`musculo.simulate`, and so are the numbers, to the last bit.

Each run's record is allocated inside the parallel loop and dropped once its
metrics are written, so without ``trajectories`` memory grows with the number
of runs, not with runs x samples.

Runs on another plant (a MuJoCo model, see ``plant`` of :func:`prepare_runs`)
go through the same loop one per thread, each with its own plant data: the
compiled loop and MuJoCo's ``mj_step`` release the GIL, so they scale over
the cores as the built-in runs do.
"""

from __future__ import annotations

import math
from collections import namedtuple
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numba import prange

from .._jit import jit
from ..config.load import load_scenario
from ..config.scenario import Scenario
from ..errors import MusculoError, ScenarioError
from ..files import write_text
from ..physics._kinematics import end_point_rows
from ._loop import BuiltinPlant, closed_loop
from .metrics import METRIC_KEYS, N_METRICS, _metrics, metrics_dict
from .prepare import PreparedRun, prepare
from .record import FINISHED, HILL, RUN_DTYPE, Inputs, Record, Status, empty_record
from .result import Result

__all__ = ["BatchResult", "batch_kernel", "prepare_runs", "run_prepared", "simulate_many"]

#: Columns of every row besides the override keys: the metrics and the reason.
ROW_KEYS = (*METRIC_KEYS, "reason")


#: A block of runs packed for :func:`_batch`: the runs' :data:`RUN_DTYPE` records,
#: and per run (first axis) the arrays of :class:`~musculo.sim.record.Inputs`.
Block = namedtuple("Block", ["settings", "arm", "sites", "uf", "arm_hat", "sites_hat", "hill"])
#: What :func:`_batch` writes per run: ``metrics`` (R, N_METRICS), ``status``,
#: ``used`` (rows recorded), ``clips``, ``infeasible`` (R,); with ``keep`` the
#: record of run r at rows ``offset[r]:offset[r] + used[r]`` of the trajectory
#: arrays (a :class:`~musculo.sim.record.Record` over all runs; ``x``, ``dx``
#: unused).
BlockOut = namedtuple(
    "BlockOut", ["metrics", "status", "used", "clips", "infeasible", "keep", "offset", "traj"]
)


@jit(parallel=True)
def _batch(block, out):
    """Run the block's closed loops in parallel on the built-in plant; fill ``out``.

    Each run is :func:`_run_one`. (numba's parallel loop takes arrays, not
    the bundles themselves: they are unpacked here and packed again per run.)
    """
    settings, arm, sites, uf, arm_hat, sites_hat, hill = block
    metrics, status, used, clips, infeasible, keep, offset, traj = out
    theta_all, dtheta_all, _, _, alpha_all, v_all, ctrl_all, act_all = traj
    for r in prange(settings.shape[0]):
        _run_one(
            Block(settings, arm, sites, uf, arm_hat, sites_hat, hill),
            BlockOut(
                metrics,
                status,
                used,
                clips,
                infeasible,
                keep,
                offset,
                Record(
                    theta_all, dtheta_all, theta_all[:0], theta_all[:0], alpha_all, v_all, ctrl_all, act_all
                ),
            ),
            r,
        )


@jit
def _run_one(block, out, r):
    """Run r of a block: :func:`musculo.sim._loop.closed_loop`, then its end-point record and metrics."""
    m = block.sites.shape[1]
    traj = out.traj
    s = block.settings[r]
    n = s.rows
    nh = n if s.muscle_model == HILL else 0
    record = empty_record(n, m, 0, nh)
    inputs = Inputs(
        s, block.arm[r], block.sites[r], block.uf[r], block.arm_hat[r], block.sites_hat[r], block.hill[r]
    )
    st, nr, nc, ni = closed_loop(inputs, record, BuiltinPlant(0))
    theta = record.theta
    dtheta = record.dtheta
    alpha = record.alpha
    x = np.empty((nr, 2))
    dx = np.empty((nr, 2))
    end_point_rows(block.arm[r], theta[:nr], dtheta[:nr], x, dx)
    _metrics(x, dx, alpha, record.v, nr, s.period, s.x0, s.xd, st != FINISHED, out.metrics[r])
    out.status[r] = st
    out.used[r] = nr
    out.clips[r] = nc
    out.infeasible[r] = ni
    if out.keep:
        o = out.offset[r]
        for i in range(nr):
            traj.theta[o + i, 0] = theta[i, 0]
            traj.theta[o + i, 1] = theta[i, 1]
            traj.dtheta[o + i, 0] = dtheta[i, 0]
            traj.dtheta[o + i, 1] = dtheta[i, 1]
            traj.v[o + i] = record.v[i]
            for j in range(m):
                traj.alpha[o + i, j] = alpha[i, j]
            if nh > 0:
                for j in range(m):
                    traj.ctrl[o + i, j] = record.ctrl[i, j]
                    traj.act[o + i, j] = record.act[i, j]


def batch_kernel():
    """The compiled kernel of the built-in plant's batch (a numba dispatcher), for a look at its cache."""
    return _batch


class BatchResult(list):
    """One row (a dict) per override, in the order given.

    Each row holds the override's own keys and values, the metrics of
    :meth:`musculo.Result.metrics` (``final_error_m``, ..., ``diverged``) and
    ``reason`` (empty unless the run diverged).

    Attributes
    ----------
    results : tuple of Result or None
        The full time series of every run, when ``trajectories=True`` was asked.
    scenarios : tuple of Scenario
        The validated scenario of every run.
    """

    def __init__(self, rows, scenarios, results=None):
        super().__init__(rows)
        self.scenarios = tuple(scenarios)
        self.results = None if results is None else tuple(results)

    def to_frame(self):
        """The rows as a pandas DataFrame (needs pandas, which is optional)."""
        try:
            import pandas as pd
        except ImportError:  # pragma: no cover - pandas is installed in the tests
            raise ImportError('BatchResult.to_frame needs pandas: pip install "musculo[pandas]"') from None
        return pd.DataFrame(list(self))

    def keys(self) -> list[str]:
        """The override keys of the rows (the columns besides the metrics and the reason), in order."""
        seen: dict[str, None] = {}
        for row in self:
            seen.update((k, None) for k in row if k not in ROW_KEYS)
        return list(seen)

    def summary(self) -> str:
        """One line: how many runs, how many diverged or still move, and the spread of the final error."""
        errors = sorted(r["final_error_m"] for r in self if r["final_error_m"] is not None)
        diverged = sum(bool(r["diverged"]) for r in self)
        moving = sum(r["at_rest"] is False for r in self)
        line = f"{len(self)} runs: {diverged} diverged, {moving} still moving at the end"
        if errors:
            mid = errors[len(errors) // 2]
            line += (
                f"; final error median {mid * 1e3:.3g} mm "
                f"({errors[0] * 1e3:.3g} to {errors[-1] * 1e3:.3g} mm)"
            )
        return line

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON: the rows, and the name of each run's scenario."""
        return {"rows": [dict(r) for r in self], "scenarios": [s.name for s in self.scenarios]}

    def save(self, folder) -> Path:
        """Write ``rows.csv`` (a line per run: its override keys, metrics and reason) into ``folder``."""
        import csv
        import io

        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        columns = [*self.keys(), *ROW_KEYS]
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(columns)
        for row in self:
            w.writerow(["" if row.get(k) is None else row.get(k) for k in columns])
        write_text(out / "rows.csv", buf.getvalue())
        return out

    def plot(self, *, metric: str = "final_error_m", path=None, title: str | None = None):
        """``metric`` over the first one or two override keys with numbers that vary (else over the run).

        :func:`musculo.figures.sweep.plot_sweep`; returns the Figure.
        """
        from ..figures.sweep import plot_sweep

        varying = [
            k
            for k in self.keys()
            if all(isinstance(r.get(k), (int, float)) for r in self) and len({r.get(k) for r in self}) > 1
        ]
        rows = list(self) if varying else [{"run": i, **r} for i, r in enumerate(self)]
        return plot_sweep(rows, varying[:2] or ["run"], metric=metric, path=path, title=title)


def _check_overrides(overrides) -> list[Mapping[str, Any]]:
    if isinstance(overrides, Mapping) or isinstance(overrides, (str, bytes)):
        raise ScenarioError("expected a list of dicts of dotted keys, got a single value", field="overrides")
    try:
        items = list(overrides)
    except TypeError:
        raise ScenarioError(
            f"expected a list of dicts of dotted keys, got {type(overrides).__name__}", field="overrides"
        ) from None
    for i, d in enumerate(items):
        if not isinstance(d, Mapping):
            raise ScenarioError(
                f"expected a dict of dotted keys, got {type(d).__name__}", field=f"overrides[{i}]"
            )
    return items


def prepare_runs(
    scenario: Scenario | str,
    overrides: Sequence[Mapping[str, Any]],
    controller: str = "proposed",
    *,
    plant: Any = None,
) -> list[PreparedRun]:
    """Validate and pack every override before anything runs.

    ``plant`` is None for the built-in plant, or a plant source with
    ``prepare(scenario, controller)`` (a :class:`musculo.mujoco.plant.MujocoSource`);
    on a plant that is its own geometry (a user's MuJoCo model) an override
    of the scenario's ``arm`` or ``muscles`` is refused, as it would change
    nothing.

    Raises
    ------
    ScenarioError
        For the first bad override, its field ``overrides[i].KEY`` naming
        its index in the list and the key as given.
    """
    base = load_scenario(scenario)
    kind = base.controller(controller).kind
    own = bool(getattr(plant, "own_geometry", False))
    runs = []
    for i, override in enumerate(_check_overrides(overrides)):
        if own:
            for key in override:
                if str(key).split(".")[0] in ("arm", "muscles"):
                    raise ScenarioError(
                        f"the plant is the model {plant.path!r}, not the scenario's arm and muscles: "
                        "this override would change nothing",
                        field=f"overrides[{i}].{key}",
                    )
        try:
            sc = base.with_overrides(override, controller=kind)
            ctl = sc.controller(kind)
            runs.append(prepare(sc, ctl) if plant is None else plant.prepare(sc, ctl))
        except MusculoError as exc:
            where = f"overrides[{i}].{exc.field}" if exc.field else f"overrides[{i}]"
            raise ScenarioError(exc.problem, field=where) from None
    return runs


@contextmanager
def _threads(workers: int | None):
    limit = numba.config.NUMBA_NUM_THREADS
    if workers is None:
        workers = limit
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= limit:
        raise ScenarioError(
            f"must be a whole number from 1 to {limit} (the cores numba uses), got {workers!r}",
            field="workers",
        )
    old_threads = numba.get_num_threads()
    old_chunk = numba.get_parallel_chunksize()
    numba.set_num_threads(workers)
    # one run at a time per thread: runs differ in length (diverged ones stop early)
    numba.set_parallel_chunksize(1)
    try:
        yield workers
    finally:
        numba.set_parallel_chunksize(old_chunk)
        numba.set_num_threads(old_threads)


def _run_block(block: list[PreparedRun], keep: bool):
    """Pack one block of runs (same number of muscles) and run it; returns its :data:`BlockOut`."""
    R = len(block)
    m = block[0].n_muscles
    runs = np.array([b.settings for b in block], dtype=RUN_DTYPE)
    rows = runs["rows"]
    offset = np.zeros(R, dtype=np.int64)
    if keep:
        offset[1:] = np.cumsum(rows)[:-1]
    total = int(rows.sum()) if keep else 0
    packed = Block(
        runs,
        *(np.stack([getattr(b, name) for b in block]) for name in Block._fields[1:]),
    )
    traj = empty_record(total, m, 0, total)
    out = BlockOut(
        np.empty((R, N_METRICS)),
        np.empty(R, dtype=np.int64),
        np.empty(R, dtype=np.int64),
        np.empty(R, dtype=np.int64),
        np.empty(R, dtype=np.int64),
        keep,
        offset,
        traj,
    )
    _batch(packed, out)
    return out


def _result(
    inputs: PreparedRun, rows: int, clips: int, infeasible: int, status: int, offset: int, traj
) -> Result:
    """The :class:`Result` of one run, as :func:`musculo.simulate` builds it."""
    sl = slice(offset, offset + rows)
    record = Record(*(a[sl].copy() if a.shape[0] else a for a in traj))
    return inputs.result(record, status=status, rows=rows, clips=clips, infeasible=infeasible)


def _run_on_plant(run: PreparedRun, metrics_out: np.ndarray):
    """One run on its own plant (its loop releases the GIL); its metrics into ``metrics_out``.

    Returns (Result, status, rows, clips, infeasible).
    """
    record = run.allocate()
    st, nr, nc, ni = run.execute(record)
    result = run.result(record, status=st, rows=nr, clips=nc, infeasible=ni)
    _metrics(
        np.ascontiguousarray(result.x),
        np.ascontiguousarray(result.dx),
        record.alpha,
        record.v,
        nr,
        float(run.settings["period"]),
        run.settings["x0"],
        run.settings["xd"],
        st != FINISHED,
        metrics_out,
    )
    return result, st, nr, nc, ni


def simulate_many(
    scenario: Scenario | str,
    overrides: Sequence[Mapping[str, Any]],
    controller: str = "proposed",
    *,
    trajectories: bool = False,
    workers: int | None = None,
    progress: Callable[[int, int], Any] | None = None,
    plant: Any = None,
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
        Called as ``progress(done, total)`` after each block of runs.
    plant : optional
        None for the built-in plant, or a plant source (see
        :func:`prepare_runs`); :func:`musculo.simulate_many` takes
        ``plant="mujoco", model=...`` and builds it.

    Returns
    -------
    BatchResult
        A list with one dict per override, in order: the override's keys and
        values, the metrics of :meth:`musculo.Result.metrics` and ``reason``.
        A diverged run has ``diverged=True`` and its ``reason``; it does not
        stop the others. The metrics equal those of
        ``simulate(scenario.with_overrides(d, controller), controller)``.

    Raises
    ------
    ScenarioError
        Before any run starts, for the first bad override (unknown key, wrong
        shape, a delay that is negative or not a whole number of periods, an
        unreachable target...), naming its index in the list and the key.
    """
    items = _check_overrides(overrides)
    runs = prepare_runs(scenario, items, controller, plant=plant)
    return run_prepared(runs, items, trajectories=trajectories, workers=workers, progress=progress)


def run_prepared(
    runs: Sequence[PreparedRun],
    labels: Sequence[Mapping[str, Any]] | None = None,
    *,
    trajectories: bool = False,
    workers: int | None = None,
    progress: Callable[[int, int], Any] | None = None,
) -> BatchResult:
    """Run prepared runs in parallel (see :func:`simulate_many`); row i starts with ``labels[i]``."""
    items = [{}] * len(runs) if labels is None else list(labels)
    n = len(runs)
    metrics = np.full((n, N_METRICS), math.nan)
    status = np.zeros(n, dtype=np.int64)
    used = np.zeros(n, dtype=np.int64)
    clips = np.zeros(n, dtype=np.int64)
    infeasible = np.zeros(n, dtype=np.int64)
    results: list[Result | None] = [None] * n
    with _threads(workers) as nthreads:
        # built-in runs with the same number of muscles share one packed block;
        # runs on another plant (a MuJoCo model) run one per thread
        groups: dict[int, list[int]] = {}
        others = []
        for i, r in enumerate(runs):
            if r.plant is None:
                groups.setdefault(r.n_muscles, []).append(i)
            else:
                others.append(i)
        # without a progress callback or trajectories one call per group
        # balances best; otherwise blocks of a few runs per thread
        size = n if progress is None and not trajectories else max(8 * nthreads, 1)
        done = 0
        for idx in groups.values():
            for start in range(0, len(idx), size):
                part = idx[start : start + size]
                out = _run_block([runs[i] for i in part], trajectories)
                metrics[part] = out.metrics
                status[part] = out.status
                used[part] = out.used
                clips[part] = out.clips
                infeasible[part] = out.infeasible
                if trajectories:
                    for k, i in enumerate(part):
                        results[i] = _result(
                            runs[i],
                            int(out.used[k]),
                            int(out.clips[k]),
                            int(out.infeasible[k]),
                            int(out.status[k]),
                            int(out.offset[k]),
                            out.traj,
                        )
                done += len(part)
                if progress is not None:
                    progress(done, n)
        if others:
            with ThreadPoolExecutor(max_workers=nthreads) as pool:
                for i, (result, st, nr, nc, ni) in zip(
                    others, pool.map(lambda i: _run_on_plant(runs[i], metrics[i]), others), strict=True
                ):
                    status[i], used[i], clips[i], infeasible[i] = st, nr, nc, ni
                    if trajectories:
                        results[i] = result
                    done += 1
                    if progress is not None and (done % max(1, nthreads) == 0 or done == n):
                        progress(done, n)
    rows = []
    for i, d in enumerate(items):
        diverged = bool(status[i] != Status.FINISHED)
        row = dict(d)
        frac = infeasible[i] / max(1, used[i] * runs[i].n_muscles) if runs[i].is_hill else None
        row.update(metrics_dict(metrics[i], int(clips[i]), diverged, frac))
        row["reason"] = Status(int(status[i])).reason
        rows.append(row)
    return BatchResult(rows, [r.scenario for r in runs], results if trajectories else None)
