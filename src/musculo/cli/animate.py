"""``musculo animate``: the arm and its muscles, one panel per controller, as a GIF or MP4."""

from __future__ import annotations

import argparse

from .parsing import given, number, option, options, whole
from .shared import add_controller, add_out, controllers, default_out, out_file, progress

#: What ``animate`` writes.
SUFFIXES = (".gif", ".mp4")
#: The most frames per second of an animation (a GIF's frame delay is counted in 10 ms).
MAX_FPS = 100
#: The fastest an animation may play, simulated seconds per second.
MAX_SPEED = 1000.0


NAME = "animate"
HELP = "animate the arm and its muscles (GIF)"
DESCRIPTION = (
    "Simulate SCENARIO with one or more controllers and write an animation of the "
    "arm, its muscles coloured by tension, and the target."
)


def add(p) -> None:
    """The options of ``musculo animate``."""
    add_controller(
        p,
        many=True,
        shown="proposed and feedforward, or the scenario's first controller",
        what=", one panel each",
    )
    add_out(p, what="output .gif or .mp4", shown="out/SCENARIO.gif", folder=False)
    option(p, "--fps", type=whole(1, MAX_FPS), default=20, metavar="N", help="frames per second")
    speed = number(above=0.0, high=MAX_SPEED)
    option(p, "--speed", type=speed, default=1.0, metavar="X", help="simulated seconds per second")
    options(p).aliases.update({"path": "--out"})


def execute(args: argparse.Namespace) -> int:
    from ..config.load import load_scenario
    from ..figures.animation import animate, check_output
    from ..run import simulate

    scenario = load_scenario(args.scenario)
    out = out_file(args, SUFFIXES, default_out(scenario.name, suffix=".gif"))
    # before anything is simulated or drawn: a named file's folder must exist
    check_output(out, create=not given(args, "out"))
    kinds = (
        controllers(args)
        if given(args, "controller")
        else [k for k in ("proposed", "feedforward") if k in scenario.controller_kinds]
        or [scenario.controller().kind]
    )
    say = progress(args, "animate")
    results = []
    for c in [scenario.controller(k) for k in kinds]:
        say(f"simulating {scenario.name} / {c.kind}")
        results.append(simulate(scenario, c.kind))

    def frames(done: int, total: int) -> None:
        if done == total or done % 50 == 0:
            say(f"frame {done}/{total}")

    animate(results, out, fps=args.fps, speed=args.speed, progress=frames)
    print(f"wrote {out}")
    return 0
