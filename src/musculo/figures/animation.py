"""Animation of runs: the arm, its muscles and the target, frame by frame.

Only reads :class:`~musculo.Result` objects; the site positions come from
:func:`musculo.physics.muscles.site_positions`, the same geometry the
simulation uses. Writes an animated GIF (Pillow, which matplotlib already
needs) or, where ffmpeg is installed, an MP4, through
:func:`musculo.files.replacing`: the file appears whole or not at all. The
file is locked while it is written (:func:`musculo.files.locked`); under the
lock, the temporaries a killed process left for the same file are removed.

The figure is laid out and drawn once; each frame restores that background
and draws only the moving artists (arm, muscles, path, clock) onto it, so a
frame costs a few line draws rather than a full layout and render.
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np
from matplotlib.animation import FFMpegWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from PIL import Image

from ..errors import ParameterError
from ..files import leftovers_of, locked, replacing
from ..physics.muscles import site_positions
from ..sim.result import Result

__all__ = ["ARM_COLOURS", "TENSION_MAP", "animate", "check_output"]

#: The colour map of the muscles' tensions.
TENSION_MAP = "magma_r"
#: Each controller's arm, in a colour apart from every colour of the tension map (blues and
#: greens; the map runs from pale yellow through orange and red to purple and black).
ARM_COLOURS = {"proposed": "#1f5fa8", "feedforward": "#2a9d55", "feedback": "#17becf"}
#: Arms of further panels (a kind shown twice).
_MORE_COLOURS = ("#1b7837", "#2c7fb8", "#00a6a6")
#: Colours of the GIF's one palette (shared by every frame: no per-frame palettes).
_PALETTE_COLOURS = 96


def _label(result: Result) -> str:
    label = result.controller.kind
    return label if result.plant == "builtin" else f"{label} ({result.plant})"


def check_output(path: str | Path, *, create: bool = True) -> Path:
    """Check that an animation can be written to ``path``, before anything is rendered.

    The suffix must be ``.gif`` or ``.mp4`` (with ffmpeg on the PATH), the
    path must not be a folder, and its folder must exist (or, with
    ``create``, be creatable: no file in the way) and be writable.

    Parameters
    ----------
    path : str or Path
        The file the animation is to be written to: ``.gif``, or ``.mp4`` (any case).
    create : bool, default True
        True: a folder that does not exist yet will do if it can be created (its nearest
        existing ancestor is a writable folder); False: the folder must exist. Nothing
        is created here either way.

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.

    Raises
    ------
    ParameterError
        Naming ``path`` and what is wrong with it.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ParameterError(f"the animation must be a .gif or .mp4 file, got {str(path)!r}", field="path")
    if suffix == ".mp4" and not FFMpegWriter.isAvailable():
        raise ParameterError("writing .mp4 needs ffmpeg on the PATH; use a .gif file instead", field="path")
    if path.is_dir():
        raise ParameterError(f"{str(path)!r} is a folder; give a file name ending in {suffix}", field="path")
    folder = path.parent
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if existing != folder and not create:
        raise ParameterError(f"folder {str(folder)!r} does not exist", field="path")
    if not existing.is_dir():
        raise ParameterError(f"{str(existing)!r} is a file, not a folder", field="path")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ParameterError(f"folder {str(existing)!r} is not writable", field="path")
    return path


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
    scale for all panels). x0 and x_d are marked, and the end point's path so
    far is drawn through every recorded sample. For a controller with
    feedback, a faded arm shows what it sees: the posture the camera measured
    T s earlier (before t = 0 the arm rests at x0).

    Parameters
    ----------
    results : Result or sequence of Result
        Runs to show side by side, one panel each.
    path : str or Path
        Output file: ``.gif`` (Pillow) or ``.mp4`` (needs ffmpeg); checked
        (:func:`check_output`) before anything is drawn; its folder is created.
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

    Raises
    ------
    ParameterError
        A bad ``fps``, ``speed`` or ``path`` (:func:`check_output`).
    ResultsFileError
        Field ``path``: another process is writing the same file.
    """
    results = [results] if isinstance(results, Result) else list(results)
    if not results:
        raise ParameterError("nothing to animate", field="results")
    if not (isinstance(fps, int) and not isinstance(fps, bool) and fps > 0):
        raise ParameterError(f"must be a whole number > 0, got {fps!r}", field="fps")
    if not (speed > 0 and np.isfinite(speed)):
        raise ParameterError(f"must be > 0, got {speed!r}", field="speed")
    path = check_output(path)
    frames = _render(results, fps=fps, speed=speed, title=title, progress=progress)
    path.parent.mkdir(parents=True, exist_ok=True)
    with locked(path, field="path"):
        for left in leftovers_of(path):  # of a process killed while it wrote this file
            left.unlink(missing_ok=True)
        with replacing(path) as tmp:
            if path.suffix.lower() == ".gif":
                _write_gif(frames, tmp, fps)
            else:
                _write_mp4(frames, tmp, fps)
    return path


def _arm_points(arm, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Elbow and end-point positions (n, 2) of the postures ``theta`` (n, 2)."""
    c1, s1 = np.cos(theta[:, 0]), np.sin(theta[:, 0])
    c12, s12 = np.cos(theta[:, 0] + theta[:, 1]), np.sin(theta[:, 0] + theta[:, 1])
    elbow = arm.length[0] * np.column_stack([c1, s1])
    tip = elbow + arm.length[1] * np.column_stack([c12, s12])
    return elbow, tip


def _render(results, *, fps, speed, title, progress) -> Iterator[np.ndarray]:
    """Every frame in turn as an (h, w, 3) uint8 image (valid until the next one)."""
    scenario = results[0].scenario
    arm = scenario.arm
    t_end = max(float(r.t[-1]) for r in results)
    times = np.arange(0.0, t_end + 1e-12, speed / fps)
    # per run: sample index of each frame, the arm there, its sites; and the
    # sample the camera delivers at that moment (t - T), for feedback controllers
    runs = []
    for r in results:
        idx = np.minimum(np.searchsorted(r.t, times - 1e-12), len(r.t) - 1)
        elbow, tip = _arm_points(arm, r.theta[idx])
        sites = site_positions(arm, scenario.muscles, r.theta[idx])
        seen = None
        if r.controller.uses_feedback:
            lag = r.controller.delay_samples(r.scenario.sim.control_period)
            seen = _arm_points(arm, r.theta[np.maximum(idx - lag, 0)])
        runs.append((r, idx, elbow, tip, sites, seen))

    # one panel per run, all on the same window fitted to everything drawn
    points = [np.zeros((1, 2)), np.array([scenario.task.x0, scenario.task.xd])]
    for r, _, elbow, tip, sites, _ in runs:
        points += [elbow, tip, r.x, sites[..., :2].reshape(-1, 2), sites[..., 2:].reshape(-1, 2)]
    points = np.concatenate(points)
    points = points[np.all(np.isfinite(points), axis=1)]
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2 * 1.12 + 0.01

    fig = Figure(figsize=(4.2 * len(results) + 1.2, 4.9), dpi=90, layout="constrained")
    canvas = FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(results), squeeze=False)[0]
    peak = max(float(np.max(r.alpha)) for r in results)
    cmap = ScalarMappable(norm=Normalize(vmin=0.0, vmax=max(peak, 1e-9)), cmap=TENSION_MAP)
    used: list[str] = []
    artists = []
    any_seen = False
    for k, ((r, *_, seen), ax) in enumerate(zip(runs, axes, strict=True)):
        colour = ARM_COLOURS.get(r.controller.kind)
        if colour is None or colour in used:
            colour = _MORE_COLOURS[k % len(_MORE_COLOURS)]
        used.append(colour)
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
        moving = dict(animated=True)
        (trail,) = ax.plot([], [], "-", color=colour, lw=1, alpha=0.7, zorder=2, gid="path", **moving)
        ghost = None
        if seen is not None:
            any_seen = True
            (ghost,) = ax.plot(
                [], [], "-o", color=colour, lw=4, ms=5, alpha=0.25, zorder=2.5, gid="camera", **moving
            )
        muscles = [
            ax.plot([], [], "-", lw=2.2, solid_capstyle="round", zorder=3, **moving)[0]
            for _ in range(r.alpha.shape[1])
        ]
        (links,) = ax.plot([], [], "-o", color=colour, lw=5, ms=7, alpha=0.9, zorder=4, gid="arm", **moving)
        clock = ax.text(
            0.03, 0.97, "", transform=ax.transAxes, va="top", family="monospace", fontsize=9, **moving
        )
        artists.append((trail, ghost, muscles, links, clock))
    axes[-1].annotate(
        "g",
        xy=(0.92, 0.78),
        xytext=(0.92, 0.93),
        xycoords="axes fraction",
        arrowprops=dict(arrowstyle="->"),
        ha="center",
    )
    legend = "o start   + target"
    if any_seen:
        legend += "   faded: what the camera shows (t - T)"
    axes[0].text(0.03, 0.03, legend, transform=axes[0].transAxes, fontsize=8, color="0.3")
    fig.colorbar(cmap, ax=list(axes), shrink=0.8, label="muscle tension (N)")
    fig.suptitle(title or f"{scenario.name}: arm and muscles")

    # lay out and draw the still parts once; then freeze the layout
    canvas.draw()
    fig.set_layout_engine("none")
    background = canvas.copy_from_bbox(fig.bbox)

    for frame in range(len(times)):
        canvas.restore_region(background)
        for (r, idx, elbow, tip, sites, seen), (trail, ghost, muscles, links, clock) in zip(
            runs, artists, strict=True
        ):
            i = idx[frame]
            trail.set_data(r.x[: i + 1, 0], r.x[: i + 1, 1])
            fig.draw_artist(trail)
            if ghost is not None:
                e, p = seen[0][frame], seen[1][frame]
                ghost.set_data([0.0, e[0], p[0]], [0.0, e[1], p[1]])
                fig.draw_artist(ghost)
            colours = cmap.to_rgba(r.alpha[i])
            for j, line in enumerate(muscles):
                s = sites[frame, j]
                line.set_data([s[0], s[2]], [s[1], s[3]])
                line.set_color(colours[j])
                fig.draw_artist(line)
            links.set_data([0.0, elbow[frame, 0], tip[frame, 0]], [0.0, elbow[frame, 1], tip[frame, 1]])
            fig.draw_artist(links)
            clock.set_text(f"t = {times[frame]:5.2f} s")
            fig.draw_artist(clock)
        yield np.asarray(canvas.buffer_rgba())[..., :3]
        if progress is not None:
            progress(frame + 1, len(times))


def _write_gif(frames: Iterator[np.ndarray], path: Path, fps: int) -> None:
    """One palette for all frames, no dithering: small frame-to-frame differences.

    The palette is the first frame's: it holds the colour bar (every tension
    colour), the arms' colours and the background.
    """
    first = Image.fromarray(next(frames))
    palette = first.quantize(_PALETTE_COLOURS, method=Image.Quantize.MEDIANCUT)
    colours = palette.getpalette()

    def indexed(image: Image.Image) -> Image.Image:
        # the frame's palette indices under the one shared palette
        out = Image.fromarray(np.asarray(image.quantize(palette=palette, dither=Image.Dither.NONE)), "P")
        out.putpalette(colours)
        return out

    images = [indexed(first), *(indexed(Image.fromarray(f)) for f in frames)]
    images[0].save(
        path, format="GIF", save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0
    )


def _write_mp4(frames: Iterator[np.ndarray], path: Path, fps: int) -> None:
    """Pipe raw RGB frames into ffmpeg (H.264, even frame size)."""
    first = next(frames).copy()
    h, w, _ = first.shape
    command = [
        FFMpegWriter.bin_path(),
        "-y",
        "-loglevel",
        "error",
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgb24",
        "-s",
        f"{w}x{h}",
        "-r",
        str(fps),
        "-i",
        "-",
        "-vf",
        "pad=ceil(iw/2)*2:ceil(ih/2)*2",
        "-vcodec",
        "libx264",
        "-pix_fmt",
        "yuv420p",
        "-f",
        "mp4",
        str(path),
    ]
    with subprocess.Popen(command, stdin=subprocess.PIPE, stderr=subprocess.PIPE) as proc:
        try:
            proc.stdin.write(first.tobytes())
            for f in frames:
                proc.stdin.write(f.tobytes())
        except BrokenPipeError:
            pass
        finally:
            proc.stdin.close()
        err = proc.stderr.read()
    if proc.returncode != 0:
        message = err.decode(errors="replace").strip().splitlines()
        raise ParameterError(f"ffmpeg failed: {message[-1] if message else proc.returncode}", field="path")
