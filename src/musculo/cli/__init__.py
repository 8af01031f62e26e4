"""The ``musculo`` command line.

Subcommands::

    musculo run SCENARIO [--controller KIND] [-o DIR] [PLANT] [--plot] [--check [--tolerance M]]
    musculo reproduce [-o DIR] [--tune]
    musculo scenarios
    musculo export-mjcf SCENARIO -o FILE.xml
    musculo sweep SCENARIO (--study NAME | --grid KEY=VALUES ...) [--controller KIND]
                [-o FILE] [--plot] [--chunk N] [--workers N] [--backend numba|dask]
                [--scheduler tcp://HOST:PORT [--connect-timeout S]] [PLANT]
    musculo animate SCENARIO [--controller KIND[,KIND] ...] [-o FILE.gif] [--fps N] [--speed X]
    musculo field SCENARIO [--controller KIND] [--grid N] [-o DIR] [--gamma-range LO,HI]
                [--basin [--basin-grid N] [--basin-duration S] [--plant mujoco]]
                [--model MJCF [MODEL]]
    musculo atlas SCENARIO --error-rates E1,E2,... --samples N [--seed S]
                [--controller KIND[,KIND] ...] [--delays T1,T2] [--tolerance M] [--settle-by T]
                [--kinematics] [-o DIR] [--chunk N] [--workers N]
                [--scheduler tcp://HOST:PORT [--connect-timeout S]] [PLANT]
    musculo tune SCENARIO (--settling-time S | --match feedforward) [--controller KIND] [-o DIR]
                [--seed S] [--budget N] [--full] [--tolerance M] [PLANT]
    musculo stability SCENARIO [--controller KIND] [-o DIR] [--delay-margin [--max-delay S]]
                [--chart KEY=VALUES --chart KEY=VALUES [--time-limit S]] [PLANT] [--plot]

Every command takes ``--quiet``: no notes, warnings or progress lines on
standard error (errors are still said). SCENARIO is a registered name
(``musculo scenarios`` lists them) or a TOML file. PLANT is ``--plant
builtin|mujoco [--model MJCF [MODEL]]``, as for ``run``: every run of the
command on that plant (MuJoCo: one run per thread, the same compiled loop);
MODEL is how to read a user's model: ``[--end-site NAME | --end-offset
X,Y,Z] [--axis-tolerance DEG] [--model-options] [--allow-horizontal]``.
VALUES (``--grid``, ``--chart``) is in one grammar
(:mod:`musculo.config.ranges`): ``A..B/N`` is N values from A to B, both
included; ``A..B+S`` is from A in steps of S up to B; ``v1,v2,...`` is the
values listed (for ``--grid`` also ``[a,b],[c,d]`` pairs).

Each subcommand is one module of this package (:mod:`.run`,
:mod:`.reproduce`, ... :mod:`.stability`) that names it (``NAME``, ``HELP``,
``DESCRIPTION``), adds its options (``add(p)``) and runs it
(``execute(args)``); :data:`SUBCOMMANDS` lists them. The options several commands share are defined once, in
:mod:`.shared`, so a flag reads and behaves the same everywhere; the parser
machinery is :mod:`.parsing`; what a command writes (the folder's lock, one
run's outputs only, what an interruption keeps) is :mod:`.outputs`. Every
option's help shows its default; an option that does nothing without
another (``--tolerance`` without ``--check``, ``--basin-grid`` without
``--basin``, ``--workers`` with ``--scheduler``...) is an error, as is an
``--out`` whose suffix the command does not write. Errors name the flag the
user typed, not the Python parameter behind it.

A command that writes a folder (or a sweep's results file) locks it before
it computes or writes anything: a second command on the same output is
refused at once. A folder holds one run's outputs: the files a command
writes there but did not write this time are removed.

Exit status: 0 done (a run that diverged says so, and still exits 0);
1 ``run --check`` found the run diverged or off target, or an atlas has runs
whose chunk failed (its permissible rates are not stated; the same command
runs them again); 2 bad input (a TOML error, an unknown scenario, a missing
file, a set-up that cannot mean anything, a bad option, an output in use),
with one line ``musculo: error: <message>`` on standard error and nothing
written; 130 interrupted (Ctrl-C), with one line ``musculo: interrupted:
<what was kept>``. A set-up musculo runs but doubts is one line
``musculo: warning: <message>``.

A first ``musculo run`` whose loop this machine has not compiled yet runs
uncompiled, to the same bits, while a second process compiles it
(:mod:`.first_run`; ``MUSCULO_FIRST_RUN=compiled`` compiles in the run's own
process instead).
"""

from __future__ import annotations

import argparse
import copy
import functools
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

from ..errors import MusculoError, MusculoWarning, SetupNote
from ..version import __version__
from . import animate, atlas, export_mjcf, field, reproduce, run, scenarios, stability, sweep, tune
from .outputs import NOTHING_WRITTEN
from .parsing import CHECK_FAILED, PROG, Options, Parser, UsageError, command
from .run import DEFAULT_TOLERANCE
from .shared import add_quiet, default_out

__all__ = [
    "CHECK_FAILED",
    "DEFAULT_TOLERANCE",
    "INTERRUPTED",
    "MAX_WARNINGS",
    "SUBCOMMANDS",
    "UsageError",
    "build_parser",
    "default_out",
    "main",
]

#: Distinct warnings printed per command; the rest are counted.
MAX_WARNINGS = 5
#: Exit status of a command interrupted by Ctrl-C (128 + SIGINT, as a shell says it).
INTERRUPTED = 130

#: One module per subcommand (:func:`musculo.cli.parsing.command`).
SUBCOMMANDS: tuple = (run, reproduce, scenarios, export_mjcf, sweep, animate, field, atlas, tune, stability)


def _fail(message: str) -> int:
    line = " ".join(str(message).split()) or "unknown error"  # one line, whatever the message
    print(f"{PROG}: error: {line}", file=sys.stderr)
    return 2


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand of :data:`SUBCOMMANDS`."""
    parser = Parser(prog=PROG, description="Set-point control of a musculoskeletal arm under gravity.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=Parser)
    for module in SUBCOMMANDS:
        add_quiet(command(sub, module))  # every command: notes, warnings and progress silenced
    return parser


@functools.cache
def _parser() -> argparse.ArgumentParser:
    """:func:`build_parser`, built once per process: parsing changes nothing in it, and building it
    (every subcommand's options) costs some 10 ms that a program calling :func:`main` again repeats."""
    return build_parser()


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse ``argv``; note which options were given (``given_``), then fill in their defaults."""
    args = _parser().parse_args(argv)
    args.argv_ = tuple(sys.argv[1:] if argv is None else argv)
    opts: Options = args.options_
    args.given_ = {dest for dest in opts.flags if getattr(args, dest, None) not in (None, False)}
    for dest, value in opts.defaults.items():
        if getattr(args, dest, None) is None:
            setattr(args, dest, copy.deepcopy(value))  # the parser's own stays as built
    args.kept_ = NOTHING_WRITTEN
    return args


def _check_scenario_file(args: argparse.Namespace) -> None:
    """A SCENARIO that names something other than a file or a folder (a device, a FIFO) is said so."""
    name = getattr(args, "scenario", None)
    if name is None:
        return
    path = Path(name)
    if path.exists() and not path.is_file() and not path.is_dir():
        raise UsageError(f"scenario file {name!r} is not a regular file (a device, a pipe or a socket)")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status (0 ok, 1 a check failed, 2 bad input, 130 interrupted).

    Each warning raised on the way is printed once, as one line
    ``musculo: warning: ...`` on standard error (a
    :class:`~musculo.MusculoWarning` as ``field: problem``, others with their
    kind first); a :class:`~musculo.SetupNote` (what was done with a user's
    model) as ``musculo: note: ...``; with ``--quiet``, neither. Ctrl-C
    stops the command with one line ``musculo: interrupted: ...`` saying
    what it kept, and no traceback.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status.
    """
    try:
        args = _parse(argv)
    except UsageError as exc:  # one line naming the option
        return _fail(str(exc))
    except SystemExit as exc:  # --help and --version (0)
        return exc.code if isinstance(exc.code, int) else 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted: {NOTHING_WRITTEN}", file=sys.stderr)
        return INTERRUPTED
    with warnings.catch_warnings():
        warnings.simplefilter("always", MusculoWarning)
        shown: list[str] = []
        warnings.showwarning = _shower(args, warnings.showwarning, shown)
        try:
            return _dispatch(args)
        except KeyboardInterrupt:
            print(f"{PROG}: interrupted: {args.kept_}", file=sys.stderr, flush=True)
            return INTERRUPTED
        finally:
            if len(shown) > MAX_WARNINGS:
                print(
                    f"{PROG}: warning: {len(shown) - MAX_WARNINGS} more warnings not shown", file=sys.stderr
                )


def _shower(args: argparse.Namespace, original: Callable, shown: list[str]) -> Callable:
    """A ``warnings.showwarning`` printing each warning once as one line (none with ``--quiet``)."""
    noted: list[str] = []

    def show(message, category, filename, lineno, file=None, line=None):
        if file is not None:  # written somewhere else on purpose
            return original(message, category, filename, lineno, file, line)
        if args.quiet:
            return None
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
        return None

    return show


def _dispatch(args: argparse.Namespace) -> int:
    try:
        _check_scenario_file(args)
        return args.command_.execute(args)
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
