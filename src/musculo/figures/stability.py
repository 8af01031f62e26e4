"""Figures of the local stability analysis: the spectrum near the unit circle, the margin, the chart.

Plain matplotlib ``Figure`` objects, no pyplot, like every figure of musculo.
The data come from :mod:`musculo.analysis.stability`; nothing is computed
here but what is drawn.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ..analysis.stability import DelayMargin, LoopEquilibrium, StabilityChart, StabilityResult
from .saving import write_png

__all__ = ["plot_chart", "plot_equilibrium", "plot_margin", "plot_stability"]


def _save(fig: Figure, path: str | Path | None) -> None:
    if path is not None:
        write_png(fig, path)


def _draw_margin(ax, margin: DelayMargin, delay_s: float | None = None) -> None:
    """The stable windows over the delays searched on ``ax``, and the loop's own delay (s) if given."""
    period = margin.period
    for a, b in margin.windows:
        ax.axvspan(a * period, (b + 1) * period, color="#2f9e44", alpha=0.25, linewidth=0)
    if delay_s is not None:
        ax.axvline(delay_s, color="#e8590c", linewidth=1.5, label=f"T = {delay_s:g} s")
    ax.set_xlim(0.0, margin.searched_s)
    ax.set_yticks([])
    ax.set_xlabel("delay T (s)")
    ax.set_title(margin.summary().split(";")[0], loc="left")
    handles = [Patch(color="#2f9e44", alpha=0.25, label="stable"), *ax.get_legend_handles_labels()[0]]
    ax.legend(handles=handles, loc="upper right", frameon=False)


def plot_margin(margin: DelayMargin, *, path: str | Path | None = None) -> Figure:
    """The delays (s) at which the equilibrium is stable, over the range searched.

    Parameters
    ----------
    margin : DelayMargin
        The delay margin (:class:`musculo.analysis.stability.DelayMargin`, from
        :func:`musculo.analysis.stability.delay_margin`): its stable windows of whole
        control periods, the period (s) and the delay range searched (s).
    path : str or Path, optional
        Where to write the figure: always PNG (120 dpi), whatever the suffix, replaced
        whole (:func:`musculo.files.replacing`); its folder must exist. None: not written.

    Returns
    -------
    matplotlib.figure.Figure
        One axes over the delay T from 0 to ``margin.searched_s`` (s), the stable
        windows shaded green, titled with the margin's summary. Plain matplotlib, no pyplot.
    """
    fig = Figure(figsize=(6.0, 2.4), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    _draw_margin(fig.subplots(), margin)
    _save(fig, path)
    return fig


def plot_equilibrium(eq: LoopEquilibrium, *, path: str | Path | None = None) -> Figure:
    """The tension each muscle holds at the loop's equilibrium (N) beside its demand u_f + u_b.

    Parameters
    ----------
    eq : LoopEquilibrium
        The closed loop's equilibrium (:class:`musculo.analysis.stability.LoopEquilibrium`):
        the ``tensions`` held and the ``demand`` (N) of each muscle, and, when ``found``,
        the posture (rad, drawn in deg) and its offset from x_d (m, drawn in mm); else the
        ``reason`` there is none.
    path : str or Path, optional
        Where to write the figure: always PNG (120 dpi), whatever the suffix, replaced
        whole (:func:`musculo.files.replacing`); its folder must exist. None: not written.

    Returns
    -------
    matplotlib.figure.Figure
        One axes of bars in N, demand (grey) beside tension held (blue) for each muscle,
        titled with where the loop rests or why it does not. Plain matplotlib, no pyplot.
    """
    fig = Figure(figsize=(6.0, 3.6), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    where = np.arange(len(eq.tensions))
    ax.bar(where - 0.2, eq.demand, width=0.4, color="0.7", label="demand u_f + u_b")
    ax.bar(where + 0.2, eq.tensions, width=0.4, color="#1c7ed6", label="held (after the limits)")
    ax.axhline(0.0, color="0.3", linewidth=1.0)
    ax.set_xticks(where, [f"muscle {j + 1}" for j in where])
    ax.set_ylabel("tension (N)")
    if eq.found:
        th = np.degrees(eq.theta).round(2).tolist()
        ax.set_title(f"at rest at theta = {th} deg, {1e3 * eq.error_m:.3g} mm from x_d", loc="left")
    else:
        ax.set_title(f"no equilibrium (last iterate): {eq.reason}"[:90], loc="left")
    ax.legend(loc="upper right", frameon=False)
    _save(fig, path)
    return fig


def plot_stability(result: StabilityResult, *, path: str | Path | None = None) -> Figure:
    """The dominant eigenvalues as decay rate (1/s) against frequency (Hz), and the margin over the delay.

    An eigenvalue lambda of the map over one period Ts is drawn at
    (arg lambda / (2 pi Ts), ``ln|lambda| / Ts``): the continuous-time exponent
    it stands for, so the unit circle is the horizontal line at 0.

    Parameters
    ----------
    result : StabilityResult
        The local stability analysis (:class:`musculo.analysis.stability.StabilityResult`,
        from :func:`musculo.stability`): the dominant eigenvalues of the map over one
        control period Ts (s), their frequencies (Hz), the loop's delay (s) and, if
        computed, its delay margin (None: no margin panel).
    path : str or Path, optional
        Where to write the figure: always PNG (120 dpi), whatever the suffix, replaced
        whole (:func:`musculo.files.replacing`); its folder must exist. None: not written.

    Returns
    -------
    matplotlib.figure.Figure
        The spectrum (decay rate in 1/s against frequency in Hz, each eigenvalue labelled
        with its decay time in s), beside the margin over the delay (s) when
        ``result.margin`` is not None. Without an equilibrium: one empty axes giving the
        reason. Plain matplotlib, no pyplot.
    """
    margin = result.margin
    fig = Figure(figsize=(10.0 if margin is not None else 6.0, 4.2), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2 if margin is not None else 1, squeeze=False)[0]
    ax = axes[0]
    title = f"{result.scenario} / {result.controller}, T = {result.delay_s:g} s"
    if not result.found:
        ax.text(0.5, 0.5, f"no equilibrium:\n{result.reason}", ha="center", va="center", wrap=True)
        ax.set_axis_off()
        ax.set_title(title, loc="left")
        _save(fig, path)
        return fig
    ev = np.asarray(result.eigenvalues)
    rate = np.log(np.abs(ev)) / result.period_s
    ax.axhline(0.0, color="0.3", linewidth=1.0)
    ax.scatter(result.frequencies_hz, rate, color="#1c7ed6", zorder=3)
    ax.scatter(result.frequencies_hz[:1], rate[:1], color="#e8590c", s=70, zorder=4, label="dominant")
    for f, g, lam in zip(result.frequencies_hz, rate, ev, strict=True):
        t = -result.period_s / math.log(abs(lam)) if abs(lam) < 1 else math.inf
        ax.annotate(
            f"{t:.3g} s" if math.isfinite(t) else "grows", (f, g), textcoords="offset points", xytext=(5, 4)
        )
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("ln|lambda| / Ts (1/s): growth above 0, decay below")
    verdict = "stable" if result.stable else "UNSTABLE"
    ax.set_title(f"{title}: {verdict}", loc="left")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", frameon=False)
    if margin is not None:
        _draw_margin(axes[1], margin, result.delay_s)
    _save(fig, path)
    return fig


def _edges(values: np.ndarray) -> np.ndarray:
    if len(values) == 1:
        half = 0.5 * max(abs(values[0]), 1.0)
        return np.array([values[0] - half, values[0] + half])
    mid = 0.5 * (values[1:] + values[:-1])
    return np.concatenate([[2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]])


def plot_chart(chart: StabilityChart, *, path: str | Path | None = None) -> Figure:
    """The stable region with the decay time as colour (log scale), unstable grey, no verdict white.

    Parameters
    ----------
    chart : StabilityChart
        The verdicts over a grid of two swept quantities
        (:class:`musculo.analysis.stability.StabilityChart`, from
        :func:`musculo.analysis.stability.stability_chart`): ``x_key`` and ``y_key``
        name them (their values in their own units), the decay times are in s, and
        ``own`` (None: not marked) is the scenario's own point.
    path : str or Path, optional
        Where to write the figure: always PNG (120 dpi), whatever the suffix, replaced
        whole (:func:`musculo.files.replacing`); its folder must exist. None: not written.

    Returns
    -------
    matplotlib.figure.Figure
        One axes over the two swept quantities, with a colour bar of the decay time in s
        (log scale) and the stability boundary in red. Plain matplotlib, no pyplot.
    """
    fig = Figure(figsize=(7.2, 5.2), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    xe, ye = _edges(chart.x), _edges(chart.y)
    unstable = np.where(chart.found & ~chart.stable, 1.0, np.nan)
    ax.pcolormesh(xe, ye, unstable, cmap="Greys", vmin=0.0, vmax=2.5, shading="flat")
    decay = np.where(chart.stable, chart.decay_time_s, np.nan)
    handles = [Patch(color="0.6", label="unstable")]
    if np.any(np.isfinite(decay)):
        lo, hi = np.nanmin(decay), np.nanmax(decay)
        norm = LogNorm(vmin=lo, vmax=hi if hi > lo else lo * 1.01)
        mesh = ax.pcolormesh(xe, ye, decay, cmap="viridis", norm=norm, shading="flat")
        fig.colorbar(mesh, ax=ax, label="decay time -Ts / ln rho (s)")
    if len(chart.x) > 1 and len(chart.y) > 1:
        ax.contour(
            chart.x, chart.y, chart.stable.astype(float), levels=[0.5], colors="#c92a2a", linewidths=1.5
        )
    if chart.own is not None:
        ax.plot(*chart.own, marker="*", color="#e8590c", markersize=16, markeredgecolor="k", linestyle="none")
        handles.append(ax.lines[-1])
        handles[-1].set_label(f"{chart.scenario} ({chart.own[0]:g}, {chart.own[1]:g})")
    if not chart.found.all():
        handles.append(Patch(facecolor="white", edgecolor="0.5", label="no equilibrium / refused"))
    ax.set_xlabel(chart.x_key)
    ax.set_ylabel(chart.y_key)
    ax.set_title(f"{chart.scenario} / {chart.controller}: local stability (red line: boundary)", loc="left")
    ax.legend(handles=handles, loc="upper right", frameon=True, fontsize="small")
    _save(fig, path)
    return fig
