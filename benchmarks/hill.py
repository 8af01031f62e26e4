"""Hill-muscle benchmark: a control step with Hill-type muscles against an ideal one, in the kernel.

The paper's swing-up with the proposed controller, 10 s at 1 ms (10,000
control steps, RK4, delay T = 0.3 s), once with the paper's ideal muscles and
once with the default Hill-type muscles (``[muscles.hill]``, inverse
mapping), both through musculo's one compiled kernel after warm-up, buffers
reused. Each round times both, alternately, so a slow spell of the machine
shows in both alike; printed: the median microseconds per control step of
each, and their ratio (Hill / ideal). Then ``simulate_many`` over a few Hill
runs, against ``simulate`` one by one.

Run ``python benchmarks/hill.py`` (``--quick`` for fewer rounds).
"""

from __future__ import annotations

import argparse
import statistics
import time

import musculo
from musculo.sim.kernel import _closed_loop
from musculo.sim.prepare import prepare, resolve

SCENARIO = "swing-up"
CONTROLLER = "proposed"


def _kernel(scenario):
    inputs = prepare(*resolve(scenario, CONTROLLER))
    bufs = inputs.allocate()
    muscles = inputs.allocate_muscles()
    args = (inputs.settings, inputs.arm, inputs.sites, inputs.uf, *bufs, inputs.hill, *muscles)

    def run():
        return _closed_loop(*args)

    run()
    return run, inputs.rows - 1


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 rounds instead of 7")
    args = parser.parse_args(argv)
    rounds = 3 if args.quick else 7
    ideal_sc = musculo.load_scenario(SCENARIO)
    hill_sc = ideal_sc.with_overrides({"muscles.hill": {}})
    ideal, steps = _kernel(ideal_sc)
    hill, _ = _kernel(hill_sc)
    times = {"ideal": [], "hill": []}
    for _ in range(rounds):
        for key, fn in (("ideal", ideal), ("hill", hill)):
            times[key].append(statistics.median(_timed(fn) for _ in range(10)))
    med = {k: statistics.median(v) * 1e6 / steps for k, v in times.items()}
    print(f"{SCENARIO} / {CONTROLLER}: {steps} control steps, RK4, median of {rounds} rounds")
    print(f"  kernel, ideal muscles       {med['ideal']:8.3f} us per control step")
    print(f"  kernel, Hill-type muscles   {med['hill']:8.3f} us per control step")
    print(f"  ratio Hill / ideal          {med['hill'] / med['ideal']:8.3f}  (target <= 1.5)")

    overrides = [{"muscles.hill.force": f} for f in (300.0, 400.0, 500.0, 600.0)]
    musculo.simulate_many(hill_sc, overrides[:1])  # warm-up
    batch = statistics.median(_timed(lambda: musculo.simulate_many(hill_sc, overrides)) for _ in range(3))
    single = statistics.median(
        _timed(lambda: [musculo.simulate(hill_sc.with_overrides(d), CONTROLLER) for d in overrides])
        for _ in range(3)
    )
    print(
        f"  simulate_many, {len(overrides)} Hill runs   {batch * 1e3:8.1f} ms "
        f"(simulate one by one {single * 1e3:.1f} ms)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
