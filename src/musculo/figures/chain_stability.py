"""The figure of a chain loop's local stability: its eigenvalues about the unit circle, its dominant modes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .chain import chain_figure, finish_chain_figure

__all__ = ["plot_chain_stability"]


def plot_chain_stability(stability, *, path: str | Path | None = None) -> Figure:
    """Two panels: the eigenvalues with the unit circle; each one's factor per sample against its frequency.

    Parameters
    ----------
    stability : musculo.mujoco.chain_stability.ChainStability
        The analysis.
    path : str or Path, optional
        Where to save the figure (its suffix picks the format).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = chain_figure((10, 4.5))
    plane, rates = fig.subplots(1, 2)
    lam = np.asarray(stability.eigenvalues, dtype=complex)
    t = np.linspace(0.0, 2 * math.pi, 721)
    plane.plot(np.cos(t), np.sin(t), color="0.5", lw=1, label="|lambda| = 1")
    if lam.size:
        outside = np.abs(lam) >= 1.0
        plane.scatter(lam.real[~outside], lam.imag[~outside], s=10, color="C0", label="inside")
        plane.scatter(lam.real[outside], lam.imag[outside], s=18, color="C3", label="outside")
        freq = np.abs(np.angle(lam)) / (2 * math.pi * stability.period)
        rates.scatter(freq, np.abs(lam), s=10, color=np.where(outside, "C3", "C0"))
        for k, mode in enumerate(stability.modes[:4]):
            rates.annotate(
                ", ".join(mode.joints[:2]) or "-",
                (mode.frequency_hz, mode.factor),
                fontsize="x-small",
                xytext=(4, 4 - 10 * k),
                textcoords="offset points",
            )
        low = max(0.0, float(np.abs(lam).min()))
        rates.set_ylim(min(low, 0.98) - 0.01, max(1.01, float(np.abs(lam).max()) + 0.01))
    plane.set_aspect("equal")
    if lam.size:  # the eigenvalues' region, the unit circle's arc through it
        re, im = lam.real, lam.imag
        half = max(re.max() - re.min(), im.max() - im.min(), 1.0 - min(re.min(), 1.0), 0.01) / 2 * 1.15
        cx, cy = (max(re.max(), 1.0) + re.min()) / 2, (im.max() + im.min()) / 2
        plane.set_xlim(cx - half, cx + half)
        plane.set_ylim(cy - half, cy + half)
    else:
        plane.set_xlim(-1.15, 1.15)
        plane.set_ylim(-1.15, 1.15)
    plane.set_xlabel("Re lambda")
    plane.set_ylabel("Im lambda")
    plane.legend(fontsize="small", loc="lower left")
    rates.axhline(1.0, color="0.3", ls="--", lw=1)
    rates.set_xlabel("frequency (Hz)")
    rates.set_ylabel("|lambda| per sample")
    if stability.found:
        verdict = "stable" if stability.stable else "NOT stable"
        title = f"{stability.scenario} on {stability.model}: {verdict}, radius {stability.radius:.6f}"
    else:
        title = f"{stability.scenario} on {stability.model}: no equilibrium"
    fig.suptitle(title)
    return finish_chain_figure(fig, path)
