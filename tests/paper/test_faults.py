"""A reproduction killed at any moment leaves only whole files, and running it again completes."""

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

from musculo.config import PAPER_SCENARIOS
from musculo.paper.reproduce import runs_to_make

SRC = Path(__file__).resolve().parents[2] / "src"
#: Kills per test. Each comes a random fraction of a second after a random one of the
#: first progress lines (a run saved, a figure drawn), so it falls while files are
#: being written, however fast the machine.
KILLS = 4
LINES = (1, 14)


def _env():
    return {**os.environ, "PYTHONPATH": str(SRC), "MPLBACKEND": "Agg"}


def _kill_after(command, lines, pause, cwd):
    """Start ``command``, SIGKILL it ``pause`` s after its ``lines``-th progress line; True if killed."""
    proc = subprocess.Popen(
        command, cwd=cwd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    try:
        for _ in range(lines):
            if not proc.stderr.readline():
                break
        time.sleep(pause)
        if proc.poll() is not None:
            return False  # it had finished already
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        return True
    finally:
        proc.stderr.close()
        proc.wait()


def test_reproduce_killed_at_random_moments_leaves_whole_files(tmp_path, check_whole):
    out = tmp_path / "repro"
    command = [sys.executable, "-m", "musculo", "reproduce", "--out", str(out)]
    rng = random.Random(9)
    killed = 0
    for _ in range(KILLS):
        killed += _kill_after(command, rng.randint(*LINES), rng.uniform(0.0, 0.15), tmp_path)
        if out.exists():
            check_whole(out)
    assert killed == KILLS
    done = subprocess.run(command, cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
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
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code], env=_env())
    assert proc.returncode == -signal.SIGKILL and time.perf_counter() - start < 30
    assert path.read_bytes() == b"old"
