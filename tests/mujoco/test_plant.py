"""MuJoCo interoperability: the exported arm against musculo's model, the two plants
against each other, and a user's own planar MuJoCo model."""

import dataclasses
import sys

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import musculo  # noqa: E402
from musculo import Plant  # noqa: E402
from musculo.control import feedforward_input  # noqa: E402
from musculo.mujoco.mjcf import END_SITE, export_mjcf, require_mujoco  # noqa: E402
from musculo.mujoco.user_model import UserModel  # noqa: E402
from musculo.physics import (  # noqa: E402  # noqa: E402
    end_point,
    gravity_torque,
    inertia_matrix,
    inverse_kinematics,
    moment_arms,
    muscle_lengths,
)

#: Agreement of the two plants' end points at every sample, m.
PLANT_TOLERANCE = 1e-4


def _dense_ten_J(model, data):
    out = np.zeros((model.ntendon, model.nv))
    mujoco.mju_sparse2dense(out, data.ten_J, model.ten_J_rownnz, model.ten_J_rowadr, model.ten_J_colind)
    return out


@pytest.fixture(scope="module")
def paper_arm(tmp_path_factory):
    """The paper's swing-up arm exported to a file, and its scenario."""
    scenario = musculo.load_scenario("swing-up")
    path = tmp_path_factory.mktemp("mjcf") / "arm.xml"
    export_mjcf(scenario, path)
    return scenario, path


# --------------------------------------------------------------------------
# export
# --------------------------------------------------------------------------


def test_export_writes_a_loadable_model_of_the_paper_arm(paper_arm):
    scenario, path = paper_arm
    model = mujoco.MjModel.from_xml_path(str(path))
    assert (model.njnt, model.ntendon, model.nu) == (2, 6, 6)
    assert model.dof_damping.tolist() == list(scenario.arm.viscosity)
    assert model.dof_armature.tolist() == [0.0, 0.0]
    assert not model.jnt_limited.any()
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert model.opt.timestep == scenario.sim.control_period
    assert model.opt.gravity.tolist() == [0.0, -scenario.arm.gravity, 0.0]
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(model.nu)]
    assert names == list(scenario.muscles.names)
    # visual geoms only: no collisions, no mass of their own
    assert not model.geom_contype.any() and not model.geom_conaffinity.any()
    assert model.body_mass[1:].tolist() == list(scenario.arm.mass)
    # the returned text is the file
    assert path.read_text() == export_mjcf(scenario)


def test_export_follows_the_scenario_settings():
    scenario = musculo.load_scenario("swing-down").with_overrides(
        {"arm.viscosity": [0.4, 0.7], "arm.gravity": 3.7, "sim.substeps": 4}
    )
    model = mujoco.MjModel.from_xml_string(export_mjcf(scenario))
    assert model.dof_damping.tolist() == [0.4, 0.7]
    assert model.opt.gravity[1] == -3.7
    assert model.opt.timestep == pytest.approx(scenario.sim.control_period / 4, rel=1e-15)


def test_exported_geometry_and_dynamics_match_musculo_on_random_postures(paper_arm):
    """Lengths, moment arms, H, g and the end point within 1e-9 (SI) on 200 postures.

    MuJoCo computes each from the exported bodies, sites and tendons; musculo
    from its analytic formulas (SPEC sec. 2-4).
    """
    scenario, path = paper_arm
    arm, muscles = scenario.arm, scenario.muscles
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, END_SITE)
    H = np.zeros((2, 2))
    rng = np.random.default_rng(20240611)
    worst = dict.fromkeys(("length", "moment_arm", "inertia", "gravity", "end_point"), 0.0)
    for theta in rng.uniform(-np.pi, np.pi, size=(200, 2)):
        data.qpos[:] = theta
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, H)  # MuJoCo >= 4: (m, d, dst)
        errors = {
            "length": data.ten_length - muscle_lengths(arm, muscles, theta),
            # dq/dt = ten_J dtheta/dt and W = -(dq/dtheta)^T
            "moment_arm": -_dense_ten_J(model, data).T - moment_arms(arm, muscles, theta),
            "inertia": H - inertia_matrix(arm, theta),
            "gravity": data.qfrc_bias - gravity_torque(arm, theta),
            "end_point": data.site_xpos[site, :2] - end_point(arm, theta),
        }
        for key, err in errors.items():
            worst[key] = max(worst[key], float(np.abs(err).max()))
        assert abs(data.site_xpos[site, 2]) == 0.0
    assert max(worst.values()) < 1e-9, worst


# --------------------------------------------------------------------------
# the two plants
# --------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["swing-up", "swing-down"])
@pytest.mark.parametrize("kind", ["proposed", "feedforward"])
def test_mujoco_plant_follows_the_builtin_plant(name, kind):
    """Same controller, sampling and delay line: end points agree within 0.1 mm over 10 s."""
    builtin = musculo.simulate(name, kind)
    mj = musculo.simulate(name, kind, plant="mujoco")
    assert mj.plant == "mujoco" and builtin.plant == "builtin"
    assert not mj.diverged and not builtin.diverged
    assert mj.t.shape == builtin.t.shape == (10001,)
    assert np.array_equal(mj.t, builtin.t)
    diff = float(np.abs(mj.x - builtin.x).max())
    assert diff < PLANT_TOLERANCE, f"max end-point difference {diff:.3e} m over {mj.t[-1]} s"
    np.testing.assert_allclose(mj.alpha, builtin.alpha, rtol=0, atol=1e-6)
    assert mj.pull_clips == builtin.pull_clips


def test_mujoco_plant_substeps_and_output_limit():
    """With the output limit v and 3 RK4 substeps per sample the plants still agree."""
    scenario = musculo.load_scenario("swing-up-limit").with_overrides(
        {"sim.substeps": 3, "task.duration": 4.0}
    )
    builtin = musculo.simulate(scenario, "proposed")
    mj = musculo.simulate(scenario, "proposed", plant="mujoco")
    assert builtin.v.min() < 1.0  # the limit is active in this run
    assert float(np.abs(mj.x - builtin.x).max()) < PLANT_TOLERANCE
    np.testing.assert_allclose(mj.v, builtin.v, rtol=0, atol=1e-9)


def test_mujoco_plant_reports_divergence_as_the_builtin_does():
    scenario = musculo.load_scenario("swing-up").with_overrides(
        {"controller.kp": [3000.0, 3000.0], "controller.kv": [0.0, 0.0], "task.duration": 5.0},
        controller="feedback",
    )
    builtin = musculo.simulate(scenario, "feedback")
    mj = musculo.simulate(scenario, "feedback", plant="mujoco")
    assert builtin.diverged
    assert mj.reason == builtin.reason
    assert len(mj.t) == len(builtin.t) < 5001
    assert np.all(np.isfinite(mj.theta))


def test_missing_mujoco_is_a_clear_import_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(ImportError, match=r'pip install "musculo\[mujoco\]"'):
        require_mujoco()
    with pytest.raises(ImportError, match="mujoco is not installed"):
        musculo.simulate("swing-up", "proposed", plant="mujoco")


# --------------------------------------------------------------------------
# a user's own model
# --------------------------------------------------------------------------


def test_exported_arm_as_a_user_model_reproduces_the_builtin_plant(paper_arm):
    """All geometry from MuJoCo (site, ten_J, Newton IK, g_hat of a re-massed copy).

    Run through the user-model path, the exported paper arm must give what
    musculo's formulas give: the same IK, the same u_f, the same trajectory.
    """
    scenario, path = paper_arm
    # an estimate other than Table 3 (on a model, Table 3 means "the model's own")
    scenario = scenario.with_overrides({"estimate.mass": [1.6, 1.0], "estimate.com": [0.15, 0.12]})
    user = UserModel(path, END_SITE)
    ctrl = scenario.controller("proposed")
    for x in (scenario.task.x0, scenario.task.xd):
        np.testing.assert_allclose(
            user.inverse_kinematics(x), inverse_kinematics(scenario.arm, x), atol=1e-12
        )
    np.testing.assert_allclose(
        user.feedforward(scenario.estimate, ctrl, user.inverse_kinematics(scenario.task.xd))[0],
        feedforward_input(scenario.arm, scenario.muscles, scenario.estimate, ctrl, scenario.task.xd),
        rtol=0,
        atol=1e-9,
    )
    # the whole run: the same plant integrated by the same RK4, the controller's geometry from
    # MuJoCo instead of musculo's formulas (to 1e-9 m over 10 s; measured 1e-15)
    for name in ("swing-up", "swing-down", "swing-up-limit"):
        sc = musculo.load_scenario(name).with_overrides(
            {"estimate.mass": [1.6, 1.0], "estimate.com": [0.15, 0.12]}
        )
        for kind in ("proposed", "feedforward"):
            builtin = musculo.simulate(sc, kind)
            mj = musculo.simulate(sc, kind, plant=Plant.mujoco(str(path), end_site=END_SITE))
            diff = float(np.abs(mj.x - builtin.x).max())
            assert diff <= 1e-9, f"{name}/{kind}: max end-point difference {diff:.3e} m"


def _user_arm_xml(
    *,
    length=(0.30, 0.26),
    muscles=None,
    joint2='<joint name="elbow_q" type="hinge" axis="0 0 1"/>',
    extra_actuators="",
    motor_attrs="",
):
    """A planar arm written as a user would: masses from capsule geoms, a welded
    hand body carrying the end site, visual geoms, five muscles of its own."""
    l1, l2 = length
    if muscles is None:
        muscles = [
            ("front_deltoid", "world", (-0.03, 0.02), "upper", (0.09, 0.015)),
            ("rear_deltoid", "world", (0.06, 0.04), "upper", (0.14, -0.02)),
            ("brachialis", "upper", (l1 - 0.03, 0.025), "fore", (0.07, 0.015)),
            ("anconeus", "upper", (l1 + 0.045, 0.03), "fore", (0.15, -0.015)),
            ("biceps", "world", (-0.035, 0.02), "fore", (0.065, 0.018)),
        ]
    sites = {"world": "", "upper": "", "fore": ""}
    tendons = actuators = ""
    for name, ob, o, ib, i in muscles:
        sites[ob] += f'<site name="{name}_o" pos="{o[0]} {o[1]} 0"/>'
        sites[ib] += f'<site name="{name}_i" pos="{i[0]} {i[1]} 0"/>'
        tendons += f'<spatial name="{name}"><site site="{name}_o"/><site site="{name}_i"/></spatial>'
        actuators += f'<motor name="{name}" tendon="{name}" {motor_attrs}/>'
    return f"""<mujoco model="user-arm">
  <option gravity="0 -9.81 0"/>
  <default><geom contype="0" conaffinity="0"/><joint damping="0.8"/></default>
  <worldbody>
    <geom name="torso" type="box" size="0.05 0.1 0.02" pos="-0.07 0 0" mass="0"/>
    {sites["world"]}
    <body name="upper">
      <joint name="shoulder_q" type="hinge" axis="0 0 1"/>
      <geom name="upper" type="capsule" fromto="0 0 0 {l1} 0 0" size="0.02" mass="1.2"/>
      <geom name="bulge" type="sphere" pos="0.15 0.02 0" size="0.015" mass="0"/>
      {sites["upper"]}
      <body name="fore" pos="{l1} 0 0">
        {joint2}
        <geom name="fore" type="capsule" fromto="0 0 0 {l2} 0 0" size="0.017" mass="0.9"/>
        {sites["fore"]}
        <body name="hand" pos="{l2} 0 0">
          <geom name="hand" type="sphere" size="0.02" mass="0"/>
          <site name="tip"/>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>{tendons}</tendon>
  <actuator>{actuators}{extra_actuators}</actuator>
</mujoco>
"""


def test_user_model_with_its_own_geometry_reaches_the_target(tmp_path):
    """The proposed controller brings a user's five-muscle arm to x_d.

    The model's links (0.30 m and 0.26 m, 1.2 kg and 0.9 kg capsules) and
    muscles are not musculo's; the estimate is off by about 8 % in mass. The
    feed-forward controller alone then stops a few millimetres from x_d
    (the wrong g_hat); the proposed controller's integral removes that
    offset, slowly with the paper's swing-up gains. Threshold: after 10 s its
    error is below 3 mm and below half of the feed-forward controller's
    final error, i.e. most of the gravity-estimate offset has been removed
    (the paper's claim 1, on a model musculo knows only through MuJoCo).
    """
    path = tmp_path / "user_arm.xml"
    path.write_text(_user_arm_xml())
    scenario = musculo.load_scenario("swing-up").with_overrides(
        {"estimate.mass": [1.3, 0.85], "estimate.com": [0.14, 0.12]}
    )
    proposed = musculo.simulate(scenario, "proposed", plant=Plant.mujoco(str(path), end_site="tip"))
    feedforward = musculo.simulate(scenario, "feedforward", plant=Plant.mujoco(str(path), end_site="tip"))
    assert proposed.alpha.shape == (10001, 5)
    assert not proposed.diverged
    # the record is MuJoCo's site: the initial posture puts it at x0
    np.testing.assert_allclose(proposed.x[0], scenario.task.x0, atol=1e-12)
    e_prop = proposed.metrics()["final_error_m"]
    e_ff = feedforward.metrics()["final_error_m"]
    assert e_prop < 3e-3 and e_prop < 0.5 * e_ff, (e_prop, e_ff)


def test_user_model_records_match_mujoco_kinematics(tmp_path):
    """Result.x and dx of a user model are MuJoCo's site position and velocity."""
    path = tmp_path / "user_arm.xml"
    path.write_text(_user_arm_xml())
    scenario = musculo.load_scenario("swing-down").with_overrides({"task.duration": 0.5})
    result = musculo.simulate(scenario, "proposed", plant=Plant.mujoco(str(path), end_site="tip"))
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tip")
    for k in (0, 123, len(result.t) - 1):
        data.qpos[:] = result.theta[k]
        data.qvel[:] = result.dtheta[k]
        mujoco.mj_forward(model, data)
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, site, vel, 0)
        np.testing.assert_allclose(result.x[k], data.site_xpos[site, :2], rtol=0, atol=1e-12)
        np.testing.assert_allclose(result.dx[k], vel[3:5], rtol=0, atol=1e-12)
    actuators = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(model.nu)]
    assert list(result.muscle_names) == actuators and result.alpha.shape[1] == model.nu


@pytest.mark.parametrize(
    "kwargs, end_site, message",
    [
        (dict(joint2='<joint name="elbow_q" type="slide" axis="1 0 0"/>'), "tip", r"2 hinge joints.*slide"),
        (
            dict(joint2='<joint name="elbow_q" type="hinge" axis="0 1 0"/>'),
            "tip",
            r"'elbow_q' turns about.*90 deg apart.*within 10 deg.*--axis-tolerance",
        ),
        (dict(joint2=""), "tip", r"expected exactly 2 hinge joints.*found 1"),
        (dict(), "hand_tip", r"no site named 'hand_tip'.*tip"),
        (dict(), "front_deltoid_i", r"does not turn with the elbow joint 'elbow_q'"),
        (
            dict(
                muscles=[
                    ("a", "world", (-0.03, 0.02), "upper", (0.09, 0.015)),
                    ("b", "upper", (0.27, 0.025), "fore", (0.07, 0.015)),
                ]
            ),
            "tip",
            r"2 tendon actuator\(s\); at least 3",
        ),
        (
            dict(extra_actuators='<motor name="torque" joint="shoulder_q"/>'),
            "tip",
            r"'torque' is not a motor on a tendon",
        ),
        (dict(motor_attrs='ctrlrange="-200 0"'), "tip", r"'front_deltoid' limits its control"),
    ],
)
def test_bad_user_models_give_clear_errors(tmp_path, kwargs, end_site, message):
    path = tmp_path / "bad.xml"
    path.write_text(_user_arm_xml(**kwargs))
    with pytest.raises(musculo.PlantError, match=message):
        musculo.simulate("swing-up", "proposed", plant=Plant.mujoco(str(path), end_site=end_site))


def test_unloadable_or_missing_user_model(tmp_path):
    with pytest.raises(musculo.PlantError, match="no such file"):
        musculo.simulate("swing-up", plant=Plant.mujoco(str(tmp_path / "none.xml"), end_site="tip"))
    bad = tmp_path / "broken.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(musculo.PlantError, match="MuJoCo cannot load it"):
        musculo.simulate("swing-up", plant=Plant.mujoco(str(bad), end_site="tip"))
    with pytest.raises(musculo.PlantError, match="end_site"):
        musculo.simulate("swing-up", plant=Plant.mujoco(end_site="tip"))


def test_target_out_of_the_user_models_reach(tmp_path):
    """x_d = (0, 0.4) m is reachable by the scenario's arm but not by 0.2 + 0.15 m links."""
    path = tmp_path / "short.xml"
    path.write_text(_user_arm_xml(length=(0.2, 0.15)))
    with pytest.raises(musculo.GeometryError, match=r"task.xd.*reaches only"):
        musculo.simulate("swing-up", "proposed", plant=Plant.mujoco(str(path), end_site="tip"))


def test_gravity_estimate_uses_the_estimated_masses(paper_arm):
    """g_hat from the re-massed MuJoCo copy equals eq. 15 with the estimate, and the
    model itself is left with its true masses."""
    scenario, path = paper_arm
    user = UserModel(path, END_SITE)
    true_mass = user.model.body_mass.copy()
    est = dataclasses.replace(scenario.estimate, mass=(2.0, 0.5), com=(0.2, 0.05))
    for theta in np.random.default_rng(3).uniform(-np.pi, np.pi, size=(20, 2)):
        np.testing.assert_allclose(
            user.gravity_estimate(theta, est),
            gravity_torque(scenario.arm, theta, mass=est.mass, com=est.com),
            rtol=0,
            atol=1e-12,
        )
    assert np.array_equal(user.model.body_mass, true_mass)
