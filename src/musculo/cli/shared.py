"""The options several commands share, each defined once: a flag reads and behaves the same everywhere.

* the plant: ``--plant``, ``--model`` and how to read the model
  (``--end-site``, ``--end-offset``, ``--axis-tolerance``,
  ``--model-options``, ``--allow-horizontal``), built into one
  :class:`musculo.Plant` by :func:`plant`;
* ``-o/--out``, what the command writes (:func:`add_out`, :func:`out_folder`,
  :func:`out_file`; every default inside ``out/``, :func:`default_out`);
* ``--controller`` (:func:`add_controller`; repeated or KIND,KIND where a
  command runs several, :func:`controllers`);
* ``--quiet`` (:func:`add_quiet`): no notes, warnings or progress lines;
  :func:`progress` is the sink of a command's progress lines;
* ``--workers``, ``--seed``, and the cluster (``--scheduler``,
  ``--connect-timeout``, :func:`check_cluster`).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from ..config.controller import KINDS
from ..errors import MusculoError
from ..files import safe_stem
from .parsing import (
    UsageError,
    as_number,
    excludes,
    flag_of,
    given,
    kind,
    kinds,
    needs,
    number,
    option,
    seed,
    switch,
    whole,
)

MUJOCO_MISSING = 'mujoco is not installed: pip install "musculo[mujoco]"'
#: Where the default output names go.
DEFAULT_FOLDER = Path("out")
#: Suffixes of files: an ``--out`` that names a folder must not end in one.
FILE_SUFFIXES = frozenset(
    {".csv", ".json", ".jsonl", ".ndjson", ".parquet", ".pq", ".png", ".gif", ".mp4", ".xml", ".mjcf"}
    | {".toml", ".md", ".txt", ".npz"}
)


def require_mujoco() -> None:
    try:
        import mujoco  # noqa: F401
    except ImportError:
        raise UsageError(MUJOCO_MISSING) from None


# --------------------------------------------------------------------------
# -o/--out
# --------------------------------------------------------------------------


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


def add_out(p, *, what: str, shown: str, folder: bool = True):
    """``-o/--out``: the folder (``folder``) or file the command writes."""
    option(p, "-o", "--out", metavar="DIR" if folder else "FILE", type=Path, shown=shown, help=what)


def out_folder(args: argparse.Namespace, *default: str) -> Path:
    """The folder a command writes: ``--out``, checked, or :func:`default_out` of ``default``."""
    if not given(args, "out"):
        return default_out(*default)
    out = args.out
    if out.suffix.lower() in FILE_SUFFIXES:
        raise UsageError(f"--out: {args.command} writes a folder, got the file name {str(out)!r}")
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: {str(out)!r} is a file, not a folder")
    return out


def out_file(args: argparse.Namespace, suffixes: Sequence[str], default: Path) -> Path:
    """The file a command writes: ``--out``, with one of ``suffixes``, or ``default``."""
    if not given(args, "out"):
        return default
    out = args.out
    if out.suffix.lower() not in suffixes:
        raise UsageError(f"--out: {args.command} writes {' or '.join(suffixes)} files, got {str(out)!r}")
    if out.is_dir():
        raise UsageError(f"--out: {str(out)!r} is a folder; give a file name ending in {out.suffix}")
    return out


# --------------------------------------------------------------------------
# --controller, --seed, --quiet, --workers
# --------------------------------------------------------------------------


def add_controller(p, *, many: bool = False, default=None, shown: str | None = None, what: str = ""):
    """``--controller KIND``; where a command runs several, repeat it or give KIND,KIND."""
    names = ", ".join(KINDS)
    if many:
        help = f"controller kinds ({names}), repeated or separated by commas{what}"
        extra = {"action": "append", "type": kinds, "metavar": "KIND[,KIND]"}
    else:
        help, extra = f"controller kind ({names}){what}", {"type": kind, "metavar": "KIND"}
    option(p, "--controller", default=default, shown=shown, help=help, **extra)


def controllers(args: argparse.Namespace) -> list[str]:
    """The kinds of a ``many`` ``--controller``, in order, each once."""
    found = [k for group in args.controller for k in group]
    if len(set(found)) != len(found):
        raise UsageError(f"--controller: a kind is given twice in {','.join(found)}")
    return found


def add_seed(p, what: str) -> None:
    option(p, "--seed", type=seed, default=0, metavar="S", help=f"{what}, a whole number in [0, 2**32)")


def add_quiet(p) -> None:
    switch(p, "--quiet", help="no notes, warnings or progress lines on standard error (errors still)")


def progress(args: argparse.Namespace, label: str) -> Callable[[str], None]:
    """A sink for progress lines ``LABEL: ...`` on standard error (silent with ``--quiet``)."""

    def say(message: str) -> None:
        if not args.quiet:
            print(f"{label}: {message}", file=sys.stderr, flush=True)

    return say


#: Seconds a first run may take before it says it is compiling, and between its progress lines.
COMPILE_NOTE_S = 3.0


class compiling:
    """Say on standard error, while a first run is slow, that the loop is being compiled.

    Numba compiles the closed loop for this machine on the first run of each
    muscle model and plant in a cache (some 20 s of CPU for ideal muscles,
    30 s for Hill-type ones); later runs load it in about a second. A first run that has not
    finished after :data:`COMPILE_NOTE_S` says so, then the time so far every
    few seconds, until it returns (nothing with ``--quiet``, nothing when it
    is quick).

    Parameters
    ----------
    args : argparse.Namespace
        The command's arguments (``--quiet``).
    label : str
        The command's name, heading each line.
    uncompiled : bool
        The run goes uncompiled (:mod:`musculo.cli.first_run`), which it
        has said: nothing to say here.
    """

    def __init__(self, args: argparse.Namespace, label: str, *, uncompiled: bool = False):
        import threading

        self._label = label
        self._quiet = bool(getattr(args, "quiet", False)) or uncompiled
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)

    def _watch(self) -> None:
        import time

        start = time.monotonic()
        if self._done.wait(COMPILE_NOTE_S):
            return
        print(
            f"{self._label}: compiling the loop for this machine, some 20-30 s (the first run of these "
            "muscles on this plant; later runs load it from the cache)...",
            file=sys.stderr,
            flush=True,
        )
        while not self._done.wait(5.0):
            print(
                f"{self._label}: still compiling, {time.monotonic() - start:.0f} s",
                file=sys.stderr,
                flush=True,
            )

    def __enter__(self):
        if not self._quiet:
            self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._done.set()
        if self._thread.is_alive():
            self._thread.join()


def add_workers(p) -> None:
    option(p, "--workers", type=whole(1), metavar="N", shown="all cores", help="local threads")


# --------------------------------------------------------------------------
# a dask cluster
# --------------------------------------------------------------------------


def _address(text: str) -> str:
    from ..sweep.cluster import check_address

    try:
        check_address(text)
    except MusculoError as exc:
        raise argparse.ArgumentTypeError(exc.problem) from None
    return text


def _connect_timeout(text: str) -> float:
    from ..sweep.cluster import check_connect_timeout

    try:
        return check_connect_timeout(as_number(text))
    except MusculoError as exc:
        raise argparse.ArgumentTypeError(exc.problem) from None


def add_cluster(p) -> None:
    """``--scheduler ADDRESS`` and ``--connect-timeout S``: chunks on a running dask cluster."""
    from ..config.bounds import CONNECT_TIMEOUT, MAX_CONNECT_TIMEOUT

    option(
        p,
        "--scheduler",
        type=_address,
        metavar="ADDRESS",
        shown="the local cores",
        help="run the chunks on a running dask scheduler, tcp://HOST:PORT or tls://HOST:PORT",
    )
    option(
        p,
        "--connect-timeout",
        type=_connect_timeout,
        metavar="S",
        default=CONNECT_TIMEOUT,
        shown=f"{CONNECT_TIMEOUT:g}",
        help=f"with --scheduler: seconds to reach it and hear it answer, at most {MAX_CONNECT_TIMEOUT:g}",
    )


def check_cluster(args: argparse.Namespace) -> None:
    needs(args, "connect_timeout", without="scheduler")
    excludes(args, "workers", other="scheduler", because="a cluster's workers run each chunk on one thread")


# --------------------------------------------------------------------------
# the plant
# --------------------------------------------------------------------------

#: How to read a user's model: these options need ``--model``.
MODEL_OPTIONS = ("end_site", "end_offset", "axis_tolerance", "model_options", "allow_horizontal", "hold")


def _end_offset(text: str) -> list[float]:
    """A type: X,Y,Z in m."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected X,Y,Z in m (e.g. 0.5,0,0), got {text!r}")
    return values


def add_plant(p, what: str = "", model_help: str = "with --plant mujoco: your own MJCF model file") -> None:
    """The plant options: ``--plant``, ``--model`` and how to read the model (:func:`plant`)."""
    from ..config.bounds import AXIS_TOLERANCE as DEFAULT_AXIS_TOLERANCE

    option(p, "--plant", choices=("builtin", "mujoco"), default="builtin", help=f"plant to integrate{what}")
    option(p, "--model", metavar="MJCF", shown="the scenario's arm exported", help=model_help)
    option(
        p,
        "--end-site",
        metavar="NAME",
        shown="'tip', else 'end_point'",
        help="with --model: the name of the end-point site",
    )
    option(
        p,
        "--end-offset",
        metavar="X,Y,Z",
        type=_end_offset,
        shown="the end site",
        help="with --model: the end point in the frame of the body the elbow turns, m (not with --end-site)",
    )
    option(
        p,
        "--axis-tolerance",
        metavar="DEG",
        type=number(above=0.0, high=90.0),
        shown=f"{DEFAULT_AXIS_TOLERANCE:g}",
        help="with --model: the largest angle between the two hinge axes, deg",
    )
    switch(
        p,
        "--model-options",
        help="with --model: keep its timestep and integrator (default: Ts / substeps and RK4)",
    )
    switch(
        p,
        "--allow-horizontal",
        help="with --model: run it even if its gravity does not act in its plane of motion",
    )
    option(
        p,
        "--hold",
        metavar="JOINT,...",
        shown="none",
        help="with --model: fix these joints at the model's default angle ('off-chain': every joint off the "
        "path to the end point); the model is then read as a chain",
    )


def plant(args: argparse.Namespace):
    """The plant of ``--plant/--model/--end-site/...``, checked, as one :class:`musculo.Plant`.

    A user's model is read and checked once, here.
    """
    from ..run.plant import Plant

    if args.plant == "mujoco":
        require_mujoco()
        if args.model is not None and Path(args.model).is_dir():
            raise UsageError(f"--model: {args.model!r} is a folder, not an MJCF file")
        if args.model is not None and not Path(args.model).is_file():
            raise UsageError(f"--model: file {args.model!r} does not exist")
    elif args.model is not None:
        raise UsageError("--model: does nothing without --plant mujoco")
    for dest in MODEL_OPTIONS:
        if given(args, dest) and args.model is None:
            raise UsageError(
                f"{flag_of(args, dest)}: does nothing without --model (the exported arm's site is "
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
        "hold": args.hold,
    }
    return Plant.mujoco(
        args.model,
        end_site=args.end_site,
        allow_horizontal=bool(args.allow_horizontal),
        **{k: v for k, v in settings.items() if v is not None},
    )
