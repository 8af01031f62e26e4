"""A figure laid out once (musculo.figures.saving) is the PNG matplotlib's own savefig writes."""

import io

import numpy as np
import pytest

import musculo
from musculo.analysis.field import field_map
from musculo.figures.field import plot_field
from musculo.figures.plots import plot_path, plot_position
from musculo.figures.saving import savefig


@pytest.fixture(scope="module")
def runs():
    sc = musculo.load_scenario("swing-up-limit").with_overrides({"task.duration": 1.0})
    return [musculo.simulate(sc, kind) for kind in ("proposed", "feedforward")]


@pytest.fixture(scope="module")
def fmap():
    return field_map(musculo.load_scenario("swing-up"), grid=8)


#: Each kind of layout, at the figure's own resolution or another: shared axes and a legend outside
#: the axes, an equal aspect, a colour bar.
CASES = [("position", None), ("path", 120), ("field", 120)]


@pytest.mark.parametrize("name, dpi", CASES)
def test_the_png_is_matplotlibs_byte_for_byte(runs, fmap, name, dpi):
    make = {
        "position": lambda: plot_position(runs),
        "path": lambda: plot_path(runs),
        "field": lambda: plot_field(fmap, reach=musculo.load_scenario("swing-up").arm.reach),
    }[name]
    extra = {} if dpi is None else {"dpi": dpi}
    ours, theirs = io.BytesIO(), io.BytesIO()
    savefig(make(), ours, format="png", **extra)
    make().savefig(theirs, format="png", **extra)
    assert ours.getvalue() == theirs.getvalue()


def test_the_figure_keeps_its_layout_and_resolution(runs, tmp_path):
    fig = plot_path(runs)
    engine, dpi = fig.get_layout_engine(), fig.dpi
    savefig(fig, io.BytesIO(), format="png", dpi=1.5 * dpi)
    assert fig.get_layout_engine() is engine and fig.dpi == dpi
    with pytest.raises(OSError):
        savefig(fig, tmp_path, format="png")  # a folder: matplotlib's own error, and nothing changed
    assert fig.get_layout_engine() is engine and fig.dpi == dpi
    # drawn again after a resize, it is laid out again
    fig.set_size_inches(12.0, 9.0)
    first = fig.axes[0].get_position().bounds
    savefig(fig, io.BytesIO(), format="png")
    assert not np.allclose(fig.axes[0].get_position().bounds, first)


def test_other_formats_and_canvases_are_matplotlibs_own(runs):
    from matplotlib.backends.backend_svg import FigureCanvasSVG

    fig = plot_path(runs)
    out = io.BytesIO()
    savefig(fig, out, format="svg")
    assert out.getvalue().lstrip().startswith(b"<?xml")
    # a figure another renderer draws is laid out by matplotlib, with that renderer's text
    fig = plot_path(runs)
    FigureCanvasSVG(fig)
    engine = fig.get_layout_engine()
    ours, theirs = io.BytesIO(), io.BytesIO()
    savefig(fig, ours, format="png")
    assert fig.get_layout_engine() is engine
    other = plot_path(runs)
    FigureCanvasSVG(other)
    other.savefig(theirs, format="png")
    assert ours.getvalue() == theirs.getvalue()
