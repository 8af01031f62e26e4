"""MJCF models written for the tests, with the features of the published arms users bring.

:func:`wrapping_arm_xml` is a two-link, six-muscle arm in the vertical x-y
plane whose tendons wrap around cylinders at the shoulder and the elbow,
some with side sites, as in MuJoCo's ``model/tendon_arm/arm26.xml``; its
bodies are unnamed but the first, and its actuators are motors or MuJoCo
muscles.
"""

from __future__ import annotations


def wrapping_arm_xml(*, muscles: bool = False, force: float = 400.0) -> str:
    """The wrapping-tendon arm; with ``muscles`` its actuators are MuJoCo muscles of peak ``force`` (N)."""
    if muscles:
        actuators = "".join(
            f'<muscle name="{n}" tendon="{n}" force="{force}" lengthrange="{lo} {hi}"/>'
            for n, lo, hi in (
                ("SF", 0.12, 0.32),
                ("SE", 0.12, 0.34),
                ("EF", 0.10, 0.26),
                ("EE", 0.10, 0.28),
                ("BF", 0.30, 0.60),
                ("BE", 0.30, 0.62),
            )
        )
    else:
        actuators = "".join(f'<motor name="{n}" tendon="{n}"/>' for n in ("SF", "SE", "EF", "EE", "BF", "BE"))
    return f"""<mujoco model="wrapping arm">
  <option gravity="0 -9.81 0"/>
  <default>
    <joint type="hinge" axis="0 0 1" damping="0.5"/>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <site name="s0" pos="-0.12 0 0"/>
    <site name="x0" pos="0 -0.12 0"/>
    <body name="upper">
      <joint name="shoulder"/>
      <inertial pos="0.14 0 0" mass="1.4" diaginertia="0.002 0.011 0.011"/>
      <geom type="capsule" size="0.03" fromto="0 0 0 0.3 0 0"/>
      <geom name="shoulder_wrap" type="cylinder" size="0.05 0.03" mass="0"/>
      <site name="s1" pos="0.1 0.05 0"/>
      <site name="s2" pos="0.1 -0.05 0"/>
      <site name="s3" pos="0.24 0.05 0"/>
      <site name="s4" pos="0.24 -0.05 0"/>
      <site name="s5" pos="0.16 0.07 0"/>
      <site name="s6" pos="0.16 -0.07 0"/>
      <site name="x1" pos="0.3 -0.1 0"/>
      <body pos="0.3 0 0">
        <joint name="elbow"/>
        <inertial pos="0.12 0 0" mass="1.1" diaginertia="0.001 0.004 0.004"/>
        <geom type="capsule" size="0.025" fromto="0 0 0 0.25 0 0"/>
        <geom name="elbow_wrap" type="cylinder" size="0.04 0.03" mass="0"/>
        <site name="s7" pos="0.08 0.04 0"/>
        <site name="s8" pos="0.08 -0.04 0"/>
        <site name="tip" pos="0.25 0 0"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="SF"><site site="s0"/><geom geom="shoulder_wrap"/><site site="s1"/></spatial>
    <spatial name="SE"><site site="s0"/><geom geom="shoulder_wrap" sidesite="x0"/><site site="s2"/></spatial>
    <spatial name="EF"><site site="s3"/><geom geom="elbow_wrap"/><site site="s7"/></spatial>
    <spatial name="EE"><site site="s4"/><geom geom="elbow_wrap" sidesite="x1"/><site site="s8"/></spatial>
    <spatial name="BF">
      <site site="s0"/><geom geom="shoulder_wrap"/><site site="s5"/><geom geom="elbow_wrap"/><site site="s7"/>
    </spatial>
    <spatial name="BE">
      <site site="s0"/><geom geom="shoulder_wrap" sidesite="x0"/><site site="s6"/>
      <geom geom="elbow_wrap" sidesite="x1"/><site site="s8"/>
    </spatial>
  </tendon>
  <actuator>{actuators}</actuator>
</mujoco>
"""
