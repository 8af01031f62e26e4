"""``musculo scenarios``: the registered scenarios."""

from __future__ import annotations

import argparse

NAME = "scenarios"
HELP = "list the registered scenarios"
DESCRIPTION = "List the registered scenarios."
#: The command takes no SCENARIO.
SCENARIO = False


def add(p) -> None:
    """The options of ``musculo scenarios``."""


def execute(args: argparse.Namespace) -> int:
    from ..config.registry import REGISTRY

    for name, factory in REGISTRY.items():
        s = factory()
        print(name)
        if s.description:
            print(f"    {s.description}")
        print(f"    controllers: {', '.join(s.controller_kinds)}")
        print(f"    x0 = {list(s.task.x0)} m, x_d = {list(s.task.xd)} m, {s.task.duration:g} s")
    return 0
