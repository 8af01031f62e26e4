"""The paper's figures show what the runs hold: v under a limit, tensions at the limit, the final loop."""

import numpy as np
import pytest

from musculo.figures.plots import plot_path, plot_tension


def _runs(paper_runs, scenario):
    return [paper_runs[scenario, kind] for kind in ("proposed", "feedforward")]


def test_limit_figure_draws_v_of_every_run(paper_runs):
    runs = _runs(paper_runs, "swing-up-limit")
    fig = plot_tension(runs)
    vax = [ax for ax in fig.axes if ax.get_ylabel() == "v"]
    assert len(vax) == 1
    lines = [line for line in vax[0].get_lines() if len(line.get_xdata()) > 2]
    assert len(lines) == 2
    for line, r in zip(lines, runs, strict=True):
        np.testing.assert_array_equal(line.get_ydata(), r.v)
    assert np.min(runs[0].v) < 0.96  # v really scales in this run: the panel shows something


def test_figure_without_a_limit_has_no_v_panel(paper_runs):
    fig = plot_tension(_runs(paper_runs, "swing-up"))
    assert not [ax for ax in fig.axes if ax.get_ylabel() == "v"]
    assert sum(ax.get_visible() for ax in fig.axes) == 6


def test_tension_held_at_the_limit_is_drawn_under_the_limit_line_and_named(paper_runs):
    runs = _runs(paper_runs, "swing-up-limit")
    limit = runs[0].controller.alpha_max
    held = np.mean(runs[0].alpha[:, 1] >= limit * (1 - 1e-9))
    assert held == 1.0  # the proposed controller's alpha_2 sits at alpha_max throughout
    fig = plot_tension(runs)
    ax = next(a for a in fig.axes if a.get_title(loc="left").startswith(r"$\alpha_{2}$"))
    proposed = next(line for line in ax.get_lines() if line.get_label() == "proposed")
    feedforward = next(line for line in ax.get_lines() if line.get_label() == "feedforward")
    marks = [line for line in ax.get_lines() if line.get_label().startswith("limit")]
    # the alpha_max line lies above every tension (dotted: the tension shows between its dots)
    runs_lines = [line for line in ax.get_lines() if line not in marks]
    assert marks and all(m.get_zorder() > line.get_zorder() for m in marks for line in runs_lines)
    assert all(m.get_linestyle() not in ("-", "solid") for m in marks)
    assert proposed.get_zorder() > feedforward.get_zorder()
    assert proposed.get_linewidth() < feedforward.get_linewidth()
    words = " ".join(t.get_text() for t in ax.texts)
    assert "proposed 100 %" in words and "feedforward 100 %" in words


def _inset(fig):
    ax = fig.axes[0]
    insets = [child for child in ax.child_axes]
    return insets[0] if insets else None


def _inside(inset, points):
    (x0, x1), (y0, y1) = inset.get_xlim(), inset.get_ylim()
    return (points[:, 0] >= x0) & (points[:, 0] <= x1) & (points[:, 1] >= y0) & (points[:, 1] <= y1)


@pytest.mark.parametrize("scenario", ["swing-up", "swing-up-limit"])
def test_zoom_holds_the_overshoot(paper_runs, scenario):
    runs = _runs(paper_runs, scenario)
    inset = _inset(plot_path(runs))
    assert inset is not None
    r = runs[0]
    x0, xd = np.array(r.scenario.task.x0), np.array(r.scenario.task.xd)
    n = (xd - x0) / np.linalg.norm(xd - x0)
    peak = r.x[np.argmax((r.x - xd) @ n)]  # where the overshoot of the metrics is reached
    assert _inside(inset, peak[None, :]).all()
    passed = np.argmax((r.x - xd) @ n > 0)  # from the first crossing of x_d's normal on
    assert _inside(inset, r.x[passed:]).all()


def test_zoom_holds_the_swing_down_return_after_its_big_loop(paper_runs):
    runs = _runs(paper_runs, "swing-down")
    inset = _inset(plot_path(runs))
    assert inset is not None
    r = runs[0]
    after = r.x[r.t >= 1.5]  # back from the 0.2 m loop: the hook at 1.9 s and the approach
    assert np.linalg.norm(after - r.scenario.task.xd, axis=1).max() > 0.06
    assert _inside(inset, after).all()
    assert _inside(inset, runs[1].x[-1:]).all()  # the feed-forward run's end, too


def test_the_erratum_figure_has_a_colour_bar_of_the_net_torque():
    import musculo
    from musculo.figures.field import ErratumPanel, plot_erratum
    from musculo.paper.field_section import _torque_grid, erratum_cases

    sc = musculo.load_scenario("swing-up")
    panels = []
    for name, c in erratum_cases(sc, "feedforward").items():
        t1, t2, F = _torque_grid(sc.arm, c["terms"], c["tensions"], c["theta_d"], n=9)
        panels.append(ErratumPanel(name, t1, t2, F, c["theta_d"], c["theta_e"], c["eigs"]))
    fig = plot_erratum(panels)
    bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert len(bars) == 1 and "(N m)" in bars[0].get_ylabel()
    # one scale for both panels, up to the largest torque drawn
    top = max(float(np.hypot(*p.torque).max()) for p in panels)
    assert bars[0].get_ylim()[1] == pytest.approx(top)


def test_sweep_axes_carry_units_and_runs_still_moving_are_marked():
    from musculo.figures.sweep import plot_sweep

    rows = [
        {"controller.delay": d, "final_error_m": e, "at_rest": rest}
        for d, e, rest in [(0.1, 0.002, True), (0.2, 0.004, True), (0.3, 0.05, False), (0.4, None, None)]
    ]
    fig = plot_sweep(rows, ["controller.delay"])
    ax = fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("delay T (s)", "final error (mm)")
    moving = [line for line in ax.get_lines() if line.get_gid() == "moving"]
    assert len(moving) == 1 and list(moving[0].get_xdata()) == [0.3]
    assert list(moving[0].get_ydata()) == [50.0]  # in mm
    assert "still moving at the end" in [t.get_text() for t in ax.get_legend().get_texts()]

    grid = [
        {"controller.delay": d, "mass_ratio": r, "final_error_m": 0.001 * (1 + d + r), "at_rest": d < 0.2}
        for d in (0.1, 0.2)
        for r in (0.9, 1.1)
    ]
    ax = plot_sweep(grid, ["controller.delay", "mass_ratio"]).axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("delay T (s)", "estimated masses / true masses")
    ringed = next(line for line in ax.get_lines() if line.get_gid() == "moving")
    assert sorted(zip(ringed.get_xdata(), ringed.get_ydata(), strict=True)) == [(0.2, 0.9), (0.2, 1.1)]
