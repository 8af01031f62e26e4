"""One grammar of values for --grid and --chart: each form read one way, sizes bounded first, one error."""

import contextlib
import io

import numpy as np
import pytest

from musculo.cli import main
from musculo.config.checks import MAX_RUNS
from musculo.config.ranges import parse_axis, parse_values
from musculo.errors import ScenarioError
from musculo.sweep.grid import parse_grid_option


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main([str(a) for a in argv])
    return status, out.getvalue(), err.getvalue()


@pytest.mark.parametrize(
    "a, b, n", [(0.0, 0.6, 13), (60.0, 280.0, 12), (0.2, 0.8, 3), (1.0, 0.0, 5), (0.3, 0.3, 1)]
)
def test_a_count_is_numpys_linspace_to_the_bit(a, b, n):
    # the charts of earlier versions (A:B:N) were np.linspace: the same values, bit for bit
    assert parse_values(f"{a}..{b}/{n}", "--chart") == np.linspace(a, b, n).tolist()


@pytest.mark.parametrize(
    "text, expected",
    [
        ("0..0.6+0.05", [round(0.05 * i, 10) for i in range(13)]),  # the sweeps of START:STOP:STEP
        ("0.3..0.6+0.05", [0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6]),
        ("0..0.3+0.1", [0.0, 0.1, 0.2, 0.3]),  # 0.3 / 0.1 = 2.9999999999999996: B is still a step
        ("0..1+0.3", [0.0, 0.3, 0.6, 0.9]),  # up to B: 1.2 is past it
        ("5..5+1", [5.0]),
        ("1e-3..1e+1+5", [0.001, 5.001]),  # the sign of an exponent is not the step's +
    ],
)
def test_a_step_runs_from_a_up_to_b_within_a_tolerance(text, expected):
    assert parse_values(text, "--grid") == expected


def test_a_list_keeps_json_values_for_a_grid_and_numbers_for_a_chart():
    assert parse_grid_option("sim.substeps=1,2") == ("sim.substeps", [1, 2])  # whole numbers stay whole
    assert parse_grid_option("estimate.mass=[1.5,1.0],[1.7,0.95]") == (
        "estimate.mass",
        [[1.5, 1.0], [1.7, 0.95]],
    )
    assert parse_axis("controller.kp=22,30", "--chart") == ("controller.kp", [22.0, 30.0])
    with pytest.raises(ScenarioError, match=r"--chart: 'controller.kp=\[1,2\]': each value must be a number"):
        parse_axis("controller.kp=[1,2]", "--chart")


@pytest.mark.parametrize(
    "parse, text, line",
    [
        (
            parse_grid_option,
            "controller.gamma=100:200:50",
            "--grid: 'controller.gamma=100:200:50': A:B:X is no longer read; write 100..200+50 (a step) "
            "or 100..200/3 (a count)",
        ),
        (
            lambda t: parse_axis(t, "--chart", limit=200, old="count"),
            "controller.delay=0:0.6:13",
            "--chart: 'controller.delay=0:0.6:13': A:B:X is no longer read; write 0..0.6/13 (a count) "
            "or 0..0.6+0.05 (a step)",
        ),
        (
            parse_grid_option,
            "controller.delay=a:b",
            "--grid: 'controller.delay=a:b': A:B:X is no longer read; write A..B+S (from A in steps of S "
            "up to B) or A..B/N (N values from A to B)",
        ),
    ],
)
def test_the_colon_form_is_refused_giving_the_new_forms_of_the_same_values(parse, text, line):
    with pytest.raises(ScenarioError) as info:
        parse(text)
    assert str(info.value) == line


@pytest.mark.parametrize(
    "text, words",
    [
        ("k=0..0.6+1e-9", "would be 600,000,001 values, more than the limit of 1,000,000"),
        ("k=0..1/1e11", "would be 100,000,000,000 values, more than the limit of 1,000,000"),
        ("k=0..1e308+1e-300", "more than the limit of 1,000,000"),
        ("k=0..1/2.5", "N must be a whole number"),
        ("k=0..1/1", "one value cannot include both ends"),
        ("k=0..1+0", "the step S must be > 0"),
        ("k=1..0+0.1", "needs B >= A"),
        ("k=nan..1+0.1", "A must be a finite number"),
        ("k=0..x/3", "B must be a number"),
        ("k=0..1", "a range is A..B/N or A..B+S"),
        ("k=", "expected KEY=VALUES"),
        ("=0,1", "expected KEY=VALUES"),
    ],
)
def test_every_refusal_is_one_error_type_naming_the_option(text, words):
    for field in ("--grid", "--chart"):
        with pytest.raises(ScenarioError) as info:
            parse_axis(text, field, limit=MAX_RUNS)
        assert info.value.field == field and words in str(info.value)


def test_the_command_line_reads_the_grammar_and_says_the_old_form_in_one_line(tmp_path):
    status, _, stderr = run(
        ["sweep", "swing-up", "--grid", "controller.gamma=100:200:50", "--out", tmp_path / "s.csv"]
    )
    assert status == 2
    assert stderr.strip() == (
        "musculo: error: --grid: 'controller.gamma=100:200:50': A:B:X is no longer read; write 100..200+50 "
        "(a step) or 100..200/3 (a count)"
    )
    argv = [
        "stability",
        "swing-down",
        "--chart",
        "controller.delay=0:0.6:4",
        "--chart",
        "controller.kp=1..2/2",
    ]
    status, _, stderr = run([*argv, "--out", tmp_path / "c"])
    assert status == 2 and stderr.startswith("musculo: error: --chart: 'controller.delay=0:0.6:4': A:B:X")
    status, _, stderr = run([*argv[:3], "controller.delay=0..0.6/201", *argv[4:], "--out", tmp_path / "c"])
    assert status == 2 and "--chart: 'controller.delay=0..0.6/201' would be 201 values" in stderr
    assert list(tmp_path.iterdir()) == []


def test_the_help_says_which_form_is_a_count_and_which_a_step():
    from musculo.cli import build_parser

    for command in ("sweep", "stability"):
        with pytest.raises(SystemExit), contextlib.redirect_stdout(io.StringIO()) as out:
            build_parser().parse_args([command, "--help"])
        text = " ".join(out.getvalue().split())
        assert "/N (N values" in text and "in steps of" in text, command
