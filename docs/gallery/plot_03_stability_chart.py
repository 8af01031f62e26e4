"""
A stability chart over the delay and the internal force
=======================================================

The local stability of the swing-down's sampled, delayed loop at its
equilibrium, on a small grid of camera delays and internal forces gamma:
the decay time where it is stable, grey where it is not
(``musculo stability swing-down --chart ...`` draws larger ones).
"""

import numpy as np

import musculo
from musculo.analysis.stability import stability_chart

chart = stability_chart(
    "swing-down",
    "proposed",
    x=("controller.delay", np.linspace(0.1, 0.7, 7)),
    y=("controller.gamma", np.linspace(60.0, 260.0, 5)),
)
fig = chart.plot()

# %%
# One verdict, with the delay margin over every delay:
r = musculo.stability("swing-down", margin=True)
print(f"stable: {r.stable}, decay time {r.decay_time_s:.2f} s, delay margin {r.margin.margin_s:.3f} s")
