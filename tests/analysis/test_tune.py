"""Gain tuning: the tuned runs, simulated afresh from the written scenario file, meet the criteria.

Budgets are small and seeded: the swing-up meets its target within the first
few generations; the swing-down search runs in a narrow box around the
registered tuned gains (the default box needs about 1500 runs, which the
benchmark measures), so the test checks the search and the criteria, not the
length of the search.
"""

import contextlib
import dataclasses
import io
import json
import re

import numpy as np
import pytest

import musculo
from musculo.analysis.tune import SETTLING_TOLERANCE, SearchBox, Tuning, TuningError, tune
from musculo.cli import main

#: A box around the gains registered as ``swing-down-tuned``: cheap to search.
NEAR_SWING_DOWN = SearchBox(gamma=(650.0, 850.0), kp=(35.0, 70.0), kv=(1.5, 3.0), ki=(0.04, 0.1))


def converges(result, tolerance=0.002) -> bool:
    """Ends within ``tolerance`` of x_d and still closing in (last second below mid-run)."""
    m = result.metrics()
    if m["diverged"]:
        return False
    e = np.linalg.norm(result.x - np.asarray(result.scenario.task.xd), axis=1)
    return m["final_error_m"] < tolerance and m["steady_state_error_m"] < e[len(e) // 2]


@pytest.fixture(scope="module")
def swing_up_09(tmp_path_factory) -> tuple[Tuning, musculo.Scenario]:
    tuning = tune("swing-up", 0.9, seed=0, budget=64)
    out = tmp_path_factory.mktemp("tune-swing-up")
    assert tuning.save(out) == out
    return tuning, musculo.load_scenario(out / "tuned.toml")


def test_swing_up_tuned_to_0_9_s_settles_then_and_converges(swing_up_09):
    tuning, loaded = swing_up_09
    assert loaded == tuning.scenario  # the file round-trips to the same scenario, every digit
    result = musculo.simulate(loaded, "proposed")
    m = result.metrics()
    assert abs(m["settling_time_s"] - 0.9) <= 0.02 * 0.9
    assert converges(result)
    assert m == tuning.metrics  # the search's batch run and a fresh run agree to the last bit
    # the other controllers are the input's; equal x and y entries without --full
    assert loaded.controller("feedforward") == musculo.load_scenario("swing-up").controller("feedforward")
    c = loaded.controller("proposed")
    assert c.kp[0] == c.kp[1] and c.kv[0] == c.kv[1] and c.ki[0] == c.ki[1]


def test_the_tuning_has_the_surface_of_every_result(swing_up_09, tmp_path):
    tuning, _ = swing_up_09
    gains, reach = tuning.summary().splitlines()
    assert gains.startswith(f"proposed: gamma = {tuning.controller.gamma:.4g} N")
    assert f"settling {tuning.settling_time_s:.3f} s (target 0.900 s)" in reach
    assert reach.endswith(f"{tuning.evaluations} runs in {tuning.wall_time_s:.1f} s")
    assert tuning.to_dict()["evaluations"] == tuning.evaluations
    fig = tuning.plot(path=tmp_path / "search.png")
    assert (tmp_path / "search.png").read_bytes()[:4] == b"\x89PNG"
    settled = [h["settling_time_s"] for h in tuning.history if h["settling_time_s"] is not None]
    drawn = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "run"][0]
    assert list(drawn.get_ydata()) == settled and len(tuning.history) == tuning.evaluations


def test_the_same_seed_gives_the_same_gains(swing_up_09):
    again = tune("swing-up", 0.9, seed=0, budget=64)
    assert again.controller == swing_up_09[0].controller
    assert again.evaluations == swing_up_09[0].evaluations


def test_least_peak_tension_among_the_runs_that_meet_the_target(swing_up_09):
    """Judged here on every run of the search: the answer is the feasible one with the least peak."""
    tuning = swing_up_09[0]
    rows = tuning.history
    assert len(rows) == tuning.evaluations

    def meets(r):
        ts = r["settling_time_s"]
        return (
            not r["diverged"]
            and ts is not None
            and abs(ts - 0.9) <= 0.02 * 0.9
            and r["final_error_m"] <= 0.002
        )

    feasible = [r for r in rows if meets(r)]
    assert len(feasible) == tuning.feasible > 0
    assert tuning.peak_force_N == min(r["peak_force_N"] for r in feasible)
    # and the search did look elsewhere: runs that miss, and feasible runs with more force
    assert len(feasible) < len(rows) and max(r["peak_force_N"] for r in feasible) > tuning.peak_force_N


def test_match_feedforward_on_the_swing_down_equalises_the_settling_times():
    tuning = tune("swing-down", match="feedforward", seed=0, budget=64, box=NEAR_SWING_DOWN)
    ff = musculo.simulate("swing-down", "feedforward").metrics()["settling_time_own_s"]
    assert tuning.target_s == ff
    result = musculo.simulate(tuning.scenario, "proposed")
    tp = result.metrics()["settling_time_s"]
    assert abs(tp - ff) <= 0.05 * min(tp, ff)
    assert result.metrics()["final_error_m"] < 0.002 and converges(result)


def test_registered_tuned_swing_down_meets_the_criteria(paper_runs):
    """``swing-down-tuned`` holds what ``musculo tune swing-down --match feedforward --seed 0`` found."""
    ff = paper_runs["swing-down", "feedforward"].metrics()["settling_time_own_s"]
    tuned = paper_runs["swing-down-tuned", "proposed"]
    m = tuned.metrics()
    assert abs(m["settling_time_s"] - ff) <= SETTLING_TOLERANCE * ff
    assert converges(tuned)
    # the paper's gains miss it by a factor of almost four
    assert paper_runs["swing-down", "proposed"].metrics()["settling_time_s"] > 3 * ff


def test_an_unreachable_settling_time_is_reported_not_answered(tmp_path):
    with pytest.raises(TuningError, match="no gains in the search box settle in 0.200 s") as info:
        tune("swing-up", 0.2, seed=0, budget=48)
    assert info.value.field == "settling_time" and "closest: settling" in str(info.value)
    err = io.StringIO()
    args = ["tune", "swing-up", "--settling-time", "0.2", "--budget", "48", "--out", str(tmp_path)]
    with contextlib.redirect_stderr(err):
        status = main(args)
    assert status == 2
    assert err.getvalue().splitlines()[-1].startswith("musculo: error: --settling-time: no gains")
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_command_line_writes_a_scenario_file_musculo_run_takes(tmp_path):
    out, err = io.StringIO(), io.StringIO()
    args = ["tune", "swing-up", "--settling-time", "0.9", "--budget", "64", "--out", str(tmp_path)]
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(args)
    assert status == 0
    assert any(line.startswith("tune: ") and "runs" in line for line in err.getvalue().splitlines())
    data = json.loads((tmp_path / "tuning.json").read_text())
    assert data["target_settling_time_s"] == 0.9 and data["evaluations"] <= 64
    assert abs(data["settling_time_s"] - 0.9) <= 0.018 and data["final_error_m"] < 0.002
    assert data["wall_time_s"] > 0 and data["settings"]["seed"] == 0
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["run", str(tmp_path / "tuned.toml"), "--out", str(tmp_path / "run")]) == 0
    ran = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert ran["settling_time_s"] == data["settling_time_s"]
    assert ran["peak_force_N"] == data["peak_force_N"]
    assert data["gains"]["gamma"] == musculo.load_scenario(tmp_path / "tuned.toml").controller().gamma


def test_full_searches_x_and_y_gains_apart():
    tuning = tune("swing-up", 0.9, seed=0, budget=64, full=True)
    c = tuning.controller
    assert c.kp[0] != c.kp[1] and c.ki[0] != c.ki[1]
    assert abs(tuning.settling_time_s - 0.9) <= SETTLING_TOLERANCE * 0.9


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(), "match"),  # neither a settling time nor a controller to match
        (dict(settling_time=0.9, match="feedforward"), "match"),
        (dict(match="feedback"), "match"),
        (dict(settling_time=-1.0), "settling_time"),
        (dict(settling_time=10.0), "settling_time"),  # not shorter than the run
        (dict(settling_time=float("nan")), "settling_time"),
        (dict(settling_time=0.9, tolerance=0.0), "tolerance"),
        (dict(settling_time=0.9, budget=3), "budget"),
        (dict(settling_time=0.9, seed=-1), "seed"),
        (dict(settling_time=0.9, seed=2**32), "seed"),  # beyond what the generators take
        (dict(settling_time=0.9, seed=1e23), "seed"),
        (dict(settling_time=0.9, seed=0.5), "seed"),
        (dict(settling_time=0.9, budget=10**12), "budget"),  # refused before the design is drawn
        (dict(settling_time=0.9, controller="feedforward"), "controller"),
        (dict(settling_time=0.9, box=dict(gamma=(5.0, 1.0))), "box.gamma"),
        (dict(settling_time=0.9, box={"gamma": (1.0, 5.0)}), "box"),
    ],
)
def test_bad_arguments_name_their_field(kwargs, field):
    if field == "box.gamma":
        with pytest.raises(musculo.MusculoError) as info:
            SearchBox(**kwargs["box"])
    else:
        with pytest.raises(musculo.MusculoError) as info:
            tune("swing-up", **kwargs)
    assert info.value.field == field


def test_the_largest_seed_reaches_the_cma_stages():
    """Each CMA-ES search gets a seed of its own in pycma's range, whatever the seed."""
    import re

    short = musculo.load_scenario("swing-up").with_overrides({"task.duration": 2.0})
    try:
        runs = tune(short, 0.9, seed=2**32 - 1, budget=48).evaluations
    except TuningError as exc:
        runs = int(re.search(r"\((\d+) runs;", str(exc)).group(1))
    assert runs > 17  # past the design (16 points and the scenario's own gains)


def test_delayed_feedback_alone_has_no_gamma_to_search_and_no_gains_that_settle():
    """Claim 5's controller: searched over Kp, Kv, Ki only, and reported as unreachable."""
    with pytest.raises(TuningError, match="no gains") as info:
        tune("swing-up", 0.9, controller="feedback", seed=0, budget=32)
    assert info.value.field == "settling_time"


def test_match_needs_the_controller_it_matches():
    base = musculo.load_scenario("swing-down")
    alone = dataclasses.replace(base, controllers=(base.controller("proposed"),))
    with pytest.raises(musculo.MusculoError, match="no feedforward controller"):
        tune(alone, match="feedforward", budget=32)


def test_tune_is_part_of_the_api():
    assert musculo.tune is tune


@pytest.mark.parametrize("budget", [16, 17, 18, 33])
def test_a_search_runs_at_most_its_budget_and_says_its_last_count_once(budget):
    """The least design (16 points) and the scenario's own gains are 17 runs: a budget of 16 is
    refused rather than overrun; above it no search runs more than it may, and its last progress
    line is not said twice."""
    short = musculo.load_scenario("swing-up").with_overrides({"task.duration": 1.0})
    said = []
    if budget < 17:
        with pytest.raises(musculo.ParameterError, match="from 17") as info:
            tune(short, 0.9, seed=0, budget=budget)
        assert info.value.field == "budget"
        return
    try:
        runs = tune(short, 0.9, seed=0, budget=budget, progress=said.append).evaluations
    except TuningError as exc:
        runs = int(re.search(r"\((\d+) runs;", str(exc)).group(1))
        assert "(a 5 % settling time from 0.882 to 0.918 s)" in str(exc)
    assert 17 <= runs <= budget
    assert said and said[-1].startswith(f"tune: {runs}/{budget} runs")
    counts = [int(re.match(r"tune: (\d+)/", line).group(1)) for line in said]
    assert counts == sorted(set(counts))  # each count said once, in order
