"""Stability benchmark: one verdict at D = 300, the delay margin, a 40 x 40 chart, the dense baseline.

The paper's swing-down with the proposed controller, timed as the median
wall time over several rounds (time.perf_counter), after one warm-up call of
each item that compiles it (or loads it from numba's cache). Every round
measures every item once, so a slow spell of the machine shows in all alike:

1. ``musculo.stability("swing-down")``: the whole verdict at T = 0.3 s
   (D = 300, a 1206-dimensional map): equilibrium, linearisation, the
   certified dominant eigenvalues: target < 0.1 s;
2. its spectrum alone (``DelayMap.dominant`` at D = 300), and the dense
   eigenvalues of the same 1206 x 1206 map (``numpy.linalg.eigvals``), the
   baseline the structure saves;
3. the margin over every delay up to 30 s (``stability(..., margin=True)``);
4. a 40 x 40 chart over the delay (0 to 0.78 s) and gamma (60 to 255 N):
   target < 60 s on two cores; and the same on one thread.

Run ``python benchmarks/stability.py`` (``--rounds N``, default 5;
``--no-dense`` skips the dense baseline, some seconds per round).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

import numba
import numpy as np

from musculo.analysis.stability import _analyse, stability, stability_chart
from musculo.sim.prepare import resolve

SCENARIO = "swing-down"
CHART_X = ("controller.delay", np.round(np.linspace(0.0, 0.78, 40), 12))
CHART_Y = ("controller.gamma", np.linspace(60.0, 255.0, 40))


def timed(fn):
    start = time.perf_counter()
    value = fn()
    return time.perf_counter() - start, value


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="timed rounds (default 5)")
    parser.add_argument("--no-dense", action="store_true", help="skip the dense eigenvalue baseline")
    args = parser.parse_args(argv)

    dmap = _analyse(*resolve(SCENARIO, "proposed")).maps[""]
    D = 300
    items = {
        "verdict": lambda: stability(SCENARIO),
        "spectrum": lambda: dmap.dominant(D),
        "margin": lambda: stability(SCENARIO, margin=True, max_delay=30.0),
        "chart": lambda: stability_chart(SCENARIO, x=CHART_X, y=CHART_Y),
        "chart1": lambda: stability_chart(SCENARIO, x=CHART_X, y=CHART_Y, workers=1),
    }
    if not args.no_dense:
        items["dense"] = lambda: np.linalg.eigvals(dmap.matrix(D))
    print(f"python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}, "
          f"{os.cpu_count()} cores")  # fmt: skip
    warm = {}
    for name, fn in items.items():
        seconds, value = timed(fn)
        warm[name] = value
        print(f"warm-up (compile or cache load) {name:8s} {seconds:7.2f} s")
    r, chart = warm["verdict"], warm["chart"]
    verdict = "stable" if r.stable else "UNSTABLE"
    print(
        f"verdict: {verdict}, rho {r.spectral_radius:.9f}, decay {r.decay_time_s:.4g} s, "
        f"map of {r.dimension}, {r.method}; margin {warm['margin'].margin.summary()}"
    )
    print(chart.summary())
    if "dense" in warm:
        ev = warm["dense"]
        rho = float(np.abs(ev).max())
        print(f"dense spectral radius {rho:.12f}, fast {warm['spectrum'].radius:.12f} "
              f"(difference {abs(rho - warm['spectrum'].radius):.1e})")  # fmt: skip
    times = {name: [] for name in items}
    for _ in range(args.rounds):
        for name, fn in items.items():
            times[name].append(timed(fn)[0])
    med = {name: statistics.median(v) for name, v in times.items()}

    def line(label, name, budget=None):
        v = times[name]
        tail = f"   budget {budget:g} s: {'met' if med[name] < budget else 'MISSED'}" if budget else ""
        print(f"  {label:50s} {med[name]:8.4f} s   (rounds {min(v):.4f} - {max(v):.4f}){tail}")

    print(f"\nmedian of {args.rounds} rounds, wall time:")
    line(f"(1) one verdict at D = {D} ({r.dimension}-dim map)", "verdict", 0.1)
    line(f"(2) its spectrum alone ({r.method}, certified)", "spectrum")
    if "dense" in med:
        line(f"    dense eigvals of the {r.dimension} x {r.dimension} map", "dense")
        print(f"      dense / structured spectrum: {med['dense'] / med['spectrum']:.0f} x")
    line("(3) verdict and margin over every delay to 30 s", "margin")
    n = len(CHART_X[1]) * len(CHART_Y[1])
    line(f"(4) chart {len(CHART_X[1])} x {len(CHART_Y[1])} (delay x gamma)", "chart", 60.0)
    print(f"      per point {med['chart'] / n * 1e3:.2f} ms")
    line("    the same chart on one thread", "chart1")
    print(f"      two threads / one: {med['chart1'] / med['chart']:.2f} x faster")
    return 0


if __name__ == "__main__":
    sys.exit(main())
