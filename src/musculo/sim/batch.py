"""Many closed-loop runs at once, in parallel on all cores.

:func:`simulate_many` takes one scenario and a list of overrides keyed like
the TOML file (``{"estimate.mass": [1.5, 1.0], "controller.delay": 0.25}``),
builds and validates every variant first, then runs them all with a numba
``prange`` over runs in :func:`_batch`, which calls the one kernel
:func:`musculo.sim.kernel._closed_loop` and the compiled metrics
:func:`musculo.sim.metrics._metrics` for each run: the physics is the same code
as :func:`musculo.simulate`, and so are the numbers, to the last bit.

Each run's record is allocated inside the parallel loop and dropped once its
metrics are written, so without ``trajectories`` memory grows with the number
of runs, not with runs x samples.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from contextlib import contextmanager
from typing import Any

import numba
import numpy as np
from numba import prange

from .._jit import jit
from ..config.load import load_scenario
from ..config.scenario import Scenario
from ..errors import MusculoError, ScenarioError
from ..physics.kinematics import _end_point_record
from .kernel import _closed_loop
from .metrics import METRIC_KEYS, N_METRICS, _metrics, metrics_dict
from .prepare import PreparedRun, prepare
from .record import FINISHED, HILL, RUN_DTYPE, STATUS_REASONS, Status
from .result import Result

__all__ = ["BatchResult", "prepare_runs", "run_prepared", "simulate_many"]

#: Columns of every row besides the override keys: the metrics and the reason.
ROW_KEYS = (*METRIC_KEYS, "reason")


@jit(parallel=True)
def _batch(
    runs,
    arm,
    sites,
    uf,
    hill,
    metrics,
    status,
    used,
    clips,
    infeasible,
    keep,
    offset,
    theta_all,
    dtheta_all,
    alpha_all,
    v_all,
    arm_hat,
    sites_hat,
    ctrl_all,
    act_all,
):
    """Run ``R`` closed loops in parallel: settings ``runs[r]``, arrays ``arm[r]``, ``sites[r]``, ``uf[r]``.

    ``hill[r]`` holds run r's packed Hill-type muscle parameters (read when
    its settings say HILL); ``arm_hat[r]``, ``sites_hat[r]`` what its
    controller believes (read when ``runs[r].believed``). Writes
    ``metrics[r]`` (see METRIC_KEYS), ``status[r]``, ``used[r]`` (rows
    recorded), ``clips[r]`` and ``infeasible[r]``. With ``keep`` the record
    of run r is copied to rows ``offset[r]:offset[r] + used[r]`` of the
    ``*_all`` arrays (``ctrl_all``, ``act_all`` for Hill-type runs).
    """
    n_runs = runs.shape[0]
    m = sites.shape[1]
    for r in prange(n_runs):
        s = runs[r]
        n = s.rows
        theta = np.empty((n, 2))
        dtheta = np.empty((n, 2))
        alpha = np.empty((n, m))
        v = np.empty(n)
        nh = n if s.muscle_model == HILL else 0
        ctrl = np.empty((nh, m))
        act = np.empty((nh, m))
        st, nr, nc, ni = _closed_loop(
            s, arm[r], sites[r], uf[r], theta, dtheta, alpha, v, arm_hat[r], sites_hat[r], hill[r], ctrl, act
        )
        x = np.empty((nr, 2))
        dx = np.empty((nr, 2))
        _end_point_record(arm[r], theta[:nr], dtheta[:nr], x, dx)
        _metrics(x, dx, alpha, v, nr, s.period, s.x0, s.xd, st != FINISHED, metrics[r])
        status[r] = st
        used[r] = nr
        clips[r] = nc
        infeasible[r] = ni
        if keep:
            o = offset[r]
            for i in range(nr):
                theta_all[o + i, 0] = theta[i, 0]
                theta_all[o + i, 1] = theta[i, 1]
                dtheta_all[o + i, 0] = dtheta[i, 0]
                dtheta_all[o + i, 1] = dtheta[i, 1]
                v_all[o + i] = v[i]
                for j in range(m):
                    alpha_all[o + i, j] = alpha[i, j]
                if nh > 0:
                    for j in range(m):
                        ctrl_all[o + i, j] = ctrl[i, j]
                        act_all[o + i, j] = act[i, j]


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
    scenario: Scenario | str, overrides: Sequence[Mapping[str, Any]], controller: str = "proposed"
) -> list[PreparedRun]:
    """Validate and pack every override before anything runs.

    Raises
    ------
    ScenarioError
        For the first bad override, its field ``overrides[i].KEY`` naming
        its index in the list and the key as given.
    """
    base = load_scenario(scenario)
    kind = base.controller(controller).kind
    runs = []
    for i, override in enumerate(_check_overrides(overrides)):
        try:
            sc = base.with_overrides(override, controller=kind)
            runs.append(prepare(sc, sc.controller(kind)))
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
    """Pack one block of runs (same number of muscles) and run it; returns per-run outputs."""
    R = len(block)
    m = block[0].n_muscles
    runs = np.array([b.settings for b in block], dtype=RUN_DTYPE)
    rows = runs["rows"]
    offset = np.zeros(R, dtype=np.int64)
    if keep:
        offset[1:] = np.cumsum(rows)[:-1]
    total = int(rows.sum()) if keep else 0
    metrics = np.empty((R, N_METRICS))
    status = np.empty(R, dtype=np.int64)
    used = np.empty(R, dtype=np.int64)
    clips = np.empty(R, dtype=np.int64)
    infeasible = np.empty(R, dtype=np.int64)
    traj = (np.empty((total, 2)), np.empty((total, 2)), np.empty((total, m)), np.empty(total))
    muscles = (np.empty((total, m)), np.empty((total, m)))
    _batch(
        runs,
        np.stack([b.arm for b in block]),
        np.stack([b.sites for b in block]),
        np.stack([b.uf for b in block]),
        np.stack([b.hill for b in block]),
        metrics,
        status,
        used,
        clips,
        infeasible,
        keep,
        offset,
        *traj,
        np.stack([b.arm_hat for b in block]),
        np.stack([b.sites_hat for b in block]),
        *muscles,
    )
    return metrics, status, used, clips, infeasible, offset, traj + muscles


def _result(
    inputs: PreparedRun, rows: int, clips: int, infeasible: int, status: int, offset: int, traj
) -> Result:
    """The :class:`Result` of one run, as :func:`musculo.simulate` builds it."""
    sl = slice(offset, offset + rows)
    theta, dtheta, alpha, v, ctrl, act = (a[sl].copy() for a in traj)
    return inputs.result(
        theta, dtheta, alpha, v, status=status, clips=clips, ctrl=ctrl, act=act, infeasible=infeasible
    )


def simulate_many(
    scenario: Scenario | str,
    overrides: Sequence[Mapping[str, Any]],
    controller: str = "proposed",
    *,
    trajectories: bool = False,
    workers: int | None = None,
    progress: Callable[[int, int], Any] | None = None,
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
    runs = prepare_runs(scenario, items, controller)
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
        # runs with the same number of muscles share one packed block
        groups: dict[int, list[int]] = {}
        for i, r in enumerate(runs):
            groups.setdefault(r.n_muscles, []).append(i)
        # without a progress callback or trajectories one call per group
        # balances best; otherwise blocks of a few runs per thread
        size = n if progress is None and not trajectories else max(8 * nthreads, 1)
        done = 0
        for idx in groups.values():
            for start in range(0, len(idx), size):
                part = idx[start : start + size]
                out = _run_block([runs[i] for i in part], trajectories)
                m_, s_, u_, c_, i_, off, traj = out
                metrics[part] = m_
                status[part] = s_
                used[part] = u_
                clips[part] = c_
                infeasible[part] = i_
                if trajectories:
                    for k, i in enumerate(part):
                        results[i] = _result(
                            runs[i], int(u_[k]), int(c_[k]), int(i_[k]), int(s_[k]), int(off[k]), traj
                        )
                done += len(part)
                if progress is not None:
                    progress(done, n)
    rows = []
    for i, d in enumerate(items):
        diverged = bool(status[i] != Status.FINISHED)
        row = dict(d)
        frac = infeasible[i] / max(1, used[i] * runs[i].n_muscles) if runs[i].is_hill else None
        row.update(metrics_dict(metrics[i], int(clips[i]), diverged, frac))
        row["reason"] = STATUS_REASONS[Status(int(status[i]))]
        rows.append(row)
    return BatchResult(rows, [r.scenario for r in runs], results if trajectories else None)
