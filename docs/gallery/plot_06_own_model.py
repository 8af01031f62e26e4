"""
Your own MuJoCo model
=====================

A small arm of our own, written as MJCF here: two hinges in a chain, six
tendons between sites, a motor on each, and a site named ``tip`` at the
hand. musculo reads the model's links, masses and joint axes, and the
controller believes the model's own masses (said in one line).
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

import musculo

ARM = """
<mujoco model="my-arm">
  <compiler inertiafromgeom="false" autolimits="true"/>
  <option gravity="0 -9.81 0"/>
  <default>
    <joint type="hinge" axis="0 0 1" damping="0.8"/>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <site name="s1" pos="-0.05 0.02 0"/>
    <site name="s2" pos="0.05 0.02 0"/>
    <body name="upper" pos="0 0 0">
      <joint name="shoulder"/>
      <inertial pos="0.14 0 0" mass="1.3" diaginertia="0.01 0.01 0.01"/>
      <geom type="capsule" size="0.012" fromto="0 0 0 0.3 0 0"/>
      <site name="i1" pos="0.12 0.01 0"/>
      <site name="i2" pos="0.12 -0.01 0"/>
      <site name="e1" pos="0.25 0.02 0"/>
      <site name="e2" pos="0.35 0.02 0"/>
      <body name="fore" pos="0.3 0 0">
        <joint name="elbow"/>
        <inertial pos="0.11 0 0" mass="0.9" diaginertia="0.004 0.004 0.004"/>
        <geom type="capsule" size="0.01" fromto="0 0 0 0.25 0 0"/>
        <site name="i3" pos="0.12 0.01 0"/>
        <site name="i4" pos="0.12 -0.01 0"/>
        <site name="i5" pos="0.05 0.02 0"/>
        <site name="i6" pos="-0.05 0.02 0"/>
        <site name="tip" pos="0.25 0 0"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="shoulder_flexor"><site site="s1"/><site site="i1"/></spatial>
    <spatial name="shoulder_extensor"><site site="s2"/><site site="i2"/></spatial>
    <spatial name="elbow_flexor"><site site="e1"/><site site="i3"/></spatial>
    <spatial name="elbow_extensor"><site site="e2"/><site site="i4"/></spatial>
    <spatial name="biarticular_flexor"><site site="s1"/><site site="i5"/></spatial>
    <spatial name="biarticular_extensor"><site site="s2"/><site site="i6"/></spatial>
  </tendon>
  <actuator>
    <motor tendon="shoulder_flexor" gear="-1"/>
    <motor tendon="shoulder_extensor" gear="-1"/>
    <motor tendon="elbow_flexor" gear="-1"/>
    <motor tendon="elbow_extensor" gear="-1"/>
    <motor tendon="biarticular_flexor" gear="-1"/>
    <motor tendon="biarticular_extensor" gear="-1"/>
  </actuator>
</mujoco>
"""

folder = Path(tempfile.mkdtemp())
(folder / "arm.xml").write_text(ARM)
scenario = musculo.load_scenario("swing-up")
plant = musculo.Plant.mujoco(folder / "arm.xml", end_site="tip")
run = musculo.simulate(scenario, "proposed", plant=plant)

fig, ax = plt.subplots(figsize=(5.0, 5.0), layout="constrained")
ax.plot(run.x[:, 0], run.x[:, 1], label="end point")
ax.plot(*scenario.task.x0, "o", label="start")
ax.plot(*scenario.task.xd, "*", ms=12, label="target")
ax.set_aspect("equal")
ax.set_xlabel("x (m)")
ax.set_ylabel("y (m)")
ax.legend()
ax.set_title(f"MuJoCo, {plant.label()[1]}.xml: {1e3 * run.metrics()['final_error_m']:.1f} mm off x_d")

# %%
# The run's metrics, as for the built-in arm:
print(f"final error {run.metrics()['final_error_m'] * 1e3:.2f} mm")
