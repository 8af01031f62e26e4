"""
A small atlas of permissible estimation errors
==============================================

Each estimated mass and centre of mass drawn as the truth times (1 + u),
u uniform in [-e, e], for a few error rates e; a run succeeds when its
steady-state error is under 5 mm. The swing-down, 8 s runs and eight draws per
rate keep this quick; ``musculo reproduce`` runs the swing-up for 30 s with 40 draws.
"""

import tempfile

import musculo

scenario = musculo.load_scenario("swing-down").with_overrides({"task.duration": 8.0})
with tempfile.TemporaryDirectory() as out:
    atlas = musculo.run_atlas(scenario, error_rates=[0.0, 0.1, 0.3], samples=8, out=out, seed=0)
fig = atlas.plot()

# %%
# The permissible error rate of each controller (the largest e up to which
# every rate reaches 95 % success):
print(atlas.permissible)
