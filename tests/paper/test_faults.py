"""A reproduction killed at any moment leaves only whole files, and running it again completes.

The kills are those of the session's ``reproduction`` (tests/conftest.py): each run of
``musculo reproduce`` is killed at a moment of its own progress, never of the clock, so it
falls where it is meant to however fast or loaded the machine is: as a run's files are being
saved, as a figure is being written, between two steps. The reproduction then runs to the end in
the same folder, as a user would rerun it; tests/cli/test_cli.py checks what it wrote.
"""

import os
import signal
import subprocess
import sys
from pathlib import Path

from musculo.config import PAPER_SCENARIOS
from musculo.paper.reproduce import runs_to_make

SRC = Path(__file__).resolve().parents[2] / "src"


def _env():
    return {**os.environ, "PYTHONPATH": str(SRC), "MPLBACKEND": "Agg"}


def test_reproduce_killed_at_random_moments_leaves_whole_files(reproduction, check_whole):
    assert len(reproduction.kills) >= 3
    for kill in reproduction.kills:
        assert kill.killed, f"the reproduction finished before the moment after line {kill.line}"
        assert kill.problem == "", f"killed after line {kill.line} ({kill.moment}): {kill.problem}"
    assert reproduction.status == 0, reproduction.stderr
    out = reproduction.out
    files = check_whole(out)
    assert "tmp" not in files  # the rerun removed what the kills left
    names = {p.name for p in files["png"]}
    assert {f"fig{n:02d}.png" for n in range(3, 3 + 4 * len(PAPER_SCENARIOS))} <= names
    runs = out / "runs"
    per_run = [[p for p in files[kind] if p.parent.parent == runs] for kind in ("json", "csv")]
    assert len(per_run[0]) == len(per_run[1]) == len(runs_to_make())
    metrics = next(p for p in files["csv"] if p.name == "metrics.csv")
    assert len(metrics.read_text().splitlines()) == 1 + len(runs_to_make())
    assert {"metrics.md", "report.md"} <= {p.name for p in files["md"]}


def test_a_killed_write_leaves_the_previous_file(tmp_path):
    """The same at the scale of one file: a writer killed inside ``replacing`` changes nothing."""
    path = tmp_path / "fig.png"
    path.write_bytes(b"old")
    code = (
        "import os, signal\n"
        "from musculo.files import replacing\n"
        f"with replacing({str(path)!r}) as tmp:\n"
        "    tmp.write_bytes(b'half')\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], env=_env(), timeout=600)
    assert proc.returncode == -signal.SIGKILL
    assert path.read_bytes() == b"old"
