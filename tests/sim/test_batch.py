"""Batch runs: the parallel batch computes exactly what one-by-one simulate does."""

import numpy as np
import pytest

import musculo
from musculo import ScenarioError, simulate_many
from musculo.sim.metrics import METRIC_KEYS

BASE = musculo.load_scenario("swing-up").with_overrides({"task.duration": 2.0}, controller="proposed")

OVERRIDES = [
    {},
    {"estimate.mass": [1.5, 1.0]},
    {"controller.delay": 0.25, "controller.kp": [3.0, 2.0]},
    {"task.x0": [-0.15, 0.25], "arm.mass": [1.5, 1.1]},
    {"controller.kp": [1e5, 1e5]},  # far too stiff for the delay: diverges
    {"controller.ki": [8.0, 8.0], "controller.alpha_max": 130.0},
]
DIVERGING = 4


def one_by_one(overrides, kind):
    return [musculo.simulate(BASE.with_overrides(d, controller=kind), kind) for d in overrides]


@pytest.fixture(scope="module")
def batch():
    return simulate_many(BASE, OVERRIDES, "proposed", trajectories=True)


@pytest.fixture(scope="module")
def reference():
    return one_by_one(OVERRIDES, "proposed")


def test_metrics_equal_one_by_one_simulate_exactly(batch, reference):
    assert len(batch) == len(OVERRIDES)
    for d, row, ref in zip(OVERRIDES, batch, reference, strict=True):
        expected = ref.metrics()
        assert {k: row[k] for k in METRIC_KEYS} == expected
        assert row["reason"] == ref.reason
        for key, value in d.items():
            assert row[key] == value


def test_diverged_run_is_marked_and_does_not_disturb_the_others(batch, reference):
    bad = batch[DIVERGING]
    assert bad["diverged"] is True and bad["reason"]
    assert bad["final_error_m"] is None
    assert reference[DIVERGING].diverged
    assert len(batch.results[DIVERGING].t) < len(reference[0].t)
    others = [row for i, row in enumerate(batch) if i != DIVERGING]
    assert not any(row["diverged"] for row in others)
    # the same runs without the diverging one give the same rows
    alone = simulate_many(BASE, [d for i, d in enumerate(OVERRIDES) if i != DIVERGING], "proposed")
    assert [dict(r) for r in alone] == [dict(r) for r in others]


def test_trajectories_equal_simulate_arrays(batch, reference):
    for got, ref in zip(batch.results, reference, strict=True):
        for name in ("t", "theta", "dtheta", "x", "dx", "alpha", "v"):
            np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=name)
        assert got.pull_clips == ref.pull_clips
        assert got.reason == ref.reason
        assert got.scenario == ref.scenario


def test_other_controller_kinds_and_one_worker_match():
    overrides = [{"estimate.mass": [m, 0.95]} for m in (1.2, 1.678, 2.0)] + [{"controller.kp": [50.0, 50.0]}]
    for kind in ("feedforward", "feedback"):
        rows = simulate_many(BASE, overrides, kind, workers=1)
        for row, ref in zip(rows, one_by_one(overrides, kind), strict=True):
            assert {k: row[k] for k in METRIC_KEYS} == ref.metrics()


def test_progress_reports_every_block_up_to_the_total():
    calls = []
    overrides = [{"estimate.mass": [1.0 + 0.02 * i, 0.95]} for i in range(40)]
    rows = simulate_many(
        BASE.with_overrides({"task.duration": 0.5}), overrides, progress=lambda d, n: calls.append((d, n))
    )
    assert len(rows) == 40
    assert calls[-1] == (40, 40)
    assert [d for d, _ in calls] == sorted({d for d, _ in calls})  # strictly increasing


@pytest.mark.parametrize(
    ("bad", "key"),
    [
        ({"task.foo": 1.0}, "task.foo"),
        ({"estimate.mass": [1.0, 2.0, 3.0]}, "estimate.mass"),
        ({"controller.delay": -0.1}, "controller.delay"),
        ({"controller.delay": 0.0005}, "controller.delay"),
        ({"task.xd": [1.0, 1.0]}, "task.xd"),
    ],
)
def test_bad_override_raises_before_any_run_naming_index_and_key(bad, key):
    calls = []
    overrides = [{}, {"estimate.mass": [1.5, 1.0]}, bad]
    with pytest.raises(ScenarioError, match=r"overrides\[2\]") as info:
        simulate_many(BASE, overrides, progress=lambda d, n: calls.append(d))
    assert key in str(info.value)
    assert calls == []  # nothing ran


def test_bad_arguments_are_reported():
    with pytest.raises(ScenarioError, match="overrides"):
        simulate_many(BASE, {"estimate.mass": [1.5, 1.0]})
    with pytest.raises(ScenarioError, match=r"overrides\[0\]"):
        simulate_many(BASE, ["estimate.mass=1.5"])
    with pytest.raises(ScenarioError, match="workers"):
        simulate_many(BASE, [{}], workers=0)
    with pytest.raises(ScenarioError, match="controller"):
        simulate_many(BASE, [{}], "pid")


def test_to_frame_has_one_row_per_override(batch):
    pd = pytest.importorskip("pandas")
    frame = batch.to_frame()
    assert isinstance(frame, pd.DataFrame)
    assert list(frame["final_error_m"].isna()) == [row["final_error_m"] is None for row in batch]
    assert "estimate.mass" in frame.columns and "reason" in frame.columns


def test_the_batch_has_the_surface_of_every_result(batch, tmp_path):
    keys = batch.keys()
    assert keys[:2] == ["estimate.mass", "controller.delay"] and "reason" not in keys
    line = batch.summary()
    assert line.startswith(f"{len(OVERRIDES)} runs: 1 diverged")
    errors = sorted(r["final_error_m"] for r in batch if r["final_error_m"] is not None)
    assert f"({errors[0] * 1e3:.3g} to {errors[-1] * 1e3:.3g} mm)" in line
    assert batch.to_dict()["rows"][DIVERGING]["diverged"] is True
    lines = (batch.save(tmp_path) / "rows.csv").read_text().splitlines()
    assert len(lines) == len(OVERRIDES) + 1 and lines[0].split(",")[: len(keys)] == keys
    # no override key with numbers that vary in every row: the metric over the run
    fig = batch.plot(path=tmp_path / "rows.png")
    assert (tmp_path / "rows.png").read_bytes()[:4] == b"\x89PNG" and fig.axes[0].get_xlabel()
