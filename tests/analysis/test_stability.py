"""Local stability of the sampled, delayed loop (SPEC sec. 10) against independent checks and simulation."""

import json
import math

import numpy as np
import pytest

import musculo
from musculo.analysis.equilibrium import equilibrium
from musculo.analysis.stability import (
    _analyse,
    chart_estimate,
    check_chart,
    delay_margin,
    linearise,
    stability,
    stability_chart,
)
from musculo.errors import ParameterError
from musculo.physics.dynamics import gravity_torque
from musculo.physics.kinematics import end_point
from musculo.physics.muscles import moment_arms
from musculo.sim.prepare import resolve

#: Dense eigenproblems of the delay maps: on one BLAS thread (tests/conftest.py, one_blas_thread).
pytestmark = pytest.mark.usefixtures("one_blas_thread")

TS = 1e-3


def analysis(name="swing-down", kind="proposed", **over):
    sc = musculo.load_scenario(name)
    if over:
        sc = sc.with_overrides(over, controller=kind)
    return _analyse(*resolve(sc, kind))


@pytest.fixture(scope="module")
def down():
    """The paper's swing-down, proposed controller, at T = 0.3 s: analysis and verdict with its margin."""
    return analysis(), stability("swing-down", margin=True, max_delay=1.0)


# -- the equilibrium ---------------------------------------------------------


@pytest.mark.parametrize("name", ["swing-up", "swing-down", "swing-up-limit"])
def test_equilibrium_with_an_integral_balances_true_gravity_at_x_d(name):
    """x = x_d and W(theta) alpha = g(theta), true masses: from the physics functions, not the maps."""
    a = analysis(name)
    eq, sc = a.equilibrium, a.run.scenario
    assert eq.found and eq.integral.all()
    np.testing.assert_allclose(end_point(sc.arm, eq.theta), sc.task.xd, atol=1e-12)
    torque = moment_arms(sc.arm, sc.muscles, eq.theta) @ eq.output
    np.testing.assert_allclose(torque, gravity_torque(sc.arm, eq.theta), atol=1e-9)
    assert np.all(eq.output >= 0.0)
    if sc.controller("proposed").alpha_max is not None:
        assert eq.v < 1.0 and eq.output.max() == pytest.approx(130.0, abs=1e-9)


@pytest.mark.parametrize("name", ["swing-up", "swing-down", "swing-up-limit"])
def test_feedforward_alone_rests_where_the_field_does_and_agrees_on_stability(name):
    a = analysis(name, "feedforward")
    field = equilibrium(name, "feedforward")
    assert a.equilibrium.found and field.found
    np.testing.assert_allclose(a.equilibrium.theta, field.theta_e, atol=1e-9)
    r = stability(name, "feedforward")
    assert r.stable == field.stable and not r.delay_enters and r.dimension == 4


def test_hill_rest_holds_each_activation_at_its_command():
    a = analysis(**{"muscles.hill": {}})
    eq = a.equilibrium
    np.testing.assert_array_equal(eq.state[4:], eq.output)
    nxt = a.loop.period_map(eq.state, eq.output)[0]
    np.testing.assert_allclose(nxt, eq.state, rtol=0, atol=1e-13)


def test_no_steady_integral_when_the_limit_cannot_hold_x_d():
    limited = musculo.load_scenario("swing-up-limit")
    with pytest.warns(musculo.SetupWarning):
        r = stability(limited.with_overrides({"controller.alpha_max": 20.0}))
    assert not r.found and "no steady integral exists" in r.reason and "alpha_max = 20 N" in r.reason
    assert "no equilibrium" in r.summary()
    assert json.loads(json.dumps(r.to_dict()))["found"] is False
    # above the least holding tension (26.8 N) but too low for the controller's own balance of tensions
    r = stability(limited.with_overrides({"controller.alpha_max": 30.0}))
    assert not r.found and "the output limit scales every tension" in r.reason
    assert stability(limited.with_overrides({"controller.alpha_max": 31.0})).found


# -- the linearisation -------------------------------------------------------


@pytest.mark.parametrize("over", [{}, {"muscles.hill": {}}], ids=["ideal", "hill"])
def test_jacobians_at_two_step_sizes_agree(over):
    a = analysis(**over)
    loop = next(iter(a.loop.sides(a.equilibrium.state).values()))
    one = linearise(loop, a.equilibrium)
    four = linearise(loop, a.equilibrium, scale=4.0)
    for name in ("A", "B", "C", "C0", "E", "P"):
        x, y = getattr(one, name), getattr(four, name)
        scale = max(float(np.abs(x).max()), 1e-300)
        assert float(np.abs(x - y).max()) <= 1e-6 * scale, name
    assert one.switching == ()


def test_linear_map_is_the_loops_recursion_index_for_index(down):
    """A perturbation iterated by the nonlinear loop (the kernel's functions) and by the map agree."""
    a, _ = down
    eq, loop = a.equilibrium, a.loop
    D = loop.delay_samples
    m = a.maps[""]
    rng = np.random.default_rng(1)
    history = np.tile(eq.state, (D + 1, 1)) + 1e-7 * rng.standard_normal((D + 1, 4))
    z0 = eq.z + 1e-7 * rng.standard_normal(2)
    steps = 2000
    states, zs = loop.iterate(history, z0, steps)
    X = np.concatenate([(history[::-1] - eq.state).ravel(), z0 - eq.z])
    M = m.matrix(D)
    dev = np.empty((steps, 4))
    for k in range(steps):
        dev[k] = X[:4]
        X = M @ X
    np.testing.assert_allclose(states - eq.state, dev, rtol=0, atol=1e-4 * float(np.abs(dev).max()))


# -- against simulation ------------------------------------------------------


def _fitted_rate(states, theta, frequency_hz, start, period=TS):
    """The decay (or growth) per sample of |theta - theta_e|, from RMS over whole oscillation periods."""
    err = np.linalg.norm(states[:, :2] - theta, axis=1)
    K = len(err)
    P = int(round(4.0 / (frequency_hz * period))) if frequency_hz > 0 else 10_000
    r1 = np.sqrt(np.mean(err[start : start + P] ** 2))
    r2 = np.sqrt(np.mean(err[K - P :] ** 2))
    return (r2 / r1) ** (1.0 / (K - P - start))


def test_simulated_decay_matches_decay_time(down):
    """Preloaded integral, a small perturbation: the error decays with decay_time_s (within 2 %)."""
    a, r = down
    eq = a.equilibrium
    history = np.tile(eq.state, (a.loop.delay_samples + 1, 1))
    history[-1, :2] += 1e-6
    states, _ = a.loop.iterate(history, eq.z, 60_000)
    rho = _fitted_rate(states, eq.theta, r.frequencies_hz[0], 30_000)
    assert -TS / math.log(rho) == pytest.approx(r.decay_time_s, rel=0.02)


@pytest.mark.parametrize("side", [-3, 3], ids=["stable side", "unstable side"])
def test_a_few_samples_either_side_of_the_margin(down, side):
    """Decays below the margin, grows above it, each at the rate of the dominant eigenvalue (within 2 %)."""
    _, r = down
    D = r.margin.margin_samples + side
    sc = musculo.load_scenario("swing-down").with_overrides({"controller.delay": D * TS})
    a = _analyse(*resolve(sc, "proposed"))
    v = stability(sc)
    assert v.stable == (side < 0)
    eq = a.equilibrium
    history = np.tile(eq.state, (D + 1, 1))
    history[-1, 0] += 1e-6
    states, _ = a.loop.iterate(history, eq.z, 200_000)
    rho = _fitted_rate(states, eq.theta, v.frequencies_hz[0], 100_000)
    assert (rho < 1.0) == (side < 0)
    assert math.log(rho) == pytest.approx(math.log(v.spectral_radius), rel=0.02)


def test_a_real_run_from_x0_decays_late_at_the_predicted_rate():
    """simulate() itself (from x0, integral from 0): its last 40 s decay with decay_time_s (within 2 %)."""
    sc = musculo.load_scenario("swing-down").with_overrides({"task.duration": 80.0})
    run = musculo.simulate(sc)
    r = stability(sc)
    err = np.linalg.norm(run.x - np.asarray(sc.task.xd), axis=1)
    late = run.t > 40.0
    slope = np.polyfit(run.t[late], np.log(err[late]), 1)[0]
    assert -1.0 / slope == pytest.approx(r.decay_time_s, rel=0.02)


def test_hill_decays_between_its_two_sides():
    """The activation's kink: the simulated decay lies between the all-rising and all-falling maps."""
    a = analysis(**{"muscles.hill": {}})
    r = stability(musculo.load_scenario("swing-down").with_overrides({"muscles.hill": {}}))
    assert r.one_sided and set(r.sides) == {"activating", "deactivating"} and r.stable
    eq = a.equilibrium
    history = np.tile(eq.state, (a.loop.delay_samples + 1, 1))
    history[-1, 0] += 1e-4
    states, _ = a.loop.iterate(history, eq.z, 60_000)
    rho = _fitted_rate(states, eq.theta, 0.0, 30_000)
    lo, hi = sorted(r.sides.values())
    assert lo * (1 - 2e-7) <= rho <= hi * (1 + 2e-7)


# -- verdicts, margin, limits ----------------------------------------------


def test_the_paper_verdicts(down):
    _, r = down
    assert r.stable and r.found and r.delay_samples == 300 and r.dimension == 4 * 301 + 2
    assert r.decay_time_s == pytest.approx(-TS / math.log(r.spectral_radius))
    assert r.growth_time_s is None and r.method in ("arnoldi", "dense")
    assert r.bound >= r.spectral_radius and r.unstable == 0
    feedback = stability("swing-up", "feedback")
    assert not feedback.stable and feedback.decay_time_s is None and feedback.growth_time_s > 0
    assert any("pull-only" in text for text in feedback.limits)


def test_margin_windows_and_the_search_bound(down):
    _, r = down
    m = r.margin
    assert m.windows[0] == (0, m.margin_samples) and not m.beyond and not m.returns
    assert m.searched == 1000 and m.crossings_hz
    assert delay_margin("swing-down", max_delay=1.0).margin_samples == m.margin_samples
    for bad in (-1.0, 0.0, math.nan, 1e9, "1"):
        with pytest.raises(ParameterError) as info:
            delay_margin("swing-down", max_delay=bad)
        assert info.value.field == "max_delay"


def test_a_limit_at_its_threshold_makes_the_verdict_one_sided():
    """alpha_max exactly at the largest tension of the unlimited rest: v switches at the equilibrium."""
    peak = float(analysis().equilibrium.output.max())
    r = stability(musculo.load_scenario("swing-down").with_overrides({"controller.alpha_max": peak}))
    assert r.found and r.one_sided and "v (the output limit's scale)" in r.one_sided_reason
    strict = stability(
        musculo.load_scenario("swing-down").with_overrides({"controller.alpha_max": peak - 5.0})
    )
    assert strict.found and not strict.one_sided and strict.limits and "v = " in strict.limits[0]


def test_result_surface(down, tmp_path):
    """Every result: summary(), to_dict(), save(folder) -> the folder (created), plot(path) -> a Figure."""
    _, r = down
    folder = r.save(tmp_path / "out")
    data = json.loads((folder / "stability.json").read_text())
    assert folder == tmp_path / "out" and data["stable"] is True
    assert data["margin"]["margin_samples"] == r.margin.margin_samples
    assert data["equilibrium"]["theta"] == pytest.approx(list(r.equilibrium.theta))
    assert "STABLE" in r.summary() and "delay margin" in r.summary()
    for value, name in ((r.margin, "margin.json"), (r.equilibrium, "equilibrium.json")):
        assert value.save(tmp_path / name) == tmp_path / name
        assert json.loads((tmp_path / name / name).read_text()) == json.loads(json.dumps(value.to_dict()))
        assert value.summary() and "\n" not in value.summary()
        fig = value.plot(path=tmp_path / f"{name}.png")
        assert fig.axes and (tmp_path / f"{name}.png").stat().st_size > 0
    assert r.margin.summary() in r.summary() and r.equilibrium.summary() in r.summary()
    fig = r.plot(path=tmp_path / "s.png")
    assert fig.axes and (tmp_path / "s.png").stat().st_size > 0


def test_printed_numbers_are_true_and_rounded(down):
    """The margin is 565 samples of 1 ms: 0.565 s, not 0.5650000000000001; a growing mode is said to grow."""
    _, r = down
    assert r.margin.margin_s == 0.565 and repr(r.margin.margin_s) == "0.565"
    assert r.to_dict()["margin"]["margin_s"] == 0.565 and r.margin.searched_s == 1.0
    feedback = stability("swing-up", "feedback")
    text = feedback.summary()
    assert "inf" not in text and "growing, growth time" in text
    lam = feedback.eigenvalues[0]
    assert f"growth time {feedback.period_s / math.log(abs(lam)):.4g} s" in text


def test_no_equilibrium_names_no_python_variable():
    """delay_margin without an equilibrium: no single input is to blame, so no field (not "equilibrium")."""
    limited = musculo.load_scenario("swing-up-limit").with_overrides({"controller.alpha_max": 20.0})
    with pytest.warns(musculo.SetupWarning), pytest.raises(ParameterError) as info:
        delay_margin(limited, max_delay=1.0)
    assert info.value.field is None and str(info.value).startswith("no equilibrium: no steady integral")


@pytest.mark.parametrize(
    "over, field",
    [
        ({"controller.camera_period": 0.02}, "controller.camera_period"),
        ({"controller.camera_noise": 0.002}, "controller.camera_noise"),
        ({"controller.camera_velocity_noise": 0.01}, "controller.camera_velocity_noise"),
        ({"muscles.noise": 0.05}, "muscles.noise"),
    ],
)
def test_a_camera_period_or_noise_is_refused_naming_its_field(over, field):
    """The map takes a frame every sample and draws nothing (SPEC sec. 6): sec. 11's camera is refused."""
    sc = musculo.load_scenario("swing-down").with_overrides(over)
    for call in (
        lambda: stability(sc),
        lambda: delay_margin(sc, max_delay=1.0),
        lambda: stability_chart(sc, x=("controller.delay", [0.3]), y=("controller.kp", [22.0])),
    ):
        with pytest.raises(ParameterError) as info:
            call()
        assert info.value.field == field and "\n" not in str(info.value)
    with pytest.raises(ParameterError) as info:  # a chart over the camera period: refused at once
        stability_chart(
            "swing-down", x=("controller.camera_period", [0.001, 0.01]), y=("controller.kp", [22.0])
        )
    assert info.value.field == "controller.camera_period"


def test_a_camera_period_of_one_sample_is_the_plain_camera(down):
    """Tc = Ts is sec. 6's camera: the same verdict to the bit; without feedback there is no camera."""
    _, r = down
    same = stability(musculo.load_scenario("swing-down").with_overrides({"controller.camera_period": TS}))
    assert same.spectral_radius == r.spectral_radius and same.decay_time_s == r.decay_time_s
    noisy = musculo.load_scenario("swing-down").with_overrides({"controller.camera_noise": 0.002})
    ff = stability(noisy, "feedforward")
    assert ff.found and ff.spectral_radius == stability("swing-down", "feedforward").spectral_radius


# -- chart -------------------------------------------------------------------


def test_chart_agrees_with_single_verdicts(tmp_path):
    ch = stability_chart(
        "swing-down", x=("controller.delay", [0.3, 0.6]), y=("controller.kp", [22.0, 30.0]), workers=1
    )
    assert ch.stable.shape == (2, 2) and ch.own == (0.3, 22.0)
    for iy, kp in enumerate((22.0, 30.0)):
        for ix, T in enumerate((0.3, 0.6)):
            sc = musculo.load_scenario("swing-down").with_overrides(
                {"controller.kp": [kp, kp], "controller.delay": T}
            )
            one = stability(sc)
            assert ch.stable[iy, ix] == one.stable
            assert ch.spectral_radius[iy, ix] == pytest.approx(one.spectral_radius, rel=1e-12)
    rows = (ch.save(tmp_path) / "chart.csv").read_text().splitlines()
    assert rows[0].startswith("controller.delay,controller.kp,found,stable") and len(rows) == 5
    ch.plot(path=tmp_path / "chart.png")


def test_chart_refuses_what_it_cannot_mean():
    with pytest.raises(musculo.ScenarioError):
        stability_chart("swing-down", x=("controller.gian", [1.0]), y=("controller.delay", [0.3]))
    with pytest.raises(ParameterError) as info:
        stability_chart("swing-down", x=("controller.delay", [0.3, 0.30005]), y=("controller.kp", [1.0]))
    assert info.value.field == "controller.delay"
    # a set-up refused at one point is a point without a verdict, with the reason
    ch = stability_chart(
        "swing-down", x=("controller.gamma", [0.0, 110.0]), y=("controller.delay", [0.3]), workers=1
    )
    assert not ch.found[0, 0] and "u_f" in ch.reasons[0, 0] and ch.stable[0, 1]


@pytest.mark.parametrize(
    "x, field, says",
    [
        (("controller.delay", np.zeros(201)), "controller.delay", "1 to 200"),
        (("controller.delay", range(10**12)), "controller.delay", "1,000,000,000,000 values"),
        (("controller.delay", np.zeros((15, 15))), "controller.delay", "225 values"),
        (("controller.delay", []), "controller.delay", "1 to 200"),
        (("controller.delay", [0.3, math.nan]), "controller.delay", "finite"),
        (("controller.delay", ["a"]), "controller.delay", "numbers"),
        (("controller.kp", [1.0]), "controller.kp", "two different keys"),
        ("controller.delay=0:1:3", "x", r"a pair \(key, values\)"),
    ],
)
def test_chart_axes_are_bounded_before_they_are_read_and_name_the_key(x, field, says):
    """The count is checked before any array is made (a range of 10^12 values is not read), and the
    error names the key the user gave, not the Python argument."""
    sc = musculo.load_scenario("swing-down")
    with pytest.raises(ParameterError, match=says) as info:
        check_chart(sc, "proposed", x, ("controller.kp", [22.0]))
    assert info.value.field == field and "\n" not in str(info.value)


def test_chart_has_no_time_limit_of_its_own_and_reports_progress(monkeypatch):
    """No default budget; progress in the calling thread; no warnings filter touched in a worker thread."""
    import inspect
    import threading
    import warnings

    assert inspect.signature(stability_chart).parameters["time_limit"].default is None
    entered = []
    original = warnings.catch_warnings

    class Recording(original):
        def __enter__(self):
            entered.append(threading.current_thread() is threading.main_thread())
            return super().__enter__()

    monkeypatch.setattr(warnings, "catch_warnings", Recording)
    calls = []
    axes = dict(x=("controller.delay", [0.3]), y=("controller.kp", [22.0, 26.0, 30.0]), workers=2)
    ch = stability_chart(
        "swing-down", **axes, progress=lambda done, total: calls.append((done, total, threading.get_ident()))
    )
    assert ch.found.all() and entered and all(entered)
    assert [c[:2] for c in calls] == [(1, 3), (2, 3), (3, 3)]
    assert {c[2] for c in calls} == {threading.get_ident()}


def test_a_charts_set_up_notes_are_said_once():
    """Every row's set-up warns alike (alpha_max cannot hold x_d): the chart says it once, not never."""
    import warnings

    limited = musculo.load_scenario("swing-up-limit").with_overrides({"controller.alpha_max": 20.0})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ch = stability_chart(limited, x=("controller.delay", [0.3, 0.6]), y=("controller.kp", [22.0, 30.0]))
    assert not ch.found.any() and "no steady integral" in ch.reasons[0, 0]
    said = [str(w.message) for w in caught if issubclass(w.category, musculo.SetupWarning)]
    assert len(said) == 1 and "alpha_max" in said[0]


def test_chart_estimate_times_its_jobs():
    est = chart_estimate(
        "swing-down", x=("controller.delay", [0.3, 0.6]), y=("controller.kp", [22.0, 26.0, 30.0]), workers=1
    )
    assert (est.nx, est.ny, est.jobs, est.per, est.threads) == (2, 3, 3, "rows", 1)
    assert est.seconds == 3 * est.job_s and est.job_s > 0
    assert est.summary().startswith("a 2 x 3 chart: 3 rows of about")
    assert json.loads(json.dumps(est.to_dict()))["jobs"] == 3
