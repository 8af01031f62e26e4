"""Estimated kinematics (SPEC sec. 5): the controller believes other link lengths and sites.

The plant moves with the truth and the camera measures it; only theta_d,
W(theta_d), u_f and J_hat come from the believed model. Believing the truth
must change nothing, to the last bit.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import musculo
from musculo.control.feedforward import feedforward_input
from musculo.physics import (
    end_point,
    force_to_tension,
    gravity_torque,
    inverse_kinematics,
    jacobian,
    moment_arms,
)
from musculo.run import simulate
from musculo.sim.batch import run_prepared
from musculo.sim.prepare import prepare, resolve

REFERENCE = Path(__file__).resolve().parents[1] / "data" / "reference_trajectories.npz"


def _truth_believed(scenario):
    """The scenario with the true lengths and sites given explicitly as the belief."""
    estimate = dataclasses.replace(scenario.estimate, length=scenario.arm.length, muscles=scenario.muscles)
    return dataclasses.replace(scenario, estimate=estimate)


def test_believing_the_truth_reproduces_every_paper_run_bit_for_bit(paper_runs):
    for (name, kind), ref in paper_runs.items():
        sc = _truth_believed(musculo.load_scenario(name))
        assert sc.estimate.kinematic
        r = simulate(sc, kind)
        for key in ("theta", "dtheta", "alpha", "v"):
            assert np.array_equal(getattr(r, key), getattr(ref, key)), (name, kind, key)


@pytest.mark.parametrize(
    "case",
    ["swing-up/proposed", "swing-down/proposed", "swing-up-limit/proposed", "swing-up-limit/feedforward"],
)
def test_believing_the_truth_matches_the_stored_reference_as_the_default_does(case):
    """The 1 s cases of tests/data/reference_trajectories.npz (see tests/sim/test_kernel.py)."""
    name, ctrl = case.split("/")
    sc = musculo.load_scenario(name).with_overrides({"task.duration": 1.0}, controller=ctrl)
    default = simulate(sc, ctrl)
    believed = simulate(_truth_believed(sc), ctrl)
    for key in ("theta", "dtheta", "alpha", "v"):
        assert np.array_equal(getattr(believed, key), getattr(default, key))
    ref = np.load(REFERENCE)
    np.testing.assert_allclose(believed.alpha, ref[f"{case}/alpha"], rtol=0, atol=1e-9)


def test_the_believed_path_with_true_arrays_is_bit_identical_to_the_default_path():
    """The kernel's second J_hat path, forced on with the true arm: the same arithmetic."""
    sc, ctrl = resolve(musculo.load_scenario("swing-down").with_overrides({"task.duration": 2.0}), "proposed")
    run = prepare(sc, ctrl)
    forced = dataclasses.replace(run, settings=run.settings.copy())
    forced.settings["believed"] = True
    out = []
    for r in (run, forced):
        record = r.allocate()
        r.execute(record)
        out.append(record)
    for a, b in zip(*out, strict=True):
        assert np.array_equal(a, b)


def test_a_wrong_link_length_moves_theta_d_and_u_f_as_the_believed_arm_says():
    sc = musculo.load_scenario("swing-up").with_overrides({"estimate.length": [0.35, 0.234]})
    ctrl = sc.controller("proposed")
    believed = dataclasses.replace(sc.arm, length=(0.35, 0.234))
    th_true = inverse_kinematics(sc.arm, sc.task.xd)
    th_hat = inverse_kinematics(believed, sc.task.xd)
    # the believed arm reaches x_d at another posture: the controller's theta_d
    np.testing.assert_allclose(end_point(believed, th_hat), sc.task.xd, atol=1e-12)
    assert np.max(np.abs(th_hat - th_true)) > 0.05
    uf = feedforward_input(sc.arm, sc.muscles, sc.estimate, ctrl, sc.task.xd)
    W_hat = moment_arms(believed, sc.muscles, th_hat)
    g_hat = gravity_torque(believed, th_hat, mass=sc.estimate.mass, com=sc.estimate.com)
    # u_f balances the estimated gravity at the believed theta_d, with the believed W
    np.testing.assert_allclose(W_hat @ uf, g_hat, atol=1e-10)
    assert not np.allclose(moment_arms(sc.arm, sc.muscles, th_true) @ uf, g_hat, atol=1e-3)
    # the plant moves with the truth: feed-forward alone holds the arm where the
    # TRUE moment arms and gravity balance u_f, neither at theta_d nor at IK(x_d)
    r = simulate(sc, "feedforward")
    uf_ff = feedforward_input(sc.arm, sc.muscles, sc.estimate, sc.controller("feedforward"), sc.task.xd)
    th_end = r.theta[-1]
    assert np.max(np.abs(r.dtheta[-1])) < 1e-6
    residual = moment_arms(sc.arm, sc.muscles, th_end) @ uf_ff - gravity_torque(sc.arm, th_end)
    np.testing.assert_allclose(residual, 0.0, atol=1e-6)
    assert np.max(np.abs(th_end - th_hat)) > 0.05 and np.max(np.abs(th_end - th_true)) > 0.05


def test_j_hat_comes_from_the_believed_model_at_the_measured_posture():
    """Replay the controller from the record: J_hat with the believed arm and sites,
    error and velocity from the true arm."""
    sc = musculo.load_scenario("swing-up-limit").with_overrides(
        {"task.duration": 1.0, "estimate.length": [0.30, 0.25], "estimate.muscles": {"a": 0.1, "h": 0.06}},
        controller="proposed",
    )
    ctrl = sc.controller("proposed")
    arm_hat, muscles_hat = sc.controller_arm, sc.controller_muscles
    assert muscles_hat.muscles[2].origin[0] == pytest.approx(0.30 - 0.06)
    r = simulate(sc, "proposed")
    uf = feedforward_input(sc.arm, sc.muscles, sc.estimate, ctrl, sc.task.xd)
    D = ctrl.delay_samples(sc.sim.control_period)
    z = np.zeros(2)
    alphas = []
    for k in range(len(r.t)):
        th, w = (r.theta[k - D], r.dtheta[k - D]) if k >= D else (r.theta[0], np.zeros(2))
        err = end_point(sc.arm, th) - np.array(sc.task.xd)
        vel = jacobian(sc.arm, th) @ w
        f = np.array(ctrl.kp) * err + np.array(ctrl.kv) * vel + np.array(ctrl.ki) * z
        bar = uf - force_to_tension(arm_hat, muscles_hat, th) @ f
        v = ctrl.alpha_max / bar.max() if bar.max() >= ctrl.alpha_max else 1.0
        alphas.append(np.maximum(v * bar, 0.0))
        z = z + sc.sim.control_period * err
    np.testing.assert_allclose(r.alpha, np.array(alphas), rtol=0, atol=1e-9)
    # and the batch runs the same kernel
    row = run_prepared([prepare(sc, ctrl)])[0]
    assert row["final_error_m"] == r.metrics()["final_error_m"]


def test_estimated_kinematics_from_a_file_and_its_errors(tmp_path):
    path = tmp_path / "k.toml"
    path.write_text('base = "swing-up"\n[estimate]\nlength = [0.3, 0.24]\n[estimate.muscles]\nh = 0.06\n')
    sc = musculo.load_scenario(path)
    assert sc.estimate.length == (0.3, 0.24)
    assert sc.controller_muscles.muscles[2].origin == pytest.approx((0.24, 0.02))
    assert sc.muscles == musculo.MuscleGeometry.paper()  # the plant keeps the truth
    assert musculo.Scenario(**musculo.config.schema.scenario_fields(sc.to_dict())) == sc
    with pytest.raises(musculo.MusculoError) as err:  # believed links too short: refused before a run
        musculo.simulate(sc.with_overrides({"estimate.length": [0.1, 0.1]}), "proposed")
    assert err.value.field == "estimate.length"
    with pytest.raises(musculo.MusculoError) as err:
        sc.with_overrides({"estimate.muscles": {"q": 1.0}})
    assert "estimate.muscles.q" in str(err.value)
