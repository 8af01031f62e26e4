"""Field benchmark: the workspace map, the gamma map and the basin of ``musculo field``.

The paper's swing-up with the feed-forward controller (gamma 150 N), timed
as the median wall time over several rounds (time.perf_counter), after one
warm-up call of each item that compiles it (or loads it from numba's cache).
Every round measures every item once, so a slow spell of the machine shows in
all of them alike:

1. ``field_map`` on a 50 x 50 grid of targets (each target's u_f, the
   equilibrium by the compiled solver, the stiffness): target < 2 s;
2. ``gamma_map`` on the same grid, gamma 50 to 300 N (26 values, then
   bisection to 0.5 N): not budgeted, for scale;
3. ``basin_map`` on a 40 x 40 grid of initial postures, 5 s runs through the
   batch kernel (1,600 runs x 5,000 control steps): target < 10 s on two
   cores; its time per run-step is set against one ``musculo.simulate`` of
   the same 5 s run in the same round (the baseline), so the ratio says how
   much of the single-run speed the batch keeps per core.

Run ``python benchmarks/field.py`` (``--rounds N``, default 5).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

import numba

import musculo
from musculo.analysis.field import basin_map, field_map, gamma_map

SCENARIO = "swing-up"
CONTROLLER = "feedforward"
MAP_GRID = 50
BASIN_GRID = 40
BASIN_SECONDS = 5.0


def timed(fn):
    start = time.perf_counter()
    value = fn()
    return time.perf_counter() - start, value


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="timed rounds (default 5)")
    args = parser.parse_args(argv)

    sc = musculo.load_scenario(SCENARIO)
    short = sc.with_overrides({"task.duration": BASIN_SECONDS}, controller=CONTROLLER)
    items = {
        "map": lambda: field_map(sc, CONTROLLER, grid=MAP_GRID),
        "gamma": lambda: gamma_map(sc, CONTROLLER, grid=MAP_GRID, gamma_range=(50.0, 300.0)),
        "basin": lambda: basin_map(sc, CONTROLLER, grid=BASIN_GRID, duration=BASIN_SECONDS),
        "single": lambda: musculo.simulate(short, CONTROLLER),
    }
    print(f"python {platform.python_version()}, numba {numba.__version__}, {os.cpu_count()} cores, "
          f"numba threads {numba.get_num_threads()}")  # fmt: skip
    warm = {}
    for name, fn in items.items():
        seconds, value = timed(fn)
        warm[name] = value
        print(f"warm-up (compile or cache load) {name:6s} {seconds:7.2f} s")
    fmap, basin = warm["map"], warm["basin"]
    print(
        f"map: {len(fmap.xd)} reachable targets of {MAP_GRID} x {MAP_GRID}, {int(fmap.stable.sum())} stable; "
        f"basin: {100 * basin.fraction:.1f} % of {BASIN_GRID} x {BASIN_GRID} postures at rest at theta_e"
    )
    times = {name: [] for name in items}
    for _ in range(args.rounds):
        for name, fn in items.items():
            times[name].append(timed(fn)[0])
    med = {name: statistics.median(v) for name, v in times.items()}
    steps = round(BASIN_SECONDS / sc.sim.control_period)
    runs = BASIN_GRID * BASIN_GRID
    per_step = med["basin"] / (runs * steps) * 1e6
    single = med["single"] / steps * 1e6

    def line(label, name, budget=None):
        v = times[name]
        tail = f"   budget {budget:g} s: {'met' if med[name] < budget else 'MISSED'}" if budget else ""
        print(f"  {label:52s} {med[name]:7.3f} s   (rounds {min(v):.3f} - {max(v):.3f}){tail}")

    print(f"\nmedian of {args.rounds} rounds, wall time:")
    line(f"(1) field map, {MAP_GRID} x {MAP_GRID} targets", "map", 2.0)
    print(f"      per reachable target {med['map'] / len(fmap.xd) * 1e6:.1f} us")
    line(f"(2) gamma map, {MAP_GRID} x {MAP_GRID} targets, 50-300 N", "gamma")
    line(f"(3) basin, {BASIN_GRID} x {BASIN_GRID} postures, {BASIN_SECONDS:g} s runs", "basin", 10.0)
    print(f"      per run-step (wall) {per_step:.3f} us; one simulate() of the same run {single:.3f} us/step "
          f"(ratio {per_step / single:.2f})")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
