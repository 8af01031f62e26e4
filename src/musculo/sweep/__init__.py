"""Robustness sweeps: how large may the parameter errors and the delay be?

:mod:`.grid` (the runs: grids and named studies), :mod:`.results` (the
append-only results file), :mod:`.progress`, :mod:`.runner`
(:func:`run_sweep`). The figures of a sweep are in
:mod:`musculo.figures.sweep`.
"""

from .grid import (
    STUDIES,
    Grid,
    delay_mass_study,
    delay_study,
    expand_grid,
    mass_error_study,
    parse_grid_option,
    study,
)
from .progress import StderrProgress
from .results import read_results
from .runner import run_sweep

__all__ = [
    "STUDIES",
    "Grid",
    "StderrProgress",
    "delay_mass_study",
    "delay_study",
    "expand_grid",
    "mass_error_study",
    "parse_grid_option",
    "read_results",
    "run_sweep",
    "study",
]
