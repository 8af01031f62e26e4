"""The reproduction's Hill-muscle section: every run, and a note on each run that says how to read it."""

import pytest

from musculo.paper import claims
from musculo.paper.hill_section import hill_notes


def _rows(lines):
    """The table rows of the section, keyed (scenario, controller, muscles): their cells."""
    out = {}
    for line in lines:
        cells = [c.strip() for c in line.strip("|").split("|")]
        if line.startswith("| ") and len(cells) == 10 and cells[0] != "scenario":
            out[tuple(cells[:3])] = cells[3:]
    return out


HEADING = "## Hill-type muscles (MuJoCo's muscle model)"


@pytest.fixture(scope="module")
def section(reproduction, report_section):
    """The Hill-type muscles' section of the session's ``musculo reproduce``: (folder, its lines,
    the progress lines it said)."""
    assert reproduction.status == 0, reproduction.stderr
    lines = report_section(reproduction.out, HEADING)
    progress = reproduction.stderr.splitlines()
    said = [line for line in progress if "Hill-type muscles" in line or "hill-" in line]
    return reproduction.out, lines, said


def test_hill_section_writes_its_files_and_judges_every_claim(section, paper_runs):
    out, lines, said = section
    assert lines[0] == HEADING
    for name in ("hill-metrics.md", "hill-endpoint.png", "hill-muscles.png"):
        assert (out / name).stat().st_size > 0
    claim_rows = [line for line in lines if line.startswith("| claim ") and line[8].isdigit()]
    assert len(claim_rows) == len(claims.evaluate(paper_runs))
    assert len(said) == 3


def test_every_run_the_claims_read_is_a_row_with_its_notes(section, hill_paper_runs):
    """hill-metrics.md left out the tuned and feedback rows: every run is there, and a run whose
    desired tensions were infeasible says so (the tuned swing-down: all of them, saturated)."""
    out, lines, _ = section
    rows = _rows(lines)
    labels = ("ideal", "Hill, inverse", "Hill, proportional")
    assert set(rows) == {(s, k, label) for s, k in claims.REQUIRED_RUNS for label in labels}
    assert _rows((out / "hill-metrics.md").read_text().splitlines()) == rows
    for mapping, runs in hill_paper_runs.items():
        for (name, kind), r in runs.items():
            frac = r.metrics()["infeasible_fraction"]
            note = rows[name, kind, f"Hill, {mapping}"][-1]
            assert rows[name, kind, f"Hill, {mapping}"][-2] == f"{100 * frac:.1f}"
            assert ("infeasible" in note) == (frac > 0), (name, kind, note)
            assert ("saturated" in note) == (frac == 1.0)
            assert note == "; ".join(hill_notes(r, ["outside its length range"] if "length" in note else []))
        tuned = runs[claims.TUNED_SWING_DOWN, "proposed"]
        assert tuned.metrics()["infeasible_fraction"] == 1.0


def test_a_claim_judged_on_a_run_with_a_note_says_so(section, hill_paper_runs):
    _, lines, _ = section
    rows = _rows(lines)
    table = [line for line in lines if line.startswith("| claim ")][1:]
    checks = claims.evaluate(hill_paper_runs["inverse"])
    assert len(table) == len(checks)
    for line, check in zip(table, checks, strict=True):
        cell = [c.strip() for c in line.strip("|").split("|")][2]  # Hill, inverse
        noted = [key for key in check.runs if rows[(*key, "Hill, inverse")][-1]]
        assert ("Judged on runs with notes" in cell) == bool(noted), line
        for name, kind in noted:
            assert f"{name} / {kind} (" in cell
    tuned = next(line for line in table if "(tuned gains)" in line)
    assert "swing-down-tuned / proposed (saturated" in tuned


def test_hill_runs_use_hill_muscles_with_the_chosen_mapping(hill_paper_runs):
    runs = hill_paper_runs["proportional"]
    r = runs["swing-up", "proposed"]
    assert r.scenario.hill is not None and r.controller.activation == "proportional"
    assert set(runs) == set(claims.REQUIRED_RUNS)
    assert (r.act[0] == r.ctrl[0]).all()
    assert runs["swing-up", "feedforward"].scenario.hill == r.scenario.hill
