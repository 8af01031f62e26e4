"""The reproduction's Hill-muscle section."""

from musculo.paper import claims
from musculo.paper.hill_section import hill_runs, hill_section


def test_hill_section_writes_its_files_and_judges_every_claim(tmp_path, paper_runs):
    said = []
    lines = hill_section(tmp_path, paper_runs, said.append)
    assert lines[0] == "## Hill-type muscles (MuJoCo's muscle model)"
    for name in ("hill-metrics.md", "hill-endpoint.png", "hill-muscles.png"):
        assert (tmp_path / name).stat().st_size > 0
    claim_rows = [line for line in lines if line.startswith("| claim ") and line[8].isdigit()]
    assert len(claim_rows) == len(claims.evaluate(paper_runs))
    assert len(said) == 3


def test_hill_runs_use_hill_muscles_with_the_chosen_mapping():
    runs = hill_runs("proportional")
    r = runs["swing-up", "proposed"]
    assert r.scenario.hill is not None and r.controller.activation == "proportional"
    assert set(runs) == set(claims.REQUIRED_RUNS)
    assert (r.act[0] == r.ctrl[0]).all()
    assert runs["swing-up", "feedforward"].scenario.hill == r.scenario.hill
