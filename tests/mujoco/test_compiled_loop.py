"""The MuJoCo plant as a plant of the one compiled loop: mj_step by address, the exported
arm against the built-in plant (believed kinematics included), many runs on threads, a
source that travels with its model, and a run that MuJoCo's warnings end."""

import pickle
import sys
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import musculo  # noqa: E402
from musculo import Plant  # noqa: E402
from musculo.mujoco._plant_steps import STEP, functions, mj_step_n  # noqa: E402
from musculo.mujoco.mjcf import export_mjcf  # noqa: E402
from musculo.mujoco.plant import MujocoSource  # noqa: E402
from musculo.sim.prepare import resolve  # noqa: E402
from musculo.sim.record import Status  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from models import wrapping_arm_xml  # noqa: E402

#: The exported arm is the built-in arm, integrated by the same RK4: the end points agree to this, m.
SAME_PLANT = 1e-9


def test_mj_step_called_by_address_is_mujocos_own(tmp_path):
    """The compiled loop's call of mj_step through its address steps exactly as mujoco.mj_step."""
    model = mujoco.MjModel.from_xml_string(wrapping_arm_xml())
    a, b = mujoco.MjData(model), mujoco.MjData(model)
    for d in (a, b):
        d.qpos[:] = [0.3, 0.9]
        d.ctrl[:] = -np.linspace(5.0, 30.0, model.nu)
    for _ in range(200):
        mujoco.mj_step(model, a)
    mj_step_n(functions(mujoco)[STEP], model._address, b._address, 200)
    assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.qvel, b.qvel)
    assert a.time == b.time > 0


def test_believed_kinematics_run_on_the_exported_arm_as_on_the_builtin_plant():
    sc = musculo.load_scenario("swing-up").with_overrides(
        {"estimate.length": [0.33, 0.22], "estimate.muscles": {"h": 0.06}, "task.duration": 3.0}
    )
    builtin = musculo.simulate(sc, "proposed")
    mj = musculo.simulate(sc, "proposed", plant="mujoco")
    plain = musculo.simulate(sc.with_overrides({"estimate.length": [0.315, 0.234]}), "proposed")
    assert float(np.abs(mj.x - builtin.x).max()) <= SAME_PLANT
    np.testing.assert_allclose(mj.alpha, builtin.alpha, rtol=0, atol=1e-6)
    # the belief matters: without it the run is another one
    assert float(np.abs(plain.x - builtin.x).max()) > 1e-3


def test_a_users_model_is_its_own_geometry(tmp_path):
    path = tmp_path / "w.xml"
    path.write_text(wrapping_arm_xml())
    sc = musculo.load_scenario("swing-up").with_overrides(
        {"estimate.length": [0.33, 0.22], "task.duration": 0.1}
    )
    with pytest.raises(musculo.PlantError) as err:
        musculo.simulate(sc, "proposed", plant=Plant.mujoco(str(path), end_site="tip"))
    assert err.value.field == "estimate.length, estimate.muscles"
    with pytest.raises(musculo.ScenarioError) as err:
        musculo.simulate_many(
            "swing-up", [{"arm.mass": [1.0, 1.0]}], plant=Plant.mujoco(str(path), end_site="tip"
        ))
    assert err.value.field == "overrides[0].arm.mass"


@pytest.mark.parametrize("user", [False, True], ids=["exported", "wrapping"])
def test_simulate_many_on_mujoco_equals_simulate_run_by_run(tmp_path, user):
    """One MjData per thread: each row and trajectory is that run's own simulate()."""
    model, site = None, None
    sc = musculo.load_scenario("swing-up").with_overrides({"task.duration": 1.0})
    if user:
        model, site = tmp_path / "w.xml", "tip"
        model.write_text(wrapping_arm_xml(muscles=True))
        model = str(model)
        sc = sc.with_overrides({"task.x0": [0.25, -0.2], "task.xd": [0.1, 0.35]})
    overrides = [{"estimate.mass": [1.3 + 0.1 * i, 0.9]} for i in range(4)] + [
        {"controller.kp": [50.0, 50.0]}
    ]
    rows = musculo.simulate_many(
        sc, overrides, trajectories=True, workers=2, plant=Plant.mujoco(model, end_site=site
    ))
    assert [r.plant for r in rows.results] == ["mujoco"] * len(overrides)
    for override, row, got in zip(overrides, rows, rows.results, strict=True):
        one = musculo.simulate(
            sc.with_overrides(override), "proposed", plant=Plant.mujoco(model, end_site=site
        ))
        for key in ("theta", "x", "alpha", "v") + (("ctrl", "act") if user else ()):
            assert np.array_equal(getattr(got, key), getattr(one, key)), key
        expect = one.metrics()
        assert {k: row[k] for k in expect} == pytest.approx(expect, nan_ok=True)
    # the runs differ: the overrides reached them
    assert len({row["final_error_m"] for row in rows}) == len(overrides)


def test_a_source_carries_its_model_compiled(tmp_path):
    """Pickled (as a cluster's chunk carries it), the source runs without the file."""
    path = tmp_path / "w.xml"
    path.write_text(wrapping_arm_xml())
    source = MujocoSource.load(path, "tip")
    blob = pickle.dumps(source)
    path.unlink()
    copy = pickle.loads(blob)
    sc, ctrl = resolve(
        musculo.load_scenario("swing-up").with_overrides(
            {"task.duration": 0.5, "task.x0": [0.25, -0.2], "task.xd": [0.1, 0.35]}
        ),
        "proposed",
    )
    a, b = source.prepare(sc, ctrl).run(), copy.prepare(sc, ctrl).run()
    assert np.array_equal(a.x, b.x) and not a.diverged


def test_a_control_mujoco_refuses_ends_the_run(tmp_path):
    """MuJoCo zeroes a huge control and goes on; the run ends there, saying why.

    A force bound keeps gamma at most 1e6 N, so the huge control comes from
    a feedback gain instead (the proposed controller's first sample).
    """
    sc = musculo.load_scenario("swing-up").with_overrides(
        {"controller.kp": [1e12, 1e12], "task.duration": 0.5}, controller="proposed"
    )
    r = musculo.simulate(sc, "proposed", plant="mujoco")
    assert r.status is Status.PLANT_FAILED and r.diverged
    assert len(r.t) == 1 and "MuJoCo" in r.reason
    # the built-in plant takes the same tensions and goes on (or diverges) by itself
    assert musculo.simulate(sc, "proposed").status is not Status.PLANT_FAILED


def test_the_exported_model_is_the_scenarios_arm():
    """The source exports each run's own arm: an override of the arm changes the MuJoCo model."""
    heavy = musculo.load_scenario("swing-up").with_overrides({"arm.mass": [1.8, 1.2], "task.duration": 1.0})
    mj = musculo.simulate(heavy, "proposed", plant="mujoco")
    assert float(np.abs(mj.x - musculo.simulate(heavy, "proposed").x).max()) <= SAME_PLANT
    assert "1.8" in export_mjcf(heavy)


def test_a_mujoco_run_lets_other_threads_run():
    """The compiled loop and mj_step release the GIL: one MjData per thread can run side by side.

    This thread watches the other's record fill: it can see a run half done
    only if the run let it run meanwhile.
    """
    import threading

    sc = musculo.load_scenario("swing-up").with_overrides({"task.duration": 4.0})
    run = MujocoSource.load().prepare(*resolve(sc, "proposed"))
    record = run.allocate()
    run.execute(record)  # compiled or loaded before the watch
    record.theta[:] = np.nan
    worker = threading.Thread(target=run.execute, args=(record,))
    seen_half_done = False
    worker.start()
    while worker.is_alive() and not seen_half_done:
        seen_half_done = not np.isnan(record.theta[10, 0]) and np.isnan(record.theta[-1, 0])
    worker.join()
    assert seen_half_done
    assert not np.isnan(record.theta).any()
