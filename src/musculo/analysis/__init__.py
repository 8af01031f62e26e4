"""Analyses built on the simulator: the feed-forward field, and gains tuned to a settling time.

:mod:`.equilibrium` (the static equilibrium of the feed-forward field, its
stiffness and stability), :mod:`.field` (maps over targets, gamma and initial
postures), :mod:`.tune` (gains for a given settling time with the least peak
tension; imported on its own, as it needs the optimiser). Figures of these
are in :mod:`musculo.figures`.
"""

from .equilibrium import Equilibrium, equilibrium, equilibrium_from_terms, feedforward_part
from .field import BasinMap, FieldMap, GammaMap, basin_map, field_map, gamma_map

__all__ = [
    "BasinMap",
    "Equilibrium",
    "FieldMap",
    "GammaMap",
    "basin_map",
    "equilibrium",
    "equilibrium_from_terms",
    "feedforward_part",
    "field_map",
    "gamma_map",
]
