"""Compile the later sections' kernels in a second process while this one runs the paper.

numba compiles in one thread of one process, and on a cold cache
``musculo reproduce`` spends most of its time compiling: the closed loop of
ideal muscles for the paper's runs, then, section by section, the
equilibrium solver, the stability maps and the closed loop of Hill-type
muscles (:data:`~musculo.sim._loop.HILL_MUSCLES`, compiled apart from the
ideal one); the sections' batches run through those loops
(``musculo.sim.batch.SINGLE_LOOP_ROWS``), with no batch kernel to compile.
Their machine code is cached on disk (:mod:`musculo._jit`), and a function
finds it there whenever it is first called. So :class:`Warmer` starts a
second Python process that calls those kernels on small problems while the
reproduction compiles and runs the paper's own (:data:`BEFORE`, the
Hill-type muscles' loop among them), and, once the reproduction says the
ideal loop is compiled (:meth:`Warmer.loop_ready`), the field's
(:data:`AFTER`): on two cores the cold reproduction takes about half the
time. On a warm cache (:func:`cached`) there is no second process.

The process writes nothing but numba's cache (whose files numba writes to a
temporary name and renames into place) and, to the reproduction, a line when
it starts and ends each step: a section whose kernels it is compiling right
then waits for them (:meth:`Warmer.wait_for`) rather than compile them a
second time. It ends when the reproduction does, killed or not. Its failures
are its own: the reproduction then compiles what it needs itself.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time

__all__ = ["AFTER", "BEFORE", "WAIT_S", "Warmer", "cached", "main"]

#: The longest a section waits for the second process to finish compiling its kernels, s.
WAIT_S = 120.0

#: What the second process compiles on its own: first the calls the closed loops share, which the
#: reproduction's compile of the ideal loop then finds cached, and the Hill-type muscles' loop (the
#: largest kernel, which does not wait for the ideal one), then the stability maps.
BEFORE = ("loop parts", "hill", "stability")
#: What it compiles once the ideal muscles' closed loop is in the cache: the field, whose section the
#: reproduction then runs last (it runs the stability, Hill-type and atlas sections meanwhile). The
#: sections' batches need no batch kernel: their runs are long enough to go through the single run's
#: loop (``batch.SINGLE_LOOP_ROWS``).
AFTER = ("field",)


def _loop_parts() -> None:
    from ..config.load import load_scenario
    from ..sim._control_law import controller_state, noisy_frame, noisy_tensions
    from ..sim.prepare import prepare, resolve

    # the arguments' types are the loop's (their values do not matter)
    run = prepare(*resolve(load_scenario("swing-up"), "proposed"))
    s, m = run.settings, run.n_muscles
    c = controller_state(s, m)
    noisy_frame(s, c, 0, 0.0, 0.0, 0.0, 0.0)
    noisy_tensions(s, 0, c.tension)


def _field() -> None:
    from ..analysis.field import field_map
    from .field_section import erratum_cases

    field_map("swing-up", "feedforward", grid=3)
    erratum_cases()


def _stability() -> None:
    from ..analysis.stability import stability, stability_chart

    stability("swing-up", "proposed", margin=True, max_delay=0.32)
    stability_chart(
        "swing-up", "proposed", x=("controller.delay", [0.0, 0.3]), y=("controller.gamma", [90.0])
    )


def _hill() -> None:
    from ..config.load import load_scenario
    from ..sim.prepare import prepare, resolve

    # the loop alone: the kernels a run calls after it are the reproduction's first run's
    hill = load_scenario("swing-up").with_overrides({"muscles.hill": {}, "task.duration": 0.5})
    run = prepare(*resolve(hill, "proposed"))
    run.execute(run.allocate())


STEPS = {"loop parts": _loop_parts, "field": _field, "stability": _stability, "hill": _hill}


def _end_with(parent: int) -> None:
    """End this process as soon as ``parent`` (the reproduction's process) is gone."""
    while os.getppid() == parent:
        time.sleep(0.2)
    os._exit(0)


def _killed_with_parent() -> None:
    """On Linux, have the kernel kill this process the moment its parent ends.

    The thread of :func:`_end_with` checks only between Python steps, and numba
    holds the interpreter for seconds while LLVM compiles: a killed
    reproduction's second process went on compiling until the step was over.
    Elsewhere (or where ``prctl`` is not found) that thread alone ends it.
    """
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG


def main(parent: int | None = None) -> int:
    """The second process: :data:`BEFORE`, then, after a line on standard input, :data:`AFTER`.

    It ends when its parent does (a killed reproduction leaves no process behind): ``parent`` is the
    reproduction's process id, which a parent killed before this line ran no longer is (default: the
    parent it has now).
    """
    import warnings

    warnings.simplefilter("ignore")
    parent = os.getppid() if parent is None else int(parent)
    _killed_with_parent()
    if os.getppid() != parent:  # killed while this process started
        return 0
    threading.Thread(target=_end_with, args=(parent,), daemon=True).start()
    for name in BEFORE:
        _step(name)
    if not sys.stdin.readline():  # the reproduction ended (or was killed) first
        return 0
    for name in AFTER:
        _step(name)
    return 0


def _step(name: str) -> None:
    """Run step ``name``, saying on standard output when it starts and when it is over (failed or not)."""
    with contextlib.suppress(OSError, ValueError):
        print(f"start {name}", flush=True)
    with contextlib.suppress(Exception):
        STEPS[name]()
    with contextlib.suppress(OSError, ValueError):
        print(f"done {name}", flush=True)


def cached() -> bool:
    """Whether the cache already holds what the second process would compile: the Hill-type muscles' loop
    and the field's equilibria, the largest of its kernels and the last.

    Where numba's cache cannot be read so (:func:`musculo._jit.cached_signatures`),
    the answer is False and the second process runs (and only loads).
    """
    from .._jit import cache_index, cached_signatures
    from ..analysis.equilibrium import _equilibria
    from ..sim._loop import closed_loop

    if cache_index(_equilibria) is None:
        return False
    return any("HillMuscles(" in sig for sig in cached_signatures(closed_loop))


class Warmer:
    """The second process of a reproduction (see the module docstring); a context manager."""

    def __init__(self) -> None:
        self._process: subprocess.Popen | None = None
        self._told = False
        self._changed = threading.Condition()
        self._started: set[str] = set()
        self._done: set[str] = set()
        self._over = False

    def __enter__(self) -> Warmer:
        from numba import config

        if config.DISABLE_JIT or cached():  # nothing to compile, or nothing left to
            return self
        code = f"import sys; from {__name__} import main; sys.exit(main({os.getpid()}))"  # this process's id
        try:
            self._process = subprocess.Popen(
                [sys.executable, "-c", code],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                text=True,
            )
        except OSError:
            self._process = None
            return self
        threading.Thread(target=self._listen, args=(self._process.stdout,), daemon=True).start()
        return self

    def _listen(self, stream) -> None:
        """Note the steps the process starts and ends, until its output closes."""
        with contextlib.suppress(OSError, ValueError):
            for line in stream:
                what, _, name = line.strip().partition(" ")
                with self._changed:
                    (self._started if what == "start" else self._done).add(name)
                    self._changed.notify_all()
        with self._changed:
            self._over = True
            self._changed.notify_all()

    def wait_for(self, step: str, timeout: float = WAIT_S) -> None:
        """Wait until the process has compiled ``step``, if it is compiling it now (else return at once).

        Compiling the same kernel in both processes at once would cost the
        reproduction more than waiting for the one that started first.
        """
        with self._changed:
            self._changed.wait_for(
                lambda: self._over or step not in self._started or step in self._done, timeout
            )

    @property
    def running(self) -> bool:
        """Whether a second process was started (on a warm cache there is none)."""
        return self._process is not None

    def loop_ready(self) -> None:
        """Tell the process that the closed loop's machine code is in the cache (once; again: nothing)."""
        if self._process is not None and not self._told:
            self._told = True
            with contextlib.suppress(OSError, ValueError):
                self._process.stdin.write("ready\n")
                self._process.stdin.flush()

    def __exit__(self, *exc) -> None:
        if self._process is None:
            return
        with contextlib.suppress(OSError, ValueError):
            self._process.stdin.close()
        # whatever it is still compiling, the reproduction no longer needs
        self._process.terminate()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self._process.wait(timeout=10)
