"""What is run, and running it: the :class:`Plant` value and :func:`simulate` / :func:`simulate_many`.

This layer sits above both plants, the built-in compiled arm
(:mod:`musculo.sim`) and MuJoCo (:mod:`musculo.mujoco`, imported only when
a MuJoCo plant is made).
"""

from .chain import chain_controller, chain_design, chain_stability, simulate_chain
from .plant import KINDS, Plant
from .simulation import simulate, simulate_many

__all__ = [
    "KINDS",
    "Plant",
    "chain_controller",
    "chain_design",
    "chain_stability",
    "simulate",
    "simulate_chain",
    "simulate_many",
]
