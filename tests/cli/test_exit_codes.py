"""Exit codes and one-line messages of the command line: 0 done, 1 ``run --check`` failed, 2 bad input."""

import csv
import json

import pytest

from musculo.cli import DEFAULT_TOLERANCE, main

SHORT = 'base = "swing-up"\nname = "short"\n[task]\nduration = 1.0\n[controller]\ndelay = 0.1\n'
WILD = (
    'base = "swing-up"\nname = "wild"\n[task]\nduration = 1.0\n'
    '[controller]\nkind = "feedback"\nkp = [3000.0, 3000.0]\nkv = [0.0, 0.0]\ndelay = 0.1\n'
)


def one_line(stderr: str, kind: str = "error") -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith(f"musculo: {kind}: ") and "Traceback" not in stderr
    return lines[0]


def write(tmp_path, data, name="s.toml"):
    path = tmp_path / name
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return path


@pytest.mark.parametrize(
    "data, field",
    [
        ("[task]\nduration = 1.0\n".encode("utf-16"), "not a UTF-8 text file"),
        (b"\x80\x81\x82 = 1\n", "not a UTF-8 text file"),
        ('base = ["swing-up"]\n', "base:"),
        ("base = {a = 1}\n", "base:"),
        ('base = "swing-up"\ncontroller = 5\n', "[controller]:"),
        ("[muscles]\nh = {k = 0}\n", "muscles.h:"),
        ("[muscles]\nh = [[], 1, 1, [0, 1]]\n", "muscles.h:"),
        ("[muscles]\na = true\n", "muscles.a:"),
        ("[controller]\ndelay = 9223372036854775807\n", "controller.delay:"),
        ("[task]\nduration = 1e7\n", "task.duration:"),
        ("[controller]\ndelay = 1e5\n", "controller.delay:"),
        ("[controller]\ndelay = 20.0\n", "controller.delay:"),
        ('base = "swing-up"\n[controller]\ngian = 3.0\n', "unknown key 'controller.gian'"),
        ("[controller]\ngamma = 5.0\n", "controller.gamma:"),
    ],
)
@pytest.mark.timeout(120)  # refused, not allocated: a hang fails here (a bound, not a benchmark)
def test_bad_input_is_one_line_exit_2_naming_the_field(tmp_path, capsys, data, field):
    out = tmp_path / "never"
    assert main(["run", str(write(tmp_path, data)), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert field in one_line(captured.err)
    assert captured.out == "" and not out.exists()


def test_a_folder_given_as_scenario_is_called_a_folder(tmp_path, capsys):
    assert main(["run", str(tmp_path)]) == 2
    assert "is a folder" in one_line(capsys.readouterr().err)
    (tmp_path / "dir.toml").mkdir()
    assert main(["run", str(tmp_path / "dir.toml")]) == 2
    assert "is a folder" in one_line(capsys.readouterr().err)


@pytest.mark.parametrize(
    "grids",
    [
        ["controller.delay=0..0.6+1e-9"],
        ["controller.delay=0..0.6/1e9"],
        ["controller.delay=0..0.6+0.001", "controller.gamma=100..150+0.01", "task.duration=1..2+0.5"],
    ],
)
@pytest.mark.timeout(120)  # refused before it is built: building a billion overrides would hang here
def test_a_grid_too_large_is_refused_before_it_is_built(tmp_path, capsys, grids):
    args = ["sweep", "swing-up", "--out", str(tmp_path / "s.csv")]
    assert main([*args, *sum((["--grid", g] for g in grids), [])]) == 2
    line = one_line(capsys.readouterr().err)
    assert "--grid" in line and "more than the limit of 1,000,000" in line
    assert not (tmp_path / "s.csv").exists()


# --------------------------------------------------------------------------
# run --check
# --------------------------------------------------------------------------


def test_check_passes_a_run_within_tolerance_and_fails_one_outside(tmp_path, capsys):
    path = write(tmp_path, SHORT)
    assert main(["run", str(path), "--out", str(tmp_path / "a"), "--check", "--tolerance", "1.0"]) == 0
    assert "check: ok" in capsys.readouterr().out
    # after 1 s the arm is still far from x_d: the default 5 mm is missed
    assert DEFAULT_TOLERANCE == 0.005
    assert main(["run", str(path), "--out", str(tmp_path / "b"), "--check"]) == 1
    out = capsys.readouterr().out
    error = json.loads((tmp_path / "b" / "metrics.json").read_text())["steady_state_error_m"]
    assert error > DEFAULT_TOLERANCE and "check: FAILED: steady-state error" in out
    # without --check the same run exits 0
    assert main(["run", str(path), "--out", str(tmp_path / "c")]) == 0


def test_a_diverged_run_exits_0_saying_so_and_1_with_check(tmp_path, capsys):
    path = write(tmp_path, WILD)
    assert main(["run", str(path), "--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "DIVERGED" in out
    assert json.loads((tmp_path / "a" / "metrics.json").read_text())["diverged"] is True
    assert main(["run", str(path), "--out", str(tmp_path / "b"), "--check", "--tolerance", "10"]) == 1
    assert "check: FAILED: the run diverged" in capsys.readouterr().out


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_a_bad_tolerance_is_refused(tmp_path, capsys, value):
    assert main(["run", "swing-up", "--check", f"--tolerance={value}", "--out", str(tmp_path / "o")]) == 2
    assert "--tolerance" in one_line(capsys.readouterr().err)


# --------------------------------------------------------------------------
# warnings, names, written files
# --------------------------------------------------------------------------


def test_alpha_max_below_the_holding_tension_is_one_warning_line_and_runs(tmp_path, capsys):
    path = write(tmp_path, SHORT + "alpha_max = 5.0\n")
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 0
    captured = capsys.readouterr()
    line = one_line(captured.err, "warning")
    assert "controller.alpha_max: 5 N is below the" in line and "N peak tension" in line
    assert (tmp_path / "o" / "trajectory.csv").exists()


@pytest.mark.parametrize("name", ["../../x", "/tmp/abs", "a/../../b", "..", "."])
def test_a_scenario_name_never_writes_outside_the_output_folder(tmp_path, monkeypatch, capsys, name):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    path = write(tmp_path, SHORT.replace('name = "short"', f"name = {json.dumps(name)}"))
    assert main(["run", str(path)]) == 0
    written = [p for p in tmp_path.rglob("*") if p.is_file() and p != path]
    assert written and all(p.is_relative_to(work / "out") for p in written), written
    meta = json.loads(next((work / "out").glob("*/metrics.json")).read_text())
    assert meta["scenario"] == name  # the label is kept as given


def test_written_csv_has_plain_newlines_and_no_negative_zero(tmp_path):
    # at rest at t = 0: dx = J dtheta is -0.0 where J is negative
    path = write(tmp_path, SHORT)
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 0
    raw = (tmp_path / "o" / "trajectory.csv").read_bytes()
    assert b"\r" not in raw
    with open(tmp_path / "o" / "trajectory.csv", newline="") as fh:
        cells = [c for row in csv.reader(fh) for c in row]
    assert "-0.0" not in cells and "0.0" in cells
    assert "-0.0" not in (tmp_path / "o" / "metrics.json").read_text().split()


def test_every_warning_is_one_line(monkeypatch, capsys):
    import warnings

    import musculo.cli as cli
    from musculo import SetupWarning
    from musculo.cli import scenarios

    def noisy(args):
        warnings.warn("overflow\n  in a multi-line message", RuntimeWarning, stacklevel=1)
        for _ in range(3):  # the same warning is shown once
            warnings.warn(SetupWarning("too weak", field="controller.alpha_max"), stacklevel=1)
        for i in range(cli.MAX_WARNINGS + 2):
            warnings.warn(SetupWarning(f"number {i}", field="x"), stacklevel=1)
        return 0

    monkeypatch.setattr(scenarios, "execute", noisy)
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines[:2] == [
        "musculo: warning: RuntimeWarning: overflow in a multi-line message",
        "musculo: warning: controller.alpha_max: too weak",
    ]
    assert len(lines) == cli.MAX_WARNINGS + 1
    assert lines[-1] == "musculo: warning: 4 more warnings not shown"  # 9 distinct, 5 shown
