"""Hill-muscle benchmark: a control step with Hill-type muscles against an ideal one, in the kernel.

The paper's swing-up with the proposed controller, 10 s at 1 ms (10,000
control steps, RK4, delay T = 0.3 s), once with the paper's ideal muscles and
once with the default Hill-type muscles (``[muscles.hill]``, inverse
mapping), both through musculo's one compiled kernel after warm-up, buffers
reused. The two are timed in pairs, one right after the other, so a slow
spell of the machine (it is shared) shows in both alike; printed: the median
microseconds per control step of each, the median over the pairs of their
ratio (Hill / ideal), and the ratio of the fastest run of each (on a loaded
machine the least disturbed figure). Then ``simulate_many`` over a few Hill
runs, against ``simulate`` one by one.

Run ``python benchmarks/hill.py`` (``--quick`` for fewer rounds).
"""

from __future__ import annotations

import argparse
import statistics
import time

import musculo
from musculo.sim.prepare import prepare, resolve

SCENARIO = "swing-up"
CONTROLLER = "proposed"


def _kernel(scenario):
    inputs = prepare(*resolve(scenario, CONTROLLER))
    record = inputs.allocate()

    def run():
        return inputs.execute(record)

    run()
    return run, inputs.rows - 1


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="30 pairs instead of 100")
    args = parser.parse_args(argv)
    pairs = 30 if args.quick else 100
    ideal_sc = musculo.load_scenario(SCENARIO)
    hill_sc = ideal_sc.with_overrides({"muscles.hill": {}})
    ideal, steps = _kernel(ideal_sc)
    hill, _ = _kernel(hill_sc)
    times = {"ideal": [], "hill": []}
    ratios = []
    for i in range(pairs):
        # alternate which goes first, so neither always follows the other
        order = (("ideal", ideal), ("hill", hill)) if i % 2 == 0 else (("hill", hill), ("ideal", ideal))
        pair = {key: _timed(fn) for key, fn in order}
        for key, seconds in pair.items():
            times[key].append(seconds)
        ratios.append(pair["hill"] / pair["ideal"])
    med = {k: statistics.median(v) * 1e6 / steps for k, v in times.items()}
    q = statistics.quantiles(ratios, n=4)
    print(f"{SCENARIO} / {CONTROLLER}: {steps} control steps, RK4, {pairs} pairs of runs")
    print(f"  kernel, ideal muscles       {med['ideal']:8.3f} us per control step (median)")
    print(f"  kernel, Hill-type muscles   {med['hill']:8.3f} us per control step (median)")
    print(
        f"  ratio Hill / ideal          {statistics.median(ratios):8.3f}  "
        f"(quartiles {q[0]:.3f} - {q[2]:.3f}; target <= 1.5)"
    )
    print(f"  ratio of the fastest runs    {min(times['hill']) / min(times['ideal']):8.3f}")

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
