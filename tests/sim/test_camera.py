"""A camera like a camera (SPEC sec. 11): frames, their noise, the muscles' noise, the seed.

The generator is tested for its statistics and for being a pure function of
(seed, sample, draw); the kernel's tensions are recomputed here at every
sample from the recorded states, the public model functions and the public
draws, with the camera written out in NumPy as SPEC sec. 11 states it.
"""

import os
import subprocess
import sys

import numpy as np
import pytest

import musculo
from musculo import MusculoError
from musculo._jit import jit
from musculo.control.feedforward import feedforward_input
from musculo.physics import end_point, force_to_tension, jacobian
from musculo.sim._random import normal, normal_pair
from musculo.sim.prepare import prepare, resolve
from musculo.sim.record import plain_camera


@jit
def _draws(seeds, ks, js):
    out = np.empty((seeds.shape[0], ks.shape[0], js.shape[0]))
    for a in range(seeds.shape[0]):
        for b in range(ks.shape[0]):
            for c in range(js.shape[0]):
                out[a, b, c] = normal(seeds[a], ks[b], js[c])
    return out


def draws(seeds, ks, js):
    return _draws(np.asarray(seeds, dtype=np.uint64), np.asarray(ks, np.int64), np.asarray(js, np.int64))


# --------------------------------------------------------------------------
# the generator
# --------------------------------------------------------------------------


def test_draws_are_standard_normal():
    from scipy import stats  # here: scipy.stats takes a second to import

    x = draws([7], np.arange(20_000), np.arange(10)).ravel()  # 200,000 draws
    n = x.size
    assert abs(x.mean()) < 4 / np.sqrt(n)
    assert abs(x.var() - 1.0) < 4 * np.sqrt(2 / n)
    assert abs(stats.skew(x)) < 4 * np.sqrt(6 / n)
    assert abs(stats.kurtosis(x)) < 4 * np.sqrt(24 / n)
    assert stats.kstest(x, "norm").pvalue > 1e-3
    # the tails are there (Box-Muller from 53-bit uniforms), but not beyond reason
    assert 0.5 * n * 2 * stats.norm.sf(3) < np.sum(np.abs(x) > 3) < 1.5 * n * 2 * stats.norm.sf(3)


def test_draws_are_independent_across_samples_draws_and_seeds():
    x = draws([1, 2], np.arange(20_000), np.arange(8))  # (seed, k, j)
    n = x.shape[1]
    bound = 4.5 / np.sqrt(n)
    for j in range(8):
        for i in range(j + 1, 8):  # across draws of one sample (the two of a pair included)
            assert abs(np.corrcoef(x[0, :, j], x[0, :, i])[0, 1]) < bound, (j, i)
        for lag in (1, 2, 3):  # across neighbouring samples
            assert abs(np.corrcoef(x[0, :-lag, j], x[0, lag:, j])[0, 1]) < bound, (j, lag)
        assert abs(np.corrcoef(x[0, :, j], x[1, :, j])[0, 1]) < bound  # across neighbouring seeds
    # squares too: a Box-Muller pair shares its radius, and still r cos and r sin are uncorrelated in square
    assert abs(np.corrcoef(x[0, :, 0] ** 2, x[0, :, 1] ** 2)[0, 1]) < bound


def test_a_draw_is_a_function_of_seed_sample_and_draw_alone():
    ks = np.array([5, 0, 123456789, 5, 2**40])
    js = np.array([3, 0, 7, 2])
    a = draws([11], ks, js)
    b = draws([11], ks[::-1], js[::-1])[:, ::-1, ::-1]  # another order of calls
    assert np.array_equal(a, b)
    assert np.array_equal(a[0, 0], a[0, 3])  # the same (k, j) twice
    assert not np.array_equal(draws([12], ks, js), a)
    # a pair is draws 2p and 2p + 1: of sample 5, draws 2 and 3 are a[0, 0, 3] and a[0, 0, 0]
    assert normal_pair(np.uint64(11), 5, 1) == (a[0, 0, 3], a[0, 0, 0])


def test_uncompiled_draws_equal_the_compiled_ones():
    code = (
        "import numpy as np; from musculo.sim._random import normal; "
        "print(repr([float(normal(np.uint64(s), k, j)) for s in (0, 9, 2**64 - 1) for k in (0, 1, 999) "
        "for j in range(5)]))"
    )
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    out = subprocess.run([sys.executable, "-W", "error", "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    expected = [
        float(normal(np.uint64(s), k, j)) for s in (0, 9, 2**64 - 1) for k in (0, 1, 999) for j in range(5)
    ]
    assert eval(out.stdout) == expected


# --------------------------------------------------------------------------
# the camera and the noise in the closed loop
# --------------------------------------------------------------------------


def replay(result, scenario, ctrl):
    """alpha and v at every sample from the recorded states, with the camera of SPEC sec. 11 in NumPy."""
    arm, muscles, task, sim = scenario.arm, scenario.muscles, scenario.task, scenario.sim
    uf = feedforward_input(arm, muscles, scenario.estimate, ctrl, task.xd)
    Ts = sim.control_period
    D = ctrl.delay_samples(Ts)
    P = ctrl.frame_samples(Ts)
    seed = np.uint64(sim.seed)
    sigma, sv, c = ctrl.camera_noise, ctrl.camera_velocity_noise, scenario.muscle_noise
    frames, last = {}, None
    for kf in range(0, len(result.t), P):
        th, w = result.theta[kf], result.dtheta[kf]
        x = end_point(arm, th) + sigma * np.array([normal(seed, kf, 0), normal(seed, kf, 1)])
        v = jacobian(arm, th) @ w
        if sigma > 0 and sv is None:
            v = np.zeros(2) if kf == 0 else (x - last) / (P * Ts)
        elif sv:
            v = v + sv * np.array([normal(seed, kf, 2), normal(seed, kf, 3)])
        last = x
        frames[kf] = (x, v, force_to_tension(arm, muscles, th))
    z = np.zeros(2)
    alphas, vs = [], []
    for k in range(len(result.t)):
        x, vel, Jhat = frames[P * ((k - D) // P) if k >= D else 0]
        err = x - np.array(task.xd)
        f = np.array(ctrl.kp) * err + np.array(ctrl.kv) * vel + np.array(ctrl.ki) * z
        bar = uf - Jhat @ f
        if c:
            bar = bar + c * bar * np.array([normal(seed, k, 4 + i) for i in range(len(bar))])
        v = 1.0
        if ctrl.alpha_max is not None and bar.max() >= ctrl.alpha_max:
            v = ctrl.alpha_max / bar.max()
        alphas.append(np.maximum(v * bar, 0.0))
        vs.append(v)
        z = z + Ts * err
    return np.array(alphas), np.array(vs)


def _scenario(name="swing-up-limit", duration=1.0, **over):
    return musculo.load_scenario(name).with_overrides({"task.duration": duration, **over}, "proposed")


CAMERAS = {
    "frames": {"controller.camera_period": 0.02},
    "frames, odd delay": {"controller.camera_period": 0.007, "controller.delay": 0.05},
    "noise, velocity from frames": {"controller.camera_period": 0.01, "controller.camera_noise": 0.002},
    "noise, measured velocity": {
        "controller.camera_noise": 0.001,
        "controller.camera_velocity_noise": 0.02,
        "sim.seed": 5,
    },
    "muscles": {"muscles.noise": 0.1, "sim.seed": 3},
    "all": {
        "controller.camera_period": 0.004,
        "controller.camera_noise": 0.001,
        "muscles.noise": 0.05,
        "sim.seed": 2**32 - 1,
    },
}


@pytest.mark.parametrize("case", list(CAMERAS))
def test_the_controller_acts_on_the_newest_frame_as_the_camera_reports_it(case):
    sc = _scenario(**CAMERAS[case])
    ctrl = sc.controller("proposed")
    r = musculo.simulate(sc, "proposed")
    assert not r.diverged
    alpha, v = replay(r, sc, ctrl)
    np.testing.assert_allclose(r.alpha, alpha, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.v, v, rtol=0, atol=1e-12)
    assert np.any(r.v < 1.0)  # the limit acted, after the noise


def test_frames_are_held_the_feedback_moves_only_when_a_new_frame_is_seen():
    # without the integral the tensions are a function of the seen frame alone
    sc = _scenario("swing-up", 0.6, **{"controller.camera_period": 0.025, "controller.ki": [0.0, 0.0]})
    r = musculo.simulate(sc, "proposed")
    changes = np.flatnonzero(np.any(np.diff(r.alpha, axis=0) != 0.0, axis=1)) + 1
    D, P = 300, 25
    assert changes.size and np.all((changes - D) % P == 0) and changes.min() == D + P


def test_without_the_new_settings_every_run_is_the_old_one_bit_for_bit(paper_runs):
    plain = {"controller.camera_period": 0.001, "controller.camera_noise": 0.0, "muscles.noise": 0.0}
    for seed in (0, 17):
        sc = musculo.load_scenario("swing-up-limit").with_overrides({**plain, "sim.seed": seed}, "proposed")
        assert plain_camera(prepare(*resolve(sc, "proposed")).settings)
        r = musculo.simulate(sc, "proposed")
        ref = paper_runs["swing-up-limit", "proposed"]
        for field in ("theta", "dtheta", "alpha", "v"):
            assert np.array_equal(getattr(r, field), getattr(ref, field)), field


def test_a_settings_record_without_the_camera_fields_is_the_camera_of_sec_6(paper_runs):
    # a record made by np.zeros (as a lower-level caller may make one) has frame_samples 0
    run = prepare(*resolve("swing-up-limit", "proposed"))
    run.settings["frame_samples"] = 0
    assert plain_camera(run.settings)
    r = run.run()
    ref = paper_runs["swing-up-limit", "proposed"]
    assert np.array_equal(r.alpha, ref.alpha) and np.array_equal(r.theta, ref.theta)


def test_the_seed_fixes_the_run_and_another_seed_gives_another():
    over = {"controller.camera_noise": 0.002, "muscles.noise": 0.05}
    a = musculo.simulate(_scenario(**over, **{"sim.seed": 1}), "proposed")
    b = musculo.simulate(_scenario(**over, **{"sim.seed": 1}), "proposed")
    c = musculo.simulate(_scenario(**over, **{"sim.seed": 2}), "proposed")
    assert np.array_equal(a.alpha, b.alpha) and np.array_equal(a.theta, b.theta)
    assert np.max(np.abs(a.alpha - c.alpha)) > 1.0


def test_muscle_noise_has_the_stated_spread():
    from scipy import stats  # here: scipy.stats takes a second to import

    # feed-forward alone, no limit: alpha = u_f (1 + c n), n standard normal per sample and muscle
    sc = musculo.load_scenario("swing-up").with_overrides(
        {"task.duration": 2.0, "muscles.noise": 0.1, "sim.seed": 4}, "feedforward"
    )
    sc = sc.with_overrides({"controller.alpha_max": float("inf")}, "feedforward")
    r = musculo.simulate(sc, "feedforward")
    ctrl = sc.controller("feedforward")
    uf = feedforward_input(sc.arm, sc.muscles, sc.estimate, ctrl, sc.task.xd)
    n = (r.alpha / uf - 1.0) / 0.1
    assert abs(n.mean()) < 4 / np.sqrt(n.size) and abs(n.std() - 1.0) < 4 / np.sqrt(2 * n.size)
    assert stats.kstest(n.ravel(), "norm").pvalue > 1e-3
    assert abs(np.corrcoef(n[:-1].ravel(), n[1:].ravel())[0, 1]) < 4 / np.sqrt(n.size)


def test_the_same_seed_gives_the_same_run_on_both_plants():
    pytest.importorskip("mujoco")
    sc = _scenario("swing-up", 1.0, **CAMERAS["all"])
    a = musculo.simulate(sc, "proposed")
    b = musculo.simulate(sc, "proposed", plant="mujoco")
    # the plants agree to rounding; different draws would differ by newtons
    assert np.max(np.abs(a.alpha - b.alpha)) < 1e-9
    assert np.max(np.abs(a.x - b.x)) < 1e-12


def test_a_batch_draws_what_each_run_draws_alone():
    base = _scenario("swing-up", 1.0, **{"controller.camera_noise": 0.001, "muscles.noise": 0.05})
    overrides = [{"sim.seed": s} for s in (0, 1, 2, 3)]
    batch = musculo.simulate_many(base, overrides, trajectories=True, workers=2)
    for d, r in zip(overrides, batch.results, strict=True):
        one = musculo.simulate(base.with_overrides(d, "proposed"), "proposed")
        assert np.array_equal(r.alpha, one.alpha) and np.array_equal(r.theta, one.theta)


def test_the_uncompiled_loop_draws_the_same_noise_bit_for_bit(tmp_path):
    over = CAMERAS["all"]
    code = (
        "import sys, numpy as np, musculo; "
        f"sc = musculo.load_scenario('swing-up-limit').with_overrides({{'task.duration': 0.4, **{over!r}}}, "
        "'proposed'); r = musculo.simulate(sc, 'proposed'); "
        "np.savez(sys.argv[1], theta=r.theta, alpha=r.alpha, v=r.v)"
    )
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    out = tmp_path / "u.npz"
    subprocess.run(
        [sys.executable, "-c", code, str(out)], env=env, check=True, capture_output=True, timeout=300
    )
    made = np.load(out)
    sc = _scenario("swing-up-limit", 0.4, **over)
    r = musculo.simulate(sc, "proposed")
    for f in ("theta", "alpha", "v"):
        assert np.array_equal(getattr(r, f), made[f]), f


@pytest.mark.parametrize(
    "override, field",
    [
        ({"controller.camera_period": 0.0015}, "controller.camera_period"),
        ({"controller.camera_period": 0.0}, "controller.camera_period"),
        ({"controller.camera_period": 0.8}, "controller.camera_period"),  # 0.3 + 0.8 > 1 s
        ({"controller.camera_noise": -0.001}, "controller.camera_noise"),
        ({"controller.camera_noise": float("nan")}, "controller.camera_noise"),
        ({"controller.camera_velocity_noise": -1.0}, "controller.camera_velocity_noise"),
        ({"muscles.noise": 1.5}, "muscles.noise"),
        ({"muscles.noise": True}, "muscles.noise"),
        ({"sim.seed": -1}, "sim.seed"),
        ({"sim.seed": 2**32}, "sim.seed"),
        ({"sim.seed": 1.5}, "sim.seed"),
    ],
)
def test_bad_camera_and_noise_settings_name_their_field(override, field):
    with pytest.raises(MusculoError) as err:
        musculo.simulate(_scenario("swing-up", 1.0, **override), "proposed")
    assert err.value.field == field


def test_camera_and_noise_from_a_file_and_its_one_line_error(tmp_path, capsys):
    from musculo.cli import main

    good = tmp_path / "cam.toml"
    good.write_text(
        'base = "swing-up"\n[task]\nduration = 0.5\n[controller]\ncamera_period = 0.01\n'
        "camera_noise = 0.001\n[muscles]\nnoise = 0.02\n[sim]\nseed = 9\n"
    )
    sc = musculo.load_scenario(good)
    assert (sc.controller().camera_period, sc.controller().camera_noise) == (0.01, 0.001)
    assert (sc.muscle_noise, sc.sim.seed, sc.muscles) == (0.02, 9, musculo.load_scenario("swing-up").muscles)
    bad = tmp_path / "bad.toml"
    bad.write_text('base = "swing-up"\n[sim]\nseed = "9"\n')
    assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sim.seed" in err[0]
