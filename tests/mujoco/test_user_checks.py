"""A user's MJCF model: gravity out of the hinges' plane is refused unless asked for; load errors whole."""

import pytest

import musculo
from musculo import Plant  # noqa: E402
from musculo.cli import main

pytest.importorskip("mujoco")
pytest.importorskip("musculo.mujoco.plant")

ARM = """<mujoco model="arm">
  {option}
  <default><geom contype="0" conaffinity="0"/><joint damping="0.8"/></default>
  <worldbody>
    <site name="s1o" pos="-0.03 0.02 0"/><site name="s2o" pos="0.06 0.04 0"/>
    <site name="bio" pos="-0.035 0.02 0"/>
    <body name="upper">
      <joint name="shoulder" type="hinge" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1.2"/>
      <site name="s1i" pos="0.09 0.015 0"/><site name="s2i" pos="0.14 -0.02 0"/>
      <site name="e1o" pos="0.27 0.025 0"/><site name="e2o" pos="0.345 0.03 0"/>
      <body name="fore" pos="0.3 0 0">
        <joint name="elbow" type="hinge" axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 0.26 0 0" size="0.017" mass="0.9"/>
        <site name="e1i" pos="0.07 0.015 0"/><site name="e2i" pos="0.15 -0.015 0"/>
        <site name="bii" pos="0.065 0.018 0"/>
        <site name="tip" pos="0.26 0 0"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="t1"><site site="s1o"/><site site="s1i"/></spatial>
    <spatial name="t2"><site site="s2o"/><site site="s2i"/></spatial>
    <spatial name="t3"><site site="e1o"/><site site="e1i"/></spatial>
    <spatial name="t4"><site site="e2o"/><site site="e2i"/></spatial>
    <spatial name="t5"><site site="bio"/><site site="bii"/></spatial>
  </tendon>
  <actuator>
    <motor name="m1" tendon="t1"/><motor name="m2" tendon="t2"/><motor name="m3" tendon="t3"/>
    <motor name="m4" tendon="t4"/><motor name="m5" tendon="t5"/>
  </actuator>
</mujoco>
"""
SHORT = musculo.load_scenario("swing-up").with_overrides({"task.duration": 0.3, "controller.delay": 0.1})


def test_gravity_out_of_the_hinge_plane_is_refused_unless_allowed(tmp_path):
    path = tmp_path / "flat.xml"
    path.write_text(ARM.format(option=""))  # MuJoCo's default gravity, 0 0 -9.81, with z hinges
    with pytest.raises(musculo.PlantError, match=r"not in the plane of the hinges.*allow_horizontal"):
        musculo.simulate(SHORT, plant=Plant.mujoco(str(path), end_site="tip"))
    with pytest.warns(musculo.SetupNote, match=r"along the shoulder axis .*: a horizontal arm"):
        flat_plant = Plant.mujoco(str(path), end_site="tip", allow_horizontal=True)
    flat = musculo.simulate(SHORT, plant=flat_plant)
    assert len(flat.t) == 301
    upright = tmp_path / "upright.xml"
    upright.write_text(ARM.format(option='<option gravity="0 -9.81 0"/>'))
    assert len(musculo.simulate(SHORT, plant=Plant.mujoco(str(upright), end_site="tip")).t) == 301
    for no_model in (lambda: Plant(allow_horizontal=True), lambda: Plant.mujoco(allow_horizontal=True)):
        with pytest.raises(musculo.PlantError, match="allow_horizontal"):
            no_model()


def test_the_cli_asks_for_allow_horizontal(tmp_path, capsys):
    path = tmp_path / "flat.xml"
    path.write_text(ARM.format(option=""))
    toml = tmp_path / "s.toml"
    toml.write_text('base = "swing-up"\n[task]\nduration = 0.3\n[controller]\ndelay = 0.1\n')
    args = ["run", str(toml), "--plant", "mujoco", "--model", str(path), "--end-site", "tip"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--allow-horizontal" in err
    assert main([*args, "--out", str(tmp_path / "b"), "--allow-horizontal"]) == 0
    assert main(["run", str(toml), "--allow-horizontal", "--out", str(tmp_path / "c")]) == 2


def test_a_load_error_keeps_all_of_mujocos_message_on_one_line(tmp_path, capsys):
    import mujoco

    bad = tmp_path / "broken.xml"
    bad.write_text(
        '<mujoco>\n<worldbody>\n<body name="a">\n<geom type="sphere" size="x"/>\n'
        "</body>\n</worldbody>\n</mujoco>\n"
    )
    try:
        mujoco.MjModel.from_xml_path(str(bad))
    except ValueError as exc:
        lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    assert len(lines) > 1  # MuJoCo's own message spans lines
    with pytest.raises(musculo.PlantError) as info:
        musculo.simulate(SHORT, plant=Plant.mujoco(str(bad), end_site="tip"))
    message = str(info.value)
    assert "\n" not in message and all(line in message for line in lines)
    assert main(["run", "swing-up", "--plant", "mujoco", "--model", str(bad), "--end-site", "tip"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and lines[-1] in err
