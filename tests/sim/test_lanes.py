"""The batch's lanes: runs of one shape side by side, each with simulate()'s numbers to the bit.

The lane loop (:func:`musculo.sim._loop.lane_loop`) is a second loop over the
same per-run arithmetic as :func:`musculo.sim._loop.closed_loop`; these tests
pin the two together: random batches of varied runs (gains, estimates,
targets, lengths, diverging runs, every controller and limit kind, believed
kinematics, substeps, ideal and Hill-type muscles under both activation
mappings) against one-by-one ``simulate()``, array by array and metric by
metric, and the lanes' trigonometry against the one-run one for angles beyond
the polynomial's range and not finite.
"""

import math

import numpy as np
import pytest

import musculo
from musculo import simulate_many
from musculo.physics._dynamics import trig_lanes
from musculo.physics._trig import TRIG_RANGE, angles, sincos
from musculo.sim import batch as batch_module
from musculo.sim.batch import LANE_MIN, prepare_runs
from musculo.sim.metrics import METRIC_KEYS
from musculo.sim.record import LANE_FIELDS, RUN_DTYPE, Lanes, Status, lane_shape

RNG = np.random.default_rng(20260519)
UP = musculo.load_scenario("swing-up")
KP, KV, KI = (np.asarray(getattr(UP.controller("proposed"), g)) for g in ("kp", "kv", "ki"))


def varied(n: int, durations=(0.6, 0.8, 1.0)) -> list[dict]:
    """``n`` random swing-ups: estimates, gains and target off, three lengths."""
    out = []
    for i in range(n):
        u = RNG.uniform(-1.0, 1.0, 8)
        out.append(
            {
                "task.duration": durations[i % len(durations)],
                "estimate.mass": [1.5 * (1 + 0.4 * u[0]), 1.0 + 0.4 * u[1]],
                "controller.kp": (KP * (1 + 0.3 * u[2])).tolist(),
                "controller.kv": (KV * (1 + 0.3 * u[3])).tolist(),
                "controller.ki": (KI * (1 + 0.5 * u[4])).tolist(),
                "task.xd": (np.asarray(UP.task.xd) + 0.02 * u[5:7]).tolist(),
            }
        )
    return out


def assert_same(rows, results, scenario, overrides, kind):
    """Every row and trajectory of the batch is simulate()'s of that override, to the bit."""
    for i, (d, row, got) in enumerate(zip(overrides, rows, results, strict=True)):
        ref = musculo.simulate(scenario.with_overrides(d, controller=kind), kind)
        for name in ("t", "theta", "dtheta", "x", "dx", "alpha", "v"):
            np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=f"run {i}: {name}")
        for name in ("ctrl", "act"):  # Hill-type muscles' commands and activations, else None
            assert (getattr(got, name) is None) == (getattr(ref, name) is None), f"run {i}: {name}"
            if ref.ctrl is not None:
                np.testing.assert_array_equal(
                    getattr(got, name), getattr(ref, name), err_msg=f"run {i}: {name}"
                )
        assert {k: row[k] for k in METRIC_KEYS} == ref.metrics(), f"run {i}"
        assert (got.status, got.pull_clips, got.infeasible, row["reason"]) == (
            ref.status,
            ref.pull_clips,
            ref.infeasible,
            ref.reason,
        ), f"run {i}"


def test_random_batch_with_diverging_and_shorter_runs_equals_simulate(lane_blocks):
    overrides = varied(40)
    # far too stiff for the delay: these diverge, at different samples
    for i, kp in ((3, 3e4), (17, 1e6), (28, 6e4)):
        overrides[i]["controller.kp"] = [kp, kp]
    # unbounded, run 17 spins up to angles beyond the polynomial's range, then overflows
    overrides[17]["sim.max_speed"] = 1e300
    overrides[9]["sim.max_speed"] = 4.0  # stopped for speed while it swings up
    b = simulate_many(UP, overrides, "proposed", trajectories=True)
    assert sum(lane_blocks) == 40 and all(n >= LANE_MIN for n in lane_blocks)
    assert {Status.from_reason(row["reason"]) for row in b} == {
        Status.FINISHED,
        Status.TOO_FAST,
        Status.NON_FINITE,
    }
    assert np.abs(b.results[17].theta).max() > TRIG_RANGE
    assert len({len(r.t) for r in b.results}) >= 5  # three lengths and the early ends
    assert_same(b, b.results, UP, overrides, "proposed")
    # without trajectories the lanes sum the metrics as they go, and keep only the end points:
    # the same rows (two blocks of 20 runs, each computed as 32 lanes)
    assert [dict(r) for r in simulate_many(UP, overrides, "proposed")] == [dict(r) for r in b]


@pytest.mark.parametrize(
    ("scenario", "kind", "extra"),
    [
        ("swing-up", "feedforward", {}),  # no feedback: J_hat stays 0
        ("swing-up-limit", "proposed", {}),  # the output limit scales (eq. 18)
        ("swing-up-limit", "proposed", {"controller.saturation": "clip"}),
        ("swing-down", "proposed", {"sim.substeps": 2, "controller.delay": 0.1}),
        ("swing-up", "proposed", {"estimate.length": [0.33, 0.22]}),  # believed kinematics
    ],
)
def test_every_shape_in_lanes_equals_simulate(lane_blocks, scenario, kind, extra):
    sc = musculo.load_scenario(scenario)
    overrides = [d | extra for d in varied(LANE_MIN + 2, durations=(0.6, 0.5))]
    b = simulate_many(sc, overrides, kind, trajectories=True)
    assert lane_blocks == [LANE_MIN + 2]
    assert_same(b, b.results, sc, overrides, kind)


@pytest.mark.parametrize(
    ("activation", "extra"),
    [
        ("inverse", {}),
        ("proportional", {"sim.substeps": 2}),
        ("inverse", {"estimate.length": [0.33, 0.22]}),  # believed kinematics
    ],
)
def test_hill_muscles_in_lanes_equal_simulate(lane_blocks, activation, extra):
    """Hill-type muscles side by side: activations, commands, infeasible counts, a run stopped early."""
    overrides = [
        d | extra | {"muscles.hill": {}, "controller.activation": activation}
        for d in varied(LANE_MIN + 2, durations=(0.6, 0.5))
    ]
    overrides[5]["sim.max_speed"] = 1.0  # stopped for speed while it swings up
    overrides[7]["controller.kp"] = [3e4, 3e4]  # asks for more than the muscles can give
    b = simulate_many(UP, overrides, "proposed", trajectories=True)
    assert lane_blocks == [LANE_MIN + 2]
    assert Status.from_reason(b[5]["reason"]) != Status.FINISHED
    assert sum(r.infeasible for r in b.results) > 0  # the count is exercised
    assert_same(b, b.results, UP, overrides, "proposed")
    # without trajectories the same rows
    assert [dict(r) for r in simulate_many(UP, overrides, "proposed")] == [dict(r) for r in b]


def test_mixed_batch_groups_by_shape_and_keeps_the_order(lane_blocks):
    """Three delays in one lane shape (each run reads its own slot of the line); Hill-type muscles a
    group too small for lanes; the camera period and noise one by one."""
    overrides = varied(2 * LANE_MIN + 18, durations=(0.6,))
    for i, d in enumerate(overrides):
        d["controller.delay"] = (0.3, 0.2)[i % 2]
        if i % 9 == 4:
            d["controller.delay"] = 0.1  # runs beside the others all the same
        if i % 11 == 5:
            d["muscles.hill"] = {}  # Hill-type muscles: their own shapes, groups too small for lanes
    # the camera and noise of SPEC sec. 11 never run in lanes
    overrides[7]["controller.camera_period"] = 0.02
    overrides[13] |= {"controller.camera_noise": 0.001, "sim.seed": 3}
    overrides[21] |= {"muscles.noise": 0.05, "sim.seed": 4}
    runs = prepare_runs(UP, overrides, "proposed")
    shapes = {lane_shape(r.settings, r.sites, r.sites_hat) for r in runs}
    hill = {lane_shape(r.settings, r.sites, r.sites_hat) for r in runs if r.is_hill}
    assert None in shapes and None not in hill and len(shapes - hill) == 2 and len(hill) == 1
    in_lanes = sum(not r.is_hill and lane_shape(r.settings, r.sites, r.sites_hat) is not None for r in runs)
    rows = simulate_many(UP, overrides, "proposed", trajectories=True)
    assert sum(lane_blocks) == in_lanes < len(overrides)
    assert_same(rows, rows.results, UP, overrides, "proposed")
    # and without trajectories, on one thread, the same rows
    assert [dict(r) for r in simulate_many(UP, overrides, "proposed", workers=1)] == [dict(r) for r in rows]


def test_every_settings_field_has_its_place_in_the_lanes():
    """A new field of RUN_DTYPE must be placed in LANE_FIELDS: lane, shared or plain."""
    assert set(LANE_FIELDS) == set(RUN_DTYPE.names)
    assert set(LANE_FIELDS.values()) <= {"lane", "shared", "plain"}
    lane = [f for f, how in LANE_FIELDS.items() if how == "lane"]
    assert Lanes._fields == ("settings", *lane, "arm", "sites", "uf", "arm_hat", "sites_hat", "hill")
    variants = [
        {},
        {"controller.delay": 0.2},
        {"muscles.hill": {}},
        {"muscles.hill": {}, "controller.activation": "proportional"},
        {"estimate.mass": [2.0, 1.0]},
        {"controller.camera_period": 0.02},
        {"controller.camera_noise": 0.001},
        {"controller.camera_velocity_noise": 0.05},
        {"muscles.noise": 0.05},
        {"controller.camera_period": 0.001, "sim.seed": 9},  # the plain camera: a frame every sample
    ]
    runs = prepare_runs(UP, variants)
    keys = [lane_shape(r.settings, r.sites, r.sites_hat) for r in runs]
    assert keys[0] == keys[1] == keys[4] == keys[9]  # a delay, masses: each run's own, in its lane
    assert None not in keys[2:4] and len({keys[0], keys[2], keys[3]}) == 3  # Hill-type: by activation mapping
    assert all(k is None for k in keys[5:9])


def test_lane_trigonometry_is_the_one_run_trigonometry_bit_for_bit():
    """Angles of every kind side by side: the polynomial's, beyond its range (libm), not finite."""
    n = 37  # the vector loops' remainders too
    th1 = RNG.uniform(-4.0, 4.0, n)
    th2 = RNG.uniform(-4.0, 4.0, n)
    th1[[3, 11, 30]] = [3.0 * TRIG_RANGE, -1e12, math.nan]
    th2[[3, 20, 31]] = [5.0, math.inf, -2.5 * TRIG_RANGE]
    trig = np.empty((6, n))
    trig_lanes(th1, th2, trig, n)
    for l in range(n):
        alone = angles(*sincos(float(th1[l])), *sincos(float(th2[l])))
        np.testing.assert_array_equal(trig[:, l], alone, err_msg=f"lane {l}")


def test_lanes_switched_off_give_the_same_rows_one_by_one(lane_blocks):
    runs = prepare_runs(UP, varied(LANE_MIN, durations=(0.4,)), "proposed")
    one_by_one = batch_module.run_prepared(runs, lanes=False)
    assert lane_blocks == []
    side_by_side = batch_module.run_prepared(runs)
    assert lane_blocks == [LANE_MIN]
    assert [dict(r) for r in one_by_one] == [dict(r) for r in side_by_side]


def test_runs_with_no_step_have_no_settling_time_in_lanes_as_in_simulate(lane_blocks):
    """x0 == x_d (and a step below NO_STEP_M): no settling time to x_d, no overshoot, lanes as simulate()."""
    overrides = varied(LANE_MIN + 2, durations=(0.6, 0.5))
    x0 = list(UP.task.x0)
    for i in range(0, LANE_MIN + 2, 3):
        overrides[i]["task.xd"] = x0
    overrides[4]["task.xd"] = [x0[0] + 3e-7, x0[1]]
    b = simulate_many(UP, overrides, "proposed", trajectories=True)
    assert lane_blocks == [LANE_MIN + 2]
    assert_same(b, b.results, UP, overrides, "proposed")
    for i, row in enumerate(b):
        still = i % 3 == 0 or i == 4
        assert (row["overshoot_m"] is None) == still, i  # a short run may also never settle: not asked
        if still:
            assert row["settling_time_s"] is None, i
        assert row["final_error_m"] is not None and row["peak_force_N"] is not None
    assert [dict(r) for r in simulate_many(UP, overrides, "proposed")] == [dict(r) for r in b]


def test_runs_of_one_delay_share_their_lane_blocks(lane_blocks, monkeypatch):
    """Interleaved delays of one length: each block holds runs of one delay, each run simulate()'s numbers."""
    overrides = varied(2 * LANE_MIN, durations=(0.5,))
    for i, d in enumerate(overrides):
        d["controller.delay"] = (0.3, 0.2)[i % 2]
    packed = []
    real = batch_module._pack_lanes

    def keeping(block, most=batch_module.LANES):
        lanes = real(block, most)
        packed.append((block, lanes))
        return lanes

    monkeypatch.setattr(batch_module, "_pack_lanes", keeping)
    b = simulate_many(UP, overrides, "proposed", trajectories=True)
    assert lane_blocks == [LANE_MIN, LANE_MIN]
    ((block, lanes),) = packed
    for count, run in zip(lanes.count, lanes.run, strict=True):
        delays = block.settings["delay_samples"][run[:count]]
        assert len(set(delays.tolist())) == 1
    assert_same(b, b.results, UP, overrides, "proposed")
