"""``musculo stability``: exact local stability of the sampled, delayed loop; its margin and charts."""

from __future__ import annotations

import argparse

from ..config.ranges import FORMS
from ..errors import MusculoError
from .outputs import claimed, keeps, outputs
from .parsing import UsageError, flag_of, given, needs, number, option, switch
from .shared import add_controller, add_out, add_plant, out_folder, plant

#: What ``stability`` writes into its folder, by the option that asks for it (None: always).
OUTPUTS = {None: ("stability.json",), "plot": ("stability.png",), "chart": ("chart.csv", "chart.png")}


NAME = "stability"
HELP = "exact local stability of the sampled, delayed loop: decay time, delay margin, charts"
DESCRIPTION = (
    "Find SCENARIO's closed-loop equilibrium (the integral at its steady value), "
    "linearise one control period of the same equations the simulation integrates, and read the "
    "eigenvalues of the map over the state, the D delayed samples and the integral: stable or not, "
    "the decay time -Ts / ln rho, the dominant modes, the limits acting there. With --plant mujoco "
    "the period map is mj_step over the substeps (the scenario's arm exported, or --model in its own "
    "plane of motion). A chain model (SPEC sec. 13) with a chain scenario file: the loop of the chain "
    "run, MuJoCo's state, the integral and the delay line; its spectral radius and dominant modes. "
    "Writes DIR/stability.json."
)


def add(p) -> None:
    """The options of ``musculo stability``."""
    from ..config.bounds import MAX_CHART_AXIS
    from ..config.bounds import MAX_DELAY_S as DEFAULT_MAX_DELAY_S

    add_controller(p, shown="the scenario's first controller")
    add_out(p, what="output folder", shown="out/stability-SCENARIO-KIND, plus -PLANT for another plant")
    add_plant(p, what=" and linearise")
    switch(
        p,
        "--delay-margin",
        help="also find the largest delay (whole samples) at which the equilibrium is stable, and "
        "whether stability returns at longer delays",
    )
    positive = number(above=0.0)
    option(
        p,
        "--max-delay",
        type=positive,
        default=DEFAULT_MAX_DELAY_S,
        metavar="S",
        help="with --delay-margin: the longest delay searched, s",
    )
    option(
        p,
        "--chart",
        metavar="KEY=VALUES",
        action="append",
        help=f"a chart axis: the values of one override, {FORMS}, at most {MAX_CHART_AXIS}; "
        "give two (e.g. --chart controller.delay=0..0.6/13 --chart controller.gamma=80..200+10; a pair such "
        "as controller.kp gets the value in both); writes DIR/chart.csv and DIR/chart.png",
        shown="no chart",
    )
    option(
        p,
        "--time-limit",
        type=positive,
        metavar="S",
        help="with --chart: refuse a chart whose first rows or points, timed, predict more than S seconds "
        "(without it a chart runs to the end, saying on standard error how far it is and how long is left)",
        shown="no limit",
    )
    switch(p, "--plot", help="also write DIR/stability.png: the dominant eigenvalues")


def chart_axes(args: argparse.Namespace) -> list[tuple[str, list[float]]]:
    """The two ``--chart`` axes as (key, values), in the grammar of :mod:`musculo.config.ranges`."""
    from ..analysis.stability import MAX_CHART_AXIS
    from ..config.ranges import parse_axis

    if args.chart is None:
        return []
    if len(args.chart) != 2:
        raise UsageError(f"--chart: give exactly two axes (X and Y), got {len(args.chart)}")
    axes = [parse_axis(text, "--chart", limit=MAX_CHART_AXIS, old="count") for text in args.chart]
    if axes[0][0] == axes[1][0]:
        raise UsageError(f"--chart: both axes override {axes[0][0]!r}; give two different keys")
    return axes


def execute(args: argparse.Namespace) -> int:
    from ..analysis.stability import check_chart, stability, stability_chart
    from ..config.load import load_scenario
    from ..sweep.progress import StderrProgress

    needs(args, "max_delay", without="delay_margin")
    needs(args, "time_limit", without="chart")
    the_plant = plant(args)
    if the_plant.is_chain:
        return stability_chain(args, the_plant)
    scenario = load_scenario(args.scenario)
    controller = scenario.controller(args.controller)
    axes = chart_axes(args)
    if axes:
        axes = check_chart(scenario, controller.kind, *axes)
    out = out_folder(args, "stability", scenario.name, controller.kind, *the_plant.label())
    with claimed(out, folder=True):
        try:
            result = stability(
                scenario, controller.kind, margin=args.delay_margin, max_delay=args.max_delay, plant=the_plant
            )
            chart = (
                stability_chart(
                    scenario,
                    controller.kind,
                    x=axes[0],
                    y=axes[1],
                    time_limit=args.time_limit,
                    plant=the_plant,
                    progress=None if args.quiet else StderrProgress("stability chart", unit="points"),
                )
                if axes
                else None
            )
        except MusculoError as exc:
            flag = {"max_delay": "--max-delay", "time_limit": "--time-limit"}.get(exc.field)
            raise (exc.at(flag) if flag else exc) from None
        # everything is computed before anything is written
        keeps(args, f"{out} may hold part of this command's files; run the same command again")
        out.mkdir(parents=True, exist_ok=True)
        asked = [None, *(dest for dest in ("plot", "chart") if getattr(args, dest))]
        outputs(out, sum(OUTPUTS.values(), ()), sum((OUTPUTS[dest] for dest in asked), ()))
        result.save(out)
        if args.plot:
            result.plot(path=out / "stability.png")
        print(result.summary())
        if chart is not None:
            chart.save(out)
            chart.plot(path=out / "chart.png")
            print(chart.summary())
    print(f"wrote {out}")
    return 0


def stability_chain(args: argparse.Namespace, the_plant) -> int:
    """``musculo stability`` on a chain model: the chain loop's equilibrium, spectral radius and modes."""
    import dataclasses

    from ..mujoco.chain_stability import chain_stability
    from .run import chain_scenario

    for dest in ("delay_margin", "max_delay", "chart", "time_limit"):
        if given(args, dest):
            raise UsageError(f"{flag_of(args, dest)}: for planar arms; not for a chain")
    scenario = chain_scenario(args.scenario, the_plant)
    if args.controller is not None:
        scenario = dataclasses.replace(
            scenario, controller=dataclasses.replace(scenario.controller, kind=args.controller)
        )
    out = out_folder(args, "stability", scenario.name, scenario.controller.kind, *the_plant.label())
    with claimed(out, folder=True):
        result = chain_stability(the_plant.chain, scenario)
        # everything is computed before anything is written
        keeps(args, f"{out} may hold part of this command's files; run the same command again")
        out.mkdir(parents=True, exist_ok=True)
        outputs(out, sum(OUTPUTS.values(), ()), OUTPUTS[None] + (OUTPUTS["plot"] if args.plot else ()))
        result.save(out)
        if args.plot:
            result.plot(path=out / "stability.png")
    print(result.summary())
    print(f"wrote {out}")
    return 0
