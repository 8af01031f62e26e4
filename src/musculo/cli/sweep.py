"""``musculo sweep``: many runs over a grid of overrides or a named study, into one results file."""

from __future__ import annotations

import argparse
import sys

from .outputs import keeps
from .parsing import (
    CHECK_FAILED,
    PROG,
    UsageError,
    excludes,
    flag_of,
    given,
    option,
    options,
    pick,
    switch,
    whole,
)
from .shared import (
    add_cluster,
    add_controller,
    add_out,
    add_plant,
    add_workers,
    check_cluster,
    default_out,
    out_file,
    plant,
)

#: What a sweep writes: CSV, JSON lines, Parquet.
SUFFIXES = (".csv", ".jsonl", ".ndjson", ".parquet", ".pq")


NAME = "sweep"
HELP = "robustness sweep: many runs over parameter errors or delays"
DESCRIPTION = (
    "Run SCENARIO over a grid of overrides on all cores and append the metrics of each "
    "run to FILE (CSV, JSON lines for .jsonl, Parquet for .parquet) chunk by chunk; running it again "
    "resumes."
)


def add(p) -> None:
    """The options of ``musculo sweep``."""
    from ..config.bounds import STUDY_NAMES

    what = p.add_mutually_exclusive_group(required=True)
    study = what.add_argument("--study", choices=STUDY_NAMES, help="a named study")
    grid = what.add_argument(
        "--grid",
        metavar="KEY=VALUES",
        action="append",
        help="a swept key and its values: START..STOP+STEP (from START in steps of STEP up to STOP), "
        "START..STOP/N (N values, both ends included), 0,0.1,0.2, or [a,b],[c,d] pairs; repeat for a "
        "cartesian product (e.g. --grid controller.delay=0..0.6+0.05)",
    )
    options(p).flags.update({study.dest: "--study", grid.dest: "--grid"})
    add_controller(p, shown="the scenario's first controller")
    add_out(
        p, what="results file (.csv, .jsonl or .parquet)", shown="out/sweep-SCENARIO-STUDY.csv", folder=False
    )
    switch(p, "--plot", help="also write FILE.png: final error over the swept columns")
    option(p, "--chunk", type=whole(1), default=128, metavar="N", help="runs per chunk written at once")
    add_workers(p)
    option(p, "--backend", choices=("numba", "dask"), default="numba", help="how chunks are run locally")
    add_cluster(p)
    add_plant(p)


def execute(args: argparse.Namespace) -> int:
    from ..config.load import load_scenario
    from ..sweep.cluster import ChunksFailed
    from ..sweep.grid import expand_grid, parse_grid_option, study
    from ..sweep.runner import run_sweep

    check_cluster(args)
    excludes(args, "backend", other="scheduler", because="the cluster runs the chunks")
    the_plant = plant(args)
    if the_plant.is_chain:
        return sweep_chain(args, the_plant)
    scenario = load_scenario(args.scenario)
    if args.study is not None:
        grid, tag = study(args.study, scenario), args.study
    else:
        pairs = [parse_grid_option(text) for text in args.grid]
        keys = [k for k, _ in pairs]
        if len(set(keys)) != len(keys):
            raise UsageError(f"--grid: a key is given twice in {', '.join(keys)}")
        grid, tag = expand_grid(dict(pairs)), "grid"
    out = out_file(
        args, SUFFIXES, default_out("sweep", scenario.name, tag, *the_plant.label(), suffix=".csv")
    )
    # what --plot can draw is known from the grid: checked before anything runs
    varying = grid.varying() if args.plot else []
    if args.plot and not grid.axes:
        raise UsageError("--plot: the grid has no numeric swept column to plot against")
    if args.plot and len(grid.axes) == 2 and varying:
        raise UsageError(
            f"--plot: a heat map shows two swept columns ({', '.join(grid.axes)}), but "
            f"{', '.join(varying)} {'varies' if len(varying) == 1 else 'vary'} too; sweep at most two "
            "columns to plot them"
        )
    kind = scenario.controller(args.controller).kind
    keeps(args, f"the rows written so far are kept in {out}; run the same command to resume")
    try:
        rows = run_sweep(
            scenario,
            grid,
            kind,
            out=out,
            progress=not args.quiet,
            plant=the_plant,
            **pick(args, "chunk", "backend", "workers", "scheduler", "connect_timeout"),
        )
    except ChunksFailed as exc:  # the finished rows are kept: the same command runs the rest
        return _incomplete(exc)
    diverged = sum(bool(r["diverged"]) for r in rows)
    print(f"wrote {out} ({len(rows)} runs, {diverged} diverged)")
    if args.plot:
        from ..figures.sweep import plot_sweep  # matplotlib is loaded only for a figure

        png = out.with_suffix(".png")
        plot_sweep(rows, grid.axes, path=png, title=f"{scenario.name} / {kind}: {tag}", by=varying)
        print(f"wrote {png}")
    return 0


def sweep_chain(args: argparse.Namespace, the_plant) -> int:
    """``musculo sweep`` of a chain scenario on a chain model (``--grid`` only; here or on a cluster)."""
    from ..sweep.chain_sweep import run_chain_sweep
    from ..sweep.cluster import ChunksFailed
    from ..sweep.grid import expand_grid, parse_grid_option
    from .run import chain_scenario

    for dest, why in (("study", "the named studies are the planar arm's"),):
        if given(args, dest):
            raise UsageError(f"{flag_of(args, dest)}: not for a chain model ({why})")
    if given(args, "backend") and args.backend != "numba":
        raise UsageError("--backend: a chain sweep runs on local threads (or, with --scheduler, a cluster)")
    if not args.grid:
        raise UsageError("--grid: a chain sweep needs at least one --grid KEY=VALUES")
    scenario = chain_scenario(args.scenario, the_plant)
    pairs = [parse_grid_option(text) for text in args.grid]
    keys = [k for k, _ in pairs]
    if len(set(keys)) != len(keys):
        raise UsageError(f"--grid: a key is given twice in {', '.join(keys)}")
    grid = expand_grid(dict(pairs))
    out = out_file(
        args, SUFFIXES, default_out("sweep", scenario.name, "grid", *the_plant.label(), suffix=".csv")
    )
    if args.plot and not grid.axes:
        raise UsageError("--plot: the grid has no numeric swept column to plot against")
    keeps(args, f"the rows written so far are kept in {out}; run the same command to resume")
    try:
        rows = run_chain_sweep(
            scenario,
            grid,
            plant=the_plant,
            out=out,
            progress=not args.quiet,
            **pick(args, "chunk", "workers", "scheduler", "connect_timeout"),
        )
    except ChunksFailed as exc:
        return _incomplete(exc)
    diverged = sum(bool(r["diverged"]) for r in rows)
    print(f"wrote {out} ({len(rows)} runs, {diverged} diverged)")
    if args.plot:
        from ..figures.sweep import plot_sweep  # matplotlib is loaded only for a figure

        png = out.with_suffix(".png")
        plot_sweep(rows, grid.axes, path=png, title=f"{scenario.name} / {scenario.controller.kind}: grid")
        print(f"wrote {png}")
    return 0


def _incomplete(exc) -> int:
    """Exit status 1 and one line for a sweep whose chunks kept failing on a cluster."""
    print(f"{PROG}: error: sweep incomplete: {exc.problem}", file=sys.stderr)
    return CHECK_FAILED
