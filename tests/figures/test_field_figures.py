"""The field figures draw what the maps hold: hatched cells are the unstable targets."""

import numpy as np

import musculo
from musculo.analysis.field import field_map, gamma_map
from musculo.figures.field import plot_field, plot_gamma


def hatched_cells(fig):
    return sum(len(c.get_paths()) for ax in fig.axes for c in ax.collections if c.get_hatch())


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
