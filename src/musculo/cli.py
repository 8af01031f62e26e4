"""The ``musculo`` command line.

Subcommands::

    musculo run SCENARIO [--controller KIND] [-o DIR] [PLANT] [--plot] [--check [--tolerance M]]
    musculo reproduce [-o DIR] [--tune] [--quiet]
    musculo scenarios
    musculo export-mjcf SCENARIO -o FILE.xml
    musculo sweep SCENARIO (--study NAME | --grid KEY=VALUES ...) [--controller KIND]
                [-o FILE] [--plot] [--chunk N] [--workers N] [--backend numba|dask]
                [--scheduler tcp://HOST:PORT [--connect-timeout S]] [PLANT] [--quiet]
    musculo animate SCENARIO [--controller KIND[,KIND] ...] [-o FILE.gif] [--fps N] [--speed X]
                [--quiet]
    musculo field SCENARIO [--controller KIND] [--grid N] [-o DIR] [--gamma-range LO,HI]
                [--basin [--basin-grid N] [--basin-duration S] [--plant mujoco]]
                [--model MJCF [MODEL]] [--quiet]
    musculo atlas SCENARIO --error-rates E1,E2,... --samples N [--seed S]
                [--controller KIND[,KIND] ...] [--delays T1,T2] [--tolerance M] [--settle-by T]
                [--kinematics] [-o DIR] [--chunk N] [--workers N]
                [--scheduler tcp://HOST:PORT [--connect-timeout S]] [PLANT] [--quiet]
    musculo tune SCENARIO (--settling-time S | --match feedforward) [--controller KIND] [-o DIR]
                [--seed S] [--budget N] [--full] [--tolerance M] [PLANT] [--quiet]
    musculo stability SCENARIO [--controller KIND] [-o DIR] [--delay-margin [--max-delay S]]
                [--chart KEY=A:B:N --chart KEY=A:B:N [--time-limit S]] [PLANT] [--plot]

SCENARIO is a registered name (``musculo scenarios`` lists them) or a TOML
file. PLANT is ``--plant builtin|mujoco [--model MJCF [MODEL]]``, as for
``run``: every run of the command on that plant (MuJoCo: one run per
thread, the same compiled loop); MODEL is how to read a user's model:
``[--end-site NAME | --end-offset X,Y,Z] [--axis-tolerance DEG]
[--model-options] [--allow-horizontal]``.

Each subcommand is one ``_add_<name>`` function that builds its parser
and names the function that runs it; :data:`SUBCOMMANDS` lists them, so a new
subcommand is one function and one entry there. Options shared by several
commands are added by one function each (:func:`_add_out`,
:func:`_add_controller`, :func:`_add_seed`, :func:`_add_cluster`,
:func:`_add_plant`, :func:`_add_quiet`), so a flag reads and behaves the same
everywhere: ``-o/--out`` for what a command writes, ``--controller`` for the
controller kind (repeat it, or separate kinds by commas, where a command
takes several), ``--quiet`` for the progress lines on standard error. Every
option's help shows its default; an option that does nothing without
another (``--tolerance`` without ``--check``, ``--basin-grid`` without
``--basin``, ``--workers`` with ``--scheduler``...) is an error, as is an
``--out`` whose suffix the command does not write. Errors name the flag the
user typed, not the Python parameter behind it.

Exit status: 0 done (a run that diverged says so, and still exits 0);
1 ``run --check`` found the run diverged or off target, or an atlas has runs
whose chunk failed (its permissible rates are not stated; the same command
runs them again); 2 bad input (a TOML error, an unknown scenario, a missing
file, a set-up that cannot mean anything, a bad option), with one line
``musculo: error: <message>`` on standard error and nothing written. A set-up
musculo runs but doubts is one line ``musculo: warning: <message>``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .config.controller import KINDS
from .errors import MusculoError, MusculoWarning, SetupNote
from .files import safe_stem
from .version import __version__

__all__ = ["SUBCOMMANDS", "build_parser", "default_out", "main"]

PROG = "musculo"
MUJOCO_MISSING = 'mujoco is not installed: pip install "musculo[mujoco]"'


class UsageError(Exception):
    """A problem with the command's input; the message is shown as is."""


#: Exit status of ``run --check`` when the run diverged or missed the tolerance,
#: and of an atlas with runs whose chunk failed.
CHECK_FAILED = 1
#: The default ``--tolerance``: steady-state error allowed by ``run --check``, m.
DEFAULT_TOLERANCE = 0.005
#: Distinct warnings printed per command; the rest are counted.
MAX_WARNINGS = 5
#: Where the default output names go.
DEFAULT_FOLDER = Path("out")
#: Suffixes of files: an ``--out`` that names a folder must not end in one.
FILE_SUFFIXES = frozenset(
    {".csv", ".json", ".jsonl", ".ndjson", ".parquet", ".pq", ".png", ".gif", ".mp4", ".xml", ".mjcf"}
    | {".toml", ".md", ".txt", ".npz"}
)


def _fail(message: str) -> int:
    line = " ".join(str(message).split()) or "unknown error"  # one line, whatever the message
    print(f"{PROG}: error: {line}", file=sys.stderr)
    return 2


def _require_mujoco() -> None:
    try:
        import mujoco  # noqa: F401
    except ImportError:
        raise UsageError(MUJOCO_MISSING) from None


def default_out(*parts: str, suffix: str = "") -> Path:
    """The default output of a command: ``out/PART1-PART2...SUFFIX``, each part a safe stem.

    Every part goes through :func:`musculo.files.safe_stem` (a scenario's
    name is a label: ``"../../x"`` becomes ``x``), so a default output
    always lies inside ``out/``.

    >>> default_out("field", "../../../tmp/x")
    PosixPath('out/field-tmp-x')
    >>> default_out("sweep", "swing-up", "grid", suffix=".csv")
    PosixPath('out/sweep-swing-up-grid.csv')
    """
    return DEFAULT_FOLDER / ("-".join(safe_stem(p) for p in parts) + suffix)


# --------------------------------------------------------------------------
# the parser: one-line errors, defaults shown, the options the user gave
# --------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line naming the flag, raised as :class:`UsageError`."""

    def error(self, message: str):
        text = " ".join(str(message).split())
        if text.startswith("argument "):  # "argument -o/--out: ..." -> "--out: ..."
            name, _, rest = text[len("argument ") :].partition(": ")
            text = f"{name.split('/')[-1]}: {rest}"
        raise UsageError(f"{text} (see {self.prog} --help)")


@dataclass
class _Options:
    """What the options of one subcommand are: defaults, and the flag of each destination."""

    defaults: dict = field(default_factory=dict)
    flags: dict = field(default_factory=dict)
    #: errors of a library parameter named otherwise than the flag: {parameter: flag}
    aliases: dict = field(default_factory=dict)

    def flag(self, name: str | None) -> str | None:
        if name is None:
            return None
        return self.aliases.get(name) or self.flags.get(name)


def _options(p) -> _Options:
    return p.get_default("options_")


def _option(p, *flags: str, default=None, shown: str | None = None, help: str, **kwargs):
    """Add an option; its help ends with its default, which is filled in after parsing.

    The parser's default is None, so the command knows which options were
    given (:func:`_given`); ``shown`` is how the help names a default that
    depends on the input (the scenario's first controller, a folder named
    after the scenario).
    """
    if default is not None or shown is not None:
        if shown is not None:
            said = shown
        elif isinstance(default, float):
            said = f"{default:g}"
        else:
            said = default
        help = f"{help} (default: {said})"
    action = p.add_argument(*flags, default=None, help=help, **kwargs)
    opts = _options(p)
    opts.flags[action.dest] = max(flags, key=len)
    if default is not None:
        opts.defaults[action.dest] = default
    return action


def _switch(p, flag: str, *, help: str):
    """A flag that is off unless given."""
    action = p.add_argument(flag, action="store_true", help=help)
    _options(p).flags[action.dest] = flag
    return action


def _given(args: argparse.Namespace, dest: str) -> bool:
    """Whether the user gave the option of ``dest``."""
    return dest in args.given_


def _needs(args: argparse.Namespace, dest: str, *, without: str, because: str = "") -> None:
    """Refuse option ``dest`` when it does nothing: the option ``without`` was not given."""
    if _given(args, dest) and not _given(args, without):
        opts = _options_of(args)
        raise UsageError(
            f"{opts.flags[dest]}: does nothing without {opts.flags[without]}"
            + (f" ({because})" if because else "")
        )


def _excludes(args: argparse.Namespace, dest: str, *, other: str, because: str) -> None:
    """Refuse option ``dest`` given together with ``other``, which makes it do nothing."""
    if _given(args, dest) and _given(args, other):
        opts = _options_of(args)
        raise UsageError(f"{opts.flags[dest]}: does nothing with {opts.flags[other]} ({because})")


def _options_of(args: argparse.Namespace) -> _Options:
    return args.options_


def _command(sub, name: str, *, help: str, description: str, scenario: bool = True):
    """A subcommand's parser; with ``scenario`` its first argument is SCENARIO."""
    p = sub.add_parser(name, help=help, description=description)
    p.set_defaults(options_=_Options())
    if scenario:
        p.add_argument("scenario", metavar="SCENARIO", help="a registered name or a TOML file")
    return p


# --------------------------------------------------------------------------
# values of options, checked as they are parsed (one line naming the flag)
# --------------------------------------------------------------------------


def _as_number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def _checked(check: Callable, text: str):
    """``check(value)`` of the number ``text`` (``1e4`` is a whole number); its problem names ``text``."""
    try:
        value = int(text)
    except ValueError:
        value = _as_number(text)
    try:
        return check(value)
    except MusculoError as exc:
        problem = exc.problem.rsplit(", got ", 1)[0] if ", got " in exc.problem else exc.problem
        raise argparse.ArgumentTypeError(f"{problem}, got {text}") from None


def _whole(low: int | None = None, high: int | None = None) -> Callable[[str], int]:
    """A type: a whole number in [low, high]."""
    from .config.checks import whole

    def parse(text: str) -> int:
        return _checked(lambda v: whole(None, v, low=low, high=high), text)

    parse.__name__ = "whole number"
    return parse


def _seed(text: str) -> int:
    from .config.checks import seed

    return _checked(lambda v: seed(None, v), text)


def _number(*, low: float | None = None, high: float | None = None, above: float | None = None):
    """A type: a finite number, >= ``low``, > ``above``, <= ``high``."""

    def parse(text: str) -> float:
        x = _as_number(text)
        if not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
        if above is not None and not x > above:
            raise argparse.ArgumentTypeError(f"must be > {above:g}, got {text}")
        if low is not None and not x >= low:
            raise argparse.ArgumentTypeError(f"must be >= {low:g}, got {text}")
        if high is not None and not x <= high:
            raise argparse.ArgumentTypeError(f"must be at most {high:g}, got {text}")
        return x

    parse.__name__ = "number"
    return parse


def _numbers(text: str) -> list[float]:
    """A type: numbers separated by commas."""
    values = []
    for part in text.split(","):
        if part.strip():
            x = _as_number(part)
            if not math.isfinite(x):
                raise argparse.ArgumentTypeError(f"expected finite numbers separated by commas, got {text!r}")
            values.append(x)
    if not values:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got {text!r}")
    return values


def _kind(text: str) -> str:
    if text not in KINDS:
        raise argparse.ArgumentTypeError(f"unknown kind {text!r}; kinds: {', '.join(KINDS)}")
    return text


def _kinds(text: str) -> list[str]:
    kinds = [_kind(k.strip()) for k in text.split(",") if k.strip()]
    if not kinds:
        raise argparse.ArgumentTypeError(f"expected controller kinds separated by commas, got {text!r}")
    return kinds


def _address(text: str) -> str:
    from .sweep.cluster import check_address

    try:
        check_address(text)
    except MusculoError as exc:
        raise argparse.ArgumentTypeError(exc.problem) from None
    return text


def _connect_timeout(text: str) -> float:
    from .sweep.cluster import check_connect_timeout

    try:
        return check_connect_timeout(_as_number(text))
    except MusculoError as exc:
        raise argparse.ArgumentTypeError(exc.problem) from None


def _grid_cells(text: str) -> int:
    from .analysis.field import check_grid

    return _checked(lambda v: check_grid(v, None), text)


# --------------------------------------------------------------------------
# options shared by several commands: one function each
# --------------------------------------------------------------------------


def _add_out(p, *, what: str, shown: str, folder: bool = True):
    """``-o/--out``: the folder (``folder``) or file the command writes."""
    _option(p, "-o", "--out", metavar="DIR" if folder else "FILE", type=Path, shown=shown, help=what)


def _out_folder(args: argparse.Namespace, *default: str) -> Path:
    """The folder a command writes: ``--out``, checked, or :func:`default_out` of ``default``."""
    if not _given(args, "out"):
        return default_out(*default)
    out = args.out
    if out.suffix.lower() in FILE_SUFFIXES:
        raise UsageError(f"--out: {args.command} writes a folder, got the file name {str(out)!r}")
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: {str(out)!r} is a file, not a folder")
    return out


def _out_file(args: argparse.Namespace, suffixes: Sequence[str], default: Path) -> Path:
    """The file a command writes: ``--out``, with one of ``suffixes``, or ``default``."""
    if not _given(args, "out"):
        return default
    out = args.out
    if out.suffix.lower() not in suffixes:
        raise UsageError(f"--out: {args.command} writes {' or '.join(suffixes)} files, got {str(out)!r}")
    if out.is_dir():
        raise UsageError(f"--out: {str(out)!r} is a folder; give a file name ending in {out.suffix}")
    return out


def _add_controller(p, *, many: bool = False, default=None, shown: str | None = None, what: str = ""):
    """``--controller KIND``; where a command runs several, repeat it or give KIND,KIND."""
    kinds = ", ".join(KINDS)
    if many:
        _option(
            p,
            "--controller",
            action="append",
            type=_kinds,
            metavar="KIND[,KIND]",
            default=default,
            shown=shown,
            help=f"controller kinds ({kinds}), repeated or separated by commas{what}",
        )
    else:
        _option(
            p,
            "--controller",
            type=_kind,
            metavar="KIND",
            default=default,
            shown=shown,
            help=f"controller kind ({kinds}){what}",
        )


def _controllers(args: argparse.Namespace) -> list[str]:
    """The kinds of a ``many`` ``--controller``, in order, each once."""
    kinds = [k for group in args.controller for k in group]
    if len(set(kinds)) != len(kinds):
        raise UsageError(f"--controller: a kind is given twice in {','.join(kinds)}")
    return kinds


def _add_seed(p, what: str) -> None:
    _option(p, "--seed", type=_seed, default=0, metavar="S", help=f"{what}, a whole number in [0, 2**32)")


def _add_quiet(p) -> None:
    _switch(p, "--quiet", help="no progress lines on standard error")


def _progress(args: argparse.Namespace, label: str) -> Callable[[str], None]:
    """A sink for progress lines ``LABEL: ...`` on standard error (silent with ``--quiet``)."""

    def say(message: str) -> None:
        if not args.quiet:
            print(f"{label}: {message}", file=sys.stderr, flush=True)

    return say


def _add_workers(p) -> None:
    _option(p, "--workers", type=_whole(1), metavar="N", shown="all cores", help="local threads")


def _add_cluster(p) -> None:
    """``--scheduler ADDRESS`` and ``--connect-timeout S``: chunks on a running dask cluster."""
    from .sweep.cluster import CONNECT_TIMEOUT, MAX_CONNECT_TIMEOUT

    _option(
        p,
        "--scheduler",
        type=_address,
        metavar="ADDRESS",
        shown="the local cores",
        help="run the chunks on a running dask scheduler, tcp://HOST:PORT or tls://HOST:PORT",
    )
    _option(
        p,
        "--connect-timeout",
        type=_connect_timeout,
        metavar="S",
        default=CONNECT_TIMEOUT,
        shown=f"{CONNECT_TIMEOUT:g}",
        help=f"with --scheduler: seconds to reach it and hear it answer, at most {MAX_CONNECT_TIMEOUT:g}",
    )


def _check_cluster(args: argparse.Namespace) -> None:
    _needs(args, "connect_timeout", without="scheduler")
    _excludes(args, "workers", other="scheduler", because="a cluster's workers run each chunk on one thread")


def _add_plant(p, what: str = "", model_help: str = "with --plant mujoco: your own MJCF model file") -> None:
    """The plant options: ``--plant``, ``--model`` and how to read the model (:func:`_plant`)."""
    from .mujoco.model_checks import DEFAULT_AXIS_TOLERANCE

    _option(p, "--plant", choices=("builtin", "mujoco"), default="builtin", help=f"plant to integrate{what}")
    _option(p, "--model", metavar="MJCF", shown="the scenario's arm exported", help=model_help)
    _option(
        p,
        "--end-site",
        metavar="NAME",
        shown="'tip', else 'end_point'",
        help="with --model: the name of the end-point site",
    )
    _option(
        p,
        "--end-offset",
        metavar="X,Y,Z",
        type=_end_offset,
        shown="the end site",
        help="with --model: the end point in the frame of the body the elbow turns, m (not with --end-site)",
    )
    _option(
        p,
        "--axis-tolerance",
        metavar="DEG",
        type=_number(above=0.0, high=90.0),
        shown=f"{DEFAULT_AXIS_TOLERANCE:g}",
        help="with --model: the largest angle between the two hinge axes, deg",
    )
    _switch(
        p,
        "--model-options",
        help="with --model: keep its timestep and integrator (default: Ts / substeps and RK4)",
    )
    _switch(
        p,
        "--allow-horizontal",
        help="with --model: run it even if its gravity does not act in its plane of motion",
    )


def _end_offset(text: str) -> list[float]:
    """A type: X,Y,Z in m."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected X,Y,Z in m (e.g. 0.5,0,0), got {text!r}")
    return values


def _plant(args: argparse.Namespace):
    """The plant of ``--plant/--model/--end-site/...``, checked, as one :class:`musculo.Plant`.

    A user's model is read and checked once, here.
    """
    from .run.plant import Plant

    model_flags = ("end_site", "end_offset", "axis_tolerance", "model_options", "allow_horizontal")
    if args.plant == "mujoco":
        _require_mujoco()
        if args.model is not None and Path(args.model).is_dir():
            raise UsageError(f"--model: {args.model!r} is a folder, not an MJCF file")
        if args.model is not None and not Path(args.model).is_file():
            raise UsageError(f"--model: file {args.model!r} does not exist")
    elif args.model is not None:
        raise UsageError("--model: does nothing without --plant mujoco")
    for dest in model_flags:
        if _given(args, dest) and args.model is None:
            raise UsageError(
                f"{_options_of(args).flags[dest]}: does nothing without --model (the exported arm's site is "
                "end_point, its hinges parallel)"
            )
    if args.end_site is not None and args.end_offset is not None:
        raise UsageError("--end-offset: give --end-site or --end-offset, not both")
    if args.plant == "builtin":
        return Plant.builtin()
    settings = {
        "axis_tolerance": args.axis_tolerance,
        "end_offset": args.end_offset,
        "model_options": args.model_options or None,
    }
    return Plant.mujoco(
        args.model,
        end_site=args.end_site,
        allow_horizontal=bool(args.allow_horizontal),
        **{k: v for k, v in settings.items() if v is not None},
    )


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
    _add_controller(p, shown="the scenario's first controller")
    _add_out(p, what="output folder", shown="out/SCENARIO-CONTROLLER, plus -PLANT for another plant")
    _add_plant(p)
    _switch(p, "--plot", help="also write DIR/trajectory.png")
    _switch(p, "--check", help="exit 1 if the run diverged or its steady-state error exceeds --tolerance")
    _option(
        p,
        "--tolerance",
        metavar="M",
        type=_number(above=0.0),
        default=DEFAULT_TOLERANCE,
        help="with --check: allowed steady-state error in m",
    )
    p.set_defaults(func=_cmd_run)


def _cmd_run(args: argparse.Namespace) -> int:
    from .config.load import load_scenario
    from .run import simulate

    _needs(args, "tolerance", without="check")
    scenario = load_scenario(args.scenario)
    controller = scenario.controller(args.controller)
    plant = _plant(args)
    out = _out_folder(args, scenario.name, controller.kind, *plant.label())
    if plant.own_geometry and controller.uses_feedforward:
        # before the run, what the feed-forward alone does on this model (musculo field --model)
        from .analysis.equilibrium import equilibrium

        print(equilibrium(scenario, controller, plant=plant).summary())
    result = simulate(scenario, controller.kind, plant=plant)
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
    p = _command(
        sub,
        "reproduce",
        help="run the paper's scenarios, write Fig. 3-14, metrics and report.md",
        description="Reproduce the paper: every scenario with both controllers, the figures, "
        "a metrics table and a report judging the paper's claims.",
        scenario=False,
    )
    _add_out(p, what="output folder", shown="reproduction")
    _switch(
        p, "--tune", help="search the tuned swing-down's gains again instead of taking the registered ones"
    )
    _add_quiet(p)
    p.set_defaults(func=_cmd_reproduce)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .paper.reproduce import print_to_stderr, reproduce

    out = _out_folder(args) if _given(args, "out") else Path("reproduction")
    print(reproduce(out, progress=(lambda _: None) if args.quiet else print_to_stderr, tune=args.tune))
    return 0


# --------------------------------------------------------------------------
# scenarios
# --------------------------------------------------------------------------


def _add_scenarios(sub) -> None:
    p = _command(
        sub,
        "scenarios",
        help="list the registered scenarios",
        description="List the registered scenarios.",
        scenario=False,
    )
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

#: What ``export-mjcf`` writes.
MJCF_SUFFIXES = (".xml", ".mjcf")


def _add_export_mjcf(sub) -> None:
    p = _command(
        sub,
        "export-mjcf",
        help="write a scenario's arm and muscles as a MuJoCo MJCF file",
        description="Write SCENARIO's arm (links, joints, six tendons as site-to-site lines) as MJCF.",
    )
    _add_out(p, what="MJCF file to write (.xml)", shown="out/SCENARIO.xml", folder=False)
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
    out = _out_file(args, MJCF_SUFFIXES, default_out(scenario.name, suffix=".xml"))
    if _given(args, "out"):
        if not out.parent.is_dir():
            raise UsageError(f"--out: folder {str(out.parent)!r} does not exist")
    else:
        out.parent.mkdir(parents=True, exist_ok=True)
    export_mjcf(scenario, out)
    print(f"wrote {out}")
    return 0


# --------------------------------------------------------------------------
# sweep
# --------------------------------------------------------------------------

#: What a sweep writes: CSV, JSON lines, Parquet.
SWEEP_SUFFIXES = (".csv", ".jsonl", ".ndjson", ".parquet", ".pq")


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
    study = what.add_argument("--study", choices=tuple(STUDIES), help="a named study")
    grid = what.add_argument(
        "--grid",
        metavar="KEY=VALUES",
        action="append",
        help="a swept key and its values: 0,0.1,0.2 or START:STOP:STEP or [a,b],[c,d] pairs; "
        "repeat for a cartesian product (e.g. --grid controller.delay=0:0.6:0.05)",
    )
    _options(p).flags.update({study.dest: "--study", grid.dest: "--grid"})
    _add_controller(p, shown="the scenario's first controller")
    _add_out(
        p, what="results file (.csv, .jsonl or .parquet)", shown="out/sweep-SCENARIO-STUDY.csv", folder=False
    )
    _switch(p, "--plot", help="also write FILE.png: final error over the swept columns")
    _option(p, "--chunk", type=_whole(1), default=128, metavar="N", help="runs per chunk written at once")
    _add_workers(p)
    _option(p, "--backend", choices=("numba", "dask"), default="numba", help="how chunks are run locally")
    _add_cluster(p)
    _add_plant(p)
    _add_quiet(p)
    p.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .config.load import load_scenario
    from .figures.sweep import plot_sweep
    from .sweep.grid import expand_grid, parse_grid_option, study
    from .sweep.runner import run_sweep

    _check_cluster(args)
    _excludes(args, "backend", other="scheduler", because="the cluster runs the chunks")
    plant = _plant(args)
    scenario = load_scenario(args.scenario)
    if args.study is not None:
        grid, tag = study(args.study, scenario), args.study
    else:
        pairs = [parse_grid_option(text) for text in args.grid]
        keys = [k for k, _ in pairs]
        if len(set(keys)) != len(keys):
            raise UsageError(f"--grid: a key is given twice in {', '.join(keys)}")
        grid, tag = expand_grid(dict(pairs)), "grid"
    out = _out_file(
        args, SWEEP_SUFFIXES, default_out("sweep", scenario.name, tag, *plant.label(), suffix=".csv")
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
    rows = run_sweep(
        scenario,
        grid,
        kind,
        out=out,
        chunk=args.chunk,
        progress=not args.quiet,
        backend=args.backend,
        workers=args.workers,
        scheduler=args.scheduler,
        connect_timeout=args.connect_timeout,
        plant=plant,
    )
    diverged = sum(bool(r["diverged"]) for r in rows)
    print(f"wrote {out} ({len(rows)} runs, {diverged} diverged)")
    if args.plot:
        png = out.with_suffix(".png")
        plot_sweep(rows, grid.axes, path=png, title=f"{scenario.name} / {kind}: {tag}", by=varying)
        print(f"wrote {png}")
    return 0


# --------------------------------------------------------------------------
# animate
# --------------------------------------------------------------------------

#: What ``animate`` writes.
ANIMATION_SUFFIXES = (".gif", ".mp4")
#: The most frames per second of an animation (a GIF's frame delay is counted in 10 ms).
MAX_FPS = 100
#: The fastest an animation may play, simulated seconds per second.
MAX_SPEED = 1000.0


def _add_animate(sub) -> None:
    p = _command(
        sub,
        "animate",
        help="animate the arm and its muscles (GIF)",
        description="Simulate SCENARIO with one or more controllers and write an animation of the "
        "arm, its muscles coloured by tension, and the target.",
    )
    _add_controller(
        p,
        many=True,
        shown="proposed and feedforward, or the scenario's first controller",
        what=", one panel each",
    )
    _add_out(p, what="output .gif or .mp4", shown="out/SCENARIO.gif", folder=False)
    _option(p, "--fps", type=_whole(1, MAX_FPS), default=20, metavar="N", help="frames per second")
    _option(
        p,
        "--speed",
        type=_number(above=0.0, high=MAX_SPEED),
        default=1.0,
        metavar="X",
        help="simulated seconds per second",
    )
    _add_quiet(p)
    p.set_defaults(func=_cmd_animate)
    _options(p).aliases.update({"path": "--out"})


def _cmd_animate(args: argparse.Namespace) -> int:
    from .config.load import load_scenario
    from .figures.animation import animate, check_output
    from .run import simulate

    scenario = load_scenario(args.scenario)
    out = _out_file(args, ANIMATION_SUFFIXES, default_out(scenario.name, suffix=".gif"))
    # before anything is simulated or drawn: a named file's folder must exist
    check_output(out, create=not _given(args, "out"))
    kinds = (
        _controllers(args)
        if _given(args, "controller")
        else [k for k in ("proposed", "feedforward") if k in scenario.controller_kinds]
        or [scenario.controller().kind]
    )
    controllers = [scenario.controller(k) for k in kinds]
    say = _progress(args, "animate")
    results = []
    for c in controllers:
        say(f"simulating {scenario.name} / {c.kind}")
        results.append(simulate(scenario, c.kind))

    def progress(done: int, total: int) -> None:
        if done == total or done % 50 == 0:
            say(f"frame {done}/{total}")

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
        raise argparse.ArgumentTypeError(f"expected LO,HI in N (e.g. 50,300), got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
        raise argparse.ArgumentTypeError(f"must be two numbers 0 <= lo < hi (N), got {text}")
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
    _add_controller(
        p,
        default="feedforward",
        what=": whose feed-forward, the feed-forward controller's or the proposed one's (its gamma); "
        "the feedback controller has none",
    )
    from .analysis.field import DEFAULT_GRID

    _option(
        p, "--grid", type=_grid_cells, default=DEFAULT_GRID, metavar="N", help="targets per axis of the map"
    )
    _add_out(p, what="output folder", shown="out/field-SCENARIO")
    _option(
        p,
        "--gamma-range",
        metavar="LO,HI",
        type=_gamma_range,
        shown="no gamma map",
        help="also map the smallest gamma in [LO, HI] N with a stable equilibrium (DIR/gamma.csv, gamma.png)",
    )
    _switch(
        p,
        "--basin",
        help="also map the initial postures from which the feed-forward alone comes to rest at the "
        "equilibrium (DIR/basin.csv, basin.png)",
    )
    _option(
        p, "--basin-grid", type=_grid_cells, default=40, metavar="N", help="with --basin: postures per axis"
    )
    _option(
        p,
        "--basin-duration",
        type=_number(low=1.0),
        default=5.0,
        metavar="S",
        help="with --basin: seconds per basin run",
    )
    _add_plant(
        p,
        what=" for the basin's runs (--basin); with --model the field is the model's",
        model_help="the field on your own MuJoCo model (its geometry, gravity and muscles, as "
        "--plant mujoco runs it)",
    )
    _add_quiet(p)
    p.set_defaults(func=_cmd_field)
    _options(p).aliases.update({"duration": "--basin-duration"})


def _cmd_field(args: argparse.Namespace) -> int:
    import json

    from .analysis.equilibrium import equilibrium, feedforward_part
    from .analysis.field import basin_map, check_basin, field_map, gamma_map
    from .config.load import load_scenario
    from .config.registry import PAPER_SCENARIOS
    from .files import write_text
    from .sweep.progress import StderrProgress

    _needs(args, "basin_grid", without="basin")
    _needs(args, "basin_duration", without="basin")
    if args.model is not None:
        # the field of a user's model: it is run by MuJoCo, and only its equilibrium and map are drawn
        for dest in ("gamma_range", "basin"):
            if _given(args, dest):
                raise UsageError(
                    f"{_options_of(args).flags[dest]}: not with --model (the gamma map and the basin are "
                    "the built-in arm's)"
                )
        if _given(args, "plant") and args.plant != "mujoco":
            raise UsageError("--plant: a --model is run by --plant mujoco")
        args.plant = "mujoco"
    else:
        _needs(args, "plant", without="basin", because="the equilibrium and the maps are the built-in arm's")
    plant = _plant(args)
    scenario = load_scenario(args.scenario)
    feedforward_part(scenario.controller(args.controller))
    out = _out_folder(args, "field", scenario.name, *plant.label())
    if args.basin:
        check_basin(scenario, args.controller, grid=args.basin_grid, duration=args.basin_duration)
    say = _progress(args, "field")
    model = plant if plant.own_geometry else "builtin"
    if not plant.own_geometry:
        scenario.check_reach()  # the built-in arm's reach, before the first progress line
    # everything is computed before anything is written: a refused input leaves no file
    say(f"equilibrium of the {args.controller} controller's feed-forward at x_d = {list(scenario.task.xd)} m")
    eq = equilibrium(scenario, args.controller, plant=model)
    say(f"map: the equilibrium of each target of a {args.grid} x {args.grid} grid")
    fmap = field_map(scenario, args.controller, grid=args.grid, plant=model)
    gmap = basin = None
    if args.gamma_range is not None:
        lo, hi = args.gamma_range
        say(f"gamma map: the smallest stable gamma in [{lo:g}, {hi:g}] N of each of {len(fmap.xd)} targets")
        gmap = gamma_map(scenario, args.controller, grid=args.grid, gamma_range=args.gamma_range)
    if args.basin:
        n = args.basin_grid
        say(f"basin: {n * n} runs of {args.basin_duration:g} s from a {n} x {n} grid of initial postures")
        report = None if args.quiet else StderrProgress("field basin")
        if report is not None:
            report(0, n * n)
        basin = basin_map(
            scenario, args.controller, grid=n, duration=args.basin_duration, progress=report, plant=plant
        )

    targets: dict[str, tuple[float, float]] = {}  # the paper's targets and this one, each point once
    paper = [(n, load_scenario(n).task.xd) for n in PAPER_SCENARIOS] if plant.is_builtin else []
    for name, xd in paper + [(scenario.name, tuple(eq.x_d))]:
        if xd not in targets.values():
            targets[name] = xd
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "equilibrium.json", json.dumps(eq.to_dict(), indent=2) + "\n")
    print(eq.summary())
    fmap.write_csv(out / "field.csv")
    fmap.plot(targets=targets, path=out / "field.png")
    print(f"map: {fmap.summary()}")
    if gmap is not None:
        gmap.write_csv(out / "gamma.csv")
        gmap.plot(targets=targets, path=out / "gamma.png")
        print(gmap.summary())
    if basin is not None:
        write_text(out / "basin.csv", basin.csv())
        basin.plot(path=out / "basin.png")
        print(basin.summary())
    print(f"wrote {out}")
    return 0


# --------------------------------------------------------------------------
# atlas
# --------------------------------------------------------------------------


def _add_atlas(sub) -> None:
    from .config.checks import MAX_RUNS

    p = _command(
        sub,
        "atlas",
        help="permissible estimation errors: random draws of every estimate, success rates",
        description="For each error rate e, draw every parameter the controller estimates as the true "
        "value times (1 + u), u uniform in [-e, e], run each draw with each controller (and delay), "
        "and write DIR/runs.parquet, DIR/summary.csv (success rates, error quantiles, the permissible "
        "error rate: the largest with >= 95 % success) and DIR/atlas.png. Running it again resumes. "
        "Exit status 1 when runs of a failed chunk are missing (their rates are not stated; the same "
        "command runs them again).",
    )
    p.add_argument(
        "--error-rates", required=True, type=_numbers, metavar="E1,E2,...", help="error rates, 0.1 = 10 %%"
    )
    p.add_argument(
        "--samples", required=True, type=_whole(1, MAX_RUNS), metavar="N", help="draws per error rate"
    )
    _options(p).flags.update({"error_rates": "--error-rates", "samples": "--samples"})
    _add_seed(p, "seed of the draws")
    _add_controller(p, many=True, default=[["proposed", "feedforward"]], shown="proposed,feedforward")
    _option(
        p,
        "--delays",
        type=_numbers,
        metavar="T1,T2",
        shown="each controller's own",
        help="camera delays in s",
    )
    _option(
        p,
        "--tolerance",
        type=_number(above=0.0),
        default=0.005,
        metavar="M",
        help="largest steady-state error of a successful run, m",
    )
    _option(
        p,
        "--settle-by",
        type=_number(above=0.0),
        metavar="T",
        shown="no settling time asked",
        help="a successful run settles (5 %%) by T s",
    )
    _switch(p, "--kinematics", help="also draw the link lengths and muscle site offsets")
    _option(
        p,
        "--noise-seeds",
        type=_whole(1, 10_000),
        default=1,
        metavar="N",
        help="run each set-up with N noise seeds (a scenario with camera or muscle noise)",
    )
    _add_out(p, what="output folder", shown="out/atlas-SCENARIO")
    _option(
        p, "--chunk", type=_whole(1), default=256, metavar="N", help="distinct runs per chunk (one part file)"
    )
    _add_workers(p)
    _add_cluster(p)
    _add_plant(p)
    _add_quiet(p)
    p.set_defaults(func=_cmd_atlas)


def _cmd_atlas(args: argparse.Namespace) -> int:
    from .config.load import load_scenario
    from .sweep.atlas import failed, run_atlas

    _check_cluster(args)
    plant = _plant(args)
    scenario = load_scenario(args.scenario)
    kinds = _controllers(args)
    out = _out_folder(args, "atlas", scenario.name, *plant.label())
    atlas = run_atlas(
        scenario,
        error_rates=args.error_rates,
        samples=args.samples,
        out=out,
        seed=args.seed,
        controllers=kinds,
        delays=args.delays,
        tolerance=args.tolerance,
        settle_by=args.settle_by,
        kinematics=args.kinematics,
        noise_seeds=args.noise_seeds,
        chunk=args.chunk,
        scheduler=args.scheduler,
        workers=args.workers,
        progress=not args.quiet,
        connect_timeout=args.connect_timeout,
        plant=plant,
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


# --------------------------------------------------------------------------
# tune
# --------------------------------------------------------------------------


def _add_tune(sub) -> None:
    from .analysis.tune import MATCHES, POPULATION
    from .config.checks import MAX_RUNS

    p = _command(
        sub,
        "tune",
        help="choose gains for a given 5 %% settling time with the least peak tension",
        description="Search gamma, Kp, Kv and Ki of SCENARIO's controller (CMA-ES, runs in parallel) so "
        "that the 5 % settling time to x_d is S within 2 %, the final error is under the tolerance, "
        "and the peak tension is least; write DIR/tuned.toml and DIR/tuning.json. Exit status 2 when "
        "no gains in the search box meet the criteria.",
    )
    target = p.add_mutually_exclusive_group(required=True)
    target.add_argument(
        "--settling-time", type=_number(above=0.0), metavar="S", help="target 5 %% settling time, s"
    )
    target.add_argument(
        "--match",
        choices=MATCHES,
        help="take the target from this controller's settling time to its own end point",
    )
    _options(p).flags.update({"settling_time": "--settling-time", "match": "--match"})
    _add_controller(p, default="proposed", what=" to tune")
    _add_out(p, what="output folder", shown="out/tune-SCENARIO")
    _add_seed(p, "seed of the search")
    _option(
        p,
        "--budget",
        type=_whole(POPULATION, MAX_RUNS),
        default=1500,
        metavar="N",
        help=f"most runs, {POPULATION} to {MAX_RUNS:,}",
    )
    _switch(p, "--full", help="separate x and y entries of Kp, Kv, Ki")
    _option(
        p, "--tolerance", type=_number(above=0.0), default=0.002, metavar="M", help="largest final error, m"
    )
    _add_plant(p)
    _add_quiet(p)
    p.set_defaults(func=_cmd_tune)


def _cmd_tune(args: argparse.Namespace) -> int:
    from .analysis.tune import tune

    plant = _plant(args)
    source = Path(args.scenario).stem if args.scenario.lower().endswith(".toml") else args.scenario
    out = _out_folder(args, "tune", source, *plant.label())
    tuning = tune(
        args.scenario,
        args.settling_time,
        match=args.match,
        controller=args.controller,
        full=args.full,
        tolerance=args.tolerance,
        seed=args.seed,
        budget=args.budget,
        progress=None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True)),
        plant=plant,
    )
    toml, data = tuning.save(out)
    print(tuning.summary())
    print(f"wrote {toml} and {data}")
    return 0


# --------------------------------------------------------------------------
# stability
# --------------------------------------------------------------------------


def _add_stability(sub) -> None:
    from .analysis.stability import CHART_TIME_LIMIT_S, DEFAULT_MAX_DELAY_S, MAX_CHART_AXIS

    p = _command(
        sub,
        "stability",
        help="exact local stability of the sampled, delayed loop: decay time, delay margin, charts",
        description="Find SCENARIO's closed-loop equilibrium (the integral at its steady value), "
        "linearise one control period of the same equations the simulation integrates, and read the "
        "eigenvalues of the map over the state, the D delayed samples and the integral: stable or not, "
        "the decay time -Ts / ln rho, the dominant modes, the limits acting there. With --plant mujoco "
        "the period map is mj_step over the substeps (the scenario's arm exported, or --model in its own "
        "plane of motion). Writes DIR/stability.json.",
    )
    _add_controller(p, shown="the scenario's first controller")
    _add_out(p, what="output folder", shown="out/stability-SCENARIO-KIND, plus -PLANT for another plant")
    _add_plant(p, what=" and linearise")
    _switch(
        p,
        "--delay-margin",
        help="also find the largest delay (whole samples) at which the equilibrium is stable, and "
        "whether stability returns at longer delays",
    )
    _option(
        p,
        "--max-delay",
        type=_number(above=0.0),
        default=DEFAULT_MAX_DELAY_S,
        metavar="S",
        help="with --delay-margin: the longest delay searched, s",
    )
    _option(
        p,
        "--chart",
        metavar="KEY=A:B:N",
        action="append",
        help=f"a chart axis: N values (at most {MAX_CHART_AXIS}) of one override from A to B, or "
        "KEY=v1,v2,...; give two (e.g. --chart controller.delay=0:0.6:13 --chart "
        "controller.gamma=80:200:13; a pair such as controller.kp gets the value in both); writes "
        "DIR/chart.csv and DIR/chart.png",
        shown="no chart",
    )
    _option(
        p,
        "--time-limit",
        type=_number(above=0.0),
        default=CHART_TIME_LIMIT_S,
        metavar="S",
        help="with --chart: refuse a chart whose first rows or points, timed, predict more than S seconds",
    )
    _switch(p, "--plot", help="also write DIR/stability.png: the dominant eigenvalues")
    p.set_defaults(func=_cmd_stability)


def _cmd_stability(args: argparse.Namespace) -> int:
    from .analysis.stability import chart_axis, check_chart, stability, stability_chart
    from .config.load import load_scenario

    _needs(args, "max_delay", without="delay_margin")
    _needs(args, "time_limit", without="chart")
    plant = _plant(args)
    scenario = load_scenario(args.scenario)
    controller = scenario.controller(args.controller)
    axes = []
    if args.chart is not None:
        if len(args.chart) != 2:
            raise UsageError(f"--chart: give exactly two axes (X and Y), got {len(args.chart)}")
        axes = check_chart(scenario, controller.kind, *(chart_axis(text) for text in args.chart))
    out = _out_folder(args, "stability", scenario.name, controller.kind, *plant.label())
    try:
        result = stability(
            scenario, controller.kind, margin=args.delay_margin, max_delay=args.max_delay, plant=plant
        )
        chart = (
            stability_chart(
                scenario, controller.kind, x=axes[0], y=axes[1], time_limit=args.time_limit, plant=plant
            )
            if axes
            else None
        )
    except MusculoError as exc:
        flag = {"max_delay": "--max-delay", "time_limit": "--time-limit"}.get(exc.field)
        raise (exc.at(flag) if flag else exc) from None
    # everything is computed before anything is written
    out.mkdir(parents=True, exist_ok=True)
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
    _add_stability,
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand of :data:`SUBCOMMANDS`."""
    parser = _Parser(prog=PROG, description="Set-point control of a musculoskeletal arm under gravity.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=_Parser)
    for add in SUBCOMMANDS:
        add(sub)
    return parser


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse ``argv``; note which options were given (``given_``), then fill in their defaults."""
    args = build_parser().parse_args(argv)
    opts: _Options = args.options_
    args.given_ = {dest for dest in opts.flags if getattr(args, dest, None) not in (None, False)}
    for dest, value in opts.defaults.items():
        if getattr(args, dest, None) is None:
            setattr(args, dest, value)
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status (0 ok, 1 ``run --check`` failed, 2 bad input).

    Each warning raised on the way is printed once, as one line
    ``musculo: warning: ...`` on standard error (a
    :class:`~musculo.MusculoWarning` as ``field: problem``, others with their
    kind first); a :class:`~musculo.SetupNote` (what was done with a user's
    model) as ``musculo: note: ...``.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name; default ``sys.argv[1:]``.
    """
    try:
        args = _parse(argv)
    except UsageError as exc:  # one line naming the option
        return _fail(str(exc))
    except SystemExit as exc:  # --help and --version (0)
        return exc.code if isinstance(exc.code, int) else 2
    with warnings.catch_warnings():
        warnings.simplefilter("always", MusculoWarning)
        shown: list[str] = []
        noted: list[str] = []
        original = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None):
            if file is not None:  # written somewhere else on purpose
                return original(message, category, filename, lineno, file, line)
            text = " ".join(str(message).split())
            if issubclass(category, SetupNote):  # what was done, not a doubt: never counted, each once
                if text not in noted:
                    noted.append(text)
                    print(f"{PROG}: note: {text}", file=sys.stderr)
                return None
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
    except MusculoError as exc:  # named by the flag the user typed, not the Python parameter
        flag = args.options_.flag(exc.field)
        return _fail(str(exc.at(flag) if flag else exc))
    except OSError as exc:
        if exc.filename is not None:
            return _fail(f"{exc.strerror}: {exc.filename}")
        return _fail(str(exc))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
