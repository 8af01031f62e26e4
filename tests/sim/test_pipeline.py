"""The public batch starts its lanes while it is still preparing: the same rows, the same refusals.

:func:`musculo.simulate_many` hands each part of a lane shape to the lanes as
soon as it is prepared (:mod:`musculo.sim.pipeline`). Here the parts are made
small (``PART_RUNS``) so that a batch of a few dozen short runs starts several
of them, and the batch is held against the same runs prepared every one
first and run by :func:`~musculo.sim.batch.run_prepared`, and against
``simulate()``.
"""

import threading
import warnings

import numba
import numpy as np
import pytest

import musculo
from musculo import ScenarioError, simulate_many
from musculo.sim import pipeline
from musculo.sim.batch import LANE_MIN, prepare_runs, run_prepared

pytestmark = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="one thread: nothing to overlap")

BASE = musculo.load_scenario("swing-up").with_overrides(
    {"task.duration": 0.4, "controller.delay": 0.05}, controller="proposed"
)
#: Runs per thread of a part in these tests: with two threads, parts of 8.
PART = 4


def masses(n: int, start: float = 1.2) -> list[dict]:
    return [{"estimate.mass": [start + 0.01 * i, 0.9 + 0.003 * i]} for i in range(n)]


@pytest.fixture
def parts(monkeypatch):
    """Small parts; the sizes of the parts started in lanes while the batch is prepared, in order."""
    monkeypatch.setattr(pipeline, "PART_RUNS", PART)
    started = []
    real = pipeline.start_lanes

    def starting(block, keep, pool):
        started.append(len(block))
        return real(block, keep, pool)

    monkeypatch.setattr(pipeline, "start_lanes", starting)
    return started


def mixed() -> list[dict]:
    """Three parts and a short last one of one shape; another shape too small to start a part (it
    runs once all are prepared, not in lanes); and a camera the lanes do not take (runs alone)."""
    size = 2 * PART
    items = masses(3 * size + 3)
    items[5:5] = [{"sim.substeps": 2, **d} for d in masses(size - 1, start=1.4)]
    items[11:11] = [{"controller.camera_noise": 0.001}]
    return items


def test_parts_start_while_preparing_and_every_row_is_run_prepareds(parts):
    items = mixed()
    got = simulate_many(BASE, items, workers=2, trajectories=True)
    # three full parts of the one shape while it was prepared, its last 3 runs after
    assert parts == [2 * PART] * 3 + [3]
    want = run_prepared(prepare_runs(BASE, items), items, workers=2, trajectories=True)
    assert [dict(r) for r in got] == [dict(r) for r in want]
    for a, b in zip(got.results, want.results, strict=True):
        for name in ("t", "theta", "alpha", "v"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    # and simulate()'s, for a run of each kind: a part, the last part, the small shape, the camera
    for i in (0, 20, 33, 7, 11):
        ref = musculo.simulate(BASE.with_overrides(items[i], controller="proposed"), "proposed")
        assert {k: got[i][k] for k in ref.metrics()} == ref.metrics(), i
        np.testing.assert_array_equal(got.results[i].theta, ref.theta)


def test_hill_type_runs_start_in_parts_too_and_an_empty_batch_is_empty(parts):
    items = [{"muscles.hill": {}, **d} for d in masses(2 * 2 * PART + 3)]
    got = simulate_many(BASE, items, workers=2)
    assert parts == [2 * PART, 2 * PART, 3]
    assert [dict(r) for r in got] == [dict(r) for r in run_prepared(prepare_runs(BASE, items), items)]
    ref = musculo.simulate(BASE.with_overrides(items[-1], controller="proposed"), "proposed")
    assert {k: got[-1][k] for k in ref.metrics()} == ref.metrics()
    assert len(simulate_many(BASE, [], workers=2)) == 0


def test_a_shape_with_lane_min_runs_left_at_the_end_still_runs_in_lanes(parts, lane_blocks, monkeypatch):
    monkeypatch.setattr(pipeline, "PART_RUNS", LANE_MIN)  # parts of 2 LANE_MIN: none starts
    items = masses(LANE_MIN)
    rows = simulate_many(BASE, items, workers=2)
    assert parts == [] and sum(lane_blocks) == LANE_MIN  # run_parts ran them, side by side
    assert [dict(r) for r in rows] == [dict(r) for r in run_prepared(prepare_runs(BASE, items), items)]


def test_progress_is_said_only_once_every_run_is_prepared_and_ends_at_the_total(parts, monkeypatch):
    calls = []
    prepared = []
    real = pipeline.prepare_runs

    def preparing(*args, ready, **kwargs):
        def noting(i, run):
            prepared.append((i, len(calls)))
            ready(i, run)

        return real(*args, ready=noting, **kwargs)

    monkeypatch.setattr(pipeline, "prepare_runs", preparing)
    items = mixed()
    simulate_many(BASE, items, workers=2, progress=lambda d, n: calls.append((threading.get_ident(), d, n)))
    assert len(prepared) == len(items) and all(seen == 0 for _, seen in prepared)
    done = [d for _, d, _ in calls]
    assert done == sorted(set(done)) and done[-1] == len(items)
    assert {n for _, _, n in calls} == {len(items)}
    assert {who for who, _, _ in calls} == {threading.get_ident()}  # said in the caller's thread


@pytest.mark.parametrize(
    ("bad", "key"),
    [({"controller.delay": 0.0005}, "controller.delay"), ({"task.xd": [1.0, 1.0]}, "task.xd")],
)
def test_a_bad_override_after_parts_started_is_refused_alone_and_leaves_no_thread(parts, bad, key):
    items = masses(5 * 2 * PART)
    where = len(items) - 2
    items[where] = bad
    calls = []
    before = threading.active_count()
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        with pytest.raises(ScenarioError, match=rf"overrides\[{where}\]") as info:
            simulate_many(BASE, items, workers=2, progress=lambda d, n: calls.append(d))
    assert key in str(info.value)
    assert len(parts) >= 4  # runs had started
    assert calls == [] and said == []  # only the error is said
    assert threading.active_count() == before  # the lane threads are gone


def test_an_interrupt_while_preparing_stops_the_lanes_and_propagates(parts, monkeypatch):
    real = pipeline.prepare_runs

    def interrupted(*args, ready, **kwargs):
        def maybe(i, run):
            ready(i, run)
            if i == 3 * 2 * PART:
                raise KeyboardInterrupt

        return real(*args, ready=maybe, **kwargs)

    monkeypatch.setattr(pipeline, "prepare_runs", interrupted)
    before = threading.active_count()
    with pytest.raises(KeyboardInterrupt):
        simulate_many(BASE, masses(6 * 2 * PART), workers=2)
    assert parts == [2 * PART] * 3
    assert threading.active_count() == before


def test_a_note_of_every_run_is_said_once_with_their_count(parts):
    items = [{"controller.alpha_max": 20.0, **d} for d in masses(3 * 2 * PART + 1)]
    with pytest.warns(musculo.SetupWarning) as said:
        simulate_many(BASE, items, workers=2)
    assert parts == [2 * PART] * 3 + [1]
    limits = [str(w.message) for w in said if "alpha_max" in str(w.message)]
    assert len(limits) == 1 and limits[0].endswith(f"({len(items)} of {len(items)} runs)")


def test_one_worker_prepares_every_run_first(parts):
    items = masses(3 * 2 * PART)
    rows = simulate_many(BASE, items, workers=1)
    assert parts == []  # nothing beside the preparing: one core, as asked
    assert [dict(r) for r in rows] == [dict(r) for r in run_prepared(prepare_runs(BASE, items), items)]
