"""The erratum of eq. (4) row 5 in the field analysis, and the reproduction's field section."""

import math

import numpy as np
import pytest

import musculo
from musculo.paper.field_section import ROW5, erratum_cases, printed_row5_length
from musculo.physics import muscle_lengths

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def swing_up():
    return musculo.load_scenario("swing-up")


@pytest.mark.parametrize("theta", [(0.95, 1.53), (-0.4, 2.2), (2.0, 0.3)])
def test_the_printed_formula_has_the_derivatives_it_reports(swing_up, theta):
    arm, muscles = swing_up.arm, swing_up.muscles
    th = np.array(theta)
    q, dq, hess = printed_row5_length(arm, muscles, th)
    h = 1e-6
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        qp, dqp, _ = printed_row5_length(arm, muscles, th + e)
        qm, dqm, _ = printed_row5_length(arm, muscles, th - e)
        assert (qp - qm) / (2 * h) == pytest.approx(dq[k], abs=1e-9)
        np.testing.assert_allclose((dqp - dqm) / (2 * h), hess[:, k], atol=1e-8)


def test_the_site_model_is_the_corrected_row_and_differs_from_the_printed_one(swing_up):
    arm, muscles = swing_up.arm, swing_up.muscles
    u1 = u3 = 0.050
    b1 = b3 = 0.020
    l1 = arm.length[0]
    for t1, t2 in [(0.95, 1.53), (-0.4, 2.2)]:
        c1, s1, c12, s12 = math.cos(t1), math.sin(t1), math.cos(t1 + t2), math.sin(t1 + t2)
        corrected = math.hypot(u1 + l1 * c1 + u3 * c12 - b3 * s12, b1 - l1 * s1 - u3 * s12 - b3 * c12)
        printed = math.hypot(u1 - l1 * c1 + u3 * c12 - b3 * s12, b1 - l1 * s1 - u3 * s12 - b3 * c12)
        assert muscle_lengths(arm, muscles, (t1, t2))[ROW5] == pytest.approx(corrected, rel=1e-14)
        assert printed_row5_length(arm, muscles, (t1, t2))[0] == pytest.approx(printed, rel=1e-14)
        assert abs(printed - corrected) > 1e-3


def test_printed_row5_makes_the_swing_up_target_a_saddle_the_corrected_one_a_minimum():
    cases = erratum_cases("swing-up", "feedforward")
    printed, corrected = cases["printed"], cases["corrected"]
    for case in (printed, corrected):
        assert case["theta_e"] is not None and case["residual_Nm"] < 1e-9
        # the equilibrium belongs to the target: within a few degrees of theta_d
        assert np.abs(case["theta_e"] - case["theta_d"]).max() < math.radians(5)
    assert printed["eigs"][0] < 0 < printed["eigs"][1] and not printed["stable"]
    assert corrected["eigs"][0] > 0 and corrected["stable"]
    # the corrected case is the model's own equilibrium
    eq = musculo.equilibrium("swing-up", "feedforward")
    np.testing.assert_allclose(corrected["theta_e"], eq.theta_e, atol=1e-12)
    np.testing.assert_allclose(corrected["eigs"], eq.stiffness_eigs, rtol=1e-10)


def test_the_field_section_writes_its_figures_and_states_its_numbers(
    reproduction, report_section, paper_runs
):
    """The reproduction's field section (the session's ``musculo reproduce``): its files and numbers."""
    import re
    from pathlib import Path

    assert reproduction.status == 0, reproduction.stderr
    out = reproduction.out
    lines = report_section(out, "## Where the feed-forward alone holds the arm")
    assert any("(`field-map.csv`)" in line for line in lines)
    # the report's map is the README's: the same grid, the same stable halves
    prose = " ".join(" ".join(lines).split())
    readme = " ".join((Path(__file__).resolve().parents[2] / "README.md").read_text().split())
    up, n_up, down, n_down = re.search(
        r"stable at (\d+) of the (\d+) targets above the shoulder's height and at (\d+) of the (\d+) below",
        readme,
    ).groups()
    assert f"stable at {up} of the {n_up} targets, below it at {down} of the {n_down}" in prose
    total = re.search(r"(\d[\d,]*) reachable targets", readme).group(1).replace(",", "")
    assert f"over {total} targets" in prose
    for name in ("field-map.png", "erratum.png"):
        assert (out / name).read_bytes()[:8] == PNG
    assert (out / "field-map.csv").read_text().startswith("xd_x,xd_y,error_m,eig_min,eig_max,stable")
    text = "\n".join(lines)
    cases = erratum_cases("swing-up", "feedforward")
    for case in cases.values():
        assert f"{case['eigs'][0]:.2f} and {case['eigs'][1]:.2f} N m/rad" in text
    # the static offsets and the simulated final errors stand side by side and agree
    for name in ("swing-up", "swing-down"):
        final = paper_runs[name, "feedforward"].metrics()["final_error_m"] * 1e3
        row = next(line for line in lines if line.startswith(f"| {name} |"))
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert float(cells[1]) == pytest.approx(final, abs=0.1) and cells[4] == f"{final:.1f}"
    # it said what it drew, once per figure
    said = reproduction.stderr.splitlines()
    assert sum(f"figure {name}" in line for line in said for name in ("field-map.png", "erratum.png")) == 2
