"""Analysis above the simulator: where the feed-forward alone holds the arm.

:mod:`.equilibrium` (the static equilibrium of the feed-forward field, its
stiffness and stability), :mod:`.field` (maps over targets, gamma and initial
postures). Figures of these are in :mod:`musculo.figures.field`.
"""

from .equilibrium import Equilibrium, equilibrium, equilibrium_from_terms, feedforward_part

__all__ = ["Equilibrium", "equilibrium", "equilibrium_from_terms", "feedforward_part"]
