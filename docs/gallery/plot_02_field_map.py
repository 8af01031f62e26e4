"""
Where the feed-forward alone holds the arm
==========================================

The offset of the feed-forward's static equilibrium from each target of a
grid over the workspace, hatched where the equilibrium is unstable. A coarse
15 x 15 grid keeps this example quick; ``musculo field swing-up`` maps
50 x 50 targets.
"""

import musculo
from musculo.analysis import field_map

fmap = field_map("swing-up", "feedforward", grid=15)
fig = fmap.plot()

# %%
# How many of the reachable targets hold the arm stably:
print(f"{int(fmap.stable.sum())} of {int(fmap.found.sum())} targets stable")
eq = musculo.equilibrium("swing-up", "feedforward")
print(f"at the swing-up target: offset {eq.error_m * 1e3:.1f} mm, stiffness eigenvalues {eq.stiffness_eigs}")
