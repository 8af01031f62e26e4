"""Figures of sweeps: a curve or a heat map of one metric over the swept columns.

Built without pyplot, like every figure of musculo.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from ..errors import ScenarioError
from ..sweep.results import read_results
from .plots import save_figure

__all__ = ["plot_sweep"]


def plot_sweep(
    rows: str | Path | Sequence[Mapping[str, Any]],
    axes: Sequence[str],
    *,
    metric: str = "final_error_m",
    path: str | Path | None = None,
    title: str | None = None,
    by: Sequence[str] = (),
):
    """A curve (one axis) or heat map (two axes) of ``metric`` over the swept columns.

    Errors are drawn in mm on a log scale; diverged or never-settling runs
    (no value) are marked. With one axis, ``by`` names further columns that
    vary: one curve per combination of their values. Returns the matplotlib
    Figure; with ``path`` also saves it (PNG).
    """
    data = read_results(rows) if isinstance(rows, (str, Path)) else list(rows)
    axes = list(axes)
    if not 1 <= len(axes) <= 2:
        raise ScenarioError(f"give one or two swept columns, got {', '.join(axes) or 'none'}", field="plot")
    for a in [*axes, metric]:
        if not data or a not in data[0]:
            raise ScenarioError(f"no column {a!r} in the results", field="plot")
    scale, unit = (1e3, "mm") if metric.endswith("_m") else (1.0, "")
    label = f"{metric} ({unit})" if unit else metric

    def value(row):
        v = row.get(metric)
        return math.nan if v is None else float(v) * scale

    fig = Figure(figsize=(6.4, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    by = [b for b in by if b not in axes]
    if len(axes) == 2 and by:
        raise ScenarioError(f"a heat map shows two columns, but {', '.join(by)} vary too", field="plot")
    if len(axes) == 1:
        curves: dict[str, list] = {}
        for r in data:
            key = ", ".join(f"{b}={json.dumps(r.get(b))}" for b in by)
            curves.setdefault(key, []).append((float(r[axes[0]]), value(r)))
        marked = False
        for key, pts in curves.items():
            pts.sort()
            xs = np.array([p[0] for p in pts])
            ys = np.array([p[1] for p in pts])
            ok = np.isfinite(ys) & (ys > 0)
            (line,) = ax.plot(xs[ok], ys[ok], "o-", label=key or label)
            bad = ~np.isfinite(ys)
            if bad.any():
                top = np.nanmax(ys[ok]) if ok.any() else 1.0
                ax.plot(
                    xs[bad],
                    np.full(bad.sum(), top),
                    "x",
                    color=line.get_color(),
                    ms=9,
                    label=None if marked else "diverged / no value",
                )
                marked = True
        ax.set_yscale("log")
        ax.set_xlabel(axes[0])
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    else:
        xs = sorted({float(r[axes[0]]) for r in data})
        ys = sorted({float(r[axes[1]]) for r in data})
        Z = np.full((len(ys), len(xs)), math.nan)
        for r in data:
            Z[ys.index(float(r[axes[1]])), xs.index(float(r[axes[0]]))] = value(r)
        finite = Z[np.isfinite(Z) & (Z > 0)]
        norm = LogNorm(vmin=finite.min(), vmax=finite.max()) if finite.size else None
        ax.set_facecolor("0.75")  # no value: diverged (or never settled)
        mesh = ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(Z), norm=norm, cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=label)
        ax.set_xlabel(axes[0])
        ax.set_ylabel(axes[1])
        if np.isnan(Z).any():
            ax.text(0.01, 0.01, "grey: diverged / no value", transform=ax.transAxes, fontsize=8)
    if title:
        ax.set_title(title)
    if path is not None:
        save_figure(fig, path, dpi=120)
    return fig


def _edges(centres: Sequence[float]) -> np.ndarray:
    c = np.asarray(centres, dtype=float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])
