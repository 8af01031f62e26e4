"""Defaults and bounds of the analyses that the command line shows in its help.

They live here, in the config layer, so that building the command line's
parser loads no numba: a ``musculo run`` decides how to run (compiled, or
uncompiled on a cold cache, :mod:`musculo.cli.first_run`) before anything
compiled is imported. Each analysis takes its own from here.
"""

from __future__ import annotations

__all__ = [
    "AXIS_TOLERANCE",
    "CHAIN_TUNE_BUDGETS",
    "CONNECT_TIMEOUT",
    "FIELD_GRID",
    "MAX_CHART_AXIS",
    "MAX_CONNECT_TIMEOUT",
    "MAX_DELAY_S",
    "STUDY_NAMES",
    "TUNE_MATCHES",
    "TUNE_MIN_BUDGET",
    "TUNE_POPULATION",
]

#: Cells per axis of a map unless told otherwise (``musculo field --grid``, the reproduction's map).
FIELD_GRID = 50
#: The longest delay :func:`~musculo.analysis.stability.delay_margin` searches by default, s.
MAX_DELAY_S = 30.0
#: The most values one chart axis may hold (checked before anything is computed).
MAX_CHART_AXIS = 200
#: The least and most runs a chain tuning may take (``musculo tune`` on a chain model).
CHAIN_TUNE_BUDGETS = (12, 100_000)
#: ``match`` choices of :func:`musculo.tune`: the controller whose own settling time becomes the target.
TUNE_MATCHES = ("feedforward",)
#: Candidates per generation of the tuning's CMA-ES.
TUNE_POPULATION = 16
#: The smallest tuning budget: the first stage's least design (one generation) and the scenario's own gains.
TUNE_MIN_BUDGET = TUNE_POPULATION + 1
#: The named studies of ``musculo sweep --study`` (:data:`musculo.sweep.grid.STUDIES`).
STUDY_NAMES = ("mass-error", "delay", "delay-mass")
#: Largest angle (deg) between the two hinge axes of a chain musculo treats as planar.
AXIS_TOLERANCE = 10.0
#: Seconds allowed, by default, to reach a dask scheduler and hear it answer as one.
CONNECT_TIMEOUT = 10.0
#: The longest connect timeout one may ask for, s.
MAX_CONNECT_TIMEOUT = 3600.0
