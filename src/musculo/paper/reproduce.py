"""Reproduce the paper: every scenario, both controllers, Fig. 3-14, metrics, claims.

:func:`reproduce` runs the paper's scenarios (:data:`musculo.config.registry.PAPER_SCENARIOS`)
with its two controllers and the extra runs the claims need
(:data:`musculo.paper.claims.REQUIRED_RUNS`), then writes into one directory:

* ``fig03.png`` ... ``fig14.png``: per scenario, in the paper's order,
  end-point position, end-point velocity, muscle tensions, end-point path;
* ``metrics.csv`` and ``metrics.md``: one row per run, one column per metric;
* ``report.md``: the claims of the paper (SPEC sec. 7), whether this run
  shows each of them and the numbers that decide, then figures and table;
* ``runs/<scenario>-<controller>/``: each run's ``trajectory.csv`` and
  ``metrics.json``.
* what the sections of :data:`SECTIONS` write: the feed-forward's field
  (``field-map.png``, ``field-map.csv``, ``erratum.png``,
  :mod:`musculo.paper.field_section`), delay and stability
  (``stability.csv``, ``stability-<scenario>.png``,
  :mod:`musculo.paper.stability_section`).

The command line's ``musculo reproduce`` calls this function.
"""

from __future__ import annotations

import contextlib
import csv
import io
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from ..config.load import load_scenario
from ..config.registry import PAPER_CONTROLLERS, PAPER_SCENARIOS
from ..figures.plots import plot_path, plot_position, plot_tension, plot_velocity
from ..files import remove_leftovers, write_text
from ..run import simulate
from ..sim.metrics import METRIC_KEYS, REST_SPEED_M_S
from ..sim.result import Result
from ..version import __version__
from . import claims, tune_section
from ._warm import AFTER, Warmer
from .atlas_section import atlas_section
from .field_section import field_section
from .hill_section import hill_section
from .stability_section import stability_section

__all__ = ["FIGURES", "FIRST_FIGURE", "figure_number", "print_to_stderr", "reproduce", "runs_to_make"]

#: The paper's per-scenario figures, in its order: (kind, what it shows, plot function).
FIGURES = (
    ("position", "end-point position", plot_position),
    ("velocity", "end-point velocity", plot_velocity),
    ("tension", "muscle tensions", plot_tension),
    ("path", "end-point path", plot_path),
)
#: Number of the paper's first result figure (Fig. 3: swing-up, position).
FIRST_FIGURE = 3


def print_to_stderr(message: str) -> None:
    """Default progress sink: one line on standard error, flushed."""
    print(message, file=sys.stderr, flush=True)


def figure_number(scenario: str, kind: str) -> int:
    """The paper's figure number of one plot, e.g. ``("swing-down", "velocity") -> 8``."""
    kinds = [k for k, _, _ in FIGURES]
    return FIRST_FIGURE + len(FIGURES) * PAPER_SCENARIOS.index(scenario) + kinds.index(kind)


def runs_to_make() -> list[tuple[str, str]]:
    """(scenario, controller) pairs to simulate: the paper's runs, then the claims' extra ones."""
    runs = [(s, c) for s in PAPER_SCENARIOS for c in PAPER_CONTROLLERS]
    for key in claims.REQUIRED_RUNS:
        if key not in runs:
            runs.append(key)
    return runs


def _fmt(value, digits: int = 4) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    return f"{value:.{digits}g}"


def _write_metrics(out: Path, results: Mapping[tuple[str, str], Result]) -> None:
    header = ["scenario", "controller", *METRIC_KEYS]
    buf = io.StringIO(newline="")
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for (name, kind), result in results.items():
        m = result.metrics()
        writer.writerow([name, kind, *("" if m[k] is None else m[k] for k in METRIC_KEYS)])
    write_text(out / "metrics.csv", buf.getvalue())
    write_text(out / "metrics.md", _metrics_table(results) + "\n")


#: Metrics of the end point that describe a resting arm: marked for a run still moving.
_AT_END = ("final_error_m", "steady_state_error_m")


def _cell(m: Mapping, key: str) -> str:
    """One metric as shown in metrics.md and report.md; a run still moving is marked as such."""
    if m.get("at_rest") is False:
        if key == "settling_time_own_s":
            return "not at rest"
        if key in _AT_END:
            return f"{_fmt(m[key])} (moving)"
    return _fmt(m[key])


#: The report's names of the metrics, with their units (the values are SI, as in metrics.csv).
METRIC_HEADERS = {
    "final_error_m": "final error (m)",
    "steady_state_error_m": "steady-state error (m)",
    "settling_time_s": "5 % settling (s)",
    "settling_time_own_s": "settling to own end (s)",
    "overshoot_m": "overshoot (m)",
    "peak_force_N": "peak tension (N)",
    "mean_force_N": "mean tension (N)",
    "saturated_fraction": "saturated fraction (of samples)",
    "pull_clips": "pull clips (count)",
    "diverged": "diverged",
    "end_speed_m_s": "end speed (m/s)",
    "at_rest": "at rest",
    "infeasible_fraction": "infeasible fraction (of sample-muscle pairs)",
}
#: What each metric of the report's table is (report.md says it under the table).
METRIC_MEANINGS = (
    "*final error*: |x - x_d| at the end of the run; *steady-state error*: its mean over the last second",
    "*5 % settling*: the time after which |x - x_d| stays within 5 % of |x0 - x_d| (n/a: never); "
    "*settling to own end*: the same about the run's own end point",
    "*overshoot*: the largest travel beyond x_d along the line from x0 to x_d",
    "*peak* and *mean tension*: over all muscles and samples",
    "*saturated fraction*: the share of control samples at which the output limit acted, the scale v "
    "of eq. 18 below 1 (0 without a limit, and for the clipped feed-forward, which clips instead of scaling)",
    "*pull clips*: how many (sample, muscle) tensions the controller asked to be negative and the "
    "pull-only muscles set to 0",
    "*end speed*: the mean end-point speed over the last second; *at rest*: at most "
    f"{1e3 * REST_SPEED_M_S:g} mm/s",
    "*infeasible fraction*: with Hill-type muscles, the share of (sample, muscle) pairs whose desired "
    "tension the muscle could not produce there (n/a for ideal muscles)",
)


def _metrics_table(
    results: Mapping[tuple[str, str], Result], headers: Mapping[str, str] | None = None
) -> str:
    """One row per run; columns named as in metrics.csv, or by ``headers`` (with their units)."""
    header = ["scenario", "controller", *((headers or {}).get(k, k) for k in METRIC_KEYS)]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for (name, kind), result in results.items():
        m = result.metrics()
        lines.append("| " + " | ".join([name, kind, *(_cell(m, k) for k in METRIC_KEYS)]) + " |")
    return "\n".join(lines)


def _claim_label(check: claims.ClaimCheck) -> str:
    """A claim's number as the report shows it: ``6``, or ``6 (tuned gains)`` for its second test."""
    return str(check.number) if check.gains == "paper" else f"{check.number} (tuned gains)"


def _controller_line(result: Result) -> str:
    c = result.controller
    parts = [f"gamma = {c.gamma:g} N"] if c.uses_feedforward else ["no feed-forward"]
    if c.uses_feedback:
        parts.append(
            f"Kp = {c.kp[0]:g} N/m, Kv = {c.kv[0]:g} N s/m, Ki = {c.ki[0]:g} N/(m s), T = {c.delay:g} s"
        )
    if c.alpha_max is not None:
        parts.append(f"alpha_max = {c.alpha_max:g} N ({c.saturation})")
    return f"{c.kind}: " + ", ".join(parts)


#: Sections beyond the paper's figures, in report order. Each is called as
#: ``section(out, results, say)`` with the output folder, the paper runs
#: ``{(scenario, kind): Result}`` and the progress sink; it writes its own
#: files into ``out`` and returns its lines of ``report.md`` (Markdown,
#: starting with a ``## `` heading).
SECTIONS: tuple[Callable[[Path, Mapping[tuple[str, str], Result], Callable[[str], None]], list[str]], ...] = (
    tune_section.section,
    field_section,
    stability_section,
    hill_section,
    atlas_section,
)


def _report(
    out: Path,
    results: Mapping[tuple[str, str], Result],
    checks: Sequence[claims.ClaimCheck],
    figures: Mapping[tuple[str, str], str],
    extra: Sequence[str] = (),
) -> Path:
    paper = [c for c in checks if c.gains == "paper"]
    shown = sum(c.shown for c in paper)
    tuned = [c for c in checks if c.gains != "paper"]
    tuned_text = "".join(
        f" With gains tuned as the paper describes, claim {c.number} is "
        + ("shown." if c.shown else "not shown.")
        for c in tuned
    )
    lines = [
        "# Reproduction: set-point control of a musculoskeletal arm under gravity",
        "",
        f"Written by `musculo reproduce` (musculo {__version__}). Every run is simulated with the "
        "built-in plant: two links, six muscles as site-to-site lines (muscle 5 with the sign "
        "erratum of docs/SPEC.md sec. 3), control period 1 ms, camera delay T = 0.3 s, 10 s per run. "
        "The true plant uses Table 1 of the paper, the controllers the estimates of Table 3.",
        "",
        "## Claims of the paper",
        "",
        f"This run shows {shown} of the {len(paper)} claims with the paper's gains.{tuned_text}",
        "",
        "| # | claim | shown | evidence |",
        "|---|---|---|---|",
    ]
    for c in checks:
        lines.append(
            f"| {_claim_label(c)} | {c.statement} | {'yes' if c.shown else '**no**'} | {c.evidence} |"
        )
    lines += [
        "",
        "## Metrics",
        "",
        "Errors in m, times in s, tensions in N, speeds in m/s (as in `metrics.csv`); `n/a`: the run "
        f"never settles. *moving* and *not at rest*: the arm has not come to rest (mean end-point speed "
        f"over the last second above {1e3 * REST_SPEED_M_S:g} mm/s), so its final error is one moment of "
        "a swing and it has no end of its own to settle to. Each run's "
        "trajectory and metrics are under `runs/<scenario>-<controller>/`.",
        "",
        _metrics_table(results, METRIC_HEADERS),
        "",
        *[f"- {meaning}." for meaning in METRIC_MEANINGS],
        "",
    ]
    for name in PAPER_SCENARIOS:
        scenario = load_scenario(name)
        first = figure_number(name, FIGURES[0][0])
        lines += [
            f"## {name} (Fig. {first}-{first + len(FIGURES) - 1})",
            "",
            f"{scenario.description}. x0 = {list(scenario.task.x0)} m, x_d = {list(scenario.task.xd)} m.",
            "",
        ]
        lines += [f"- {_controller_line(results[name, kind])}" for kind in PAPER_CONTROLLERS]
        lines.append("")
        for kind, what, _ in FIGURES:
            if (name, kind) in figures:
                lines += [f"![Fig. {figure_number(name, kind)}: {name}, {what}]({figures[name, kind]})", ""]
    lines += list(extra)
    path = out / "report.md"
    write_text(path, "\n".join(lines))
    return path


def _retune(out: Path, say: Callable[[str], None], options: Mapping[str, Any]) -> Result:
    """Search the tuned swing-down's gains again (``--tune``); writes ``out/tuning/``."""
    from ..analysis.tune import tune

    say("tuning swing-down to the feed-forward settling time (--tune)")
    kwargs = {"seed": 0, **options}
    tuning = tune("swing-down", match="feedforward", progress=say, **kwargs)
    tuning.save(out / "tuning")
    say(
        f"tuned: gamma {tuning.controller.gamma:.4g} N, settling {tuning.settling_time_s:.3f} s, "
        f"peak tension {tuning.peak_force_N:.1f} N ({tuning.evaluations} runs)"
    )
    return simulate(tuning.scenario, "proposed")


def reproduce(
    out_dir: str | Path = "reproduction",
    progress: Callable[[str], None] = print_to_stderr,
    *,
    tune: bool | Mapping[str, Any] = False,
    sections: Sequence[Callable[..., list[str]]] | None = None,
    figures: bool = True,
) -> Path:
    """Run the paper's simulations and write figures, metrics and a report.

    Parameters
    ----------
    out_dir : str or Path
        Directory to write into (created; files in it are replaced, each
        whole, so a killed reproduction leaves old or new files, never half
        of one; its hidden temporaries are removed by the next run).
    progress : callable
        Receives one line per run and per figure, with the elapsed time in s.
    tune : bool
        Search the tuned swing-down's gains again (``musculo tune swing-down
        --match feedforward --seed 0``, some seconds) instead of taking the
        registered ``swing-down-tuned``; the search is written to ``out/tuning/``.
        A dict is passed on to :func:`musculo.tune` (``budget``, ``seed``, ``box``...).
    sections : sequence of callables, optional
        The report's sections beyond the paper's figures, each as in
        :data:`SECTIONS`; default all of them. A subset (``()``: none) makes a
        partial reproduction in a fraction of the time, for a caller that
        needs only some of it.
    figures : bool
        Draw the paper's figures (Fig. 3-14, about a third of the time of a
        whole reproduction) and link them in the report; False leaves them out,
        for a partial reproduction that needs only its sections.

    Returns
    -------
    Path
        The path of ``report.md``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # the hidden temporaries of a reproduction killed mid-write (never read)
    for folder in (out, *(out / "runs").glob("*/")):
        remove_leftovers(folder)
    start = time.perf_counter()

    def say(message: str) -> None:
        progress(f"[{time.perf_counter() - start:6.2f} s] {message}")

    todo = runs_to_make()
    # the first run loads the compiled kernels; on a cold numba cache it compiles them first
    say(
        f"simulating {len(todo)} paper runs; the first loads the compiled kernels "
        "(compiling them, once, takes some 20 s on a cold cache)"
    )
    # the later sections' kernels compile in a second process meanwhile (for all of them)
    with Warmer() if sections is None else contextlib.nullcontext() as warmer:
        return _reproduce(out, say, todo, tune, sections, warmer, figures)


#: The step of the second process (:mod:`musculo.paper._warm`) that compiles each section's kernels.
_WARMED = {
    field_section: "field",
    stability_section: "stability",
    hill_section: "hill",
}


def _in_order(sections: Sequence, warmer: Warmer | None) -> list:
    """The order to run ``sections`` in: while a second process compiles, last those it compiles last.

    The second process compiles the kernels of :data:`musculo.paper._warm.AFTER` (the field's)
    only once the ideal loop is cached (after the first paper run), and after its other steps; the
    sections whose kernels it has compiled by then run first, so that the reproduction does not
    compile the field's kernels itself while the second process compiles them too.
    """
    if warmer is None or not warmer.running:
        return list(sections)
    late = [s for s in sections if _WARMED.get(s) in AFTER]
    return [s for s in sections if s not in late] + late


def _reproduce(out, say, todo, tune, sections, warmer, draw) -> Path:
    results: dict[tuple[str, str], Result] = {}
    for name, kind in todo:
        if tune and (name, kind) == (claims.TUNED_SWING_DOWN, "proposed"):
            result = _retune(out, say, tune if isinstance(tune, Mapping) else {})
        else:
            result = simulate(name, kind)
        result.save(out / "runs" / f"{name}-{kind}")
        results[name, kind] = result
        if warmer is not None:
            warmer.loop_ready()
        m = result.metrics()
        status = "DIVERGED" if result.diverged else f"final error {_fmt(m['final_error_m'])} m"
        if m["at_rest"] is False:
            status += f", NOT AT REST (end speed {_fmt(m['end_speed_m_s'], 2)} m/s)"
        say(f"run {name} / {kind}: {status}, peak tension {_fmt(m['peak_force_N'])} N")

    figures: dict[tuple[str, str], str] = {}
    for name in PAPER_SCENARIOS if draw else ():
        runs = [results[name, kind] for kind in PAPER_CONTROLLERS]
        for kind, what, plot in FIGURES:
            number = figure_number(name, kind)
            filename = f"fig{number:02d}.png"
            plot(runs, title=f"Fig. {number}: {name}, {what}", path=out / filename)
            figures[name, kind] = filename
            say(f"figure {filename}: {name}, {what}")

    _write_metrics(out, results)
    checks = claims.evaluate(results)
    chosen = SECTIONS if sections is None else sections
    lines: dict = {}
    for section in _in_order(chosen, warmer):
        if warmer is not None and section in _WARMED:
            # the second process may be compiling this section's kernels right now
            warmer.wait_for(_WARMED[section])
        lines[section] = section(out, results, say)
    # the report's sections in their own order, whatever order they ran in
    extra = [line for section in chosen for line in ("", *lines[section])]
    report = _report(out, results, checks, figures, extra)
    paper = [c for c in checks if c.gains == "paper"]
    say(f"report: {sum(c.shown for c in paper)} of {len(paper)} claims shown with the paper's gains")
    return report
