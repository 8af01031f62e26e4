"""The metrics tables of the reproduction mark runs that have not come to rest."""

from musculo.paper.reproduce import _metrics_table
from musculo.sim.metrics import METRIC_KEYS


def _table(paper_runs):
    lines = _metrics_table(paper_runs).splitlines()
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = [
        dict(zip(header, (c.strip() for c in line.strip("|").split("|")), strict=True)) for line in lines[2:]
    ]
    return header, rows


def test_runs_still_moving_are_marked_not_quoted_as_settled(paper_runs):
    header, rows = _table(paper_runs)
    assert header == ["scenario", "controller", *METRIC_KEYS]
    assert len(rows) == len(paper_runs)
    for row in rows:
        m = paper_runs[row["scenario"], row["controller"]].metrics()
        if m["at_rest"]:
            assert row["at_rest"] == "yes"
            assert "moving" not in row["final_error_m"] and row["settling_time_own_s"] != "not at rest"
        else:
            assert row["at_rest"] == "no"
            assert row["settling_time_own_s"] == "not at rest"
            assert row["final_error_m"].endswith("(moving)")
            assert float(row["end_speed_m_s"]) > 0.1
    assert sum(row["at_rest"] == "no" for row in rows) == sum(k == "feedback" for _, k in paper_runs)
