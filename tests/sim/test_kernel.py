"""The compiled closed loop: its sampling, delay and saturation semantics.

The controller output at each sample is recomputed here, from the record and
the public (validated) model functions, to check what the kernel does against
SPEC sec. 5-6; the kernel is also pinned to a stored run of the same code
executed uncompiled.
"""

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import musculo
from musculo import ControllerConfig, ScenarioError
from musculo.control.feedforward import feedforward_input
from musculo.physics import end_point, force_to_tension, jacobian
from musculo.sim._control_law import control_law
from musculo.sim.record import RUN_DTYPE, Saturation

REFERENCE = Path(__file__).resolve().parents[1] / "data" / "reference_trajectories.npz"


CASES = {
    "swing-up/proposed": {},
    "swing-down/proposed": {},
    "swing-up-limit/proposed": {},
    "swing-up-limit/feedforward": {},
    "swing-up/proposed/hill-inverse": {"muscles.hill": {}, "sim.substeps": 2},
    "swing-down/proposed/hill-proportional": {"muscles.hill": {}, "controller.activation": "proportional"},
}


def _compiled_run(case):
    name, ctrl = case.split("/")[:2]
    sc = musculo.load_scenario(name).with_overrides({"task.duration": 1.0, **CASES[case]}, controller=ctrl)
    r = musculo.simulate(sc, ctrl)
    fields = ["theta", "dtheta", "alpha", "v"] + (["ctrl", "act"] if r.ctrl is not None else [])
    return r, fields


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_kernel_matches_stored_reference(case):
    """Made by tests/data/make_reference.py with NUMBA_DISABLE_JIT=1 (1 s runs).

    Within rounding: another machine's libm may round a sine differently
    from the one that made the file. The bit-for-bit check is the next test,
    which makes the reference on the machine that runs it.
    """
    ref = np.load(REFERENCE)
    r, fields = _compiled_run(case)
    assert sorted(f"{case}/{f}" for f in fields) == sorted(
        k for k in ref.files if k.rsplit("/", 1)[0] == case
    )
    x_ref, _ = musculo.physics.end_point_record(r.scenario.arm, ref[f"{case}/theta"], ref[f"{case}/dtheta"])
    assert np.max(np.abs(r.x - x_ref)) < 1e-12
    np.testing.assert_allclose(r.alpha, ref[f"{case}/alpha"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.v, ref[f"{case}/v"], rtol=0, atol=1e-12)
    if r.ctrl is not None:
        np.testing.assert_allclose(r.ctrl, ref[f"{case}/ctrl"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(r.act, ref[f"{case}/act"], rtol=0, atol=1e-12)


def test_compiled_kernel_equals_uncompiled_code_bit_for_bit(tmp_path):
    """The uncompiled closed loop runs, equals the compiled one exactly, and the stored file is current."""
    out = tmp_path / "ref.npz"
    script = REFERENCE.with_name("make_reference.py")
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    subprocess.run(
        [sys.executable, str(script), str(out)], check=True, env=env, capture_output=True, timeout=300
    )
    made, stored = np.load(out), np.load(REFERENCE)
    assert sorted(made.files) == sorted(stored.files)
    for case in CASES:
        r, fields = _compiled_run(case)
        for f in fields:
            np.testing.assert_array_equal(getattr(r, f), made[f"{case}/{f}"], err_msg=f"{case}/{f}")
    for key in stored.files:
        np.testing.assert_allclose(made[key], stored[key], rtol=0, atol=1e-9, err_msg=key)


def test_a_run_compiles_the_loop_of_its_own_muscle_model_only():
    """The muscles bundle's type picks the loop's body: an ideal run compiles no Hill-type muscles' code.

    One fresh process runs ideal muscles, then Hill-type ones, and says after each which loops
    and whether the Hill step are compiled (or loaded from the cache) so far.
    """
    code = (
        "import musculo\n"
        "from musculo.physics._hill import hill_step\n"
        "from musculo.sim._loop import closed_loop\n"
        "sc = musculo.load_scenario('swing-up').with_overrides({'task.duration': 0.5})\n"
        "for muscles in ({}, {'muscles.hill': {}}):\n"
        "    musculo.simulate(sc.with_overrides(muscles), 'proposed')\n"
        "    names = sorted({str(sig[3]).split('(')[0] for sig in closed_loop.signatures})\n"
        "    print(*names, 'hill_step' if hill_step.signatures else '-')\n"
    )
    command = [sys.executable, "-c", code]
    out = subprocess.run(command, check=True, capture_output=True, text=True, timeout=600)
    ideal, hill = (line.split() for line in out.stdout.splitlines())
    assert ideal == ["IdealMuscles", "-"]  # one loop; on a cold cache no Hill step compiled either
    assert hill[:2] == ["HillMuscles", "IdealMuscles"] and len(hill) == 3  # the Hill run added its own


def replay_controller(result, scenario, ctrl):
    """Recompute alpha and v at every sample from the recorded states."""
    arm, muscles, task = scenario.arm, scenario.muscles, scenario.task
    uf = feedforward_input(arm, muscles, scenario.estimate, ctrl, task.xd)
    D = ctrl.delay_samples(scenario.sim.control_period)
    period = scenario.sim.control_period
    theta0 = result.theta[0]
    z = np.zeros(2)
    alphas, vs = [], []
    for k in range(len(result.t)):
        th, w = (result.theta[k - D], result.dtheta[k - D]) if k >= D else (theta0, np.zeros(2))
        err = end_point(arm, th) - np.array(task.xd)
        vel = jacobian(arm, th) @ w
        f = np.array(ctrl.kp) * err + np.array(ctrl.kv) * vel + np.array(ctrl.ki) * z
        bar = uf - force_to_tension(arm, muscles, th) @ f
        v = 1.0
        if ctrl.alpha_max is not None and bar.max() >= ctrl.alpha_max:
            v = ctrl.alpha_max / bar.max()
        alphas.append(np.maximum(v * bar, 0.0))
        vs.append(v)
        z = z + period * err
    return np.array(alphas), np.array(vs)


@pytest.mark.parametrize("delay", [0.0, 0.05, 0.3])
def test_controller_sees_the_state_delay_samples_ago(delay):
    sc = musculo.load_scenario("swing-up-limit").with_overrides(
        {"task.duration": 1.0, "controller.delay": delay}, controller="proposed"
    )
    ctrl = sc.controller("proposed")
    r = musculo.simulate(sc, "proposed")
    alpha, v = replay_controller(r, sc, ctrl)
    np.testing.assert_allclose(r.alpha, alpha, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.v, v, rtol=0, atol=1e-12)
    assert np.any(r.v < 1.0)  # the limit was active, so v was exercised


def test_before_the_delay_only_the_integral_moves():
    """Before t = T the camera sees the resting start: constant error, so the
    tensions change only through the integral term, linearly in time."""
    sc = musculo.load_scenario("swing-up")
    r = musculo.simulate(sc.with_overrides({"task.duration": 0.5}, "proposed"), "proposed")
    D = 300
    second_difference = np.diff(r.alpha[:D], n=2, axis=0)
    assert np.max(np.abs(second_difference)) < 1e-9
    assert np.max(np.abs(r.alpha[D - 1] - r.alpha[0])) > 1e-3
    # and the arm starts at rest at x0
    np.testing.assert_allclose(r.x[0], sc.task.x0, atol=1e-12)
    np.testing.assert_allclose(r.dtheta[0], 0.0)


def test_one_row_per_sample_and_zero_order_hold():
    sc = musculo.load_scenario("swing-up").with_overrides(
        {"task.duration": 0.2, "sim.control_period": 0.002, "controller.delay": 0.1}, "proposed"
    )
    r = musculo.simulate(sc, "proposed")
    assert r.t.shape == (101,) and r.alpha.shape == (101, 6)
    np.testing.assert_allclose(r.t, np.arange(101) * 0.002)


def settings(alpha_max, saturation):
    rec = np.zeros((), dtype=RUN_DTYPE)
    rec["kp"] = (10.0, 10.0)
    rec["alpha_max"] = alpha_max
    rec["saturation"] = saturation
    return rec[()]


def test_control_law_output_limit_and_pull_only():
    uf = np.array([100.0, 150.0, 50.0, 10.0])
    Jhat = np.array([[1.0, 0.0], [0.0, -2.0], [0.5, 0.5], [20.0, 0.0]])
    z = np.zeros(2)
    bar = uf - Jhat @ (10.0 * np.array([1.0, 2.0]))  # [90, 190, 35, -190]
    out = np.empty(4)
    v, clips = control_law(settings(130.0, Saturation.SCALE), uf, Jhat, 1.0, 2.0, 0.0, 0.0, z, out)
    assert v == pytest.approx(130.0 / 190.0)
    np.testing.assert_allclose(out, np.maximum(bar * v, 0))  # balance kept: one common factor
    assert out.max() == pytest.approx(130.0) and clips == 1
    v, clips = control_law(settings(130.0, Saturation.CLIP), uf, Jhat, 1.0, 2.0, 0.0, 0.0, z, out)
    np.testing.assert_allclose(out, [90.0, 130.0, 35.0, 0.0])
    assert v == 1.0 and clips == 1
    v, clips = control_law(settings(np.inf, Saturation.NONE), uf, Jhat, 1.0, 2.0, 0.0, 0.0, z, out)
    np.testing.assert_allclose(out, [90.0, 190.0, 35.0, 0.0])
    # the integral is a left sum: each sample adds Ts times the error it used (Ts = 0 here)
    assert z.tolist() == [0.0, 0.0]


def test_feedforward_input_holds_the_estimated_gravity_at_the_target():
    sc = musculo.load_scenario("swing-up")
    ctrl = sc.controller("feedforward")
    uf = feedforward_input(sc.arm, sc.muscles, sc.estimate, ctrl, sc.task.xd)
    th_d = musculo.physics.inverse_kinematics(sc.arm, sc.task.xd)
    W = musculo.physics.moment_arms(sc.arm, sc.muscles, th_d)
    g_hat = musculo.physics.gravity_torque(sc.arm, th_d, mass=sc.estimate.mass, com=sc.estimate.com)
    np.testing.assert_allclose(W @ uf, g_hat, atol=1e-10)
    # the internal-force part is gamma * (I - W+W) 1: its mean over muscles is near gamma
    assert np.all(uf > 0)


def test_a_diverging_run_returns_and_says_so():
    sc = musculo.load_scenario("swing-down").with_overrides(
        {"controller.kp": [5000.0, 5000.0], "controller.kv": [0.0, 0.0]}, "feedback"
    )
    r = musculo.simulate(sc, "feedback")
    assert r.diverged and r.reason
    m = r.metrics()
    assert m["diverged"] is True and m["final_error_m"] is None and m["settling_time_s"] is None
    assert len(r.t) < sc.n_samples() + 1
    # the record stops at the last sane sample: nothing non-finite is handed on
    assert np.all(np.isfinite(r.theta)) and np.all(np.isfinite(r.alpha))


@pytest.mark.parametrize(
    "overrides, field",
    [
        ({"controller.delay": 0.0005}, "controller.delay"),
        ({"controller.delay": -0.1}, "controller.delay"),
        ({"controller.gamma": float("nan")}, "controller.gamma"),
        ({"task.xd": [0.9, 0.0]}, "task.xd"),
        ({"task.duration": 0.0}, "task.duration"),
        ({"sim.substeps": 0}, "sim.substeps"),
        ({"controller.kp": [1.0]}, "controller.kp"),
        ({"controller.gian": 1.0}, "controller.gian"),
    ],
)
def test_bad_input_names_the_field(overrides, field):
    pattern = field.replace(".", r"\.").replace("controller", r"controllers?(\.proposed)?")
    with pytest.raises(musculo.MusculoError, match=pattern):
        musculo.simulate(musculo.load_scenario("swing-up").with_overrides(overrides, "proposed"))


def test_simulate_accepts_a_controller_config_and_checks_it():
    r = musculo.simulate("swing-up", ControllerConfig(kind="feedforward", gamma=150.0))
    assert r.controller.kind == "feedforward" and not r.diverged
    with pytest.raises(musculo.MusculoError, match="controller.delay"):
        musculo.simulate("swing-up", ControllerConfig(delay=0.0004))
    with pytest.raises(ScenarioError, match="no proposed controller|unknown kind"):
        musculo.simulate(musculo.Scenario(controllers=(ControllerConfig(kind="feedback"),)), "proposed")


def test_metrics_by_definition():
    """Each metric recomputed from the recorded arrays with SPEC sec. 9's words."""
    r = musculo.simulate("swing-down", "proposed")
    m = r.metrics()
    xd, x0 = np.array(r.scenario.task.xd), np.array(r.scenario.task.x0)
    e = np.linalg.norm(r.x - xd, axis=1)
    e0 = np.linalg.norm(x0 - xd)
    assert m["final_error_m"] == pytest.approx(e[-1], rel=1e-12)
    assert m["steady_state_error_m"] == pytest.approx(e[r.t >= r.t[-1] - 1.0 - 1e-9].mean(), rel=1e-12)
    outside = np.nonzero(e > 0.05 * e0)[0]
    assert m["settling_time_s"] == pytest.approx(r.t[outside[-1] + 1])
    n = (xd - x0) / e0
    assert m["overshoot_m"] == pytest.approx(max(0.0, ((r.x - xd) @ n).max()))
    assert m["peak_force_N"] == pytest.approx(r.alpha.max()) and m["mean_force_N"] == pytest.approx(
        r.alpha.mean()
    )
    assert m["saturated_fraction"] == pytest.approx(np.mean(r.v < 1.0))
    own = np.linalg.norm(r.x - r.x[-1], axis=1) > 0.05 * np.linalg.norm(x0 - r.x[-1])
    assert m["settling_time_own_s"] == pytest.approx(r.t[np.nonzero(own)[0][-1] + 1])


def test_numba_cache_is_dropped_when_any_compiled_source_changes(tmp_path):
    """numba checks only a function's own file; the kernel inlines others, in other folders."""
    from musculo._jit import _drop_stale_cache

    (tmp_path / "physics").mkdir()
    (tmp_path / "sim").mkdir()
    (tmp_path / "figures").mkdir()
    muscles = tmp_path / "physics" / "muscles.py"
    muscles.write_text("from .._jit import jit\nA = 1\n")
    (tmp_path / "sim" / "_loop.py").write_text("from .._jit import jit\nB = 1\n")
    plots = tmp_path / "figures" / "plots.py"
    plots.write_text("B = 2\n")
    cache = tmp_path / "sim" / "__pycache__"
    cache.mkdir()

    def cached():
        (cache / "_loop.closed_loop-1.py311.nbi").write_bytes(b"index")
        return cache / "_loop.closed_loop-1.py311.nbi"

    assert _drop_stale_cache(tmp_path)  # no stamp yet: drop
    entry = cached()
    assert not _drop_stale_cache(tmp_path) and entry.exists()
    plots.write_text("B = 3\n")  # not compiled: keep
    assert not _drop_stale_cache(tmp_path) and entry.exists()
    muscles.write_text("from .._jit import jit\nA = 2\n")  # another folder than the kernel's
    assert _drop_stale_cache(tmp_path) and not entry.exists()


@pytest.mark.parametrize("kind, at_rest", [("proposed", True), ("feedforward", True), ("feedback", False)])
def test_end_speed_and_at_rest_by_definition(paper_runs, kind, at_rest):
    """Mean end-point speed over the last second; an arm still swinging has no own end to settle to."""
    from musculo.sim.metrics import REST_SPEED_M_S

    r = paper_runs["swing-up", kind]
    m = r.metrics()
    last = r.t >= r.t[-1] - 1.0 - 1e-9
    speed = np.linalg.norm(r.dx[last], axis=1).mean()
    assert m["end_speed_m_s"] == pytest.approx(speed, rel=1e-12)
    assert m["at_rest"] is at_rest
    assert bool(speed <= REST_SPEED_M_S) is at_rest
    if at_rest:
        assert m["settling_time_own_s"] is not None
    else:
        assert speed > 0.1  # delayed feedback alone: still swinging
        assert m["settling_time_own_s"] is None
        assert "NOT AT REST" in r.summary()


def test_batch_rows_carry_end_speed_and_at_rest(paper_runs):
    rows = musculo.simulate_many("swing-up", [{}], "feedback")
    ref = paper_runs["swing-up", "feedback"].metrics()
    assert rows[0]["end_speed_m_s"] == ref["end_speed_m_s"] and rows[0]["at_rest"] is False


def test_a_diverged_run_has_no_end_speed():
    r = musculo.simulate(
        musculo.load_scenario("swing-up").with_overrides({"sim.max_speed": 1.0}, "proposed"), "proposed"
    )
    assert r.diverged
    assert r.metrics()["end_speed_m_s"] is None and r.metrics()["at_rest"] is None


def test_a_task_with_no_step_has_no_settling_time_to_its_target():
    """x0 == x_d: the 5 % band of a step of length 0 has width 0, so there is no settling time (not 0 s)."""
    sc = musculo.load_scenario("swing-up")
    r = musculo.simulate(sc.with_overrides({"task.xd": list(sc.task.x0), "task.duration": 0.6}), "proposed")
    m = r.metrics()
    assert np.linalg.norm(r.x - np.array(sc.task.x0), axis=1).max() > 1e-4  # the arm does drift
    assert m["settling_time_s"] is None and m["overshoot_m"] is None
    assert m["final_error_m"] > 0.0 and m["peak_force_N"] > 0.0
    text = r.summary()
    assert "settling time (5%) none (no step" in text and "overshoot          none (no step" in text


def test_a_result_with_the_wrong_number_of_muscle_names_names_the_field():
    r = musculo.simulate(musculo.load_scenario("swing-up").with_overrides({"task.duration": 0.4}), "proposed")
    with pytest.raises(musculo.ParameterError) as err:
        dataclasses.replace(r, muscle_names=("a", "b"), _metrics_cache={})
    assert err.value.field == "muscle_names"
    assert str(err.value) == "muscle_names: 2 names for 6 tension columns"
