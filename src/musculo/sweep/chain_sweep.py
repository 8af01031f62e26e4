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
from .cluster import check_workers
from .grid import Grid, expand_grid
from .progress import StderrProgress
from .results import HEAD_KEYS, open_results, read_results
from .runner import _check_row, _describe

__all__ = ["CHAIN_ROW_KEYS", "MAX_CHAIN_RUNS", "run_chain_sweep"]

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


def run_chain_sweep(
    scenario,
    grid: Grid | Mapping[str, Sequence] | Sequence[Mapping[str, Any]],
    *,
    plant,
    out: str | Path,
    chunk: int | None = None,
    workers: int | None = None,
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
        Runs per chunk (written together); default twice the workers.
    workers : int, optional
        Local threads; default all cores.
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
    """
    from ..mujoco.chain_run import prepare_chain

    chain = chain_plant(plant).chain
    base: ChainScenario = chain_scenario(scenario)
    g = expand_grid(grid)
    if len(g) > MAX_CHAIN_RUNS:
        raise ScenarioError(f"{len(g):,} runs; at most {MAX_CHAIN_RUNS:,} in a chain sweep", field="grid")
    if workers is not None:
        check_workers(workers)
    threads = workers or os.cpu_count() or 1
    chunk = 2 * threads if chunk is None else chunk
    whole("chunk", chunk, low=1, error=ScenarioError)
    kind = base.controller.kind
    prepared = []
    for i, overrides in enumerate(g.overrides):  # every run checked and designed, once, before any runs
        try:
            prepared.append(prepare_chain(chain, base.with_overrides(overrides), say=i == 0))
        except MusculoError as exc:
            raise type(exc)(f"run {i}: {exc.problem}", field=exc.field) from None
    path = Path(out)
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
        with ThreadPoolExecutor(max_workers=threads) as pool:
            for s in range(0, len(todo), chunk):
                idx = todo[s : s + chunk]
                results = list(pool.map(lambda i: prepared[i].run(), idx))
                table.append([{**descr[i], **_row(r)} for i, r in zip(idx, results, strict=True)])
                done += len(idx)
                if report is not None:
                    report(done, len(g))
        table.finish()
    rows = read_results(path)
    rows.sort(key=lambda r: r["index"])
    return rows
