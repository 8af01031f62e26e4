"""Analyses built on many runs: gain tuning, equilibrium maps."""
