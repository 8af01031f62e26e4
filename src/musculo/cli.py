"""The ``musculo`` command line.

Subcommands::

    musculo run SCENARIO [--controller KIND] [--out DIR] [--plant builtin|mujoco]
                [--model MJCF] [--end-site NAME] [--allow-horizontal] [--plot]
                [--check [--tolerance M]]
    musculo reproduce [--out DIR] [--tune]
    musculo scenarios
    musculo export-mjcf SCENARIO -o arm.xml
    musculo sweep SCENARIO (--study NAME | --grid KEY=VALUES ...) [--controller KIND]
                [--out FILE] [--plot] [--chunk N] [--workers N] [--backend numba|dask]
                [--scheduler tcp://HOST:PORT]
    musculo animate SCENARIO [--controller KIND ...] [-o FILE.gif] [--fps N] [--speed X]
    musculo field SCENARIO [--controller feedforward|proposed] [--grid N] [--out DIR]
                [--gamma-range LO,HI] [--basin] [--basin-grid N] [--basin-duration S]
    musculo atlas SCENARIO --error-rates 0,0.1,... --samples N [--seed S] [--controller K1,K2]
                [--delays T1,T2] [--tolerance M] [--settle-by T] [--kinematics] [--out DIR]
                [--scheduler tcp://HOST:PORT]
    musculo tune SCENARIO (--settling-time S | --match feedforward) [--controller KIND] [--out DIR]
                [--seed N] [--budget EVALS] [--full] [--tolerance M] [--quiet]

SCENARIO is a registered name (``musculo scenarios`` lists them) or a TOML
file. Each subcommand is one ``_add_<name>`` function that builds its parser
and names the function that runs it; :data:`SUBCOMMANDS` lists them, so a new
subcommand is one function and one entry there.

Exit status: 0 done (a run that diverged says so, and still exits 0);
1 ``run --check`` found the run diverged or off target; 2 bad input (a TOML
error, an unknown scenario, a missing file, a set-up that cannot mean
anything), with one line ``musculo: error: <message>`` on standard error. A
set-up musculo runs but doubts is one line ``musculo: warning: <message>``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

from .config.controller import KINDS
from .errors import MusculoError, MusculoWarning
from .files import safe_stem
from .version import __version__

__all__ = ["SUBCOMMANDS", "build_parser", "main"]

PROG = "musculo"
MUJOCO_MISSING = 'mujoco is not installed: pip install "musculo[mujoco]"'
#: Errors of the user's making: reported in one line, exit status 2.
USER_ERRORS = (MusculoError, OSError)


class UsageError(Exception):
    """A problem with the command's input; the message is shown as is."""


#: Exit status of ``run --check`` when the run diverged or missed the tolerance.
CHECK_FAILED = 1
#: The default ``--tolerance``: steady-state error allowed by ``run --check``, m.
DEFAULT_TOLERANCE = 0.005
#: Distinct warnings printed per command; the rest are counted.
MAX_WARNINGS = 5


def _fail(message: str) -> int:
    line = " ".join(str(message).split()) or "unknown error"  # one line, whatever the message
    print(f"{PROG}: error: {line}", file=sys.stderr)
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
    p.add_argument(
        "--allow-horizontal",
        action="store_true",
        help="with --model: run it even if its gravity is not in the plane of its hinges",
    )
    p.add_argument("--plot", action="store_true", help="also write DIR/trajectory.png")
    p.add_argument(
        "--check",
        action="store_true",
        help="exit 1 if the run diverged or its steady-state error exceeds --tolerance",
    )
    p.add_argument(
        "--tolerance",
        metavar="M",
        type=float,
        default=DEFAULT_TOLERANCE,
        help=f"with --check: allowed steady-state error in m (default {DEFAULT_TOLERANCE})",
    )
    p.set_defaults(func=_cmd_run)


def _cmd_run(args: argparse.Namespace) -> int:
    from .config.load import load_scenario
    from .run import simulate

    if not (math.isfinite(args.tolerance) and args.tolerance > 0):
        raise UsageError(f"--tolerance: must be a finite number of m > 0, got {args.tolerance!r}")
    scenario = load_scenario(args.scenario)
    controller = scenario.controller(args.controller)
    if args.plant == "mujoco":
        _require_mujoco()
        if args.model is not None and Path(args.model).is_dir():
            raise UsageError(f"--model: {args.model!r} is a folder, not an MJCF file")
        if args.model is not None and not Path(args.model).is_file():
            raise UsageError(f"--model: file {args.model!r} does not exist")
    elif args.model is not None or args.end_site is not None:
        raise UsageError("--model and --end-site need --plant mujoco")
    if args.allow_horizontal and args.model is None:
        raise UsageError("--allow-horizontal needs --plant mujoco --model FILE")
    result = simulate(
        scenario,
        controller.kind,
        plant=args.plant,
        model=args.model,
        end_site=args.end_site,
        allow_horizontal=args.allow_horizontal,
    )
    # the name is a label: made safe, it always names a folder inside out/
    out = args.out if args.out is not None else Path("out") / f"{safe_stem(scenario.name)}-{controller.kind}"
    result.save(out)
    if args.plot:
        result.plot(path=out / "trajectory.png")
    print(result.summary())
    print(f"wrote {out}")
    if args.check:
        return _check(result, args.tolerance)
    return 0


def _check(result, tolerance: float) -> int:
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
        "run to FILE (CSV, JSON lines for .jsonl, Parquet for .parquet) chunk by chunk; running it again "
        "resumes.",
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
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="run the chunks on a running dask cluster, tcp://HOST:PORT"
    )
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
    out = args.out if args.out is not None else Path("out") / f"sweep-{safe_stem(scenario.name)}-{tag}.csv"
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
        scheduler=args.scheduler,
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
    from .figures.animation import animate, check_output
    from .run import simulate

    scenario = load_scenario(args.scenario)
    out = args.output if args.output is not None else Path("out") / f"{safe_stem(scenario.name)}.gif"
    # before anything is simulated or drawn: a named file's folder must exist
    check_output(out, create=args.output is None)
    kinds = (
        args.controller
        or [k for k in ("proposed", "feedforward") if k in scenario.controller_kinds]
        or [scenario.controller().kind]
    )
    results = [simulate(scenario, scenario.controller(k).kind) for k in kinds]

    def progress(done: int, total: int) -> None:
        if done == total or done % 50 == 0:
            print(f"frame {done}/{total}", file=sys.stderr)

    animate(results, out, fps=args.fps, speed=args.speed, progress=progress)
    print(f"wrote {out}")
    return 0


# --------------------------------------------------------------------------
# field
# --------------------------------------------------------------------------


def _gamma_range(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise UsageError(f"--gamma-range: expected LO,HI in N (e.g. 50,300), got {text!r}") from None
    return lo, hi


def _add_field(sub) -> None:
    p = _command(
        sub,
        "field",
        help="where the feed-forward alone holds the arm: equilibrium, stiffness, workspace map",
        description="The static equilibrium of SCENARIO's feed-forward for its target "
        "(DIR/equilibrium.json), and a map over an N x N grid of targets of the offset, stiffness "
        "and stability (DIR/field.csv, DIR/field.png); optionally the smallest stable gamma per "
        "target and the basin of initial postures that come to rest at the equilibrium.",
    )
    p.add_argument(
        "--controller",
        choices=KINDS,
        default="feedforward",
        help="whose feed-forward: the feed-forward controller or the proposed one's (its gamma); "
        "the feedback controller has none",
    )
    p.add_argument(
        "--grid", type=int, default=50, metavar="N", help="targets per axis of the map (default 50)"
    )
    p.add_argument("--out", metavar="DIR", type=Path, help="output directory (default: out/field-SCENARIO)")
    p.add_argument(
        "--gamma-range",
        metavar="LO,HI",
        help="also map the smallest gamma in [LO, HI] N with a stable equilibrium (DIR/gamma.csv, gamma.png)",
    )
    p.add_argument(
        "--basin",
        action="store_true",
        help="also map the initial postures from which the feed-forward alone comes to rest at the "
        "equilibrium (DIR/basin.csv, basin.png)",
    )
    p.add_argument("--basin-grid", type=int, default=40, metavar="N", help="postures per axis (default 40)")
    p.add_argument(
        "--basin-duration", type=float, default=5.0, metavar="S", help="seconds per basin run (default 5)"
    )
    p.set_defaults(func=_cmd_field)


def _cmd_field(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from .analysis.equilibrium import equilibrium, feedforward_part
    from .analysis.field import _check_grid, basin_map, field_map, gamma_map
    from .config.load import load_scenario
    from .config.registry import PAPER_SCENARIOS
    from .figures.field import plot_basin, plot_field, plot_gamma
    from .files import write_text

    scenario = load_scenario(args.scenario)
    feedforward_part(scenario.controller(args.controller))
    _check_grid(args.grid, "--grid")
    if args.basin:
        _check_grid(args.basin_grid, "--basin-grid")
    gamma_range = _gamma_range(args.gamma_range) if args.gamma_range is not None else None
    out = args.out if args.out is not None else Path("out") / f"field-{scenario.name}"
    out.mkdir(parents=True, exist_ok=True)
    eq = equilibrium(scenario, args.controller)
    write_text(out / "equilibrium.json", json.dumps(eq.to_dict(), indent=2) + "\n")
    print(eq.summary())
    targets: dict[str, tuple[float, float]] = {}  # the paper's targets and this one, each point once
    for name, xd in [(n, load_scenario(n).task.xd) for n in PAPER_SCENARIOS] + [
        (scenario.name, scenario.task.xd)
    ]:
        if xd not in targets.values():
            targets[name] = xd
    fmap = field_map(scenario, args.controller, grid=args.grid)
    fmap.write_csv(out / "field.csv")
    plot_field(fmap, reach=scenario.arm.reach, targets=targets, path=out / "field.png")
    print(
        f"map: {int(fmap.stable.sum())} of {len(fmap.xd)} targets stable, "
        f"{int((fmap.found & ~fmap.stable).sum())} unstable, {int((~fmap.found).sum())} without equilibrium"
    )
    if gamma_range is not None:
        try:
            gmap = gamma_map(scenario, args.controller, grid=args.grid, gamma_range=gamma_range)
        except MusculoError as exc:
            raise (exc.at("--gamma-range") if exc.field == "gamma_range" else exc) from None
        gmap.write_csv(out / "gamma.csv")
        plot_gamma(gmap, reach=scenario.arm.reach, targets=targets, path=out / "gamma.png")
        stable = int((~np.isnan(gmap.gamma_min)).sum())
        print(f"gamma map: {stable} of {len(gmap.xd)} targets stable for some gamma in the range")
    if args.basin:
        try:
            basin = basin_map(scenario, args.controller, grid=args.basin_grid, duration=args.basin_duration)
        except MusculoError as exc:
            raise (exc.at("--basin-duration") if exc.field == "duration" else exc) from None
        lines = ["theta1_rad,theta2_rad,final_distance_m,at_rest,diverged"]
        for i, t2 in enumerate(basin.theta2):
            for j, t1 in enumerate(basin.theta1):
                d = basin.final_distance_m[i, j]
                lines.append(
                    f"{t1!r},{t2!r},{'' if np.isnan(d) else repr(float(d))},"
                    f"{bool(basin.at_rest[i, j])},{bool(basin.diverged[i, j])}"
                )
        write_text(out / "basin.csv", "\n".join(lines) + "\n")
        plot_basin(basin, path=out / "basin.png")
        print(f"basin: {100 * basin.fraction:.1f} % of the initial postures come to rest at theta_e")
    print(f"wrote {out}")
    return 0


# --------------------------------------------------------------------------
# atlas
# --------------------------------------------------------------------------


def _numbers(option: str, text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UsageError(f"{option}: expected numbers separated by commas, got {text!r}") from None
    if not values:
        raise UsageError(f"{option}: expected at least one number")
    return values


def _add_atlas(sub) -> None:
    p = _command(
        sub,
        "atlas",
        help="permissible estimation errors: random draws of every estimate, success rates",
        description="For each error rate e, draw every parameter the controller estimates as the true "
        "value times (1 + u), u uniform in [-e, e], run each draw with each controller (and delay), "
        "and write DIR/runs.parquet, DIR/summary.csv (success rates, error quantiles, the permissible "
        "error rate: the largest with >= 95 %% success) and DIR/atlas.png. Running it again resumes.",
    )
    p.add_argument("--error-rates", required=True, metavar="E1,E2,...", help="error rates, 0.1 = 10 %%")
    p.add_argument("--samples", required=True, type=int, metavar="N", help="draws per error rate")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the draws (default 0)")
    p.add_argument(
        "--controller",
        default="proposed,feedforward",
        metavar="K1,K2",
        help="controller kinds, comma-separated (default proposed,feedforward)",
    )
    p.add_argument("--delays", metavar="T1,T2", help="camera delays in s (default each controller's own)")
    p.add_argument("--tolerance", type=float, default=0.005, metavar="M", help="steady-state error, m")
    p.add_argument("--settle-by", type=float, metavar="T", help="a run must settle (5 %%) by T s")
    p.add_argument(
        "--kinematics", action="store_true", help="also draw the link lengths and muscle site offsets"
    )
    p.add_argument(
        "--noise-seeds",
        type=int,
        default=1,
        metavar="N",
        help="run each set-up with N noise seeds (a scenario with camera or muscle noise; default 1)",
    )
    p.add_argument("--out", metavar="DIR", type=Path, help="output folder (default: out/atlas-SCENARIO)")
    p.add_argument("--chunk", type=int, default=256, metavar="N", help="runs per chunk (one part file)")
    p.add_argument("--workers", type=int, metavar="N", help="local threads (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a running dask scheduler, tcp://HOST:PORT")
    p.add_argument("--quiet", action="store_true", help="no progress lines on standard error")
    p.set_defaults(func=_cmd_atlas)


def _cmd_atlas(args: argparse.Namespace) -> int:
    from .config.load import load_scenario
    from .figures.atlas import plot_atlas
    from .sweep.atlas import run_atlas

    scenario = load_scenario(args.scenario)
    kinds = [k.strip() for k in args.controller.split(",") if k.strip()]
    for k in kinds:
        if k not in KINDS:
            raise UsageError(f"--controller: unknown kind {k!r}; kinds: {', '.join(KINDS)}")
    out = args.out if args.out is not None else Path("out") / f"atlas-{scenario.name}"
    atlas = run_atlas(
        scenario,
        error_rates=_numbers("--error-rates", args.error_rates),
        samples=args.samples,
        out=out,
        seed=args.seed,
        controllers=kinds,
        delays=None if args.delays is None else _numbers("--delays", args.delays),
        tolerance=args.tolerance,
        settle_by=args.settle_by,
        kinematics=args.kinematics,
        noise_seeds=args.noise_seeds,
        chunk=args.chunk,
        scheduler=args.scheduler,
        workers=args.workers,
        progress=not args.quiet,
    )
    plot_atlas(atlas.summary, path=out / "atlas.png", title=f"{scenario.name}: permissible estimation errors")
    for (kind, delay), rate in atlas.permissible.items():
        said = "none (fails at error rate 0)" if rate is None else f"{100 * rate:g} %"
        print(f"{kind}, T = {delay:g} s: permissible error rate {said}")
    failed = sum(bool(r["reason"]) and not r["diverged"] for r in atlas.rows)
    print(f"wrote {out} ({len(atlas.rows)} runs, {failed} refused or failed)")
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
    out = args.out if args.out is not None else Path("out") / f"tune-{safe_stem(source)}"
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
    _add_field,
    _add_atlas,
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
    """Run the command line; return the exit status (0 ok, 1 ``run --check`` failed, 2 bad input).

    Each warning raised on the way is printed once, as one line
    ``musculo: warning: ...`` on standard error (a
    :class:`~musculo.MusculoWarning` as ``field: problem``, others with their
    kind first).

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
    with warnings.catch_warnings():
        warnings.simplefilter("always", MusculoWarning)
        shown: list[str] = []
        original = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None):
            if file is not None:  # written somewhere else on purpose
                return original(message, category, filename, lineno, file, line)
            text = " ".join(str(message).split())
            if not issubclass(category, MusculoWarning):  # e.g. numpy's: one line too, with its kind
                text = f"{category.__name__}: {text}"
            if text not in shown:
                shown.append(text)
                if len(shown) <= MAX_WARNINGS:
                    print(f"{PROG}: warning: {text}", file=sys.stderr)

        warnings.showwarning = show
        try:
            return _dispatch(args)
        finally:
            if len(shown) > MAX_WARNINGS:
                print(
                    f"{PROG}: warning: {len(shown) - MAX_WARNINGS} more warnings not shown", file=sys.stderr
                )


def _dispatch(args: argparse.Namespace) -> int:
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
