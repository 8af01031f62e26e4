"""The reproduction's Hill-muscle section: the paper's runs with MuJoCo's muscle model (SPEC sec. 4b).

:func:`hill_section` reruns every run the claims need with the default
Hill-type muscles (``[muscles.hill]`` with no keys) under both activation
mappings, and writes into the reproduction folder:

* ``hill-metrics.md``: the paper's runs with ideal and Hill-type muscles;
* ``hill-endpoint.png``: the end point's distance to x_d over time, per
  scenario, ideal against both mappings;
* ``hill-muscles.png``: produced tensions and activations of the swing-up
  with the proposed controller, under both mappings;

and returns its part of ``report.md``: the table, the figures, and the
paper's claims judged again on the Hill-type runs.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..config.hill import ACTIVATIONS
from ..config.load import load_scenario
from ..config.registry import PAPER_CONTROLLERS, PAPER_SCENARIOS
from ..files import replacing, write_text
from ..run import simulate
from ..sim.result import Result
from . import claims

__all__ = ["hill_runs", "hill_section"]

_COLOURS = {"ideal": "#495057", "inverse": "#1c7ed6", "proportional": "#e8590c"}
_COLUMNS = (
    ("final_error_m", "final error (mm)", 1e3),
    ("settling_time_s", "5 % settling (s)", 1.0),
    ("overshoot_m", "overshoot (mm)", 1e3),
    ("peak_force_N", "peak tension (N)", 1.0),
    ("mean_force_N", "mean tension (N)", 1.0),
    ("infeasible_fraction", "infeasible (%)", 100.0),
)


def hill_runs(mapping: str) -> dict[tuple[str, str], Result]:
    """Every run the claims need, with default Hill-type muscles and activation ``mapping``."""
    out = {}
    for name, kind in claims.REQUIRED_RUNS:
        scenario = load_scenario(name).with_overrides(
            {"muscles.hill": {}, "controller.activation": mapping}, controller=kind
        )
        out[name, kind] = simulate(scenario, kind)
    return out


def _cell(value, scale: float) -> str:
    return "n/a" if value is None else f"{value * scale:.1f}"


def _table(sets: Mapping[str, Mapping[tuple[str, str], Result]]) -> list[str]:
    lines = [
        "| scenario | controller | muscles | " + " | ".join(c[1] for c in _COLUMNS) + " |",
        "|---" * (3 + len(_COLUMNS)) + "|",
    ]
    for name in PAPER_SCENARIOS:
        for kind in PAPER_CONTROLLERS:
            for label, runs in sets.items():
                m = runs[name, kind].metrics()
                cells = [_cell(m[key], scale) for key, _, scale in _COLUMNS]
                lines.append(f"| {name} | {kind} | {label} | " + " | ".join(cells) + " |")
    return lines


def _save(fig: Figure, path: Path) -> None:
    with replacing(path) as tmp:
        fig.savefig(tmp, format="png")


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
    _save(fig, path)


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
    _save(fig, path)


def hill_section(
    out: Path, results: Mapping[tuple[str, str], Result], say: Callable[[str], None]
) -> list[str]:
    """The Hill-muscle section of ``report.md`` (see the module docstring); writes its files."""
    sets: dict[str, Mapping[tuple[str, str], Result]] = {"ideal": results}
    for mapping in ACTIVATIONS:
        sets[f"Hill, {mapping}"] = hill_runs(mapping)
        say(f"Hill-type muscles, {mapping} mapping: {len(claims.REQUIRED_RUNS)} runs")
    table = _table(sets)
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
        "desired tension lay outside what the muscle could produce there.",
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
        for checks in judged.values():
            c = checks[i]
            cells.append(("yes" if c.shown else "**no**") + f": {c.evidence}")
        label = f"claim {check.number}" + (" (tuned gains)" if check.gains == "tuned" else "")
        lines.append(f"| {label} | {'yes' if check.shown else '**no**'} | " + " | ".join(cells) + " |")
    return lines
