"""The ``musculo`` command line.

Subcommands::

    musculo run SCENARIO [--controller KIND] [--out DIR] [--plant builtin|mujoco]
                [--model MJCF] [--end-site NAME] [--plot]
    musculo reproduce [--out DIR] [--tune]
    musculo scenarios
    musculo export-mjcf SCENARIO -o arm.xml
    musculo sweep SCENARIO (--study NAME | --grid KEY=VALUES ...) [--controller KIND]
                [--out FILE] [--plot] [--chunk N] [--workers N] [--backend numba|dask]
    musculo animate SCENARIO [--controller KIND ...] [-o FILE.gif] [--fps N] [--speed X]
    musculo tune SCENARIO (--settling-time S | --match feedforward) [--controller KIND] [--out DIR]
                [--seed N] [--budget EVALS] [--full] [--tolerance M] [--quiet]

SCENARIO is a registered name (``musculo scenarios`` lists them) or a TOML
file. Each subcommand is one ``_add_<name>`` function that builds its parser
and names the function that runs it; :data:`SUBCOMMANDS` lists them, so a new
subcommand is one function and one entry there.

Bad input (a TOML error, an unknown scenario, a missing file) ends with exit
status 2 and one line ``musculo: error: <message>`` on standard error.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from .config.controller import KINDS
from .errors import MusculoError
from .version import __version__

__all__ = ["SUBCOMMANDS", "build_parser", "main"]

PROG = "musculo"
MUJOCO_MISSING = 'mujoco is not installed: pip install "musculo[mujoco]"'
#: Errors of the user's making: reported in one line, exit status 2.
USER_ERRORS = (MusculoError, OSError)


class UsageError(Exception):
    """A problem with the command's input; the message is shown as is."""


def _fail(message: str) -> int:
    first = str(message).strip().splitlines()[0] if str(message).strip() else "unknown error"
    print(f"{PROG}: error: {first}", file=sys.stderr)
    return 2


def _require_mujoco() -> None:
    try:
        import mujoco  # noqa: F401
    except ImportError:
        raise UsageError(MUJOCO_MISSING) from None


# --------------------------------------------------------------------------
# the parsers
# --------------------------------------------------------------------------


def _command(sub, name: str, *, help: str, description: str, scenario: bool = True):
    """A subcommand's parser; with ``scenario`` its first argument is SCENARIO."""
    p = sub.add_parser(name, help=help, description=description)
    if scenario:
        p.add_argument("scenario", metavar="SCENARIO", help="a registered name or a TOML file")
    return p


# --------------------------------------------------------------------------
# run
# --------------------------------------------------------------------------


def _add_run(sub) -> None:
    p = _command(
        sub,
        "run",
        help="simulate one scenario with one controller",
        description="Simulate SCENARIO and write DIR/trajectory.csv and DIR/metrics.json.",
    )
    p.add_argument(
        "--controller",
        choices=KINDS,
        help="controller kind (default: the scenario's first controller)",
    )
    p.add_argument(
        "--out", metavar="DIR", type=Path, help="output directory (default: out/SCENARIO-CONTROLLER)"
    )
    p.add_argument("--plant", choices=("builtin", "mujoco"), default="builtin", help="plant to integrate")
    p.add_argument("--model", metavar="MJCF", help="with --plant mujoco: your own MJCF model file")
    p.add_argument("--end-site", metavar="NAME", help="with --model: the name of the end-point site")
    p.add_argument("--plot", action="store_true", help="also write DIR/trajectory.png")
    p.set_defaults(func=_cmd_run)


def _cmd_run(args: argparse.Namespace) -> int:
    from .config.load import load_scenario
    from .run import simulate

    scenario = load_scenario(args.scenario)
    controller = scenario.controller(args.controller)
    if args.plant == "mujoco":
        _require_mujoco()
        if args.model is not None and not Path(args.model).is_file():
            raise UsageError(f"--model: file {args.model!r} does not exist")
    elif args.model is not None or args.end_site is not None:
        raise UsageError("--model and --end-site need --plant mujoco")
    result = simulate(scenario, controller.kind, plant=args.plant, model=args.model, end_site=args.end_site)
    out = args.out if args.out is not None else Path("out") / f"{scenario.name}-{controller.kind}"
    result.save(out)
    if args.plot:
        result.plot(path=out / "trajectory.png")
    print(result.summary())
    print(f"wrote {out}")
    return 0


# --------------------------------------------------------------------------
# reproduce
# --------------------------------------------------------------------------


def _add_reproduce(sub) -> None:
    p = sub.add_parser(
        "reproduce",
        help="run the paper's scenarios, write Fig. 3-14, metrics and report.md",
        description="Reproduce the paper: every scenario with both controllers, the figures, "
        "a metrics table and a report judging the paper's claims.",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        type=Path,
        default=Path("reproduction"),
        help="output directory (default: reproduction)",
    )
    p.add_argument(
        "--tune",
        action="store_true",
        help="search the tuned swing-down's gains again instead of taking the registered ones",
    )
    p.set_defaults(func=_cmd_reproduce)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .paper.reproduce import reproduce

    print(reproduce(args.out, tune=args.tune))
    return 0


# --------------------------------------------------------------------------
# scenarios
# --------------------------------------------------------------------------


def _add_scenarios(sub) -> None:
    p = sub.add_parser("scenarios", help="list the registered scenarios")
    p.set_defaults(func=_cmd_scenarios)


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from .config.registry import REGISTRY

    for name, factory in REGISTRY.items():
        s = factory()
        print(name)
        if s.description:
            print(f"    {s.description}")
        print(f"    controllers: {', '.join(s.controller_kinds)}")
        print(f"    x0 = {list(s.task.x0)} m, x_d = {list(s.task.xd)} m, {s.task.duration:g} s")
    return 0


# --------------------------------------------------------------------------
# export-mjcf
# --------------------------------------------------------------------------


def _add_export_mjcf(sub) -> None:
    p = _command(
        sub,
        "export-mjcf",
        help="write a scenario's arm and muscles as a MuJoCo MJCF file",
        description="Write SCENARIO's arm (links, joints, six tendons as site-to-site lines) as MJCF.",
    )
    p.add_argument("-o", "--output", metavar="FILE", type=Path, required=True, help="MJCF file to write")
    p.set_defaults(func=_cmd_export_mjcf)


def _cmd_export_mjcf(args: argparse.Namespace) -> int:
    from .config.load import load_scenario

    scenario = load_scenario(args.scenario)
    try:
        from .mujoco.mjcf import export_mjcf
    except ImportError as exc:
        if getattr(exc, "name", None) == "mujoco":
            raise UsageError(MUJOCO_MISSING) from None
        raise
    if args.output.parent and not args.output.parent.is_dir():
        raise UsageError(f"-o: directory {str(args.output.parent)!r} does not exist")
    export_mjcf(scenario, args.output)
    print(f"wrote {args.output}")
    return 0


# --------------------------------------------------------------------------
# sweep
# --------------------------------------------------------------------------


def _add_sweep(sub) -> None:
    from .sweep.grid import STUDIES

    p = _command(
        sub,
        "sweep",
        help="robustness sweep: many runs over parameter errors or delays",
        description="Run SCENARIO over a grid of overrides on all cores and append the metrics of each "
        "run to FILE (CSV, or JSON lines for .jsonl) chunk by chunk; running it again resumes.",
    )
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--study", choices=tuple(STUDIES), help="a named study")
    what.add_argument(
        "--grid",
        metavar="KEY=VALUES",
        action="append",
        help="a swept key and its values: 0,0.1,0.2 or START:STOP:STEP or [a,b],[c,d] pairs; "
        "repeat for a cartesian product (e.g. --grid controller.delay=0:0.6:0.05)",
    )
    p.add_argument(
        "--controller",
        choices=KINDS,
        default="proposed",
        help="controller kind",
    )
    p.add_argument(
        "--out", metavar="FILE", type=Path, help="results file (default: out/sweep-SCENARIO-STUDY.csv)"
    )
    p.add_argument(
        "--plot", action="store_true", help="also write FILE.png: final error over the swept columns"
    )
    p.add_argument("--chunk", type=int, default=128, metavar="N", help="runs per chunk written at once")
    p.add_argument("--workers", type=int, metavar="N", help="threads (default: all cores)")
    p.add_argument("--backend", choices=("numba", "dask"), default="numba", help="how chunks are run")
    p.add_argument("--quiet", action="store_true", help="no progress lines on standard error")
    p.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args: argparse.Namespace) -> int:
    import json

    from .config.load import load_scenario
    from .figures.sweep import plot_sweep
    from .sweep.grid import expand_grid, parse_grid_option, study
    from .sweep.runner import run_sweep

    scenario = load_scenario(args.scenario)
    if args.study is not None:
        grid, tag = study(args.study, scenario), args.study
    else:
        pairs = [parse_grid_option(text) for text in args.grid]
        keys = [k for k, _ in pairs]
        if len(set(keys)) != len(keys):
            raise UsageError(f"--grid: a key is given twice in {keys}")
        grid, tag = expand_grid(dict(pairs)), "grid"
    out = args.out if args.out is not None else Path("out") / f"sweep-{scenario.name}-{tag}.csv"
    if args.plot and not grid.axes:
        raise UsageError("--plot: the grid has no numeric swept column to plot against")
    rows = run_sweep(
        scenario,
        grid,
        args.controller,
        out=out,
        chunk=args.chunk,
        progress=not args.quiet,
        backend=args.backend,
        workers=args.workers,
    )
    diverged = sum(bool(r["diverged"]) for r in rows)
    print(f"wrote {out} ({len(rows)} runs, {diverged} diverged)")
    if args.plot:
        png = out.with_suffix(".png")

        # columns that vary at fixed swept values: one curve each
        def varies(c):
            seen = {}
            for r in rows:
                seen.setdefault(tuple(r[a] for a in grid.axes), set()).add(json.dumps(r.get(c)))
            return any(len(v) > 1 for v in seen.values())

        varying = [c for c in grid.columns if c not in grid.axes and varies(c)]
        plot_sweep(rows, grid.axes, path=png, title=f"{scenario.name} / {args.controller}: {tag}", by=varying)
        print(f"wrote {png}")
    return 0


# --------------------------------------------------------------------------
# animate
# --------------------------------------------------------------------------


def _add_animate(sub) -> None:
    p = _command(
        sub,
        "animate",
        help="animate the arm and its muscles (GIF)",
        description="Simulate SCENARIO with one or more controllers and write an animation of the "
        "arm, its muscles coloured by tension, and the target.",
    )
    p.add_argument(
        "--controller",
        action="append",
        choices=KINDS,
        help="controller kind; repeat to overlay (default: proposed and feed-forward, "
        "or the scenario's first controller)",
    )
    p.add_argument("-o", "--output", type=Path, help="output .gif or .mp4 (default: out/SCENARIO.gif)")
    p.add_argument("--fps", type=int, default=20, help="frames per second (default 20)")
    p.add_argument("--speed", type=float, default=1.0, help="simulated seconds per second (default 1)")
    p.set_defaults(func=_cmd_animate)


def _cmd_animate(args: argparse.Namespace) -> int:
    from .config.load import load_scenario
    from .figures.animation import animate
    from .run import simulate

    scenario = load_scenario(args.scenario)
    kinds = (
        args.controller
        or [k for k in ("proposed", "feedforward") if k in scenario.controller_kinds]
        or [scenario.controller().kind]
    )
    results = [simulate(scenario, scenario.controller(k).kind) for k in kinds]
    out = args.output if args.output is not None else Path("out") / f"{scenario.name}.gif"

    def progress(done: int, total: int) -> None:
        if done == total or done % 50 == 0:
            print(f"frame {done}/{total}", file=sys.stderr)

    animate(results, out, fps=args.fps, speed=args.speed, progress=progress)
    print(f"wrote {out}")
    return 0


# --------------------------------------------------------------------------
# tune
# --------------------------------------------------------------------------


def _add_tune(sub) -> None:
    from .analysis.tune import MATCHES

    p = _command(
        sub,
        "tune",
        help="choose gains for a given 5 % settling time with the least peak tension",
        description="Search gamma, Kp, Kv and Ki of SCENARIO's controller (CMA-ES, runs in parallel) so "
        "that the 5 % settling time to x_d is S within 2 %, the final error is under the tolerance, "
        "and the peak tension is least; write DIR/tuned.toml and DIR/tuning.json. Exit status 2 when "
        "no gains in the search box meet the criteria.",
    )
    target = p.add_mutually_exclusive_group(required=True)
    target.add_argument("--settling-time", type=float, metavar="S", help="target 5 %% settling time, s")
    target.add_argument(
        "--match",
        choices=MATCHES,
        help="take the target from this controller's settling time to its own end point",
    )
    p.add_argument("--controller", choices=KINDS, default="proposed", help="controller kind to tune")
    p.add_argument("--out", metavar="DIR", type=Path, help="output directory (default: out/tune-SCENARIO)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the search (default 0)")
    p.add_argument("--budget", type=int, default=1500, metavar="EVALS", help="most runs (default 1500)")
    p.add_argument("--full", action="store_true", help="separate x and y entries of Kp, Kv, Ki")
    p.add_argument(
        "--tolerance", type=float, default=0.002, metavar="M", help="largest final error, m (default 0.002)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines on standard error")
    p.set_defaults(func=_cmd_tune)


def _cmd_tune(args: argparse.Namespace) -> int:
    from .analysis.tune import tune

    def progress(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    tuning = tune(
        args.scenario,
        args.settling_time,
        match=args.match,
        controller=args.controller,
        full=args.full,
        tolerance=args.tolerance,
        seed=args.seed,
        budget=args.budget,
        progress=None if args.quiet else progress,
    )
    source = Path(args.scenario).stem if args.scenario.lower().endswith(".toml") else args.scenario
    out = args.out if args.out is not None else Path("out") / f"tune-{source}"
    toml, data = tuning.save(out)
    c = tuning.controller
    print(
        f"{c.kind}: gamma = {c.gamma:.4g} N, Kp = {c.kp[0]:.4g}/{c.kp[1]:.4g} N/m, "
        f"Kv = {c.kv[0]:.4g}/{c.kv[1]:.4g} N s/m, Ki = {c.ki[0]:.4g}/{c.ki[1]:.4g} N/(m s)"
    )
    print(
        f"settling {tuning.settling_time_s:.3f} s (target {tuning.target_s:.3f} s), final error "
        f"{tuning.final_error_m * 1e3:.2f} mm, peak tension {tuning.peak_force_N:.1f} N, "
        f"{tuning.evaluations} runs in {tuning.wall_time_s:.1f} s"
    )
    print(f"wrote {toml} and {data}")
    return 0


# --------------------------------------------------------------------------
# the parser
# --------------------------------------------------------------------------

#: One function per subcommand, each adding its parser to the subparsers.
SUBCOMMANDS: tuple[Callable, ...] = (
    _add_run,
    _add_reproduce,
    _add_scenarios,
    _add_export_mjcf,
    _add_sweep,
    _add_animate,
    _add_tune,
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand of :data:`SUBCOMMANDS`."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Set-point control of a musculoskeletal arm under gravity.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for add in SUBCOMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status (0 ok, 2 bad input).

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name; default ``sys.argv[1:]``.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage errors (2), --help and --version (0)
        return exc.code if isinstance(exc.code, int) else 2
    try:
        return args.func(args)
    except BrokenPipeError:  # output piped into e.g. `head`: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except UsageError as exc:
        return _fail(str(exc))
    except USER_ERRORS as exc:
        if isinstance(exc, OSError) and exc.filename is not None:
            return _fail(f"{exc.strerror}: {exc.filename}")
        return _fail(str(exc))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
