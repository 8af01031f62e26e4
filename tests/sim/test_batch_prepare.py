"""A batch prepares its runs without rebuilding the whole scenario for each: every override gives the
scenario, the packed run and the error that Scenario.with_overrides and prepare give it."""

from dataclasses import replace

import numpy as np
import pytest

import musculo
from musculo.sim import batch
from musculo.sim.batch import prepare_runs
from musculo.sim.prepare import prepare

#: A base with postures, believed kinematics, Hill-type muscles, a written estimate and a tension limit.
POSED = musculo.load_scenario("swing-up").with_overrides(
    {
        "task.theta0": [0.3, 0.9],
        "task.theta_d": [1.0, 1.2],
        "task.duration": 1.0,
        "estimate.length": [0.33, 0.22],
        "estimate.com": [0.15, 0.11],
        "muscles.hill": {},
        "controller.alpha_max": 400.0,
    }
)
BASES = [(musculo.load_scenario("swing-up"), "proposed"), (POSED, "proposed"), (POSED, "feedforward")]
#: Every key the batch lays on the base's records directly, alone and together, and keys it does not.
OVERRIDES = [
    {},
    {"estimate.mass": [1.5, 0.9]},
    {"estimate.mass": (1.678, 0.95)},  # Table 3's own masses, written
    {"estimate.com": [0.16, 0.12]},
    {"estimate.mass": [2, 1], "estimate.com": [0.16, 0.12]},  # whole numbers
    {"controller.kp": [90.0, 70.0], "controller.kv": [9, 7], "controller.ki": [1.0, 2.0]},
    {"controller.gamma": 80.0, "controller.delay": 0.25},
    {"controller.delay": 0},
    {"task.xd": [0.05, 0.42], "task.duration": 2},
    {"task.x0": np.array([-0.2, 0.25]), "estimate.mass": [1.2, 1.1], "controller.kp": [60.0, 60.0]},
    {"controller.kp": [0.0, 50.0]},
    {"controller.kp": [-0.0, 50.0]},  # the same record for the schema, not to the bit
    {"controller.kp": [0, 50]},
    {"estimate.mass": [1.5, 0.9]},  # as an earlier run: its record again
    {"controller.camera_period": 0.002},  # the whole way
    {"task.theta_d": [1.1, 1.3], "controller.gamma": 90.0},  # the whole way
]


def packed(run) -> list[bytes]:
    """Every number the kernel reads of a run, as bytes (the settings field by field: not its padding)."""
    settings = [np.asarray(run.settings[name]).tobytes() for name in run.settings.dtype.names]
    arrays = (run.arm, run.sites, run.uf, run.arm_hat, run.sites_hat, run.hill)
    return settings + [np.asarray(a).tobytes() for a in arrays]


@pytest.mark.parametrize("base, kind", BASES, ids=["swing-up", "posed", "posed-feedforward"])
def test_every_override_gives_the_scenario_and_run_of_with_overrides(base, kind):
    runs = prepare_runs(base, OVERRIDES, kind)
    for override, run in zip(OVERRIDES, runs, strict=True):
        sc = base.with_overrides(override, controller=kind)
        one = prepare(sc, sc.controller(kind))
        assert run.scenario == one.scenario and run.controller == one.controller, override
        assert run.scenario.to_dict() == one.scenario.to_dict(), override
        assert run.scenario.estimate.written == one.scenario.estimate.written, override
        assert packed(run) == packed(one), override


BAD = [
    {"estimate.mass": "heavy"},
    {"estimate.mass": [1.5, True]},
    {"estimate.mass": [-1.0, 1.0]},
    {"estimate.mass": [100.0, 1.0]},  # more than any estimate of this arm
    {"estimate.com": [[0.1, 0, 0], [0.1, 0, 0]]},  # points: a MuJoCo model's
    {"controller.kp": [1.0, -1.0]},
    {"controller.delay": 0.00015},  # not whole control periods
    {"controller.delay": 20.0},  # longer than the run
    {"controller.gamma": float("nan")},
    {"task.xd": [5.0, 5.0]},  # out of reach
    {"task.duration": 0.0},
    {"task.x0": [0.1]},
]


@pytest.mark.parametrize("override", BAD, ids=[str(o) for o in BAD])
def test_a_bad_override_is_told_as_with_overrides_tells_it(override):
    base = musculo.load_scenario("swing-up")
    with pytest.raises(musculo.MusculoError) as alone:
        sc = base.with_overrides(override, controller="proposed")
        prepare(sc, sc.controller("proposed"))
    with pytest.raises(musculo.ScenarioError) as err:
        prepare_runs(base, [{}, override])
    key = f"overrides[1].{alone.value.field}" if alone.value.field else "overrides[1]"
    assert (err.value.field, err.value.problem) == (key, alone.value.problem)


def test_only_the_listed_keys_go_the_direct_way():
    """Another key, or a base its dict form does not rebuild, takes the whole way (with_overrides)."""
    base = musculo.load_scenario("swing-up")
    direct = batch._direct_base(base, "proposed")
    assert direct is not None
    quick = batch._overridden(base, direct, "proposed", {"estimate.mass": [1.5, 0.9]})
    assert quick.arm is direct.arm and quick.muscles is direct.muscles  # not built again
    whole = batch._overridden(base, direct, "proposed", {"estimate.length": [0.3, 0.25]})
    assert whole.arm is not direct.arm


def test_runs_of_a_grid_share_their_records_but_no_other_values():
    base = musculo.load_scenario("swing-up")
    grid = [{"estimate.mass": [m, 1.0], "controller.delay": d} for m in (1.2, 1.5) for d in (0.2, 0.3)]
    runs = prepare_runs(base, grid + [{"controller.delay": 0.2, "estimate.mass": [1.2, 1.0]}])
    assert runs[0].scenario.estimate is runs[1].scenario.estimate is runs[4].scenario.estimate
    assert runs[0].controller is runs[2].controller is runs[4].controller
    assert runs[0].controller is not runs[1].controller
    signs = prepare_runs(base, [{"controller.kp": [0.0, 9.0]}, {"controller.kp": [-0.0, 9.0]}])
    assert [np.copysign(1.0, r.controller.kp[0]) for r in signs] == [1.0, -1.0]
    # values that are equal but not the same to a record: each its own key (plain floats take a quick way)
    apart = [[0.0, 9.0], [-0.0, 9.0], [1, 9.0], [True, 9.0], [np.float64(1.0), 9.0], [1.0, 9.0], (1.0, 9.0)]
    apart += [[[1.0], 9.0], [1.0, 9.0, 2.0], []]
    keys = [batch._frozen(v) for v in apart]
    assert len(set(keys)) == len(keys) - 1 and keys[5] == keys[6]  # a list and a tuple: one value
    assert keys[5] == (list, ((float, (1.0).hex()), (float, (9.0).hex())))


def test_runs_that_share_their_records_share_their_plan_and_nothing_else():
    """A plan remembered from an earlier run is the plan computed anew; a changed record gets its own.

    The plan is all of a run's packing but its feed-forward, remembered by the records it reads
    (prepare's ``shared``): here two delays, a target and the gains each make one, the masses none.
    """
    base = musculo.load_scenario("swing-up")
    direct = batch._direct_base(base, "proposed")
    overrides = [
        {"estimate.mass": [1.2 + 0.1 * i, 1.0], "controller.delay": (0.2, 0.3)[i % 2]} for i in range(6)
    ]
    overrides += [{"estimate.mass": [1.3, 1.0], "task.xd": [0.02, 0.41]}, {"controller.kp": [90.0, 70.0]}]
    shared, records, runs = {}, {}, []
    for override in overrides:
        sc = batch._overridden(base, direct, "proposed", override, records)
        ctl = sc.controller("proposed")
        runs.append(prepare(sc, ctl, shared=shared))
        assert packed(runs[-1]) == packed(prepare(sc, ctl)), override
    assert len(shared) == 4
    assert [int(r.settings["delay_samples"]) for r in runs[:4]] == [200, 300, 200, 300]
    assert tuple(runs[6].settings["xd"]) == (0.02, 0.41)
    assert not np.array_equal(runs[0].uf, runs[2].uf)  # the masses: each run's own feed-forward
    # each run has arrays of its own, not the plan's
    for a, b in zip(packed_arrays(runs[0]), packed_arrays(runs[2]), strict=True):
        assert not np.shares_memory(a, b)


def packed_arrays(run) -> tuple:
    return (run.settings.base, run.arm, run.sites, run.uf, run.arm_hat, run.sites_hat, run.hill)


def test_believed_lengths_share_a_plan_by_their_values():
    """Each estimate builds its own pair of believed lengths: equal values share, others do not."""
    sc = POSED
    ctl = sc.controller("proposed")
    shared = {}
    again = replace(sc, estimate=replace(sc.estimate, length=[0.33, 0.22], mass=(1.2, 0.9)))
    other = replace(sc, estimate=replace(sc.estimate, length=[0.32, 0.22]))
    assert again.estimate.length is not sc.estimate.length
    runs = [prepare(s, ctl, shared=shared) for s in (sc, again, other)]
    assert len(shared) == 2
    for s, run in zip((sc, again, other), runs, strict=True):
        assert packed(run) == packed(prepare(s, ctl))
    assert not np.array_equal(runs[2].arm_hat, runs[0].arm_hat)


def test_preparing_leaves_the_garbage_collector_as_it_found_it(monkeypatch):
    """The collector is off while a batch is prepared, and as it was after, also after a refusal."""
    import gc

    seen = []
    real = batch._prepare_one

    def spy(*args):
        seen.append(gc.isenabled())
        return real(*args)

    monkeypatch.setattr(batch, "_prepare_one", spy)
    overrides = [{"estimate.mass": [1.2, 1.0]}, {"estimate.mass": [1.3, 1.0]}]
    was = gc.isenabled()
    try:
        for enabled in (True, False):
            (gc.enable if enabled else gc.disable)()
            assert len(prepare_runs("swing-up", overrides)) == 2
            assert gc.isenabled() is enabled
            with pytest.raises(musculo.ScenarioError, match=r"^overrides\[1\]\.estimate\.mass: "):
                prepare_runs("swing-up", [overrides[0], {"estimate.mass": [1.2, "heavy"]}])
            assert gc.isenabled() is enabled
    finally:
        (gc.enable if was else gc.disable)()
    assert seen and not any(seen)
