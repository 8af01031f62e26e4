"""musculo's Gymnasium environments: the checker, the paper's controller through them, the vector kernel.

The strongest check is :class:`PaperPolicy`: the paper's controller acting
only on the observations gives, through the environment, the very run
:func:`musculo.simulate` gives (tensions, or Hill commands, and the whole
trajectory, to the bit), so the observation is the controller's delayed
camera view and the environment's step is the closed loop's plant.
"""

import subprocess
import sys
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import musculo  # noqa: E402
import musculo.envs  # noqa: E402
from musculo import ScenarioError  # noqa: E402
from musculo.envs import IDS, TASKS, MusculoEnv, MusculoVectorEnv, PaperPolicy  # noqa: E402
from musculo.envs.tasks import CENTER_OUT_RADIUS, CENTER_OUT_START  # noqa: E402
from musculo.physics import end_point  # noqa: E402


def short(name="swing-up", duration=1.0, **over):
    return musculo.load_scenario(name).with_overrides({"task.duration": duration, **over}, "proposed")


def episode(env, policy, **reset):
    """Run one episode with ``policy``; the actions and the states after each step (from proprioception)."""
    obs, info = env.reset(**reset)
    policy.reset()
    actions, states = [], [obs[8:12].copy()]
    while True:
        a = policy(obs)
        actions.append(a)
        obs, reward, terminated, truncated, _ = env.step(a)
        states.append(obs[8:12].copy())
        if terminated or truncated:
            return np.array(actions), np.array(states), info


@pytest.mark.parametrize("name", list(TASKS))
@pytest.mark.parametrize("proprioception", [False, True])
def test_gymnasiums_checker_passes_for_every_registered_environment(name, proprioception):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(IDS[name], proprioception=proprioception)
    with warnings.catch_warnings():
        # its advice on unbounded observations and on actions in [-1, 1]: the units are the point
        warnings.filterwarnings("ignore", message=".*(infinity|symmetric and normalized).*")
        check_env(env.unwrapped, skip_render_check=True)
    assert env.unwrapped.observation_space.shape == ((12,) if proprioception else (8,))


def test_importing_musculo_imports_no_gymnasium():
    code = "import sys, musculo; musculo.simulate, musculo.Controller; print('gymnasium' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize(
    "case, over",
    [
        ("swing-up", {}),
        ("swing-up-limit", {}),
        ("camera", {"controller.camera_period": 0.01, "controller.camera_noise": 0.001, "sim.seed": 4}),
    ],
)
def test_the_paper_policy_through_the_environment_is_simulate_bit_for_bit(case, over):
    name = "swing-up-limit" if case == "swing-up-limit" else "swing-up"
    sc = short(name, 1.2, **over)
    env = MusculoEnv(scenario=sc, proprioception=True)
    actions, states, _ = episode(env, PaperPolicy(env), seed=1, options={"noise_seed": sc.sim.seed})
    r = musculo.simulate(sc, "proposed")
    assert actions.shape == (sc.n_samples(), 6)
    assert np.array_equal(actions, r.alpha[:-1])  # the last sample's tensions are never applied
    assert np.array_equal(states[:, :2], r.theta) and np.array_equal(states[:, 2:], r.dtheta)


def test_the_paper_policy_with_hill_muscles_gives_simulates_commands_and_run():
    sc = short("swing-up", 0.8, **{"muscles.hill": {}, "sim.substeps": 2})
    env = MusculoEnv(scenario=sc, proprioception=True)
    assert env.action_space.high.tolist() == [1.0] * 6
    actions, states, _ = episode(env, PaperPolicy(env))
    r = musculo.simulate(sc, "proposed")
    assert np.array_equal(actions, r.ctrl[:-1])
    assert np.array_equal(states[:, :2], r.theta) and np.array_equal(states[:, 2:], r.dtheta)
    with pytest.raises(ScenarioError) as err:
        PaperPolicy(MusculoEnv(scenario=sc))
    assert err.value.field == "proprioception"


def test_center_out_draws_its_eight_targets_and_the_paper_controller_reaches_them():
    env = gymnasium.make(IDS["CenterOut"]).unwrapped
    targets = env.targets
    angles = np.arctan2(targets[:, 1] - CENTER_OUT_START[1], targets[:, 0] - CENTER_OUT_START[0])
    np.testing.assert_allclose(np.linalg.norm(targets - CENTER_OUT_START, axis=1), CENTER_OUT_RADIUS)
    np.testing.assert_allclose(np.sort(np.mod(angles, 2 * np.pi)), np.arange(8) * np.pi / 4, atol=1e-12)
    seen = {tuple(env.reset(seed=s)[1]["target"]) for s in range(40)}
    assert len(seen) == 8
    # the scenario behind it: the paper's controller ends within 8 mm of each target (5 s)
    rows = musculo.simulate_many(env.scenario, [{"task.xd": list(t)} for t in targets])
    assert max(r["final_error_m"] for r in rows) < 0.008


def test_observation_is_the_delayed_camera_and_the_reward_and_time_limit_are_as_documented():
    sc = short("swing-up", 0.5)  # 500 steps; the camera is 300 samples late
    env = MusculoEnv(scenario=sc, effort=0.3, max_tension=200.0)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    states = [env.state]
    for k in range(500):
        a = rng.uniform(-50, 250, 6)  # outside the bounds too: clipped
        obs, reward, terminated, truncated, info = env.step(a)
        states.append(env.state)
        applied = np.clip(a, 0, 200.0)
        x = end_point(sc.arm, states[-1][:2])
        e0 = np.linalg.norm(np.subtract(sc.task.x0, sc.task.xd))
        expected = -np.linalg.norm(x - sc.task.xd) / e0 - 0.3 * np.mean((applied / 200.0) ** 2)
        assert reward == pytest.approx(expected, abs=1e-12)
        seen = states[max(0, k + 1 - 300)]
        np.testing.assert_allclose(obs[:2], end_point(sc.arm, seen[:2]), atol=1e-15)
        np.testing.assert_array_equal(obs[4:6], seen[:2])
        np.testing.assert_array_equal(obs[6:8], sc.task.xd)
        assert not terminated and truncated == (k == 499) and info == {}


def test_a_diverging_arm_terminates_with_the_documented_penalty():
    sc = short("swing-up", 1.0, **{"sim.max_speed": 20.0})
    env = MusculoEnv(scenario=sc, max_tension=5000.0)
    env.reset(seed=0)
    push = np.array([5000.0, 0, 0, 0, 0, 0])
    k, terminated = 0, False
    while not terminated and k < 1000:
        obs, reward, terminated, truncated, _ = env.step(push)
        k += 1
    assert terminated and not truncated and k < 1000
    assert reward == -(1000 - k + 1)
    assert np.all(np.isfinite(obs))


def test_the_vector_environment_is_its_arms_one_by_one_and_resets_on_the_next_step():
    sc = short("swing-up", 0.05, **{"controller.delay": 0.02, "controller.camera_noise": 0.001})
    n = 5
    vec = MusculoVectorEnv(n, scenario=sc, workers=2)
    obs, infos = vec.reset(seed=3, options={"noise_seed": 11})
    singles = [MusculoEnv(scenario=sc) for _ in range(n)]
    single_obs = [e.reset(options={"noise_seed": 11})[0] for e in singles]
    np.testing.assert_array_equal(obs, single_obs)
    rng = np.random.default_rng(5)
    for k in range(50):
        a = rng.uniform(0, 200, (n, 6))
        obs, rew, term, trunc, _ = vec.step(a)
        outs = [e.step(a[i]) for i, e in enumerate(singles)]
        np.testing.assert_array_equal(obs, [o[0] for o in outs])
        np.testing.assert_array_equal(rew, [o[1] for o in outs])
        assert trunc.all() == (k == 49) and not term.any()
    # the next step starts new episodes, ignoring the actions: reward 0, the first observation
    first = obs
    obs, rew, term, trunc, _ = vec.step(np.full((n, 6), 1e4))
    assert not rew.any() and not term.any() and not trunc.any()
    theta0 = musculo.physics.inverse_kinematics(sc.arm, sc.task.x0)
    np.testing.assert_array_equal(obs[:, 4:6], np.tile(theta0, (n, 1)))  # at rest at x0 again
    np.testing.assert_array_equal(obs[:, 2:4], 0.0)  # a noisy camera's first frame: no velocity
    assert np.max(np.abs(obs[:, :2] - sc.task.x0)) < 0.005 and not np.array_equal(obs, first)
    assert len({tuple(o) for o in obs[:, :2]}) == n  # each arm's episode has its own noise seed
    # the same again on one thread
    one = MusculoVectorEnv(n, scenario=sc, workers=1)
    again = MusculoVectorEnv(n, scenario=sc, workers=2)
    o1, _ = one.reset(seed=9)
    o2, _ = again.reset(seed=9)
    a = np.full((n, 6), 120.0)
    for _ in range(10):
        o1, o2 = one.step(a)[0], again.step(a)[0]
    np.testing.assert_array_equal(o1, o2)


def test_make_vec_builds_the_vector_environment_of_each_id():
    for name in TASKS:
        envs = gymnasium.make_vec(IDS[name], num_envs=3, vectorization_mode="vector_entry_point")
        assert isinstance(envs, MusculoVectorEnv) and envs.observation_space.shape == (3, 8)
        obs, infos = envs.reset(seed=0)
        obs2, *_ = envs.step(envs.action_space.sample())
        assert obs.shape == obs2.shape == (3, 8) and np.all(np.isfinite(obs2))


def test_muscle_noise_acts_on_the_action_reproducibly():
    sc = short("swing-up", 0.5, **{"muscles.noise": 0.2})
    runs = []
    for seed in (1, 1, 2):
        env = MusculoEnv(scenario=sc, proprioception=True)
        env.reset(options={"noise_seed": seed})
        for _ in range(300):
            obs = env.step(np.full(6, 120.0))[0]
        runs.append(obs)
    assert np.array_equal(runs[0], runs[1]) and not np.array_equal(runs[0], runs[2])


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: MusculoEnv(task="Nope"), "task"),
        (lambda: MusculoEnv(scenario="swing-up", controller="feedforward"), "controller"),
        (lambda: MusculoEnv(scenario="swing-up", effort=-1.0), "effort"),
        (lambda: MusculoEnv(scenario="swing-up", render_mode="human"), "render_mode"),
        (lambda: MusculoVectorEnv(0, task="SwingUp"), "num_envs"),
        (lambda: MusculoVectorEnv(10**9, task="SwingUp"), "num_envs"),
        (lambda: MusculoVectorEnv(2, task="SwingUp", workers=99), "workers"),
        (lambda: MusculoVectorEnv(2, task="SwingUp").step(np.zeros((2, 6))), "step"),
    ],
)
def test_bad_setups_name_their_field(make, field):
    with pytest.raises(musculo.MusculoError) as err:
        make()
    assert err.value.field == field


def test_bad_actions_and_options_name_their_field():
    env = MusculoEnv(task="SwingUp")
    env.reset(seed=0)
    for bad in (np.zeros(5), [np.nan] * 6):
        with pytest.raises(ScenarioError) as err:
            env.step(bad)
        assert err.value.field == "action"
    with pytest.raises(ScenarioError) as err:
        env.reset(options={"target": 3})
    assert err.value.field == "options.target"
    vec = MusculoVectorEnv(2, task="SwingUp")
    vec.reset(seed=0)
    with pytest.raises(ScenarioError) as err:
        vec.step(np.zeros((3, 6)))
    assert err.value.field == "actions"


def test_a_step_after_the_episode_ended_or_before_a_reset_is_refused_as_gymnasium_does():
    """The single environment does not restart by itself: a step after truncation would begin at x0."""
    from gymnasium.error import ResetNeeded

    env = MusculoEnv(scenario=short(duration=0.5))
    with pytest.raises(ResetNeeded, match=r"^step: Cannot call env\.step\(\) before calling env\.reset\(\)$"):
        env.step(np.zeros(6))
    env.reset(seed=0)
    for k in range(500):
        _, _, terminated, truncated, _ = env.step(np.zeros(6))
        assert not terminated and truncated == (k == 499)
    for _ in range(2):
        with pytest.raises(ResetNeeded) as err:
            env.step(np.zeros(6))
        assert isinstance(err.value, ScenarioError) and err.value.field == "step"
        assert "after the episode has terminated or been truncated" in str(err.value)
    env.reset(seed=1)
    _, _, terminated, truncated, _ = env.step(np.zeros(6))  # a new episode steps again
    assert not (terminated or truncated)
    vec = MusculoVectorEnv(2, scenario=short(duration=0.5), workers=1)
    with pytest.raises(ResetNeeded):
        vec.step(np.zeros((2, 6)))


def test_an_environment_takes_the_plant_and_refuses_one_it_cannot_step():
    """The environments step the built-in arm: "builtin" or its Plant runs, MuJoCo is refused naming plant."""
    from musculo import Plant, PlantError

    env = MusculoEnv("CenterOut", plant=Plant.builtin())
    assert env.setup.scenario.name
    for plant in ("mujoco", Plant.of("mujoco")):
        with pytest.raises(PlantError, match="plant: an environment steps the built-in arm"):
            MusculoEnv("CenterOut", plant=plant)
        with pytest.raises(PlantError, match="plant"):
            MusculoVectorEnv(2, "CenterOut", plant=plant)
