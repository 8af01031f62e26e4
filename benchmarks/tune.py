"""Tuning benchmark: ``musculo tune swing-down --match feedforward --seed 0``, wall time.

The tuning the reproduction registers as ``swing-down-tuned`` (default budget,
1500 runs of 10 s at 1 ms), timed end to end with ``time.perf_counter``: the
feed-forward run that sets the target, the search, and the batches of runs it
hands to both cores. The first call compiles the kernels (or loads them from
numba's cache) and is reported apart; then ``--rounds`` calls are timed and
their median printed, with runs per second and the same per run on one core
(one round with ``NUMBA_NUM_THREADS`` worth of threads against one thread), so
the figure can be read on a loaded machine. Every round must return the same
gains (the search is deterministic); the script checks it. Target: under 60 s
on two cores.

Run ``python benchmarks/tune.py`` (``--rounds 3`` by default).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numba

import musculo
from musculo.analysis.tune import tune

TARGET_S = 60.0


def once(**kwargs):
    start = time.perf_counter()
    tuning = tune("swing-down", match="feedforward", seed=0, **kwargs)
    return time.perf_counter() - start, tuning


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="timed calls (default 3)")
    parser.add_argument("--budget", type=int, default=1500, help="runs per tuning (default 1500)")
    args = parser.parse_args()
    print(
        f"musculo {musculo.__version__}, numba {numba.__version__}, {platform.python_version()}, "
        f"{os.cpu_count()} CPUs, numba threads {numba.config.NUMBA_NUM_THREADS}"
    )
    first, ref = once(budget=args.budget)
    print(f"first call (compile or cache load): {first:.2f} s")
    times = []
    for _ in range(args.rounds):
        t, tuning = once(budget=args.budget)
        assert tuning.controller == ref.controller, "the same seed gave other gains"
        times.append(t)
    median = statistics.median(times)
    runs = ref.evaluations
    print(
        f"swing-down --match feedforward --seed 0: median {median:.2f} s over {args.rounds} rounds "
        f"(min {min(times):.2f}, max {max(times):.2f}), {runs} runs, {runs / median:.0f} runs/s; "
        f"target < {TARGET_S:.0f} s: {'met' if median < TARGET_S else 'MISSED'}"
    )
    numba.set_num_threads(1)
    try:
        single, _ = once(budget=args.budget)
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    print(f"one thread: {single:.2f} s ({single / median:.2f} x the median on all threads)")
    c = ref.controller
    print(
        f"gains: gamma {c.gamma:.4g} N, Kp {c.kp[0]:.4g} N/m, Kv {c.kv[0]:.4g} N s/m, "
        f"Ki {c.ki[0]:.4g} N/(m s); settling {ref.settling_time_s:.3f} s for {ref.target_s:.3f} s, "
        f"final error {ref.final_error_m * 1e3:.2f} mm, peak tension {ref.peak_force_N:.1f} N"
    )


if __name__ == "__main__":
    main()
