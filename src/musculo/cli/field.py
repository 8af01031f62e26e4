"""``musculo field``: where the feed-forward alone holds the arm, and the maps around it."""

from __future__ import annotations

import argparse
import math

from .outputs import claimed, keeps, outputs
from .parsing import UsageError, checked, flag_of, given, needs, number, option, options, switch
from .shared import add_controller, add_out, add_plant, out_folder, plant, progress

#: What ``field`` writes into its folder, by the option that asks for it (None: always).
OUTPUTS = {
    None: ("equilibrium.json", "field.csv", "field.png"),
    "gamma_range": ("gamma.csv", "gamma.png"),
    "basin": ("basin.csv", "basin.png"),
}


def _gamma_range(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LO,HI in N (e.g. 50,300), got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
        raise argparse.ArgumentTypeError(f"must be two numbers 0 <= lo < hi (N), got {text}")
    return lo, hi


def _grid_cells(text: str) -> int:
    from ..analysis.field import check_grid

    return checked(lambda v: check_grid(v, None), text)


NAME = "field"
HELP = "where the feed-forward alone holds the arm: equilibrium, stiffness, workspace map"
DESCRIPTION = (
    "The static equilibrium of SCENARIO's feed-forward for its target "
    "(DIR/equilibrium.json), and a map over an N x N grid of targets of the offset, stiffness "
    "and stability (DIR/field.csv, DIR/field.png); optionally the smallest stable gamma per "
    "target and the basin of initial postures that come to rest at the equilibrium."
)


def add(p) -> None:
    """The options of ``musculo field``."""
    from ..config.bounds import FIELD_GRID as DEFAULT_GRID

    add_controller(
        p,
        default="feedforward",
        what=": whose feed-forward, the feed-forward controller's or the proposed one's (its gamma); "
        "the feedback controller has none",
    )
    option(
        p, "--grid", type=_grid_cells, default=DEFAULT_GRID, metavar="N", help="targets per axis of the map"
    )
    add_out(p, what="output folder", shown="out/field-SCENARIO")
    option(
        p,
        "--map-plane",
        metavar="A1,A2",
        type=_axis_pair,
        shown="no map",
        help="a chain model: also map the feed-forward over --grid x --grid end-point targets within "
        "5 cm of the target along these two world axes, e.g. x,z (DIR/field_map.json, field_map.png)",
    )
    option(
        p,
        "--map-joints",
        metavar="J1,J2",
        type=_joint_pair,
        shown="no map",
        help="a chain model: also map the feed-forward over --grid x --grid target angles of these two "
        "joints (DIR/field_map.json, field_map.png)",
    )
    option(
        p,
        "--gamma-range",
        metavar="LO,HI",
        type=_gamma_range,
        shown="no gamma map",
        help="also map the smallest gamma in [LO, HI] N with a stable equilibrium (DIR/gamma.csv, gamma.png)",
    )
    switch(
        p,
        "--basin",
        help="also map the initial postures from which the feed-forward alone comes to rest at the "
        "equilibrium (DIR/basin.csv, basin.png)",
    )
    option(
        p, "--basin-grid", type=_grid_cells, default=40, metavar="N", help="with --basin: postures per axis"
    )
    duration = number(low=1.0)
    option(
        p,
        "--basin-duration",
        type=duration,
        default=5.0,
        metavar="S",
        help="with --basin: seconds per basin run",
    )
    add_plant(
        p,
        what=" for the basin's runs (--basin); with --model the field is the model's",
        model_help="the field on your own MuJoCo model (its geometry, gravity and muscles, as "
        "--plant mujoco runs it)",
    )
    options(p).aliases.update({"duration": "--basin-duration"})


def _axis_pair(text: str) -> tuple[str, str]:
    names = tuple(t.strip() for t in text.split(",") if t.strip())
    if len(names) != 2 or names[0] == names[1] or any(n not in ("x", "y", "z") for n in names):
        raise argparse.ArgumentTypeError(f"expected two different world axes of x, y, z, got {text!r}")
    return names


def _joint_pair(text: str) -> tuple[str, str]:
    names = tuple(t.strip() for t in text.split(",") if t.strip())
    if len(names) != 2:
        raise argparse.ArgumentTypeError(f"expected two joint names J1,J2, got {text!r}")
    return names


def _check_model(args: argparse.Namespace) -> None:
    """The field of a user's model: run by MuJoCo, and only its equilibrium and map are drawn."""
    if args.model is not None:
        for dest in ("gamma_range", "basin"):
            if given(args, dest):
                raise UsageError(
                    f"{flag_of(args, dest)}: not with --model (the gamma map and the basin are "
                    "the built-in arm's)"
                )
        if given(args, "plant") and args.plant != "mujoco":
            raise UsageError("--plant: a --model is run by --plant mujoco")
        args.plant = "mujoco"
    else:
        needs(args, "plant", without="basin", because="the equilibrium and the maps are the built-in arm's")


def execute(args: argparse.Namespace) -> int:
    from ..analysis.equilibrium import equilibrium, feedforward_part
    from ..analysis.field import basin_map, check_basin, field_map, gamma_map
    from ..config.load import load_scenario
    from ..config.registry import PAPER_SCENARIOS
    from ..sim.prepare import posed
    from ..sweep.progress import StderrProgress

    needs(args, "basin_grid", without="basin")
    needs(args, "basin_duration", without="basin")
    _check_model(args)
    the_plant = plant(args)
    if the_plant.is_chain:
        return field_chain(args, the_plant)
    for dest in ("map_joints", "map_plane"):
        if getattr(args, dest) is not None:
            raise UsageError(
                f"{flag_of(args, dest)}: for a chain model (a planar arm maps its targets with --grid)"
            )
    scenario = load_scenario(args.scenario)
    feedforward_part(scenario.controller(args.controller))
    out = out_folder(args, "field", scenario.name, *the_plant.label())
    if args.basin:
        check_basin(scenario, args.controller, grid=args.basin_grid, duration=args.basin_duration)
    say = progress(args, "field")
    model = the_plant if the_plant.own_geometry else "builtin"
    if not the_plant.own_geometry:
        scenario.check_reach()  # the built-in arm's reach, before the first progress line
    with claimed(out, folder=True):
        # everything is computed before anything is written: a refused input leaves no file
        if the_plant.own_geometry:
            target = the_plant.source.user(None).target(scenario.task, "target")[1]
        else:
            target = posed(scenario).task.xd  # theta_d given: its end point, not the base's x_d
        xd = [round(float(v), 4) for v in target]
        say(f"equilibrium of the {args.controller} controller's feed-forward at x_d = {xd} m")
        eq = equilibrium(scenario, args.controller, plant=model)
        say(f"map: the equilibrium of each target of a {args.grid} x {args.grid} grid")
        fmap = field_map(scenario, args.controller, grid=args.grid, plant=model)
        gmap = basin = None
        if args.gamma_range is not None:
            lo, hi = args.gamma_range
            say(
                f"gamma map: the smallest stable gamma in [{lo:g}, {hi:g}] N of each of {len(fmap.xd)} "
                "targets"
            )
            gmap = gamma_map(scenario, args.controller, grid=args.grid, gamma_range=args.gamma_range)
        if args.basin:
            n = args.basin_grid
            say(f"basin: {n * n} runs of {args.basin_duration:g} s from a {n} x {n} grid of initial postures")
            report = None if args.quiet else StderrProgress("field basin")
            if report is not None:
                report(0, n * n)
            basin = basin_map(
                scenario,
                args.controller,
                grid=n,
                duration=args.basin_duration,
                progress=report,
                plant=the_plant,
            )

        targets: dict[str, tuple[float, float]] = {}  # the paper's targets and this one, each point once
        paper = [(n, load_scenario(n).task.xd) for n in PAPER_SCENARIOS] if the_plant.is_builtin else []
        for name, xd in paper + [(scenario.name, tuple(eq.x_d))]:
            if xd not in targets.values():
                targets[name] = xd
        keeps(args, f"{out} may hold part of this command's files; run the same command again")
        out.mkdir(parents=True, exist_ok=True)
        asked = [None, *(dest for dest in ("gamma_range", "basin") if getattr(args, dest))]
        outputs(out, sum(OUTPUTS.values(), ()), sum((OUTPUTS[dest] for dest in asked), ()))
        eq.save(out)
        print(eq.summary())
        fmap.write_csv(out / "field.csv")
        fmap.plot(targets=targets, path=out / "field.png")
        print(f"map: {fmap.summary()}")
        if gmap is not None:
            gmap.write_csv(out / "gamma.csv")
            gmap.plot(targets=targets, path=out / "gamma.png")
            print(gmap.summary())
        if basin is not None:
            basin.write_csv(out / "basin.csv")
            basin.plot(path=out / "basin.png")
            print(basin.summary())
    print(f"wrote {out}")
    return 0


def field_chain(args: argparse.Namespace, the_plant) -> int:
    """``musculo field`` on a chain model: the feed-forward's design, rest posture and stiffness."""
    from ..mujoco.chain_field import chain_field
    from ..mujoco.chain_map import chain_field_map, chain_target_map
    from .run import chain_scenario

    for dest in ("gamma_range", "basin"):
        if given(args, dest):
            raise UsageError(f"{flag_of(args, dest)}: drawn for planar arms; a chain maps --map-joints")
    if given(args, "grid") and args.map_joints is None and args.map_plane is None:
        raise UsageError("--grid: a chain's map needs --map-joints J1,J2 or --map-plane A1,A2")
    if args.map_joints is not None and args.map_plane is not None:
        raise UsageError("--map-plane: give --map-joints or --map-plane, not both")
    scenario = chain_scenario(args.scenario, the_plant)
    out = out_folder(args, "field", scenario.name, *the_plant.label())
    say = progress(args, "field")
    with claimed(out, folder=True):
        # everything is computed before anything is written: a refused input leaves no file
        result = chain_field(the_plant.chain, scenario)
        fmap = None

        def every(done, n):
            return say(f"{done}/{n} targets") if done % max(1, n // 10) == 0 else None

        if args.map_plane is not None:
            total = args.grid * args.grid
            say(f"map: the feed-forward at {total} end-point targets of the {''.join(args.map_plane)} plane")
            fmap = chain_target_map(
                the_plant.chain, scenario, axes=args.map_plane, grid=args.grid, progress=every
            )
        if args.map_joints is not None:
            total = args.grid * args.grid
            say(f"map: the feed-forward at {total} targets of {args.map_joints[0]} x {args.map_joints[1]}")
            fmap = chain_field_map(
                the_plant.chain,
                scenario,
                joints=args.map_joints,
                grid=args.grid,
                progress=every,
            )
        result.save(out)
        result.plot(path=out / "field.png")
        if fmap is not None:
            fmap.save(out)
            fmap.plot(path=out / "field_map.png")
    print(result.summary())
    if fmap is not None:
        print(fmap.summary())
    print(f"wrote {out}")
    return 0
