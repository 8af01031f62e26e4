"""A sweep over camera delays in lanes: 13 delays x 10 draws of the masses, batch CPU time in one thread.

Runs of different delays share their lanes (each reads its own slot of a
delay line that holds the longest delay); before, each delay was a lane
group of its own, here of 10 runs. Prints the batch's CPU time (median of 3
rounds, ``time.thread_time``, one thread) and its ratio per run to
``musculo.simulate()`` of 20 of the runs, measured in the same process.

Run ``python benchmarks/delay_lanes.py``.
"""

import statistics
import time

import numpy as np

import musculo
from musculo.sim.batch import prepare_runs, run_prepared


def main() -> None:
    rng = np.random.default_rng(0)
    overrides = [
        {
            "controller.delay": round(0.05 * d, 2),
            "estimate.mass": [float(1.4 * (1 + 0.2 * rng.uniform(-1, 1))), 1.0],
        }
        for d in range(13)
        for _ in range(10)
    ]
    runs = prepare_runs("swing-up", overrides, "proposed")
    list(run_prepared(runs[:30], workers=1))  # compile or load
    times = []
    for _ in range(3):
        start = time.thread_time()
        list(run_prepared(runs, workers=1))
        times.append(time.thread_time() - start)
    base = musculo.load_scenario("swing-up")
    start = time.thread_time()
    for o in overrides[:20]:
        musculo.simulate(base.with_overrides(o, controller="proposed"), "proposed")
    one = (time.thread_time() - start) / 20
    batch = statistics.median(times)
    print(
        f"{len(overrides)} runs, 13 delays x 10: batch {batch:.2f} s CPU (rounds "
        f"{', '.join(f'{t:.2f}' for t in times)}), {batch / len(overrides) / one:.2f} of simulate() per run"
    )


if __name__ == "__main__":
    main()
