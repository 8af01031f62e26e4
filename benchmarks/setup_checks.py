"""What the set-up checks cost a sweep: preparing runs with and without them.

``musculo.sim.prepare_runs`` validates and packs every run of a sweep before
anything runs; since the checks of bad input (schema types, run size, u_f
signs, the holding tension against alpha_max) it does a little more per run.
This times preparing N runs of the swing-up-limit scenario (alpha_max set, so
every check runs) with the checks, and with the u_f / alpha_max check and the
size check replaced by no-ops (the schema's type check stays: it cannot be
switched off), as median seconds over several rounds, alternating the two so
a slow spell of the machine shows in both; and prints the ratio.

Run ``python benchmarks/setup_checks.py`` (``--runs N``, default 10,000).
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import time
from unittest import mock

from musculo.sim.batch import prepare_runs

# the modules themselves (musculo.sim exports functions of the same names)
control = importlib.import_module("musculo.control.feedforward")
prepare = importlib.import_module("musculo.sim.prepare")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10_000)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    overrides = [{"estimate.mass": [1.2 + 1e-5 * i, 0.95]} for i in range(args.runs)]
    prepare_runs("swing-up-limit", overrides[:10], "proposed")  # warm-up (compiles the physics)
    with_checks, without = [], []
    for _ in range(args.rounds):
        t0 = time.perf_counter()
        prepare_runs("swing-up-limit", overrides, "proposed")
        with_checks.append(time.perf_counter() - t0)
        with (
            mock.patch.object(control, "check_feedforward", lambda *a, **k: None),
            mock.patch.object(prepare, "check_run_size", lambda *a, **k: 0),
        ):
            t0 = time.perf_counter()
            prepare_runs("swing-up-limit", overrides, "proposed")
            without.append(time.perf_counter() - t0)
    a, b = statistics.median(with_checks), statistics.median(without)
    print(f"prepare {args.runs} runs: {a:.2f} s with the checks, {b:.2f} s without ({a / b:.2f} x)")
    print(f"per run: {1e6 * a / args.runs:.0f} us with, {1e6 * b / args.runs:.0f} us without")


if __name__ == "__main__":
    main()
