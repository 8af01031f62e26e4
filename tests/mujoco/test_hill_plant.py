"""Hill-type muscles in MuJoCo: the export, the built-in plant against --plant mujoco, user models."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import musculo  # noqa: E402
from musculo import Plant  # noqa: E402
from musculo.mujoco.mjcf import END_SITE, export_mjcf  # noqa: E402
from musculo.mujoco.user_model import UserModel  # noqa: E402
from musculo.physics.hill import hill_parameters, muscle_curves  # noqa: E402

#: Agreement of the two plants' end points at every sample over 10 s, m.
HILL_PLANT_TOLERANCE = 1e-9


def _hill(name, activation):
    return musculo.load_scenario(name).with_overrides(
        {"muscles.hill.force": 500.0, "controller.activation": activation}
    )


def test_export_writes_mujoco_muscles_with_explicit_parameters():
    sc = musculo.load_scenario("swing-up").with_overrides(
        {
            "muscles.hill.force": [300.0, 310.0, 320.0, 330.0, 340.0, 350.0],
            "muscles.hill.timeconst": [0.02, 0.05],
        }
    )
    text = export_mjcf(sc)
    general = ET.fromstring(text.split("-->", 1)[1]).find("actuator").findall("general")
    assert [g.get("name") for g in general] == list(sc.muscles.names)
    kinds = {(g.get("dyntype"), g.get("gaintype"), g.get("biastype"), g.get("ctrlrange")) for g in general}
    assert kinds == {("muscle", "muscle", "muscle", "0 1")}
    model = mujoco.MjModel.from_xml_string(text)
    p = hill_parameters(sc.hill, sc.arm, sc.muscles)
    np.testing.assert_array_equal(model.actuator_lengthrange, p[:, 1:3])
    np.testing.assert_array_equal(model.actuator_gainprm[:, 2], p[:, 0])
    np.testing.assert_array_equal(model.actuator_dynprm[:, :2], p[:, 10:12])
    np.testing.assert_array_equal(model.actuator_biasprm[:, :9], model.actuator_gainprm[:, :9])


@pytest.mark.parametrize("activation", ["inverse", "proportional"])
@pytest.mark.parametrize("name", ["swing-up", "swing-down"])
def test_builtin_hill_plant_equals_mujoco_over_10_s(name, activation):
    sc = _hill(name, activation)
    builtin = musculo.simulate(sc, "proposed")
    mj = musculo.simulate(sc, "proposed", plant="mujoco")
    assert mj.t.shape == builtin.t.shape == (10001,)
    diff = float(np.abs(mj.x - builtin.x).max())
    assert diff < HILL_PLANT_TOLERANCE, f"max end-point difference {diff:.3e} m"
    np.testing.assert_allclose(mj.act, builtin.act, rtol=0, atol=1e-9)
    np.testing.assert_allclose(mj.ctrl, builtin.ctrl, rtol=0, atol=1e-9)
    np.testing.assert_allclose(mj.alpha, builtin.alpha, rtol=0, atol=1e-6)
    assert mj.infeasible == builtin.infeasible


def test_builtin_hill_plant_equals_mujoco_with_several_substeps():
    """Steps that start between samples take their first stage from the state there."""
    sc = _hill("swing-up", "inverse").with_overrides({"sim.substeps": 3, "task.duration": 3.0})
    builtin = musculo.simulate(sc, "proposed")
    mj = musculo.simulate(sc, "proposed", plant="mujoco")
    diff = float(np.abs(mj.x - builtin.x).max())
    assert diff < HILL_PLANT_TOLERANCE, f"max end-point difference {diff:.3e} m"
    np.testing.assert_allclose(mj.act, builtin.act, rtol=0, atol=1e-9)


def test_produced_tension_is_mujocos_actuator_force():
    sc = _hill("swing-up", "inverse").with_overrides({"task.duration": 0.05, "controller.delay": 0.02})
    model = mujoco.MjModel.from_xml_string(export_mjcf(sc))
    data = mujoco.MjData(model)
    r = musculo.simulate(sc, "proposed")
    k = 37
    data.qpos[:] = r.theta[k]
    data.qvel[:] = r.dtheta[k]
    data.act[:] = r.act[k]
    data.ctrl[:] = r.ctrl[k]
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(-data.actuator_force, r.alpha[k], rtol=0, atol=1e-9)


def test_user_model_with_muscle_actuators_runs_with_the_models_parameters(tmp_path):
    # an estimate other than Table 3, which on a model would mean "the model's own"
    est = {"estimate.mass": [1.6, 1.0], "estimate.com": [0.15, 0.12]}
    sc = musculo.load_scenario("swing-up").with_overrides(
        {"muscles.hill.force": 450.0, "task.duration": 2.0, **est}
    )
    path = tmp_path / "arm.xml"
    export_mjcf(sc, path)
    user = UserModel(path, END_SITE)
    assert user.is_hill
    np.testing.assert_array_equal(user.hill, hill_parameters(sc.hill, sc.arm, sc.muscles))
    # the inverse mapping's curves are MuJoCo's own: equal to musculo's
    theta, dtheta = np.array([0.7, 1.4]), np.array([0.3, -0.8])
    active, passive = user.muscle_terms(theta, dtheta)
    q = musculo.physics.muscle_lengths(sc.arm, sc.muscles, theta)
    W = musculo.physics.moment_arms(sc.arm, sc.muscles, theta)
    ours = muscle_curves(user.hill, q, -(W.T @ dtheta))
    np.testing.assert_allclose(active, ours[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(passive, ours[1], rtol=0, atol=1e-9)
    builtin = musculo.simulate(sc, "proposed")
    mj = musculo.simulate(sc, "proposed", plant=Plant.mujoco(str(path), end_site=END_SITE))
    assert float(np.abs(mj.x - builtin.x).max()) < 1e-9
    # without a [muscles.hill] table the model's muscles still run
    plain = musculo.load_scenario("swing-up").with_overrides({"task.duration": 2.0, **est})
    mj2 = musculo.simulate(plain, "proposed", plant=Plant.mujoco(str(path), end_site=END_SITE))
    assert mj2.act is not None
    np.testing.assert_array_equal(mj2.x, mj.x)


def test_hill_scenario_on_a_motor_model_is_refused(tmp_path):
    path = tmp_path / "motors.xml"
    export_mjcf("swing-up", path)
    sc = musculo.load_scenario("swing-up").with_overrides(
        {"muscles.hill.force": 500.0, "task.duration": 0.1, "controller.delay": 0.05}
    )
    with pytest.raises(musculo.PlantError, match="Hill-type muscles"):
        musculo.simulate(sc, "proposed", plant=Plant.mujoco(str(path), end_site=END_SITE))


@pytest.mark.parametrize(
    "attribute, value, table",
    [
        ("dynprm", "0 0 0", {"timeconst": [0.0, 0.0]}),  # was accepted, and the run diverged
        ("gainprm", "0.75 1.05 500 200 -5 1.6 1.5 1.3 1.2", {"lmin": -5.0}),
        ("gainprm", "2 3 500 200 0.5 1.6 1.5 1.3 1.2", {"range": [2.0, 3.0]}),
        ("gainprm", "0.75 1.05 1e300 200 0.5 1.6 1.5 1.3 1.2", {"force": 1e300}),
        ("lengthrange", "-0.2 0.1", {"lengthrange": [[-0.2, 0.1]] * 6}),
    ],
)
def test_a_models_muscles_pass_the_checks_of_a_muscles_hill_table(tmp_path, attribute, value, table):
    """The same parameters refused in a scenario file and in a MuJoCo model, with the same words
    (one function, musculo.config.hill_params.muscle_problem, checks both)."""
    path = tmp_path / "arm.xml"
    text = export_mjcf(musculo.load_scenario("swing-up").with_overrides({"muscles.hill": {}}))
    root = ET.fromstring(text)
    first = root.find("actuator/general")
    first.set(attribute, value)
    if attribute == "gainprm":
        first.set("biasprm", value)
    path.write_text(ET.tostring(root, encoding="unicode"))
    with pytest.raises(musculo.PlantError) as err:
        UserModel(path, END_SITE, timestep=0.001)
    ((key, given),) = table.items()
    assert f"muscle actuator 'shoulder_flexor': {key} (" in err.value.problem
    with pytest.raises(musculo.MusculoError) as ours:
        musculo.HillMuscles(**table)
    assert ours.value.field == f"muscles.hill.{key}"
    assert err.value.problem.endswith(ours.value.problem)


def test_a_models_time_constant_shorter_than_its_step_is_refused(tmp_path):
    path = tmp_path / "arm.xml"
    path.write_text(export_mjcf(musculo.load_scenario("swing-up").with_overrides({"muscles.hill": {}})))
    assert UserModel(path, END_SITE, timestep=0.001).is_hill
    with pytest.raises(musculo.PlantError, match=r"timeconst \(dynprm\[0:2\]\) \[0\.01, 0\.04\] s: .*step"):
        UserModel(path, END_SITE, timestep=0.02)
