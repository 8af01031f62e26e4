"""Figures of the feed-forward field: workspace maps, the gamma map, the basin, the erratum.

Plain matplotlib ``Figure`` objects, no pyplot, like every figure of musculo.
The data come from :mod:`musculo.analysis.field`; nothing is computed here
but what is drawn.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Circle, PathPatch
from matplotlib.path import Path as MplPath

from ..analysis.field import BasinMap, FieldMap, GammaMap
from .saving import write_png

__all__ = ["ErratumPanel", "plot_basin", "plot_erratum", "plot_field", "plot_gamma"]


def _save(fig: Figure, path: str | Path | None) -> None:
    if path is not None:
        with rc_context({"hatch.linewidth": 1.2}):
            write_png(fig, path)


def _edges(centres: np.ndarray) -> np.ndarray:
    step = centres[1] - centres[0]
    return np.concatenate([centres - 0.5 * step, [centres[-1] + 0.5 * step]])


def _hatch_cells(ax, centres_x, centres_y, mask, *, hatch="////", color="0.15", label=None):
    """Hatch the cells where ``mask`` (rows y, cols x) is set.

    The cells are one compound path, hatched once: a collection of a patch per
    cell hatches each on its own, a thousand times over on a fine map.
    """
    dx = centres_x[1] - centres_x[0]
    dy = centres_y[1] - centres_y[0]
    iy, ix = np.nonzero(mask)
    if not ix.size:
        return
    x0 = np.asarray(centres_x)[ix] - dx / 2
    y0 = np.asarray(centres_y)[iy] - dy / 2
    corners = np.stack(
        [np.c_[x0, y0], np.c_[x0 + dx, y0], np.c_[x0 + dx, y0 + dy], np.c_[x0, y0 + dy]], axis=1
    )
    ax.add_patch(
        PathPatch(
            MplPath.make_compound_path_from_polys(corners),
            facecolor="none",
            edgecolor=color,
            hatch=hatch,
            linewidth=0.0,
            label=label,
        )
    )


def _whose(kind: str) -> str:
    return (
        "the feed-forward controller"
        if kind == "feedforward"
        else f"the feed-forward part of the {kind} controller"
    )


def _workspace(ax, reach, targets):
    inner, outer = reach
    for r in (inner, outer):
        ax.add_patch(Circle((0, 0), r, fill=False, color="k", linewidth=1.0))
    ax.plot([0], [0], "k+", markersize=8)
    for name, (x, y) in targets.items():
        ax.plot([x], [y], marker="*", color="white", markeredgecolor="k", markersize=13, linestyle="none")
        ax.annotate(name, (x, y), xytext=(6, 6), textcoords="offset points", fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlim(-outer * 1.02, outer * 1.02)
    ax.set_ylim(-outer * 1.02, outer * 1.02)
    ax.set_xlabel("target x_d, x (m)")
    ax.set_ylabel("target x_d, y (m)")


def plot_field(
    fmap: FieldMap,
    *,
    reach: tuple[float, float],
    targets: dict[str, tuple[float, float]] | None = None,
    path: str | Path | None = None,
    title: str | None = None,
) -> Figure:
    """The end-point offset of the feed-forward's equilibrium over the workspace.

    Colour: ``|x_e - x_d|`` in mm (log scale) for each target, an offset below
    the scale's floor (0.1 mm, or the least offset), an exact 0 included, in
    its lowest colour; hatched red: the equilibrium is unstable (K not
    positive definite); grey: no equilibrium in the reachable postures;
    dark grey crossed: no feed-forward at the target (the map's
    ``infeasible`` cells, e.g. no internal force for ``"auto"``). ``reach``
    is the annulus (inner, outer) in m, ``targets`` named points to mark
    (the paper's targets). Returns the Figure; with ``path`` also writes a
    PNG.

    Parameters
    ----------
    fmap : FieldMap
        The map over the targets (:class:`musculo.analysis.FieldMap`, from
        :func:`musculo.analysis.field_map`).
    reach : tuple of float
        The workspace annulus (inner, outer) in m, drawn as two circles around the
        shoulder at the origin; the axes span ``-1.02 outer`` to ``1.02 outer``.
    targets : dict of str to (float, float), optional
        Named points (x, y) in m to mark with a star and their name (the paper's
        targets); None: none.
    path : str or Path, optional
        Where to write the figure: always PNG (120 dpi), whatever the suffix, replaced
        whole (:func:`musculo.files.replacing`); its folder must exist. None: not written.
    title : str, optional
        Axes title; None: one naming the controller and its gamma (N) and counting
        the unstable, not found and infeasible targets.

    Returns
    -------
    matplotlib.figure.Figure
        One axes over the target plane (x, y in m) with a colour bar of the offset
        in mm. Plain matplotlib, no pyplot.
    """
    fig = Figure(figsize=(7.0, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    c = fmap.centres
    edges = _edges(c)
    err = fmap.image(fmap.error_m * 1e3)
    finite = err[np.isfinite(err)]
    norm = LogNorm(
        vmin=max(0.1, float(finite.min())) if finite.size else 0.1, vmax=max(1.0, float(finite.max()))
    )
    # a log scale masks offsets <= 0 as it masks missing data: an exact 0 (the best case) is drawn
    # in the scale's lowest colour, as every offset below its floor is
    err = np.where(err <= 0.0, norm.vmin, err)
    mesh = ax.pcolormesh(edges, edges, np.ma.masked_invalid(err), norm=norm, cmap="viridis")
    fig.colorbar(mesh, ax=ax, label="offset |x_e - x_d| (mm)")
    infeasible = fmap.infeasible
    none = fmap.image(~fmap.found & ~infeasible) == 1.0
    ax.pcolormesh(edges, edges, np.ma.masked_where(~none, none.astype(float)), cmap="Greys", vmin=0, vmax=2.5)
    unstable = fmap.image(fmap.found & ~fmap.stable) == 1.0
    _hatch_cells(ax, c, c, unstable, color="crimson")
    if infeasible.any():
        cut = fmap.image(infeasible) == 1.0
        cut_img = np.ma.masked_where(~cut, cut.astype(float))
        ax.pcolormesh(edges, edges, cut_img, cmap="Greys", vmin=0, vmax=1.6)
        _hatch_cells(ax, c, c, cut, hatch="xx", color="white")
    _workspace(ax, reach, targets or {})
    n_t = len(fmap.xd)
    ax.set_title(
        title
        or f"{_whose(fmap.controller)} (gamma {fmap.gamma:g} N): offset of its equilibrium\n"
        f"hatched red: unstable ({int((fmap.found & ~fmap.stable).sum())} of {n_t} targets), "
        f"grey: none found ({int((~fmap.found & ~infeasible).sum())})"
        + (f", dark crossed: no feed-forward ({int(infeasible.sum())})" if infeasible.any() else ""),
        fontsize=9,
    )
    _save(fig, path)
    return fig


def plot_gamma(
    gmap: GammaMap,
    *,
    reach: tuple[float, float],
    targets: dict[str, tuple[float, float]] | None = None,
    path: str | Path | None = None,
    title: str | None = None,
) -> Figure:
    """The smallest internal force gamma (N) at which each target's own equilibrium is stable.

    Hatched: no gamma in the range makes it stable.

    Parameters
    ----------
    gmap : GammaMap
        The map over the targets (:class:`musculo.analysis.GammaMap`, from
        :func:`musculo.analysis.gamma_map`); its ``gamma_range`` (N) sets the colour scale.
    reach : tuple of float
        The workspace annulus (inner, outer) in m, drawn as two circles around the
        shoulder at the origin; the axes span ``-1.02 outer`` to ``1.02 outer``.
    targets : dict of str to (float, float), optional
        Named points (x, y) in m to mark with a star and their name (the paper's
        targets); None: none.
    path : str or Path, optional
        Where to write the figure: always PNG (120 dpi), whatever the suffix, replaced
        whole (:func:`musculo.files.replacing`); its folder must exist. None: not written.
    title : str, optional
        Axes title; None: one naming the range searched (N) and the controller.

    Returns
    -------
    matplotlib.figure.Figure
        One axes over the target plane (x, y in m) with a colour bar of the smallest
        stable gamma in N (linear, over ``gmap.gamma_range``). Plain matplotlib, no pyplot.
    """
    fig = Figure(figsize=(7.0, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    c = gmap.centres
    edges = _edges(c)
    img = gmap.image()
    lo, hi = gmap.gamma_range
    mesh = ax.pcolormesh(edges, edges, np.ma.masked_invalid(img), cmap="magma_r", vmin=lo, vmax=hi)
    fig.colorbar(mesh, ax=ax, label="smallest stable gamma (N)")
    inside = gmap.image(np.ones(len(gmap.xd))) == 1.0
    _hatch_cells(ax, c, c, inside & np.isnan(img), color="0.3")
    _workspace(ax, reach, targets or {})
    ax.set_title(
        title
        or f"smallest gamma in [{lo:g}, {hi:g}] N with a stable equilibrium at the target\n"
        f"({_whose(gmap.controller)}); hatched: none in the range",
        fontsize=9,
    )
    _save(fig, path)
    return fig


def plot_basin(basin: BasinMap, *, path: str | Path | None = None, title: str | None = None) -> Figure:
    """Initial postures from which the feed-forward alone comes to rest at theta_e, over the joint plane.

    Colour: the distance of the run's final end point from x_e (mm, log);
    outlined in white: the basin (at rest within the tolerance); x: runs that
    diverged. theta_e and theta_d are marked.

    Parameters
    ----------
    basin : BasinMap
        The runs from a grid of initial postures (:class:`musculo.analysis.BasinMap`,
        from :func:`musculo.analysis.basin_map`): joint angles in rad (drawn in deg),
        final distances in m (drawn in mm), the tolerance in m and the run length in s.
    path : str or Path, optional
        Where to write the figure: always PNG (120 dpi), whatever the suffix, replaced
        whole (:func:`musculo.files.replacing`); its folder must exist. None: not written.
    title : str, optional
        Axes title; None: one giving the basin's share of the initial postures (%), the
        tolerance (mm) and the length of the runs (s).

    Returns
    -------
    matplotlib.figure.Figure
        One axes over the initial (theta1, theta2) in deg with a colour bar of the final
        distance from x_e in mm (log scale). Plain matplotlib, no pyplot.
    """
    fig = Figure(figsize=(7.0, 4.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    t1 = np.degrees(basin.theta1)
    t2 = np.degrees(basin.theta2)
    d = basin.final_distance_m * 1e3
    finite = d[np.isfinite(d) & (d > 0)]
    vmin = max(1e-4, float(finite.min())) if finite.size else 1e-4
    vmax = max(vmin * 10, float(finite.max())) if finite.size else 1.0
    mesh = ax.pcolormesh(
        _edges(t1),
        _edges(t2),
        np.ma.masked_invalid(np.maximum(d, vmin)),
        norm=LogNorm(vmin, vmax),
        cmap="cividis",
    )
    fig.colorbar(mesh, ax=ax, label="final distance from x_e (mm)")
    if basin.at_rest.any() and not basin.at_rest.all():
        ax.contour(t1, t2, basin.at_rest.astype(float), levels=[0.5], colors="white", linewidths=1.5)
    iy, ix = np.nonzero(basin.diverged)
    if len(ix):
        ax.plot(t1[ix], t2[iy], "rx", markersize=4, linestyle="none", label="diverged")
    eq = basin.equilibrium
    ax.plot(
        *np.degrees(eq.theta_d),
        marker="*",
        color="white",
        markeredgecolor="k",
        markersize=13,
        linestyle="none",
        label="theta_d",
    )
    ax.plot(
        *np.degrees(eq.theta_e),
        marker="o",
        color="red",
        markeredgecolor="k",
        markersize=8,
        linestyle="none",
        label="theta_e",
    )
    ax.legend(loc="lower left", fontsize=8)
    ax.set_xlabel("initial theta1 (deg)")
    ax.set_ylabel("initial theta2 (deg)")
    ax.set_title(
        title
        or f"basin of theta_e: {100 * basin.fraction:.1f} % of the initial postures come to rest within "
        f"{basin.tolerance_m * 1e3:g} mm of x_e ({basin.duration:g} s runs)",
        fontsize=9,
    )
    _save(fig, path)
    return fig


@dataclass(frozen=True)
class ErratumPanel:
    """One panel of :func:`plot_erratum`: the net torque field of one geometry near theta_d.

    ``theta1``, ``theta2`` (rad) span the grid of ``torque`` (2, N2, N1) in
    N m; ``theta_e`` is the equilibrium found (or None), ``eigs`` its
    stiffness eigenvalues (N m/rad).
    """

    label: str
    theta1: np.ndarray
    theta2: np.ndarray
    torque: np.ndarray
    theta_d: np.ndarray
    theta_e: np.ndarray | None
    eigs: np.ndarray | None


def plot_erratum(
    panels: Sequence[ErratumPanel], *, path: str | Path | None = None, title: str | None = None
) -> Figure:
    """The feed-forward's net joint torque near theta_d, one panel per muscle geometry.

    Streamlines of W alpha - g over the joint plane: where they run into the
    equilibrium from every side it is stable, where they leave it along one
    direction it is a saddle. The stiffness eigenvalues are printed on each.

    Parameters
    ----------
    panels : sequence of ErratumPanel
        One :class:`~musculo.figures.field.ErratumPanel` per geometry, drawn side by
        side in this order (at least one): the grid in rad (drawn in deg), the torque
        in N m, the stiffness eigenvalues in N m/rad (needed where ``theta_e`` is given;
        ``eigs[0] > 0``: stable).
    path : str or Path, optional
        Where to write the figure: always PNG (120 dpi), whatever the suffix, replaced
        whole (:func:`musculo.files.replacing`); its folder must exist. None: not written.
    title : str, optional
        Figure title above the panels; None: none.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per panel over (theta1, theta2) in deg, and one colour bar of the size
        of the net joint torque in N m, shared by all panels. Plain matplotlib, no pyplot.
    """
    fig = Figure(figsize=(5.0 * len(panels) + 1.0, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    # one colour scale for every panel: the size of the net torque, N m
    norm = Normalize(0.0, max(float(np.hypot(p.torque[0], p.torque[1]).max()) for p in panels) or 1.0)
    streams = None
    for ax, p in zip(axes, panels, strict=True):
        t1 = np.degrees(p.theta1)
        t2 = np.degrees(p.theta2)
        speed = np.hypot(p.torque[0], p.torque[1])
        streams = ax.streamplot(
            t1,
            t2,
            p.torque[0],
            p.torque[1],
            color=speed,
            cmap="viridis",
            norm=norm,
            density=1.1,
            linewidth=0.9,
        )
        ax.plot(
            *np.degrees(p.theta_d),
            marker="*",
            color="white",
            markeredgecolor="k",
            markersize=14,
            linestyle="none",
            label="theta_d",
        )
        if p.theta_e is not None:
            stable = bool(p.eigs[0] > 0)
            ax.plot(
                *np.degrees(p.theta_e),
                marker="o",
                color="tab:green" if stable else "tab:red",
                markeredgecolor="k",
                markersize=9,
                linestyle="none",
                label="theta_e, " + ("stable" if stable else "unstable"),
            )
            text = f"stiffness eigenvalues\n{p.eigs[0]:.2f}, {p.eigs[1]:.2f} N m/rad\n" + (
                "stable" if stable else "unstable (saddle)"
            )
        else:
            text = "no equilibrium found"
        ax.text(
            0.03,
            0.97,
            text,
            transform=ax.transAxes,
            va="top",
            fontsize=9,
            bbox=dict(boxstyle="round", facecolor="white", alpha=0.85),
        )
        ax.set_title(p.label, fontsize=9)
        ax.set_xlabel("theta1 (deg)")
        ax.set_ylabel("theta2 (deg)")
        ax.set_xlim(t1[0], t1[-1])
        ax.set_ylim(t2[0], t2[-1])
        ax.legend(loc="lower right", fontsize=8)
    if streams is not None:
        fig.colorbar(streams.lines, ax=list(axes), label="net joint torque |W u_f - g| (N m)", shrink=0.9)
    if title:
        fig.suptitle(title, fontsize=10)
    _save(fig, path)
    return fig
