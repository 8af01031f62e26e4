"""Chain-arm benchmark: a control sample of the chain loop against the mj_step it contains, and "auto".

For each model one process times, in turns over several rounds (thread CPU
time, so a busy machine slows both alike):

* the chain loop (``PreparedChain.run``: measurement, delayed task PID,
  output limit, activations, ``mj_step`` x substeps), per control sample;
* plain ``mj_step`` for as many steps from the same start, called from
  compiled code, per sample.

The ratio of the medians is the loop's overhead over MuJoCo's own cost
(target: at most 1.3). It also times the feed-forward's design with
``internal_force = "auto"`` (the semidefinite programme and the stiffness
terms; target: under 10 s; the coupled arm's design uses the zero internal
force). Models: the coupled six-joint test arm
(tests/mujoco/chain_models.py) and, with ``--myoarm PATH`` (a myo_sim
checkout), MyoSuite's reach model held at its target as in
examples/myoarm_reach.

Run ``python benchmarks/chain_loop.py [--myoarm PATH/TO/myo_sim] [--quick]``.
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

import musculo
from musculo.config.chain import ChainController, ChainScenario, ChainTask
from musculo.mujoco._plant_steps import STEP, functions, mj_step_n
from musculo.mujoco.chain_geometry import ChainGeometry
from musculo.mujoco.chain_run import design, prepare_chain

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "mujoco"))
sys.path.insert(0, str(ROOT / "examples" / "myoarm_reach"))
from chain_models import INDEPENDENT, REACH_COUPLED, coupled_xml  # noqa: E402


def _cases(folder: Path, myoarm: Path | None):
    path = folder / "coupled.xml"
    path.write_text(coupled_xml().replace("<muscle ", '<muscle range="0.2 1.0" lmin="0.1" lmax="1.9" '))
    posture = {j: REACH_COUPLED[0][j] for j in INDEPENDENT}
    start = {j: v + 0.05 for j, v in posture.items()}
    cases = {
        "coupled 6-joint arm (4 independent), 13 muscles": (
            musculo.Plant.mujoco(str(path)),
            ChainScenario(
                task=ChainTask(duration=2.0, theta0=start, theta_d=posture),
                controller=ChainController(internal_force="zero"),
            ),
        )
    }
    if myoarm is not None:
        from build_model import TARGET, build

        plant = musculo.Plant.mujoco(build(myoarm), end_site="IFtip", hold="off-chain")
        scenario = ChainScenario.load(ROOT / "examples" / "myoarm_reach" / "reach.toml")
        cases["myoArm reach (7 independent, 34 muscles)"] = (plant, scenario)
        assert tuple(scenario.task.xd) == TARGET
    return cases


def _cpu(fn) -> float:
    t = time.thread_time()
    fn()
    return time.thread_time() - t


def measure(plant, scenario, rounds: int) -> dict:
    """Median µs per control sample of the loop and of plain mj_step, and the design's seconds."""
    t = time.perf_counter()
    design(plant.chain, scenario)
    design_s = time.perf_counter() - t
    prepared = prepare_chain(plant.chain, scenario, say=False)
    prepared.run()  # compile or load
    samples = prepared.samples
    steps = samples * prepared.control.substeps
    model = prepared.model
    data = mujoco.MjData(model)
    G = ChainGeometry(plant.chain, model)
    fn = functions(mujoco)[STEP]

    def plain():
        data.qpos[:] = G.qpos(prepared.design.z0)
        data.qvel[:] = 0.0
        data.act[:] = 0.0
        mj_step_n(fn, model._address, data._address, steps)

    plain()
    loop_us, step_us = [], []
    for _ in range(rounds):
        loop_us.append(1e6 * _cpu(prepared.run) / samples)
        step_us.append(1e6 * _cpu(plain) / samples)
    return {
        "loop_us": statistics.median(loop_us),
        "mj_step_us": statistics.median(step_us),
        "design_s": design_s,
        "substeps": prepared.control.substeps,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--myoarm", type=Path, default=None, help="a checkout of MyoHub/myo_sim")
    parser.add_argument("--quick", action="store_true", help="3 rounds instead of 7")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    rounds = 3 if args.quick else 7
    with tempfile.TemporaryDirectory() as folder:
        cases = _cases(Path(folder), args.myoarm)
        print(f"{'model':52s} {'loop µs/sample':>15s} {'mj_step µs/sample':>18s}", end="")
        print(f" {'ratio':>6s} {'auto s':>7s}")
        for name, (plant, scenario) in cases.items():
            r = measure(plant, scenario, rounds)
            ratio = r["loop_us"] / r["mj_step_us"]
            print(
                f"{name:52s} {r['loop_us']:15.1f} {r['mj_step_us']:18.1f} {ratio:6.3f} {r['design_s']:7.2f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
