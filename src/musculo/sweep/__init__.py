"""Robustness sweeps: how large may the parameter errors and the delay be?

:mod:`.grid` (the runs: grids and named studies), :mod:`.results` (the
results file: CSV, JSON lines or Parquet parts), :mod:`.progress`,
:mod:`.runner` (:func:`run_sweep`), :mod:`.atlas` (:func:`run_atlas`: the
permissible estimation errors from random draws) and :mod:`.cluster`
(chunks on a dask.distributed cluster). The figures are in
:mod:`musculo.figures.sweep` and :mod:`musculo.figures.atlas`.
"""

from .atlas import Atlas, run_atlas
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
    "Atlas",
    "Grid",
    "StderrProgress",
    "delay_mass_study",
    "delay_study",
    "expand_grid",
    "mass_error_study",
    "parse_grid_option",
    "read_results",
    "run_atlas",
    "run_sweep",
    "study",
]
