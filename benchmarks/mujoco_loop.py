"""MuJoCo plant benchmark: a control sample of the compiled loop against the mj_step it contains.

For each model, one process times, in turns over several rounds (thread CPU
time, so a busy machine slows both alike):

* the closed loop on MuJoCo (``PreparedRun.execute``: controller sample,
  ctrl, ``mj_step`` x substeps, the measurement), per control sample;
* plain ``mj_step`` for as many steps, called from compiled code with the
  same model and the arm starting at the same posture, per sample.

The ratio of the two medians is the loop's overhead over MuJoCo's own cost
(target: at most 1.3). Models: the paper's swing-up arm exported to MJCF
(musculo's geometry), and a user's wrapping-tendon arm with side sites
(tests/mujoco/models.py, the features of MuJoCo's arm26), with motors and with
MuJoCo muscles (MuJoCo's geometry and muscle curves), and the same arm with
MyoElbow's features (upright in another plane, a tilted elbow, joint ranges:
the end point projected onto the plane of motion). Then
``simulate_many(plant="mujoco")`` on one thread and on all, for the speed-up
of one MjData per thread, and on the wrapping arm with muscles what its
preparation (``prepare_runs``, in Python, one run after another) costs per run
and what share of the call on all threads it takes: the part of a MuJoCo batch
that does not scale with the threads.

Run ``python benchmarks/mujoco_loop.py`` (``--quick`` for fewer rounds).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

import mujoco
import numba

import musculo
from musculo.mujoco._plant_steps import STEP, functions, mj_step_n
from musculo.mujoco.plant import MujocoSource
from musculo.sim.batch import prepare_runs, run_prepared
from musculo.sim.prepare import resolve

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "mujoco"))
from models import UPRIGHT_YZ, wrapping_arm_xml  # noqa: E402


def _cases(folder: Path):
    paper = musculo.load_scenario("swing-up")
    wrap = paper.with_overrides({"task.x0": [0.25, -0.2], "task.xd": [0.1, 0.35]})
    motors, muscles = folder / "wrapping-motors.xml", folder / "wrapping-muscles.xml"
    motors.write_text(wrapping_arm_xml())
    muscles.write_text(wrapping_arm_xml(muscles=True))
    # MyoElbow's features: upright in the world's y-z plane, away from the origin, tilted elbow,
    # joint ranges, muscles whose length ranges MuJoCo cannot compute
    upright = folder / "upright-muscles.xml"
    upright.write_text(
        wrapping_arm_xml(
            muscles=True,
            lengthrange=False,
            frame=("0.1 0.2 1.0", UPRIGHT_YZ),
            tilt=6.5,
            ranges=((-1.0, 2.5), (0.0, 2.3)),
        )
    )
    posed = paper.with_overrides({"task.theta0": [0.3, 0.9], "task.theta_d": [1.0, 1.2]})
    return {
        "exported swing-up arm": (paper, MujocoSource.load()),
        "wrapping arm, motors": (wrap, MujocoSource.load(motors, "tip")),
        "wrapping arm, muscles": (wrap, MujocoSource.load(muscles, "tip")),
        "upright tilted, muscles": (posed, MujocoSource.load(upright)),
    }


def per_sample(scenario, source, rounds: int) -> tuple[float, float]:
    """Median µs per control sample of the loop and of plain mj_step."""
    run = source.prepare(*resolve(scenario, "proposed"))
    record = run.allocate()
    run.execute(record)  # compile or load
    samples = run.rows - 1
    steps = samples * int(run.settings["substeps"])
    model = run.plant.model
    fn = functions(mujoco)[STEP]
    data = mujoco.MjData(model)
    mj_step_n(fn, model._address, data._address, 1)
    loop, plain = [], []
    for _ in range(rounds):
        t = time.thread_time()
        run.execute(record)
        loop.append((time.thread_time() - t) / samples * 1e6)
        data = mujoco.MjData(model)
        data.qpos[:] = run.settings["theta0"]
        t = time.thread_time()
        mj_step_n(fn, model._address, data._address, steps)
        plain.append((time.thread_time() - t) / samples * 1e6)
    return statistics.median(loop), statistics.median(plain)


def batch(scenario, source, runs: int, rounds: int) -> tuple[float, float]:
    """Median wall seconds of ``runs`` MuJoCo runs on one thread and on all."""
    overrides = [{"estimate.mass": [1.5 + 0.01 * i, 1.0]} for i in range(runs)]
    musculo.simulate_many(scenario, overrides[:2], plant=source)
    one, every = [], []
    for _ in range(rounds):
        for workers, out in ((1, one), (None, every)):
            t = time.perf_counter()
            musculo.simulate_many(scenario, overrides, plant=source, workers=workers)
            out.append(time.perf_counter() - t)
    return statistics.median(one), statistics.median(every)


def preparing(scenario, source, runs: int, rounds: int) -> tuple[float, float]:
    """Median ms per run of preparing ``runs`` MuJoCo runs, and its share of simulate_many on all threads."""
    overrides = [{"estimate.mass": [1.3 + 0.01 * i, 1.0]} for i in range(runs)]
    prepare_runs(scenario, overrides[:2], plant=source)
    per_run, share = [], []
    for _ in range(rounds):
        t = time.perf_counter()
        prepared = prepare_runs(scenario, overrides, plant=source)
        prep = time.perf_counter() - t
        t = time.perf_counter()
        run_prepared(prepared)
        per_run.append(prep / runs * 1e3)
        share.append(prep / (prep + time.perf_counter() - t))
    return statistics.median(per_run), statistics.median(share)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer rounds (default: 9 rounds, 3 in batch)")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore", musculo.MusculoWarning)  # the notes of loading a model
    rounds = 3 if args.quick else 9
    print(f"mujoco {mujoco.__version__}, numba threads {numba.config.NUMBA_NUM_THREADS}")
    with tempfile.TemporaryDirectory() as tmp:
        cases = _cases(Path(tmp))
        print("model                     loop µs/sample   mj_step µs/sample   ratio")
        for name, (scenario, source) in cases.items():
            loop, plain = per_sample(scenario, source, rounds)
            print(f"{name:<25} {loop:>14.2f} {plain:>19.2f} {loop / plain:>7.3f}")
        scenario, source = cases["exported swing-up arm"]
        short = scenario.with_overrides({"task.duration": 2.0})
        n = 2 * numba.config.NUMBA_NUM_THREADS * 4
        one, every = batch(short, source, n, max(1, rounds // 3))
        print(
            f"simulate_many, {n} MuJoCo runs of 2 s: one thread {one:.2f} s, "
            f"{numba.config.NUMBA_NUM_THREADS} threads {every:.2f} s, speed-up {one / every:.2f}"
        )
        scenario, source = cases["wrapping arm, muscles"]
        ms, share = preparing(scenario.with_overrides({"task.duration": 2.0}), source, n, max(1, rounds // 3))
        print(
            f"preparing {n} runs of 2 s on the wrapping arm with muscles: {ms:.2f} ms per run, "
            f"{share * 100:.0f} % of simulate_many on {numba.config.NUMBA_NUM_THREADS} threads"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
