"""Animation of runs: the arm, its muscles and the target, frame by frame.

Only reads :class:`~musculo.Result` objects; the site positions come from
:func:`musculo.model.site_positions`, the same geometry the simulation uses.
Writes an animated GIF (Pillow, which matplotlib already needs) or, where
ffmpeg is installed, an MP4.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from ..errors import ParameterError
from ..physics.muscles import site_positions
from ..sim.result import Result

__all__ = ["animate"]

_COLOURS = ("#1f5fa8", "#d4491a", "#2a9d55", "#7a3ea1")


def _label(result: Result) -> str:
    label = result.controller.kind
    return label if result.plant == "builtin" else f"{label} ({result.plant})"


def animate(
    results: Result | Sequence[Result],
    path: str | Path,
    *,
    fps: int = 25,
    speed: float = 1.0,
    title: str | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> Path:
    """Write an animation of one or several runs of the same scenario.

    Each run gets a panel (same window, same clock); its arm is drawn in its
    colour and its muscles as lines coloured by their tension (N, one colour
    scale for all panels). x0 and x_d are marked.

    Parameters
    ----------
    results : Result or sequence of Result
        Runs to show side by side, one panel each.
    path : str or Path
        Output file: ``.gif`` (Pillow) or ``.mp4`` (needs ffmpeg).
    fps : int
        Frames per second of the file.
    speed : float
        Simulated seconds per second of the file (2 plays twice as fast).
    title : str, optional
        Figure title; default: the scenario's name.
    progress : callable(done, total), optional
        Called after each frame.

    Returns
    -------
    Path
        The file written.
    """
    results = [results] if isinstance(results, Result) else list(results)
    if not results:
        raise ParameterError("nothing to animate", field="results")
    if not (isinstance(fps, int) and fps > 0):
        raise ParameterError(f"must be a whole number > 0, got {fps!r}", field="fps")
    if not (speed > 0 and np.isfinite(speed)):
        raise ParameterError(f"must be > 0, got {speed!r}", field="speed")
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ParameterError(f"the animation must be a .gif or .mp4 file, got {str(path)!r}", field="path")
    if suffix == ".mp4" and not FFMpegWriter.isAvailable():
        raise ParameterError("writing .mp4 needs ffmpeg on the PATH; use a .gif file instead", field="path")

    scenario = results[0].scenario
    arm = scenario.arm
    t_end = max(float(r.t[-1]) for r in results)
    times = np.arange(0.0, t_end + 1e-12, speed / fps)
    # per run: sample index of each frame, joint/elbow/tip positions, sites
    frames = []
    for r in results:
        idx = np.minimum(np.searchsorted(r.t, times), len(r.t) - 1)
        th = r.theta[idx]
        elbow = arm.length[0] * np.column_stack([np.cos(th[:, 0]), np.sin(th[:, 0])])
        frames.append((idx, elbow, r.x[idx], site_positions(arm, scenario.muscles, th)))

    # one panel per run, all on the same window fitted to everything drawn
    points = [np.zeros((1, 2)), np.array([scenario.task.x0, scenario.task.xd])]
    for _, elbow, tip, sites in frames:
        points += [elbow, tip, sites[..., :2].reshape(-1, 2), sites[..., 2:].reshape(-1, 2)]
    points = np.concatenate(points)
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2 * 1.12 + 0.01

    fig = Figure(figsize=(4.2 * len(results) + 1.2, 4.9), dpi=100, layout="constrained")
    axes = fig.subplots(1, len(results), squeeze=False)[0]
    peak = max(float(np.max(r.alpha)) for r in results)
    cmap = ScalarMappable(norm=Normalize(vmin=0.0, vmax=max(peak, 1e-9)), cmap="magma_r")
    artists = []
    for k, (r, ax) in enumerate(zip(results, axes, strict=True)):
        colour = _COLOURS[k % len(_COLOURS)]
        ax.set_aspect("equal")
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_xlabel("x (m)")
        if k == 0:
            ax.set_ylabel("y (m)")
        ax.grid(alpha=0.3)
        ax.set_title(_label(r), color=colour)
        ax.plot(*scenario.task.x0, "o", color="0.5", mfc="none", ms=8)
        ax.plot(*scenario.task.xd, "+", color="k", ms=14, mew=2)
        ax.plot(0.0, 0.0, "s", color="0.3", ms=7, zorder=5)
        (trail,) = ax.plot([], [], "-", color=colour, lw=1, alpha=0.7, zorder=2)
        muscles = [
            ax.plot([], [], "-", lw=2.2, solid_capstyle="round", zorder=3)[0] for _ in range(r.alpha.shape[1])
        ]
        (links,) = ax.plot([], [], "-o", color=colour, lw=5, ms=7, alpha=0.9, zorder=4)
        clock = ax.text(0.03, 0.97, "", transform=ax.transAxes, va="top", family="monospace", fontsize=9)
        artists.append((links, trail, muscles, clock))
    axes[-1].annotate(
        "g",
        xy=(0.92, 0.78),
        xytext=(0.92, 0.93),
        xycoords="axes fraction",
        arrowprops=dict(arrowstyle="->"),
        ha="center",
    )
    axes[0].text(0.03, 0.03, "o start   + target", transform=axes[0].transAxes, fontsize=8, color="0.3")
    fig.colorbar(cmap, ax=list(axes), shrink=0.8, label="muscle tension (N)")
    fig.suptitle(title or f"{scenario.name}: arm and muscles")

    def draw(frame: int):
        for r, (idx, elbow, tip, sites), (links, trail, muscles, clock) in zip(
            results, frames, artists, strict=True
        ):
            links.set_data([0.0, elbow[frame, 0], tip[frame, 0]], [0.0, elbow[frame, 1], tip[frame, 1]])
            trail.set_data(tip[: frame + 1, 0], tip[: frame + 1, 1])
            tension = r.alpha[idx[frame]]
            for j, line in enumerate(muscles):
                s = sites[frame, j]
                line.set_data([s[0], s[2]], [s[1], s[3]])
                line.set_color(cmap.to_rgba(tension[j]))
            clock.set_text(f"t = {times[frame]:5.2f} s")
        if progress is not None:
            progress(frame + 1, len(times))
        return []

    anim = FuncAnimation(fig, draw, frames=len(times), blit=False)
    writer = PillowWriter(fps=fps) if suffix == ".gif" else FFMpegWriter(fps=fps)
    path.parent.mkdir(parents=True, exist_ok=True)
    anim.save(str(path), writer=writer)
    return path
