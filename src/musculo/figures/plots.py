"""Figures of simulation results (the paper's Fig. 3-14 and a one-page overview).

Plotting is kept apart from computing: every function here only reads
:class:`~musculo.Result` objects and draws them. Several results are overlaid
(one colour per controller); the target x_d is marked wherever it means
something. The figures are plain :class:`matplotlib.figure.Figure` objects,
built without pyplot, so they need no screen and leave no global state behind;
save them with ``fig.savefig(path)`` or pass ``path=``.

>>> import musculo
>>> from musculo.figures.plots import plot_results
>>> runs = [musculo.simulate("swing-up", c) for c in ("proposed", "feedforward")]
>>> fig = plot_results(runs, kind="position", title="swing-up")
>>> [ax.get_ylabel() for ax in fig.axes]
['x (m)', 'y (m)']
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from ..errors import ParameterError
from ..files import replacing
from .saving import savefig

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

    from ..sim.result import Result

__all__ = [
    "KINDS",
    "plot_results",
    "plot_position",
    "plot_velocity",
    "plot_tension",
    "plot_path",
    "final_loop",
    "result_label",
    "save_figure",
]

#: What :func:`plot_results` can draw.
KINDS = ("all", "position", "velocity", "tension", "path")

# one colour per controller kind, the same in every figure
_COLOURS = {"proposed": "#1f5fa8", "feedforward": "#d9480f", "feedback": "#2b8a3e"}
_EXTRA = ("#7048e8", "#c2255c", "#5c940d", "#1098ad", "#495057")
_TARGET = dict(color="black", linestyle="--", linewidth=1.0)
# above the runs, so a tension held at the limit cannot hide it; dotted, so that tension
# still shows between its dots
_LIMIT = dict(color="#862e9c", linestyle=(0, (1.5, 1.5)), linewidth=1.3, zorder=3.5, alpha=0.8)


def result_label(result: Result) -> str:
    """Legend label of a result: its controller kind, and the plant if not built-in.

    Parameters
    ----------
    result : Result
        The run (:class:`musculo.Result`); its ``controller.kind`` and ``plant`` are read.

    Returns
    -------
    str
        The controller kind (``"proposed"``, say), followed by the plant in parentheses
        (``"proposed (PLANT)"``) when ``result.plant`` is not ``"builtin"``.
    """
    label = result.controller.kind
    if result.plant != "builtin":
        label += f" ({result.plant})"
    return label


def _as_list(results: Result | Iterable[Result]) -> list:
    if hasattr(results, "t") and hasattr(results, "controller"):
        return [results]
    out = list(results)
    if not out:
        raise ParameterError("nothing to plot", field="results")
    return out


def _styles(results: Sequence[Result]) -> list[dict]:
    """Line style of each result: colour by controller, dashes for repeated labels."""
    styles = []
    seen: dict[str, int] = {}
    extra = iter(_EXTRA * 10)
    for r in results:
        label = result_label(r)
        n = seen.get(label, 0)
        seen[label] = n + 1
        if n == 0:
            colour = _COLOURS.get(r.controller.kind) or next(extra)
            if r.plant != "builtin":
                colour = next(extra)
        else:
            colour = next(extra)
            label = f"{label} #{n + 1}"
        styles.append(dict(color=colour, linewidth=1.5, label=label))
    return styles


def _targets(results: Sequence[Result]) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for r in results:
        xd = tuple(r.scenario.task.xd)
        if xd not in out:
            out.append(xd)
    return out


def _new_figure(size: tuple[float, float]) -> Figure:
    fig = Figure(figsize=size, dpi=110, layout="constrained")
    FigureCanvasAgg(fig)  # draw off-screen with Agg, whatever backend pyplot uses
    return fig


def _finish(fig: Figure, title: str | None, handles_from: Axes, ncol: int | None = None) -> None:
    handles, labels = handles_from.get_legend_handles_labels()
    if handles:
        fig.legend(
            handles,
            labels,
            loc="outside lower center",
            ncol=ncol or len(handles),
            frameon=False,
            fontsize="medium",
        )
    if title:
        fig.suptitle(title, fontsize="large", fontweight="bold")


def _time_series(ax: Axes, results, styles, values, component: int) -> None:
    for r, style in zip(results, styles, strict=True):
        ax.plot(r.t, values(r)[:, component], **style)
    ax.grid(True, alpha=0.3)
    ax.margins(x=0)


def _draw_position(axes, results, styles) -> None:
    targets = _targets(results)
    for i, (ax, name) in enumerate(zip(axes, ("x", "y"), strict=False)):
        _time_series(ax, results, styles, lambda r: r.x, i)
        for k, xd in enumerate(targets):
            label = "target $x_d$" if k == 0 else None
            ax.axhline(xd[i], label=label, **_TARGET)
        ax.set_ylabel(f"{name} (m)")


def _draw_velocity(axes, results, styles) -> None:
    for i, (ax, name) in enumerate(zip(axes, ("x", "y"), strict=False)):
        _time_series(ax, results, styles, lambda r: r.dx, i)
        ax.axhline(0.0, color="0.6", linewidth=0.8)
        ax.set_ylabel(rf"$\dot{{{name}}}$ (m/s)")


def _share_at_limit(result: Result, j: int) -> float:
    """Fraction of samples at which tension ``j`` of ``result`` is at its alpha_max (0 without one)."""
    limit = result.controller.alpha_max
    if limit is None:
        return 0.0
    return float(np.mean(result.alpha[:, j] >= limit * (1.0 - 1e-9)))


def _limits(results) -> list[float]:
    return sorted({r.controller.alpha_max for r in results if r.controller.alpha_max is not None})


def _path_lines(ax: Axes, results, styles, *, marker_scale: float = 1.0) -> None:
    for r, style in zip(results, styles, strict=True):
        ax.plot(r.x[:, 0], r.x[:, 1], **style)
        ax.plot(*r.x[-1], marker="o", markersize=5, color=style["color"], linestyle="none", zorder=5)
    starts: list[tuple[float, float]] = []
    for r in results:
        x0 = tuple(r.scenario.task.x0)
        if x0 not in starts:
            starts.append(x0)
    for k, x0 in enumerate(starts):
        ax.plot(
            *x0,
            marker="s",
            markersize=7 * marker_scale,
            markerfacecolor="white",
            markeredgecolor="black",
            linestyle="none",
            label="start $x_0$" if k == 0 else None,
            zorder=4,
        )
    for k, xd in enumerate(_targets(results)):
        ax.plot(
            *xd,
            marker="+",
            markersize=14 * marker_scale,
            markeredgewidth=2.0,
            color="black",
            linestyle="none",
            label="target $x_d$" if k == 0 else None,
            zorder=4,
        )


#: A run "ends near x_d" (and the zoom is sized for it) when it ends closer than this (m).
_NEAR_M = 0.1
#: Smallest half width of the zoom around x_d (m).
_ZOOM_MIN_M = 0.012


def final_loop(result: Result) -> np.ndarray:
    """The end-point samples (k, 2) of a run's final loop into x_d.

    With e(t) = ``|x(t) - x_d|`` and the settling band 0.05 e0 of SPEC sec. 9, the
    final loop starts at the last turning point (local maximum of e) outside
    the band: where the arm last swung back towards x_d from afar (the tip of
    the overshoot). A run that never swings out of the band after passing
    x_d starts at its first pass (the first local minimum of e); one that
    approaches without passing has only its end point.

    Parameters
    ----------
    result : Result
        The run (:class:`musculo.Result`): its end-point path ``result.x`` (n, 2) in m,
        and its task's start ``x0`` and target ``xd`` (m), which set e0 = ``|x0 - x_d|``.

    Returns
    -------
    numpy.ndarray
        The end-point samples (k, 2) in m, the tail of ``result.x`` from the start of
        the final loop to the end of the run; k >= 1 (k = 1: only the last sample).
    """
    xd = np.asarray(result.scenario.task.xd)
    e = np.linalg.norm(result.x - xd, axis=1)
    band = 0.05 * float(np.hypot(*(np.asarray(result.scenario.task.x0) - xd)))
    inner = e[1:-1]
    turns = np.nonzero((inner > e[:-2]) & (inner >= e[2:]) & (inner > band))[0]
    passes = np.nonzero((inner < e[:-2]) & (inner <= e[2:]))[0]
    if turns.size:
        start = turns[-1] + 1
    elif passes.size:
        start = passes[0] + 1
    else:
        start = len(e) - 1
    return result.x[start:]


def _zoom_box(results) -> tuple[np.ndarray, float]:
    """Centre (m) and half width (m) of the square zoom: x_d and every near run's final loop, whole."""
    xd = np.array(results[0].scenario.task.xd)
    pts = [xd[None, :]]
    for r in results:
        if r.diverged or not np.all(np.isfinite(r.x)) or np.hypot(*(r.x[-1] - xd)) >= _NEAR_M:
            continue
        pts.append(final_loop(r))
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    return (lo + hi) / 2, max(_ZOOM_MIN_M, 0.55 * float(np.max(hi - lo)))


def _square_limits(ax: Axes, results, extra=()) -> None:
    """Equal scales on both axes, the data (and ``extra`` points) centred, 8 % margin."""
    pts = [r.x for r in results] + [np.array([r.scenario.task.x0, r.scenario.task.xd]) for r in results]
    if len(extra):
        pts.append(np.asarray(extra, dtype=float))
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    half = 0.54 * max(float(np.max(hi - lo)), 1e-3)
    mid = 0.5 * (lo + hi)
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_aspect("equal", adjustable="box")


def _zoom(ax: Axes, results, styles, xd: np.ndarray, half: float) -> None:
    """An inset of the square ``xd`` +- ``half`` showing how each run ends, in the emptiest corner."""
    (x_lo, x_hi), (y_lo, y_hi) = ax.get_xlim(), ax.get_ylim()
    size = 0.40
    corners = ((0.57, 0.05), (0.05, 0.05), (0.57, 0.57), (0.05, 0.57))
    # the zoom box in axes fractions: the inset must not cover it
    box = (
        (xd[0] - half - x_lo) / (x_hi - x_lo),
        (xd[0] + half - x_lo) / (x_hi - x_lo),
        (xd[1] - half - y_lo) / (y_hi - y_lo),
        (xd[1] + half - y_lo) / (y_hi - y_lo),
    )

    def crowding(corner):
        cx, cy = corner
        count = 0
        for r in results:
            fx = (r.x[::20, 0] - x_lo) / (x_hi - x_lo)
            fy = (r.x[::20, 1] - y_lo) / (y_hi - y_lo)
            count += int(np.sum((fx > cx) & (fx < cx + size) & (fy > cy) & (fy < cy + size)))
        if box[0] < cx + size and box[1] > cx and box[2] < cy + size and box[3] > cy:
            count += 10**6
        return count

    corner = min(corners, key=crowding)
    inset = ax.inset_axes([corner[0], corner[1], size, size])
    _path_lines(inset, results, styles, marker_scale=0.8)
    inset.set_xlim(xd[0] - half, xd[0] + half)
    inset.set_ylim(xd[1] - half, xd[1] + half)
    inset.set_aspect("equal", adjustable="box")
    inset.tick_params(labelsize="x-small")
    for axis in (inset.xaxis, inset.yaxis):
        axis.set_major_locator(MaxNLocator(nbins=4, steps=[1, 2, 5, 10]))
    inset.grid(True, alpha=0.3)
    inset.set_title(f"final approach to $x_d$ ({2e3 * half:.0f} mm wide)", fontsize="x-small")
    ax.indicate_inset_zoom(inset, edgecolor="0.4")


def _draw_path(ax: Axes, results, styles, *, zoom: bool = True) -> None:
    _path_lines(ax, results, styles)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    centre, half = _zoom_box(results)
    _square_limits(ax, results)
    (x_lo, x_hi) = ax.get_xlim()
    # a zoom only helps when the whole final loop is small at the main scale
    if zoom and 2 * half < 0.25 * (x_hi - x_lo):
        _square_limits(ax, results, extra=[centre - half, centre + half])
        _zoom(ax, results, styles, centre, half)


def save_figure(fig: Figure, path: str | Path, **kwargs) -> Path:
    """Save ``fig`` to ``path`` whole or not at all (:func:`musculo.files.replacing`).

    The format comes from ``path``'s suffix (PNG, PDF, SVG), given to
    ``savefig`` explicitly rather than read from the temporary's name; the
    folder is created. Other keyword arguments go to ``savefig``.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure to save.
    path : str or Path
        The file to write; its suffix (``.png``, ``.pdf``, ``.svg``, or any other format
        ``savefig`` knows, case-insensitive) names the format. Its folder is created if
        missing; an existing file is replaced only once the new one is complete.
    **kwargs
        Passed on to ``fig.savefig`` (``dpi=120``, say); not ``format``, which comes from
        the suffix.

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`: the file written.

    Raises
    ------
    ParameterError
        ``path`` has no suffix to name the format (field ``path``).
    """
    out = Path(path)
    fmt = out.suffix.lstrip(".").lower()
    if not fmt:
        raise ParameterError(
            f"needs a suffix naming the format (.png, .pdf, .svg), got {str(out)!r}", field="path"
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    with replacing(out) as tmp:
        savefig(fig, tmp, format=fmt, **kwargs)
    return out


def _save(fig: Figure, path: str | Path | None) -> Figure:
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_position(results, *, title: str | None = None, path: str | Path | None = None) -> Figure:
    """End-point position x(t) and y(t) in m against time in s (paper Fig. 3, 7, 11).

    Parameters
    ----------
    results : Result or iterable of Result
        Runs to overlay (:class:`musculo.Result`), one line per run, coloured by
        controller kind (:func:`result_label` in the legend); the targets x_d are dashed.
    title : str, optional
        Figure title; None: none.
    path : str or Path, optional
        Where to save the figure (:func:`save_figure`: its suffix names the format, its
        folder is created); None: not written.

    Returns
    -------
    matplotlib.figure.Figure
        Two panels sharing the time axis (s): x and y of the end point (m). Plain
        matplotlib, no pyplot.

    Raises
    ------
    ParameterError
        ``results`` is empty (field ``results``), or ``path`` has no suffix (field ``path``).
    """
    return _two_panels(_draw_position, results, title, path)


def plot_velocity(results, *, title: str | None = None, path: str | Path | None = None) -> Figure:
    """End-point velocity components in m/s against time in s (paper Fig. 4, 8, 12).

    Parameters
    ----------
    results : Result or iterable of Result
        Runs to overlay (:class:`musculo.Result`), one line per run, coloured by
        controller kind (:func:`result_label` in the legend).
    title : str, optional
        Figure title; None: none.
    path : str or Path, optional
        Where to save the figure (:func:`save_figure`: its suffix names the format, its
        folder is created); None: not written.

    Returns
    -------
    matplotlib.figure.Figure
        Two panels sharing the time axis (s): the x and y components of the end-point
        velocity (m/s), with the zero line. Plain matplotlib, no pyplot.

    Raises
    ------
    ParameterError
        ``results`` is empty (field ``results``), or ``path`` has no suffix (field ``path``).
    """
    return _two_panels(_draw_velocity, results, title, path)


def _two_panels(draw, results, title, path) -> Figure:
    """A figure of two time panels (x and y components) filled by ``draw``."""
    results = _as_list(results)
    fig = _new_figure((7.5, 5.2))
    axes = fig.subplots(2, 1, sharex=True)
    draw(axes, results, _styles(results))
    axes[-1].set_xlabel("time (s)")
    _finish(fig, title, axes[0])
    return _save(fig, path)


def plot_tension(results, *, title: str | None = None, path: str | Path | None = None) -> Figure:
    """The muscle tensions alpha_j in N against time in s, one panel per muscle (Fig. 5, 9, 13).

    An output limit alpha_max of any of the runs is drawn as a dotted line
    above the runs' lines (a tension held there shows between its dots), and
    a last panel shows each run's scale v(t) of eq. 18 (1: not limiting).
    Where several runs hold the same tension (at alpha_max), the first is
    drawn narrowest and on top.

    Parameters
    ----------
    results : Result or iterable of Result
        Runs to overlay (:class:`musculo.Result`), one line per run and muscle; the
        muscle names come from the first run.
    title : str, optional
        Figure title; None: none.
    path : str or Path, optional
        Where to save the figure (:func:`save_figure`: its suffix names the format, its
        folder is created); None: not written.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per muscle (tension in N against time in s, two columns, one shared
        tension scale), and below them the panel of v (dimensionless) when any run has
        an ``alpha_max``. Plain matplotlib, no pyplot.

    Raises
    ------
    ParameterError
        ``results`` is empty (field ``results``), or ``path`` has no suffix (field ``path``).
    """
    results = _as_list(results)
    styles = _styles(results)
    n = max(r.alpha.shape[1] for r in results)
    cols = 2
    rows = (n + cols - 1) // cols
    limits = _limits(results)
    show_v = bool(limits)
    fig = _new_figure((9.0, 2.0 + 1.9 * rows + (1.5 if show_v else 0.0)))
    grid = fig.add_gridspec(rows + show_v, cols, height_ratios=[1.0] * rows + [0.75] * show_v)
    first = fig.add_subplot(grid[0, 0])
    axes = np.empty((rows, cols), dtype=object)
    for k in range(rows * cols):
        axes.flat[k] = (
            first if k == 0 else fig.add_subplot(grid[k // cols, k % cols], sharex=first, sharey=first)
        )
    for ax in axes.flat:
        ax.label_outer()
    names = results[0].muscle_names
    for j, ax in enumerate(axes.flat):
        if j >= n:
            ax.set_visible(False)
            continue
        for i, (r, style) in enumerate(zip(results, styles, strict=True)):
            if j < r.alpha.shape[1]:
                # tensions often coincide (both at alpha_max): later runs wider and below
                wide = {**style, "linewidth": style["linewidth"] + 1.2 * i, "zorder": 2.5 - 0.1 * i}
                ax.plot(r.t, r.alpha[:, j], **wide)
        for k, limit in enumerate(limits):
            ax.axhline(limit, label=r"limit $\alpha_{max}$" if k == 0 else None, **_LIMIT)
        # lines held at the limit lie on one another: say in words who is there
        held = [
            f"{style['label']} {100 * share:.0f} %"
            for r, style in zip(results, styles, strict=True)
            if j < r.alpha.shape[1] and (share := _share_at_limit(r, j)) >= 0.01
        ]
        if held:
            ax.annotate(
                r"at $\alpha_{max}$: " + ", ".join(held),
                xy=(0.99, limits[0]),
                xycoords=ax.get_yaxis_transform(),
                xytext=(0, -4),
                textcoords="offset points",
                ha="right",
                va="top",
                fontsize="small",
                color=_LIMIT["color"],
            )
        name = names[j].replace("_", " ") if j < len(names) else ""
        ax.set_title(rf"$\alpha_{{{j + 1}}}$  {name}", fontsize="medium", loc="left")
        ax.grid(True, alpha=0.3)
        ax.margins(x=0)
        if j % cols == 0:
            ax.set_ylabel("tension (N)")
    if show_v:
        vax = fig.add_subplot(grid[rows, :], sharex=first)
        for i, (r, style) in enumerate(zip(results, styles, strict=True)):
            wide = {**style, "linewidth": style["linewidth"] + 1.2 * i, "zorder": 2.5 - 0.1 * i}
            vax.plot(r.t, r.v, **{**wide, "label": None})
        vax.axhline(1.0, color="0.6", linewidth=0.8, zorder=1)
        lowest = min(float(np.min(r.v)) for r in results)
        vax.set_ylim(min(0.9, lowest - 0.05 * (1.0 - lowest)), 1.02)
        vax.set_title("scale $v$ (eq. 18): 1 = not limiting", fontsize="medium", loc="left")
        vax.set_ylabel("v")
        vax.grid(True, alpha=0.3)
        vax.margins(x=0)
        for ax in axes[-1]:
            ax.tick_params(labelbottom=False)
            ax.set_xlabel("")
        vax.set_xlabel("time (s)")
    else:
        for ax in axes[-1]:
            ax.set_xlabel("time (s)")
        # the bottom-right panel may be hidden: label the last visible one of each column
        for c in range(cols):
            visible = [ax for ax in axes[:, c] if ax.get_visible()]
            if visible:
                visible[-1].set_xlabel("time (s)")
                visible[-1].tick_params(labelbottom=True)
    lo = min(float(np.min(r.alpha)) for r in results)
    hi = max([float(np.max(r.alpha)) for r in results] + limits)
    pad = 0.08 * max(hi - lo, 1.0)
    axes.flat[0].set_ylim(max(0.0, lo - pad) if lo >= 0.0 else lo - pad, hi + pad)
    _finish(fig, title, axes.flat[0])
    return _save(fig, path)


def plot_path(results, *, title: str | None = None, path: str | Path | None = None) -> Figure:
    """The end-point path in the x-y plane, in m (paper Fig. 6, 10, 14).

    The start x0 is a square, the target x_d a cross, each run's final
    position a dot.

    Parameters
    ----------
    results : Result or iterable of Result
        Runs to overlay (:class:`musculo.Result`), one path per run, coloured by
        controller kind (:func:`result_label` in the legend).
    title : str, optional
        Figure title; None: none.
    path : str or Path, optional
        Where to save the figure (:func:`save_figure`: its suffix names the format, its
        folder is created); None: not written.

    Returns
    -------
    matplotlib.figure.Figure
        One square axes, x and y in m on equal scales; when the final loops into x_d
        (:func:`final_loop`) are small at that scale, an inset zooms on them (its width
        in mm in its title). Plain matplotlib, no pyplot.

    Raises
    ------
    ParameterError
        ``results`` is empty (field ``results``), or ``path`` has no suffix (field ``path``).
    """
    results = _as_list(results)
    styles = _styles(results)
    fig = _new_figure((6.4, 6.0))
    ax = fig.subplots()
    _draw_path(ax, results, styles)
    _finish(fig, title, ax, ncol=min(4, len(results) + 2))
    return _save(fig, path)


def _plot_all(results, title, path) -> Figure:
    results = _as_list(results)
    styles = _styles(results)
    fig = _new_figure((13.0, 9.0))
    grid = fig.add_gridspec(3, 3, width_ratios=(1.0, 1.0, 1.1), height_ratios=(1.0, 1.0, 1.15))
    pos = [fig.add_subplot(grid[0, 0])]
    pos.append(fig.add_subplot(grid[0, 1], sharex=pos[0]))
    vel = [fig.add_subplot(grid[1, 0], sharex=pos[0]), fig.add_subplot(grid[1, 1], sharex=pos[0])]
    _draw_position(pos, results, styles)
    _draw_velocity(vel, results, styles)
    for ax in (*pos, *vel):
        ax.set_xlabel("time (s)")
    pax = fig.add_subplot(grid[0:2, 2])
    _draw_path(pax, results, styles, zoom=False)
    pax.set_title("end-point path", fontsize="medium")

    # tensions in one panel: colour per muscle, line style per run
    tax = fig.add_subplot(grid[2, :])
    dashes = ("-", "--", ":", "-.")
    n = max(r.alpha.shape[1] for r in results)
    names = results[0].muscle_names
    handles = []
    for j in range(n):
        colour = f"C{j % 10}"
        for i, r in enumerate(results):
            if j < r.alpha.shape[1]:
                tax.plot(r.t, r.alpha[:, j], color=colour, linestyle=dashes[i % 4], linewidth=1.2)
        name = names[j].replace("_", " ") if j < len(names) else ""
        handles.append(Line2D([], [], color=colour, linewidth=2.0, label=rf"$\alpha_{{{j + 1}}}$ {name}"))
    if len(results) > 1:
        for i, s in enumerate(styles):
            handles.append(Line2D([], [], color="0.3", linestyle=dashes[i % 4], label=s["label"]))
    for limit in _limits(results):
        tax.axhline(limit, **_LIMIT)
    if _limits(results):
        handles.append(Line2D([], [], label=r"limit $\alpha_{max}$", **_LIMIT))
    tax.set_ylabel("tension (N)")
    tax.set_xlabel("time (s)")
    tax.grid(True, alpha=0.3)
    tax.margins(x=0)
    tax.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize="small", frameon=False
    )
    _finish(fig, title, pax, ncol=min(5, len(results) + 2))
    return _save(fig, path)


def plot_results(
    results: Result | Iterable[Result],
    *,
    kind: str = "all",
    path: str | Path | None = None,
    title: str | None = None,
) -> Figure:
    """Overlay one or more results in one figure.

    Parameters
    ----------
    results : Result or iterable of Result
        The runs, labelled by controller kind (and plant when not built-in).
    kind : {"all", "position", "velocity", "tension", "path"}
        ``"all"``: a one-page overview (position, velocity, tensions, path);
        the others: the corresponding figure of the paper
        (:func:`plot_position`, :func:`plot_velocity`, :func:`plot_tension`,
        :func:`plot_path`).
    path : str or Path, optional
        Save the figure there (PNG, PDF, SVG from the suffix).
    title : str, optional
        Figure title; default: the scenario's name and description.

    Returns
    -------
    matplotlib.figure.Figure
        The figure of ``kind`` (plain matplotlib, no pyplot).

    Raises
    ------
    ParameterError
        ``kind`` is not one of ``KINDS`` (field ``kind``), ``results`` is empty (field
        ``results``), or ``path`` has no suffix (field ``path``).
    """
    results = _as_list(results)
    if kind not in KINDS:
        raise ParameterError(f"must be one of {', '.join(KINDS)}, got {kind!r}", field="kind")
    if title is None:
        sc = results[0].scenario
        title = sc.name + (f"\n{sc.description}" if sc.description else "")
    if kind == "all":
        return _plot_all(results, title, path)
    draw = {
        "position": plot_position,
        "velocity": plot_velocity,
        "tension": plot_tension,
        "path": plot_path,
    }[kind]
    return draw(results, title=title, path=path)
