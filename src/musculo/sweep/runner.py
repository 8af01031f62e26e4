"""Running a sweep: every run validated first, then chunk by chunk into the results file.

A sweep is a list of runs of one scenario, each with its own overrides
(dotted keys as in the TOML file). :func:`run_sweep` validates and packs
every run once (:func:`musculo.sim.prepare_runs`), then runs them chunk by
chunk with :func:`musculo.sim.run_prepared` (on the local cores, or as dask
tasks), appending each chunk's rows to the results file as soon as it is
done: an interrupted sweep resumes where it stopped, and running it again
gives the same file as an uninterrupted run.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from ..config.checks import whole
from ..config.load import load_scenario, scenario_from_dict
from ..config.scenario import Scenario
from ..errors import PlantError, ResultsFileError, ScenarioError
from ..files import locked
from ..run.plant import Plant
from ..sim.batch import PREPARED_RUN_BYTES, ROW_KEYS, check_prepared_size, prepare_runs, run_prepared
from .cluster import (
    CONNECT_TIMEOUT,
    ChunksFailed,
    check_address,
    check_connect_timeout,
    check_workers,
    connect,
    run_chunks,
)
from .grid import Grid, expand_grid, study
from .progress import StderrProgress
from .results import HEAD_KEYS, cell, jsonable, open_results, read_results

__all__ = ["MAX_DASK_TASKS", "run_sweep"]

#: The most chunks the dask backend runs at a time (``workers``).
MAX_DASK_TASKS = 1024
#: From this many runs on, the default progress says at once that the runs are
#: being prepared (about 2.5 s and 120 MB per 10,000), then reports every few
#: seconds as it goes.
PREPARE_NOTE_RUNS = 10_000


def _run_chunk(runs, workers: int | None):
    return list(run_prepared(runs, workers=workers))


def _rows_numba(runs, chunks, workers):
    for idx in chunks:
        yield idx, _run_chunk([runs[i] for i in idx], workers)


def _sweep_chunk(scenario_data: dict, kind: str, overrides: list, plant=None, *, threads: int | None = None):
    """One chunk on a cluster worker: the rows of ``overrides`` of the scenario ``scenario_data``.

    ``plant`` is None (the built-in plant) or the sweep's plant source, which
    carries its model with it (:class:`musculo.mujoco.plant.MujocoSource`).
    """
    runs = prepare_runs(scenario_from_dict(scenario_data), overrides, kind, plant=plant)
    return list(run_prepared(runs, workers=threads))


def _run_on_cluster(base, kind, g, chunks, client, emit, source) -> dict[int, str]:
    """Run the chunks on a dask cluster; ``emit(indices, rows)`` as each finishes.

    Returns ``{chunk: reason}`` of the chunks that kept failing: they give no
    rows, so that the same sweep again runs them.
    """
    data = base.to_dict()
    tasks = {
        c: (_sweep_chunk, (data, kind, [g.overrides[i] for i in idx], source)) for c, idx in enumerate(chunks)
    }
    lost: dict[int, str] = {}

    def failed(c, reason):
        lost[c] = reason
        return None

    def done(c, rows):
        if rows is not None:
            emit(chunks[c], rows)

    run_chunks(tasks, done, failed, client=client, remote_args={"threads": 1})
    return lost


def _rows_dask(runs, chunks, workers):
    import dask

    # several chunks at a time, each single-threaded, as dask tasks; their
    # rows are written in order as each group completes
    width = workers if workers is not None else max(1, os.cpu_count() or 1)
    for start in range(0, len(chunks), width):
        group = chunks[start : start + width]
        tasks = [dask.delayed(_run_chunk)([runs[i] for i in idx], 1) for idx in group]
        yield from zip(group, dask.compute(*tasks), strict=True)


def run_sweep(
    scenario: Scenario | str,
    grid: Grid | Mapping[str, Sequence] | Sequence[Mapping[str, Any]] | str,
    controller: str = "proposed",
    *,
    out: str | Path,
    chunk: int = 128,
    progress: Callable[[int, int], Any] | bool = True,
    backend: str = "numba",
    workers: int | None = None,
    scheduler: str | None = None,
    connect_timeout: float = CONNECT_TIMEOUT,
    plant: Plant | str = "builtin",
) -> list[dict]:
    """Run every point of ``grid`` and append the rows to ``out`` chunk by chunk.

    Parameters
    ----------
    scenario : Scenario or str
        The base scenario (registered name or TOML path).
    grid : Grid, mapping, list of dict or str
        A mapping of dotted keys to value lists (their cartesian product), an
        explicit list of override dicts, a :class:`Grid`, or the name of a
        study in :data:`STUDIES` (built for ``scenario``).
    controller : str
        Controller kind of every run.
    out : path
        The results file: CSV, JSON lines if it ends in ``.jsonl``, Parquet
        if it ends in ``.parquet`` (part files in ``out.parts/`` until the
        sweep is complete; ``pip install "musculo[parquet]"``). Rows already
        there (from an interrupted sweep) are kept and not run again.
    chunk : int
        Runs per chunk; each finished chunk is appended at once.
    progress : callable or bool
        ``progress(done, total)`` after each chunk; ``True`` prints a line to
        standard error every few seconds, while the runs are prepared too
        (from :data:`PREPARE_NOTE_RUNS` runs on, a first line at once);
        ``False`` is silent.
    backend : {"numba", "dask"}
        ``"numba"`` runs each chunk on all cores with :func:`musculo.simulate_many`;
        ``"dask"`` runs chunks as ``dask.delayed`` tasks (``pip install
        musculo[dask]``; a running ``dask.distributed`` client is used).
    workers : int, optional
        Threads per chunk (numba) or chunks at a time (dask).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running dask.distributed scheduler: the
        chunks run on its workers (one thread each) whatever ``backend``
        says; see :mod:`musculo.sweep.cluster`.
    connect_timeout : float
        Seconds allowed to reach the scheduler and hear it answer; the
        connection is made before any file is written, so a scheduler that
        cannot be reached leaves nothing behind.
    plant : Plant or {"builtin", "mujoco"}
        The plant of every run, as for :func:`musculo.simulate`: on MuJoCo
        each run steps its own ``MjData`` of the one model (one run per
        thread; on a cluster the chunks carry the model), and the rows gain
        the columns ``plant`` and ``model``.

    Returns
    -------
    list of dict
        Every row of the file, in grid order, values parsed as by
        :func:`read_results`.

    Raises
    ------
    ScenarioError
        Before anything runs: a bad override (naming its index and key), bad
        arguments, a grid whose prepared runs would take more than
        :data:`musculo.sim.batch.MAX_PREPARED_BYTES` (naming ``grid``).
    ResultsFileError
        Before anything runs: the results file is in use by another sweep
        (its lock, ``out`` + ``.lock``, is held), holds rows of another sweep,
        or holds a run twice.
    ChunksFailed
        On a cluster, after every other chunk: chunks that kept failing, whose
        runs have no row (:mod:`musculo.sweep.cluster`); the same sweep again
        runs them.
    """
    base = load_scenario(scenario)
    kind = base.controller(controller).kind
    g = study(grid, base) if isinstance(grid, str) else expand_grid(grid)
    whole("chunk", chunk, low=1, error=ScenarioError)
    if backend not in ("numba", "dask"):
        raise ScenarioError(f"must be 'numba' or 'dask', got {backend!r}", field="backend")
    if backend == "dask":
        try:
            import dask  # noqa: F401
        except ImportError:
            raise PlantError('needs dask: pip install "musculo[dask]"', field="backend") from None
    if scheduler is not None:
        check_address(scheduler)
        if workers is not None:
            raise ScenarioError(
                "a cluster's workers run each chunk on one thread: give no workers", field="workers"
            )
    check_connect_timeout(connect_timeout)
    if workers is not None and backend == "numba":
        check_workers(workers)
    elif workers is not None:  # dask: chunks at a time
        whole("workers", workers, low=1, high=MAX_DASK_TASKS, error=ScenarioError)
    source = Plant.planar_of(plant).source
    check_prepared_size(len(g), "grid", f"the grid {g.name!r}")
    # every override is checked, once, before anything runs or is written
    preparing = None
    if progress is True:
        preparing = StderrProgress(f"sweep {g.name}: prepared", final=False)
        if len(g) >= PREPARE_NOTE_RUNS:
            print(
                f"sweep {g.name}: preparing {len(g):,} runs "
                f"(about {len(g) * PREPARED_RUN_BYTES / 1e9:.2g} GB) before the first one runs",
                file=sys.stderr,
                flush=True,
            )
    runs = prepare_runs(base, g.overrides, kind, plant=source, progress=preparing)
    client = connect(scheduler, timeout=connect_timeout) if scheduler is not None else None
    try:
        path = Path(out)
        if path.parent != Path(""):
            path.parent.mkdir(parents=True, exist_ok=True)
        # one sweep at a time per results file: a second process is refused at once
        with locked(path, field="out"):
            rows = _run_locked(base, kind, g, runs, path, chunk, progress, backend, workers, client, source)
    finally:
        if client is not None:
            client.close()
    rows.sort(key=lambda r: r["index"])
    return rows


def _run_locked(base, kind, g, runs, path, chunk, progress, backend, workers, client, source) -> list[dict]:
    # a run on another plant says which: a file of the built-in plant's rows is another sweep
    plant = {} if source is None else source.describe()
    table = open_results(path, (*HEAD_KEYS, *plant, *g.columns, *ROW_KEYS))
    descr = [{**_describe(base.name, kind, g, i), **plant} for i in range(len(g))]
    have = set()
    for row in table.existing():
        i = _check_row(row, descr, table, path)
        if i in have:
            raise ResultsFileError(
                f"{path} holds run {i} twice (written by two sweeps at once?); give a new file or delete it",
                field="out",
            )
        have.add(i)
    todo = [i for i in range(len(g)) if i not in have]
    chunks = [todo[s : s + chunk] for s in range(0, len(todo), chunk)]

    report = StderrProgress(f"sweep {g.name}") if progress is True else (progress or None)
    total = len(g)
    done = len(have)
    if report is not None:
        report(done, total)

    def emit(idx, rows):
        nonlocal done
        table.append([{**descr[i], **row} for i, row in zip(idx, rows, strict=True)])
        done += len(idx)
        if report is not None:
            report(done, total)

    lost: dict[int, str] = {}
    if client is not None:
        lost = _run_on_cluster(base, kind, g, chunks, client, emit, source)
    else:
        for idx, rows in (_rows_dask if backend == "dask" else _rows_numba)(runs, chunks, workers):
            emit(idx, rows)
    table.finish()
    if lost:
        raise ChunksFailed.of(lost, chunks, total, path)
    return read_results(path)


def _describe(scenario_name: str, kind: str, g: Grid, i: int) -> dict:
    row = {"index": i, "scenario": scenario_name, "controller": kind}
    if g.labels:
        row.update(g.labels[i])
    row.update({str(k): v for k, v in g.overrides[i].items()})
    return row


def _check_row(row: Mapping[str, Any], descr: list[dict], table, path: Path, first: str = ROW_KEYS[0]) -> int:
    """The index of a row already in the file, after checking it belongs to this sweep.

    ``first`` is the first column of the runs' results: the columns before it describe the run.
    """
    try:
        i = int(row["index"])
    except (KeyError, TypeError, ValueError):
        raise ResultsFileError(
            f"{path} has a row without a valid index; give a new file", field="out"
        ) from None
    if not 0 <= i < len(descr):
        raise ResultsFileError(
            f"{path} has row index {i}, beyond this sweep's {len(descr)} runs", field="out"
        )
    for c in table.columns[: table.columns.index(first)]:
        want = descr[i].get(c)
        same = row.get(c) == jsonable(want) if table.typed else row.get(c) == cell(want)
        if not same:
            raise ResultsFileError(
                f"{path} row {i} was written by another sweep ({c} = {row.get(c)!r}, "
                f"this sweep has {want!r}); give a new file or delete it",
                field="out",
            )
    return i
