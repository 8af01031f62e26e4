"""The field figures draw what the maps hold: hatched cells are the unstable targets."""

import numpy as np
from matplotlib.path import Path

import musculo
from musculo.analysis.field import field_map, gamma_map
from musculo.figures.field import plot_field, plot_gamma


def hatched_cells(fig, hatch=None):
    """The cells hatched (with ``hatch``, or any): closed polygons of the hatched patches."""
    return sum(
        int((p.get_path().codes == Path.CLOSEPOLY).sum())
        for ax in fig.axes
        for p in ax.patches
        if p.get_hatch() and hatch in (None, p.get_hatch())
    )


def test_the_field_figure_hatches_exactly_the_unstable_targets(tmp_path):
    sc = musculo.load_scenario("swing-up")
    fmap = field_map(sc, grid=8)
    unstable = int((fmap.found & ~fmap.stable).sum())
    assert 0 < unstable < len(fmap.xd)
    fig = plot_field(fmap, reach=sc.arm.reach, targets={"swing-up": sc.task.xd}, path=tmp_path / "f.png")
    assert hatched_cells(fig) == unstable
    assert (tmp_path / "f.png").stat().st_size > 0
    # the colour is the offset in mm, NaN outside the annulus
    mesh = fig.axes[0].collections[0]
    np.testing.assert_allclose(
        np.ma.filled(mesh.get_array(), np.nan).reshape(8, 8), fmap.image(fmap.error_m * 1e3)
    )


def test_the_gamma_figure_hatches_the_targets_no_gamma_stabilises():
    sc = musculo.load_scenario("swing-up")
    gmap = gamma_map(sc, grid=8, steps=6)
    fig = plot_gamma(gmap, reach=sc.arm.reach)
    assert hatched_cells(fig) == int(np.isnan(gmap.gamma_min).sum())


def _hand_map(error_m, reasons=()):
    """A 3 x 3 map of five targets (the four edge cells and the centre) with the given offsets (m)."""
    from musculo.analysis.field import FieldMap

    cells = np.array([[1, 0], [0, 1], [1, 1], [2, 1], [1, 2]])
    centres = np.array([-0.3, 0.0, 0.3])
    error_m = np.asarray(error_m, dtype=float)
    found = ~np.isnan(error_m)
    eigs = np.where(found[:, None], 5.0, np.nan) * np.ones((5, 2))
    return FieldMap(
        controller="feedforward", gamma=150.0, centres=centres, xd=centres[cells], cells=cells,
        found=found, error_m=error_m, eigs=eigs, stable=found.copy(), newton=found.copy(),
        pull_only=np.zeros(5, dtype=bool), reach=(0.05, 0.5), reasons=tuple(reasons),
    )  # fmt: skip


def test_an_offset_of_exactly_zero_is_drawn_in_the_scales_lowest_colour_not_as_missing():
    fmap = _hand_map([0.0, 1e-3, 2e-3, 5e-3, 1e-2])
    fig = plot_field(fmap, reach=fmap.reach)
    mesh = fig.axes[0].collections[0]
    values = mesh.get_array().reshape(3, 3)  # rows along y
    # the zero offset's cell (ix 1, iy 0) is drawn, not masked as the cells outside the annulus are
    assert not np.ma.getmaskarray(values)[0, 1] and np.ma.getmaskarray(values)[0, 0]
    assert tuple(mesh.to_rgba(values)[0, 1]) == mesh.cmap(0.0)  # in the scale's lowest colour


def test_targets_without_a_feed_forward_are_drawn_apart_from_missing_equilibria():
    reasons = ("", "no internal force at x_d = [-0.3, 0.0] m", "", "", "")
    fmap = _hand_map([1e-3, np.nan, 2e-3, np.nan, 1e-2], reasons)
    assert fmap.infeasible.tolist() == [False, True, False, False, False]
    fig = plot_field(fmap, reach=fmap.reach)
    assert hatched_cells(fig, "xx") == 1
    title = fig.axes[0].get_title()
    assert "grey: none found (1)" in title and "no feed-forward (1)" in title
    assert "1 without equilibrium, 1 without a feed-forward" in fmap.summary()
