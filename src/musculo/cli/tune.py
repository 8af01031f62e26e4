"""``musculo tune``: gains for a given settling time with the least peak tension."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .outputs import claimed, keeps
from .parsing import number, option, options, pick, switch, whole
from .shared import add_controller, add_out, add_plant, add_seed, out_folder, plant

NAME = "tune"
HELP = "choose gains for a given 5 %% settling time with the least peak tension"
DESCRIPTION = (
    "Search gamma, Kp, Kv and Ki of SCENARIO's controller (CMA-ES, runs in parallel) so "
    "that the 5 % settling time to x_d is S within 2 %, the final error is under the tolerance, "
    "and the peak tension is least; write DIR/tuned.toml and DIR/tuning.json. Exit status 2 when "
    "no gains in the search box meet the criteria."
)


def add(p) -> None:
    """The options of ``musculo tune``."""
    from ..config.bounds import CHAIN_TUNE_BUDGETS as CHAIN_BUDGETS
    from ..config.bounds import TUNE_MATCHES as MATCHES
    from ..config.bounds import TUNE_MIN_BUDGET as MIN_BUDGET
    from ..config.checks import MAX_RUNS

    target = p.add_mutually_exclusive_group(required=True)
    target.add_argument(
        "--settling-time", type=number(above=0.0), metavar="S", help="target 5 %% settling time, s"
    )
    target.add_argument(
        "--match",
        choices=MATCHES,
        help="take the target from this controller's settling time to its own end point",
    )
    options(p).flags.update({"settling_time": "--settling-time", "match": "--match"})
    add_controller(p, default="proposed", what=" to tune")
    add_out(p, what="output folder", shown="out/tune-SCENARIO")
    add_seed(p, "seed of the search")
    # each search checks its own bounds: a chain's are not the planar arm's
    most = (
        f"most runs, {MIN_BUDGET} to {MAX_RUNS:,} (on a chain model {CHAIN_BUDGETS[0]} to "
        f"{CHAIN_BUDGETS[1]:,}, default 120)"
    )
    option(p, "--budget", type=whole(1, MAX_RUNS), default=1500, metavar="N", help=most)
    switch(p, "--full", help="separate x and y entries of Kp, Kv, Ki")
    option(
        p,
        "--tolerance",
        type=number(above=0.0),
        default=0.002,
        metavar="M",
        help="largest final error, m (on a chain model 0.0125 by default, MyoSuite's reach success)",
    )
    add_plant(p)


def execute(args: argparse.Namespace) -> int:
    from ..analysis.tune import tune

    the_plant = plant(args)
    if the_plant.is_chain:
        return tune_chain_command(args, the_plant)
    source = Path(args.scenario).stem if args.scenario.lower().endswith(".toml") else args.scenario
    out = out_folder(args, "tune", source, *the_plant.label())
    with claimed(out, folder=True):
        tuning = tune(
            args.scenario,
            args.settling_time,
            progress=None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True)),
            plant=the_plant,
            **pick(args, "match", "controller", "full", "tolerance", "seed", "budget"),
        )
        keeps(args, f"{out} may hold part of this command's files; run the same command again")
        tuning.save(out)
    print(tuning.summary())
    print(f"wrote {out / 'tuned.toml'} and {out / 'tuning.json'}")
    return 0


def tune_chain_command(args: argparse.Namespace, the_plant) -> int:
    """``musculo tune`` of a chain scenario's gains (one for every axis), by --settling-time."""
    from ..analysis.chain_tune import tune_chain
    from .parsing import UsageError, flag_of, given
    from .run import chain_scenario

    for dest in ("match", "full", "controller"):
        if given(args, dest):
            raise UsageError(f"{flag_of(args, dest)}: not for a chain model (it tunes one gain per term)")
    if args.settling_time is None:
        raise UsageError("--settling-time: a chain's tuning needs it")
    scenario = chain_scenario(args.scenario, the_plant)
    out = out_folder(args, "tune", scenario.name, *the_plant.label())
    with claimed(out, folder=True):
        tuning = tune_chain(
            scenario,
            the_plant,
            args.settling_time,
            progress=None
            if args.quiet
            else (
                lambda done, n: print(f"tune: {done}/{n} runs", file=sys.stderr) if done % 12 == 0 else None
            ),
            seed=args.seed,
            # the chain search's own defaults (MyoSuite's 12.5 mm, 120 runs) unless given
            **{dest: getattr(args, dest) for dest in ("tolerance", "budget") if given(args, dest)},
        )
        keeps(args, f"{out} may hold part of this command's files; run the same command again")
        tuning.save(out)
    print(tuning.summary())
    print(f"wrote {out / 'tuning.json'}")
    return 0
