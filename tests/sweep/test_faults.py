"""Sweeps under faults: killed at random moments, two at once, a file holding a run twice."""

import csv
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import musculo
from musculo.cli import main
from musculo.files import locked
from musculo.sweep import read_results, run_sweep

SRC = Path(__file__).resolve().parents[2] / "src"
GRID = [
    "--grid",
    "controller.delay=0.1..0.4+0.1",
    "--grid",
    "estimate.mass=" + ",".join(f"[{m},0.95]" for m in (1.2, 1.4, 1.678, 1.9, 2.1)),
]
N_RUNS = 20
#: Kills per test; each comes once the results file holds a few more rows than before it started
#: (a moment of the sweep's own progress, never of the clock), so it always falls inside the sweep.
#: Two: the second kills a sweep that resumed the first one's file, and resumes are resumed too.
KILLS = 2
#: The longest a test that waits for a sweep's progress may take, s (pytest-timeout fails it then):
#: ample on a machine four times slower than a loaded one.
PATIENCE = 600


def _env():
    return {**os.environ, "PYTHONPATH": str(SRC), "MPLBACKEND": "Agg"}


def _sweep(out, *extra, scenario="swing-up"):
    return [
        sys.executable,
        "-m",
        "musculo",
        "sweep",
        str(scenario),
        *GRID,
        "--out",
        str(out),
        "--quiet",
        *extra,
    ]


def _short(tmp_path):
    """The swing-up run for 2 s: the sweeps' files and faults are the same, the runs five times shorter."""
    path = tmp_path / "short.toml"
    path.write_text('base = "swing-up"\n[task]\nduration = 2.0\n')
    return path


def _rows(path) -> int:
    """Complete result rows in the file so far."""
    try:
        return max(0, path.read_bytes().count(b"\n") - 1)
    except FileNotFoundError:
        return 0


def _check_results_file(path):
    """Complete lines are as wide as the header; only the last may be cut short (recovered on resume)."""
    raw = path.read_bytes()
    lines = raw.decode("utf-8").split("\n")
    complete, partial = lines[:-1], lines[-1]
    rows = list(csv.reader(complete))
    assert rows and all(len(r) == len(rows[0]) for r in rows)
    indices = [int(r[0]) for r in rows[1:]]
    assert len(set(indices)) == len(indices)
    return partial


def _kill_after_rows(command, path, rows: int) -> bool:
    """Run ``command``; SIGKILL it once ``path`` holds ``rows`` complete rows. True if it was killed."""
    proc = subprocess.Popen(command, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        # a sweep that hangs is the test's timeout to catch, not a moment to kill at
        while proc.poll() is None and _rows(path) < rows:
            time.sleep(0.001)
        if proc.poll() is not None:
            return False
        proc.send_signal(signal.SIGKILL)
        return True
    finally:
        proc.wait()


@pytest.mark.timeout(PATIENCE)
def test_sweep_killed_at_random_moments_resumes_to_the_uninterrupted_file(tmp_path, check_whole, capsys):
    # the uninterrupted sweep first (in this process: the command's own code): the reference file
    short = _short(tmp_path)
    whole = tmp_path / "whole.csv"
    assert main(_sweep(whole, scenario=short)[3:]) == 0
    capsys.readouterr()
    out = tmp_path / "killed" / "s.csv"
    out.parent.mkdir()
    rng = random.Random(5)
    for _ in range(KILLS):
        # a few chunks (of two runs) beyond what the file holds: the sweep is killed inside its run
        target = _rows(out) + rng.randint(1, 4)
        assert target < N_RUNS
        assert _kill_after_rows(_sweep(out, "--chunk", "2", scenario=short), out, target)
        _check_results_file(out)
    # the last resume runs to the end (in this process, as the reference: the command's own code)
    status = main(_sweep(out, "--chunk", "2", "--plot", scenario=short)[3:])
    assert status == 0, capsys.readouterr().err
    assert _check_results_file(out) == ""
    files = check_whole(out.parent)
    assert "tmp" not in files or all(p.suffix == ".png" for p in files["tmp"])
    rows = read_results(out)
    assert sorted(r["index"] for r in rows) == list(range(N_RUNS))
    # the same rows as the sweep nobody interrupted
    assert sorted(rows, key=lambda r: r["index"]) == read_results(whole)


@pytest.mark.timeout(PATIENCE)
def test_two_sweeps_on_one_file_run_each_point_once(tmp_path):
    out = tmp_path / "s.csv"
    short = _short(tmp_path)
    procs = [
        subprocess.Popen(
            _sweep(out, "--chunk", "1", scenario=short),
            env=_env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(2)
    ]
    results = [(p.wait(), p.stderr.read()) for p in procs]
    for p in procs:
        p.stdout.close()
        p.stderr.close()
    codes = sorted(code for code, _ in results)
    assert codes in ([0, 0], [0, 2])
    for code, err in results:
        if code == 2:
            assert "in use" in err and str(out) in err and len(err.strip().splitlines()) == 1
    rows = read_results(out)
    assert sorted(r["index"] for r in rows) == list(range(N_RUNS))


def test_a_sweep_on_a_file_in_use_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "s.csv"
    with locked(out):
        assert main(_sweep(out)[3:]) == 2
    err = capsys.readouterr().err
    assert "in use" in err and "out" in err
    assert not out.exists()


def test_resume_refuses_a_file_that_holds_a_run_twice(tmp_path):
    base = musculo.load_scenario("swing-up").with_overrides({"task.duration": 0.3}, controller="proposed")
    grid = {"controller.delay": [0.0, 0.1, 0.2]}
    path = tmp_path / "s.csv"
    run_sweep(base, grid, out=path, progress=False)
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:3]) + lines[2])  # header, run 0, run 1, run 1 again
    with pytest.raises(musculo.ResultsFileError, match=r"s\.csv holds run 1 twice") as err:
        run_sweep(base, grid, out=path, progress=False)
    assert err.value.field == "out"


@pytest.mark.parametrize(
    ("name", "damage", "line", "words"),
    [
        ("r.csv", lambda lines: b"".join(lines[:2]) + b"\x89PNG\xff\xfe\n" + b"".join(lines[2:]), 3, "UTF-8"),
        ("r.csv", lambda lines: b"".join(lines[:2]) + lines[2][:30] + b"\n" + lines[3], 3, "cells"),
        ("r.jsonl", lambda lines: lines[0] + b'{"index": 1, "sce\n' + lines[2], 2, "not a JSON row"),
        ("r.jsonl", lambda lines: lines[0] + b"[1, 2]\n" + lines[2], 2, "object"),
    ],
)
def test_a_damaged_results_file_is_refused_naming_the_file_and_the_line(tmp_path, name, damage, line, words):
    """Reading it and resuming a sweep on it: one line, and the file left as it was."""
    base = musculo.load_scenario("swing-up").with_overrides({"task.duration": 0.3}, controller="proposed")
    grid = {"controller.delay": [0.0, 0.1, 0.2]}
    path = tmp_path / name
    run_sweep(base, grid, out=path, progress=False)
    path.write_bytes(damage(path.read_bytes().splitlines(keepends=True)))
    before = path.read_bytes()
    with pytest.raises(musculo.ResultsFileError) as err:
        read_results(path)
    assert f"{path}, line {line}: " in str(err.value) and words in str(err.value)
    assert "\n" not in str(err.value)
    with pytest.raises(musculo.ResultsFileError) as err:
        run_sweep(base, grid, out=path, progress=False)
    assert err.value.field == "out" and f"{path}, line {line}: " in str(err.value)
    assert path.read_bytes() == before
