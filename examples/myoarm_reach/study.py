"""MyoSuite's myoArm held at its reach target by the paper's controller: the numbers of docs/myoarm.md.

The model is MyoSuite's reach model (``build_model.py``), the thumb held at
its default angle (its two muscles cannot balance it), the tip site ``IFtip``
sent to MyoSuite's fixed target (-0.2, -0.2, 1.2) m. The target posture is the
one inside the joint ranges closest to the model's default (inverse
kinematics); the start is the posture closest to it whose tip is 30 mm lower.
The controller is the paper's, in 3-D: u_f from ``internal_force = "auto"``
held as activations, and the task-space PID (Kp 15, Kv 0.8, Ki 4) on the
tip measured 0.3 s late, every 2 ms, MuJoCo stepping at 1 ms.

Run ``python study.py PATH/TO/myo_sim [--out DIR] [--duration S]``; it prints
Markdown tables and writes DIR/myoarm_study.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
import warnings
from pathlib import Path

import numpy as np
from build_model import TARGET, build

import musculo
from musculo.config.chain import ChainController, ChainEstimate, ChainScenario, ChainTask
from musculo.files import write_text
from musculo.mujoco.chain_geometry import ChainGeometry
from musculo.mujoco.chain_run import design, prepare_chain

#: The bodies of the shoulder side and of the forearm (for "shoulder heavy, forearm light").
SHOULDER = ("clavicle", "scapula", "humerus")
FOREARM = ("ulna", "radius")
GAINS = {"kp": (15.0,), "kv": (0.8,), "ki": (4.0,)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("myo_sim", type=Path, help="a checkout of MyoHub/myo_sim")
    parser.add_argument("--out", type=Path, default=Path("out/myoarm"), help="folder of the JSON")
    parser.add_argument("--duration", type=float, default=10.0, help="each run's duration, s")
    args = parser.parse_args()
    warnings.simplefilter("ignore", musculo.SetupNote)
    model = build(args.myo_sim)
    plant = musculo.Plant.mujoco(model, end_site="IFtip", hold="off-chain")
    chain = plant.chain
    print(chain.summary())
    G = ChainGeometry(chain)
    xd = np.array(TARGET)
    zd = G.inverse_kinematics(xd, G.default())
    z0 = G.inverse_kinematics(xd + [0.0, 0.0, -0.03], zd)
    print("target posture:", ", ".join(f"{j} {v:.4f}" for j, v in zip(chain.joints, zd, strict=True)), "rad")
    print("contacts at the target:", G.contacts(zd) or "none")
    base = ChainScenario(
        name="myoarm-reach",
        task=ChainTask(duration=args.duration, theta0=tuple(z0), xd=tuple(xd)),
        controller=ChainController(kind="proposed", delay=0.3, **GAINS),
    )
    report = {"model": chain.summary(), "theta_d": dict(zip(chain.joints, zd.tolist(), strict=True))}

    # the feed-forward's stiffness at the target
    fields = []
    for label, hold in (("thumb held", "off-chain"), ("thumb and wrist held", "thumb+wrist")):
        if hold == "off-chain":
            the_chain, sc = chain, base
        else:
            held = {
                "cmc_abduction": 0.0,
                "cmc_flexion": 0.0,
                "deviation": float(zd[5]),
                "flexion": float(zd[6]),
            }
            the_chain = musculo.Plant.mujoco(model, end_site="IFtip", hold=held).chain
            sc = dataclasses.replace(
                base,
                task=ChainTask(
                    duration=args.duration, theta_d=dict(zip(chain.joints[:5], zd[:5].tolist(), strict=True))
                ),
            )
        d = design(the_chain, sc)
        fields.append(
            {
                "set-up": label,
                "lam_min_held_Nm_per_rad": d.lam_min,
                "lam_min_as_tension_sources_Nm_per_rad": d.lam_min_sources,
                "weak_joints": list(d.weak_joints),
                "activations": [float(d.activations.min()), float(d.activations.max())],
            }
        )
    report["field"] = fields
    print("\n| set-up | smallest eigenvalue, held (N m/rad) | as tension sources | weakest along |")
    print("|---|---|---|---|")
    for f in fields:
        print(
            f"| {f['set-up']} | {f['lam_min_held_Nm_per_rad']:.3f} | "
            f"{f['lam_min_as_tension_sources_Nm_per_rad']:.3f} | {', '.join(f['weak_joints'])} |"
        )

    every = ChainEstimate(mass_scale=1.2)
    split = ChainEstimate(mass_scale={**{b: 1.2 for b in SHOULDER}, **{b: 0.8 for b in FOREARM}})
    ctrl = base.controller
    runs = [
        ("exact masses", base),
        ("every body 20 % heavy", dataclasses.replace(base, estimate=every)),
        ("shoulder 20 % heavy, forearm 20 % light", dataclasses.replace(base, estimate=split)),
        (
            "every body heavy, activations 0.02-0.9",
            dataclasses.replace(
                base, estimate=every, controller=dataclasses.replace(ctrl, activation_range=(0.02, 0.9))
            ),
        ),
        (
            "every body heavy, Ki 10",
            dataclasses.replace(base, estimate=every, controller=dataclasses.replace(ctrl, ki=(10.0,))),
        ),
        (
            "exact, inverse activations",
            dataclasses.replace(base, controller=dataclasses.replace(ctrl, activation="inverse")),
        ),
        (
            "feed-forward alone, held",
            dataclasses.replace(base, controller=dataclasses.replace(ctrl, kind="feedforward")),
        ),
        (
            "feed-forward alone, inverse",
            dataclasses.replace(
                base, controller=dataclasses.replace(ctrl, kind="feedforward", activation="inverse")
            ),
        ),
    ]
    rows = []
    print("\n| run | final error (mm) | within 12.5 mm from (s) | swing, last 2 s (mm) | status |")
    print("|---|---|---|---|---|")
    for label, sc in runs:
        t = time.perf_counter()
        result = prepare_chain(chain, sc, say=False).run()
        m = result.metrics()
        rows.append({"run": label, **m, "seconds": time.perf_counter() - t})
        settled = "never" if m["settled_s"] is None else f"{m['settled_s']:.2f}"
        print(
            f"| {label} | {1e3 * m['final_error_m']:.2f} | {settled} | {1e3 * m['swing_m']:.2f} "
            f"| {m['status']} |",
            flush=True,
        )
    report["runs"] = rows

    basin = []
    print("\n| start (mm from the target) | final error (mm) | within 12.5 mm from (s) |")
    print("|---|---|---|")
    for dist in (0.03, 0.06):
        for axis, name in enumerate("xyz"):
            for sign in (1, -1):
                offset = np.zeros(3)
                offset[axis] = sign * dist
                try:
                    start = G.inverse_kinematics(xd + offset, zd)
                except musculo.PlantError as exc:
                    basin.append({"offset_m": offset.tolist(), "refused": str(exc)})
                    continue
                sc = dataclasses.replace(base, task=dataclasses.replace(base.task, theta0=tuple(start)))
                m = prepare_chain(chain, sc, say=False).run().metrics()
                basin.append({"offset_m": offset.tolist(), **m})
                settled = "never" if m["settled_s"] is None else f"{m['settled_s']:.2f}"
                label = f"{'+' if sign > 0 else '-'}{1e3 * dist:.0f} {name}"
                print(f"| {label} | {1e3 * m['final_error_m']:.2f} | {settled} |", flush=True)
    report["basin"] = basin
    args.out.mkdir(parents=True, exist_ok=True)
    write_text(args.out / "myoarm_study.json", json.dumps(report, indent=2, default=float) + "\n")
    print(f"\nwrote {args.out / 'myoarm_study.json'}")


if __name__ == "__main__":
    main()
