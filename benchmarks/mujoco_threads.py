"""MuJoCo runs on threads: wall time of many runs on one thread against two, for both MuJoCo loops.

* the planar MuJoCo loop: ``musculo.simulate_many(..., plant=Plant.mujoco(model), workers=W)`` on the
  wrapping-tendon arm with MuJoCo muscles (tests/mujoco/models.py), preparation included;
* the chain loop: prepared chain runs of the coupled six-joint test arm
  (tests/mujoco/chain_models.py) run by a thread pool of W threads, as chain sweeps run them.

Each figure is the median wall time over ``--rounds`` rounds, W = 1 and W = 2
in turns; the speed-up is their ratio. Measure on an idle machine: another
job on the second core halves it.

Run ``python benchmarks/mujoco_threads.py [--rounds 3] [--runs 40]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import musculo
from musculo.config.chain import ChainController, ChainScenario, ChainTask
from musculo.mujoco.chain_run import prepare_chain

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "mujoco"))
from chain_models import INDEPENDENT, REACH_COUPLED, coupled_xml  # noqa: E402
from models import wrapping_arm_xml  # noqa: E402


def wrapping_arm(folder: Path):
    """The wrapping-tendon arm with MuJoCo muscles, written into ``folder``, and its 2 s swing-up.

    Returns the plant and the scenario (``benchmarks/atlas_dask.py`` runs them too).
    """
    arm = folder / "wrapping.xml"
    arm.write_text(wrapping_arm_xml(muscles=True))
    plant = musculo.Plant.mujoco(str(arm), end_site="tip")
    scenario = musculo.load_scenario("swing-up").with_overrides(
        {"task.x0": [0.25, -0.2], "task.xd": [0.1, 0.35], "task.duration": 2.0}
    )
    return plant, scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--runs", type=int, default=40)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    folder = Path(tempfile.mkdtemp())
    plant, scenario = wrapping_arm(folder)
    overrides = [{"estimate.mass": [1.4 + 0.01 * (i % 7), 1.0]} for i in range(args.runs)]
    musculo.simulate_many(scenario, overrides[:2], plant=plant)  # compile or load

    chain_path = folder / "coupled.xml"
    chain_path.write_text(coupled_xml(muscles=False))
    chain = musculo.Plant.mujoco(str(chain_path)).chain
    posture = {j: REACH_COUPLED[0][j] for j in INDEPENDENT}
    start = {j: v + 0.05 for j, v in posture.items()}
    cs = ChainScenario(
        task=ChainTask(duration=2.0, theta0=start, theta_d=posture),
        controller=ChainController(internal_force=(200.0,) * chain.m, kp=(100.0,), kv=(10.0,), ki=(20.0,)),
    )
    prepared = [prepare_chain(chain, cs, say=False) for _ in range(args.runs)]
    prepared[0].run()

    def planar(workers: int) -> float:
        t = time.perf_counter()
        musculo.simulate_many(scenario, overrides, plant=plant, workers=workers)
        return time.perf_counter() - t

    def chained(workers: int) -> float:
        t = time.perf_counter()
        with ThreadPoolExecutor(max_workers=workers) as pool:
            list(pool.map(lambda p: p.run(), prepared))
        return time.perf_counter() - t

    for name, fn in (("planar MuJoCo loop (simulate_many)", planar), ("chain loop (thread pool)", chained)):
        one, two = [], []
        for r in range(args.rounds):  # in turns, each order as often
            if r % 2:
                two.append(fn(2))
                one.append(fn(1))
            else:
                one.append(fn(1))
                two.append(fn(2))
        a, b = statistics.median(one), statistics.median(two)
        print(f"{name:38s} {args.runs} runs: 1 thread {a:6.2f} s, 2 threads {b:6.2f} s", end="")
        print(f", speed-up {a / b:4.2f}x")


if __name__ == "__main__":
    main()
