"""Atlas benchmark: 10,000 runs of the paper's 10 s swing-up through ``musculo atlas``'s code.

The atlas (:func:`musculo.sweep.atlas.run_atlas`, local cores) of the
swing-up with both paper controllers, 10 error rates x 500 draws x 2
controllers = 10,000 runs of 10,001 control samples each, into a fresh
temporary folder: drawing, building and validating each run's scenario,
the parallel batch (kernel + metrics), the Parquet part files, the
combined table and the summary. After a warm-up atlas (compilation, not
timed) it prints the wall time, the microseconds of wall time per
run-step, and the same for the bare batch (:func:`musculo.sim.run_prepared`
on 2,000 of the same runs, prepared beforehand) measured in this process,
as the baseline the atlas's overhead is read against.

Run ``python benchmarks/atlas.py`` (``--runs N`` for another total; the
target is 10,000 runs in under 60 s on two cores).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numba

import musculo
from musculo.sim.batch import run_prepared
from musculo.sim.prepare import prepare
from musculo.sweep.atlas import atlas_parameters, run_atlas

RATES = (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45)
CONTROLLERS = ("proposed", "feedforward")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=10_000, help="total runs (default 10000)")
    args = parser.parse_args()
    scenario = musculo.load_scenario("swing-up")
    steps = scenario.n_samples()
    samples = max(1, args.runs // (len(RATES) * len(CONTROLLERS)))
    runs = samples * len(RATES) * len(CONTROLLERS)
    print(f"nproc {os.cpu_count()}, numba threads {numba.get_num_threads()}")
    print(f"swing-up, {steps} control steps per run; {len(RATES)} rates x {samples} draws x 2 controllers")

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_atlas(scenario, error_rates=(0.1,), samples=2, out=f"{tmp}/warm", progress=False)
        print(f"warm-up atlas (compilation or cache load): {time.perf_counter() - t0:.1f} s")

        # the baseline: the bare parallel batch of already prepared runs
        names, truth = atlas_parameters(scenario, False)
        base_runs = []
        for i in range(min(2000, runs)):
            f = 1.0 + 0.2 * ((i % 7) / 3.0 - 1.0)
            sc = scenario.with_overrides({"estimate.mass": [truth[0] * f, truth[1] / f]})
            kind = CONTROLLERS[i % 2]
            base_runs.append(prepare(sc, sc.controller(kind)))
        t0 = time.perf_counter()
        run_prepared(base_runs)
        batch = time.perf_counter() - t0
        batch_us = 1e6 * batch / (len(base_runs) * steps)

        t0 = time.perf_counter()
        atlas = run_atlas(
            scenario,
            error_rates=RATES,
            samples=samples,
            controllers=CONTROLLERS,
            out=f"{tmp}/atlas",
            chunk=500,
            progress=False,
        )
        wall = time.perf_counter() - t0
    assert len(atlas.rows) == runs
    us = 1e6 * wall / (runs * steps)
    print(f"bare batch, {len(base_runs)} prepared runs: {batch:.2f} s, {batch_us:.3f} us per run-step (wall)")
    per_run = 1e3 * wall / runs
    print(f"atlas, {runs} runs: {wall:.1f} s wall, {us:.3f} us per run-step (wall), {per_run:.2f} ms per run")
    print(f"atlas / bare batch per run-step: {us / batch_us:.2f} x")
    print(f"target: {runs} runs in under 60 s: {'met' if wall < 60 else 'NOT met'}")
    for (kind, delay), best in atlas.permissible.items():
        said = "none" if best is None else f"{100 * best:g} %"
        print(f"  permissible error rate, {kind}, T = {delay:g} s: {said}")


if __name__ == "__main__":
    main()
