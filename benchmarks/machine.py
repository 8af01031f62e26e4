"""Machine check: do the cores scale? Two numba loops on one thread and on all, before trusting a ratio.

The batch benchmarks (``lanes.py``, ``mujoco_loop.py``) quote costs per core;
on a shared or busy machine a second thread may not get a core of its own.
This script times two loops over 64 independent items with numba's
``prange``, on one thread and on all of numba's threads (wall time, median of
``--rounds``):

1. a dependent chain of multiply-adds per item (registers only);
2. a pass over a buffer of ``--kb`` KB per item, read and written
   (memory: the lane blocks of the batch hold a few hundred KB each).

An idle machine whose cores are its own prints a speed-up close to the
number of threads for both. Run ``python benchmarks/machine.py``
(``--rounds N``, ``--kb N``).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numba
import numpy as np
from numba import njit, prange

ITEMS = 64


@njit(parallel=True)
def _chain(n: int, steps: int) -> np.ndarray:
    out = np.empty(n)
    for i in prange(n):
        x = 1.0 + i * 1e-9
        s = 0.0
        for _ in range(steps):
            x = x * 1.0000001 + 1e-7
            s += x
        out[i] = s
    return out


@njit(parallel=True)
def _stream(buffers: np.ndarray, passes: int) -> np.ndarray:
    out = np.empty(buffers.shape[0])
    for i in prange(buffers.shape[0]):
        b = buffers[i]
        s = 0.0
        for _ in range(passes):
            for k in range(b.shape[0]):
                b[k] = b[k] * 0.999 + 1e-3
                s += b[k]
        out[i] = s
    return out


def _wall(fn, *args) -> float:
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--kb", type=int, default=768, help="buffer per item, KB (default 768)")
    args = parser.parse_args(argv)
    if not 1 <= args.rounds <= 100 or not 1 <= args.kb <= 65536:
        parser.error("--rounds from 1 to 100, --kb from 1 to 65536")
    threads = numba.config.NUMBA_NUM_THREADS
    buffers = np.ones((min(ITEMS, 8 * threads), args.kb * 128))
    passes = max(1, 200_000 // args.kb)
    _chain(2, 10), _stream(buffers[:1], 1)  # compiled before timing
    loops = (
        ("multiply-add chain", _chain, (ITEMS, 5_000_000)),
        (f"stream over {args.kb} KB", _stream, (buffers, passes)),
    )
    print(f"numba threads {threads}; wall time, median of {args.rounds} rounds")
    for name, fn, loop_args in loops:
        one, many = [], []
        for _ in range(args.rounds):
            numba.set_num_threads(1)
            one.append(_wall(fn, *loop_args))
            numba.set_num_threads(threads)
            many.append(_wall(fn, *loop_args))
        ratio = statistics.median(a / b for a, b in zip(one, many, strict=True))
        print(
            f"  {name:<24} 1 thread {statistics.median(one):.3f} s, {threads} threads "
            f"{statistics.median(many):.3f} s, speed-up {ratio:.2f}x"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
