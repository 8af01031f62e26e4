"""The figure of a run on a chain arm: the end point's distance to the target and the joint angles."""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .plots import save_figure

__all__ = ["plot_chain_run"]


def plot_chain_run(result, *, path: str | Path | None = None) -> Figure:
    """Two panels: the end point's error (mm, the reach tolerance dashed) and each joint's angle (rad).

    Parameters
    ----------
    result : musculo.mujoco.chain_result.ChainResult
        The run.
    path : str or Path, optional
        Where to save the figure (its suffix picks the format).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(7, 6))
    FigureCanvasAgg(fig)
    top, bottom = fig.subplots(2, 1, sharex=True)
    tol = result.metrics()["tolerance_m"]
    top.plot(result.t, 1e3 * result.error(), color="C0")
    top.axhline(1e3 * tol, color="0.5", ls="--", lw=1, label=f"{1e3 * tol:g} mm")
    top.set_ylabel("distance to target (mm)")
    top.set_yscale("log")
    top.legend(loc="upper right")
    top.set_title(f"{result.scenario} / {result.controller} on {result.model}: {result.status.name.lower()}")
    for k, name in enumerate(result.joints):
        line = bottom.plot(result.t, result.z[:, k], lw=1, label=name)[0]
        bottom.axhline(result.zd[k], color=line.get_color(), ls=":", lw=0.8)
    bottom.set_xlabel("t (s)")
    bottom.set_ylabel("joint angle (rad)")
    bottom.legend(fontsize="small", ncol=3, loc="best")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig
