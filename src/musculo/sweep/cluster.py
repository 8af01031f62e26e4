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

import asyncio
import math
import socket
import time
import urllib.parse
import uuid
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from ..config import bounds
from ..config.checks import whole
from ..errors import PlantError, ScenarioError

__all__ = [
    "CONNECT_TIMEOUT",
    "ChunksFailed",
    "FAILED",
    "MAX_CONNECT_TIMEOUT",
    "SCHEMES",
    "check_address",
    "check_cluster_options",
    "check_connect_timeout",
    "check_workers",
    "connect",
    "run_chunks",
]

#: How the reason of the rows standing for a failed chunk starts.
FAILED = "chunk failed"


class ChunksFailed(PlantError):
    """Runs of a sweep or atlas on a cluster that did not run: their chunks kept failing.

    The rows of every other run are in the results file, and none stands for
    the missing runs: the same sweep again runs them.

    Attributes
    ----------
    missing : int
        Runs with no row.
    """

    def __init__(self, problem: str, *, field: str | None = "scheduler", missing: int = 0):
        super().__init__(problem, field=field)
        self.missing = missing

    @classmethod
    def of(cls, lost: Mapping[int, str], chunks: Sequence[Sequence[int]], total: int, path) -> ChunksFailed:
        """The error of a job whose chunks ``lost`` (``{chunk: reason}``) kept failing; its rows in ``path``.

        ``chunks`` are the run indices of every chunk, ``total`` the runs of the job.
        """
        missing = sum(len(chunks[c]) for c in lost)
        return cls(
            f"{missing} of {total} runs did not run ({next(iter(lost.values()))}); the rows of the others "
            f"are in {path}: the same sweep again runs the missing ones",
            missing=missing,
        )


#: Seconds allowed, by default, to reach the scheduler and hear it answer as one.
CONNECT_TIMEOUT = bounds.CONNECT_TIMEOUT
#: The longest connect timeout one may ask for, s.
MAX_CONNECT_TIMEOUT = bounds.MAX_CONNECT_TIMEOUT
#: Address schemes of a remote dask scheduler (``inproc://`` lives inside one process).
SCHEMES = ("tcp", "tls")


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"{FAILED}: {type(exc).__name__}" + (f": {text}" if text else "")


def check_address(address, *, field: str = "scheduler") -> tuple[str, int]:
    """The host and port of a scheduler address ``tcp://HOST:PORT`` or ``tls://HOST:PORT``.

    Checked at once, before anything connects: the scheme (one dask accepts
    for a scheduler on another process), a host, a port from 1 to 65535, and
    nothing else (no path, query or user).

    >>> check_address("tcp://10.0.0.5:8786"), check_address("tls://[::1]:8786")
    (('10.0.0.5', 8786), ('::1', 8786))

    Raises
    ------
    ScenarioError
        Naming ``field`` and what is wrong with the address.
    """
    want = "expected tcp://HOST:PORT or tls://HOST:PORT"
    if not isinstance(address, str) or not address.strip():
        raise ScenarioError(f"{want}, got {address!r}", field=field)
    parts = urllib.parse.urlsplit(address.strip())
    if "://" not in address or parts.scheme not in SCHEMES:
        scheme = f" (scheme {parts.scheme}://)" if "://" in address and parts.scheme else ""
        raise ScenarioError(f"{want}, got {address!r}{scheme}", field=field)
    try:
        port = parts.port
    except ValueError:
        raise ScenarioError(
            f"the port must be a whole number from 1 to 65535, in {address!r}", field=field
        ) from None
    if not parts.hostname:
        raise ScenarioError(f"{want}: no host in {address!r}", field=field)
    if port is None:
        raise ScenarioError(f"{want}: no port in {address!r} (a dask scheduler listens on 8786)", field=field)
    if not 1 <= port <= 65535:
        raise ScenarioError(f"the port must be a whole number from 1 to 65535, in {address!r}", field=field)
    if parts.path not in ("", "/") or parts.query or parts.fragment or parts.username or parts.password:
        raise ScenarioError(f"{want}, got {address!r} (with more than a host and a port)", field=field)
    return parts.hostname, port


def check_workers(workers, *, field: str = "workers") -> int:
    """Local threads: a whole number from 1 to the cores numba uses (``NUMBA_NUM_THREADS``)."""
    import numba

    limit = numba.config.NUMBA_NUM_THREADS
    try:
        return whole(field, workers, low=1, high=limit, error=ScenarioError)
    except ScenarioError as exc:
        raise ScenarioError(f"{exc.problem} (the cores numba uses)", field=field) from None


def check_connect_timeout(value, *, field: str = "connect_timeout") -> float:
    """A connect timeout in s: a finite number > 0 and at most :data:`MAX_CONNECT_TIMEOUT`."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or not 0 < value <= MAX_CONNECT_TIMEOUT:
        raise ScenarioError(
            f"must be a number of s > 0 and at most {MAX_CONNECT_TIMEOUT:g}, got {value!r}", field=field
        )
    return float(value)


def check_cluster_options(scheduler, workers, connect_timeout) -> None:
    """Where a job runs: a scheduler's address (and then no local ``workers``), else local threads.

    Raises
    ------
    ScenarioError
        A bad address, ``workers`` given with a scheduler (a cluster's workers
        run each chunk on one thread) or out of range, a bad connect timeout;
        each naming its field.
    """
    if scheduler is not None:
        check_address(scheduler)
        if workers is not None:
            raise ScenarioError(
                "a cluster's workers run each chunk on one thread: give no workers", field="workers"
            )
    elif workers is not None:
        check_workers(workers)
    check_connect_timeout(connect_timeout)


def _handshake(address: str, timeout: float) -> dict:
    """Ask the server at ``address`` who it is, as dask does; bounded by ``timeout`` s as a whole."""
    from distributed.comm import connect as comm_connect
    from distributed.security import Security

    kwargs = Security().get_connection_args("client")

    async def ask():
        comm = await comm_connect(address, timeout=timeout, **kwargs)
        try:
            await comm.write({"op": "identity"})
            return await comm.read()
        finally:
            comm.abort()

    # in a thread of its own: a caller's running event loop (a notebook) does not matter
    with ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, asyncio.wait_for(ask(), timeout)).result()


def connect(address: str, *, timeout: float = CONNECT_TIMEOUT, field: str = "scheduler"):
    """A ``distributed.Client`` of the scheduler at ``address``, within ``timeout`` s, or an error.

    The address is checked first (:func:`check_address`); then a plain TCP
    connection (a refused port or an unknown host fail at once), then dask's
    handshake, which a server that accepts TCP but is no dask scheduler never
    completes: connection and handshake share the one ``timeout``. Only
    then is the client made, with what is left of the time.

    Raises
    ------
    ScenarioError
        Naming ``field``: a bad address, nothing listening, no answer in
        time, an answer that is not a scheduler's.
    PlantError
        dask.distributed is not installed.
    """
    host, port = check_address(address, field=field)
    timeout = check_connect_timeout(timeout)
    try:
        from distributed import Client
    except ImportError:
        raise PlantError('needs dask.distributed: pip install "dask[distributed]"', field=field) from None
    deadline = time.monotonic() + timeout

    def left() -> float:
        return max(deadline - time.monotonic(), 1e-3)

    late = f"no dask scheduler answered at {address} within {timeout:g} s (connect timeout)"
    try:
        socket.create_connection((host, port), timeout=left()).close()
    except ConnectionRefusedError:
        raise ScenarioError(
            f"connection refused at {address}: is a dask scheduler running there?", field=field
        ) from None
    except TimeoutError:
        raise ScenarioError(late, field=field) from None
    except OSError as exc:
        raise ScenarioError(f"cannot reach {address}: {exc.strerror or exc}", field=field) from None
    try:
        who = _handshake(address, left())
    except TimeoutError:
        raise ScenarioError(late + ": it accepts connections but does not speak dask", field=field) from None
    except Exception as exc:  # distributed raises several kinds (OSError, CommClosedError, TypeError)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ScenarioError(f"cannot talk to a dask scheduler at {address}: {first}", field=field) from None
    kind = who.get("type") if isinstance(who, dict) else None
    if kind != "Scheduler":
        raise ScenarioError(
            f"{address} answers as {kind or 'something else'}, not as a dask scheduler", field=field
        )
    try:
        return Client(address, timeout=left(), set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise ScenarioError(f"cannot reach the dask scheduler at {address}: {exc}", field=field) from None


def run_chunks(
    tasks: Mapping[int, tuple[Callable, Sequence[Any]]],
    done: Callable[[int, list[dict]], Any],
    failed: Callable[[int, str], list[dict]],
    *,
    scheduler: str | None = None,
    client=None,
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
    client : distributed.Client, optional
        A client already connected (:func:`connect`), used instead of
        ``scheduler`` and left open: callers connect before they write
        anything, so a scheduler that cannot be reached leaves no file.
    """
    local_args = dict(local_args or {})
    remote_args = dict(remote_args or {})
    if scheduler is None and client is None:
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

    own = client is None
    if own:
        client = connect(scheduler)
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
        if own:
            client.close()
