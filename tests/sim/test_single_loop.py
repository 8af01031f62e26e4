"""Long built-in runs not in lanes go through the single run's loop in threads: the batch kernel's rows."""

import numpy as np
import pytest

import musculo
from musculo.sim import batch
from musculo.sim.batch import SINGLE_LOOP_ROWS, prepare_runs, run_prepared


def _runs(duration):
    sc = musculo.load_scenario("swing-up").with_overrides({"task.duration": duration})
    rng = np.random.default_rng(3)
    overrides = [
        {"estimate.mass": [1.5 * (1 + 0.4 * rng.uniform(-1, 1)), 1.0 + 0.4 * rng.uniform(-1, 1)]}
        for _ in range(5)
    ] + [{"controller.kp": [1e6, 1e6]}]  # diverges
    return sc, overrides, prepare_runs(sc, overrides)


def test_long_runs_one_by_one_take_the_single_loop_and_give_the_batch_kernels_rows(monkeypatch):
    sc, overrides, runs = _runs(SINGLE_LOOP_ROWS * 0.001)  # 1 ms periods: exactly the threshold
    assert all(r.rows >= SINGLE_LOOP_ROWS for r in runs)
    kernel = batch._batch
    with monkeypatch.context() as m:
        m.setattr(batch, "SINGLE_LOOP_ROWS", 10**9)  # every run through the batch kernel
        through_kernel = run_prepared(runs, lanes=False, trajectories=True)

    def refuse(*args):
        raise AssertionError("the batch kernel ran")

    monkeypatch.setattr(batch, "_batch", refuse)
    alone = run_prepared(runs, lanes=False, trajectories=True, workers=2)
    assert alone[-1]["diverged"] and alone[-1]["reason"]
    for a, b in zip(alone, through_kernel, strict=True):
        assert a.keys() == b.keys()
        assert all(a[k] == b[k] or (a[k] != a[k] and b[k] != b[k]) for k in a), (a, b)
    for a, b in zip(alone.results, through_kernel.results, strict=True):
        np.testing.assert_array_equal(a.theta, b.theta)
        np.testing.assert_array_equal(a.alpha, b.alpha)
    first = musculo.simulate(sc.with_overrides(overrides[0]), "proposed")
    np.testing.assert_array_equal(alone.results[0].theta, first.theta)
    assert kernel is not refuse


def test_short_runs_one_by_one_still_take_the_batch_kernel(monkeypatch):
    _, _, runs = _runs(0.5)
    calls = []
    kernel = batch._batch
    monkeypatch.setattr(batch, "_batch", lambda *a: calls.append(1) or kernel(*a))
    run_prepared(runs, lanes=False)
    assert calls, "the short runs did not go through the batch kernel"


@pytest.mark.parametrize("lanes", [True, False])
def test_progress_counts_every_run_whichever_way_they_go(lanes):
    _, _, runs = _runs(SINGLE_LOOP_ROWS * 0.001)
    seen = []
    run_prepared(runs, lanes=lanes, progress=lambda done, total: seen.append((done, total)))
    assert seen[-1] == (len(runs), len(runs)) and [d for d, _ in seen] == sorted(d for d, _ in seen)


def test_the_tail_of_a_lane_group_too_short_for_lanes_takes_the_single_loop(monkeypatch):
    """With progress on one thread a group of 129 runs goes in parts of 128 and 1: the last runs alone."""
    sc = musculo.load_scenario("swing-up").with_overrides({"task.duration": SINGLE_LOOP_ROWS * 0.001})
    overrides = [{"estimate.mass": [1.2 + 0.005 * i, 1.0]} for i in range(4 * batch.LANES + 1)]
    runs = prepare_runs(sc, overrides)

    def refuse(*args):
        raise AssertionError("the batch kernel ran")

    monkeypatch.setattr(batch, "_batch", refuse)
    seen = []
    rows = run_prepared(runs, workers=1, progress=lambda done, total: seen.append(done))
    assert seen[-1] == len(runs)
    last = musculo.simulate(sc.with_overrides(overrides[-1]), "proposed").metrics()
    assert all(rows[-1][k] == v or (v != v and rows[-1][k] != rows[-1][k]) for k, v in last.items())
