"""Every registered scenario with every controller it holds: sane, repeatable runs."""

import numpy as np
import pytest

import musculo

CASES = [(name, kind) for name, factory in musculo.REGISTRY.items() for kind in factory().controller_kinds]


@pytest.fixture(scope="module")
def runs(paper_runs):
    """Each case simulated twice, from freshly built scenarios."""
    return {case: (paper_runs[case], musculo.simulate(*case)) for case in CASES}


def test_registry_holds_the_paper_scenarios():
    scenarios = ("swing-up", "swing-down", "swing-up-limit", "swing-down-tuned")
    assert tuple(musculo.REGISTRY) == scenarios
    # each with the three controllers of the paper, in its order
    assert CASES == [(name, kind) for name in scenarios for kind in ("proposed", "feedforward", "feedback")]


@pytest.mark.parametrize("case", CASES, ids=[f"{s}-{c}" for s, c in CASES])
def test_registered_run(runs, case):
    name, kind = case
    first, second = runs[case]
    scenario = musculo.REGISTRY[name]()
    ctrl = scenario.controller(kind)
    period = scenario.sim.control_period

    # the stabilised controllers finish; feedback alone may stop early, but only with a reason
    if kind in ("proposed", "feedforward"):
        assert not first.diverged, first.reason
        assert first.reason == ""
        assert len(first.t) == round(scenario.task.duration / period) + 1
    else:
        assert first.diverged == bool(first.reason)
        assert len(first.t) <= round(scenario.task.duration / period) + 1

    table = first.table()
    assert table.shape == (len(first.t), 10 + len(scenario.muscles))
    assert np.all(np.isfinite(table))
    assert first.t[0] == 0.0
    np.testing.assert_allclose(np.diff(first.t), period, rtol=0, atol=1e-12)
    np.testing.assert_allclose(first.x[0], scenario.task.x0, rtol=0, atol=1e-12)  # at rest at x0
    np.testing.assert_array_equal(first.dx[0], [0.0, 0.0])

    # pull only, the limit respected, v in (0, 1]
    assert np.all(first.alpha >= 0.0)
    if ctrl.alpha_max is not None and ctrl.saturation != "none":
        assert first.alpha.max() <= ctrl.alpha_max * (1 + 1e-12)
    assert np.all((first.v > 0.0) & (first.v <= 1.0))
    if ctrl.alpha_max is None:
        assert np.all(first.v == 1.0)

    # the same input gives bit-identical output
    np.testing.assert_array_equal(table, second.table())
    assert first.pull_clips == second.pull_clips
    assert first.metrics() == second.metrics()


def test_tuning_error_is_a_musculo_error_of_the_package_and_registering_twice_names_the_field():
    from musculo.analysis.tune import TuningError as FromTune
    from musculo.config.registry import register
    from musculo.errors import TuningError

    assert FromTune is TuningError is musculo.TuningError and "TuningError" in musculo.__all__
    err = TuningError("no gains settle", field="settling_time")
    assert isinstance(err, musculo.MusculoError) and str(err) == "settling_time: no gains settle"
    with pytest.raises(musculo.ScenarioError) as info:
        register("swing-up")(lambda: None)
    assert info.value.field == "name"
