"""``musculo reproduce``: the paper's scenarios, figures, metrics and report."""

from __future__ import annotations

import argparse
from pathlib import Path

from .outputs import claimed, keeps
from .parsing import given, switch
from .shared import add_out, out_folder

#: Where ``reproduce`` writes without ``--out``.
DEFAULT = Path("reproduction")


NAME = "reproduce"
HELP = "run the paper's scenarios, write Fig. 3-14, metrics and report.md"
DESCRIPTION = (
    "Reproduce the paper: every scenario with both controllers, the figures, "
    "a metrics table and a report judging the paper's claims."
)
#: The command takes no SCENARIO.
SCENARIO = False


def add(p) -> None:
    """The options of ``musculo reproduce``."""
    add_out(p, what="output folder", shown=str(DEFAULT))
    switch(
        p, "--tune", help="search the tuned swing-down's gains again instead of taking the registered ones"
    )


def execute(args: argparse.Namespace) -> int:
    from ..paper.reproduce import print_to_stderr, reproduce

    out = out_folder(args) if given(args, "out") else DEFAULT
    with claimed(out, folder=True):
        keeps(args, f"the runs and figures written so far are kept in {out}; run the same command to resume")
        report = reproduce(out, progress=(lambda _: None) if args.quiet else print_to_stderr, tune=args.tune)
    print(report)
    return 0
