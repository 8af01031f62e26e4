"""The figure of one static equilibrium: the arm at theta_d and at theta_e, and the stiffness ellipse.

A plain matplotlib ``Figure``, no pyplot, like every figure of musculo. The
data come from :class:`musculo.analysis.equilibrium.Equilibrium`; nothing
is computed here but what is drawn.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from ..analysis.equilibrium import Equilibrium
from .plots import save_figure

__all__ = ["link_lengths", "plot_equilibrium"]

#: The longer axis of the stiffness ellipse, as a fraction of the arm's reach.
ELLIPSE_SIZE = 0.25


def _unit(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


def link_lengths(theta, x) -> np.ndarray:
    """(l1, l2) in m of the two-link arm, shoulder at the origin, whose posture ``theta`` (rad) ends at ``x``.

    Solves x = l1 u(theta1) + l2 u(theta1 + theta2), u(a) = (cos a, sin a);
    singular for a straight or fully folded elbow (theta2 = 0 or pi).

    Parameters
    ----------
    theta : sequence of float
        The posture (theta1, theta2) in rad: the shoulder angle, and the elbow angle
        relative to the upper link.
    x : sequence of float
        The end point (x, y) in m, the shoulder at the origin.

    Returns
    -------
    numpy.ndarray
        The lengths (l1, l2) in m, shape (2,); not checked to be positive.

    Raises
    ------
    numpy.linalg.LinAlgError
        The system is exactly singular (theta2 = 0, say); near a singular posture the
        lengths are merely inaccurate.
    """
    th1, th2 = (float(t) for t in theta)
    return np.linalg.solve(np.column_stack([_unit(th1), _unit(th1 + th2)]), np.asarray(x, dtype=float))


def _arm(lengths, theta, x, links: bool) -> tuple[list[float], list[float]]:
    """The points drawn of the arm at ``theta`` ending at ``x``: shoulder, elbow, end; or the end alone."""
    if not links:
        return [float(x[0])], [float(x[1])]
    elbow = lengths[0] * _unit(float(theta[0]))
    return [0.0, float(elbow[0]), float(x[0])], [0.0, float(elbow[1]), float(x[1])]


def plot_equilibrium(eq: Equilibrium, *, path: str | Path | None = None) -> Figure:
    """The arm at theta_d (dashed, ending at x_d) and at theta_e (solid, ending at x_e), the ellipse at x_e.

    The links are those of the two-link arm with its shoulder at the
    origin that ends at x_d in theta_d (:func:`link_lengths`: the built-in
    arm's); on a user's MuJoCo model, whose base and end site may lie
    elsewhere, only the end points are drawn (the reach is then that of the
    equivalent two-link arm).
    The stiffness ellipse of a stable equilibrium has its axes along the
    eigenvectors of K_x, their lengths in proportion to its eigenvalues
    (N/m), the longer one ``ELLIPSE_SIZE`` of the reach.

    Parameters
    ----------
    eq : Equilibrium
        The static equilibrium (:class:`musculo.analysis.Equilibrium`, from
        :func:`musculo.equilibrium`): theta_d, theta_e in rad, x_d, x_e in m, and the
        stiffness ellipse (N/m) of a stable one.
    path : str or Path, optional
        Where to save the figure (:func:`~musculo.figures.plots.save_figure`: its suffix
        names the format, its folder is created); None: not written.

    Returns
    -------
    matplotlib.figure.Figure
        One axes in m; the arm at theta_e is the line labelled
        ``"theta_e"``, whose last point is x_e.

    Raises
    ------
    ParameterError
        ``path`` has no suffix (field ``path``).
    """
    fig = Figure(figsize=(5.6, 5.2), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    lengths = link_lengths(eq.theta_d, eq.x_d)
    reach = float(lengths.sum())
    links = not eq.model
    ax.plot(*_arm(lengths, eq.theta_d, eq.x_d, links), color="0.55", linestyle="--", marker="o", markersize=3,
            label="theta_d")  # fmt: skip
    ax.plot(*eq.x_d, marker="x", color="tab:red", markersize=9, linestyle="none", label="x_d")
    if eq.found:
        ax.plot(*_arm(lengths, eq.theta_e, eq.x_e, links), color="tab:blue", marker="o", markersize=4,
                linewidth=2.0, label="theta_e")  # fmt: skip
        ax.plot(*eq.x_e, marker="o", color="tab:blue", markersize=7, linestyle="none", label="x_e")
        if eq.stable:
            axes = np.asarray(eq.ellipse_axes, dtype=float)
            scale = ELLIPSE_SIZE * reach / axes[1]
            ax.add_patch(
                Ellipse(tuple(eq.x_e), 2 * scale * axes[1], 2 * scale * axes[0],
                        angle=math.degrees(eq.ellipse_angle), fill=False, color="tab:green",
                        label=f"stiffness {axes[0]:.0f}, {axes[1]:.0f} N/m")
            )  # fmt: skip
        verdict = f"offset {eq.error_m * 1e3:.1f} mm, " + ("stable" if eq.stable else "unstable")
    else:
        verdict = f"no equilibrium: {eq.reason}"
    ax.set_aspect("equal")
    if links:
        ax.plot(0.0, 0.0, marker="s", color="black", markersize=6, linestyle="none")  # the shoulder
        ax.set_xlim(-1.1 * reach, 1.1 * reach)
        ax.set_ylim(-1.1 * reach, 1.1 * reach)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, linewidth=0.3)
    ax.legend(loc="lower left", fontsize=8)
    whose = "feed-forward" if eq.controller == "feedforward" else f"feed-forward of {eq.controller}"
    ax.set_title(f"{whose}: {verdict}", fontsize=9, wrap=True)
    if path is not None:
        save_figure(fig, path)
    return fig
