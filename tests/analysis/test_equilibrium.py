"""The feed-forward's static equilibrium, against the torque balance, finite differences and simulation."""

import dataclasses

import numpy as np
import pytest

import musculo
from musculo.analysis import equilibrium, equilibrium_from_terms
from musculo.config.task import Task
from musculo.physics import end_point, gravity_torque, inverse_kinematics, moment_arms
from musculo.sim.batch import run_prepared
from musculo.sim.prepare import prepare, resolve

CASES = [
    ("swing-up", "feedforward"),
    ("swing-up", "proposed"),
    ("swing-down", "feedforward"),
    ("swing-down", "proposed"),
    ("swing-up-limit", "feedforward"),
    ("swing-up-limit", "proposed"),
]
#: A target below the shoulder where the feed-forward's equilibrium is a saddle.
LOW_TARGET = (0.2, -0.3)


def net_torque(sc, alpha, theta):
    """W alpha - g with the true gravity, from the public physics functions."""
    return moment_arms(sc.arm, sc.muscles, theta) @ alpha - gravity_torque(sc.arm, theta)


def simulate_from(sc, ctrl, eq, theta0, duration):
    """Feed-forward alone from rest at ``theta0`` (rad): the (rows, 2) joint path."""
    run_sc = dataclasses.replace(sc, task=Task(x0=sc.task.x0, xd=tuple(eq.x_e), duration=duration))
    ff = dataclasses.replace(ctrl, kind="feedforward")
    run = prepare(run_sc, ff, uf=eq.uf, theta0=theta0)
    return run_prepared([run], trajectories=True).results[0].theta


@pytest.mark.parametrize(("name", "kind"), CASES)
def test_the_net_torque_vanishes_at_the_equilibrium(name, kind):
    eq = equilibrium(name, kind)
    sc = musculo.load_scenario(name)
    assert eq.found and eq.reason == ""
    assert np.abs(net_torque(sc, eq.tensions, eq.theta_e)).max() < 1e-9
    np.testing.assert_allclose(eq.x_e, end_point(sc.arm, eq.theta_e), rtol=0, atol=1e-15)
    assert eq.error_m == pytest.approx(np.hypot(*(eq.x_e - np.array(sc.task.xd))), abs=1e-15)


@pytest.mark.parametrize(("name", "kind"), CASES)
def test_stiffness_is_the_central_difference_jacobian_of_the_torque(name, kind):
    eq = equilibrium(name, kind)
    sc = musculo.load_scenario(name)
    h = 1e-5
    K_fd = np.empty((2, 2))
    for col in range(2):
        e = np.zeros(2)
        e[col] = h
        K_fd[:, col] = -(
            net_torque(sc, eq.tensions, eq.theta_e + e) - net_torque(sc, eq.tensions, eq.theta_e - e)
        )
        K_fd[:, col] /= 2 * h
    assert np.abs(eq.stiffness - K_fd).max() <= 1e-6 * np.abs(K_fd).max()
    np.testing.assert_allclose(eq.stiffness_eigs, np.linalg.eigvalsh(K_fd), rtol=1e-6)
    assert eq.stable == bool(np.all(np.linalg.eigvalsh(K_fd) > 0))


def test_end_point_stiffness_maps_back_to_the_joint_stiffness():
    eq = equilibrium("swing-up", "feedforward")
    sc = musculo.load_scenario("swing-up")
    J = musculo.physics.jacobian(sc.arm, eq.theta_e)
    np.testing.assert_allclose(J.T @ eq.endpoint_stiffness @ J, eq.stiffness, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(np.linalg.eigvalsh(eq.endpoint_stiffness), eq.ellipse_axes, rtol=1e-12)
    # the stiffer axis's direction is an eigenvector of K_x
    axis = np.array([np.cos(eq.ellipse_angle), np.sin(eq.ellipse_angle)])
    np.testing.assert_allclose(eq.endpoint_stiffness @ axis, eq.ellipse_axes[1] * axis, atol=1e-9)


@pytest.mark.parametrize("name", ["swing-up", "swing-down"])
def test_static_offset_is_where_the_feedforward_run_comes_to_rest(name, paper_runs):
    eq = equilibrium(name, "feedforward")
    run = paper_runs[name, "feedforward"]
    # the 10 s run has settled (its own settling time is about 0.9 s)
    assert np.abs(run.dtheta[-1]).max() < 1e-6
    assert np.hypot(*(run.x[-1] - eq.x_e)) < 1e-4
    assert run.metrics()["final_error_m"] == pytest.approx(eq.error_m, abs=1e-4)


def test_a_far_equilibrium_is_found_by_descending_the_potential():
    """Swing-down, gamma 110: no equilibrium near theta_d; the arm settles 137 mm away, so does the solve."""
    eq = equilibrium("swing-down", "proposed")
    sc, ctrl = resolve("swing-down", "proposed")
    assert eq.found and eq.stable and eq.method.startswith("descent")
    theta = simulate_from(sc, ctrl, eq, eq.theta_d, 30.0)
    assert np.abs(theta[-1] - eq.theta_e).max() < 1e-5
    assert eq.error_m > 0.1


def test_a_stable_equilibrium_pulls_a_perturbation_back():
    sc, ctrl = resolve("swing-up", "feedforward")
    eq = equilibrium(sc, ctrl)
    assert eq.stable
    _, vecs = np.linalg.eigh(eq.stiffness)
    for v in vecs.T:
        theta = simulate_from(sc, ctrl, eq, eq.theta_e + 1e-3 * v, 5.0)
        assert np.abs(theta[-1] - eq.theta_e).max() < 1e-3 * 1e-2


def test_an_unstable_equilibrium_lets_a_perturbation_grow():
    sc, ctrl = resolve("swing-up", "feedforward")
    eq = equilibrium(sc, ctrl, xd=LOW_TARGET)
    assert eq.found and not eq.stable and eq.stiffness_eigs[0] < 0
    assert np.abs(net_torque(sc, eq.tensions, eq.theta_e)).max() < 1e-9
    _, vecs = np.linalg.eigh(eq.stiffness)
    theta = simulate_from(sc, ctrl, eq, eq.theta_e + 1e-4 * vecs[:, 0], 3.0)
    assert np.abs(theta[-1] - eq.theta_e).max() > 1e-4 * 1e3


def test_exact_estimates_hold_the_arm_at_the_target():
    base = musculo.load_scenario("swing-down")
    sc = base.with_overrides({"estimate.mass": list(base.arm.mass), "estimate.com": list(base.arm.com)})
    for kind in ("feedforward", "proposed"):
        eq = equilibrium(sc, kind)
        assert eq.found
        np.testing.assert_allclose(eq.theta_e, eq.theta_d, rtol=0, atol=1e-10)
        assert eq.error_m < 1e-10
    # held exactly at theta_d, but only gamma 150 holds it stably: the proposed controller's 110 N
    # leaves a saddle there, which its PID has to stabilise
    assert equilibrium(sc, "feedforward").stable and not equilibrium(sc, "proposed").stable


def test_the_general_solver_agrees_with_the_compiled_one():
    sc = musculo.load_scenario("swing-up")
    eq = equilibrium(sc, "feedforward")

    def terms(th):
        return moment_arms(sc.arm, sc.muscles, th), musculo.physics.muscle_length_hessians(
            sc.arm, sc.muscles, th
        )

    theta_e, K, residual = equilibrium_from_terms(sc.arm, terms, eq.tensions, eq.theta_d)
    np.testing.assert_allclose(theta_e, eq.theta_e, rtol=0, atol=1e-12)
    np.testing.assert_allclose(K, eq.stiffness, rtol=1e-12)
    assert residual < 1e-9


def test_another_target_and_the_target_outside_the_annulus():
    eq = equilibrium("swing-up", "feedforward", xd=(0.3, 0.1))
    np.testing.assert_allclose(eq.x_d, (0.3, 0.1))
    np.testing.assert_allclose(
        eq.theta_d, inverse_kinematics(musculo.load_scenario("swing-up").arm, (0.3, 0.1))
    )
    with pytest.raises(musculo.GeometryError, match="reaches only") as err:
        equilibrium("swing-up", "feedforward", xd=(0.0, 0.6))
    assert err.value.field == "xd"


def test_a_controller_without_feedforward_is_refused():
    with pytest.raises(musculo.ParameterError, match="no feed-forward") as err:
        equilibrium("swing-up", "feedback")
    assert err.value.field == "controller"


def test_the_pull_only_clip_is_reported_and_applied():
    sc = musculo.load_scenario("swing-up").with_overrides({"controller.gamma": 5.0}, controller="feedforward")
    eq = equilibrium(sc, "feedforward")
    assert eq.found
    assert np.abs(net_torque(sc, eq.tensions, eq.theta_e)).max() < 1e-9
    negative = [n for n, u in zip(sc.muscles.names, eq.uf, strict=True) if u < 0]
    assert negative and eq.pull_only == tuple(negative)
    assert np.all(eq.tensions >= 0)
    np.testing.assert_array_equal(eq.tensions, np.maximum(eq.uf, 0.0))
    assert "pull-only clip active" in eq.summary()


def test_the_output_limit_is_applied_as_the_controller_applies_it():
    clip = equilibrium("swing-up-limit", "feedforward")
    np.testing.assert_array_equal(clip.tensions, np.minimum(clip.uf, 130.0))
    assert "clipped at 130 N" in clip.limited
    scale = equilibrium("swing-up-limit", "proposed")
    np.testing.assert_allclose(scale.tensions, scale.uf * 130.0 / scale.uf.max(), rtol=1e-15)
    assert "scaled by v" in scale.limited


def test_no_equilibrium_is_said_so_not_returned_as_a_point():
    # no internal force and no gravity compensation: u_f = 0, and the arm hangs straight, theta2 = 0,
    # on the border of the reachable postures, where the arm is singular
    sc = musculo.load_scenario("swing-up").with_overrides(
        {"controller.gamma": 0.0, "estimate.mass": [0.0, 0.0]}, controller="feedforward"
    )
    eq = equilibrium(sc, "feedforward")
    assert not eq.found and not eq.stable
    assert eq.theta_e is None and eq.x_e is None and eq.error_m is None and eq.stiffness_eigs is None
    assert "outside the reachable postures" in eq.reason
    assert "no equilibrium" in eq.summary()
    d = eq.to_dict()
    assert d["theta_e"] is None and d["found"] is False


def test_without_internal_force_the_arm_falls_to_where_the_solve_says():
    """gamma 0: the pull-only gravity compensation cannot hold the target; the arm hangs near 250 deg."""
    sc, ctrl = resolve(
        musculo.load_scenario("swing-up").with_overrides({"controller.gamma": 0.0}, controller="feedforward"),
        "feedforward",
    )
    eq = equilibrium(sc, ctrl)
    assert eq.found and eq.stable and eq.pull_only and eq.error_m > 0.5
    theta = simulate_from(sc, ctrl, eq, eq.theta_d, 20.0)
    wrapped = (theta[-1] - eq.theta_e + np.pi) % (2 * np.pi) - np.pi  # theta1 may end one turn away
    assert np.abs(wrapped).max() < 1e-6


# --------------------------------------------------------------------------
# one solver: the compiled built-in field's steps, run as Python, give the same bits
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "kind", "xd"),
    [
        ("swing-up", "feedforward", None),
        ("swing-down", "proposed", None),  # Newton fails near x_d: the descent
        ("swing-up", "feedforward", LOW_TARGET),
    ],
)
def test_the_solver_run_as_python_takes_the_compiled_steps_to_the_bit(name, kind, xd):
    """The built-in field's problem, solved by the shared solver uncompiled, against the compiled solve."""
    from musculo.analysis.equilibrium import METHODS, BuiltinField
    from musculo.physics import _rest_solver as rest_solver

    eq = equilibrium(name, kind, xd=xd)
    sc = musculo.load_scenario(name)
    m = len(sc.muscles.names)
    problem = BuiltinField(
        sc.arm.packed(), sc.muscles.packed(), eq.tensions, np.empty(m), np.empty((2, m)), np.empty((m, 2, 2)),
        np.empty(3),
    )  # fmt: skip
    status, method, theta, F, iterations = rest_solver.solve(problem, np.array(eq.theta_d, dtype=float))
    assert status == rest_solver.FOUND and eq.method == METHODS[method]
    np.testing.assert_array_equal(theta, eq.theta_e)
    np.testing.assert_array_equal(problem.k[[0, 1, 2]], eq.stiffness[[0, 0, 1], [0, 1, 1]])
    assert float(np.hypot(*F)) == eq.residual_Nm and iterations == eq.iterations


# --------------------------------------------------------------------------
# save and plot
# --------------------------------------------------------------------------


@pytest.mark.parametrize("xd", [None, LOW_TARGET])
def test_save_writes_the_dict_as_json_whole_and_returns_the_folder(tmp_path, xd):
    import json

    from musculo.files import leftovers

    eq = equilibrium("swing-up", "proposed", xd=xd)
    folder = tmp_path / "new" / "eq"
    assert eq.save(folder) == folder
    assert sorted(p.name for p in folder.iterdir()) == ["equilibrium.json"] and leftovers(folder) == []
    text = (folder / "equilibrium.json").read_text()
    assert text == json.dumps(eq.to_dict(), indent=2) + "\n"
    assert json.loads(text)["theta_e"] == eq.theta_e.tolist()
    eq.save(folder)  # again over the same file
    assert sorted(p.name for p in folder.iterdir()) == ["equilibrium.json"]


def test_plot_draws_the_arm_at_theta_e_ending_at_x_e_and_its_stiffness_ellipse(tmp_path):
    from matplotlib.figure import Figure
    from matplotlib.patches import Ellipse

    from musculo.config.params import L1

    sc = musculo.load_scenario("swing-up")
    eq = equilibrium(sc, "feedforward")
    fig = eq.plot(tmp_path / "eq.png")
    assert isinstance(fig, Figure) and (tmp_path / "eq.png").stat().st_size > 0
    lines = {line.get_label(): line.get_xydata() for line in fig.axes[0].get_lines()}
    arm_e, arm_d = lines["theta_e"], lines["theta_d"]
    np.testing.assert_allclose(arm_e[-1], eq.x_e, rtol=0, atol=1e-15)
    np.testing.assert_allclose(arm_d[-1], eq.x_d, rtol=0, atol=1e-15)
    # the elbow lies on the upper link's direction at its length, for each posture
    l1 = sc.arm.packed()[L1]
    for arm, theta in ((arm_e, eq.theta_e), (arm_d, eq.theta_d)):
        np.testing.assert_allclose(arm[1], l1 * np.array([np.cos(theta[0]), np.sin(theta[0])]), atol=1e-12)
    (ellipse,) = [p for p in fig.axes[0].patches if isinstance(p, Ellipse)]
    np.testing.assert_allclose(ellipse.center, eq.x_e, rtol=0, atol=1e-15)
    assert ellipse.angle == pytest.approx(np.degrees(eq.ellipse_angle))
    assert ellipse.height / ellipse.width == pytest.approx(eq.ellipse_axes[0] / eq.ellipse_axes[1])


def test_plot_of_no_equilibrium_draws_the_target_alone():
    sc = musculo.load_scenario("swing-up").with_overrides(
        {"controller.gamma": 0.0, "estimate.mass": [0.0, 0.0]}, controller="feedforward"
    )
    eq = equilibrium(sc, "feedforward")
    ax = eq.plot().axes[0]
    labels = [line.get_label() for line in ax.get_lines()]
    assert "theta_d" in labels and "theta_e" not in labels and "x_e" not in labels
    assert not ax.patches and "no equilibrium" in ax.get_title()
