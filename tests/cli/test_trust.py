"""What the command line promises around the work: --quiet everywhere, Ctrl-C, locked and whole outputs.

In-process (``musculo.cli.main``); what would take long is monkeypatched,
and a lock another process would hold is held by the test itself.
"""

import argparse
import contextlib
import importlib
import io
import os

import pytest

from musculo.cli import INTERRUPTED, build_parser, main
from musculo.files import locked

SHORT = 'base = "swing-up"\nname = "short"\n[task]\nduration = 0.4\n'
#: A run musculo doubts: one warning line without --quiet.
WEAK = SHORT + "[controller]\nalpha_max = 5.0\n"


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main([str(a) for a in argv])
    return status, out.getvalue(), err.getvalue()


def one_line(stderr: str, kind: str = "error") -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith(f"musculo: {kind}: ") and "Traceback" not in stderr
    return lines[0]


@pytest.fixture
def short(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    return path


# --------------------------------------------------------------------------
# --quiet: every command; notes, warnings and progress silenced, errors not
# --------------------------------------------------------------------------


def test_every_command_takes_quiet():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert len(sub.choices) == 10
    for name, p in sub.choices.items():
        assert "quiet" in {a.dest for a in p._actions}, name


def test_quiet_silences_the_warnings_of_run_but_not_its_errors(tmp_path):
    toml = tmp_path / "weak.toml"
    toml.write_text(WEAK)
    status, _, stderr = run(["run", toml, "--out", tmp_path / "loud"])
    assert status == 0 and "controller.alpha_max" in one_line(stderr, "warning")
    status, stdout, stderr = run(["run", toml, "--out", tmp_path / "quiet", "--quiet"])
    assert status == 0 and stderr == "" and "wrote" in stdout
    status, _, stderr = run(["run", toml, "--check", "--tolerance", "-1", "--quiet"])
    assert status == 2 and "--tolerance" in one_line(stderr)


def test_quiet_is_taken_by_the_commands_that_refused_it(tmp_path, short):
    assert run(["scenarios", "--quiet"])[0] == 0
    status, stdout, stderr = run(["stability", short, "--out", tmp_path / "s", "--quiet"])
    assert status == 0 and stderr == "" and (tmp_path / "s" / "stability.json").is_file()


# --------------------------------------------------------------------------
# Ctrl-C: one line saying what was kept, exit 130, no traceback
# --------------------------------------------------------------------------


def _interrupt(*args, **kwargs):
    raise KeyboardInterrupt


def module(name):
    """The module itself (a package may export a function of the same name)."""
    return importlib.import_module(name)


def test_ctrl_c_in_a_run_says_nothing_was_written(tmp_path, short, monkeypatch):
    monkeypatch.setattr(module("musculo.run"), "simulate", _interrupt)
    out = tmp_path / "deep" / "run"
    status, stdout, stderr = run(["run", short, "--out", out])
    assert status == INTERRUPTED == 130
    assert one_line(stderr, "interrupted") == "musculo: interrupted: nothing was written"
    assert stdout == "" and not (tmp_path / "deep").exists()  # nor the folders made for the lock


def test_ctrl_c_in_a_sweep_says_its_rows_are_kept(tmp_path, short, monkeypatch):
    monkeypatch.setattr(module("musculo.sweep.runner"), "run_sweep", _interrupt)
    out = tmp_path / "s.csv"
    status, _, stderr = run(["sweep", short, "--grid", "controller.gamma=140,150", "--out", out, "--quiet"])
    assert status == 130
    assert one_line(stderr, "interrupted") == (
        f"musculo: interrupted: the rows written so far are kept in {out}; run the same command to resume"
    )


def test_ctrl_c_in_an_atlas_and_a_reproduction_names_the_folder(tmp_path, short, monkeypatch):
    monkeypatch.setattr(module("musculo.sweep.atlas"), "run_atlas", _interrupt)
    monkeypatch.setattr(module("musculo.paper.reproduce"), "reproduce", _interrupt)
    atlas = ["atlas", short, "--error-rates", "0", "--samples", "1", "--out", tmp_path / "a"]
    status, _, stderr = run(atlas)
    assert status == 130 and f"kept in {tmp_path / 'a'}; run the same command to resume" in one_line(
        stderr, "interrupted"
    )
    status, _, stderr = run(["reproduce", "--out", tmp_path / "r", "--quiet"])
    assert status == 130 and f"kept in {tmp_path / 'r'}; run the same command" in one_line(
        stderr, "interrupted"
    )
    assert not list(tmp_path.glob("*.lock"))  # the lock went with the command


# --------------------------------------------------------------------------
# a folder in use is refused at once; a folder holds one run's outputs
# --------------------------------------------------------------------------


@pytest.mark.parametrize("argv", [["run", "{short}"], ["reproduce"]], ids=["run", "reproduce"])
def test_a_folder_in_use_is_refused_at_once_writing_nothing(tmp_path, short, monkeypatch, argv):
    monkeypatch.setattr(module("musculo.run"), "simulate", _interrupt)  # never reached
    monkeypatch.setattr(module("musculo.paper.reproduce"), "reproduce", _interrupt)
    out = tmp_path / "same"
    with locked(out):  # as a first command on the same folder holds it
        before = sorted(tmp_path.iterdir())
        status, stdout, stderr = run([*(a.format(short=short) for a in argv), "-o", out])
        assert sorted(tmp_path.iterdir()) == before
    assert status == 2 and stdout == ""
    line = one_line(stderr)
    assert line.startswith(f"musculo: error: --out: {out} is in use by another process"), line
    assert not out.exists()


def test_run_without_plot_removes_the_plot_of_the_run_before(tmp_path, short):
    out = tmp_path / "o"
    assert run(["run", short, "--out", out, "--plot"])[0] == 0
    assert (out / "trajectory.png").is_file()
    (out / "notes.txt").write_text("the user's own")
    assert run(["run", short, "--out", out])[0] == 0
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "notes.txt", "trajectory.csv"]


def test_stability_without_plot_or_chart_removes_those_of_the_run_before(tmp_path, short):
    out = tmp_path / "s"
    chart = ["--chart", "controller.delay=0.1..0.2/2", "--chart", "controller.gamma=120,130"]
    assert run(["stability", short, "--out", out, "--plot", *chart, "--quiet"])[0] == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "chart.csv",
        "chart.png",
        "stability.json",
        "stability.png",
    ]
    assert run(["stability", short, "--out", out, "--quiet"])[0] == 0
    assert sorted(p.name for p in out.iterdir()) == ["stability.json"]


def test_animate_removes_the_temporaries_a_killed_animate_left(tmp_path, short):
    out = tmp_path / "a.gif"
    killed = tmp_path / ".a.gif.k1ll3d00.tmp.gif"  # what replacing() leaves when the process is killed
    other = tmp_path / ".b.gif.k1ll3d00.tmp.gif"  # another file's, perhaps being written now
    killed.write_bytes(b"GIF89a half")
    other.write_bytes(b"GIF89a half")
    argv = ["animate", short, "--controller", "feedforward", "--fps", "1", "--out", out, "--quiet"]
    status, _, stderr = run(argv)
    assert status == 0, stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [other.name, "a.gif", "short.toml"]


# --------------------------------------------------------------------------
# values that start with a minus sign; names of things that are not files
# --------------------------------------------------------------------------


def test_a_value_starting_with_a_minus_is_read_as_the_value(tmp_path):
    argv = ["atlas", "swing-up", "--error-rates", "-0.1,0.1", "--samples", "1", "--out", tmp_path / "a"]
    status, _, stderr = run(argv)
    assert status == 2
    line = one_line(stderr)
    assert line.startswith("musculo: error: --error-rates: must be >= 0") and "-0.1,0.1" in line
    assert "expected one argument" not in line
    status, _, stderr = run(["field", "swing-up", "--gamma-range", "-5,10", "--out", tmp_path / "f"])
    assert status == 2 and "--gamma-range: must be two numbers 0 <= lo < hi" in one_line(stderr)
    assert list(tmp_path.iterdir()) == []


def test_a_device_or_a_pipe_given_as_scenario_is_not_a_regular_file(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    for name in (os.devnull, str(fifo)):
        status, _, stderr = run(["run", name, "--out", tmp_path / "o"])
        assert status == 2
        line = one_line(stderr)
        assert f"scenario file {name!r} is not a regular file" in line and "does not exist" not in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe.toml"]
