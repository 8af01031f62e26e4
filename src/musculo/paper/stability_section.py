"""The reproduction's section "Delay and stability": how late may the camera be?

For each paper scenario with the proposed controller, :func:`stability_section`
computes the exact local stability of the sampled, delayed loop at its
equilibrium (:func:`musculo.analysis.stability.stability`): the decay time
at the paper's T = 0.3 s, the delay margin (searched up to
:data:`MAX_DELAY_S`), and a delay x gamma chart (:data:`CHART`). It then
runs the swing-down from x0 (:data:`BASIN_DURATION` s each, all cores) at
delays in steps of :data:`BASIN_STEP` up to its local margin, to set the
margin against what the simulated runs from x0 show. It writes
``stability.csv`` (one row per scenario) and ``stability-<scenario>.png``
(the charts) and returns its part of ``report.md``.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from ..analysis.stability import stability, stability_chart
from ..config.load import load_scenario
from ..config.registry import PAPER_SCENARIOS
from ..files import write_text
from ..run import simulate
from ..sim.result import Result

__all__ = ["BASIN", "CHART", "MAX_DELAY_S", "basin_runs", "stability_rows", "stability_section"]

#: The longest delay the margins are searched to, s.
MAX_DELAY_S = 30.0
#: The charts: delay (s) against gamma (N), 10 x 10 (about 1 s each).
CHART = {
    "x": ("controller.delay", np.round(np.linspace(0.0, 0.63, 10), 12)),
    "y": ("controller.gamma", np.linspace(60.0, 285.0, 10)),
}
#: The runs from x0 set against the local margin: the scenario, their length (s), the delay step (s),
#: how many steps below the margin, and the end-point error (m) under which a run has come to x_d.
BASIN = {"scenario": "swing-down", "duration": 150.0, "step": 0.01, "steps": 4, "tolerance": 1e-3}
BASIN_DURATION = BASIN["duration"]
BASIN_STEP = BASIN["step"]


def stability_rows() -> list[dict]:
    """One row per paper scenario, proposed controller: verdict at T = 0.3 s and the delay margin."""
    rows = []
    for name in PAPER_SCENARIOS:
        r = stability(name, "proposed", margin=True, max_delay=MAX_DELAY_S)
        m = r.margin
        rows.append(
            {
                "scenario": name,
                "delay_s": r.delay_s,
                "stable": r.stable,
                "spectral_radius": r.spectral_radius,
                "decay_time_s": r.decay_time_s,
                "dominant_hz": float(r.frequencies_hz[0]),
                "margin_s": m.margin_s,
                "margin_samples": m.margin_samples,
                "returns": m.returns,
                "crossings_hz": m.crossings_hz,
                "limits": r.limits,
                "result": r,
            }
        )
    return rows


def basin_runs(margin_s: float) -> list[tuple[float, bool]]:
    """(delay, came to x_d) for runs from x0 at the delays up to ``margin_s`` in steps of :data:`BASIN_STEP`.

    A run has come to x_d when it did not diverge, its final error is under
    ``BASIN["tolerance"]`` and it is at rest (SPEC sec. 9).
    """
    b = BASIN
    period = load_scenario(b["scenario"]).sim.control_period
    top = math.floor(margin_s / b["step"] + 1e-9) * b["step"]
    delays = [round(top - i * b["step"], 12) for i in range(b["steps"])][::-1]
    delays = [round(round(t / period) * period, 12) for t in delays if t > 0]
    base = load_scenario(b["scenario"]).with_overrides({"task.duration": b["duration"]})
    out = []
    for t in delays:
        # four runs of a fraction of a second each: one by one (the batch would compile for them)
        row = simulate(base.with_overrides({"controller.delay": t}), "proposed").metrics()
        came = (
            not row["diverged"]
            and row["final_error_m"] is not None
            and row["final_error_m"] < b["tolerance"]
            and bool(row["at_rest"])
        )
        out.append((t, came))
    return out


def _csv(rows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    keys = ["scenario", "delay_s", "stable", "spectral_radius", "decay_time_s", "dominant_hz", "margin_s"]
    w.writerow([*keys, "margin_samples", "stability_returns"])
    for r in rows:
        w.writerow([*(r[k] for k in keys), r["margin_samples"], r["returns"]])
    return buf.getvalue()


def _margin_cell(r) -> str:
    m = r["result"].margin
    if m.margin_samples is None:
        return "unstable at T = 0"
    if m.beyond:
        return f"> {m.searched_s:g} s"
    return f"{m.margin_s:.3f} s" + (" (returns later)" if m.returns else "")


def stability_section(
    out: Path, results: Mapping[tuple[str, str], Result], say: Callable[[str], None]
) -> list[str]:
    """The section "Delay and stability" of ``report.md`` (see the module docstring); writes its files."""
    rows = stability_rows()
    write_text(out / "stability.csv", _csv(rows))
    say("stability: verdicts and delay margins of " + ", ".join(r["scenario"] for r in rows))
    figures = []
    for name in PAPER_SCENARIOS:
        chart = stability_chart(name, "proposed", **CHART)
        figure = f"stability-{name}.png"
        chart.plot(path=out / figure)
        figures.append((name, figure, chart))
    say("stability charts " + ", ".join(f for _, f, _ in figures))
    by = {r["scenario"]: r for r in rows}
    basin = by[BASIN["scenario"]]
    runs = basin_runs(basin["margin_s"])
    came = [t for t, ok in runs if ok]
    missed = [t for t, ok in runs if not ok]
    say(f"stability: {len(runs)} runs of {BASIN['scenario']} from x0 below its local margin")
    lines = [
        "## Delay and stability",
        "",
        "The loop musculo simulates is a sampled-data system: a delay of D = T / Ts whole samples, a "
        "zero-order hold, an integral summed per sample. Near its equilibrium (the arm at rest at x_d, "
        "the integral at its steady value) it is a linear map of finite dimension, 4 (D + 1) + 2, "
        "whose eigenvalues decide local stability exactly and give the decay time -Ts / ln rho "
        "(docs/SPEC.md sec. 10; `musculo stability SCENARIO --delay-margin`). Every number comes from "
        "the equations the kernel integrates, linearised by central differences. Proposed "
        "controller, paper gains:",
        "",
        "| scenario | rho at T = 0.3 s | decay time at T = 0.3 s | slowest mode | delay margin | "
        "lost to | crossing frequencies |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        hz = ", ".join(f"{f:.3g}" for f in r["crossings_hz"]) or "none"
        lost = r["result"].margin.lost_hz
        lines.append(
            f"| {r['scenario']} | {r['spectral_radius']:.7f} | {r['decay_time_s']:.2f} s | "
            f"{r['dominant_hz']:.2g} Hz | {_margin_cell(r)} | "
            + ("-" if lost is None else f"a {lost:.3g} Hz oscillation")
            + f" | {hz} Hz |"
        )
    limited = [f"{r['scenario']}: {r['limits'][0]}" for r in rows if r["limits"]]
    lines += [
        "",
        "The slowest mode at T = 0.3 s is the integral's (0 Hz): it sets the decay time. The delay "
        "margin is the longest delay up to which the equilibrium stays stable, searched over every "
        f"delay up to {MAX_DELAY_S:g} s at once (eigenvalues cross the unit circle only at the listed "
        "frequencies, where the loop's gain crosses 1; 'lost to' is the pair that leaves first); "
        "stability does not return at longer delays in that range"
        + (" except where marked" if any(r["returns"] for r in rows) else "")
        + ".",
    ]
    if limited:
        lines += ["", "At the equilibrium " + "; ".join(limited) + "."]
    sentence = (
        f"Simulated from x0 ({BASIN['duration']:g} s per run), the {BASIN['scenario']} comes to x_d "
        + (f"at every delay tried up to {max(came):.2f} s" if came else "at none of the delays tried")
        + (
            f" but not at {', '.join(f'{t:.2f}' for t in missed)} s, although its equilibrium is locally "
            f"stable up to {basin['margin_s']:.3f} s: there the start lies outside the equilibrium's basin, "
            "which ends before the local margin."
            if missed
            else f", as far as its local margin of {basin['margin_s']:.3f} s."
        )
    )
    lines += ["", sentence, ""]
    for name, figure, chart in figures:
        lines += [f"![{name}: local stability over delay and gamma]({figure})", "", chart.summary() + ".", ""]
    return lines
