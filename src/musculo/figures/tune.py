"""The tuned response beside the paper's: distance to x_d and largest tension over time.

:func:`plot_tuned` overlays runs of one motion (the paper's gains, tuned
gains, the feed-forward controller) in two panels: the end point's distance
to the target with the 5 % band and each run's settling time, and the
largest of the muscle tensions at each sample. Plain matplotlib ``Figure``,
no pyplot.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..errors import ParameterError
from ..files import replacing
from .plots import save_figure
from .saving import savefig

if TYPE_CHECKING:  # pragma: no cover
    from ..analysis.tune import Tuning
    from ..sim.result import Result

__all__ = ["plot_search", "plot_tuned"]

_COLOURS = ("#1f5fa8", "#2b8a3e", "#d9480f", "#7048e8", "#c2255c")


def plot_tuned(
    results: Sequence[Result],
    labels: Sequence[str],
    *,
    horizon: float | None = 4.0,
    title: str | None = None,
    path: str | Path | None = None,
) -> Figure:
    """Distance to x_d (m) and the largest tension (N) against time (s), one line per run.

    Parameters
    ----------
    results : sequence of Result
        Runs of the same motion (same x0 and x_d).
    labels : sequence of str
        Legend label of each run.
    horizon : float, optional
        Time shown, s (default the first 4 s; ``None``: the whole run).
    title : str, optional
        Figure title; None: none.
    path : str or Path, optional
        Where to save the figure (written to a temporary name, then renamed): its
        suffix names the format (PNG without one), its folder is created; None: not
        written.

    Returns
    -------
    matplotlib.figure.Figure
        Two panels sharing the time axis (s): the distance ``|x - x_d|`` (m) with the 5 %
        band and each run's settling time dotted, and the largest tension (N). At most
        20 runs are drawn. Plain matplotlib, no pyplot.

    Raises
    ------
    ParameterError
        No results, or not one label per result (field ``labels``).
    """
    results = list(results)
    if not results or len(labels) != len(results):
        raise ParameterError("give one label per result, and at least one result", field="labels")
    task = results[0].scenario.task
    e0 = float(np.hypot(*np.subtract(task.xd, task.x0)))
    fig = Figure(figsize=(7.5, 5.4), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    err_ax, force_ax = fig.subplots(2, 1, sharex=True)
    for r, label, colour in zip(results, labels, _COLOURS * 4, strict=False):
        error = np.linalg.norm(r.x - np.asarray(task.xd), axis=1)
        err_ax.plot(r.t, error, color=colour, linewidth=1.5, label=label)
        force_ax.plot(r.t, r.alpha.max(axis=1), color=colour, linewidth=1.5)
        ts = r.metrics()["settling_time_s"]
        if ts is not None:
            err_ax.axvline(ts, color=colour, linestyle=":", linewidth=1.2)
    err_ax.axhline(0.05 * e0, color="black", linestyle="--", linewidth=1.0, label="5 % band")
    err_ax.set_ylabel(r"$|x - x_d|$ (m)")
    err_ax.set_ylim(bottom=0.0)
    force_ax.set_ylabel(r"max$_j\ \alpha_j$ (N)")
    force_ax.set_ylim(bottom=0.0)
    force_ax.set_xlabel("time (s)")
    for ax in (err_ax, force_ax):
        ax.grid(True, alpha=0.3)
        ax.margins(x=0)
        if horizon is not None:
            ax.set_xlim(0.0, horizon)
    handles, names = err_ax.get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=len(handles), frameon=False)
    if title:
        fig.suptitle(title, fontsize="large", fontweight="bold")
    if path is not None:
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        with replacing(out) as tmp:
            savefig(fig, tmp, format=out.suffix.lstrip(".") or "png")
    return fig


def plot_search(tuning: Tuning, *, path: str | Path | None = None, title: str | None = None) -> Figure:
    """The search of a :class:`~musculo.analysis.tune.Tuning`: each run's settling time (s) in order.

    A run that never settled (or diverged) is a cross at the top; the dashed
    line is the target settling time, the ring the gains chosen. Empty when
    the tuning carries no history (one read back from ``tuning.json``).

    Parameters
    ----------
    tuning : Tuning
        The outcome of :func:`musculo.tune` (:class:`musculo.analysis.tune.Tuning`): the
        ``history`` of its runs (settling time in s, None: did not settle), the target
        settling time ``target_s`` and that of the gains chosen, ``settling_time_s`` (s).
    path : str or Path, optional
        Where to save the figure (:func:`~musculo.figures.plots.save_figure`: its suffix
        names the format, its folder is created); None: not written.
    title : str, optional
        Axes title; None: none.

    Returns
    -------
    matplotlib.figure.Figure
        One axes: the 5 % settling time (s) of each run against its number in the
        search. Plain matplotlib, no pyplot.

    Raises
    ------
    ParameterError
        ``path`` has no suffix (field ``path``).
    """
    fig = Figure(figsize=(7.0, 3.6), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    times = [h.get("settling_time_s") for h in tuning.history]
    settled = [(i + 1, ts) for i, ts in enumerate(times) if ts is not None]
    if settled:
        ax.plot(*zip(*settled, strict=True), "o", color=_COLOURS[0], markersize=3, label="run")
    top = max([ts for _, ts in settled] + [tuning.target_s, tuning.settling_time_s or 0.0]) * 1.1
    never = [i + 1 for i, ts in enumerate(times) if ts is None]
    if never:
        ax.plot(never, [top] * len(never), "x", color=_COLOURS[2], markersize=4, label="did not settle")
    ax.axhline(tuning.target_s, color="black", linestyle="--", linewidth=1.0, label="target")
    if tuning.settling_time_s is not None:
        ax.axhline(tuning.settling_time_s, color=_COLOURS[1], linewidth=1.0, label="chosen")
    ax.set_xlabel("run of the search")
    ax.set_ylabel("5 % settling time (s)")
    ax.set_ylim(0.0, top * 1.05)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", frameon=False, fontsize="small")
    if title:
        ax.set_title(title, loc="left")
    if path is not None:
        save_figure(fig, path)
    return fig
