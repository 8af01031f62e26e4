"""
The swing-up: proposed against feed-forward (the paper's Fig. 3)
================================================================

The end point's x and y over the 10 s swing-up, under the proposed controller
(feed-forward plus the delayed PID, scaled by v) and under the feed-forward
alone, which comes to rest off target (``musculo reproduce`` draws the same
figure as ``fig03.png``).
"""

import matplotlib.pyplot as plt

import musculo

scenario = musculo.load_scenario("swing-up")
runs = {kind: musculo.simulate(scenario, kind) for kind in ("proposed", "feedforward")}
xd = scenario.task.xd

fig, axes = plt.subplots(2, 1, sharex=True, figsize=(6.4, 4.8), layout="constrained")
for kind, run in runs.items():
    for i, ax in enumerate(axes):
        ax.plot(run.t, run.x[:, i], label=kind)
for i, (ax, name) in enumerate(zip(axes, ("x", "y"), strict=True)):
    ax.axhline(xd[i], color="0.5", ls="--", lw=0.8)
    ax.set_ylabel(f"{name} (m)")
axes[1].set_xlabel("t (s)")
axes[0].legend(loc="lower right")
fig.suptitle("swing-up: end-point position")

# %%
# The final errors, in mm: the feed-forward alone stops where its equilibrium lies.
for kind, run in runs.items():
    print(f"{kind:12s} {run.metrics()['final_error_m'] * 1e3:6.1f} mm")
