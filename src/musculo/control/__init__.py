"""What the controller computes before a run, for every plant (SPEC sec. 5).

:mod:`~musculo.control.feedforward` computes u_f (eq. 13-15) and checks it;
:mod:`~musculo.control.internal_force` chooses the internal force k_e,
``"auto"`` among them. What the controller computes at every sample is
compiled in :mod:`musculo.sim._control_law`. Imports only config and physics.
"""

from .chain_feedforward import (
    BalanceError,
    StiffnessOptimum,
    balance,
    best_internal_force,
    feedforward_tensions,
    stiffness_terms_from_muscles,
)
from .feedforward import feedforward_input, internal_force_feedforward
from .internal_force import InternalForce, auto_internal_force

__all__ = [
    "BalanceError",
    "InternalForce",
    "StiffnessOptimum",
    "auto_internal_force",
    "balance",
    "best_internal_force",
    "feedforward_input",
    "feedforward_tensions",
    "internal_force_feedforward",
    "stiffness_terms_from_muscles",
]
