"""A task given as postures (theta0, theta_d), the internal force as data, and their refusals."""

import numpy as np
import pytest

import musculo
from musculo.physics import end_point, inverse_kinematics


def load(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return musculo.load_scenario(path)


def test_postures_take_the_place_of_points_on_the_builtin_arm(tmp_path):
    """theta0, theta_d put the arm there: x0, xd are its end points; the run is the run from x0 to
    xd wherever IK gives the same posture."""
    sc = musculo.load_scenario("swing-up")
    th0, thd = inverse_kinematics(sc.arm, sc.task.x0), inverse_kinematics(sc.arm, sc.task.xd)
    posed = load(
        tmp_path,
        f'base = "swing-up"\n[task]\ntheta0 = {th0.tolist()}\ntheta_d = {thd.tolist()}\nduration = 1.0\n',
    )
    assert posed.task.theta0 == tuple(th0) and "x0" not in posed.to_dict()["task"]
    a = musculo.simulate(posed, "proposed")
    b = musculo.simulate(sc.with_overrides({"task.duration": 1.0}), "proposed")
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.scenario.task.x0, end_point(sc.arm, th0), atol=1e-15)
    # a posture on the other branch (elbow bent clockwise) is the posture given, not IK's
    other = posed.with_overrides({"task.theta_d": [1.9, -1.0]})
    eq = musculo.equilibrium(other, "feedforward")
    np.testing.assert_array_equal(eq.theta_d, [1.9, -1.0])


def test_a_point_and_a_posture_replace_each_other(tmp_path):
    sc = musculo.load_scenario("swing-up").with_overrides({"task.theta_d": [1.0, 1.2]})
    assert sc.task.theta_d == (1.0, 1.2)
    back = sc.with_overrides({"task.xd": [0.0, 0.4]})
    assert back.task.theta_d is None and back.task.xd == (0.0, 0.4)
    with pytest.raises(musculo.ScenarioError) as err:
        load(tmp_path, "[task]\nxd = [0.0, 0.4]\ntheta_d = [1.0, 1.2]\n")
    assert err.value.field == "task.theta_d" and "not both" in str(err.value)
    with pytest.raises(musculo.MusculoError, match="task.theta0"):
        load(tmp_path, '[task]\ntheta0 = [1.0, "a"]\n')


@pytest.mark.parametrize(
    "value, needle",
    [
        ('"stiffest"', 'controller.internal_force: expected "auto" or one number per muscle'),
        ("[1.0, 2.0]", "controller.internal_force: expected"),
        ("[1.0, 2.0, nan]", "controller.internal_force"),
        ("true", "controller.internal_force"),
    ],
)
def test_bad_internal_forces_name_the_field(tmp_path, value, needle):
    with pytest.raises(musculo.MusculoError) as err:
        load(tmp_path, f"[controller]\ninternal_force = {value}\n")
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_a_given_internal_force_on_the_builtin_arm(tmp_path):
    sc = load(tmp_path, "[controller]\ninternal_force = [150.0, 150.0, 150.0, 150.0, 150.0, 150.0]\n")
    assert sc.controller().internal_force == (150.0,) * 6
    paper = musculo.load_scenario("swing-up").with_overrides({"controller.gamma": 150.0})
    uf = musculo.feedforward_input(sc.arm, sc.muscles, sc.estimate, sc.controller(), sc.task.xd)
    np.testing.assert_allclose(
        uf,
        musculo.feedforward_input(
            paper.arm, paper.muscles, paper.estimate, paper.controller(), paper.task.xd
        ),
        rtol=0,
        atol=1e-12,
    )
    wrong = sc.with_overrides({"controller.internal_force": [1.0, 2.0, 3.0]})
    with pytest.raises(musculo.ParameterError, match="controller.internal_force: 3 numbers for 6 muscles"):
        musculo.simulate(wrong)
    pushing = sc.with_overrides({"controller.internal_force": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]})
    with pytest.raises(musculo.ParameterError, match="controller.internal_force.*internal_force = 'auto'"):
        musculo.simulate(pushing)


def test_auto_says_what_it_chose_once_per_run():
    sc = musculo.load_scenario("swing-up").with_overrides(
        {"controller.internal_force": "auto", "task.duration": 0.5}
    )
    with pytest.warns(musculo.SetupNote, match="internal_force = 'auto' chose k_e"):
        r = musculo.simulate(sc, "proposed")
    assert not r.diverged
