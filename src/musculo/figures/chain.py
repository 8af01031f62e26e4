"""The figures of a chain arm: a run, the feed-forward's field and its maps, an atlas, a tuning."""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .plots import save_figure

__all__ = [
    "plot_chain_atlas",
    "plot_chain_field",
    "plot_chain_field_map",
    "plot_chain_run",
    "plot_chain_tuning",
]


def chain_figure(size: tuple[float, float]) -> Figure:
    """A figure of ``size`` inches drawn off-screen with Agg (the chain figures' own: tight layout).

    Parameters
    ----------
    size : (float, float)
        Width and height, inches.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    return fig


def finish_chain_figure(fig: Figure, path: str | Path | None) -> Figure:
    """Lay ``fig`` out tightly and save it to ``path`` if one is given.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        A figure of :func:`chain_figure`, drawn.
    path : str or Path, optional
        Where to save it (its suffix picks the format); None: not saved.

    Returns
    -------
    matplotlib.figure.Figure
        ``fig``.
    """
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig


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
    fig = chain_figure((7, 6))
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
    return finish_chain_figure(fig, path)


def plot_chain_field(field, *, path: str | Path | None = None) -> Figure:
    """The eigenvalues of the feed-forward's stiffness at the target and where it rests (N m/rad).

    Parameters
    ----------
    field : musculo.mujoco.chain_field.ChainField
        The feed-forward's field.
    path : str or Path, optional
        Where to save the figure (its suffix picks the format).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = chain_figure((7, 4))
    ax = fig.subplots()
    n = len(field.eigenvalues)
    ax.bar(
        [k - 0.2 for k in range(n)], field.eigenvalues, width=0.4, label="at the rest posture (true masses)"
    )
    ax.axhline(field.design.lam_min, color="C1", ls="--", lw=1, label="smallest at the target (as designed)")
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_xlabel("eigenvalue, smallest first")
    ax.set_ylabel("stiffness (N m/rad)")
    ax.set_title(f"{field.scenario} on {field.model}: weakest along {', '.join(field.weak_joints) or '-'}")
    ax.legend(fontsize="small")
    return finish_chain_figure(fig, path)


def plot_chain_field_map(fmap, *, path: str | Path | None = None) -> Figure:
    """The smallest stiffness eigenvalue over two joints' target angles (N m/rad); refused targets blank.

    Parameters
    ----------
    fmap : musculo.mujoco.chain_map.ChainFieldMap
        The map.
    path : str or Path, optional
        Where to save the figure (its suffix picks the format).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import numpy as np

    fig = chain_figure((6, 5))
    ax = fig.subplots()
    values = np.ma.masked_invalid(fmap.lam_min.T)
    mesh = ax.pcolormesh(fmap.a, fmap.b, values, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label="smallest stiffness eigenvalue (N m/rad)")
    unstable = ~fmap.stable.T & np.isfinite(fmap.lam_min.T)
    if unstable.any():
        aa, bb = np.meshgrid(fmap.a, fmap.b)
        ax.scatter(aa[unstable], bb[unstable], marker="x", color="red", label="not stable at rest")
        ax.legend(fontsize="small")
    unit = "m from the target" if fmap.plane else "rad"
    ax.set_xlabel(f"{fmap.joints[0]} ({unit})")
    ax.set_ylabel(f"{fmap.joints[1]} ({unit})")
    ax.set_title(f"{fmap.scenario} on {fmap.model}")
    return finish_chain_figure(fig, path)


def plot_chain_atlas(atlas, *, path: str | Path | None = None) -> Figure:
    """The share of runs that hold against the error rate, one line per controller and delay.

    Parameters
    ----------
    atlas : musculo.sweep.chain_atlas.ChainAtlas
        The atlas.
    path : str or Path, optional
        Where to save the figure (its suffix picks the format).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = chain_figure((6, 4))
    ax = fig.subplots()
    for key in atlas.lines:
        ax.plot(atlas.rates, [100 * h for h in atlas.held[key]], marker="o", label=atlas.label(*key))
    ax.set_xlabel("error rate r (every body's mass and centre of mass within 1 ± r)")
    ax.set_ylabel(f"runs within {1e3 * atlas.tolerance:g} mm (%)")
    ax.set_ylim(-5, 105)
    ax.legend()
    ax.set_title(f"{atlas.scenario} on {atlas.model}")
    return finish_chain_figure(fig, path)


def plot_chain_tuning(tuning, *, path: str | Path | None = None) -> Figure:
    """The gains a chain tuning found, as three bars on a log scale.

    Parameters
    ----------
    tuning : musculo.analysis.chain_tune.ChainTuning
        The tuning.
    path : str or Path, optional
        Where to save the figure (its suffix picks the format).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = chain_figure((5, 3.5))
    ax = fig.subplots()
    ax.bar(["Kp", "Kv", "Ki"], [tuning.kp, tuning.kv, tuning.ki])
    ax.set_yscale("log")
    ax.set_title(tuning.summary().split(":")[0])
    return finish_chain_figure(fig, path)
