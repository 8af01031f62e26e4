"""MJCF models written for the tests, with the features of the published arms users bring.

:func:`wrapping_arm_xml` is a two-link, six-muscle arm whose tendons wrap
around cylinders at the shoulder and the elbow, some with side sites, as in
MuJoCo's ``model/tendon_arm/arm26.xml``; its forearm body is unnamed, and
its actuators are motors or MuJoCo muscles (with or without length ranges:
without, MuJoCo's own length-range computation does not converge on these
wrapping tendons, as on arm26). Options give it the features of MyoSuite's
elbow models: the arm placed in another plane of the world (shoulder axis
along -x, gravity -z in its plane) with the shoulder away from the origin, a
tilted elbow hinge, joint ranges, centres of mass off the links' axes.
"""

from __future__ import annotations

import math

#: The frame that turns the arm's own x-y plane into the world's y-z plane: its x axis along
#: world -y, its y axis along world +z (so its z, the hinges, along world -x).
UPRIGHT_YZ = "0 -1 0 0 0 1"
#: Muscle length ranges (m) that hold the arm's whole workspace.
LENGTH_RANGES = (
    ("SF", 0.12, 0.32),
    ("SE", 0.12, 0.34),
    ("EF", 0.10, 0.26),
    ("EE", 0.10, 0.28),
    ("BF", 0.30, 0.60),
    ("BE", 0.30, 0.62),
)


def wrapping_arm_xml(
    *,
    muscles: bool = False,
    force: float = 400.0,
    lengthrange: bool = True,
    frame: tuple[str, str] | None = None,
    gravity: str | None = None,
    tilt: float = 0.0,
    ranges: tuple | None = None,
    com: tuple | None = None,
    tip: bool = True,
) -> str:
    """The wrapping-tendon arm; with ``muscles`` its actuators are MuJoCo muscles of peak ``force`` (N).

    Parameters
    ----------
    lengthrange : with ``muscles``, give each its length range (else MuJoCo must compute them).
    frame : (pos, xyaxes) of a fixed body holding the whole arm (its world sites too), e.g.
        ``("0.1 0.2 1.0", UPRIGHT_YZ)``; default: the arm in the world's x-y plane at the origin.
    gravity : the option's gravity; default "0 -9.81 0", or "0 0 -9.81" with ``frame``.
    tilt : the elbow hinge's angle to the shoulder's, deg (tilted about the upper arm's x axis).
    ranges : ((lo, hi), (lo, hi)) joint ranges in rad; default unlimited.
    com : ((x, y, z), (x, y, z)) centres of mass in the link bodies' frames; default on the x axes.
    tip : give the forearm a site named ``tip`` at its end.
    """
    if muscles:
        actuators = "".join(
            f'<muscle name="{n}" tendon="{n}" force="{force}"'
            + (f' lengthrange="{lo} {hi}"' if lengthrange else "")
            + "/>"
            for n, lo, hi in LENGTH_RANGES
        )
    else:
        actuators = "".join(f'<motor name="{n}" tendon="{n}"/>' for n, *_ in LENGTH_RANGES)
    if gravity is None:
        gravity = "0 0 -9.81" if frame is not None else "0 -9.81 0"
    t = math.radians(tilt)
    limits = ["", ""]
    if ranges is not None:
        limits = [f' limited="true" range="{lo!r} {hi!r}"' for lo, hi in ranges]
    c1, c2 = com if com is not None else ((0.14, 0.0, 0.0), (0.12, 0.0, 0.0))
    arm = f"""<site name="s0" pos="-0.12 0 0"/>
    <site name="x0" pos="0 -0.12 0"/>
    <body name="upper">
      <joint name="shoulder"{limits[0]}/>
      <inertial pos="{c1[0]} {c1[1]} {c1[2]}" mass="1.4" diaginertia="0.002 0.011 0.011"/>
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
        <joint name="elbow" axis="0 {math.sin(t)!r} {math.cos(t)!r}"{limits[1]}/>
        <inertial pos="{c2[0]} {c2[1]} {c2[2]}" mass="1.1" diaginertia="0.001 0.004 0.004"/>
        <geom type="capsule" size="0.025" fromto="0 0 0 0.25 0 0"/>
        <geom name="elbow_wrap" type="cylinder" size="0.04 0.03" mass="0"/>
        <site name="s7" pos="0.08 0.04 0"/>
        <site name="s8" pos="0.08 -0.04 0"/>
        {'<site name="tip" pos="0.25 0 0"/>' if tip else '<site name="knuckle" pos="0.2 0 0"/>'}
      </body>
    </body>"""
    if frame is not None:
        pos, axes = frame
        arm = f'<body name="torso" pos="{pos}" xyaxes="{axes}">\n    {arm}\n    </body>'
    return f"""<mujoco model="wrapping arm">
  <compiler angle="radian"/>
  <option gravity="{gravity}"/>
  <default>
    <joint type="hinge" axis="0 0 1" damping="0.5"/>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    {arm}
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


def walled_arm_xml(xml: str, shoulder: float, *, depth: float = 0.003, at: float = 0.2) -> str:
    """The exported arm ``xml`` with a world box ``wall`` that presses on link 1 above it.

    With the shoulder at ``shoulder`` (rad) the box's face is ``depth`` (m)
    inside link 1's capsule (radius 0.012 m), ``at`` m along the link, on the
    side the shoulder turns towards: the contact pushes the shoulder back
    (clockwise). Only link 1 and the box collide.
    """
    c, s = math.cos(shoulder), math.sin(shoulder)
    half = 0.02
    reach = 0.012 - depth + half
    x, y = at * c - s * reach, at * s + c * reach
    wall = (
        f'<geom name="wall" type="box" contype="1" conaffinity="1" size="{half} 0.03 0.03" '
        f'pos="{x!r} {y!r} 0" euler="0 0 {math.degrees(shoulder)!r}"/>\n    '
    )
    xml = xml.replace('<geom name="link1" type="capsule"', '<geom name="link1" contype="1" conaffinity="1" '
                      'type="capsule"')  # fmt: skip
    return xml.replace('<body name="link1"', wall + '<body name="link1"', 1)
