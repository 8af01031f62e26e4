"""Overlap benchmark: the public batch preparing beside its lanes, against preparing every run first.

``musculo.simulate_many`` starts each part of its runs in lanes as soon as it
is prepared, while it prepares the rest (:mod:`musculo.sim.pipeline`). This
times it, in one process, against the same call as it was before
(``run_prepared`` of ``prepare_runs``: every run prepared before the first
starts) and against ``run_prepared`` of the same runs prepared beforehand,
in rounds of the three calls whose order turns from round to round, on the
public runs of ``benchmarks/lanes.py`` (2,000 swing-ups of 10 s, the
estimated masses off by up to 40 %, four delays). The machine's speed drifts
from second to second, so what counts is the median of the rounds' ratios,
printed with its quartiles: of wall time and of the CPU time of all threads,
and what preparing adds to each call's wall time (one less the ratio of
``run_prepared`` to the call).

``--mujoco`` times the same three calls on a MuJoCo model instead: 40 runs of
2 s of the wrapping-tendon arm with MuJoCo muscles
(``benchmarks/mujoco_threads.py``), whose runs start one per thread as soon
as each is prepared.

Run ``python benchmarks/overlap.py`` (``--runs N``, ``--rounds N``; ``--quick``
for 400 runs and 9 rounds; ``--mujoco``).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import warnings
from pathlib import Path

import numba
from lanes import public_overrides

import musculo
from musculo.sim.batch import prepare_runs, run_prepared


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=21, help="rounds of the three calls")
    parser.add_argument("--quick", action="store_true", help="400 runs, 9 rounds")
    parser.add_argument("--mujoco", action="store_true", help="40 runs of 2 s on a MuJoCo model")
    args = parser.parse_args(argv)
    if args.quick:
        args.runs, args.rounds = 400, 9
    scenario, plant, source = "swing-up", "builtin", None
    if args.mujoco:
        warnings.simplefilter("ignore")  # the model's notes, said once per call
        from mujoco_threads import wrapping_arm

        plant, scenario = wrapping_arm(Path(tempfile.mkdtemp()))
        source = plant.source
        args.runs = 40 if args.runs == 2000 else args.runs
        items = [{"estimate.mass": [1.4 + 0.01 * (i % 7), 1.0]} for i in range(args.runs)]
    else:
        items = public_overrides(args.runs, seed=1)
    cores = numba.config.NUMBA_NUM_THREADS
    t0 = time.perf_counter()
    musculo.simulate_many(scenario, items[:200], plant=plant)
    what = "MuJoCo runs of the wrapping-tendon arm" if args.mujoco else "public runs"
    print(f"numba threads {cores}; {args.runs} {what}; warm-up {time.perf_counter() - t0:.1f} s")

    prepared = prepare_runs(scenario, items, plant=source)

    def overlapped():
        musculo.simulate_many(scenario, items, workers=cores, plant=plant)

    def first():
        run_prepared(prepare_runs(scenario, items, plant=source), items, workers=cores)

    def runs_alone():
        run_prepared(prepared, items, workers=cores)

    calls = (("overlapped", overlapped), ("first", first), ("alone", runs_alone))
    wall = {name: [] for name, _ in calls}
    cpu = {name: [] for name, _ in calls}
    for r in range(args.rounds):
        for name, call in calls if r % 2 == 0 else calls[::-1]:
            t0, c0 = time.perf_counter(), time.process_time()
            call()
            wall[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
    print(f"median of {args.rounds} rounds, s: wall time, CPU time of all threads")
    labels = ("simulate_many", "every run prepared first", "run_prepared of runs prepared")
    for (name, _), label in zip(calls, labels, strict=True):
        print(f"  {label:<30} {statistics.median(wall[name]):.3f}   {statistics.median(cpu[name]):.3f}")

    def quartiles(values):
        values = sorted(values)
        q = statistics.quantiles(values, n=4) if len(values) > 1 else [values[0]] * 3
        return f"{q[1]:.3f} (quartiles {q[0]:.3f} and {q[2]:.3f})"

    for what, times in (("wall time", wall), ("CPU time", cpu)):
        ratios = [a / b for a, b in zip(times["overlapped"], times["first"], strict=True)]
        print(f"simulate_many against preparing first, {what}: {quartiles(ratios)} x")
    for name, label in (("overlapped", "simulate_many"), ("first", "preparing first")):
        cost = [1.0 - c / a for a, c in zip(wall[name], wall["alone"], strict=True)]
        print(f"what preparing adds to the call's wall time, {label}: {quartiles(cost)} of it")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
