"""Every number in the README and the manual's pages (docs/) that comes from a run is the run's number.

The sentences about the reproduction are checked against the paper runs
(the ``paper_runs`` fixture; the metrics table itself is checked against
``musculo reproduce``'s output in tests/cli/test_cli.py), the section beyond
the paper against short batches of its 30 s examples. Change a run and
this test names the page and line to update.
"""

import re
from pathlib import Path

import numpy as np
import pytest

import musculo
from musculo.paper import claims
from musculo.sweep.grid import mass_error_study

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
#: the README and the manual's pages, by path (docs/SPEC.md is the specification: it quotes no run)
PAGES = {
    p.relative_to(ROOT).as_posix(): p.read_text(encoding="utf-8")
    for p in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    if p.name != "SPEC.md" and "_build" not in p.parts
}
UP30, DOWN30 = str(ROOT / "examples" / "swing-up-30s.toml"), str(ROOT / "examples" / "swing-down-30s.toml")


def headings(text: str) -> list[tuple[int, int, str]]:
    """(offset, level, title) of each Markdown heading of ``text``, outside fenced code blocks."""
    found, fenced, offset = [], False, 0
    for line in text.splitlines(keepends=True):
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and (m := re.match(r"(#+) (.*)", line)):
            found.append((offset, len(m.group(1)), m.group(2)))
        offset += len(line)
    return found


def section(page: str, title: str) -> str:
    """The section of ``page`` (the README or a page of docs/) whose heading starts with ``title``.

    It runs to the next heading of its level or above.
    """
    text = PAGES[page]
    marks = headings(text)
    found = [i for i, (_, _, name) in enumerate(marks) if name.startswith(title)]
    assert len(found) == 1, f"{page}: expected one heading '{title}', found {len(found)}"
    start, level, _ = marks[found[0]]
    end = next((at for at, lv, _ in marks[found[0] + 1 :] if lv <= level), None)
    return text[start:end]


def prose(text: str) -> str:
    """The text with line breaks joined, for sentences that wrap."""
    return re.sub(r"\s+", " ", text)


def number(pattern: str, text: str) -> float:
    """The one number the regular expression's group captures in ``text``."""
    found = re.findall(pattern, prose(text))
    assert len(found) == 1, f"expected one match of {pattern!r}, found {found}"
    return float(found[0])


def same_as_printed(cell: str, value: float) -> bool:
    """``value`` rounds to the number printed in ``cell``, at the cell's own precision."""
    decimals = len(cell.split(".")[1]) if "." in cell else 0
    return round(value, decimals) == float(cell)


def test_sentences_about_the_reproduction_are_the_runs(paper_runs):
    text = section("docs/getting-started.md", "The reproduction")
    checks = [c for c in claims.evaluate(paper_runs) if c.gains == "paper"]
    words = ["zero", "one", "two", "three", "four", "five", "six", "seven"]
    shown = re.findall(r"[Tt]his version shows (\w+) of (\w+):", prose(text))
    assert shown == [(words[sum(c.shown for c in checks)], words[len(checks)])]
    slow = number(r"proposed controller needs (\d+\.\d+) s against", text)
    fast = number(r"s against (\d+\.\d+) s for the feed-forward one", text)
    assert same_as_printed(f"{slow:.1f}", paper_runs["swing-down", "proposed"].metrics()["settling_time_s"])
    assert same_as_printed(
        f"{fast:.1f}", paper_runs["swing-down", "feedforward"].metrics()["settling_time_own_s"]
    )
    rest = number(r"Above (\d+) mm/s", text)
    assert rest == musculo.sim.metrics.REST_SPEED_M_S * 1e3


def test_delay_margins_are_the_runs():
    text = section("docs/analyses/sweeps.md", "Beyond the paper")
    down = musculo.load_scenario(DOWN30)
    gains = re.findall(r"swing-down gains \(Kp (\S+), Kv (\S+), Ki (\S+)\)", prose(text))
    c = down.controller("proposed")
    assert gains == [(f"{c.kp[0]:g}", f"{c.kv[0]:g}", f"{c.ki[0]:g}")]
    stable = number(r"stays stable up to T = (\d+\.\d+) s", text)
    unstable = number(r"unstable from T = (\d+\.\d+) s", text)
    margin = number(r"a margin of about (\d+\.\d+) times the paper's", text)
    delays = [round(0.3 + 0.05 * i, 2) for i in range(int(round((unstable - 0.3) / 0.05)) + 1)]
    rows = musculo.simulate_many(DOWN30, [{"controller.delay": t} for t in delays])
    assert [r["at_rest"] for r in rows[:-1]] == [True] * (len(rows) - 1), "stable up to T: at rest after 30 s"
    assert delays[-2] == stable and rows[-1]["at_rest"] is False, "unstable from T: still swinging"
    assert same_as_printed(f"{margin:.1f}", stable / c.delay)

    up = number(r"no delay up to (\d+) s destabilises", text)
    at = {
        0.3: number(r"\((\d+\.\d+) mm left after 30 s at T = 0\.3 s", text),
        up: number(r"(\d+\.\d+) mm at T = \d+ s: final errors", text),
    }
    rows = musculo.simulate_many(UP30, [{"controller.delay": t} for t in (0.3, 1.0, 2.5, up)])
    assert all(r["at_rest"] and not r["diverged"] for r in rows)
    for t, quoted in at.items():
        row = next(r for r in rows if r["controller.delay"] == t)
        assert same_as_printed(f"{quoted}", row["final_error_m"] * 1e3), f"T = {t} s: {row['final_error_m']}"


@pytest.mark.parametrize(
    "example, phrase",
    [(DOWN30, r"swing-down ends within (\d+\.\d+) mm"), (UP30, r"within (\d+) mm \(worst corner\)")],
)
def test_mass_study_is_the_runs(example, phrase):
    text = section("docs/analyses/sweeps.md", "Beyond the paper")
    full = mass_error_study(example)
    n = round(len(full.overrides) ** 0.5)
    assert re.findall(r"\((\d+) x (\d+) grid", prose(text)) == [(str(n), str(n))]
    # every fourth ratio of the study (0.5, 0.7, ..., 1.5: corners included), to stay quick
    ratios = sorted({lab["mass1_ratio"] for lab in full.labels})[::4]
    assert ratios[0] == 0.5 and ratios[-1] == 1.5
    rows = musculo.simulate_many(example, mass_error_study(example, ratios).overrides)
    assert not any(r["diverged"] for r in rows)
    worst = max(r["final_error_m"] for r in rows) * 1e3
    corners = [
        r["final_error_m"] * 1e3
        for r, lab in zip(rows, mass_error_study(example, ratios).labels, strict=True)
        if {lab["mass1_ratio"], lab["mass2_ratio"]} <= {0.5, 1.5}
    ]
    assert worst == pytest.approx(max(corners))  # the worst case is a corner of the grid
    assert same_as_printed(f"{number(phrase, text):g}", worst)


def printed(pattern: str, text: str) -> str:
    """The one number the regular expression's group captures in ``text``, as printed."""
    found = re.findall(pattern, prose(text))
    assert len(found) == 1, f"expected one match of {pattern!r}, found {found}"
    return found[0]


def test_stability_section_is_the_analysis():
    """The local stability numbers: decay times, margins, the frequencies lost to, Hill's sides, the basin."""
    from musculo.analysis.stability import _analyse
    from musculo.paper.stability_section import BASIN, basin_runs
    from musculo.sim.prepare import resolve

    text = prose(section("docs/analyses/stability.md", "How late may the camera be?"))
    rows = dict(
        (name, (decay, margin))
        for name, decay, margin in re.findall(
            r"\| `(swing-[a-z-]+)`[^|]*\| (\d+\.\d+) s \| (\d+\.\d+) s \|", text
        )
    )
    assert set(rows) == {"swing-up", "swing-down", "swing-up-limit"}
    results = {name: musculo.stability(name, margin=True) for name in rows}
    for name, (decay, margin) in rows.items():
        r = results[name]
        assert same_as_printed(decay, r.decay_time_s) and same_as_printed(margin, r.margin.margin_s), name
        assert not r.margin.returns and r.margin.searched_s == number(r"at longer delays up to (\d+) s", text)
    assert same_as_printed(printed(r"v = (0\.\d+) at rest", text), results["swing-up-limit"].equilibrium.v)
    assert number(r"(\d+) numbers at T = 0\.3 s", text) == results["swing-down"].dimension
    lost = printed(r"lost to a (\d+\.\d+) Hz oscillation;", text)
    assert same_as_printed(lost, results["swing-down"].margin.lost_hz)
    assert same_as_printed(printed(r"to a (0\.0\d+) Hz one", text), results["swing-up"].margin.lost_hz)
    # the basin: the runs from x0 just below the local margin
    runs = dict(basin_runs(results["swing-down"].margin.margin_s))
    assert BASIN["duration"] == number(r"Run from x0 for (\d+) s", text)
    came = number(r"every delay up to T = (\d\.\d+) s and swings", text)
    swings = number(r"swings on at (\d\.\d+) s", text)
    assert runs[came] and not runs[swings] and round(swings - came, 6) == BASIN["step"]
    assert all(ok for t, ok in runs.items() if t <= came) and not any(
        ok for t, ok in runs.items() if t > came
    )
    # Hill-type muscles: the margin of the worse side, and the other side's
    hill_sc = musculo.load_scenario("swing-down").with_overrides({"muscles.hill": {}})
    hill = musculo.stability(hill_sc, margin=True)
    assert hill.one_sided and same_as_printed(
        printed(r"margin is (\d\.\d+) s \(falling side", text), hill.margin.margin_s
    )
    a = _analyse(*resolve(hill_sc, "proposed"))
    rising = int(np.nonzero(a.maps["activating"].unstable_counts(1000))[0][0]) - 1
    assert same_as_printed(printed(r"(\d\.\d+) s rising", text), rising * 1e-3)


def test_hill_sentences_are_the_runs(paper_runs, hill_paper_runs):
    """The Hill-type muscle paragraph: claims, errors, infeasible shares and the saturated tuned run.

    It once said "No desired tension was infeasible with F0 = 500 N", false for the tuned
    swing-down (every one infeasible, 111 mm off) and for delayed feedback alone.
    """
    text = prose(section("docs/analyses/hill.md", "Hill-type muscles"))
    inverse, proportional = hill_paper_runs["inverse"], hill_paper_runs["proportional"]
    force = musculo.config.HillMuscles().force

    def frac(runs, key):
        return runs[key].metrics()["infeasible_fraction"]

    def error_mm(runs, key):
        return runs[key].metrics()["final_error_m"] * 1e3

    def quoted(pattern: str) -> str:
        """The number the pattern captures, as printed."""
        found = re.findall(pattern, text)
        assert len(found) == 1, f"expected one match of {pattern!r}, found {found}"
        return found[0]

    def shown(mapping: str) -> list[str]:
        return [
            str(c.number) for c in claims.evaluate(hill_paper_runs[mapping]) if c.gains == "paper" and c.shown
        ]

    assert re.findall(r"\d", quoted(r"Claims ([\d, and]+) hold, with final errors")) == shown("inverse")
    assert re.findall(r"\d", quoted(r"only claims ([\d, and]+) survive")) == shown("proportional")
    up, down = ("swing-up", "proposed"), ("swing-down", "proposed")
    assert same_as_printed(quoted(r"final errors of (\d+\.\d) mm \(swing-up\)"), error_mm(inverse, up))
    assert same_as_printed(quoted(r"and (\d+\.\d) mm \(swing-down\) against"), error_mm(inverse, down))
    assert same_as_printed(quoted(r"\((\d+) mm off on the swing-up"), error_mm(proportional, up))
    assert same_as_printed(quoted(r"(\d+) mm on the swing-down\)"), error_mm(proportional, down))
    peak = inverse["swing-up-limit", "proposed"].metrics()["peak_force_N"]
    assert same_as_printed(quoted(r"peak at (\d+) N over alpha_max"), peak)
    # no desired tension of the paper's six runs infeasible, under either mapping
    assert (
        float(quoted(r"With F0 = (\d+) N no desired tension of the paper's six runs was infeasible")) == force
    )
    assert "was infeasible under either mapping" in text
    six = [(s, c) for s in musculo.config.PAPER_SCENARIOS for c in musculo.config.PAPER_CONTROLLERS]
    assert len(six) == 6 and all(frac(runs, key) == 0.0 for runs in hill_paper_runs.values() for key in six)
    # delayed feedback alone, under the inverse mapping
    for motion in ("swing-up", "swing-down"):
        assert same_as_printed(quoted(rf"(\d+) % \({motion}\)"), 100 * frac(inverse, (motion, "feedback")))
    # the tuned swing-down: saturated under either mapping
    tuned = (claims.TUNED_SWING_DOWN, "proposed")
    gamma = quoted(r"internal force alone \(gamma = (\d+) N\) exceeds F0")
    assert same_as_printed(gamma, paper_runs[tuned].controller.gamma) and float(gamma) > force
    assert "every one of its desired tensions is infeasible under either mapping" in text
    assert all(frac(runs, tuned) == 1.0 for runs in hill_paper_runs.values())
    off = quoted(r"the arm ends (\d+) mm off target")
    assert all(same_as_printed(off, error_mm(runs, tuned)) for runs in hill_paper_runs.values())
    assert "Claim 6 with tuned gains therefore fails on Hill-type muscles" in text
    tuned_checks = [c for m in hill_paper_runs.values() for c in claims.evaluate(m) if c.gains == "tuned"]
    assert tuned_checks and not any(c.shown for c in tuned_checks)


def test_the_hill_field_of_your_own_model_section_is_the_field():
    """'Your own model': the swing-up's feed-forward with Hill-type muscles, proportional mapping."""
    import dataclasses

    text = section("docs/tutorials/own-model.md", "Your own model")
    offset = number(r"comes to rest (\d+) mm from the ideal equilibrium", text)
    pattern = r"stiffness eigenvalues (\d+\.\d+) and (\d+\.\d+) N m/rad instead of (\d+\.\d+) and (\d+\.\d+)"
    hill = re.findall(pattern, prose(text))
    assert len(hill) == 1
    sc = musculo.load_scenario("swing-up").with_overrides(
        {"muscles.hill.force": 500.0, "controller.activation": "proportional"}, controller="feedforward"
    )
    ideal = dataclasses.replace(
        sc, hill=None, controllers=tuple(dataclasses.replace(c, activation=None) for c in sc.controllers)
    )
    eq, eq_ideal = musculo.equilibrium(sc, "feedforward"), musculo.equilibrium(ideal, "feedforward")
    assert same_as_printed(f"{offset:g}", float(np.hypot(*(eq.x_e - eq_ideal.x_e))) * 1e3)
    for cell, value in zip(hill[0], [*eq.stiffness_eigs, *eq_ideal.stiffness_eigs], strict=True):
        assert same_as_printed(cell, value)
    run = musculo.simulate(sc, "feedforward")  # "a 10 s run ends there"
    assert run.t[-1] == 10.0 and np.hypot(*(run.x[-1] - eq.x_e)) < 1e-6


def test_the_readme_quotes_the_field_page():
    """The README's sentence on the feed-forward's field says what docs/analyses/field.md says.

    The field section of the reproduction checks the README's numbers (tests/paper/test_field_section.py);
    the page must carry the same ones.
    """
    page = prose(section("docs/analyses/field.md", "Where the feed-forward alone holds the arm"))
    readme = prose(section("README.md", "Beyond the paper"))
    halves = (
        r"stable at (\d+) of the (\d+) targets above the shoulder's height and at (\d+) of the (\d+) below"
    )
    grid = r"(\d+) × (\d+) grid"
    reachable = r"(\d[\d,]*) reachable targets"
    for pattern in (halves, grid, reachable):
        quoted = re.findall(pattern, readme)
        assert len(quoted) == 1 and quoted[0] in re.findall(pattern, page), pattern
