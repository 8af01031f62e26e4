"""The closed loop with Hill-type muscles (SPEC sec. 4b): config, RK4 order, rest, batches, bad input."""

import numpy as np
import pytest

import musculo
from musculo import simulate_many
from musculo.cli import main

HILL = {"muscles.hill.force": 500.0}


def _hill(name="swing-up", **over):
    return musculo.load_scenario(name).with_overrides({**HILL, **over})


def test_hill_table_round_trips_and_overrides():
    lmax = [1.5, 1.6, 1.7, 1.6, 1.6, 1.6]
    sc = _hill(**{"muscles.hill.timeconst": [0.02, 0.05], "muscles.hill.lmax": lmax})
    again = musculo.config.scenario_from_dict(sc.to_dict())
    assert again == sc
    assert sc.hill.timeconst == (0.02, 0.05)
    assert sc.with_overrides({"muscles.hill.force": 300.0}).hill.force == 300.0
    # the paper's geometry stays implied; an ideal scenario stays ideal
    assert "sites" not in sc.to_dict()["muscles"]
    assert musculo.load_scenario("swing-up").hill is None


def test_ideal_runs_have_no_hill_columns():
    r = musculo.simulate(
        musculo.load_scenario("swing-up").with_overrides({"task.duration": 0.1, "controller.delay": 0.05})
    )
    assert r.ctrl is None and r.act is None
    assert r.metrics()["infeasible_fraction"] is None


def test_first_sample_activation_is_the_command_and_record_columns(tmp_path):
    r = musculo.simulate(_hill(**{"task.duration": 0.2, "controller.delay": 0.05}), "proposed")
    assert r.ctrl.shape == r.act.shape == r.alpha.shape
    np.testing.assert_array_equal(r.act[0], r.ctrl[0])
    assert np.all((r.ctrl >= 0) & (r.ctrl <= 1)) and np.all((r.act >= 0) & (r.act <= 1))
    header = (r.save(tmp_path) / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[-12:] == [f"ctrl{j}" for j in range(1, 7)] + [f"act{j}" for j in range(1, 7)]


def test_at_rest_the_inverse_mapping_produces_the_desired_tensions():
    """x0 = x_d, exact estimate, feed-forward alone: u_f holds the arm still, act = ctrl throughout."""
    sc = _hill(
        **{
            "task.x0": [0.0, 0.4],
            "task.xd": [0.0, 0.4],
            "task.duration": 1.0,
            "estimate.mass": [1.439, 1.089],
            "estimate.com": [0.147, 0.119],
        }
    )
    r = musculo.simulate(sc, "feedforward")
    uf = musculo.feedforward_input(sc.arm, sc.muscles, sc.estimate, sc.controller("feedforward"), sc.task.xd)
    assert float(np.abs(r.dtheta).max()) < 1e-9
    assert float(np.abs(r.alpha - uf).max()) < 1e-9
    assert r.metrics()["infeasible_fraction"] == 0.0


def test_rk4_order_with_activation_state():
    """Halving the plant step divides the error by about 16 (ctrl held over 10 ms samples)."""
    over = {"sim.control_period": 0.01, "controller.delay": 0.3, "task.duration": 1.0}

    def run(sub):
        return musculo.simulate(_hill(**over, **{"sim.substeps": sub}), "proposed")

    ref = run(128)
    errs = []
    for sub in (4, 8, 16):
        r = run(sub)
        errs.append(max(float(np.abs(r.theta - ref.theta).max()), float(np.abs(r.act - ref.act).max())))
    ratios = [errs[i] / errs[i + 1] for i in range(2)]
    # observed order log2(ratio) within 4 +- 0.4
    assert all(2**3.6 < q < 2**4.4 for q in ratios), (errs, ratios)


def test_simulate_many_runs_hill_scenarios_as_simulate_does():
    sc = _hill(**{"task.duration": 0.5})
    overrides = [{"muscles.hill.force": f} for f in (300.0, 600.0)]
    overrides.append({"controller.activation": "proportional"})
    rows = simulate_many(sc, overrides, trajectories=True)
    for d, row, res in zip(overrides, rows, rows.results, strict=True):
        ref = musculo.simulate(sc.with_overrides(d), "proposed")
        assert row["final_error_m"] == ref.metrics()["final_error_m"]
        assert row["infeasible_fraction"] == ref.metrics()["infeasible_fraction"]
        np.testing.assert_array_equal(res.act, ref.act)
        np.testing.assert_array_equal(res.alpha, ref.alpha)


@pytest.mark.parametrize(
    "text, field",
    [
        ("[muscles.hill]\nforce = 0.0\n", "muscles.hill.force"),
        ("[muscles.hill]\nforce = [500, 500, -1, 500, 500, 500]\n", "muscles.hill.force"),
        ("[muscles.hill]\nlengthrange = [[0.2, 0.1]]\n", "muscles.hill.lengthrange"),
        ("[muscles.hill]\nlengthrange = [[0.1, 0.2], [0.1, 0.2]]\n", "muscles.hill.lengthrange"),
        ("[muscles.hill]\nrange = [1.05, 0.75]\n", "muscles.hill.range"),
        ("[muscles.hill]\nlmin = 1.0\n", "muscles.hill.lmin"),
        ("[muscles.hill]\nlmax = 1.0\n", "muscles.hill.lmax"),
        ("[muscles.hill]\ntimeconst = [0.0, 0.04]\n", "muscles.hill.timeconst"),
        ("[muscles.hill]\ntimeconst = [0.01, -0.04]\n", "muscles.hill.timeconst"),
        ("[muscles.hill]\nspeed = 1.0\n", "muscles.hill.speed"),
        # cannot describe a muscle, though each ran with exit 0
        ("[muscles.hill]\nrange = [-1.0, 0.5]\n", "muscles.hill.range"),
        ("[muscles.hill]\nrange = [2.0, 3.0]\n", "muscles.hill.range"),
        ("[muscles.hill]\nlmin = -5\n", "muscles.hill.lmin"),
        ("[muscles.hill]\nforce = 1e300\n", "muscles.hill.force"),
        ("[muscles.hill]\nlengthrange = " + str([[-0.2, 0.1]] * 6) + "\n", "muscles.hill.lengthrange"),
        ('[controller]\nactivation = "inverse"\n', "controller.activation"),
        ('[muscles.hill]\n[controller]\nactivation = "direct"\n', "controller.activation"),
    ],
)
def test_bad_hill_input_exits_2_with_one_line_naming_the_field(tmp_path, capsys, text, field):
    toml = tmp_path / "bad.toml"
    toml.write_text(text)
    assert main(["run", str(toml), "--out", str(tmp_path / "never")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("musculo: error: ") and field in lines[0]


def test_infeasible_fraction_counts_the_clipped_inverse_commands():
    """Weak muscles (F0 = 140 N): under the inverse mapping a desired tension is infeasible
    exactly when its command is clipped to 0 or 1."""
    r = musculo.simulate(_hill(**{"muscles.hill.force": 140.0, "task.duration": 3.0}), "proposed")
    clipped = int(np.count_nonzero((r.ctrl == 0.0) | (r.ctrl == 1.0)))
    assert clipped > 0
    assert r.infeasible == clipped
    assert r.metrics()["infeasible_fraction"] == clipped / r.ctrl.size


def _lengths_seen(r):
    """Each muscle's shortest and longest length over the run (m), posture by posture."""
    q = np.array([musculo.physics.muscle_lengths(r.scenario.arm, r.scenario.muscles, th) for th in r.theta])
    return q.min(axis=0), q.max(axis=0)


def test_a_run_that_leaves_the_length_range_is_warned_about_in_one_line(recwarn):
    """Length ranges narrower than the lengths the swing-up reaches: a run with 0 % infeasible tensions
    that no longer means what its table says. Warned once, after the run, naming the field."""
    ranges = [[0.09, 0.15]] * 4 + [[0.25, 0.3]] * 2
    sc = _hill(**{"muscles.hill.lengthrange": ranges, "task.duration": 2.0})
    with pytest.warns(musculo.SetupWarning) as caught:
        r = musculo.simulate(sc, "proposed")
    assert len(caught) == 1
    w = caught[0].message
    assert w.field == "muscles.hill.lengthrange" and "\n" not in str(w)
    shortest, longest = _lengths_seen(r)
    lo, hi = np.array(ranges).T
    beyond = np.maximum(lo - shortest, longest - hi)
    assert np.count_nonzero(beyond > 0) == 4
    # it names the muscle furthest out and counts the others; its lengths are the run's
    j = int(np.argmax(beyond))
    name = r.muscle_names[j]
    assert f"muscle {name!r} is {shortest[j]:.4g} to {longest[j]:.4g} m long" in w.problem
    assert "(and 3 other muscles)" in w.problem
    assert r.metrics()["infeasible_fraction"] < 0.1  # what was all that told of it before


def test_runs_within_the_default_length_ranges_are_not_warned_about(recwarn):
    """The default range covers theta in [0, pi]^2: the paper's motions stay in it; delayed feedback
    alone swings the upper arm round, out of it, and is warned about."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", musculo.SetupWarning)
        r = musculo.simulate(_hill(**{"task.duration": 3.0}), "proposed")
    shortest, longest = _lengths_seen(r)
    lr = musculo.physics.default_length_range(r.scenario.arm, r.scenario.muscles)
    assert np.all(shortest >= lr[:, 0] - 1e-6) and np.all(longest <= lr[:, 1] + 1e-6)
    with pytest.warns(musculo.SetupWarning, match="shoulder"):
        r = musculo.simulate(_hill(**{"task.duration": 6.0}), "feedback")
    assert np.degrees(r.theta[:, 0]).max() > 180.0
