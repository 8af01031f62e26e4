"""A sweep of a chain scenario: every run validated first, then chunk by chunk into the results file.

:func:`run_chain_sweep` is :func:`musculo.sweep.runner.run_sweep` for an arm
of any chain of joints (SPEC sec. 13). Each run is the chain scenario with its
overrides (dotted keys, ``estimate.mass_scale.humerus`` for a body's entry);
every one is checked and designed (its feed-forward, "auto" included) in the
calling thread before anything runs or is written; the compiled loops then
run chunk by chunk on local threads (the loop releases the GIL and each run
has its own ``MjData``), each chunk's rows appended to the results file as
soon as it is done. An interrupted sweep resumes where it stopped; the file is
locked while a sweep writes it.

With a scheduler the designed runs go, chunk by chunk, to the workers of a
running dask cluster (:func:`musculo.sweep.cluster.run_chunks`): each chunk
carries its runs' compiled model, design and controller, so a worker needs
musculo and MuJoCo of the same versions, not the model file, nor the
feed-forward's solver. A chunk whose worker dies is run again elsewhere; one
that still fails writes no rows: the sweep then raises :class:`ChunksFailed`
after the other chunks, their rows kept, and the same call runs what is
missing.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from ..config.chain import ChainScenario
from ..config.checks import whole
from ..errors import MusculoError, ResultsFileError, ScenarioError
from ..files import locked
from ..run.chain import chain_plant, chain_scenario
from .cluster import (
    CONNECT_TIMEOUT,
    ChunksFailed,
    check_cluster_options,
    connect,
    run_chunks,
)
from .grid import Grid, expand_grid
from .progress import StderrProgress
from .results import HEAD_KEYS, open_results, read_results
from .runner import _check_row, _describe

__all__ = ["CHAIN_ROW_KEYS", "MAX_CHAIN_RUNS", "ChunksFailed", "run_chain_sweep"]

#: The most runs of one chain sweep (each is designed before any runs).
MAX_CHAIN_RUNS = 100_000
#: What each row of a chain sweep holds after its description.
CHAIN_ROW_KEYS = (
    "final_error_m",
    "steady_state_error_m",
    "max_error_m",
    "settled_s",
    "swing_m",
    "clips",
    "lam_min_Nm_per_rad",
    "diverged",
    "status",
)


def _row(result) -> dict[str, Any]:
    m = result.metrics()
    return {**{k: m[k] for k in CHAIN_ROW_KEYS if k in m}, "lam_min_Nm_per_rad": result.lam_min}


def _chain_chunk(prepared: list, **_) -> list[dict]:
    """One chunk on a cluster worker: the rows of its designed runs, one after another."""
    return [_row(p.run()) for p in prepared]


def run_chain_sweep(
    scenario,
    grid: Grid | Mapping[str, Sequence] | Sequence[Mapping[str, Any]],
    *,
    plant,
    out: str | Path,
    chunk: int | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    connect_timeout: float = CONNECT_TIMEOUT,
    progress=True,
) -> list[dict]:
    """Run a chain scenario over a grid of overrides into the results file ``out``.

    Parameters
    ----------
    scenario : ChainScenario, str or Path
    grid : Grid, mapping of key -> values, or list of override dicts
        As for :func:`musculo.sweep.grid.expand_grid`.
    plant : Plant
        A chain plant.
    out : str or Path
        The results file (.csv, .jsonl, .ndjson, .parquet, .pq); rows already
        in it are kept and not run again.
    chunk : int, optional
        Runs per chunk (written together); default twice the workers (with
        a scheduler, 4).
    workers : int, optional
        Local threads; default all cores. Not with a scheduler.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running dask scheduler: the chunks run on
        its workers (see the module's docstring). It is reached before
        anything is written.
    connect_timeout : float
        Seconds to reach the scheduler and hear it answer.
    progress : bool or callable
        True: progress on standard error; a callable gets (done, total).

    Returns
    -------
    list of dict
        Every row of the file, in grid order.

    Raises
    ------
    ScenarioError, ParameterError, PlantError
        Before anything runs or is written: a bad override (naming its run
        and key), a run the design refuses, bad arguments.
    ResultsFileError
        Before anything runs: the file is in use, or holds another sweep's rows.
    ChunksFailed
        After the other chunks: runs whose chunk failed on the cluster (no rows).
    """
    from ..mujoco.chain_run import prepare_chain

    chain = chain_plant(plant).chain
    base: ChainScenario = chain_scenario(scenario)
    g = expand_grid(grid)
    if len(g) > MAX_CHAIN_RUNS:
        raise ScenarioError(f"{len(g):,} runs; at most {MAX_CHAIN_RUNS:,} in a chain sweep", field="grid")
    check_cluster_options(scheduler, workers, connect_timeout)
    threads = workers or os.cpu_count() or 1
    chunk = (4 if scheduler is not None else 2 * threads) if chunk is None else chunk
    whole("chunk", chunk, low=1, error=ScenarioError)
    # the scheduler first: one that cannot be reached is said before the runs are designed
    client = connect(scheduler, timeout=connect_timeout) if scheduler is not None else None
    try:
        prepared, designs = [], {}
        # designing takes a while ("auto" is a semidefinite programme per target and estimate): said
        # every few seconds, as a planar sweep's preparing is
        designing = StderrProgress(f"sweep {g.name}: designed", final=False) if progress is True else None
        if designing is not None:
            designing(0, len(g))
        for i, overrides in enumerate(g.overrides):  # every run checked and designed, once, before any runs
            try:
                run = prepare_chain(chain, base.with_overrides(overrides), say=i == 0, designs=designs)
                prepared.append(run)
                if designing is not None:
                    designing(i + 1, len(g))
            except MusculoError as exc:
                raise type(exc)(f"run {i}: {exc.problem}", field=exc.field) from None
        return _run(base, g, prepared, Path(out), chunk, threads, client, progress)
    finally:
        if client is not None:
            client.close()


def _run(base, g, prepared, path: Path, chunk: int, threads: int, client, progress) -> list[dict]:
    """Run the runs not yet in the results file ``path``, here or on the cluster; every row, in grid order."""
    kind = base.controller.kind
    if path.parent != Path(""):
        path.parent.mkdir(parents=True, exist_ok=True)
    with locked(path, field="out"):
        table = open_results(path, (*HEAD_KEYS, *g.columns, *CHAIN_ROW_KEYS))
        descr = [_describe(base.name, kind, g, i) for i in range(len(g))]
        have = set()
        for row in table.existing():
            i = _check_row(row, descr, table, path, first=CHAIN_ROW_KEYS[0])
            if i in have:
                raise ResultsFileError(
                    f"{path} holds run {i} twice; give a new file or delete it", field="out"
                )
            have.add(i)
        todo = [i for i in range(len(g)) if i not in have]
        report = StderrProgress(f"sweep {g.name}") if progress is True else (progress or None)
        done = len(have)
        if report is not None:
            report(done, len(g))
        chunks = [todo[s : s + chunk] for s in range(0, len(todo), chunk)]
        lost: dict[int, str] = {}

        def emit(c: int, rows: list[dict]) -> None:
            nonlocal done
            if c in lost:  # no rows: the run is missing from the file, and a rerun runs it
                return
            table.append([{**descr[i], **row} for i, row in zip(chunks[c], rows, strict=True)])
            done += len(chunks[c])
            if report is not None:
                report(done, len(g))

        if client is None:
            with ThreadPoolExecutor(max_workers=threads) as pool:
                for c, idx in enumerate(chunks):
                    emit(c, [_row(r) for r in pool.map(lambda i: prepared[i].run(), idx)])
        else:

            def failed(c: int, reason: str) -> list[dict]:
                lost[c] = reason
                return []

            tasks = {c: (_chain_chunk, ([prepared[i] for i in idx],)) for c, idx in enumerate(chunks)}
            run_chunks(tasks, emit, failed, client=client)
        table.finish()
    if lost:
        raise ChunksFailed.of(lost, chunks, len(g), path)
    rows = read_results(path)
    rows.sort(key=lambda r: r["index"])
    return rows
