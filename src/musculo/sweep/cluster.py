"""Chunks of runs on the local cores or on a running dask.distributed cluster.

:func:`run_chunks` hands each chunk (a picklable function and its arguments:
the scenario as plain data plus the chunk's overrides, not prepared arrays)
either to the calling process, one after another, each on all local cores,
or, given a scheduler address (``tcp://HOST:PORT``), to the workers of a
running cluster, which import musculo from their own environment (it must
be the same version). Each chunk's rows reach ``done(chunk_id, rows)`` as
soon as that chunk finishes, in whatever order chunks finish.

A chunk whose worker dies is run again elsewhere (the scheduler's own
rescheduling), one whose function raises is retried ``retries`` times; a
chunk that still fails reaches ``done`` as the rows ``failed(chunk_id,
reason)`` builds, so a failing chunk never stops or loses the job.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from ..errors import PlantError, ScenarioError

__all__ = ["FAILED", "run_chunks"]

#: How the reason of the rows standing for a failed chunk starts.
FAILED = "chunk failed"
#: Seconds to wait for the scheduler before giving up.
CONNECT_TIMEOUT = 20


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"{FAILED}: {type(exc).__name__}" + (f": {text}" if text else "")


def _client(address: str):
    if not isinstance(address, str) or "://" not in address:
        raise ScenarioError(f"expected an address like tcp://HOST:PORT, got {address!r}", field="scheduler")
    try:
        from distributed import Client
    except ImportError:
        raise PlantError(
            'needs dask.distributed: pip install "dask[distributed]"', field="scheduler"
        ) from None
    try:
        return Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise ScenarioError(
            f"cannot reach the dask scheduler at {address}: {exc}", field="scheduler"
        ) from None


def run_chunks(
    tasks: Mapping[int, tuple[Callable, Sequence[Any]]],
    done: Callable[[int, list[dict]], Any],
    failed: Callable[[int, str], list[dict]],
    *,
    scheduler: str | None = None,
    retries: int = 2,
    local_args: Mapping[str, Any] | None = None,
    remote_args: Mapping[str, Any] | None = None,
) -> None:
    """Run every chunk of ``tasks`` (``{chunk_id: (function, args)}``) and report its rows.

    Parameters
    ----------
    tasks : mapping
        ``function(*args, **local_args)`` (here) or ``function(*args,
        **remote_args)`` (on a worker) returns the chunk's rows.
    done : callable
        ``done(chunk_id, rows)`` for every chunk, once, as it finishes.
    failed : callable
        ``failed(chunk_id, reason)``: the rows that stand for a chunk that
        failed ``retries + 1`` times (or whose workers kept dying).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running dask scheduler; None: this process.
    """
    local_args = dict(local_args or {})
    remote_args = dict(remote_args or {})
    if scheduler is None:
        for cid, (fn, args) in tasks.items():
            rows = None
            for attempt in range(retries + 1):
                try:
                    rows = fn(*args, **local_args)
                    break
                except Exception as exc:  # a chunk never stops the job
                    if attempt == retries:
                        rows = failed(cid, _reason(exc))
            done(cid, rows)
        return
    from distributed import as_completed

    client = _client(scheduler)
    try:
        with client.as_current():
            tag = uuid.uuid4().hex[:12]
            futures = {}
            for cid, (fn, args) in tasks.items():
                key = f"musculo-{tag}-{cid}"
                fut = client.submit(fn, *args, **remote_args, retries=retries, pure=False, key=key)
                futures[fut] = cid
            for fut in as_completed(futures):
                cid = futures[fut]
                try:
                    rows = fut.result()
                except Exception as exc:  # KilledWorker, or the function kept raising
                    rows = failed(cid, _reason(exc))
                done(cid, rows)
                fut.release()
    finally:
        client.close()
