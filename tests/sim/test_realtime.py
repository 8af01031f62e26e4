"""musculo.Controller: the controller as a real-time component, stepped by the caller's own loop.

The proof that it is the simulated controller: a plain Python loop around a
MuJoCo model, which applies the camera's delay itself, hands the Controller
each delayed measurement, and gets the tensions (and with Hill-type muscles
the commands) of ``simulate(plant="mujoco")``.
"""

import numpy as np
import pytest

import musculo
from musculo import GeometryError, ParameterError
from musculo.physics import end_point, jacobian, moment_arms, muscle_lengths

mujoco = pytest.importorskip("mujoco")
from musculo.mujoco.mjcf import export_mjcf, prepare_model  # noqa: E402


def mujoco_loop(sc, kind, camera=None):
    """The scenario's exported arm stepped by MuJoCo from Python, the delay (and camera) applied here.

    ``camera(k, theta, dtheta)`` may replace the delay line: it returns what
    the Controller is given at sample k. Returns the Controller's tensions
    (and commands) at every sample.
    """
    ctl = musculo.Controller(sc, kind)
    Ts, n_sub = sc.sim.control_period, sc.sim.substeps
    model = mujoco.MjModel.from_xml_string(export_mjcf(sc))
    prepare_model(mujoco, model, Ts / n_sub)
    data = mujoco.MjData(model)
    data.qpos[:] = ctl.theta0
    D = sc.controller(kind).delay_samples(Ts)
    history, alphas, commands = [], [], []
    for k in range(sc.n_samples() + 1):
        history.append((data.qpos.copy(), data.qvel.copy()))
        if camera is None:
            th, w = history[k - D] if k >= D else history[0]  # before t = T, the rest posture
            args = (th, w)
        else:
            args = camera(k, history)
        if sc.hill is None:
            out = ctl.step(k * Ts, *args)
        else:  # proprioception: the muscles now, not delayed
            q = muscle_lengths(sc.arm, sc.muscles, data.qpos)
            dq = -(moment_arms(sc.arm, sc.muscles, data.qpos).T @ data.qvel)
            out = ctl.step(k * Ts, *args, q, dq)
            commands.append(out.command.copy())
            if k == 0:
                data.act[:] = out.command  # the plant starts activated as first commanded (SPEC sec. 4b)
        alphas.append(out.tension.copy())
        if k == sc.n_samples():
            break
        data.ctrl[:] = -out.tension if sc.hill is None else out.command
        for _ in range(n_sub):
            mujoco.mj_step(model, data)
    return np.array(alphas), np.array(commands)


@pytest.mark.parametrize("name, kind", [("swing-up-limit", "proposed"), ("swing-down", "proposed")])
def test_a_python_loop_around_mujoco_gives_the_tensions_of_simulate(name, kind):
    sc = musculo.load_scenario(name).with_overrides({"task.duration": 1.5}, kind)
    alpha, _ = mujoco_loop(sc, kind)
    ref = musculo.simulate(sc, kind, plant="mujoco")
    assert np.max(np.abs(alpha - ref.alpha)) < 1e-12
    if name == "swing-up-limit":
        assert np.any(ref.v < 1.0)


def test_with_hill_muscles_the_controller_gives_the_commands_of_simulate():
    sc = musculo.load_scenario("swing-up").with_overrides(
        {"task.duration": 0.8, "muscles.hill": {}, "sim.substeps": 2}, "proposed"
    )
    _, commands = mujoco_loop(sc, "proposed")
    ref = musculo.simulate(sc, "proposed", plant="mujoco")
    assert np.max(np.abs(commands - ref.ctrl)) < 1e-12


def test_the_lab_loop_owns_the_camera_and_its_frame_period():
    """The loop holds each frame of a 10 ms camera: the camera period is the world's, as the delay is."""
    sc = musculo.load_scenario("swing-up-limit").with_overrides(
        {"task.duration": 1.0, "controller.camera_period": 0.01, "controller.delay": 0.05}, "proposed"
    )
    D, P = 50, 10

    def camera(k, history):
        return history[P * ((k - D) // P) if k >= D else 0]

    alpha, _ = mujoco_loop(sc, "proposed", camera)
    ref = musculo.simulate(sc, "proposed", plant="mujoco")
    assert np.max(np.abs(alpha - ref.alpha)) < 1e-12
    # and the delay line the loop would otherwise apply gives another run
    assert np.max(np.abs(mujoco_loop(sc, "proposed")[0] - ref.alpha)) > 1e-3


def test_step_task_equals_step_at_the_same_posture():
    a = musculo.Controller("swing-down", "proposed")
    b = musculo.Controller("swing-down", "proposed")
    sc = a.scenario
    rng = np.random.default_rng(1)
    for k in range(50):
        th = a.theta0 + rng.normal(0, 0.2, 2)
        w = rng.normal(0, 1.0, 2)
        x, v = end_point(sc.arm, th), jacobian(sc.arm, th) @ w
        ta = a.step(k * 1e-3, th, w).tension.copy()
        tb = b.step_task(k * 1e-3, x, v).tension.copy()
        np.testing.assert_allclose(ta, tb, rtol=0, atol=1e-9)  # IK round trip: rounding only


def test_step_task_with_the_posture_is_step():
    """A camera that reports end point, velocity and posture: J_hat at that posture, as step() takes it."""
    a = musculo.Controller("swing-up-limit", "proposed")
    b = musculo.Controller("swing-up-limit", "proposed")
    sc = a.scenario
    rng = np.random.default_rng(2)
    for k in range(50):
        th = a.theta0 + rng.normal(0, 0.3, 2)
        w = rng.normal(0, 2.0, 2)
        x, v = end_point(sc.arm, th), jacobian(sc.arm, th) @ w
        ta = a.step(k * 1e-3, th, w).tension.copy()
        tb = b.step_task(k * 1e-3, x, v, theta=th).tension.copy()
        np.testing.assert_allclose(ta, tb, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.integral, b.integral, rtol=1e-14, atol=0)


def test_time_integral_reset_and_missed_samples():
    ctl = musculo.Controller("swing-up", "proposed")
    th = ctl.theta0 + 0.05  # off target: a constant error
    xd = np.array(ctl.scenario.task.xd)
    e = end_point(ctl.scenario.arm, th) - xd
    assert ctl.t is None and ctl.steps == 0
    ctl.step(10.0, th, [0, 0])
    np.testing.assert_allclose(ctl.integral, 0.001 * e, rtol=1e-12)  # left sum: the first step used z = 0
    ctl.step(10.001, th, [0, 0])
    ctl.step(10.0051, th, [0, 0])  # 4.1 periods later, 4 (3 missed): the error held over them
    np.testing.assert_allclose(ctl.integral, 0.001 * e * 6, rtol=1e-12)  # 1 + 1 + (3 + 1)
    assert (ctl.steps, ctl.t) == (3, 10.0051)
    with pytest.raises(ParameterError) as err:
        ctl.step(10.0055, th, [0, 0])  # 0.4 periods later
    assert err.value.field == "t"
    with pytest.raises(ParameterError):
        ctl.step(9.0, th, [0, 0])  # backwards
    with pytest.raises(ParameterError) as err:
        ctl.step(11.0, [np.nan, 1.0], [0, 0])
    assert err.value.field == "theta, dtheta" and ctl.steps == 3  # nothing changed
    ctl.reset()
    assert ctl.steps == 0 and not ctl.integral.any()
    first = ctl.step(0.0, th, [0, 0]).tension.copy()
    fresh = musculo.Controller("swing-up", "proposed").step(5.0, th, [0, 0]).tension
    assert np.array_equal(first, fresh)


def test_outputs_flags_and_the_feedforward_kind():
    ctl = musculo.Controller("swing-up-limit", "proposed")
    far = ctl.theta0 + np.array([0.6, -0.9])
    out = ctl.step(0.0, far, [3.0, -3.0])
    assert out.v < 1.0 and np.isclose(out.tension.max(), 130.0)
    assert np.array_equal(out.pull_only, out.tension == 0.0)
    ff = musculo.Controller("swing-up-limit", "feedforward")
    out = ff.step(0.0, far, [3.0, -3.0])
    u_f = ff.u_f
    assert np.array_equal(out.clipped, u_f > 130.0) and out.clipped.any()
    np.testing.assert_array_equal(out.tension, np.minimum(u_f, 130.0))  # the measurement is not used
    assert out.command is None and out.v == 1.0


def test_bad_input_names_its_field():
    ctl = musculo.Controller("swing-up", "proposed")
    with pytest.raises(GeometryError) as err:
        ctl.step_task(0.0, [0.9, 0.0], [0.0, 0.0])
    assert err.value.field == "x" and ctl.steps == 0
    with pytest.raises(ParameterError) as err:
        ctl.step(0.0, ctl.theta0, [0, 0], lengths=np.ones(6), velocities=np.zeros(6))
    assert err.value.field == "lengths"
    hill = musculo.Controller(
        musculo.load_scenario("swing-up").with_overrides({"muscles.hill": {}}, "proposed"), "proposed"
    )
    with pytest.raises(ParameterError) as err:
        hill.step(0.0, hill.theta0, [0, 0], lengths=np.ones(5), velocities=np.zeros(5))
    assert err.value.field == "lengths, velocities"
    with pytest.raises(musculo.ScenarioError):
        musculo.Controller("swing-up", "nonsense")


def test_a_measurement_of_the_wrong_shape_or_type_is_one_error_and_any_number_type_is_a_float():
    ctl = musculo.Controller("swing-up", "proposed")
    for theta, dtheta in (([0.5, 1.5, 0.0], [0, 0]), ([0.5], [0, 0]), ("ab", [0, 0]), ([0.5, None], [0, 0])):
        with pytest.raises(ParameterError) as err:
            ctl.step(0.0, theta, dtheta)
        assert err.value.field == "t, theta, dtheta" and ctl.steps == 0
    with pytest.raises(ParameterError) as err:
        ctl.step_task(0.0, "ab", [0, 0])
    assert err.value.field == "t, x, dx" and ctl.steps == 0
    with pytest.raises(ParameterError):
        ctl.step("soon", ctl.theta0, [0, 0])
    # ints and float32 are the floats they hold (and compile nothing new)
    th = np.asarray(ctl.theta0, dtype=np.float32)
    first = list(ctl.step(0, th, [0, 0]).tension)
    ctl.reset()
    again = list(ctl.step(0.0, [float(th[0]), float(th[1])], [0.0, 0.0]).tension)
    assert first == again


def test_text_booleans_and_times_beyond_the_bound_are_refused_naming_the_argument():
    from musculo.sim.realtime import MAX_TIME_S

    ctl = musculo.Controller("swing-up", "proposed")
    th0 = list(ctl.theta0)
    for args, field in (
        (("0.1", th0, [0.0, 0.0]), "t"),
        ((True, th0, [0.0, 0.0]), "t"),
        ((0.0, [str(th0[0]), th0[1]], [0.0, 0.0]), "theta"),
        ((0.0, th0, [False, 0.0]), "dtheta"),
        ((0.0, th0, np.array([True, False])), "dtheta"),
        ((np.nextafter(MAX_TIME_S, 2e9), th0, [0.0, 0.0]), "t"),
        ((-1e16, th0, [0.0, 0.0]), "t"),
    ):
        with pytest.raises(ParameterError) as err:
            ctl.step(*args)
        assert err.value.field == field and ctl.steps == 0, args
    with pytest.raises(ParameterError) as err:
        ctl.step_task(0.0, ["0.3", 0.2], [0.0, 0.0])
    assert err.value.field == "x"
    with pytest.raises(ParameterError) as err:
        ctl.step(1e16, th0, [0.0, 0.0])
    assert "half a control period" not in str(err.value) and "beyond the largest time" in str(err.value)
    # at the bound, steps a period apart are steps a period apart
    ctl.step(MAX_TIME_S - 1e-3, th0, [0.0, 0.0])
    ctl.step(MAX_TIME_S, th0, [0.0, 0.0])
    assert ctl.steps == 2



def test_the_controller_takes_the_plant_and_refuses_a_model_with_its_own_geometry(tmp_path):
    """The exported arm shares the scenario's geometry: the same tensions; a user's model is refused."""
    from musculo import Plant, PlantError

    plain = musculo.Controller("swing-up", "proposed")
    on_mujoco = musculo.Controller("swing-up", "proposed", plant=Plant.of("mujoco"))
    theta, dtheta = plain.theta0, np.zeros(2)
    a, b = plain.step(0.0, theta, dtheta), on_mujoco.step(0.0, theta, dtheta)
    assert a.tension.tobytes() == b.tension.tobytes()
    path = tmp_path / "arm.xml"
    path.write_text(export_mjcf(musculo.load_scenario("swing-up")))
    with pytest.raises(PlantError, match=r"^plant: the real-time controller measures with the scenario"):
        musculo.Controller("swing-up", "proposed", plant=Plant.mujoco(str(path)))
    with pytest.raises(PlantError, match="plant"):
        musculo.Controller("swing-up", "proposed", plant="lab")
