"""Analysis above the simulator: where the feed-forward alone holds the arm.

:mod:`.equilibrium` (the static equilibrium of the feed-forward field, its
stiffness and stability), :mod:`.field` (maps over targets, gamma and initial
postures). Figures of these are in :mod:`musculo.figures.field`.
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
