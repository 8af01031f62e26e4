"""Local stability with MuJoCo as the plant (SPEC sec. 10): the exported arm against the built-in plant,
a user's models against their own simulation, and the model features the linearisation refuses."""

import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import musculo  # noqa: E402
from musculo import Plant  # noqa: E402
from musculo.analysis.stability import _analyse, linearise, stability, stability_chart  # noqa: E402
from musculo.errors import ParameterError  # noqa: E402
from musculo.mujoco.plant import MujocoSource  # noqa: E402
from musculo.sim.prepare import resolve  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from models import wrapping_arm_xml  # noqa: E402

#: Dense eigenproblems of the delay maps: on one BLAS thread (tests/conftest.py, one_blas_thread).
pytestmark = pytest.mark.usefixtures("one_blas_thread")

TS = 1e-3
#: A task the wrapping-tendon fixture holds stably (its upright postures are not: gravity and the
#: wrapping tendons give the feed-forward a negative stiffness there): the forearm forward, stiffer
#: gains, T = 0.1 s. Its slowest mode decays in 1.38 s; the margin is 0.152 s.
FIXTURE_TASK = {
    "task.theta0": [0.2, 1.3],
    "task.theta_d": [0.0, 1.5],
    "controller.delay": 0.1,
    "controller.kp": [40.0, 40.0],
    "controller.kv": [5.0, 5.0],
    "controller.ki": [60.0, 60.0],
}


def fixture_scenario(**over):
    return musculo.load_scenario("swing-down").with_overrides({**FIXTURE_TASK, **over})


@pytest.fixture(scope="module")
def sources(tmp_path_factory):
    """Plant sources of the wrapping-tendon arm with motors and with MuJoCo muscles, loaded once."""
    folder = tmp_path_factory.mktemp("stability")
    out = {}
    for name, text in (("motors", wrapping_arm_xml()), ("muscles", wrapping_arm_xml(muscles=True))):
        path = folder / f"{name}.xml"
        path.write_text(text)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out[name] = MujocoSource.load(path)
    return out


def analysis(scenario, source, kind="proposed"):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return _analyse(*resolve(scenario, kind), source)


def fitted_decay_time(states, theta, start, period=TS):
    """-1 / slope (s) of log |theta - theta_e| from sample ``start`` on: the decay time of a real mode."""
    err = np.linalg.norm(states[start:, :2] - theta, axis=1)
    slope = np.polyfit(np.arange(len(err)) * period, np.log(err), 1)[0]
    return -1.0 / slope


def fitted_rate(states, theta, frequency_hz, start):
    """The decay (or growth) per sample of |theta - theta_e|, from RMS over whole oscillation periods."""
    err = np.linalg.norm(states[:, :2] - theta, axis=1)
    K = len(err)
    P = int(round(4.0 / (frequency_hz * TS)))
    r1 = np.sqrt(np.mean(err[start : start + P] ** 2))
    r2 = np.sqrt(np.mean(err[K - P :] ** 2))
    return (r2 / r1) ** (1.0 / (K - P - start))


# --------------------------------------------------------------------------
# the exported arm: the built-in plant's verdict
# --------------------------------------------------------------------------


@pytest.mark.parametrize("over", [{}, {"muscles.hill": {}}], ids=["ideal", "hill"])
def test_the_exported_arm_through_mujoco_gives_the_builtin_verdict(over):
    """mj_step's RK4 is the built-in RK4: spectral radius (each Hill side) to 1e-9, decay time, margin."""
    sc = musculo.load_scenario("swing-down").with_overrides(over)
    builtin = stability(sc, margin=True, max_delay=1.0)
    mj = stability(sc, margin=True, max_delay=1.0, plant="mujoco")
    assert mj.plant == "mujoco" and mj.model == "exported" and builtin.plant == "builtin"
    assert mj.stable and builtin.stable and mj.dimension == builtin.dimension
    assert abs(mj.spectral_radius - builtin.spectral_radius) < 1e-9
    assert mj.decay_time_s == pytest.approx(builtin.decay_time_s, rel=1e-6)
    assert mj.margin.margin_samples == builtin.margin.margin_samples
    assert mj.margin.lost_hz == pytest.approx(builtin.margin.lost_hz, rel=1e-6)
    assert set(mj.sides) == set(builtin.sides)
    for side, rho in builtin.sides.items():
        assert abs(mj.sides[side] - rho) < 1e-9, side
    np.testing.assert_allclose(mj.equilibrium.z, builtin.equilibrium.z, rtol=0, atol=1e-12)
    assert "plant mujoco (exported)" in mj.summary()


def test_a_chart_on_the_exported_arm_is_the_builtin_chart_and_refuses_what_it_cannot_afford():
    axes = dict(x=("controller.delay", [0.3, 0.6]), y=("controller.kp", [22.0, 30.0]), workers=2)
    builtin = stability_chart("swing-down", **axes)
    mj = stability_chart("swing-down", **axes, plant="mujoco")
    np.testing.assert_array_equal(mj.stable, builtin.stable)
    np.testing.assert_allclose(mj.spectral_radius, builtin.spectral_radius, rtol=0, atol=1e-9)
    assert mj.plant == "mujoco" and mj.to_dict()["model"] == "exported" and mj.elapsed_s > 0
    # the first rows are timed before the rest start: 3 more of at least a millisecond cannot fit
    with pytest.raises(ParameterError, match=r"would take about .* rows of .* more than the limit") as info:
        stability_chart("swing-down", **{**axes, "y": ("controller.kp", [22.0, 26.0, 30.0, 34.0])},
                        plant="mujoco", time_limit=1e-6)  # fmt: skip
    assert info.value.field == "time_limit"
    with pytest.raises(ParameterError) as info:
        stability_chart("swing-down", **axes, time_limit=-1.0)
    assert info.value.field == "time_limit"


# --------------------------------------------------------------------------
# the maps: no hidden memory, the steps
# --------------------------------------------------------------------------


def test_a_period_starts_from_qpos_qvel_and_act_alone(sources):
    """The same state and output give the same next state bit for bit, whatever MuJoCo stepped before."""
    a = analysis(fixture_scenario(), sources["muscles"])
    loop, eq = a.loop, a.equilibrium
    other = eq.state.copy()
    other[:4] += [0.3, -0.2, 1.0, -2.0]
    states = np.stack([eq.state, other, eq.state])
    out = loop.period_map(states, np.stack([eq.output, 0.5 * eq.output, eq.output]))
    np.testing.assert_array_equal(out[0], out[2])
    again = loop.period_map(eq.state, eq.output)[0]
    np.testing.assert_array_equal(out[0], again)
    np.testing.assert_allclose(out[0], eq.state, rtol=0, atol=1e-13)  # at rest: act = ctrl, speeds 0
    assert loop.kinks(eq.state) == ()


@pytest.mark.parametrize("plant", ["motors", "muscles"])
def test_central_differences_of_mj_step_at_two_step_sizes_agree(sources, plant):
    """The stated steps (STEPS) and four times them give the same derivatives (to 1e-6 of each)."""
    a = analysis(fixture_scenario(), sources[plant])
    for side in a.loop.sides(a.equilibrium.state).values():
        one = linearise(side, a.equilibrium)
        four = linearise(side, a.equilibrium, scale=4.0)
        for name in ("A", "B", "C", "C0", "E", "P"):
            x, y = getattr(one, name), getattr(four, name)
            scale = max(float(np.abs(x).max()), 1e-300)
            assert float(np.abs(x - y).max()) <= 1e-6 * scale, name
        assert one.switching == ()


# --------------------------------------------------------------------------
# a user's model against its own simulation
# --------------------------------------------------------------------------


@pytest.mark.parametrize("plant", ["motors", "muscles", "exported hill"])
def test_iterating_the_maps_is_the_simulation(sources, plant):
    """From rest with the integral at 0, MuJoCo's run and the maps' recursion are one loop, bit for bit."""
    if plant == "exported hill":
        source = MujocoSource.load()
        sc = musculo.load_scenario("swing-down").with_overrides({"muscles.hill": {}, "task.duration": 1.0})
    else:
        source = sources[plant]
        sc = fixture_scenario(**{"task.theta0": [0.05, 1.45], "task.duration": 0.6})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run = musculo.simulate(sc, plant=source)
        a = analysis(sc, source)
    loop = a.loop
    start = loop.rest_state(run.theta[0], np.zeros(loop.n_input))
    if loop.is_hill:  # the loop's first sample sets each activation to its command
        start = loop.rest_state(run.theta[0], loop.control(start, np.zeros(2), start)[0][0])
    history = np.tile(start, (loop.delay_samples + 1, 1))
    states, _ = loop.iterate(history, np.zeros(2), len(run.t))
    assert np.abs(run.theta[-1] - run.theta[0]).max() > 0.05  # the run moved
    np.testing.assert_array_equal(states[:, :2], run.theta)
    np.testing.assert_array_equal(states[:, 2:4], run.dtheta)
    if loop.is_hill:
        np.testing.assert_array_equal(states[:, 4:], run.act)


@pytest.fixture(scope="module")
def motors(sources):
    """The fixture with motors at T = 0.1 s: its analysis and its verdict with the margin."""
    sc = fixture_scenario()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = stability(sc, margin=True, max_delay=0.5, plant=sources["motors"])
    return analysis(sc, sources["motors"]), r


def test_a_users_model_decays_at_the_predicted_rate(motors):
    """Integral preloaded, a small perturbation: MuJoCo's loop decays with decay_time_s (within 2 %)."""
    a, r = motors
    assert r.stable and r.model.endswith("motors.xml") and r.frequencies_hz[0] == 0.0
    eq = a.equilibrium
    np.testing.assert_allclose(a.loop.end_point(eq.theta), a.run.scenario.task.xd, atol=1e-12)
    history = np.tile(eq.state, (a.loop.delay_samples + 1, 1))
    history[-1, :2] += 1e-6
    states, _ = a.loop.iterate(history, eq.z, 14_000)
    assert len(states) == 14_000
    assert fitted_decay_time(states, eq.theta, 8_000) == pytest.approx(r.decay_time_s, rel=0.02)


@pytest.mark.parametrize("plant", ["user's motors", "exported arm"])
def test_a_mujoco_run_from_theta0_decays_late_at_the_predicted_rate(motors, sources, plant):
    """simulate() itself on MuJoCo (from rest at theta0, the integral from 0): its tail decays with
    the verdict's decay_time_s, within 1 % (measured: 0.06 % for the fixture, 0.03 % for the arm)."""
    if plant == "exported arm":
        sc = musculo.load_scenario("swing-down").with_overrides({"task.duration": 80.0})
        source, late_from = MujocoSource.load(), 40.0
        r = stability(sc, plant=source)
    else:
        sc = fixture_scenario(**{"task.duration": 12.0})
        source, late_from = sources["motors"], 6.0
        r = motors[1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run = musculo.simulate(sc, plant=source)
    assert run.status == 0 and r.stable and r.frequencies_hz[0] == 0.0  # a real slowest mode
    err = np.linalg.norm(run.theta - r.equilibrium.theta, axis=1)
    late = run.t > late_from
    assert err[late][-1] < 1e-2 * err[0]  # the run came to the equilibrium the analysis found
    slope = np.polyfit(run.t[late], np.log(err[late]), 1)[0]
    assert -1.0 / slope == pytest.approx(r.decay_time_s, rel=0.01)


@pytest.mark.parametrize("side", [-3, 3], ids=["stable side", "unstable side"])
def test_a_users_model_a_few_samples_either_side_of_its_margin(motors, sources, side):
    """Decays below the margin, grows above it, at the rate of the dominant eigenvalue (within 2 %)."""
    _, r = motors
    assert r.margin.margin_samples == 152 and not r.margin.returns
    D = r.margin.margin_samples + side
    sc = fixture_scenario(**{"controller.delay": D * TS})
    a = analysis(sc, sources["motors"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        v = stability(sc, plant=sources["motors"])
    assert v.stable == (side < 0)
    eq = a.equilibrium
    history = np.tile(eq.state, (D + 1, 1))
    history[-1, 0] += 1e-6
    states, _ = a.loop.iterate(history, eq.z, 30_000)
    rho = fitted_rate(states, eq.theta, v.frequencies_hz[0], 10_000)
    assert (rho < 1.0) == (side < 0)
    assert math.log(rho) == pytest.approx(math.log(v.spectral_radius), rel=0.02)


def test_a_users_muscles_decay_between_their_two_sides(sources):
    """MuJoCo's activation switches at ctrl = act: the simulated decay lies between the sides' rates."""
    sc = fixture_scenario(**{"controller.delay": 0.05})
    a = analysis(sc, sources["muscles"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = stability(sc, plant=sources["muscles"])
    assert r.one_sided and set(r.sides) == {"activating", "deactivating"} and r.stable
    eq = a.equilibrium
    history = np.tile(eq.state, (a.loop.delay_samples + 1, 1))
    history[-1, 0] += 1e-4
    states, _ = a.loop.iterate(history, eq.z, 14_000)
    rho = math.exp(-TS / fitted_decay_time(states, eq.theta, 8_000))
    lo, hi = sorted(r.sides.values())
    assert lo * (1 - 2e-7) <= rho <= hi * (1 + 2e-7)


# --------------------------------------------------------------------------
# what the linearisation refuses or qualifies
# --------------------------------------------------------------------------


def test_a_constraint_acting_at_the_equilibrium_makes_the_verdict_one_sided(tmp_path):
    """A joint limit within its margin of theta_d acts at rest: its force switches there."""
    path = tmp_path / "limited.xml"
    text = wrapping_arm_xml(ranges=((-1.0, 1.0), (0.2, 1.55)))
    path.write_text(text.replace('<joint name="elbow"', '<joint name="elbow" margin="0.1"'))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = stability(fixture_scenario(), plant=Plant.mujoco(str(path)))
    assert r.found and r.one_sided and "MuJoCo constraint rows act at the equilibrium" in r.one_sided_reason
    assert "LIMIT_JOINT" in r.one_sided_reason


@pytest.mark.parametrize(
    "over, field",
    [
        ({"controller.camera_period": 0.01}, "controller.camera_period"),
        ({"muscles.noise": 0.1}, "muscles.noise"),
    ],
)
def test_a_camera_period_or_noise_is_refused_on_mujoco_too(sources, over, field):
    """The maps take a frame every sample and draw nothing: sec. 11's camera, named, before any step."""
    with pytest.raises(ParameterError) as info:
        stability(fixture_scenario(**over), plant=sources["muscles"])
    assert info.value.field == field


def test_a_model_that_sleeps_is_refused(tmp_path):
    path = tmp_path / "sleepy.xml"
    flag = '<option><flag sleep="enable"/></option>\n  <option gravity'
    sleepy = wrapping_arm_xml().replace("<option gravity", flag)
    path.write_text(sleepy)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        source = MujocoSource.load(path)
        with pytest.raises(musculo.PlantError, match="lets trees sleep") as info:
            stability(fixture_scenario(), plant=source)
    assert info.value.field == "model"


def test_the_result_file_names_the_plant(motors, tmp_path):
    _, r = motors
    data = json.loads((r.save(tmp_path) / "stability.json").read_text())
    assert data["plant"] == "mujoco" and data["model"].endswith("motors.xml")
    assert data["margin"]["margin_samples"] == r.margin.margin_samples
