"""``musculo atlas``: permissible estimation errors, from random draws of every estimate."""

from __future__ import annotations

import argparse
import sys

from .outputs import keeps
from .parsing import CHECK_FAILED, PROG, number, numbers, option, pick, required, switch, whole
from .shared import (
    add_cluster,
    add_controller,
    add_out,
    add_plant,
    add_seed,
    add_workers,
    check_cluster,
    controllers,
    out_folder,
    plant,
)


def _rates(text: str) -> list[float]:
    """A type: error rates, numbers >= 0 separated by commas (``-0.1,0.1`` is read, and refused)."""
    rates = numbers(text)
    if any(r < 0 for r in rates):
        raise argparse.ArgumentTypeError(f"must be >= 0 (a rate e draws u in [-e, e]), got {text}")
    return rates


NAME = "atlas"
HELP = "permissible estimation errors: random draws of every estimate, success rates"
DESCRIPTION = (
    "For each error rate e, draw every parameter the controller estimates as the true "
    "value times (1 + u), u uniform in [-e, e], run each draw with each controller (and delay), "
    "and write DIR/runs.parquet, DIR/summary.csv (success rates, error quantiles, the permissible "
    "error rate: the largest with >= 95 % success) and DIR/atlas.png. Running it again resumes. "
    "Exit status 1 when runs of a failed chunk are missing (their rates are not stated; the same "
    "command runs them again). On a chain model it draws every body's mass and centre of mass (its "
    "offset from the body's frame) the same way, runs the proposed controller with each delay (the "
    "feed-forward alone measures nothing: once per draw), and writes DIR/runs.csv, DIR/summary.csv "
    "(held shares, median final errors, permissible rates), DIR/atlas.json and DIR/atlas.png."
)


def add(p) -> None:
    """The options of ``musculo atlas``."""
    from ..config.checks import MAX_RUNS

    required(p, "--error-rates", type=_rates, metavar="E1,E2,...", help="error rates, 0.1 = 10 %%")
    required(p, "--samples", type=whole(1, MAX_RUNS), metavar="N", help="draws per error rate")
    add_seed(p, "seed of the draws")
    add_controller(p, many=True, default=[["proposed", "feedforward"]], shown="proposed,feedforward")
    option(
        p,
        "--delays",
        type=numbers,
        metavar="T1,T2",
        shown="each controller's own",
        help="camera delays in s (on a chain model, the proposed controller's measurement delays)",
    )
    positive = number(above=0.0)
    success = (
        "largest steady-state error of a successful run, m (on a chain model: final error of a held "
        "one, default 0.0125, MyoSuite's reach success)"
    )
    option(p, "--tolerance", type=positive, default=0.005, metavar="M", help=success)
    option(
        p,
        "--settle-by",
        type=positive,
        metavar="T",
        shown="no settling time asked",
        help="a successful run settles (5 %%) by T s",
    )
    switch(p, "--kinematics", help="also draw the link lengths and muscle site offsets")
    option(
        p,
        "--noise-seeds",
        type=whole(1, 10_000),
        default=1,
        metavar="N",
        help="run each set-up with N noise seeds (a scenario with camera or muscle noise)",
    )
    add_out(p, what="output folder", shown="out/atlas-SCENARIO")
    option(
        p,
        "--chunk",
        type=whole(1),
        default=256,
        metavar="N",
        help="distinct runs per chunk (one part file; on a chain model, rows appended together)",
    )
    add_workers(p)
    add_cluster(p)
    add_plant(p)


def execute(args: argparse.Namespace) -> int:
    from ..config.load import load_scenario
    from ..sweep.atlas import failed, run_atlas

    check_cluster(args)
    the_plant = plant(args)
    if the_plant.is_chain:
        return atlas_chain(args, the_plant)
    scenario = load_scenario(args.scenario)
    kinds = controllers(args)
    out = out_folder(args, "atlas", scenario.name, *the_plant.label())
    keeps(args, f"the rows written so far are kept in {out}; run the same command to resume")
    atlas = run_atlas(
        scenario,
        out=out,
        controllers=kinds,
        progress=not args.quiet,
        plant=the_plant,
        **pick(args, "error_rates", "samples", "seed", "delays", "tolerance", "settle_by", "kinematics"),
        **pick(args, "noise_seeds", "chunk", "scheduler", "workers", "connect_timeout"),
    )
    atlas.plot(path=out / "atlas.png", title=f"{scenario.name}: permissible estimation errors")
    missing = atlas.failed
    *rates, counts = atlas.summary().split("\n")
    print("\n".join(rates))
    print(f"wrote {out} ({counts})")
    if missing:
        reason = next(r["reason"] for r in atlas.rows if failed(r))
        lost = sum(missing.values())
        print(
            f"{PROG}: error: atlas incomplete: {lost} of {len(atlas.rows)} rows have no run ({reason}); "
            "their permissible rates are not stated; run the same command again to run them",
            file=sys.stderr,
        )
        return CHECK_FAILED
    return 0


def atlas_chain(args: argparse.Namespace, the_plant) -> int:
    """``musculo atlas`` on a chain model: per-body mass and centre-of-mass errors, here or on a cluster."""
    from ..sweep.chain_atlas import run_chain_atlas
    from ..sweep.chain_sweep import ChunksFailed
    from .parsing import UsageError, flag_of, given
    from .run import chain_scenario

    why = {
        "settle_by": "its runs are judged by their final error",
        "kinematics": "its atlas draws the masses and centres of mass; the model's geometry is the arm's",
        "noise_seeds": "chain scenarios have no noise",
    }
    for dest, because in why.items():
        if given(args, dest):
            raise UsageError(f"{flag_of(args, dest)}: not for a chain model ({because})")
    scenario = chain_scenario(args.scenario, the_plant)
    out = out_folder(args, "atlas", scenario.name, *the_plant.label())
    keeps(args, f"the rows written so far are kept in {out}; run the same command to resume")
    try:
        atlas = run_chain_atlas(
            scenario,
            plant=the_plant,
            out=out,
            controllers=controllers(args),
            progress=not args.quiet,
            chunk=args.chunk if given(args, "chunk") else None,
            **pick(args, "error_rates", "samples", "seed", "delays", "workers", "scheduler"),
            **pick(args, "connect_timeout"),
            # the chain atlas's own default (MyoSuite's 12.5 mm) unless one is given
            **(pick(args, "tolerance") if given(args, "tolerance") else {}),
        )
    except ChunksFailed as exc:  # the finished rows are kept: the same command runs the rest
        print(f"{PROG}: error: atlas incomplete: {exc.problem}", file=sys.stderr)
        return CHECK_FAILED
    atlas.plot(path=out / "atlas.png")
    print(atlas.summary())
    print(f"wrote {out}")
    return 0
