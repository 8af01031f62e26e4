"""A first ``musculo run`` on a cold cache: run uncompiled while a second process compiles.

numba compiles the closed loop of a muscle model and plant the first time it
runs on a machine, some 15-25 s of CPU, and caches it; later runs load it in
about a second. The same loop run uncompiled (plain Python,
``NUMBA_DISABLE_JIT=1``) computes the same numbers to the bit (the kernel's
tests hold the loop to it, ``tests/cli/test_first_run.py`` a whole run's
files), and a 10 s swing-up of ideal muscles takes it some 2-3 s.

So a ``musculo run`` whose loop this machine has not compiled yet, and that
is short enough to run uncompiled quickly (:data:`MAX_STEPS`), runs
uncompiled, and a second process compiles its loop meanwhile: it runs the
same command into a temporary folder, which it removes, and the cache then
holds the loop for the next runs. That process does not outlive its compile;
stopping it costs nothing but a later compile.

What has been compiled is remembered in a ledger, one small JSON file per
muscle model and plant (:func:`ledger`), beside the package's numba cache:
an entry holds only while the compiled sources are those it was written for
(:func:`musculo._sources.compiled_digest`), under the same
``NUMBA_CACHE_DIR``, and while the numba cache file it names exists. A
compiled ``musculo run`` writes its entry too. A wrong entry costs time,
never a number: the run compiles as it always did.

``MUSCULO_FIRST_RUN`` chooses: ``auto`` (the default, as above), ``compiled``
(always compile in this process, as a run within Python does) or
``uncompiled`` (run uncompiled, and start no second process).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from .._sources import PACKAGE, package_digest
from ..errors import MusculoError
from ..files import write_text

__all__ = [
    "FIRST_RUN_VARIABLE",
    "MAX_STEPS",
    "FirstRun",
    "entry_state",
    "key_of",
    "ledger",
    "mark_compiled",
    "plan",
    "writable",
]

#: The environment variable that chooses (see the module docstring).
FIRST_RUN_VARIABLE = "MUSCULO_FIRST_RUN"
_CHOICES = ("auto", "compiled", "uncompiled")
#: The longest run (control samples x integration substeps) that runs uncompiled
#: rather than waiting for its compile, by muscle model: some 8 s uncompiled on one
#: core (ideal muscles 0.25 ms a step, Hill-type ones 0.6 ms), where compiling
#: takes 15-25 s.
MAX_STEPS = {"ideal": 30_000, "hill": 12_000}
#: Seconds after which a compiling process that said it started is no longer waited for.
COMPILE_TIMEOUT_S = 600.0
_PREFIX = "musculo-compiled-"


def key_of(plant: str, hill: bool) -> str:
    """The ledger's key of a run: ``"builtin-ideal"``, ``"mujoco-hill"``..."""
    return f"{plant}-{'hill' if hill else 'ideal'}"


def ledger(folder: Path | None = None) -> Path:
    """The ledger's folder: the package's ``__pycache__``, where musculo's numba cache lives.

    Where the package's folder cannot be written (an installation that is
    not one's own), ``$XDG_CACHE_HOME/musculo`` (default ``~/.cache/musculo``).
    """
    if folder is not None:
        return folder
    here = PACKAGE / "__pycache__"
    if writable(here):
        return here
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "musculo"


def writable(folder: Path) -> bool:
    """Whether ``folder`` can be written, or made where it does not exist yet."""
    folder = Path(folder)
    while not folder.exists():
        if folder.parent == folder:
            return False
        folder = folder.parent
    return folder.is_dir() and os.access(folder, os.W_OK | os.X_OK)


def _entry(key: str, folder: Path | None) -> Path:
    return ledger(folder) / f"{_PREFIX}{key}.json"


def _context() -> dict:
    return {
        "digest": package_digest(),
        "numba_cache_dir": os.environ.get("NUMBA_CACHE_DIR", ""),
        "package": str(PACKAGE),
    }


def entry_state(key: str, folder: Path | None = None, *, now: float | None = None) -> str | None:
    """``"compiled"``, ``"compiling"`` or None (nothing known) for the loop of ``key``.

    ``"compiled"``: a compiled run wrote the entry, for these sources and
    this ``NUMBA_CACHE_DIR``, and the cache file it names exists.
    ``"compiling"``: a process said it is compiling it, is still alive and
    started less than :data:`COMPILE_TIMEOUT_S` ago.
    """
    try:
        entry = json.loads(_entry(key, folder).read_text())
        if not isinstance(entry, dict) or {k: entry.get(k) for k in _context()} != _context():
            return None
        if entry.get("state") == "compiled":
            return "compiled" if Path(str(entry["index"])).is_file() else None
        if entry.get("state") == "compiling":
            started = float(entry["started"])
            if (time.time() if now is None else now) - started > COMPILE_TIMEOUT_S:
                return None
            os.kill(int(entry["pid"]), 0)  # OSError when it is gone
            return "compiling"
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return None


def _write(key: str, folder: Path | None, **fields) -> None:
    """Write the entry of ``key`` (whole, or not at all); a ledger that cannot be written is ignored."""
    try:
        ledger(folder).mkdir(parents=True, exist_ok=True)
        write_text(_entry(key, folder), json.dumps({**_context(), **fields}) + "\n")
    except OSError:
        pass


def mark_compiled(key: str, folder: Path | None = None) -> None:
    """After a compiled run of ``key``: note the numba cache file that now holds its loop.

    Nothing is written if numba does not cache the loop (no cache folder it
    can write): the next run compiles again, and is never run uncompiled.
    """
    from .._jit import cache_index
    from ..sim._loop import closed_loop

    index = cache_index(closed_loop)
    if index is not None:
        _write(key, folder, state="compiled", index=str(index))


def _forget(key: str, folder: Path | None) -> None:
    try:
        _entry(key, folder).unlink(missing_ok=True)
    except OSError:
        pass


@dataclass(frozen=True)
class FirstRun:
    """A run that goes uncompiled while its loop is compiled elsewhere (:func:`plan`).

    Attributes
    ----------
    key : str
        The ledger's key (:func:`key_of`).
    steps : int
        Control samples x substeps of the run.
    compile : bool
        Whether to start the second process (not when one is already
        compiling this loop, nor with ``MUSCULO_FIRST_RUN=uncompiled``).
    argv : tuple of str
        The command's arguments, for the second process.
    """

    key: str
    steps: int
    compile: bool
    argv: tuple[str, ...]

    def start(self) -> None:
        """Start the second process (if asked), then switch this process's numba off.

        Must come before any compiled module of musculo is imported
        (:func:`plan` checks that numba is not loaded yet).
        """
        if self.compile:
            env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
            env[FIRST_RUN_VARIABLE] = "compiled"
            code = (
                "import sys; from musculo.cli.first_run import compile_main; "
                "sys.exit(compile_main(sys.argv[1:]))"
            )
            argv = [sys.executable, "-c", code, self.key, *self.argv]
            try:
                subprocess.Popen(
                    argv,
                    env=env,
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                    start_new_session=True,
                )
            except OSError:
                pass
        os.environ["NUMBA_DISABLE_JIT"] = "1"

    def message(self) -> str:
        """What the run says on standard error before it starts."""
        plant, _, muscles = self.key.partition("-")
        then = (
            "while a second process compiles it for the next runs"
            if self.compile
            else "as MUSCULO_FIRST_RUN asks"
            if os.environ.get(FIRST_RUN_VARIABLE) == "uncompiled"
            else "while another process compiles it"
        )
        return (
            f"the loop of {muscles} muscles on the {plant} plant is not compiled on this machine yet: "
            f"this run goes uncompiled (the same numbers, to the bit) {then}"
        )


def plan(args, *, numba_loaded: bool | None = None, folder: Path | None = None) -> FirstRun | None:
    """A :class:`FirstRun` for ``musculo run`` with ``args``, or None to compile as usual.

    None when ``MUSCULO_FIRST_RUN=compiled``, when numba is already loaded
    in this process (``numba_loaded``, default: whether it is; its
    compiled functions are made then), when ``NUMBA_DISABLE_JIT`` is set by
    the user, for a scenario this cannot read (the run says what is wrong),
    where the ledger cannot be written, for a run longer than
    :data:`MAX_STEPS`, and when the ledger says the loop is compiled.
    """
    choice = os.environ.get(FIRST_RUN_VARIABLE, "auto") or "auto"
    if choice not in _CHOICES:
        raise MusculoError(f"must be one of {', '.join(_CHOICES)}, got {choice!r}", field=FIRST_RUN_VARIABLE)
    if numba_loaded is None:
        numba_loaded = "numba" in sys.modules
    if choice == "compiled" or numba_loaded or os.environ.get("NUMBA_DISABLE_JIT"):
        return None
    from ..config.load import load_scenario

    try:
        scenario = load_scenario(args.scenario)
        scenario.controller(args.controller)
    except MusculoError:
        return None
    if not writable(ledger(folder)):
        return None  # what is compiled could not be remembered: every run would go uncompiled
    hill = scenario.hill is not None
    steps = round(scenario.task.duration / scenario.sim.control_period) * scenario.sim.substeps
    key = key_of(args.plant, hill)
    if choice == "auto" and steps > MAX_STEPS["hill" if hill else "ideal"]:
        return None
    state = entry_state(key, folder)
    if choice == "auto" and state == "compiled":
        return None
    return FirstRun(key, steps, choice == "auto" and state is None, tuple(args.argv_))


def compile_main(argv: list[str]) -> int:
    """The second process: run ``musculo run ARGV`` compiled, into a temporary folder it removes.

    ``argv`` is the ledger's key, then the command's arguments. The entry
    says "compiling" while it runs and "compiled" after
    (:func:`mark_compiled`, by the run itself); it is removed if the run
    fails.
    """
    from . import main

    key, *rest = argv
    _write(key, None, state="compiling", pid=os.getpid(), started=time.time())
    with tempfile.TemporaryDirectory(prefix="musculo-compile-") as tmp:
        status = main([*rest, "--out", str(Path(tmp) / "run"), "--quiet"])
    if entry_state(key) != "compiled":
        _forget(key, None)
    return status
