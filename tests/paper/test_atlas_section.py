"""The reproduction's atlas takes the batch's lanes only when numba's cache already holds their kernel."""

from types import SimpleNamespace

import musculo.sim.batch
from musculo.paper.atlas_section import lanes_compiled


def _kernel(*muscles):
    """A stand-in dispatcher whose cache index holds one signature per muscles bundle named."""
    index = {(("Lanes(...)", "int64", f"{m}(int64 x 1)"), ("magic",)): "file" for m in muscles}
    return SimpleNamespace(_cache=SimpleNamespace(_cache_file=SimpleNamespace(_load_index=lambda: index)))


def test_the_atlas_takes_the_lanes_only_when_their_ideal_kernel_is_cached(monkeypatch):
    monkeypatch.setattr(musculo.sim.batch, "lane_kernel", lambda: _kernel("IdealMuscles"))
    assert lanes_compiled()
    # only the Hill-type muscles' lanes cached: compiling the ideal ones would cost the reproduction
    monkeypatch.setattr(musculo.sim.batch, "lane_kernel", lambda: _kernel("HillMuscles"))
    assert not lanes_compiled()
    monkeypatch.setattr(musculo.sim.batch, "lane_kernel", lambda: _kernel())
    assert not lanes_compiled()
    # a cache numba lays out otherwise (or none): the runs go one by one
    monkeypatch.setattr(musculo.sim.batch, "lane_kernel", lambda: SimpleNamespace(_cache=None))
    assert not lanes_compiled()


def test_the_real_cache_is_read_as_numba_lays_it_out():
    """After a batch of lanes in this process, numba's own index says so."""
    import musculo

    sc = musculo.load_scenario("swing-up").with_overrides({"task.duration": 0.5})
    musculo.simulate_many(sc, [{"estimate.mass": [1.5 + 0.01 * i, 1.0]} for i in range(40)])
    assert lanes_compiled()
