"""``musculo export-mjcf``: a scenario's arm and muscles as a MuJoCo MJCF file."""

from __future__ import annotations

import argparse

from .parsing import UsageError, given
from .shared import MUJOCO_MISSING, add_out, default_out, out_file

#: What ``export-mjcf`` writes.
SUFFIXES = (".xml", ".mjcf")


NAME = "export-mjcf"
HELP = "write a scenario's arm and muscles as a MuJoCo MJCF file"
DESCRIPTION = "Write SCENARIO's arm (links, joints, six tendons as site-to-site lines) as MJCF."


def add(p) -> None:
    """The options of ``musculo export-mjcf``."""
    add_out(p, what="MJCF file to write (.xml)", shown="out/SCENARIO.xml", folder=False)


def execute(args: argparse.Namespace) -> int:
    from ..config.load import load_scenario

    scenario = load_scenario(args.scenario)
    try:
        from ..mujoco.mjcf import export_mjcf
    except ImportError as exc:
        if getattr(exc, "name", None) == "mujoco":
            raise UsageError(MUJOCO_MISSING) from None
        raise
    out = out_file(args, SUFFIXES, default_out(scenario.name, suffix=".xml"))
    if given(args, "out"):
        if not out.parent.is_dir():
            raise UsageError(f"--out: folder {str(out.parent)!r} does not exist")
    else:
        out.parent.mkdir(parents=True, exist_ok=True)
    export_mjcf(scenario, out)
    print(f"wrote {out}")
    return 0
