"""Overlap benchmark: the public batch preparing beside its lanes, against preparing every run first.

``musculo.simulate_many`` starts each part of its runs in lanes as soon as it
is prepared, while it prepares the rest (:mod:`musculo.sim.pipeline`). This
times it against the same call as it was before, ``run_prepared`` of
``prepare_runs``: every run prepared before the first starts, in one process,
in alternating pairs (the first of a pair changes from pair to pair), on the
public runs of ``benchmarks/lanes.py`` (2,000 swing-ups of 10 s, the
estimated masses off by up to 40 %, four delays). The machine's speed drifts
from second to second, so what counts is the median of the pairs' ratios,
printed with its quartiles, of wall time and of the CPU time of all threads.

Run ``python benchmarks/overlap.py`` (``--runs N``, ``--pairs N``; ``--quick``
for 400 runs and 9 pairs).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numba
from lanes import public_overrides

import musculo
from musculo.sim.batch import prepare_runs, run_prepared


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=2000)
    parser.add_argument("--pairs", type=int, default=21)
    parser.add_argument("--quick", action="store_true", help="400 runs, 9 pairs")
    args = parser.parse_args(argv)
    if args.quick:
        args.runs, args.pairs = 400, 9
    items = public_overrides(args.runs, seed=1)
    cores = numba.config.NUMBA_NUM_THREADS
    t0 = time.perf_counter()
    musculo.simulate_many("swing-up", items[:200])
    print(f"numba threads {cores}; {args.runs} runs; warm-up {time.perf_counter() - t0:.1f} s")

    def overlapped():
        musculo.simulate_many("swing-up", items, workers=cores)

    def first():
        run_prepared(prepare_runs("swing-up", items), items, workers=cores)

    wall = {"overlapped": [], "first": []}
    cpu = {"overlapped": [], "first": []}
    for p in range(args.pairs):
        order = (("overlapped", overlapped), ("first", first))
        for name, call in order if p % 2 == 0 else order[::-1]:
            t0, c0 = time.perf_counter(), time.process_time()
            call()
            wall[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
    print(f"median of {args.pairs} pairs, s: wall time, CPU time of all threads")
    for name, label in (("overlapped", "simulate_many"), ("first", "every run prepared first")):
        print(f"  {label:<28} {statistics.median(wall[name]):.3f}   {statistics.median(cpu[name]):.3f}")
    for what, times in (("wall time", wall), ("CPU time", cpu)):
        ratios = sorted(a / b for a, b in zip(times["overlapped"], times["first"], strict=True))
        q = statistics.quantiles(ratios, n=4) if len(ratios) > 1 else [ratios[0]] * 3
        print(
            f"simulate_many against preparing first, {what}: {q[1]:.3f} x "
            f"(quartiles {q[0]:.3f} and {q[2]:.3f} over the pairs)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
