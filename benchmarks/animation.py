"""Animation benchmark: the time and file size of ``musculo animate swing-up``.

The swing-up with the proposed and the feed-forward controllers (10 s, the
command line's defaults: 20 frames per second, speed 1, so 201 frames, two
panels) is simulated once, then written as a GIF several times with
:func:`musculo.figures.animation.animate`; the script prints the median wall
time of writing (time.perf_counter), the spread, and the file size.

Run ``python benchmarks/animation.py`` (``--rounds N``, ``--fps``, ``--speed``).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import musculo
from musculo.figures.animation import animate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="GIFs written (default 3)")
    parser.add_argument("--fps", type=int, default=20, help="frames per second (default 20, as the CLI)")
    parser.add_argument("--speed", type=float, default=1.0, help="simulated seconds per second")
    args = parser.parse_args()

    results = [musculo.simulate("swing-up", kind) for kind in ("proposed", "feedforward")]
    times = []
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "swing-up.gif"
        for _ in range(args.rounds):
            start = time.perf_counter()
            animate(results, path, fps=args.fps, speed=args.speed)
            times.append(time.perf_counter() - start)
        size = path.stat().st_size
    frames = int(10.0 * args.fps / args.speed) + 1
    print(f"animate swing-up, proposed + feedforward, {frames} frames, fps {args.fps}, speed {args.speed:g}")
    print(
        f"  median {statistics.median(times):.2f} s over {len(times)} rounds "
        f"(min {min(times):.2f} s, max {max(times):.2f} s)"
    )
    print(f"  GIF size {size / 1e6:.2f} MB ({size} bytes)")


if __name__ == "__main__":
    main()
