"""A user's model is analysed as the plant runs it, and what the user writes is used as written.

Contacts at the target enter the feed-forward's static field (its
equilibrium is where the run comes to rest); the believed inertials the
scenario writes are used; ``[arm]`` and an end offset the model cannot have
are refused in one line naming them.
"""

import warnings

import numpy as np
import pytest

import musculo
import musculo.physics.dynamics
from musculo import Plant
from musculo.config.params import Estimate
from musculo.physics.kinematics import inverse_kinematics

pytest.importorskip("mujoco")
pytest.importorskip("musculo.mujoco.plant")

from musculo.mujoco.mjcf import export_mjcf  # noqa: E402

from .models import walled_arm_xml  # noqa: E402

#: The field's equilibrium and the run's resting end point agree within this, m (the run rests to
#: |dtheta| ~ 1e-8 rad/s after 3 s; the solvers' tolerances are far below it).
REST_TOLERANCE = 1e-6


@pytest.fixture(scope="module")
def walled(tmp_path_factory):
    """The swing-up arm exported, a wall pressing 3 mm into link 1 at theta_d; the run starts at x_d."""
    scenario = musculo.load_scenario("swing-up")
    theta_d = inverse_kinematics(scenario.arm, scenario.task.xd)
    path = tmp_path_factory.mktemp("walled") / "walled.xml"
    path.write_text(walled_arm_xml(export_mjcf(scenario), float(theta_d[0])))
    scenario = scenario.with_overrides({"task.x0": list(scenario.task.xd), "task.duration": 3.0})
    return scenario, Plant.mujoco(str(path))


def _settled(result) -> np.ndarray:
    assert not result.reason
    assert np.abs(result.dtheta[-1]).max() < 1e-6  # at rest
    return result.x[-1]


@pytest.mark.parametrize("internal_force", [None, "auto"])
def test_contacts_at_the_target_enter_the_field(walled, internal_force):
    """The wall pushes the arm 32 mm off x_d; the field's equilibrium is where the run rests.

    Ignoring the contact, the field said offset 0.00 mm (theta_e = theta_d).
    """
    scenario, plant = walled
    if internal_force is not None:
        scenario = scenario.with_overrides({"controllers.feedforward.internal_force": internal_force})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        eq = musculo.equilibrium(scenario, "feedforward", plant=plant)
        result = musculo.simulate(scenario, "feedforward", plant=plant)
    rest = _settled(result)
    assert np.hypot(*(rest - np.array(scenario.task.xd))) > 0.02  # the run drifts off x_d
    assert eq.found and eq.error_m > 0.02
    np.testing.assert_allclose(eq.x_e, rest, atol=REST_TOLERANCE)
    assert eq.stable


def test_the_run_names_the_contacts_that_act_at_the_target(walled):
    scenario, plant = walled
    scenario = scenario.with_overrides({"task.duration": 0.02})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        musculo.simulate(scenario, "feedforward", plant=plant)
    lines = [str(w.message) for w in caught if "contact" in str(w.message)]
    assert len(lines) == 1 and "\n" not in lines[0]
    assert "1 contact acts at theta_d: link1/world (geoms 'link1', 'wall')" in lines[0]


def test_a_model_without_contacts_keeps_its_field_bit_for_bit(walled, tmp_path):
    """Where no constraint acts the field is the smooth forces' sum, as before."""
    from musculo.mujoco.model_forces import ModelField

    scenario, _ = walled
    path = tmp_path / "arm.xml"
    path.write_text(export_mjcf(scenario))
    user = Plant.mujoco(str(path)).source.user(None)
    field = ModelField(user, np.linspace(10.0, 60.0, 6))
    theta = np.array([0.9, 1.4])
    d = field.data
    field._set(theta)
    expected = d.qfrc_actuator + d.qfrc_passive - d.qfrc_bias
    assert field.torque(theta).tobytes() == expected.tobytes()
    assert field.contacts(theta) == []


def test_an_estimate_the_user_writes_is_used_as_written(tmp_path):
    """Table 3's own numbers, written, are believed on the exported arm (whose masses are 1.439, 1.089 kg)."""
    scenario = musculo.load_scenario("swing-up")
    path = tmp_path / "arm.xml"
    path.write_text(export_mjcf(scenario))
    user = Plant.mujoco(str(path)).source.user(None)
    own_mass, own_com = user.link_inertials()
    table3 = {"mass": (1.678, 0.950), "com": (0.158, 0.117)}
    both = Estimate(**table3, written=frozenset({"mass", "com"}))
    mass, com, said = user.believed_inertials(both)
    assert mass.tolist() == [1.678, 0.950]
    assert com.tolist() == [[0.158, 0.0, 0.0], [0.117, 0.0, 0.0]]
    assert "model's own" not in said
    theta = np.array([0.7, 1.2])
    np.testing.assert_allclose(
        user.gravity_estimate(theta, both),
        musculo.physics.dynamics.gravity_torque(scenario.arm, theta, mass=(1.678, 0.950), com=(0.158, 0.117)),
        rtol=1e-12,
    )
    # only what is left out defaults to the model's own
    mass, com, _ = user.believed_inertials(Estimate(**table3, written=frozenset({"com"})))
    assert mass.tolist() == own_mass.tolist() and com[:, 0].tolist() == [0.158, 0.117]
    mass, com, _ = user.believed_inertials(Estimate(**table3))
    assert mass.tolist() == own_mass.tolist() and com.tolist() == own_com.tolist()


def test_a_scenario_file_that_writes_table_3_is_run_with_it(tmp_path):
    """Written in the file, Table 3 is believed on a model too: the run ends as on the built-in arm."""
    scenario = musculo.load_scenario("swing-up")
    path = tmp_path / "arm.xml"
    path.write_text(export_mjcf(scenario))
    written = tmp_path / "written.toml"
    written.write_text('base = "swing-up"\n[estimate]\nmass = [1.678, 0.950]\ncom = [0.158, 0.117]\n')
    left_out = tmp_path / "left-out.toml"
    left_out.write_text('base = "swing-up"\n')
    assert musculo.load_scenario(written).estimate.written == {"mass", "com"}
    assert musculo.load_scenario(left_out).estimate.written == frozenset()
    plant = Plant.mujoco(str(path))
    on_model = musculo.simulate(str(written), "proposed", plant=plant).metrics()["final_error_m"]
    builtin = musculo.simulate(str(written), "proposed").metrics()["final_error_m"]
    own = musculo.simulate(str(left_out), "proposed", plant=plant).metrics()["final_error_m"]
    assert abs(on_model - builtin) < 1e-6  # the same belief on the same arm: the same end, to rounding
    assert abs(own - builtin) > 1e-3  # left out, the model's own inertials are believed: another end


def test_an_arm_table_on_a_users_model_is_refused_by_every_entry_point(walled):
    """The model is the plant: [arm] would change nothing, and is refused in one line naming arm.KEY."""
    from musculo.analysis.field import field_map

    scenario, plant = walled
    heavy = scenario.with_overrides({"arm.mass": [2.0, 1.0]})
    for run in (
        lambda: musculo.simulate(heavy, "feedforward", plant=plant),
        lambda: field_map(heavy, "feedforward", grid=4, plant=plant),
    ):
        with pytest.raises(musculo.PlantError) as err:
            run()
        assert err.value.field == "arm.mass" and "\n" not in str(err.value)


@pytest.mark.parametrize(
    "offset, words",
    [
        ("1e9,0,0", "more than 10 times the upper link"),  # the final error was 6.8e11 mm
        ("0,0,0", "from the elbow's axis"),  # on the elbow's axis: J loses rank (numpy's LinAlgError)
        ("0,0,0.3", "from the elbow's axis"),  # along the axis, out of the plane: the same point
    ],
)
def test_an_end_offset_the_task_cannot_use_is_refused_in_one_line(tmp_path, capsys, offset, words):
    from musculo.cli import main

    from .models import wrapping_arm_xml

    path = tmp_path / "arm.xml"
    path.write_text(wrapping_arm_xml(tip=False))
    out = tmp_path / "out"
    args = ["run", "swing-up", "--plant", "mujoco", "--model", str(path), "--end-offset", offset]
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--end-offset" in err and words in err
    assert not out.exists()
    with pytest.raises(musculo.PlantError) as info:
        Plant.mujoco(str(path), end_offset=[float(v) for v in offset.split(",")])
    assert info.value.field == "end_offset"
