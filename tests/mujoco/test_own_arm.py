"""Bring your own arm: a user's MuJoCo model in any plane, with joint ranges, its own end point,
estimates, internal forces and length ranges, each checked against something independent."""

import dataclasses
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import musculo  # noqa: E402
from musculo import Plant  # noqa: E402
from musculo.control.feedforward import internal_force_feedforward  # noqa: E402
from musculo.control.internal_force import AUTO_MARGIN  # noqa: E402
from musculo.mujoco.model_file import LENGTH_RANGE_GRID, sweep_length_ranges  # noqa: E402
from musculo.mujoco.model_forces import ModelField, derivative  # noqa: E402
from musculo.mujoco.plant import MujocoSource  # noqa: E402
from musculo.mujoco.user_model import UserModel  # noqa: E402
from musculo.sim.prepare import resolve  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from models import UPRIGHT_YZ, wrapping_arm_xml  # noqa: E402

#: A task every fixture reaches, as postures (rad).
POSTURES = {
    "task.theta0": [0.3, 0.9],
    "task.theta_d": [1.0, 1.2],
    "task.duration": 0.4,
    "controller.delay": 0.1,
}
SHORT = musculo.load_scenario("swing-up").with_overrides(POSTURES)
#: An upright arm away from the origin, with a tilted elbow, joint ranges and off-axis centres of mass:
#: the features of MyoSuite's elbow models.
MYO_LIKE = dict(
    frame=("0.1 0.2 1.0", UPRIGHT_YZ),
    tilt=6.5,
    ranges=((-1.0, 2.5), (0.0, 2.3)),
    com=((0.0, -0.02, 0.01), (0.12, 0.02, 0.0)),
)


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """Fixture files: the flat arm, the same arm upright elsewhere, and the MyoElbow-like arm."""
    folder = tmp_path_factory.mktemp("own")
    files = {
        "flat": wrapping_arm_xml(),
        "upright": wrapping_arm_xml(frame=("0.1 0.2 1.0", UPRIGHT_YZ)),
        "myo": wrapping_arm_xml(**MYO_LIKE),
        "myo-muscles": wrapping_arm_xml(muscles=True, lengthrange=False, **MYO_LIKE),
    }
    out = {}
    for name, text in files.items():
        out[name] = folder / f"{name}.xml"
        out[name].write_text(text)
    return out


def quiet_user(path, **kwargs) -> UserModel:
    return UserModel(path, **kwargs)


def messages(user) -> str:
    return " | ".join(str(m) for m in user.messages)


# --------------------------------------------------------------------------
# the plane of motion and the task frame
# --------------------------------------------------------------------------


def test_the_same_arm_in_another_plane_elsewhere_runs_the_same(models):
    """Rotated into the world's y-z plane (gravity -z) with its shoulder at (0.1, 0.2, 1.0) m, the
    arm is the same physics: in the task frame every sample agrees with the flat arm's to rounding."""
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        flat = musculo.simulate(SHORT, "proposed", plant=Plant.mujoco(str(models["flat"])))
        up = musculo.simulate(SHORT, "proposed", plant=Plant.mujoco(str(models["upright"])))
    assert np.abs(up.x - flat.x).max() < 1e-12 and np.abs(up.theta - flat.theta).max() < 1e-12
    assert up.scenario.task.xd == pytest.approx(flat.scenario.task.xd, abs=1e-14)
    frame = [str(w.message) for w in said if "task frame" in str(w.message)]
    assert (
        len(frame) == 1 and "[0.1, 0.2, 1.0] m, x along [0.0, -1.0, 0.0], y along [0.0, 0.0, 1.0]" in frame[0]
    )


def test_a_tilted_elbow_projects_the_end_point_and_its_jacobian_onto_the_plane(models):
    """x and J in the task frame: x = basis (p - shoulder), J its derivative (finite differences),
    and the compiled loop records the same x as the Python geometry."""
    user = quiet_user(models["myo"])
    assert "6.5 deg off the shoulder axis" in messages(user)
    np.testing.assert_allclose(user.basis @ user.basis.T, np.eye(2), atol=1e-15)
    np.testing.assert_allclose(np.cross(*user.basis), user._aux.xaxis[0], atol=1e-15)  # right-handed
    q = np.array([0.4, 1.1])
    x, J, W = np.empty(2), np.empty((2, 2)), np.empty((2, 6))
    user.geometry(q, x, J, W)
    np.testing.assert_allclose(derivative(user.end_point, q), J, rtol=0, atol=1e-10)
    r = musculo.simulate(SHORT, "proposed", plant=Plant.mujoco(str(models["myo"])))
    for k in (0, 150, len(r.t) - 1):
        np.testing.assert_allclose(r.x[k], user.end_point(r.theta[k]), rtol=0, atol=1e-14)


def test_hinge_axes_beyond_the_tolerance_are_refused_unless_allowed(tmp_path):
    path = tmp_path / "bent.xml"
    path.write_text(wrapping_arm_xml(tilt=20.0))
    with pytest.raises(musculo.PlantError, match=r"20 deg apart.*within 10 deg.*--axis-tolerance"):
        MujocoSource.load(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert MujocoSource.load(path, axis_tolerance=25.0).axis_tolerance == 25.0
    with pytest.raises(musculo.PlantError, match="axis_tolerance"):
        MujocoSource.load(path, axis_tolerance=95.0)


def test_gravity_out_of_the_plane_is_warned_about_and_along_the_axis_refused(tmp_path):
    tilted = tmp_path / "tilted.xml"
    tilted.write_text(wrapping_arm_xml(gravity="0 -9.81 -0.5"))  # 5 % along the hinges
    user = quiet_user(tilted)
    warned = [m for m in user.messages if isinstance(m, musculo.SetupWarning)]
    assert len(warned) == 1 and "5.09 % of gravity" in str(warned[0])
    np.testing.assert_allclose(
        user.basis[1], [0.0, 1.0, 0.0], atol=1e-15
    )  # y against gravity's in-plane part
    flat = tmp_path / "flat.xml"
    flat.write_text(wrapping_arm_xml(gravity="0 0 -9.81"))
    with pytest.raises(musculo.PlantError, match="horizontal arm.*--allow-horizontal"):
        quiet_user(flat)
    assert quiet_user(flat, allow_horizontal=True).basis.tolist() == [[1, 0, 0], [0, 1, 0]]


# --------------------------------------------------------------------------
# joint ranges, the end point
# --------------------------------------------------------------------------


def test_inverse_kinematics_takes_the_branch_inside_the_joint_ranges(tmp_path, models):
    free = quiet_user(models["flat"])
    x = free.end_point((0.9, 1.2))
    np.testing.assert_allclose(free.inverse_kinematics(x), (0.9, 1.2), atol=1e-12)  # elbow counter-clockwise
    path = tmp_path / "limited.xml"
    path.write_text(wrapping_arm_xml(ranges=((-3.0, 3.0), (-2.5, -0.1))))  # only clockwise elbows
    user = quiet_user(path)
    q = user.inverse_kinematics(x)
    assert q[1] < 0 and user.ranges[1][0] <= q[1] <= user.ranges[1][1]
    np.testing.assert_allclose(user.end_point(q), x, atol=1e-13)
    narrow = tmp_path / "narrow.xml"
    narrow.write_text(wrapping_arm_xml(ranges=((-0.5, 0.5), (0.0, 2.0))))
    with pytest.raises(musculo.GeometryError) as err:
        quiet_user(narrow).inverse_kinematics(x, name="task.xd")
    assert err.value.field == "task.xd" and "joint 'shoulder' (range [-0.5, 0.5] rad)" in str(err.value)
    with pytest.raises(musculo.GeometryError, match=r"task.theta0.*joint 'elbow' \(range \[0, 2\] rad\)"):
        musculo.simulate(SHORT.with_overrides({"task.theta0": [0.2, 2.2]}), plant=Plant.mujoco(str(narrow)))


def test_reach_comes_from_the_model_not_from_the_builtin_arm(models):
    """A target beyond the scenario's (built-in) arm but inside the model's reach runs on the model;
    one beyond the model's reach is refused naming the model's own reach."""
    short = SHORT.with_overrides({"arm.length": [0.2, 0.2], "task.x0": [0.3, 0.2], "task.xd": [0.0, 0.45]})
    with pytest.raises(musculo.GeometryError, match="task.xd.*the arm reaches only 0 m < |x| < 0.4 m"):
        musculo.simulate(short)
    # on the model the scenario's [arm] would change nothing: refused, naming the key
    with pytest.raises(musculo.PlantError) as err:
        musculo.simulate(short, plant=Plant.mujoco(str(models["flat"])))
    assert err.value.field == "arm.length" and "\n" not in str(err.value)
    sc = SHORT.with_overrides({"task.x0": [0.3, 0.2], "task.xd": [0.0, 0.45]})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = musculo.simulate(sc, plant=Plant.mujoco(str(models["flat"])))
    assert r.x[0] == pytest.approx((0.3, 0.2), abs=1e-12) and r.scenario.task.xd == (0.0, 0.45)
    beyond = sc.with_overrides({"task.xd": [0.56, 0.0]})
    with pytest.raises(musculo.GeometryError, match=r"task.xd.*reaches only 0.0\d+ m < \|x\| < 0.55 m"):
        musculo.simulate(beyond, plant=Plant.mujoco(str(models["flat"])))


def test_the_end_point_is_a_site_an_offset_or_refused_with_the_choices(tmp_path, models):
    tipless = tmp_path / "tipless.xml"
    tipless.write_text(wrapping_arm_xml(tip=False))
    with pytest.raises(musculo.PlantError) as err:
        quiet_user(tipless)
    assert "no site named 'tip' or 'end_point'" in str(err.value) and "knuckle" in str(err.value)
    assert "--end-offset" in str(err.value)
    by_offset = quiet_user(tipless, end_offset=(0.25, 0.0, 0.0))
    by_site = quiet_user(models["flat"])  # 'tip' is at (0.25, 0, 0) on the forearm
    assert by_site.end_site == "tip" and by_offset.end_site == "musculo_end"
    q = (0.7, 0.8)
    np.testing.assert_allclose(by_offset.end_point(q), by_site.end_point(q), rtol=0, atol=1e-15)
    with pytest.raises(musculo.PlantError, match="end_site, end_offset"):
        quiet_user(models["flat"], end_site="tip", end_offset=(0.1, 0, 0))


# --------------------------------------------------------------------------
# length ranges MuJoCo cannot compute; options
# --------------------------------------------------------------------------


def test_length_ranges_mujoco_cannot_compute_are_swept_over_the_joint_ranges(models):
    with pytest.raises(ValueError, match="engthrange"):
        mujoco.MjModel.from_xml_path(str(models["myo-muscles"]))
    user = quiet_user(models["myo-muscles"])
    assert user.is_hill and "length-range computation failed" in messages(user)
    ranges = user.model.actuator_lengthrange
    data = mujoco.MjData(user.model)
    lengths = []
    for q in np.random.default_rng(1).uniform([-1.0, 0.0], [2.5, 2.3], size=(200, 2)):
        data.qpos[:] = q
        mujoco.mj_kinematics(user.model, data)
        mujoco.mj_tendon(user.model, data)
        lengths.append(data.ten_length.copy())
    lengths = np.array(lengths)
    # every length inside the range
    assert np.all(lengths >= ranges[:, 0] - 1e-9) and np.all(lengths <= ranges[:, 1] + 1e-9)
    # and the range is what a finer grid (121 x 121) reaches, to its resolution
    fine = []
    for a in np.linspace(-1.0, 2.5, 121):
        for b in np.linspace(0.0, 2.3, 121):
            data.qpos[:] = (a, b)
            mujoco.mj_kinematics(user.model, data)
            mujoco.mj_tendon(user.model, data)
            fine.append(data.ten_length.copy())
    fine = np.array(fine)
    assert np.all(fine.min(0) >= ranges[:, 0] - 1e-9) and np.all(fine.max(0) <= ranges[:, 1] + 1e-9)
    # ... and not wider than it by more than its resolution: these lengths peak at cusps (where a
    # tendon's wrap changes sides), where a grid of 0.03 rad misses up to a slope of 0.05 m/rad x a cell
    assert np.all(fine.min(0) - ranges[:, 0] < 2e-3) and np.all(ranges[:, 1] - fine.max(0) < 2e-3)
    again = sweep_length_ranges(mujoco, user.model, range(6), LENGTH_RANGE_GRID)
    np.testing.assert_array_equal(again, ranges)


def test_the_models_timestep_is_replaced_or_kept(models):
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        musculo.simulate(SHORT, plant=Plant.mujoco(str(models["flat"])))
    assert any("timestep 0.002 s and integrator EULER are replaced" in str(w.message) for w in said)
    kept = SHORT.with_overrides({"sim.control_period": 0.002})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = musculo.simulate(kept, plant=Plant.mujoco(str(models["flat"]), model_options=True))
    assert r.scenario.sim.substeps == 1 and len(r.t) == 201
    with pytest.raises(musculo.PlantError) as err:
        musculo.simulate(SHORT, plant=Plant.mujoco(str(models["flat"]), model_options=True))
    assert err.value.field == "sim.control_period" and "timestep 0.002 s" in str(err.value)


# --------------------------------------------------------------------------
# what the controller believes
# --------------------------------------------------------------------------


def test_without_an_estimate_the_controller_believes_the_models_own_inertials(models):
    """Off-axis centres of mass: the own estimate is the model's gravity exactly; Table 3's
    two numbers along x would not be; mass_scale scales it; points in the body frames are used."""
    user = quiet_user(models["myo"])
    est = musculo.Estimate()
    q = np.array([0.6, 1.3])
    np.testing.assert_array_equal(user.gravity_estimate(q, est), user.gravity(q))
    assert "own masses [1.4, 1.1] kg" in user.believed_inertials(est)[2]
    double = dataclasses.replace(est, mass_scale=(2.0, 2.0))
    np.testing.assert_allclose(
        user.gravity_estimate(q, double), 2.0 * user.gravity(q), rtol=1e-12, atol=1e-12
    )
    _, own_com = user.link_inertials()
    points = dataclasses.replace(est, com=tuple(map(tuple, own_com)), mass=(1.4, 1.1))
    np.testing.assert_allclose(user.gravity_estimate(q, points), user.gravity(q), rtol=0, atol=1e-12)
    on_axis = dataclasses.replace(est, com=(0.14, 0.12), mass=(1.4, 1.1))
    assert np.abs(user.gravity_estimate(q, on_axis) - user.gravity(q)).max() > 0.05
    with pytest.raises(musculo.ParameterError, match="estimate.com.*MuJoCo model"):
        musculo.simulate(SHORT.with_overrides({"estimate.com": [[0, 0.1, 0], [0, 0.1, 0]]}))
    with pytest.raises(musculo.ParameterError, match="estimate.mass_scale"):
        musculo.Estimate(mass=(1.0, 1.0), mass_scale=(1.1, 1.0))


def test_believed_masses_from_a_file(tmp_path, models):
    toml = tmp_path / "e.toml"
    toml.write_text(
        'base = "swing-up"\n[task]\ntheta0 = [0.3, 0.9]\ntheta_d = [1.0, 1.2]\nduration = 0.2\n'
        "[controller]\ndelay = 0.1\n[estimate]\nmass_scale = [1.2, 0.8]\n"
        "com = [[0.0, -0.02, 0.01], [0.12, 0.02, 0.0]]\n"
    )
    sc = musculo.load_scenario(toml)
    assert sc.estimate.mass_scale == (1.2, 0.8) and sc.estimate.com_points[1] == (0.12, 0.02, 0.0)
    assert "x0" not in sc.to_dict()["task"]  # the posture took its place
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        musculo.simulate(sc, plant=Plant.mujoco(str(models["myo"])))
    said = [str(w.message) for w in said if str(w.message).startswith("estimate:")]
    assert said and "masses [1.68, 0.88] kg ([1.2, 0.8] x the model's)" in said[0]


# --------------------------------------------------------------------------
# the internal force
# --------------------------------------------------------------------------


def _at_target(user, theta):
    W = user.moment_arms(theta)
    return W, user.gravity(theta), user.stiffness_terms(theta)


def test_a_given_internal_force_is_projected_onto_the_null_space(models):
    user = quiet_user(models["flat"])
    theta = np.array([1.0, 1.2])
    k_e = np.array([40.0, 60.0, 30.0, 80.0, 50.0, 70.0])
    ctrl = musculo.ControllerConfig(kind="feedforward", internal_force=tuple(k_e))
    uf, chosen = user.feedforward(musculo.Estimate(), ctrl, theta, check=False)
    W, g, _ = _at_target(user, theta)
    P = np.eye(6) - np.linalg.pinv(W) @ W
    np.testing.assert_allclose(uf, P @ k_e + np.linalg.pinv(W) @ g, rtol=0, atol=1e-9)
    assert chosen.how == "given"
    with pytest.raises(musculo.ParameterError, match=r"controller.internal_force: 3 numbers for 6 muscles"):
        user.feedforward(musculo.Estimate(), dataclasses.replace(ctrl, internal_force=(1.0, 2.0, 3.0)), theta)


def test_auto_chooses_the_stiffest_positive_internal_force_of_the_papers_norm(models):
    """Norm gamma sqrt(m), in the null space, every tension above the margin, and no random point of
    that sphere with positive tensions gives a larger smallest eigenvalue of K at theta_d."""
    user = quiet_user(models["flat"])
    theta = np.array([1.0, 1.2])
    ctrl = musculo.ControllerConfig(kind="feedforward", gamma=125.0, internal_force="auto")
    uf, chosen = user.feedforward(musculo.Estimate(), ctrl, theta, check=False)
    W, g, (K0, H) = _at_target(user, theta)
    assert np.linalg.norm(chosen.k_e) == pytest.approx(125.0 * math.sqrt(6), rel=1e-9)
    assert np.abs(W @ chosen.k_e).max() < 1e-9
    assert uf.min() >= AUTO_MARGIN * 125.0 - 1e-6
    best = chosen.stiffness_eigs[0]
    np.testing.assert_allclose(
        np.linalg.eigvalsh(K0 + np.einsum("j,jkl->kl", uf, H)), chosen.stiffness_eigs, atol=1e-9
    )
    from scipy.linalg import null_space

    Z = null_space(W)
    b = np.linalg.pinv(W) @ g
    rng = np.random.default_rng(7)
    tried = 0
    for c in rng.standard_normal((4000, Z.shape[1])):
        c *= 125.0 * math.sqrt(6) / np.linalg.norm(c)
        alpha = Z @ c + b
        if alpha.min() < AUTO_MARGIN * 125.0:
            continue
        tried += 1
        assert np.linalg.eigvalsh(K0 + np.einsum("j,jkl->kl", alpha, H))[0] <= best + 1e-6
    assert tried > 20
    paper = internal_force_feedforward(W, g, 125.0)
    assert best > np.linalg.eigvalsh(K0 + np.einsum("j,jkl->kl", paper, H))[0]
    assert "chose k_e" in chosen.note and "the paper's gamma [1, ..., 1]" in chosen.note


def test_auto_refuses_a_gamma_too_small_for_positive_tensions_naming_the_least(models):
    """The refusal names the least gamma, rounded up: at that gamma itself 'auto' finds one."""
    user = quiet_user(models["flat"])
    theta = np.array([1.0, 1.2])
    ctrl = musculo.ControllerConfig(kind="feedforward", gamma=1.0, internal_force="auto")
    with pytest.raises(musculo.ParameterError) as err:
        user.feedforward(musculo.Estimate(), ctrl, theta, check=False)
    assert err.value.field == "controller.internal_force"
    least = float(str(err.value).split("controller.gamma >= ")[1].split(" N")[0])
    ok, _ = user.feedforward(
        musculo.Estimate(), dataclasses.replace(ctrl, gamma=least), theta, check=False
    )
    assert ok.min() > 0.0


# --------------------------------------------------------------------------
# say why: the field before a run
# --------------------------------------------------------------------------


def test_a_run_whose_feedforward_field_is_unstable_at_xd_says_so_with_its_eigenvalues(models):
    source = MujocoSource.load(models["flat"])
    sc, ctrl = resolve(SHORT, "feedforward")
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        source.prepare(sc, ctrl)
    lines = [str(w.message) for w in said if issubclass(w.category, musculo.SetupWarning)]
    assert len(lines) == 1 and lines[0].startswith("controller.gamma: the feed-forward's field is not stable")
    user = source.user(None)
    uf, _ = user.feedforward(sc.estimate, ctrl, np.array([1.0, 1.2]), check=False)
    eigs = np.linalg.eigvalsh(ModelField(user, uf).stiffness((1.0, 1.2)))
    assert str(np.round(eigs, 3).tolist()) in lines[0] and eigs[0] < 0


def test_the_field_stiffness_is_minus_the_derivative_of_mujocos_net_torque(models):
    """K against a central difference of F with another step; F = -dV/dtheta for the potential."""
    user = quiet_user(models["myo-muscles"])
    alpha = np.array([60.0, 40.0, 50.0, 30.0, 45.0, 35.0])
    for mapping in ("inverse", "proportional"):
        field = ModelField(user, alpha, mapping)
        q = np.array([0.7, 1.1])
        h = 1e-5
        fd = -np.column_stack(
            [(field.torque(q + h * e) - field.torque(q - h * e)) / (2 * h) for e in np.eye(2)]
        )
        np.testing.assert_allclose(field.stiffness(q), 0.5 * (fd + fd.T), rtol=0, atol=1e-5)
        grad = np.array(
            [(field.potential(q + h * e) - field.potential(q - h * e)) / (2 * h) for e in np.eye(2)]
        )
        np.testing.assert_allclose(-grad, field.torque(q), rtol=0, atol=1e-4)


def test_auto_keeps_hill_tensions_within_what_the_muscles_produce(models):
    """With muscle actuators 'auto' bounds each u_f by the muscle's least and full-activation
    tension at theta_d; the muscles then produce u_f, so with the model's own inertials the
    field's net torque at theta_d is zero (MuJoCo's forces, independent of the choice)."""
    user = quiet_user(models["myo-muscles"])
    theta = np.array([1.0, 1.2])
    ctrl = musculo.ControllerConfig(kind="feedforward", gamma=60.0, internal_force="auto")
    uf, chosen = user.feedforward(musculo.Estimate(), ctrl, theta, check=False)
    lower, upper = user.producible(theta)
    assert np.all(uf >= lower + AUTO_MARGIN * 60.0 - 1e-6) and np.all(uf <= upper - AUTO_MARGIN * 60.0 + 1e-6)
    field = ModelField(user, uf)
    np.testing.assert_allclose(field.produced(theta), uf, rtol=0, atol=1e-9)
    np.testing.assert_allclose(field.torque(theta), 0.0, atol=1e-9)


def test_a_models_muscles_take_the_activation_mapping_without_a_hill_table(models):
    sc = SHORT.with_overrides({"controller.activation": "proportional"})
    with pytest.raises(musculo.ScenarioError, match="controller.activation.*muscles.hill"):
        musculo.simulate(sc)  # the built-in arm's muscles are ideal without the table
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prop = musculo.simulate(sc, plant=Plant.mujoco(str(models["myo-muscles"])))
        inverse = musculo.simulate(SHORT, plant=Plant.mujoco(str(models["myo-muscles"])))
        with pytest.raises(musculo.PlantError, match="controller.activation.*motors"):
            musculo.simulate(sc, plant=Plant.mujoco(str(models["myo"])))
    # the mapping reached the muscles: at t = 0 both runs desire the same tensions u, commanded as
    # u / F0 (proportional) and (u - F0 FP) / (F0 FL) (inverse, MuJoCo's curves at theta0)
    user = quiet_user(models["myo-muscles"])
    desired = prop.ctrl[0] * 400.0
    active, passive = user.muscle_terms(prop.theta[0], np.zeros(2))
    free = (prop.ctrl[0] > 0) & (prop.ctrl[0] < 1) & (inverse.ctrl[0] > 0) & (inverse.ctrl[0] < 1)
    assert free.sum() >= 3
    np.testing.assert_allclose(inverse.ctrl[0][free], ((desired - passive) / active)[free], rtol=1e-9)
    assert np.abs(prop.ctrl[0] - inverse.ctrl[0]).max() > 1e-3
