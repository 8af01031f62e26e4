"""``musculo run``: simulate one scenario with one controller."""

from __future__ import annotations

import argparse

from . import first_run
from .outputs import claimed, keeps, outputs
from .parsing import CHECK_FAILED, needs, number, option, switch
from .shared import add_controller, add_out, add_plant, compiling, out_folder, plant, progress

#: The default ``--tolerance``: steady-state error allowed by ``run --check``, m.
DEFAULT_TOLERANCE = 0.005
#: What ``run`` writes into its folder.
OUTPUTS = ("trajectory.csv", "metrics.json", "trajectory.png")


NAME = "run"
HELP = "simulate one scenario with one controller"
DESCRIPTION = "Simulate SCENARIO and write DIR/trajectory.csv and DIR/metrics.json."


def add(p) -> None:
    """The options of ``musculo run``."""
    add_controller(p, shown="the scenario's first controller")
    add_out(p, what="output folder", shown="out/SCENARIO-CONTROLLER, plus -PLANT for another plant")
    add_plant(p)
    switch(p, "--plot", help="also write DIR/trajectory.png")
    switch(p, "--check", help="exit 1 if the run diverged or its steady-state error exceeds --tolerance")
    option(
        p,
        "--tolerance",
        metavar="M",
        type=number(above=0.0),
        default=DEFAULT_TOLERANCE,
        help="with --check: allowed steady-state error in m",
    )


def execute(args: argparse.Namespace) -> int:
    needs(args, "tolerance", without="check")
    # before anything compiled is imported: a first run may go uncompiled (first_run)
    first = first_run.plan(args)
    if first is not None:
        first.start()
        progress(args, NAME)(first.message())

    from ..config.load import load_scenario
    from ..run import simulate

    the_plant = plant(args)
    if the_plant.is_chain:
        return run_chain(args, the_plant)
    scenario = load_scenario(args.scenario)
    controller = scenario.controller(args.controller)
    out = out_folder(args, scenario.name, controller.kind, *the_plant.label())
    with claimed(out, folder=True):
        if the_plant.own_geometry and controller.uses_feedforward:
            # before the run, what the feed-forward alone does on this model (musculo field --model)
            from ..analysis.equilibrium import equilibrium

            print(equilibrium(scenario, controller, plant=the_plant).summary())
        with compiling(args, "run", uncompiled=first is not None):
            result = simulate(scenario, controller.kind, plant=the_plant)
        if first is None:
            first_run.mark_compiled(first_run.key_of(args.plant, scenario.hill is not None))
        keeps(args, f"{out} may hold part of this run's files; run the same command again")
        outputs(out, OUTPUTS, OUTPUTS if args.plot else OUTPUTS[:2])
        result.save(out)
        if args.plot:
            result.plot(path=out / "trajectory.png")
    print(result.summary())
    print(f"wrote {out}")
    if args.check:
        return check(result, args.tolerance)
    return 0


def run_chain(args: argparse.Namespace, the_plant) -> int:
    """``musculo run`` of a chain scenario file on a chain model (SPEC sec. 13)."""
    import dataclasses

    from ..mujoco.chain_run import prepare_chain

    scenario = chain_scenario(args.scenario, the_plant)
    if args.controller is not None:
        scenario = dataclasses.replace(
            scenario, controller=dataclasses.replace(scenario.controller, kind=args.controller)
        )
    out = out_folder(args, scenario.name, scenario.controller.kind, *the_plant.label())
    with claimed(out, folder=True):
        prepared = prepare_chain(the_plant.chain, scenario)
        with compiling(args, "run"):
            result = prepared.run()
        keeps(args, f"{out} may hold part of this run's files; run the same command again")
        outputs(out, OUTPUTS, OUTPUTS if args.plot else OUTPUTS[:2])
        result.save(out)
        if args.plot:
            result.plot(path=out / "trajectory.png")
    print(result.summary())
    print(f"wrote {out}")
    if args.check:
        return check(result, args.tolerance)
    return 0


def chain_scenario(name: str, the_plant):
    """The chain scenario of the file ``name``, or a one-line refusal for a planar scenario's name."""
    from pathlib import Path

    from ..config.chain import ChainScenario
    from ..config.load import load_scenario
    from ..config.registry import REGISTRY
    from ..errors import MusculoError
    from .parsing import UsageError

    if name in REGISTRY and not Path(name).is_file():
        raise UsageError(
            f"{name!r} is a planar scenario; {Path(the_plant.model).name} is a chain "
            f"({the_plant.chain.n} independent joints): give a chain scenario file (a [task] with xd or "
            "theta_d for its joints)"
        )
    try:
        return ChainScenario.load(name)
    except MusculoError as chain_error:
        try:
            load_scenario(name)
        except MusculoError:
            raise chain_error from None
        # a planar scenario file: why the model is not planar, and what a chain runs
        raise the_plant.source.refusal() from None


def check(result, tolerance: float) -> int:
    """``run --check``: 0 when the run finished within ``tolerance`` m of x_d (steady state), else 1."""
    error = result.metrics()["steady_state_error_m"]
    if result.diverged or error is None:
        print(f"check: FAILED: the run diverged ({result.reason})")
        return CHECK_FAILED
    if not error <= tolerance:
        print(f"check: FAILED: steady-state error {1e3 * error:.3g} mm > tolerance {1e3 * tolerance:.3g} mm")
        return CHECK_FAILED
    print(f"check: ok: steady-state error {1e3 * error:.3g} mm <= tolerance {1e3 * tolerance:.3g} mm")
    return 0
