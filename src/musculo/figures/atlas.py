"""The atlas figure: success rate against the error rate of the estimates.

Built without pyplot, like every figure of musculo.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..sweep.atlas import SUCCESS_LEVEL
from .saving import write_png

__all__ = ["plot_atlas"]


def plot_atlas(
    summary: Sequence[Mapping[str, Any]], *, path: str | Path | None = None, title: str | None = None
) -> Figure:
    """Success rate (%) over the error rate (%), one curve per controller and delay.

    ``summary`` is :attr:`musculo.sweep.atlas.Atlas.table` (its ``rate``
    lines); the 95 % level that defines the permissible rate is drawn dashed
    and each curve's permissible rate is marked. Returns the Figure; with
    ``path`` also writes it (PNG).

    Parameters
    ----------
    summary : sequence of mapping
        The lines of the atlas's table, each with ``"line"`` (``"rate"`` or
        ``"permissible"``; other lines are ignored), ``"controller"``, ``"delay"`` (s)
        and ``"error_rate"``, and for a ``rate`` line ``"success_rate"``; rates are
        fractions (0.05: 5 %).
    path : str or Path, optional
        Where to write the figure: always PNG (120 dpi), whatever the suffix, replaced
        whole (:func:`musculo.files.replacing`); its folder must exist. None: not written.
    title : str, optional
        Axes title; None: none.

    Returns
    -------
    matplotlib.figure.Figure
        One axes: successful runs (%) against the error rate of every estimate (%),
        one curve per controller (and delay, when there are several). Plain
        matplotlib, no pyplot.
    """
    curves: dict[tuple[str, float], list[tuple[float, float]]] = {}
    permissible = {}
    for line in summary:
        key = (line["controller"], line["delay"])
        if line["line"] == "rate":
            curves.setdefault(key, []).append((100 * line["error_rate"], 100 * line["success_rate"]))
        elif line["line"] == "permissible":
            permissible[key] = line["error_rate"]
    delays = {d for _, d in curves}
    fig = Figure(figsize=(6.4, 4.4), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for (kind, delay), pts in curves.items():
        pts.sort()
        label = kind if len(delays) == 1 else f"{kind}, T = {delay:g} s"
        best = permissible.get((kind, delay))
        label += f" (permissible {100 * best:g} %)" if best is not None else " (none permissible)"
        (line,) = ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=label)
        if best is not None:
            ax.plot([100 * best], [dict(pts)[100 * best]], "s", ms=10, mfc="none", color=line.get_color())
    ax.axhline(100 * SUCCESS_LEVEL, ls="--", color="0.4", lw=1)
    ax.set_xlabel("error rate of every estimate (%)")
    ax.set_ylabel("successful runs (%)")
    ax.set_ylim(-3, 103)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    if path is not None:
        write_png(fig, path)
    return fig
