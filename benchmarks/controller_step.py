"""What one musculo.Controller step costs when called from a Python loop.

The paper's swing-up with the proposed controller: ``ctl.step(t, theta,
dtheta)`` with a fresh measurement each call (Python floats, as a lab's
driver hands them over), and ``ctl.step_task(t, x, dx)``; for comparison a
Python function call with the same arguments. Median over rounds of 20,000
steps each, microseconds per step (time.perf_counter: the cost the caller's
loop sees). Run ``python benchmarks/controller_step.py`` (``--rounds N``).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import musculo

STEPS = 20_000


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=15)
    args = parser.parse_args()
    ctl = musculo.Controller("swing-up", "proposed")
    rng = np.random.default_rng(0)
    theta = [tuple(float(v) for v in ctl.theta0 + rng.normal(0, 0.05, 2)) for _ in range(STEPS)]
    dtheta = [tuple(float(v) for v in rng.normal(0, 0.5, 2)) for _ in range(STEPS)]
    x = [tuple(musculo.physics.end_point(ctl.scenario.arm, th).tolist()) for th in theta]
    times = [k * ctl.period for k in range(STEPS)]

    def nothing(t, a, b):
        return None

    def loop(step, measurements):
        ctl.reset()
        t0 = time.perf_counter()
        for t, m, w in zip(times, measurements, dtheta, strict=True):
            step(t, m, w)
        return (time.perf_counter() - t0) / STEPS * 1e6

    loop(ctl.step, theta)
    loop(ctl.step_task, x)
    rows = {"step(t, theta, dtheta)": [], "step_task(t, x, dx)": [], "a Python function, same arguments": []}
    for _ in range(args.rounds):
        rows["step(t, theta, dtheta)"].append(loop(ctl.step, theta))
        rows["step_task(t, x, dx)"].append(loop(ctl.step_task, x))
        rows["a Python function, same arguments"].append(loop(nothing, theta))
    print(f"musculo.Controller, swing-up, proposed; median of {args.rounds} rounds of {STEPS} steps")
    for name, values in rows.items():
        spread = f"(rounds {min(values):.2f} - {max(values):.2f})"
        print(f"  {name:36s} {statistics.median(values):6.2f} us/step  {spread}")


if __name__ == "__main__":
    main()
