"""Fixtures shared by the whole suite."""

import contextlib
import io
import os
import queue
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import NamedTuple

import pytest

# The test modules' compiled code (asserts rewritten by pytest) and the package's are cached in
# __pycache__ even where PYTHONDONTWRITEBYTECODE is set: compiling them again costs each worker of
# the suite some 3 s of its collection. Subprocesses the tests start keep the environment's choice.
sys.dont_write_bytecode = False
# A `musculo run` the tests start compiles as a run within Python does: on a cold cache it would
# otherwise go uncompiled and start a second process compiling (musculo.cli.first_run, whose own
# tests choose for themselves).
os.environ.setdefault("MUSCULO_FIRST_RUN", "compiled")

import musculo  # noqa: E402  (after the line above, so that its modules are cached too)
from musculo.config import REGISTRY  # noqa: E402


@pytest.fixture(scope="session")
def paper_runs():
    """Every registered scenario with each of its controllers, simulated once per session.

    A dict ``{(scenario, kind): Result}``; tests must not modify the results.
    """
    runs = {}
    for name, factory in REGISTRY.items():
        for kind in factory().controller_kinds:
            runs[name, kind] = musculo.simulate(name, kind)
    return runs


@pytest.fixture(scope="session")
def hill_paper_runs():
    """The runs the claims read with default Hill-type muscles, once per session, per activation mapping.

    ``{mapping: {(scenario, kind): Result}}`` (:func:`musculo.paper.hill_section.hill_runs`); the
    warnings of the delayed-feedback runs, which leave their length ranges, are tested elsewhere.
    """
    import warnings

    from musculo.config.hill_params import ACTIVATIONS
    from musculo.paper.hill_section import hill_runs

    out = {}
    for mapping in ACTIVATIONS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", musculo.SetupWarning)
            out[mapping] = hill_runs(mapping)
    return out


#: The thread-count calls of the OpenBLAS builds numpy and scipy bring (and of a plain OpenBLAS).
_OPENBLAS_CALLS = (
    ("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
    ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
    ("openblas_get_num_threads", "openblas_set_num_threads"),
)


def _openblas_threads():
    """(get, set) of the thread count of every OpenBLAS loaded in this process; none off Linux."""
    import ctypes

    import scipy.linalg  # noqa: F401  (scipy loads its own OpenBLAS)

    try:
        maps = Path("/proc/self/maps").read_text().splitlines()
    except OSError:
        return []
    paths = sorted({line.split()[-1] for line in maps if "openblas" in line.split()[-1].lower()})
    found = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get, set_ in _OPENBLAS_CALLS:
            if hasattr(lib, get) and hasattr(lib, set_):
                found.append((getattr(lib, get), getattr(lib, set_)))
                break
    return found


@pytest.fixture(scope="module")
def one_blas_thread():
    """BLAS on one thread for a module's tests (``pytestmark = pytest.mark.usefixtures(...)``).

    For the modules of dense eigenproblems (the delay maps): under pytest-xdist each worker is a
    process of its own, and BLAS threads on top of them outnumber the cores and wait for each other,
    so that an eigenproblem of a tenth of a second takes seconds. The counts are set back after the
    module. Where no OpenBLAS is found (another BLAS, not Linux) nothing changes.
    """
    calls = _openblas_threads()
    before = [get() for get, _ in calls]
    for _, set_ in calls:
        set_(1)
    yield
    for (_, set_), count in zip(calls, before, strict=True):
        set_(count)


def _check_csv(path):
    import csv

    rows = list(csv.reader(path.open(newline="", encoding="utf-8")))
    assert rows, f"{path} is empty"
    width = len(rows[0])
    assert all(len(r) == width for r in rows[1:]), f"{path}: a row does not match the header"
    return rows


def _check_trajectory(path, width=16):
    """A run's trajectory: a header of ``width`` names, then at least one row of ``width`` numbers."""
    import numpy as np

    with path.open(encoding="utf-8", newline="") as fh:
        header = fh.readline()
        assert header.endswith("\n") and len(header.rstrip("\n").split(",")) == width, f"{path}: header"
        try:
            data = np.loadtxt(fh, delimiter=",", ndmin=2)  # every row as wide, every value a number
        except ValueError as exc:
            raise AssertionError(f"{path}: {exc}") from None
    assert data.shape[0] >= 1 and data.shape[1] == width, f"{path}: {data.shape}"


def whole_files(folder):
    """Check that every file under ``folder`` is whole; return them by suffix (see ``check_whole``)."""
    import json

    from matplotlib.image import imread
    from PIL import Image

    from musculo.files import leftovers

    seen = {}
    for path in sorted(folder.rglob("*")):
        if not path.is_file():
            continue
        if path in leftovers(path.parent):
            seen.setdefault("tmp", []).append(path)
            continue
        assert not path.name.startswith("."), f"stray hidden file {path}"
        kind = path.suffix.lstrip(".")
        seen.setdefault(kind, []).append(path)
        if kind == "csv" and path.name == "trajectory.csv":
            _check_trajectory(path)
        elif kind == "csv":
            _check_csv(path)
        elif kind == "json":
            json.loads(path.read_text(encoding="utf-8"))
        elif kind == "png":
            assert imread(path).ndim == 3, path
        elif kind == "gif":
            Image.open(path).load()
        elif kind == "md":
            text = path.read_text(encoding="utf-8")
            assert text.strip(), path
        elif kind == "parquet":
            import pyarrow.parquet as pq

            pq.read_table(path)
        elif kind == "lock":
            pass
        else:
            raise AssertionError(f"unexpected file {path}")
    return seen


@pytest.fixture
def check_whole():
    """``check_whole(folder)``: every file under ``folder`` is whole; returns the files by suffix.

    CSV files parse with every row as wide as the header (a trajectory's
    fields are all numbers); JSON loads; PNG and GIF images open; Markdown is
    UTF-8 text; Parquet tables read. Temporaries left by a killed write must be hidden ``.tmp``
    files (:func:`musculo.files.leftovers`); they are returned under ``"tmp"``.
    """
    return whole_files


# --------------------------------------------------------------------------
# killing a command at a moment of its own progress
# --------------------------------------------------------------------------

SRC = Path(__file__).resolve().parents[1] / "src"
#: The longest wait for one progress line or file of a command, s: ample on a machine four
#: times slower than a loaded two-core one (a whole reproduction takes about 20 s there).
PATIENCE = 600.0


def command_env():
    """The environment of a musculo command run from this tree."""
    return {**os.environ, "PYTHONPATH": str(SRC), "MPLBACKEND": "Agg"}


def _writing(folder: Path, before: set) -> bool:
    """True once a file is being written under ``folder`` (a temporary of musculo.files.replacing),
    or a folder not in ``before`` appears there (a run's files are about to be written into it)."""
    from musculo.files import leftovers

    if not folder.is_dir():
        return False
    folders = {folder, *folder.glob("*/"), *folder.glob("*/*/")}
    return bool(folders - before) or any(leftovers(d) for d in folders)


#: When to kill after the chosen progress line: at once (between two steps), or at the next sign of
#: a write (a temporary file, or a new run folder: the write of its files begins).
MOMENTS = ("at once", "writing")


class Kill(NamedTuple):
    """One kill: after which progress line and at what moment (:data:`MOMENTS`), whether the command
    was still running (killed), and why the folder was not whole afterwards (``problem``)."""

    line: int
    moment: str
    killed: bool
    problem: str  # empty when the folder was whole


def kill_at_progress(command, folder: Path, line: int, moment: str, cwd) -> Kill:
    """Run ``command`` and SIGKILL it at a moment of its own progress, never of the clock: after its
    ``line``-th progress line on standard error, at once or at the next sign of a write under
    ``folder`` (``moment``).

    Returns what happened, with the result of checking every file under ``folder`` whole.
    """
    if moment not in MOMENTS:
        raise ValueError(moment)
    proc = subprocess.Popen(
        command, cwd=cwd, env=command_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    lines: queue.Queue = queue.Queue()

    def read():
        for text in proc.stderr:
            lines.put(text)
        lines.put(None)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        for _ in range(line):
            if lines.get(timeout=PATIENCE) is None:
                break
        else:
            if moment == "writing":
                before = {folder, *folder.glob("*/"), *folder.glob("*/*/")} if folder.is_dir() else set()
                deadline = time.monotonic() + PATIENCE
                while proc.poll() is None and time.monotonic() < deadline and not _writing(folder, before):
                    time.sleep(0.0005)
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
        reader.join(PATIENCE)
        proc.stderr.close()
    try:
        if folder.exists():
            whole_files(folder)
        problem = ""
    except AssertionError as exc:
        problem = str(exc) or repr(exc)
    return Kill(line, moment, proc.returncode == -signal.SIGKILL, problem)


class Reproduction(NamedTuple):
    """``musculo reproduce --out out`` run to the end after ``kills``; its status and output."""

    out: Path
    status: int
    stdout: str
    stderr: str
    kills: list


#: The kills of the reproduction before it runs to the end: (progress lines to wait for, moment).
#: Its first nine lines are the runs saved, the next ones the figures drawn; the lines are drawn
#: with a fixed seed so that a run's files, a figure and the gap between two steps are each hit.
_DRAW = random.Random(9)
REPRODUCE_KILLS = (
    (_DRAW.randint(1, 5), "writing"),  # a run's trajectory and metrics being saved
    (_DRAW.randint(9, 11), "writing"),  # a figure being drawn into its file
    (_DRAW.randint(1, 10), "at once"),  # between two steps
)


@pytest.fixture(scope="session")
def reproduction(tmp_path_factory):
    """``musculo reproduce`` once per session, as a user reruns one that was killed.

    First runs of ``python -m musculo reproduce --out OUT`` are killed, each at a moment of
    its progress (REPRODUCE_KILLS, :func:`kill_at_progress`; the folder is checked whole after
    each), then the command runs to the end in this process. tests/paper/test_faults.py
    judges the kills, tests/cli/test_cli.py the finished reproduction.
    """
    from musculo.cli import main

    root = tmp_path_factory.mktemp("reproduction")
    out = root / "out"
    command = [sys.executable, "-m", "musculo", "reproduce", "--out", str(out)]
    kills = [kill_at_progress(command, out, line, moment, root) for line, moment in REPRODUCE_KILLS]
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        status = main(["reproduce", "--out", str(out)])
    return Reproduction(out, status, stdout.getvalue(), stderr.getvalue(), kills)


def _report_section(out: Path, heading: str) -> list[str]:
    """The lines of ``out/report.md`` from the line ``heading`` (a ``## `` heading) to the next ``## ``."""
    report = (out / "report.md").read_text()
    start = report.index(f"\n{heading}\n") + 1
    end = report.find("\n## ", start)
    return report[start : end if end >= 0 else len(report)].splitlines()


@pytest.fixture(scope="session")
def report_section():
    """``report_section(out, heading)``: the lines of the section ``heading`` of ``out/report.md``."""
    return _report_section


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``-n``), every test of the one session's reproduction runs on one worker.

    The reproduction (:func:`reproduction`) is the suite's longest fixture; a
    group keeps the other worker free for the rest instead of making it again.
    """
    for item in items:
        if "reproduction" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("reproduction"))


def pytest_sessionfinish(session, exitstatus):
    """One garbage collection at the end, then the survivors frozen.

    pytest collects five times more after the session to report exceptions raised in ``__del__``;
    over a worker's heap of compiled code and figures each pass takes a third of a second. The one
    pass here still reports them; the five after it find nothing new and skip the frozen heap.
    """
    import gc

    gc.collect()
    gc.freeze()
