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

__all__ = ["axis_label", "metric_label", "plot_sweep"]

#: Swept columns: what they are, and their unit (values are SI).
COLUMN_LABELS = {
    "controller.delay": ("delay T", "s"),
    "controller.gamma": ("internal force gamma", "N"),
    "controller.alpha_max": ("tension limit alpha_max", "N"),
    "controller.kp": ("K_p", "N/m"),
    "controller.kv": ("K_v", "N s/m"),
    "controller.ki": ("K_i", "N/(m s)"),
    "task.duration": ("duration", "s"),
    "sim.control_period": ("control period", "s"),
    "sim.substeps": ("substeps per control period", ""),
    "sim.max_speed": ("speed limit", "rad/s"),
    "arm.viscosity": ("joint viscosity", "N m s/rad"),
    "arm.gravity": ("gravity", "m/s^2"),
    "mass_ratio": ("estimated masses / true masses", ""),
    "mass1_ratio": ("estimated mass of link 1 / true mass", ""),
    "mass2_ratio": ("estimated mass of link 2 / true mass", ""),
}
#: Metrics: what they are, the unit they are drawn in, and the factor from SI to it.
METRIC_LABELS = {
    "final_error_m": ("final error", "mm", 1e3),
    "steady_state_error_m": ("steady-state error", "mm", 1e3),
    "overshoot_m": ("overshoot", "mm", 1e3),
    "settling_time_s": ("5 % settling time", "s", 1.0),
    "settling_time_own_s": ("settling time to its own end", "s", 1.0),
    "peak_force_N": ("peak tension", "N", 1.0),
    "mean_force_N": ("mean tension", "N", 1.0),
    "end_speed_m_s": ("end speed", "mm/s", 1e3),
}


def axis_label(column: str) -> str:
    """The axis label of a swept column, with its unit: ``"delay T (s)"``.

    Parameters
    ----------
    column : str
        A swept column of the results: ``"controller.delay"``, ``"mass_ratio"``, ...

    Returns
    -------
    str
        Its words and, in parentheses, the unit of its (SI) values, from ``COLUMN_LABELS``;
        a dimensionless column has no unit, an unknown one is its own label.

    Examples
    --------
    >>> axis_label("controller.delay"), axis_label("mass1_ratio"), axis_label("arm.mass[0]")
    ('delay T (s)', 'estimated mass of link 1 / true mass', 'arm.mass[0]')
    """
    words, unit = COLUMN_LABELS.get(column, (column, ""))
    return f"{words} ({unit})" if unit else words


def metric_label(metric: str) -> tuple[str, float]:
    """The axis label of a metric with the unit it is drawn in, and the factor from SI to that unit.

    Parameters
    ----------
    metric : str
        A metric column of the results (SI values): ``"final_error_m"``, ...

    Returns
    -------
    label : str
        Its words and, in parentheses, the unit it is drawn in, from ``METRIC_LABELS``
        (``"final error (mm)"``); an unknown metric is its own label.
    scale : float
        The factor from its SI value to the unit drawn (1000.0 from m to mm; 1.0 for an
        unknown metric).

    Examples
    --------
    >>> metric_label("final_error_m")
    ('final error (mm)', 1000.0)
    """
    words, unit, scale = METRIC_LABELS.get(metric, (metric, "", 1.0))
    return (f"{words} ({unit})" if unit else words), scale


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

    Axes are labelled with their units (:func:`axis_label`, :func:`metric_label`);
    errors are drawn in mm on a log scale; diverged or never-settling runs
    (no value) are marked, and so are runs still moving at the end
    (``at_rest`` false: their final error is one moment of a swing), hollow
    on a curve, ringed on a heat map. With one axis, ``by`` names further
    columns that vary: one curve per combination of their values. Returns
    the matplotlib Figure; with ``path`` also saves it (PNG).

    Parameters
    ----------
    rows : str, Path or sequence of mapping
        A results file (read with :func:`musculo.sweep.read_results`) or the rows
        themselves, one mapping of column name to value per run; the first row must
        hold every column of ``axes`` and ``metric``.
    axes : sequence of str
        One swept column (a curve over it) or two (a heat map, the first along x);
        their values must convert to float.
    metric : str, default "final_error_m"
        The column drawn, in SI units, shown in the unit of :func:`metric_label`
        (errors in mm); a missing value (None: diverged or never settled) is marked.
    path : str or Path, optional
        Where to save the figure (:func:`~musculo.figures.plots.save_figure`, 120 dpi:
        its suffix names the format, its folder is created); None: not written.
    title : str, optional
        Axes title; None: none.
    by : sequence of str, default ()
        With one axis, further columns to split the runs by: one curve per combination
        of their values, labelled ``column=value``; columns also in ``axes`` are ignored.

    Returns
    -------
    matplotlib.figure.Figure
        One axes: the curves on a log scale, or the heat map (log colour scale, grey
        where there is no value) with its colour bar. Plain matplotlib, no pyplot.

    Raises
    ------
    ScenarioError
        Field ``plot``: not one or two ``axes``, no rows, a column of ``axes`` or
        ``metric`` not in the results, or ``by`` given for a heat map.
    ResultsFileError
        ``rows`` names a file that does not exist or cannot be read
        (:func:`musculo.sweep.read_results`).
    ParameterError
        ``path`` has no suffix (field ``path``).
    """
    data = read_results(rows) if isinstance(rows, (str, Path)) else list(rows)
    axes = list(axes)
    if not 1 <= len(axes) <= 2:
        raise ScenarioError(f"give one or two swept columns, got {', '.join(axes) or 'none'}", field="plot")
    for a in [*axes, metric]:
        if not data or a not in data[0]:
            raise ScenarioError(f"no column {a!r} in the results", field="plot")
    label, scale = metric_label(metric)

    def value(row):
        v = row.get(metric)
        return math.nan if v is None else float(v) * scale

    def moving(row) -> bool:  # at_rest is False, not missing (a diverged run has no value at all)
        return row.get("at_rest") is False or row.get("at_rest") == "False"

    moving_label = "still moving at the end"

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
            curves.setdefault(key, []).append((float(r[axes[0]]), value(r), moving(r)))
        marked = ringed = False
        for key, pts in curves.items():
            pts.sort()
            xs = np.array([p[0] for p in pts])
            ys = np.array([p[1] for p in pts])
            still = np.array([p[2] for p in pts], dtype=bool)
            ok = np.isfinite(ys) & (ys > 0)
            (line,) = ax.plot(xs[ok], ys[ok], "o-", label=key or label)
            if (ok & still).any():
                ax.plot(
                    xs[ok & still],
                    ys[ok & still],
                    "o",
                    ms=10,
                    mfc="white",
                    mec=line.get_color(),
                    mew=1.5,
                    label=None if ringed else moving_label,
                    gid="moving",
                )
                ringed = True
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
        ax.set_xlabel(axis_label(axes[0]))
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    else:
        xs = sorted({float(r[axes[0]]) for r in data})
        ys = sorted({float(r[axes[1]]) for r in data})
        Z = np.full((len(ys), len(xs)), math.nan)
        still = []
        for r in data:
            Z[ys.index(float(r[axes[1]])), xs.index(float(r[axes[0]]))] = value(r)
            if moving(r):
                still.append((float(r[axes[0]]), float(r[axes[1]])))
        finite = Z[np.isfinite(Z) & (Z > 0)]
        norm = LogNorm(vmin=finite.min(), vmax=finite.max()) if finite.size else None
        ax.set_facecolor("0.75")  # no value: diverged (or never settled)
        mesh = ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(Z), norm=norm, cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=label)
        if still:
            sx, sy = np.array(still).T
            ax.plot(
                sx,
                sy,
                "o",
                ms=6,
                mfc="none",
                mec="white",
                mew=1.2,
                ls="none",
                label=moving_label,
                gid="moving",
            )
            ax.legend(loc="upper right", fontsize=8)
        ax.set_xlabel(axis_label(axes[0]))
        ax.set_ylabel(axis_label(axes[1]))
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
