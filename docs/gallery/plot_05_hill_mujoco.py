"""
Hill-type muscles, on the built-in plant and on MuJoCo
======================================================

The swing-up with Hill-type muscles (``examples/swing-up-hill.toml``), run
once on musculo's own plant and once on MuJoCo's muscle model: the two end
points lie on top of each other, and the lower panel shows how far apart
they are. Needs ``pip install "musculo[mujoco]"``.
"""

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import musculo

try:
    here = Path(__file__).resolve().parent
except NameError:  # run line by line
    here = Path.cwd()
example = here.parents[1] / "examples" / "swing-up-hill.toml"
scenario = musculo.load_scenario(example).with_overrides({"task.duration": 3.0})
builtin = musculo.simulate(scenario, "proposed")
on_mujoco = musculo.simulate(scenario, "proposed", plant="mujoco")

fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(6.4, 4.8), layout="constrained")
top.plot(builtin.t, builtin.x[:, 1], label="built-in plant")
top.plot(on_mujoco.t, on_mujoco.x[:, 1], "--", label="MuJoCo")
top.set_ylabel("y (m)")
top.legend()
bottom.semilogy(builtin.t, np.hypot(*(builtin.x - on_mujoco.x).T) + 1e-18)
bottom.set_ylabel("|difference| (m)")
bottom.set_xlabel("t (s)")
fig.suptitle("swing-up with Hill-type muscles")
