"""The report's section on claim 6 with gains tuned as the paper describes.

The paper says its gains were chosen so that the 5 % settling times of all
results were equal. With its swing-down gains this model's proposed
controller settles about four times later than the feed-forward one;
:func:`section` sets the swing-down tuned to the feed-forward settling time
(the registered ``swing-down-tuned``, or with ``musculo reproduce --tune``
gains found again in the same run) next to the paper's gains, in a table and
in one figure.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

from ..config.registry import REGISTRY
from ..figures.tune import plot_tuned
from ..sim.result import Result
from .claims import TUNED_SWING_DOWN

__all__ = ["FIGURE", "section"]

#: File name of the section's figure in the reproduction folder.
FIGURE = "tuned-swing-down.png"


def _row(label: str, r: Result) -> str:
    c, m = r.controller, r.metrics()
    gains = (
        f"{c.gamma:.4g} | {c.kp[0]:.4g} | {c.kv[0]:.4g} | {c.ki[0]:.4g}"
        if c.uses_feedback
        else f"{c.gamma:.4g} | - | - | -"
    )
    ts = "never" if m["settling_time_s"] is None else f"{m['settling_time_s']:.3f}"
    own = "never" if m["settling_time_own_s"] is None else f"{m['settling_time_own_s']:.3f}"
    err = "n/a" if m["final_error_m"] is None else f"{m['final_error_m'] * 1e3:.2f}"
    return f"| {label} | {gains} | {ts} | {own} | {err} | {m['peak_force_N']:.1f} | {m['mean_force_N']:.1f} |"


def section(out: Path, results: Mapping[tuple[str, str], Result], say: Callable[[str], None]) -> list[str]:
    """Write ``out/tuned-swing-down.png`` and return the report's lines on the tuned swing-down."""
    paper = results["swing-down", "proposed"]
    tuned = results[TUNED_SWING_DOWN, "proposed"]
    ff = results["swing-down", "feedforward"]
    plot_tuned(
        [paper, tuned, ff],
        ["proposed, paper's gains", "proposed, tuned gains", "feed-forward"],
        title="swing-down: paper's gains and gains tuned to equal settling times",
        path=out / FIGURE,
    )
    say(f"figure {FIGURE}: swing-down, paper's and tuned gains")
    tp, tt = paper.metrics(), tuned.metrics()
    tf = ff.metrics()["settling_time_own_s"]
    ratio = tt["peak_force_N"] / tp["peak_force_N"]
    if tuned.controller.gamma > 2 * paper.controller.gamma:
        cost = (
            f"The tuned controller settles when the feed-forward one does, but only by a large internal "
            f"force (gamma {tuned.controller.gamma:.0f} N against {paper.controller.gamma:.0f} N): its "
            f"peak tension is {ratio:.1f} times the paper's gains'. The camera's "
            f"{paper.controller.delay:g} s delay makes fast feedback overshoot, so the search buys speed "
            "with the undelayed stiffness of the internal force."
        )
    else:
        cost = f"The tuned controller's peak tension is {ratio:.2f} times the paper's gains'."
    registered = REGISTRY[TUNED_SWING_DOWN]().controller("proposed")
    if tuned.controller == registered:
        origin = "These are the registered gains."
    else:
        origin = (
            f"These gains were searched again in this run (`--tune`, written to `tuning/`); the "
            f"registered ones are gamma = {registered.gamma:.4g} N, Kp = {registered.kp[0]:.4g} N/m, "
            f"Kv = {registered.kv[0]:.4g} N s/m, Ki = {registered.ki[0]:.4g} N/(m s)."
        )
    return [
        "## Claim 6 with gains tuned as the paper describes",
        "",
        'The paper chose its gains "such that the 5 % settling times of all the results were equal". '
        f"With its swing-down gains the proposed controller settles in {tp['settling_time_s']:.2f} s, "
        f"the feed-forward one in {tf:.2f} s (to its own end point). The tuned gains "
        f"(scenario `{tuned.scenario.name}`: {tuned.scenario.description}) are the ones with the "
        "least peak tension the search found "
        "among those that settle at the feed-forward time within 2 % and end within 2 mm of x_d; "
        "`musculo reproduce --tune` searches again instead of reading them from the registry.",
        "",
        "| swing-down | gamma (N) | Kp (N/m) | Kv (N s/m) | Ki (N/(m s)) | 5 % settling (s) "
        "| settling to own end (s) | final error (mm) | peak tension (N) | mean tension (N) |",
        "|---|---|---|---|---|---|---|---|---|---|",
        _row("proposed, paper's gains", paper),
        _row("proposed, tuned gains", tuned),
        _row("feed-forward", ff),
        "",
        f"{cost} {origin}",
        "",
        f"![swing-down: paper's gains and tuned gains, distance to x_d and largest tension]({FIGURE})",
    ]
