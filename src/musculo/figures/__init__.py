"""Figures: the paper's plots of results, animations, sweep plots (all without pyplot)."""
