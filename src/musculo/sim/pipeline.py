"""The public batch: its first runs start in lanes while the others are still prepared.

:func:`musculo.simulate_many` prepares a batch's runs in this thread, one
after another (:func:`~musculo.sim.batch.prepare_runs`: every override
validated and packed), and runs them on all cores. Preparing is Python, so
it takes one core; had the lanes waited for the last run to be prepared, the
other cores would idle the while (a tenth of the call's time for 2,000
swing-ups on two cores). :func:`run_overrides` hands the lanes each part of
:data:`PART_RUNS` runs per thread of one shape as soon as it is prepared
(:func:`~musculo.sim.batch.start_lanes`; the lanes release the GIL) and goes
on preparing; what is left at the end runs as
:func:`~musculo.sim.batch.run_prepared` runs it. Each run gives the numbers
it gives there, to the bit, whichever block it runs in. A run on another
plant (a MuJoCo model) starts on the next free thread as soon as it is
prepared (:func:`~musculo.sim.batch.run_on_plant`, on its own ``MjData``;
preparing the next runs only reads the model those run, and builds what it
changes, the believed masses' model, as a copy).

A bad override is refused as before, naming it, and nothing of the batch is
said but the error: no result, no note of its runs, no progress. The runs
already started are dropped (the lane blocks not begun are cancelled; one
begun runs to its end, some 0.1 s, or a MuJoCo run). The error comes as soon as it would
without the lanes: when preparing reaches it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

from ..config.scenario import Scenario
from .batch import (
    LANES,
    BatchResult,
    Outcomes,
    lane_group,
    prepare_runs,
    run_on_plant,
    run_parts,
    run_prepared,
    start_lanes,
    worker_threads,
)
from .prepare import PreparedRun

__all__ = ["PART_RUNS", "run_overrides"]

#: Runs per thread of one lane shape that start together, once prepared: two
#: lane blocks (:data:`~musculo.sim.batch.LANES`). Parts of four blocks started
#: later: 400 public runs (``benchmarks/lanes.py``) took 7 % longer, 2,000 as long
#: (medians of 21 and 9 alternating calls); of one block, 2-5 % longer than of two
#: (more blocks of mixed delays).
PART_RUNS = 2 * LANES


def run_overrides(
    scenario: Scenario | str,
    items: Sequence[Mapping[str, Any]],
    controller: str = "proposed",
    *,
    plant: Any = None,
    trajectories: bool = False,
    workers: int | None = None,
    progress: Callable[[int, int], Any] | None = None,
) -> BatchResult:
    """Prepare and run one run per override (:func:`musculo.simulate_many`); one row per override.

    Parameters
    ----------
    scenario : Scenario or str
        The base scenario.
    items : sequence of mapping
        One mapping of dotted keys per run (checked by
        :func:`~musculo.sim.batch.check_overrides`).
    controller : str
        The controller kind.
    plant : plant source, optional
        As for :func:`~musculo.sim.batch.prepare_runs`; None for the
        built-in plant.
    trajectories, workers, progress
        As for :func:`~musculo.sim.batch.run_prepared`.

    Returns
    -------
    BatchResult
        One row per override, in order.

    Raises
    ------
    ScenarioError
        For the first bad override (:func:`~musculo.sim.batch.prepare_runs`),
        or ``workers`` out of range.
    """
    with worker_threads(workers) as nthreads:
        if nthreads == 1:
            # nothing to overlap: preparing beside the runs would take a core more than asked for
            runs = prepare_runs(scenario, items, controller, plant=plant)
            return run_prepared(runs, items, trajectories=trajectories, workers=nthreads, progress=progress)
        return _overlapped(scenario, items, controller, plant, trajectories, nthreads, progress)


def _overlapped(scenario, items, controller, plant, trajectories, nthreads, progress) -> BatchResult:
    """:func:`run_overrides` on ``nthreads`` threads (2 or more)."""
    with ThreadPoolExecutor(max_workers=nthreads) as pool:
        outcomes = Outcomes([None] * len(items), trajectories, progress)
        feed = _Feed(pool, PART_RUNS * nthreads, outcomes)
        try:
            prepare_runs(scenario, items, controller, plant=plant, ready=feed.add)
            rest = feed.finish()
            feed.wait()
            run_parts(rest, outcomes, pool, nthreads)
        except BaseException:
            feed.cancel()
            raise
    return outcomes.assemble(items)


class _Feed:
    """The lane parts and MuJoCo runs of a batch being prepared: started as they are ready, taken in order.

    A run on another plant starts on the next free thread as soon as it is
    prepared (:func:`~musculo.sim.batch.run_on_plant`).

    Runs of one lane group (:func:`~musculo.sim.batch.lane_group`) gather
    until ``size`` of them are prepared; that part then starts in lanes
    (:func:`~musculo.sim.batch.start_lanes`). Once every run is prepared,
    :meth:`finish` starts each started shape's last part and leaves the
    runs of the shapes never started to :func:`~musculo.sim.batch.run_parts`;
    :meth:`wait` takes the parts' outcomes in order (so ``progress`` hears
    of runs done only once the batch is accepted: a refused batch says only
    its error).
    """

    def __init__(self, pool: ThreadPoolExecutor, size: int, outcomes: Outcomes):
        self.pool, self.size, self.outcomes = pool, size, outcomes
        self.gathering: dict[tuple, list[int]] = {}
        self.started: set[tuple] = set()
        self.parts: list[tuple[list[int], Any, list[Future]]] = []
        self.taken = 0
        self.others: list[int] = []
        self.alone: list[tuple[int, Future]] = []

    def add(self, i: int, run: PreparedRun) -> None:
        """Run i is prepared: start it if it is on another plant; else gather it, and start its
        shape's part when that is full."""
        self.outcomes.runs[i] = run
        if run.plant is not None:
            self.alone.append((i, self.pool.submit(run_on_plant, run, self.outcomes.metrics[i])))
            return
        key = lane_group(run)
        if key[2] is None:
            self.others.append(i)
        else:
            part = self.gathering.setdefault(key, [])
            part.append(i)
            if len(part) == self.size:
                self._start(key)

    def _start(self, key: tuple) -> None:
        part = self.gathering.pop(key)
        self.started.add(key)
        out, futures = start_lanes([self.outcomes.runs[i] for i in part], self.outcomes.keep, self.pool)
        self.parts.append((part, out, futures))

    def _take(self) -> None:
        part, out, futures = self.parts[self.taken]
        for future in futures:
            future.result()
        self.outcomes.take_block(part, out)
        self.taken += 1

    def finish(self) -> list[int]:
        """Start the last part of each shape already started; the indices of the runs left, in order.

        That part goes in lanes however few its runs (the lanes' kernel is
        compiled, and each run's numbers are the same there). A shape never
        started (fewer than ``size`` runs) is left, so that
        :func:`~musculo.sim.batch.run_parts` runs it as it would: in lanes
        from :data:`~musculo.sim.batch.LANE_MIN` runs on.
        """
        rest = list(self.others)
        for key in list(self.gathering):
            if key in self.started:
                self._start(key)
            else:
                rest += self.gathering.pop(key)
        return sorted(rest)

    def wait(self) -> None:
        """Wait for every part and run started and take their outcomes, in order."""
        while self.taken < len(self.parts):
            self._take()
        for i, future in self.alone:
            self.outcomes.take_run(i, *future.result())
            self.outcomes.ended(0)

    def cancel(self) -> None:
        """Cancel the lane blocks and runs not begun; those begun end on their own (the pool waits)."""
        for _, _, futures in self.parts:
            for future in futures:
                future.cancel()
        for _, future in self.alone:
            future.cancel()
