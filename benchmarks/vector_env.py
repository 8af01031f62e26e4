"""Arm-steps per second of musculo's Gymnasium vector environment.

``gymnasium.make_vec("musculo/CenterOut-v0", num_envs=N,
vectorization_mode="vector_entry_point")`` with constant actions; each
``step`` advances every arm one control period (1 ms) in one compiled call.
Printed per number of threads: the median over rounds of the wall-clock rate
(arm-steps per second, each round ``--steps`` calls), the median call, and
the CPU time per arm-step (all threads). Run ``python benchmarks/vector_env.py``
(``--arms 1024 --rounds 10 --steps 200``).

On a machine busy with other work, OpenMP's threads wait for each other at
every step by spinning, and a thread the system has put aside makes the whole
call wait: compare ``workers=1``, or start Python with
``OMP_WAIT_POLICY=passive``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium
import numba
import numpy as np

import musculo.envs  # noqa: F401  (registers the environments)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", type=int, default=1024)
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--steps", type=int, default=200)
    args = parser.parse_args()
    n = args.arms
    print(f"musculo/CenterOut-v0, {n} arms, {numba.config.NUMBA_NUM_THREADS} cores for numba")
    for workers in sorted({1, numba.config.NUMBA_NUM_THREADS}):
        envs = gymnasium.make_vec(
            "musculo/CenterOut-v0", num_envs=n, vectorization_mode="vector_entry_point", workers=workers
        )
        envs.reset(seed=0)
        actions = np.full((n, envs.single_action_space.shape[0]), 120.0)
        envs.step(actions)
        rates, calls, cpu = [], [], []
        for _ in range(args.rounds):
            t0, c0 = time.perf_counter(), time.process_time()
            for _ in range(args.steps):
                t1 = time.perf_counter()
                envs.step(actions)
                calls.append(time.perf_counter() - t1)
            wall, used = time.perf_counter() - t0, time.process_time() - c0
            rates.append(n * args.steps / wall)
            cpu.append(used / (n * args.steps))
        call = statistics.median(calls)
        print(
            f"  workers={workers}: {statistics.median(rates) / 1e6:.2f} M arm-steps/s "
            f"(rounds {min(rates) / 1e6:.2f} - {max(rates) / 1e6:.2f}), median call "
            f"{call * 1e6:.0f} us = {n / call / 1e6:.2f} M arm-steps/s, "
            f"CPU {statistics.median(cpu) * 1e6:.3f} us per arm-step"
        )
        envs.close()


if __name__ == "__main__":
    main()
