"""Preparation benchmark: what ``prepare_runs`` costs per run, and a sample of batch results to compare.

``python benchmarks/prepare_runs.py`` times :func:`musculo.sim.batch.prepare_runs`
(CPU time of this thread, ``time.thread_time``, median of ``--rounds``) on
``--runs`` varied swing-ups: the estimated masses off by up to 40 % and the
delay one of 0.2, 0.25, 0.3 and 0.35 s (the public batch of
``benchmarks/lanes.py``), and the same with the gains and the target varied
too (the lanes benchmark's own runs).

``--save FILE.npz`` instead runs a sample of batches through
:func:`musculo.simulate_many` (with ``trajectories``) and saves every row's
metrics and every run's time series; ``--compare A.npz B.npz`` says whether two
such files hold the same numbers, array by array (``np.array_equal``), e.g. of
this tree and of another: run the same script with each tree's ``src`` on
``PYTHONPATH``. The sample: the keys a sweep varies (masses, centres of mass,
gains, gamma, delay, start, target, duration), keys that rebuild the scenario
(believed link lengths, a camera period), Hill-type muscles, bad overrides'
messages, and runs on a user's MuJoCo model when ``mujoco`` is installed.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

import musculo
from musculo.sim.batch import prepare_runs
from musculo.sim.metrics import METRIC_KEYS

sys.path.insert(0, str(Path(__file__).resolve().parent))
from lanes import DELAYS, overrides, public_overrides  # noqa: E402


def _sample() -> list[tuple[str, object, list[dict], str, dict]]:
    """(name, scenario, overrides, controller, keywords) of the batches compared by ``--save``."""
    rng = np.random.default_rng(7)
    short = musculo.load_scenario("swing-up").with_overrides({"task.duration": 1.0})
    varied = []
    for i in range(160):
        u = rng.uniform(-1.0, 1.0, 8)
        varied.append(
            {
                "estimate.mass": [1.5 * (1 + 0.4 * u[0]), 1.0 * (1 + 0.4 * u[1])],
                "controller.kp": [150.0 * (1 + 0.3 * u[2]), 100.0 * (1 + 0.3 * u[3])],
                "controller.delay": DELAYS[i % 2],
                "task.xd": [0.02 * u[4], 0.4 + 0.02 * u[5]],
            }
            | ({"estimate.com": [0.16 + 0.01 * u[6], 0.12]} if i % 3 == 0 else {})
            | ({"controller.gamma": 100.0 + 30 * u[7]} if i % 5 == 0 else {})
            | ({"task.x0": [-0.2, 0.2 + 0.01 * u[6]], "task.duration": 0.8} if i % 7 == 0 else {})
        )
    rebuilt = [
        {"estimate.length": [0.315 + 0.01 * i, 0.234], "estimate.mass": [1.4, 1.0]} for i in range(4)
    ] + [{"controller.camera_period": 0.002, "controller.delay": 0.25}, {}]
    hill = short.with_overrides({"muscles.hill": {}})
    batches = [
        ("varied", short, varied, "proposed", {}),
        ("feedforward", short, varied[:40], "feedforward", {}),
        ("rebuilt", short, rebuilt, "proposed", {}),
        ("hill", hill, public_overrides(24), "proposed", {}),
    ]
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return batches
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "mujoco"))
    from models import wrapping_arm_xml

    folder = Path(tempfile.mkdtemp())
    (folder / "arm.xml").write_text(wrapping_arm_xml(muscles=True))
    wrap = short.with_overrides({"task.x0": [0.25, -0.2], "task.xd": [0.1, 0.35], "task.duration": 0.5})
    plant = musculo.Plant.mujoco(str(folder / "arm.xml"), end_site="tip")
    masses = [
        {"estimate.mass": [1.3 + 0.1 * i, 0.9], "controller.delay": (0.1, 0.2)[i % 2]} for i in range(6)
    ]
    return [*batches, ("mujoco", wrap, masses, "proposed", {"plant": plant, "workers": 2})]


BAD = [{"estimate.mass": [100.0, 1.0]}, {"controller.delay": 0.00015}, {"task.xd": [5.0, 5.0]}, {"x": 1}]


def save(path: str) -> None:
    arrays = {}
    for name, sc, items, kind, kw in _sample():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rows = musculo.simulate_many(sc, items, kind, trajectories=True, **kw)
        metrics = [[np.nan if r[k] is None else float(r[k]) for k in METRIC_KEYS] for r in rows]
        arrays[f"{name}/rows"] = np.array(metrics)
        arrays[f"{name}/reasons"] = np.array([r["reason"] for r in rows])
        for field in ("theta", "dtheta", "x", "dx", "alpha", "v"):
            arrays[f"{name}/{field}"] = np.concatenate([getattr(r, field) for r in rows.results])
    base = musculo.load_scenario("swing-up")
    messages = []
    for bad in BAD:
        try:
            prepare_runs(base, [{}, bad])
        except musculo.MusculoError as exc:
            messages.append(str(exc))
    arrays["errors"] = np.array(messages)
    np.savez(path, **arrays)
    print(f"saved {len(arrays)} arrays to {path}")


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """The same numbers, to the bit where they are numbers (NaN where a metric is None, in both)."""
    if a.dtype.kind != "f" or b.dtype.kind != "f":
        return np.array_equal(a, b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def compare(a: str, b: str) -> int:
    x, y = np.load(a), np.load(b)
    names = sorted(set(x.files) | set(y.files))
    differ = [n for n in names if n not in x.files or n not in y.files or not _same(x[n], y[n])]
    total = sum(x[n].size for n in x.files)
    said = "identical" if not differ else "DIFFER: " + ", ".join(differ)
    print(f"{len(names)} arrays, {total:,} numbers: {said}")
    return 1 if differ else 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--save", metavar="FILE")
    parser.add_argument("--compare", nargs=2, metavar="FILE")
    args = parser.parse_args(argv)
    if args.save:
        save(args.save)
        return 0
    if args.compare:
        return compare(*args.compare)
    base = musculo.load_scenario("swing-up")
    prepare_runs(base, public_overrides(20))
    for label, items in (
        ("masses and delay varied", public_overrides(args.runs)),
        ("masses, gains and target varied (lanes.py)", overrides(args.runs)),
    ):
        times = []
        for _ in range(args.rounds):
            t0 = time.thread_time()
            prepare_runs(base, items)
            times.append((time.thread_time() - t0) / len(items) * 1e6)
        print(
            f"prepare_runs, {args.runs} runs, {label}: {statistics.median(times):.0f} us per run "
            f"(rounds {min(times):.0f} - {max(times):.0f})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
