"""The reproduction's Hill-muscle section: the paper's runs with MuJoCo's muscle model (SPEC sec. 4b).

:func:`hill_section` reruns every run the claims need with the default
Hill-type muscles (``[muscles.hill]`` with no keys) under both activation
mappings, and writes into the reproduction folder:

* ``hill-metrics.md``: every run the claims need, with ideal and Hill-type
  muscles, and a note on each Hill-type run whose muscles could not produce
  the desired tensions (infeasible) or left their length ranges;
* ``hill-endpoint.png``: the end point's distance to x_d over time, per
  scenario, ideal against both mappings;
* ``hill-muscles.png``: produced tensions and activations of the swing-up
  with the proposed controller, under both mappings;

and returns its part of ``report.md``: the table, the figures, and the
paper's claims judged again on the Hill-type runs, each judgement that reads
a run with such a note saying so.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..config.hill_params import ACTIVATIONS
from ..config.load import load_scenario
from ..config.registry import PAPER_CONTROLLERS, PAPER_SCENARIOS
from ..errors import SetupWarning
from ..figures.saving import write_png
from ..files import write_text
from ..run import simulate
from ..sim.result import Result
from . import claims

__all__ = ["hill_notes", "hill_runs", "hill_section"]

_COLOURS = {"ideal": "#495057", "inverse": "#1c7ed6", "proportional": "#e8590c"}
_COLUMNS = (
    ("final_error_m", "final error (mm)", 1e3),
    ("settling_time_s", "5 % settling (s)", 1.0),
    ("overshoot_m", "overshoot (mm)", 1e3),
    ("peak_force_N", "peak tension (N)", 1.0),
    ("mean_force_N", "mean tension (N)", 1.0),
    ("infeasible_fraction", "infeasible (%)", 100.0),
)


def _hill_scenario(name: str, kind: str, mapping: str):
    return load_scenario(name).with_overrides(
        {"muscles.hill": {}, "controller.activation": mapping}, controller=kind
    )


def hill_runs(mapping: str) -> dict[tuple[str, str], Result]:
    """Every run the claims need, with default Hill-type muscles and activation ``mapping``.

    A run whose muscles leave their length ranges warns (SetupWarning), as any run does.
    """
    return {
        (name, kind): simulate(_hill_scenario(name, kind, mapping), kind)
        for name, kind in claims.REQUIRED_RUNS
    }


def _noted_runs(mapping: str) -> tuple[dict[tuple[str, str], Result], dict[tuple[str, str], list[str]]]:
    """:func:`hill_runs`, with each run's set-up warnings kept for the report instead of printed."""
    runs, warned = {}, {}
    for name, kind in claims.REQUIRED_RUNS:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", SetupWarning)
            runs[name, kind] = simulate(_hill_scenario(name, kind, mapping), kind)
        warned[name, kind] = []
        for w in caught:
            if isinstance(w.message, SetupWarning):
                warned[name, kind].append(w.message.problem)
            else:  # not ours to keep
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return runs, warned


def hill_notes(result: Result, warned: list[str] = ()) -> list[str]:
    """What a reader must know before reading a Hill-type run's numbers, as short phrases.

    The share of (sample, muscle) pairs whose desired tension the muscle
    could not produce (``infeasible_fraction``: all of them, the run is
    saturated), and the set-up warnings ``warned`` during the run (muscles
    that left their length ranges).
    """
    notes = []
    frac = result.metrics()["infeasible_fraction"]
    if frac and frac >= 1.0:
        notes.append("saturated: every desired tension infeasible")
    elif frac:
        notes.append(f"desired tension infeasible on {100 * frac:.1f} % of (sample, muscle) pairs")
    if any("outside its length range" in w for w in warned):
        notes.append("muscles left their length ranges (the arm swung beyond the joint range they cover)")
    return notes


def _cell(value, scale: float) -> str:
    return "n/a" if value is None else f"{value * scale:.1f}"


def _table(sets: Mapping[str, Mapping[tuple[str, str], Result]], notes) -> list[str]:
    lines = [
        "| scenario | controller | muscles | " + " | ".join(c[1] for c in _COLUMNS) + " | note |",
        "|---" * (4 + len(_COLUMNS)) + "|",
    ]
    for name, kind in claims.REQUIRED_RUNS:
        for label, runs in sets.items():
            m = runs[name, kind].metrics()
            cells = [_cell(m[key], scale) for key, _, scale in _COLUMNS]
            note = "; ".join(notes.get(label, {}).get((name, kind), ()))
            lines.append(f"| {name} | {kind} | {label} | " + " | ".join(cells) + f" | {note} |")
    return lines


def _endpoint_figure(sets, path: Path) -> None:
    fig = Figure(figsize=(11.0, 3.8), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(PAPER_SCENARIOS), sharey=True)
    for ax, name in zip(axes, PAPER_SCENARIOS, strict=True):
        for label, runs in sets.items():
            for kind, style in zip(PAPER_CONTROLLERS, ("-", "--"), strict=True):
                r = runs[name, kind]
                err = np.linalg.norm(r.x - np.asarray(r.scenario.task.xd), axis=1)
                ax.plot(r.t, err * 1e3, style, color=_COLOURS[label.split()[-1]], label=f"{kind}, {label}")
        ax.set_title(name, loc="left")
        ax.set_yscale("log")
        ax.set_xlabel("time (s)")
        ax.grid(True, alpha=0.3)
        ax.margins(x=0)
    axes[0].set_ylabel("|x - x_d| (mm)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, frameon=False)
    fig.suptitle("End-point error: ideal and Hill-type muscles", fontweight="bold")
    write_png(fig, path, dpi=None)


def _muscle_figure(sets, path: Path) -> None:
    fig = Figure(figsize=(10.0, 6.0), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(ACTIVATIONS), sharex=True, sharey="row")
    for c, mapping in enumerate(ACTIVATIONS):
        r = sets[f"Hill, {mapping}"]["swing-up", "proposed"]
        for j, muscle in enumerate(r.muscle_names):
            axes[0, c].plot(r.t, r.alpha[:, j], label=muscle.replace("_", " "))
            axes[1, c].plot(r.t, r.act[:, j])
        axes[0, c].set_title(f"swing-up, proposed, {mapping} mapping", loc="left")
        axes[1, c].set_xlabel("time (s)")
        for ax in axes[:, c]:
            ax.grid(True, alpha=0.3)
            ax.margins(x=0)
    axes[0, 0].set_ylabel("produced tension (N)")
    axes[1, 0].set_ylabel("activation")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, frameon=False)
    write_png(fig, path, dpi=None)


def hill_section(
    out: Path, results: Mapping[tuple[str, str], Result], say: Callable[[str], None]
) -> list[str]:
    """The Hill-muscle section of ``report.md`` (see the module docstring); writes its files."""
    sets: dict[str, Mapping[tuple[str, str], Result]] = {"ideal": results}
    notes: dict[str, dict[tuple[str, str], list[str]]] = {}
    for mapping in ACTIVATIONS:
        label = f"Hill, {mapping}"
        sets[label], warned = _noted_runs(mapping)
        notes[label] = {key: hill_notes(r, warned[key]) for key, r in sets[label].items()}
        say(f"Hill-type muscles, {mapping} mapping: {len(claims.REQUIRED_RUNS)} runs")
    table = _table(sets, notes)
    write_text(out / "hill-metrics.md", "\n".join(table) + "\n")
    _endpoint_figure(sets, out / "hill-endpoint.png")
    _muscle_figure(sets, out / "hill-muscles.png")
    say("figures hill-endpoint.png, hill-muscles.png")
    ideal = claims.evaluate(results)
    judged = {label: claims.evaluate(runs) for label, runs in sets.items() if label != "ideal"}
    lines = [
        "## Hill-type muscles (MuJoCo's muscle model)",
        "",
        "The same runs with every muscle a Hill-type muscle (docs/SPEC.md sec. 4b: F0 = 500 N, "
        "length ranges from the arm's joint range, activation time constants 10 / 40 ms), the "
        "controller unchanged; its desired tensions become muscle commands either through the "
        "muscle's force-length-velocity curves at its current length and velocity (inverse) or "
        "as alpha / F0 (proportional). Infeasible: the share of (sample, muscle) pairs whose "
        "desired tension lay outside what the muscle could produce there; a run in which every "
        "desired tension was infeasible is saturated: its muscles did not do what the controller "
        "asked, and its numbers say how the muscles failed, not how the controller works. The note "
        "column says so for every such run, and a claim judged on one says so in its cell.",
        "",
        *table,
        "",
        "![End-point error, ideal and Hill-type muscles](hill-endpoint.png)",
        "",
        "![Swing-up, proposed: produced tensions and activations](hill-muscles.png)",
        "",
        "Claims judged again on the Hill-type runs:",
        "",
        "| claim | ideal | " + " | ".join(judged) + " |",
        "|---" * (2 + len(judged)) + "|",
    ]
    for i, check in enumerate(ideal):
        cells = []
        for label, checks in judged.items():
            c = checks[i]
            flagged = [
                f"{name} / {kind} ({'; '.join(notes[label][name, kind])})"
                for name, kind in c.runs
                if notes[label][name, kind]
            ]
            warn = f" **Judged on runs with notes:** {', '.join(flagged)}." if flagged else ""
            cells.append(("yes" if c.shown else "**no**") + f": {c.evidence}.{warn}")
        label = f"claim {check.number}" + (" (tuned gains)" if check.gains == "tuned" else "")
        lines.append(f"| {label} | {'yes' if check.shown else '**no**'} | " + " | ".join(cells) + " |")
    return lines
