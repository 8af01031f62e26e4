"""Many closed-loop runs at once, in parallel on all cores.

:func:`prepare_runs` takes one scenario and a list of overrides keyed like
the TOML file (``{"estimate.mass": [1.5, 1.0], "controller.delay": 0.25}``)
and builds and validates every variant first; :func:`run_prepared` runs them all with a numba
``prange`` over runs in :func:`_batch`, which calls the one kernel
:func:`musculo.sim._loop.closed_loop` and the compiled metrics
:func:`musculo.sim.metrics._metrics` for each run: the physics is the same code
as :func:`musculo.simulate`, and so are the numbers, to the last bit.

Runs that share their shape (:func:`~musculo.sim.record.lane_shape`: the
same muscle model and activation mapping, the camera of SPEC sec. 6, the same
delay, periods and limit kind),
:data:`LANE_MIN` or more of them, run side by side instead, blocks of up to
:data:`LANES` on each thread (:func:`_lane_block`,
:func:`musculo.sim._loop.lane_loop`): the same per-run arithmetic with the
loops over runs innermost, which LLVM turns into vector code; each run gets
the numbers :func:`musculo.simulate` gives it, to the bit. A block computes
whole vectors (:data:`LANE_VECTOR`), padded with copies of a run, and sums
its runs' metrics sample by sample as it goes
(:func:`musculo.sim.metrics.path_row`, the helpers :func:`_metrics` uses), so
without ``trajectories`` it keeps nothing of a run but its end points.

Each run's record is allocated inside the parallel loop and dropped once its
metrics are written, so without ``trajectories`` memory grows with the number
of runs, not with runs x samples.

Runs on another plant (a MuJoCo model, see ``plant`` of :func:`prepare_runs`)
go through the same loop one per thread, each with its own plant data: the
compiled loop and MuJoCo's ``mj_step`` release the GIL, so they scale over
the cores as the built-in runs do.

:func:`run_prepared` is :func:`run_parts` of every run into one
:class:`Outcomes`; :mod:`musculo.sim.pipeline` (the public
:func:`musculo.simulate_many`) starts parts in lanes (:func:`start_lanes`)
while it prepares the rest, then runs what is left with :func:`run_parts`.
"""

from __future__ import annotations

import csv
import gc
import io
import math
import re
import sys
import threading
import warnings
from collections import namedtuple
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numba import prange
from numba.core.extending import overload

from .._jit import jit
from ..config.load import load_scenario
from ..config.scenario import Scenario
from ..config.schema import TYPES
from ..errors import MusculoError, MusculoWarning, ScenarioError
from ..files import write_text
from ..physics._kinematics import end_point_rows
from ._loop import (
    HILL_MUSCLES,
    IDEAL_MUSCLES,
    BuiltinPlant,
    LaneOut,
    LaneRecord,
    closed_loop,
    lane_loop,
    lane_scratch,
)
from .metrics import METRIC_KEYS, N_METRICS, _metrics, final_error, metrics_dict, metrics_end, own_settling
from .prepare import PreparedRun, prepare
from .record import (
    FINISHED,
    HILL,
    LANE_FIELDS,
    RUN_DTYPE,
    Inputs,
    Lanes,
    Record,
    Status,
    empty_record,
    lane_shape,
)
from .result import Result

__all__ = [
    "MAX_PREPARED_BYTES",
    "PREPARED_RUN_BYTES",
    "BatchResult",
    "BatchNotes",
    "batch_kernel",
    "batch_notes",
    "check_overrides",
    "grouped_notes",
    "check_prepared_size",
    "prepare_runs",
    "run_prepared",
]

#: What one prepared run holds in memory, bytes, at most: its settings record,
#: packed arm, sites, u_f and scenario (measured 8.8 kB of objects for the
#: built-in arm, 9.2 kB with Hill-type muscles; about 12 kB of process memory,
#: 1.2 GB per 100,000 runs).
PREPARED_RUN_BYTES = 12_000
#: The most memory the prepared runs of one batch or sweep may take, bytes
#: (4 GiB: about 358,000 runs, some 90 s of preparing on one core). Every run
#: is checked and packed before the first one runs, so a larger job would take
#: minutes and gigabytes before it says anything: split it.
MAX_PREPARED_BYTES = 4 * 1024**3


def check_prepared_size(count: int, field: str, what: str) -> int:
    """Refuse ``count`` prepared runs whose estimated memory exceeds :data:`MAX_PREPARED_BYTES`.

    Parameters
    ----------
    count : int
        The number of runs to prepare.
    field : str
        The input to name (``"grid"``, ``"overrides"``).
    what : str
        The job in words, for the message (``"the grid 'mass-errors'"``).

    Returns
    -------
    int
        The estimated bytes, :data:`PREPARED_RUN_BYTES` per run.

    Raises
    ------
    ScenarioError
        Naming ``field`` when the estimate exceeds :data:`MAX_PREPARED_BYTES`.
    """
    need = count * PREPARED_RUN_BYTES
    if need > MAX_PREPARED_BYTES:
        most = MAX_PREPARED_BYTES // PREPARED_RUN_BYTES
        raise ScenarioError(
            f"{what} has {count:,} runs, whose preparing would take about {need / 1e9:.3g} GB "
            f"({PREPARED_RUN_BYTES / 1e3:g} kB each) before the first one runs, more than the limit of "
            f"{MAX_PREPARED_BYTES / 2**30:g} GiB: split it into jobs of at most {most:,} runs",
            field=field,
        )
    return need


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
def _batch(block, out, muscles):
    """Run the block's closed loops in parallel on the built-in plant; fill ``out``.

    Each run is :func:`_run_one`. (numba's parallel loop takes arrays, not
    the bundles themselves: they are unpacked here and packed again per run.)
    Every run's muscles are ``muscles`` (:data:`~musculo.sim._loop.IDEAL_MUSCLES`
    or :data:`~musculo.sim._loop.HILL_MUSCLES`): each compiles its own kernel.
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
            muscles,
        )


@jit
def _run_one(block, out, r, muscles):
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
    st, nr, nc, ni = closed_loop(inputs, record, BuiltinPlant(0), muscles)
    theta = record.theta
    dtheta = record.dtheta
    alpha = record.alpha
    x, dx = _end_points(block.arm[r], theta[:nr], dtheta[:nr])
    _finish(s, x, dx, alpha[:nr], record.v[:nr], st, nc, ni, out, r)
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


def lane_kernel():
    """The compiled kernel of the batch's lanes (a numba dispatcher), for a look at its cache."""
    return _lane_block


@jit
def _end_points(arm, theta, dtheta):
    """The end point and its velocity (n, 2) of recorded rows (as :meth:`PreparedRun.result` has them)."""
    x = np.empty((theta.shape[0], 2))
    dx = np.empty((theta.shape[0], 2))
    end_point_rows(arm, theta, dtheta, x, dx)
    return x, dx


@jit
def _finish(s, x, dx, alpha, v, st, nc, ni, out, r):
    """Run r's metrics and counts into ``out``, from its recorded rows (the end point ``x``, ``dx``)."""
    nr = x.shape[0]
    _metrics(x, dx, alpha, v, nr, s.period, s.x0, s.xd, st != FINISHED, out.metrics[r])
    out.status[r] = st
    out.used[r] = nr
    out.clips[r] = nc
    out.infeasible[r] = ni


#: Runs of one shape packed for :func:`_lane_block`, block by block (first axis B):
#: ``count`` (B,) runs in each block, ``run`` (B, lanes) their indices in the
#: part (``-1`` where none), ``settings`` (B,) the shared settings of each
#: block (its first run's), ``arrays`` the other fields of
#: :class:`~musculo.sim.record.Lanes`, in order, each with the blocks on its
#: first axis.
LaneBlocks = namedtuple("LaneBlocks", ["count", "run", "settings", "arrays"])


def block_of(arrays, b):
    """The tuple of every array of the tuple ``arrays`` at index ``b`` of its first axis."""
    return tuple(x[b] for x in arrays)


@overload(block_of, inline="always")
def _block_of(arrays, b):
    # compiled: the same, written out array by array
    items = "".join(f"arrays[{i}][b], " for i in range(len(arrays)))
    scope = {}
    exec(f"def impl(arrays, b):\n    return ({items})", scope)
    return scope["impl"]


@jit
def _lane_block(packed, block, out, b, muscles):
    """Block b of ``packed``: :func:`musculo.sim._loop.lane_loop`, then each run's metrics.

    ``muscles`` is the block's :data:`~musculo.sim._loop.IDEAL_MUSCLES` or
    :data:`~musculo.sim._loop.HILL_MUSCLES` (each compiles its own kernel).

    The metrics were summed in the loop, sample by sample
    (:func:`musculo.sim.metrics.path_row`), so the runs' rows are not kept
    but their end points (for the settling time to a run's own end), unless
    ``out.keep`` asks for the trajectories.
    """
    n = packed.count[b]
    runs = packed.run[b]
    s = packed.settings[b]
    lanes = Lanes(s, *block_of(packed.arrays, b))
    m = lanes.uf.shape[0]
    offset = np.empty(n, dtype=np.int64)
    total = 0
    for l in range(n):
        offset[l] = out.offset[runs[l]] if out.keep else total
        total += block.settings[runs[l]].rows
    if out.keep:
        # the runs' rows straight into the trajectories; the end points from them afterwards
        traj = out.traj
        none = traj.theta[:0]
        commands = traj.ctrl if s.muscle_model == HILL else traj.ctrl[:0]
        activations = traj.act if s.muscle_model == HILL else traj.act[:0]
        record = LaneRecord(
            traj.theta, traj.dtheta, none, none, traj.alpha, traj.v, commands, activations, offset
        )
    else:
        none = np.empty((0, 2))
        nothing = np.empty((0, m))
        record = LaneRecord(
            none, none, np.empty((total, 2)), none, nothing, np.empty(0), nothing, nothing, offset
        )
    # whole vectors: the lanes past the runs are padding (copies of the first run)
    width = lanes.uf.shape[1]
    ends = LaneOut(
        np.empty(n, dtype=np.int64),
        np.empty(n, dtype=np.int64),
        np.empty(n, dtype=np.int64),
        np.empty(n, dtype=np.int64),
    )
    scratch = lane_scratch(s, lanes.delay_samples, m, width)
    lane_loop(lanes, record, ends, scratch, n, muscles)
    sums, frame = scratch.sums, scratch.frame
    for l in range(n):
        r = runs[l]
        o = offset[l]
        used = ends.used[l]
        diverged = ends.status[l] != FINISHED
        metrics = out.metrics[r]
        at_rest = metrics_end(
            used, m, s.period, frame[2, l], sums[0, l], sums[1, l], sums[2, l], diverged,
            frame[4, l], sums[3, l], sums[4, l], sums[5, l], sums[6, l], metrics,
        )  # fmt: skip
        if used > 0 and not diverged:
            if out.keep:
                x, _ = _end_points(block.arm[r], record.theta[o : o + used], record.dtheta[o : o + used])
            else:
                x = record.x[o : o + used]
            final_error(x, used, lanes.xd[:, l], metrics)
            if at_rest:
                own_settling(x, used, lanes.x0[:, l], s.period, metrics)
        out.status[r] = ends.status[l]
        out.used[r] = used
        out.clips[r] = ends.clips[l]
        out.infeasible[r] = ends.infeasible[l]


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


def check_overrides(overrides) -> list[Mapping[str, Any]]:
    """``overrides`` as a list of dicts, or a ScenarioError naming ``overrides`` or ``overrides[i]``."""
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


#: A number in a note's text: not part of a word (``RK4``) nor of another number.
_NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(?!\w)")


def grouped_notes(per_run: Sequence[Sequence[MusculoWarning]]) -> list[MusculoWarning]:
    """The notes and warnings of a batch's runs, each said once with the count of runs it concerns.

    Notes of the same kind and field whose texts differ only in their numbers
    are one note: a number that is the same in every run stays as it is, one
    that varies becomes its range (``1.3 to 1.5``). Each is followed by
    ``(k of N runs)``, N the runs of the batch; a batch of one run says its
    notes as they are.

    Parameters
    ----------
    per_run : sequence of sequences of MusculoWarning
        The notes of each run, one sequence per run, in the order of the runs.

    Returns
    -------
    list of MusculoWarning
        One note per group, of the group's class and field, in the order
        each was first said.
    """
    total = len(per_run)
    if total == 1:
        return list(per_run[0])
    groups: dict[tuple, dict] = {}
    for r, notes in enumerate(per_run):
        for note in notes:
            numbers = _NUMBER.findall(note.problem)
            key = (type(note), note.field, tuple(_NUMBER.split(note.problem)))
            group = groups.setdefault(key, {"runs": set(), "numbers": []})
            group["runs"].add(r)
            group["numbers"].append(numbers)
    out = []
    for (cls, field, parts), group in groups.items():
        said = [parts[0]]
        for i, part in enumerate(parts[1:]):
            tokens = list(dict.fromkeys(numbers[i] for numbers in group["numbers"]))
            if len(tokens) > 1:
                lo = min(tokens, key=float)
                hi = max(tokens, key=float)
                said.append(f"{lo} to {hi}")
            else:
                said.append(tokens[0])
            said.append(part)
        out.append(cls("".join(said) + f" ({len(group['runs'])} of {total} runs)", field=field))
    return out


class BatchNotes:
    """The notes said while a batch is prepared, run by run (see :func:`batch_notes`).

    Attributes
    ----------
    per_run : list of list of MusculoWarning
        The notes of each run prepared so far.
    """

    def __init__(self, caught: list | None):
        self._caught = caught
        self.per_run: list[list[MusculoWarning]] = []
        self._others: list = []  # other warnings (numpy's, ...): said once each, as they were
        self._where: dict[tuple, tuple[str, int]] = {}  # (class, field): where first said

    def run(self) -> _RunNotes:
        """Collect what is said inside (a ``with`` block) as the notes of the next run."""
        return _RunNotes(self)

    def _collect(self, start: int) -> None:
        """The warnings caught from ``start`` on: the notes of the next run, and the other warnings."""
        said = self._caught[start:]
        del self._caught[start:]
        notes = []
        for w in said:
            if isinstance(w.message, MusculoWarning):
                notes.append(w.message)
                self._where.setdefault((w.category, w.message.field), (w.filename, w.lineno))
            else:
                self._others.append(w)
        self.per_run.append(notes)

    def say(self) -> None:
        """Say the collected notes, grouped (:func:`grouped_notes`), and the other warnings once each."""
        if self._caught is None:
            return
        for note in grouped_notes(self.per_run):
            filename, lineno = self._where[(type(note), note.field)]
            _say(note, type(note), filename, lineno)
        seen = set()
        for w in self._others + self._caught:  # the runs', then any said outside a run
            key = (w.category, str(w.message), w.filename, w.lineno)
            if key not in seen:
                seen.add(key)
                _say(w.message, w.category, w.filename, w.lineno, w.source)


def _say(message, category, filename: str, lineno: int, source=None) -> None:
    """Warn ``message`` as said at ``filename``:``lineno``, of the module loaded from there.

    A filter's ``module`` matches that module's name, as it matched the
    warning first said there (a file of no loaded module: its path, as
    :func:`warnings.warn_explicit` takes it; never None, which it ignores).
    """
    for name, module in list(sys.modules.items()):
        if getattr(module, "__file__", None) == filename:
            warnings.warn_explicit(message, category, filename, lineno, name, source=source)
            return
    warnings.warn_explicit(message, category, filename, lineno, source=source)


class _RunNotes:
    """The ``with`` block of one run's notes (:meth:`BatchNotes.run`): a class, as it is entered once per
    run of a batch, where a generator's context manager costs a few microseconds more."""

    __slots__ = ("_notes", "_start")

    def __init__(self, notes: BatchNotes):
        self._notes = notes
        self._start = None

    def __enter__(self) -> None:
        caught = self._notes._caught
        self._start = None if caught is None else len(caught)

    def __exit__(self, *exc) -> bool:
        if self._start is not None:
            self._notes._collect(self._start)
        return False


@contextmanager
def batch_notes():
    """Collect the notes of a batch's runs as they are prepared, and say them grouped at the end.

    Each run's preparation goes inside ``notes.run()``; on leaving, every
    :class:`~musculo.MusculoWarning` the runs said is said once with the
    count of runs it concerns (:func:`grouped_notes`), other warnings once
    each, through the warning filters of the caller. A batch refused for a
    bad override (an exception) says none of its runs' notes: the error is
    what is said. Only the main thread collects (the warning filters are the
    process's); in any other thread each run says its notes as it is
    prepared.

    Yields
    ------
    BatchNotes
        Whose :meth:`BatchNotes.run` marks each run.
    """
    if threading.current_thread() is not threading.main_thread():
        yield BatchNotes(None)
        return
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        notes = BatchNotes(caught)
        yield notes
    notes.say()


def prepare_runs(
    scenario: Scenario | str,
    overrides: Sequence[Mapping[str, Any]],
    controller: str = "proposed",
    *,
    plant: Any = None,
    progress: Callable[[int, int], Any] | None = None,
    ready: Callable[[int, PreparedRun], Any] | None = None,
) -> list[PreparedRun]:
    """Validate and pack every override before anything runs.

    ``plant`` is None for the built-in plant, or a plant source with
    ``prepare(scenario, controller)`` (a :class:`musculo.mujoco.plant.MujocoSource`);
    on a plant that is its own geometry (a user's MuJoCo model) an override
    of the scenario's ``arm`` or ``muscles`` is refused, as it would change
    nothing. The notes and warnings the runs say as they are prepared are
    said once each when all are, with the count of runs they concern
    (:func:`batch_notes`).

    Parameters
    ----------
    scenario : Scenario or str
        The base scenario.
    overrides : sequence of mapping
        One mapping of dotted keys per run.
    controller : str
        The controller kind.
    plant : plant source, optional
        See above.
    progress : callable, optional
        Called as ``progress(done, total)`` with the runs prepared so far:
        once with 0 before the first, then after each run.
    ready : callable, optional
        Called as ``ready(i, run)`` with each run as soon as it is prepared,
        in this thread and among the runs' note collection (what it warns
        is said once, after the runs' notes); an exception it raises stops
        the preparing. :func:`musculo.sim.pipeline.run_overrides` starts the
        first runs so while the others are prepared.

    Returns
    -------
    list of PreparedRun

    Raises
    ------
    ScenarioError
        For the first bad override, its field ``overrides[i].KEY`` naming
        its index in the list and the key as given; naming ``overrides`` when
        the runs would take more than :data:`MAX_PREPARED_BYTES` to prepare.
    """
    base = load_scenario(scenario)
    kind = base.controller(controller).kind
    own = bool(getattr(plant, "own_geometry", False))
    checked = check_overrides(overrides)
    check_prepared_size(len(checked), "overrides", "the batch")
    total = len(checked)
    if progress is not None:
        progress(0, total)
    direct = _direct_base(base, kind) if total > 1 else None
    records: dict = {}
    plans: dict = {}
    runs = []
    # each note of the runs' preparing is said once, with the count of runs it concerns
    with batch_notes() as notes, _collector_paused():
        for i, override in enumerate(checked):
            with notes.run():
                runs.append(_prepare_one(base, direct, records, plans, kind, plant, own, i, override))
            if progress is not None:
                progress(i + 1, total)
            if ready is not None:
                ready(i, runs[-1])
    return runs


@contextmanager
def _collector_paused():
    """Python's cyclic garbage collector off inside, back as it was after.

    The records a batch builds (a scenario and its tables per run) all live
    until the batch is done, and they hold no cycles: the collections their
    allocation sets off would only walk them, and every other object of the
    process, again and again (a tenth of the time of preparing 2,000 runs).
    """
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


#: Override keys laid on the records of a batch's base scenario directly: each value checked by the
#: schema's type of its key, then by its record and the scenario, as every value is. The scenario is the
#: one :meth:`~musculo.Scenario.with_overrides` builds from the base's dict form (each of these keys sets
#: one field of one record, ``task.x0`` and ``task.xd`` in place of a posture), without building every
#: record again; any other key, and any value refused, takes that whole way.
DIRECT_KEYS = {
    "task": {"x0": "theta0", "xd": "theta_d", "duration": None},
    "estimate": {"mass": None, "com": None},
    "controller": {"kp": None, "kv": None, "ki": None, "gamma": None, "delay": None},
}


def _direct_base(base: Scenario, kind: str) -> Scenario | None:
    """``base`` as :meth:`~musculo.Scenario.with_overrides` rebuilds it, if the direct way may start there.

    That is where rebuilding it changes nothing its dict form and written
    estimates show (None otherwise: every override then takes the whole way).
    """
    try:
        rebuilt = base.with_overrides({}, controller=kind)
    except MusculoError:
        return None
    if rebuilt.to_dict() != base.to_dict() or rebuilt.estimate.written != base.estimate.written:
        return None
    return rebuilt


def _frozen(value):
    """``value`` as a key that tells apart every value the records could tell apart, or TypeError.

    Numbers by their type and their bits (0.0 and -0.0 differ, 1 and 1.0 and
    True differ), lists and tuples element by element; anything else (an
    array) is no key.
    """
    if isinstance(value, (list, tuple)):
        floats = [(float, v.hex()) for v in value if type(v) is float]
        if len(floats) == len(value):  # plain floats (the common case) at once: the same key
            return (list, tuple(floats))
        return (list, tuple(_frozen(v) for v in value))
    if isinstance(value, float):
        return (type(value), value.hex())
    if isinstance(value, (bool, int, str)):
        return (type(value), value)
    raise TypeError(f"no key of {type(value).__name__}")


def _record(direct: Scenario, kind: str, table: str, values: Mapping[str, Any]):
    """The record of ``table`` of ``direct`` with ``values`` (checked by the schema's types) in place."""
    for name, value in values.items():
        TYPES[table][name].check(f"{table}.{name}", value)  # as the schema checks the dict form
    if table == "task":
        values = dict(values)
        for name in list(values):
            posture = DIRECT_KEYS["task"][name]
            if posture is not None:
                values[posture] = None  # a point replaces the posture of the same start or target
        return replace(direct.task, **values)
    if table == "estimate":
        return replace(direct.estimate, **values, written=direct.estimate.written | set(values))
    return replace(direct.controller(kind), **values)


def _overridden(
    base: Scenario, direct: Scenario | None, kind: str, override: Mapping, records: dict | None = None
) -> Scenario:
    """``base.with_overrides(override, controller=kind)``, the direct way when every key allows it.

    ``direct`` is :func:`_direct_base` of ``base``: the records the direct
    way replaces fields of. ``records`` remembers the records built, by
    their table and values, for the other runs of the batch: the runs of a
    grid share them. A value the direct way refuses goes the whole way,
    which says what is wrong with it as every override is told.
    """
    tables: dict[str, dict[str, Any]] = {}
    if direct is not None:
        for key, value in override.items():
            table, _, name = key.partition(".") if isinstance(key, str) else ("", "", "")
            if name not in DIRECT_KEYS.get(table, ()):
                tables = {}
                break
            tables.setdefault(table, {})[name] = value
    if direct is not None and not override:
        return direct
    if not tables:
        return base.with_overrides(override, controller=kind)
    try:
        changed = {}
        for table, values in tables.items():
            try:
                key = (table, tuple(sorted((name, _frozen(v)) for name, v in values.items())))
            except TypeError:  # an array: built each time
                key = None
            record = None if key is None or records is None else records.get(key)
            if record is None:
                record = _record(direct, kind, table, values)
                if key is not None and records is not None:
                    records[key] = record
            if table == "controller":
                changed["controllers"] = tuple(record if c.kind == kind else c for c in direct.controllers)
            else:
                changed[table] = record
        return replace(direct, **changed)
    except Exception:  # the whole way says what is wrong, naming the key as given
        return base.with_overrides(override, controller=kind)


def _prepare_one(
    base: Scenario,
    direct: Scenario | None,
    records: dict,
    plans: dict,
    kind: str,
    plant,
    own: bool,
    i: int,
    override,
) -> PreparedRun:
    """Run i of :func:`prepare_runs`: its override on ``base``, packed; errors named ``overrides[i].KEY``.

    ``records`` are the records the batch's overrides built (:func:`_overridden`), ``plans`` what the
    batch's runs on the built-in plant share of their packing (``shared`` of :func:`prepare`).
    """
    if own:
        for key in override:
            if str(key).split(".")[0] in ("arm", "muscles"):
                raise ScenarioError(
                    f"the plant is the model {plant.path!r}, not the scenario's arm and muscles: "
                    "this override would change nothing",
                    field=f"overrides[{i}].{key}",
                )
    try:
        sc = _overridden(base, direct, kind, override, records)
        ctl = sc.controller(kind)
        return prepare(sc, ctl, shared=plans) if plant is None else plant.prepare(sc, ctl)
    except MusculoError as exc:
        where = f"overrides[{i}].{exc.field}" if exc.field else f"overrides[{i}]"
        raise ScenarioError(exc.problem, field=where) from None


@contextmanager
def worker_threads(workers: int | None):
    """``workers`` checked (None: every core numba uses); numba set to them, one run a chunk, inside.

    Yields the number of threads; raises a ScenarioError naming ``workers``
    for anything but a whole number from 1 to ``NUMBA_NUM_THREADS``.
    """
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


#: Runs side by side in one lane block, at most: the lane loop's loops over runs
#: compile to vector code of 4 doubles, unrolled four times, so a block needs
#: 20 runs or more to run mostly in it; 32 keeps a block's arrays in the cache.
LANES = 32
#: Lanes a block computes come in multiples of this (the runs, then padding):
#: the loops over lanes compile to vector code of 4 doubles unrolled four
#: times, and a block of 31 runs left 15 to the scalar remainder (a block
#: of 31 took 18 % longer than one of 32).
LANE_VECTOR = 16
#: Fewest runs of one shape that run in lanes; fewer run one by one.
LANE_MIN = 20
#: Fewest samples of a built-in run that, not in lanes, runs through the single run's loop
#: (:func:`~musculo.sim._loop.closed_loop`) in a thread of its own rather than through the batch
#: kernel: the Python around each run (some 0.2-0.4 ms) is then under a few per cent of it,
#: the two measured as fast (200 swing-ups of 10 s: 0.84 s either way on two threads; 30 s: 2.7
#: s against 3.1 s), and a batch of such runs on a cold cache compiles no batch kernel (some
#: 16 s of CPU) besides the loop its first run compiles.
SINGLE_LOOP_ROWS = 10_000


def _pack_lanes(packed: Block, most: int = LANES) -> LaneBlocks:
    """The runs of one shape (a packed :data:`Block`) as :data:`LaneBlocks` of at most ``most``.

    Runs of similar length share a block (a block runs until its longest run
    ends), longest first, and runs of one length share it by their delay (a
    block of one delay reads each view of its line for all its lanes at once,
    one of several delays gathers each run's from its own slot, which took a
    quarter longer); the blocks are filled evenly. Every block has the
    same number of lanes, the most runs of a block rounded up to whole
    vectors (:data:`LANE_VECTOR`): a lane past a block's count holds a copy
    of the block's first run and is computed, never read. The Hill-type
    parameters are laid out (N_PACKED, m, lanes) (see
    :mod:`musculo.physics._hill`), the other arrays as their runs' with the
    lanes last.
    """
    runs = packed.settings
    R = runs.shape[0]
    B = -(-R // most)
    order = np.lexsort((runs["delay_samples"], -runs["rows"]))
    count = np.array([R // B + (b < R % B) for b in range(B)], dtype=np.int64)
    width = min(most, -(-int(count.max()) // LANE_VECTOR) * LANE_VECTOR)
    run = np.full((B, width), -1, dtype=np.int64)
    start = 0
    for b in range(B):
        run[b, : count[b]] = order[start : start + count[b]]
        start += count[b]
    take = np.where(run >= 0, run, run[:, :1])

    def lanes_of(values: np.ndarray) -> np.ndarray:
        # (R, ...) -> (B, ..., width): each block's runs on the last axis
        return np.ascontiguousarray(np.moveaxis(values[take], 1, -1))

    per_run = {
        name: runs[name] if name in LANE_FIELDS else getattr(packed, name) for name in Lanes._fields[1:]
    }
    per_run["hill"] = np.swapaxes(per_run["hill"], 1, 2)  # (R, N_PACKED, m)
    arrays = tuple(lanes_of(a) for a in per_run.values())
    return LaneBlocks(count, run, runs[take[:, 0]], arrays)


def _run_block(block: list[PreparedRun], keep: bool, pool: ThreadPoolExecutor | None = None):
    """Pack one block of runs (same muscles and muscle model) and run it; returns its :data:`BlockOut`.

    With a thread ``pool`` the runs share their shape (:func:`~musculo.sim.record.lane_shape`)
    and run side by side, a lane block per thread at a time (:func:`start_lanes`); else one by
    one in numba's parallel loop (:func:`_batch`).
    """
    if pool is None:
        packed, out, muscles = _packed(block, keep)
        _batch(packed, out, muscles)
        return out
    if pool._max_workers == 1:  # with one thread, in this one
        packed, out, muscles = _packed(block, keep)
        lanes = _pack_lanes(packed)
        for b in range(len(lanes.count)):
            _lane_block(lanes, packed, out, b, muscles)
        return out
    out, futures = start_lanes(block, keep, pool)
    for future in futures:
        future.result()
    return out


def start_lanes(block: list[PreparedRun], keep: bool, pool: ThreadPoolExecutor):
    """Pack runs of one shape into lane blocks and hand each to the next free thread of ``pool``.

    The blocks run side by side (:func:`_lane_block` releases the GIL),
    longest first (the packing's order); this thread goes on at once.

    Returns
    -------
    tuple of (BlockOut, list of Future)
        Where the runs' outcomes are written, complete once every future is done.
    """
    packed, out, muscles = _packed(block, keep)
    lanes = _pack_lanes(packed)
    futures = [pool.submit(_lane_block, lanes, packed, out, b, muscles) for b in range(len(lanes.count))]
    return out, futures


def _packed(block: list[PreparedRun], keep: bool):
    """The :data:`Block` of ``block``'s runs, the :data:`BlockOut` their outcomes go to, and their muscles."""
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
    # the block's runs share their muscle model (run_prepared groups them so)
    muscles = HILL_MUSCLES if runs[0]["muscle_model"] == HILL else IDEAL_MUSCLES
    return packed, out, muscles


def _result(
    inputs: PreparedRun, rows: int, clips: int, infeasible: int, status: int, offset: int, traj
) -> Result:
    """The :class:`Result` of one run, as :func:`musculo.simulate` builds it."""
    sl = slice(offset, offset + rows)
    record = Record(*(a[sl].copy() if a.shape[0] else a for a in traj))
    return inputs.result(record, status=status, rows=rows, clips=clips, infeasible=infeasible)


def run_on_plant(run: PreparedRun, metrics_out: np.ndarray):
    """One run through its plant's loop (the single run's, built in); its metrics into ``metrics_out``.

    The loop releases the GIL, so runs on several threads run side by side.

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


def run_prepared(
    runs: Sequence[PreparedRun],
    labels: Sequence[Mapping[str, Any]] | None = None,
    *,
    trajectories: bool = False,
    workers: int | None = None,
    progress: Callable[[int, int], Any] | None = None,
    lanes: bool = True,
) -> BatchResult:
    """Run prepared runs in parallel (see :func:`musculo.simulate_many`); row i starts with ``labels[i]``.

    With ``lanes`` False every run goes one by one (the same numbers, to the
    bit): a small batch on a cold cache then does not compile the lanes' kernel.
    A built-in run one by one of :data:`SINGLE_LOOP_ROWS` samples or more
    goes through the single run's loop in a thread, as a run on another
    plant does; shorter ones through the batch kernel (the same numbers).

    Parameters
    ----------
    runs : sequence of PreparedRun
        The runs, from :func:`~musculo.sim.prepare.prepare`; built-in runs of
        one shape run side by side, runs on another plant (a MuJoCo model)
        one per thread.
    labels : sequence of dict, optional
        One dict per run: the columns its row starts with; default none.
    trajectories : bool, default False
        Also keep every run's full :class:`~musculo.sim.result.Result`
        (``BatchResult.results``).
    workers : int, optional
        Threads, 1 to the cores numba uses (``NUMBA_NUM_THREADS``); default all.
    progress : callable, optional
        Called as ``progress(done, total)`` (runs) after each block of runs.
    lanes : bool, default True
        Whether runs of one shape may run side by side in lanes.

    Returns
    -------
    BatchResult
        One row per run, in the order given: its labels, the metrics and
        ``reason``.

    Raises
    ------
    ScenarioError
        (field ``workers``) for a ``workers`` that is not a whole number
        from 1 to the cores numba uses.
    """
    items = [{}] * len(runs) if labels is None else list(labels)
    outcomes = Outcomes(runs, trajectories, progress)
    with worker_threads(workers) as nthreads, ThreadPoolExecutor(max_workers=nthreads) as pool:
        run_parts(range(len(runs)), outcomes, pool, nthreads, lanes=lanes)
    return outcomes.assemble(items)


class Outcomes:
    """What a batch's runs gave, filled in as their parts end; its :class:`BatchResult` at the end.

    Parameters
    ----------
    runs : sequence of PreparedRun
        The batch's runs (a list filled in as they are prepared, for
        :mod:`musculo.sim.pipeline`): read when a part is taken.
    keep : bool
        Whether every run's :class:`~musculo.sim.result.Result` is kept.
    progress : callable, optional
        Called as ``progress(done, total)`` (runs) as parts end.
    """

    def __init__(self, runs: Sequence[PreparedRun], keep: bool, progress=None):
        n = len(runs)
        self.runs, self.keep, self.progress = runs, keep, progress
        self.metrics = np.full((n, N_METRICS), math.nan)
        self.status = np.zeros(n, dtype=np.int64)
        self.used = np.zeros(n, dtype=np.int64)
        self.clips = np.zeros(n, dtype=np.int64)
        self.infeasible = np.zeros(n, dtype=np.int64)
        self.results: list[Result | None] = [None] * n
        self.done = 0

    def take_block(self, part: Sequence[int], out) -> None:
        """The outcomes of runs ``part`` from the :data:`BlockOut` they ran into, in its order."""
        self.metrics[part] = out.metrics
        self.status[part] = out.status
        self.used[part] = out.used
        self.clips[part] = out.clips
        self.infeasible[part] = out.infeasible
        if self.keep:
            for k, i in enumerate(part):
                self.results[i] = _result(
                    self.runs[i],
                    int(out.used[k]),
                    int(out.clips[k]),
                    int(out.infeasible[k]),
                    int(out.status[k]),
                    int(out.offset[k]),
                    out.traj,
                )
        self.ended(len(part))

    def take_run(self, i: int, result: Result, st: int, nr: int, nc: int, ni: int) -> None:
        """The outcome of run i, run alone (its metrics already in place)."""
        self.status[i], self.used[i], self.clips[i], self.infeasible[i] = st, nr, nc, ni
        if self.keep:
            self.results[i] = result
        self.done += 1

    def ended(self, count: int) -> None:
        """``count`` more runs ended: say so to ``progress``."""
        self.done += count
        if self.progress is not None:
            self.progress(self.done, len(self.runs))

    def assemble(self, items: Sequence[Mapping[str, Any]]) -> BatchResult:
        """The :class:`BatchResult`: row i starts with ``items[i]``."""
        rows = _rows(items, self.runs, self.metrics, self.status, self.used, self.clips, self.infeasible)
        return BatchResult(rows, [r.scenario for r in self.runs], self.results if self.keep else None)


def lane_group(run: PreparedRun, lanes: bool = True) -> tuple:
    """The group of a built-in run: its number of muscles, muscle model and lane shape.

    The shape is :func:`~musculo.sim.record.lane_shape` (None: the run does
    not go in lanes, nor any run when ``lanes`` is False).
    """
    shape = lane_shape(run.settings, run.sites, run.sites_hat) if lanes else None
    return run.n_muscles, run.is_hill, shape


def run_parts(
    indices: Sequence[int],
    outcomes: Outcomes,
    pool: ThreadPoolExecutor,
    nthreads: int,
    *,
    lanes: bool = True,
) -> None:
    """Run ``outcomes.runs[i]`` for each i of ``indices`` on ``nthreads`` threads of ``pool``.

    Built-in runs of one shape run side by side in lanes (:data:`LANE_MIN`
    or more of them); the others with the same number of muscles and muscle
    model share one packed block and run one by one; runs on another plant
    (a MuJoCo model) and long built-in runs not in lanes one per thread.
    """
    runs = outcomes.runs
    groups: dict[tuple, list[int]] = {}
    others = []
    for i in indices:
        if runs[i].plant is None:
            groups.setdefault(lane_group(runs[i], lanes), []).append(i)
        else:
            others.append(i)
    for key, idx in list(groups.items()):
        if key[2] is not None and len(idx) < LANE_MIN:
            groups.setdefault((*key[:2], None), []).extend(groups.pop(key))
    n = len(indices)
    for (_, _, shape), idx in groups.items():
        in_lanes = shape is not None
        # without a progress callback or trajectories one call per group
        # balances best; otherwise parts of a few runs (blocks) per thread
        whole = outcomes.progress is None and not outcomes.keep
        size = n if whole else (4 * LANES if in_lanes else 8) * nthreads
        for start in range(0, len(idx), size):
            part = idx[start : start + size]
            side_by_side = in_lanes and len(part) >= LANE_MIN
            if not side_by_side:
                # long runs one by one: through the single run's loop, one per thread (below)
                others += [i for i in part if runs[i].rows >= SINGLE_LOOP_ROWS]
                part = [i for i in part if runs[i].rows < SINGLE_LOOP_ROWS]
                if not part:
                    continue
            out = _run_block([runs[i] for i in part], outcomes.keep, pool if side_by_side else None)
            outcomes.take_block(part, out)
    others.sort()
    if others:
        for i, ran in zip(
            others, pool.map(lambda i: run_on_plant(runs[i], outcomes.metrics[i]), others), strict=True
        ):
            outcomes.take_run(i, *ran)
            if outcomes.done % max(1, nthreads) == 0 or i == others[-1]:
                outcomes.ended(0)


def _rows(items, runs, metrics, status, used, clips, infeasible) -> list[dict]:
    """Row i: ``items[i]``, then run i's metrics (:func:`~musculo.sim.metrics.metrics_dict`) and reason.

    The arrays become Python numbers at once, not element by element (2,000
    runs' rows took 30 ms so).
    """
    values = metrics.tolist()
    status, used, clips, infeasible = status.tolist(), used.tolist(), clips.tolist(), infeasible.tolist()
    rows = []
    for i, d in enumerate(items):
        run = runs[i]
        frac = infeasible[i] / max(1, used[i] * run.n_muscles) if run.is_hill else None
        row = dict(d)
        row.update(metrics_dict(values[i], clips[i], status[i] != Status.FINISHED, frac))
        row["reason"] = Status(status[i]).reason
        rows.append(row)
    return rows
