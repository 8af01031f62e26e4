"""Lane benchmark: the batch's cost per run-step against one ``simulate()`` step, in one process.

2,000 varied swing-ups (10 s at 1 ms, 10,000 control steps each): the
estimated masses off by up to 40 %, the gains by up to 30 %, the target by up
to 2 cm, half with the proposed controller and half feed-forward only. Each
round, interleaved, measures:

1. ``musculo.simulate()`` of some of those runs, one after another: its cost
   per control step (CPU time of this thread, ``time.thread_time``); and the
   same of runs like those of (5), the proposed controller with each delay;
2. ``run_prepared`` of all the runs (validated beforehand) on one thread:
   CPU time per run-step; the runs of one shape run side by side in lanes;
3. the same on all cores: wall time x cores per run-step (the cost per core
   when the cores are the batch's alone), and the CPU time of all its
   threads per run-step (``time.process_time``; what a core spends per
   run-step even when another process shares the machine);
4. the same batch with lanes switched off (every run alone, the path of the
   runs the lanes cannot take: these, 10 s long, through the single run's
   loop), on one thread (CPU time of the process);
5. the public call ``musculo.simulate_many`` end to end, preparation
   included, on all cores, on as many other swing-ups: the estimated masses
   off by up to 40 % and the delay one of 0.2, 0.25, 0.3 and 0.35 s
   (:func:`public_overrides`): wall time x cores per run-step and the CPU
   time of all its threads per run-step; its preparation's CPU time
   (``prepare_runs``, on this thread, while the first runs already run in
   lanes: :mod:`musculo.sim.pipeline`), per run and as a share of the
   call's; then the same runs prepared every one before the first starts
   (``prepare_runs``, then ``run_prepared``: the call as it was), and the
   share of that call's wall time the preparing took;
6. ``run_prepared`` of those runs, prepared beforehand, on all cores (wall
   time x cores per run-step, and CPU time of its threads per run-step).
   What a call of (5) takes beyond it, as a share of the call's wall time,
   is what preparing costs the call (measured in the same round).

It prints the medians over the rounds and the ratios of (2) to (6) to (1),
then those of (5) and (6) to simulate() of runs like theirs; the README
quotes the ratios. The machine may be shared: the ratios of
one round are of numbers measured seconds apart, and the median of the
rounds is what counts.

Run ``python benchmarks/lanes.py`` (``--runs N``, ``--rounds N``, ``--quick``
for 400 runs and 3 rounds; ``--hill`` for the same runs with the default
Hill-type muscles, ``[muscles.hill]`` with no keys, SPEC sec. 4b).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numba
import numpy as np

import musculo
from musculo.sim import batch, pipeline
from musculo.sim.batch import prepare_runs, run_prepared

#: The delays of the public call's runs, s (whole control periods of 1 ms).
DELAYS = (0.2, 0.25, 0.3, 0.35)


def overrides(n: int, seed: int = 0, hill: bool = False) -> list[dict]:
    """``n`` varied swing-ups (see the module docstring), with Hill-type muscles if ``hill``."""
    rng = np.random.default_rng(seed)
    base = musculo.load_scenario("swing-up")
    kp, kv, ki = (np.asarray(getattr(base.controller("proposed"), g)) for g in ("kp", "kv", "ki"))
    out = []
    for _ in range(n):
        u = rng.uniform(-1.0, 1.0, 9)
        out.append(
            {
                "estimate.mass": [1.5 * (1 + 0.4 * u[0]), 1.0 * (1 + 0.4 * u[1])],
                "controller.kp": (kp * (1 + 0.3 * u[2])).tolist(),
                "controller.kv": (kv * (1 + 0.3 * u[3])).tolist(),
                "controller.ki": (ki * (1 + 0.3 * u[4])).tolist(),
                "task.xd": (np.asarray(base.task.xd) + 0.02 * u[5:7]).tolist(),
            }
            | ({"muscles.hill": {}} if hill else {})
        )
    return out


def public_overrides(n: int, seed: int = 0) -> list[dict]:
    """``n`` swing-ups with the estimated masses off by up to 40 % and the delay one of :data:`DELAYS`."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        u = rng.uniform(-1.0, 1.0, 2)
        out.append(
            {
                "estimate.mass": [1.5 * (1 + 0.4 * u[0]), 1.0 * (1 + 0.4 * u[1])],
                "controller.delay": DELAYS[i % len(DELAYS)],
            }
        )
    return out


class _Timed:
    """``prepare_runs`` as ``musculo.simulate_many`` calls it, with the wall and CPU time of its last call."""

    def __init__(self, fn):
        self.fn, self.seconds, self.cpu = fn, 0.0, 0.0

    def __call__(self, *args, **kwargs):
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.seconds = time.perf_counter() - t0
            self.cpu = time.thread_time() - c0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="400 runs, 3 rounds")
    parser.add_argument("--hill", action="store_true", help="Hill-type muscles (SPEC sec. 4b)")
    args = parser.parse_args(argv)
    if args.quick:
        args.runs, args.rounds = 400, 3
    items = overrides(args.runs, hill=args.hill)
    half = args.runs // 2
    runs = prepare_runs("swing-up", items[:half], "proposed") + prepare_runs(
        "swing-up", items[half:], "feedforward"
    )
    steps = sum(r.rows - 1 for r in runs)
    public = public_overrides(args.runs, seed=1)
    public_runs = prepare_runs("swing-up", public, "proposed")
    public_steps = sum(r.rows - 1 for r in public_runs)
    singles = [
        (musculo.load_scenario("swing-up").with_overrides(items[i]), c)
        for i, c in ((0, "proposed"), (1, "feedforward"))
    ]
    # the public call's own kind of run: the proposed controller, one of each delay
    public_singles = [
        (musculo.load_scenario("swing-up").with_overrides(public[i]), "proposed") for i in range(len(DELAYS))
    ]
    cores = numba.config.NUMBA_NUM_THREADS
    muscles = "Hill-type" if args.hill else "ideal"
    print(f"nproc {os.cpu_count()}, numba threads {cores}; {len(runs)} runs, {steps} run-steps; {muscles}")

    def one_simulate(chosen=singles, repeat=3):
        t0 = time.thread_time()
        n = 0
        for sc, c in chosen * repeat:
            r = musculo.simulate(sc, c)
            n += len(r.t) - 1
        return (time.thread_time() - t0) / n

    def batch_one(lanes=True):
        keep = batch.LANE_MIN
        if not lanes:
            batch.LANE_MIN = 1 << 62
        try:
            # the process's CPU time: runs not in lanes, as long as these, go through the
            # single run's loop on a pool thread (batch.SINGLE_LOOP_ROWS), not this one
            t0 = time.process_time()
            run_prepared(runs, workers=1)
            return (time.process_time() - t0) / steps
        finally:
            batch.LANE_MIN = keep

    def batch_all():
        t0, c0 = time.perf_counter(), time.process_time()
        run_prepared(runs, workers=cores)
        return (time.perf_counter() - t0) * cores / steps, (time.process_time() - c0) / steps

    timed = _Timed(pipeline.prepare_runs)
    pipeline.prepare_runs = timed

    def public_call(overlap=True):
        # overlap: simulate_many as it is (its lanes start while the rest is prepared);
        # else every run prepared before the first starts, as simulate_many did before
        t0, c0 = time.perf_counter(), time.process_time()
        if overlap:
            musculo.simulate_many("swing-up", public, workers=cores)
        else:
            run_prepared(timed("swing-up", public, "proposed"), public, workers=cores)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        return wall, cpu, timed.seconds / wall, timed.cpu / cpu, timed.cpu / len(public)

    def public_prepared():
        t0, c0 = time.perf_counter(), time.process_time()
        run_prepared(public_runs, workers=cores)
        return time.perf_counter() - t0, time.process_time() - c0

    t0 = time.perf_counter()
    one_simulate(), run_prepared(runs[:40] + runs[-40:], workers=1)
    run_prepared(public_runs[:80], workers=1)
    print(f"warm-up (compilation or cache load): {time.perf_counter() - t0:.1f} s")
    keys = ("simulate", "simulatePublic", "lanes1", "lanesN", "lanesCPU", "scalar1")
    keys += ("public", "publicCPU", "first", "firstCPU", "publicRun", "runCPU")
    rounds = {k: [] for k in keys}
    share, cpu_share, per_run, beyond, beyond_first = [], [], [], [], []
    for r in range(args.rounds):
        rounds["simulate"].append(one_simulate())
        rounds["simulatePublic"].append(one_simulate(public_singles, 2))
        rounds["lanes1"].append(batch_one())
        wall, cpu = batch_all()
        rounds["lanesN"].append(wall)
        rounds["lanesCPU"].append(cpu)
        rounds["scalar1"].append(batch_one(lanes=False))
        # the call and the call preparing every run first, in turn first in a round
        if r % 2:
            first_wall, first_cpu, part, _, _ = public_call(overlap=False)
        wall, cpu, _, cpu_part, prep = public_call()
        rounds["public"].append(wall * cores / public_steps)
        rounds["publicCPU"].append(cpu / public_steps)
        cpu_share.append(cpu_part)
        per_run.append(prep)
        run_wall, run_cpu = public_prepared()
        rounds["publicRun"].append(run_wall * cores / public_steps)
        rounds["runCPU"].append(run_cpu / public_steps)
        if not r % 2:
            first_wall, first_cpu, part, _, _ = public_call(overlap=False)
        rounds["first"].append(first_wall * cores / public_steps)
        rounds["firstCPU"].append(first_cpu / public_steps)
        share.append(part)
        beyond.append((wall - run_wall) / wall)
        beyond_first.append((first_wall - run_wall) / first_wall)
    med = {k: statistics.median(v) * 1e6 for k, v in rounds.items()}
    ratio = {
        k: statistics.median([b / a for a, b in zip(rounds["simulate"], v, strict=True)])
        for k, v in rounds.items()
    }
    print(f"median of {args.rounds} rounds, us per control step (ratio to simulate(), median of rounds):")
    lines = (
        ("simulate", "(1) simulate(), one run after another"),
        ("simulatePublic", "    the same, of runs like (5)'s"),
        ("lanes1", "(2) batch in lanes, one thread (CPU time)"),
        ("lanesN", f"(3) batch in lanes, {cores} threads (wall x cores)"),
        ("lanesCPU", f"    the same, CPU time of its {cores} threads"),
        ("scalar1", "(4) batch without lanes, one thread (CPU time)"),
        ("public", f"(5) simulate_many, {cores} threads (wall x cores)"),
        ("publicCPU", f"    the same, CPU time of its {cores} threads"),
        ("first", "    the same, every run prepared before one starts"),
        ("firstCPU", f"    the same, CPU time of its {cores} threads"),
        ("publicRun", "(6) run_prepared of (5)'s runs (wall x cores)"),
        ("runCPU", f"    the same, CPU time of its {cores} threads"),
    )
    for key, label in lines:
        tail = "" if key == "simulate" else f"   {ratio[key]:.2f} x"
        print(f"  {label:<50} {med[key]:.3f} us{tail}")
    med_of = statistics.median

    def spread(values):
        return f"{med_of(values) * 100:.1f} % (rounds {min(values) * 100:.1f} to {max(values) * 100:.1f} %)"

    print(
        f"(5) is {len(public)} runs, masses and delay varied, {public_steps} run-steps; preparing them took "
        f"{med_of(per_run) * 1e6:.0f} us per run (CPU time) and {med_of(cpu_share) * 100:.1f} % of the "
        "call's CPU time"
    )
    print(f"    the call's wall time beyond that of (6), which runs them prepared: {spread(beyond)}")
    print(f"    the same, every run prepared before one starts: {spread(beyond_first)}")
    print(f"    preparing, share of that call's wall time: {spread(share)}")
    pairs = sorted(a / b for a, b in zip(rounds["public"], rounds["first"], strict=True))
    print(
        f"(5) against the same call preparing every run first, wall time, median of the rounds: "
        f"{med_of(pairs):.3f} x (from {pairs[0]:.3f} to {pairs[-1]:.3f})"
    )
    own = {
        k: statistics.median([b / a for a, b in zip(rounds["simulatePublic"], rounds[k], strict=True)])
        for k in ("public", "publicCPU", "publicRun", "runCPU")
    }
    print(
        f"(5) against simulate() of runs like its own (proposed, each delay): {own['public']:.2f} x "
        f"(wall x cores), {own['publicCPU']:.2f} x (CPU time); (6): {own['publicRun']:.2f} x, "
        f"{own['runCPU']:.2f} x"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
