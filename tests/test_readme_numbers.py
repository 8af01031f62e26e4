"""Every number in the README's prose that comes from a run is the run's number.

The sentences about the reproduction are checked against the paper runs
(the ``paper_runs`` fixture; the metrics table itself is checked against
``musculo reproduce``'s output in tests/cli/test_cli.py), the section beyond
the paper against short batches of its 30 s examples. Change a run and
this test names the README line to update.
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
UP30, DOWN30 = str(ROOT / "examples" / "swing-up-30s.toml"), str(ROOT / "examples" / "swing-down-30s.toml")


def section(title: str) -> str:
    start = README.index(f"## {title}")
    end = README.find("\n## ", start + 3)
    return README[start : end if end > 0 else None]


def prose(text: str) -> str:
    """The text with line breaks joined, for sentences that wrap."""
    return re.sub(r"\s+", " ", text)


def number(pattern: str, text: str) -> float:
    """The one number the regular expression's group captures in ``text``."""
    found = re.findall(pattern, prose(text))
    assert len(found) == 1, f"README: expected one match of {pattern!r}, found {found}"
    return float(found[0])


def same_as_printed(cell: str, value: float) -> bool:
    """``value`` rounds to the number printed in ``cell``, at the cell's own precision."""
    decimals = len(cell.split(".")[1]) if "." in cell else 0
    return round(value, decimals) == float(cell)


def test_sentences_about_the_reproduction_are_the_runs(paper_runs):
    text = section("The reproduction")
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
    text = section("Beyond the paper")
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
    text = section("Beyond the paper")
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


def test_the_hill_field_of_your_own_model_section_is_the_field():
    """'Your own model': the swing-up's feed-forward with Hill-type muscles, proportional mapping."""
    import dataclasses

    text = section("Your own model")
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
