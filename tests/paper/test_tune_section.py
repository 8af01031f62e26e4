"""The report's section on the tuned swing-down, and its figure."""

import json

import numpy as np

from musculo.figures.tune import plot_tuned
from musculo.paper import reproduce, tune_section

PNG = b"\x89PNG\r\n\x1a\n"


def test_section_is_registered_and_writes_its_figure_and_table(tmp_path, paper_runs):
    assert tune_section.section in reproduce.SECTIONS
    said = []
    lines = tune_section.section(tmp_path, paper_runs, said.append)
    assert lines[0] == "## Claim 6 with gains tuned as the paper describes"
    assert (tmp_path / tune_section.FIGURE).read_bytes()[:8] == PNG
    assert f"]({tune_section.FIGURE})" in lines[-1] and len(said) == 1
    rows = {line.split("|")[1].strip(): line for line in lines if line.startswith("| proposed")}
    tuned = paper_runs["swing-down-tuned", "proposed"]
    cells = [c.strip() for c in rows["proposed, tuned gains"].strip("|").split("|")]
    assert float(cells[1]) == float(f"{tuned.controller.gamma:.4g}")
    assert float(cells[5]) == round(tuned.metrics()["settling_time_s"], 3)
    assert float(cells[8]) == round(tuned.metrics()["peak_force_N"], 1)


def test_figure_draws_each_run_its_distance_to_the_target_and_largest_tension(paper_runs):
    runs = [paper_runs["swing-down", "proposed"], paper_runs["swing-down-tuned", "proposed"]]
    fig = plot_tuned(runs, ["paper", "tuned"], horizon=None)
    err_ax, force_ax = fig.axes
    lines = [ln for ln in err_ax.get_lines() if ln.get_label() in ("paper", "tuned")]
    for line, run in zip(lines, runs, strict=True):
        np.testing.assert_array_equal(line.get_ydata(), np.linalg.norm(run.x - np.array([-0.2, 0.2]), axis=1))
    band = [ln for ln in err_ax.get_lines() if ln.get_label() == "5 % band"][0]
    assert band.get_ydata()[0] == 0.05 * np.hypot(0.4, 0.2)
    np.testing.assert_array_equal(force_ax.get_lines()[1].get_ydata(), runs[1].alpha.max(axis=1))


def test_reproduce_tune_searches_again_and_reports_those_gains(tmp_path):
    """``musculo reproduce --tune``: a short search in a narrow box (the full one is benchmarked).

    Only the tuned swing-down's section is made, without the paper's figures: the others do not
    depend on ``tune``, and a whole reproduction is tested in tests/cli (``musculo reproduce``).
    """
    from musculo.analysis.tune import SearchBox

    box = SearchBox(gamma=(650.0, 850.0), kp=(35.0, 70.0), kv=(1.5, 3.0), ki=(0.04, 0.1))
    said = []
    tune = {"budget": 48, "box": box}
    report = reproduce.reproduce(
        tmp_path, said.append, tune=tune, sections=[tune_section.section], figures=False
    ).read_text()
    assert "## Claim 6 with gains tuned as the paper describes" in report
    assert "## Hill-type muscles" not in report  # the sections not asked for
    assert "![Fig. 3" not in report and not list(tmp_path.glob("fig*.png"))  # nor the figures
    data = json.loads((tmp_path / "tuning" / "tuning.json").read_text())
    ran = json.loads((tmp_path / "runs" / "swing-down-tuned-proposed" / "metrics.json").read_text())
    assert ran["settling_time_s"] == data["settling_time_s"] and ran["peak_force_N"] == data["peak_force_N"]
    assert "searched again in this run" in report
    assert f"| {data['gains']['gamma']:.4g} |" in report
    assert any("tune: " in line for line in said)
    # with these gains claim 6 is shown too: the search only returns gains that settle in time
    assert "With gains tuned as the paper describes, claim 6 is shown." in report
