"""Closed-loop benchmark: musculo's kernel and batch against MuJoCo and plain NumPy.

The paper's swing-up with the proposed controller, 10 s at 1 ms (10,000
control steps, RK4, delay T = 0.3 s), timed as median microseconds per control
step over several rounds (time.perf_counter). Every round measures every item
once, so a slow spell of the machine shows in all of them alike:

1. musculo's compiled kernel, one run, after warm-up (buffers reused), and
   ``musculo.simulate`` around it (validation, allocation, end-point record);
2. ``musculo.simulate_many``: 1,000 runs with the estimated masses perturbed by
   a few percent, on all cores and on one (speed-up), per run and per run-step;
3. the same arm in MuJoCo (``musculo.mujoco.mjcf.export_mjcf``, mj_step, RK4, 1 ms),
   open loop with constant tensions: the engine's own cost, with the loop in
   C (``mj_step(m, d, nstep)``) and one ``mj_step`` call per step from Python;
4. MuJoCo with the same controller written in Python around mj_step, as a
   user would: NumPy for J_hat from MuJoCo's site and tendon Jacobians, a
   delay buffer of measurements;
5. the same loop in plain NumPy (plant and controller), in this file only.

Before timing, (4) and (5) are run once and their end-point paths compared
with (1); the largest difference is printed, so the comparison is of equal
work. Finally the six runs of ``musculo reproduce`` (simulate only, compiled).

Run ``python benchmarks/closed_loop.py`` (``--quick`` for fewer rounds and a
smaller batch).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time
from collections import deque

import numpy as np

import musculo
from musculo.config import PAPER_CONTROLLERS, PAPER_SCENARIOS
from musculo.control.feedforward import feedforward_input
from musculo.sim.batch import _run_block, _threads, prepare_runs
from musculo.sim.prepare import prepare, resolve

SCENARIO = "swing-up"
CONTROLLER = "proposed"
#: The largest end-point difference (m) accepted between the loops compared.
AGREEMENT = 1e-9


def machine() -> str:
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as fh:
            info = fh.read()
        cpu = next(
            line.split(":", 1)[1].strip() for line in info.splitlines() if line.startswith("model name")
        )
        fam = next(
            line.split(":", 1)[1].strip() for line in info.splitlines() if line.startswith("cpu family")
        )
        mod = next(line.split(":", 1)[1].strip() for line in info.splitlines() if line.startswith("model\t"))
        cpu += f" (family {fam}, model {mod})"
        if "avx512f" in info:
            cpu += ", AVX-512"
    except (OSError, StopIteration):
        pass
    import numba

    try:
        import mujoco

        mj = mujoco.__version__
    except ImportError:
        mj = "not installed"
    return (
        f"nproc {os.cpu_count()}, CPU {cpu}\n"
        f"Python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__} "
        f"(threading layer {numba.threading_layer()}), mujoco {mj}"
    )


# --------------------------------------------------------------------------
# (4) MuJoCo with the controller in Python
# --------------------------------------------------------------------------


def mujoco_python_loop(scenario, ctrl, mujoco, model):
    """The controller a user would write around mj_step: NumPy, a delay buffer."""
    data = mujoco.MjData(model)
    n_steps = scenario.n_samples()
    period = scenario.sim.control_period
    D = ctrl.delay_samples(scenario.sim.control_period)
    kp, kv, ki = np.array(ctrl.kp), np.array(ctrl.kv), np.array(ctrl.ki)
    xd = np.array(scenario.task.xd)
    uf = feedforward_input(scenario.arm, scenario.muscles, scenario.estimate, ctrl, scenario.task.xd)
    site = model.site("end_point").id
    jacp = np.zeros((3, model.nv))
    ten_J = np.zeros((model.ntendon, model.nv))
    theta0 = musculo.physics.inverse_kinematics(scenario.arm, scenario.task.x0)
    data.qpos[:] = theta0
    data.qvel[:] = 0.0
    xs = np.empty((n_steps + 1, 2))
    buffer = deque(maxlen=D + 1)
    z = np.zeros(2)
    for k in range(n_steps + 1):
        mujoco.mj_fwdPosition(model, data)
        x = data.site_xpos[site, :2].copy()
        xs[k] = x
        mujoco.mj_jacSite(model, data, jacp, None, site)
        J = jacp[:2]
        mujoco.mju_sparse2dense(ten_J, data.ten_J, model.ten_J_rownnz, model.ten_J_rowadr, model.ten_J_colind)
        W = -ten_J.T  # (2, m): a pull shortens the tendon
        Jhat = W.T @ np.linalg.solve(W @ W.T, J.T)
        buffer.append((x - xd, J @ data.qvel, Jhat))
        err, vel, Jh = buffer[0]  # the sample k - D (before t = T: the resting start, sample 0)
        f = kp * err + kv * vel + ki * z
        alpha = np.maximum(uf - Jh @ f, 0.0)  # no output limit in this scenario
        z = z + period * err
        if k == n_steps:
            break
        data.ctrl[:] = -alpha
        mujoco.mj_step(model, data)
    return xs


# --------------------------------------------------------------------------
# (5) plain NumPy
# --------------------------------------------------------------------------


class NumpyArm:
    """The built-in plant and its geometry in NumPy, vectorised over the muscles."""

    def __init__(self, scenario):
        a = scenario.arm
        self.l1, self.l2 = a.length
        self.m1, self.m2 = a.mass
        self.lg1, self.lg2 = a.com
        self.i1, self.i2 = a.inertia
        self.b = np.array(a.viscosity)
        self.g = a.gravity
        s = scenario.muscles.packed()
        self.body = (s[:, 0].astype(int), s[:, 3].astype(int))
        self.local = (s[:, 1:3], s[:, 4:6])

    def kinematics(self, th):
        c1, s1 = math.cos(th[0]), math.sin(th[0])
        c12, s12 = math.cos(th[0] + th[1]), math.sin(th[0] + th[1])
        x = np.array([self.l1 * c1 + self.l2 * c12, self.l1 * s1 + self.l2 * s12])
        J = np.array(
            [[-self.l1 * s1 - self.l2 * s12, -self.l2 * s12], [self.l1 * c1 + self.l2 * c12, self.l2 * c12]]
        )
        return (c1, s1, c12, s12), x, J

    def moment_arms(self, trig):
        c1, s1, c12, s12 = trig
        elbow = np.array([self.l1 * c1, self.l1 * s1])
        ends = []
        for body, loc in zip(self.body, self.local, strict=True):
            r1 = np.stack([c1 * loc[:, 0] - s1 * loc[:, 1], s1 * loc[:, 0] + c1 * loc[:, 1]], axis=1)
            r2 = np.stack([c12 * loc[:, 0] - s12 * loc[:, 1], s12 * loc[:, 0] + c12 * loc[:, 1]], axis=1)
            p = np.where((body == 0)[:, None], loc, np.where((body == 1)[:, None], r1, elbow + r2))
            perp = np.stack([-p[:, 1], p[:, 0]], axis=1)
            d1 = np.where((body == 0)[:, None], 0.0, perp)
            d2 = np.where((body == 2)[:, None], np.stack([-r2[:, 1], r2[:, 0]], axis=1), 0.0)
            ends.append((p, d1, d2))
        (po, o1, o2), (pi, i1, i2) = ends
        d = po - pi
        length = np.sqrt((d * d).sum(axis=1))
        return -np.stack([(d * (o1 - i1)).sum(axis=1), (d * (o2 - i2)).sum(axis=1)]) / length

    def accel(self, th, w, alpha):
        c1, s1 = math.cos(th[0]), math.sin(th[0])
        c2, s2 = math.cos(th[1]), math.sin(th[1])
        c12, s12 = c1 * c2 - s1 * s2, s1 * c2 + c1 * s2
        tau = self.moment_arms((c1, s1, c12, s12)) @ alpha
        h22 = self.i2 + self.m2 * self.lg2**2
        h12 = h22 + self.m2 * self.l1 * self.lg2 * c2
        h11 = self.i1 + self.m1 * self.lg1**2 + h22 + self.m2 * (self.l1**2 + 2 * self.l1 * self.lg2 * c2)
        H = np.array([[h11, h12], [h12, h22]])
        h = self.m2 * self.l1 * self.lg2 * s2
        cor = np.array([-h * (2 * w[0] * w[1] + w[1] ** 2), h * w[0] ** 2])
        t2 = self.m2 * self.lg2 * self.g * c12
        grav = np.array([(self.m1 * self.lg1 + self.m2 * self.l1) * self.g * c1 + t2, t2])
        return np.linalg.solve(H, tau - cor - self.b * w - grav)

    def rk4(self, th, w, alpha, dt):
        a1 = self.accel(th, w, alpha)
        k2 = w + 0.5 * dt * a1
        a2 = self.accel(th + 0.5 * dt * w, k2, alpha)
        k3 = w + 0.5 * dt * a2
        a3 = self.accel(th + 0.5 * dt * k2, k3, alpha)
        k4 = w + dt * a3
        a4 = self.accel(th + dt * k3, k4, alpha)
        return th + dt / 6 * (w + 2 * k2 + 2 * k3 + k4), w + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)


def numpy_loop(scenario, ctrl):
    arm = NumpyArm(scenario)
    n_steps = scenario.n_samples()
    period = scenario.sim.control_period
    D = ctrl.delay_samples(scenario.sim.control_period)
    kp, kv, ki = np.array(ctrl.kp), np.array(ctrl.kv), np.array(ctrl.ki)
    xd = np.array(scenario.task.xd)
    uf = feedforward_input(scenario.arm, scenario.muscles, scenario.estimate, ctrl, scenario.task.xd)
    th = musculo.physics.inverse_kinematics(scenario.arm, scenario.task.x0)
    w = np.zeros(2)
    xs = np.empty((n_steps + 1, 2))
    buffer = deque(maxlen=D + 1)
    z = np.zeros(2)
    for k in range(n_steps + 1):
        trig, x, J = arm.kinematics(th)
        xs[k] = x
        W = arm.moment_arms(trig)
        Jhat = W.T @ np.linalg.solve(W @ W.T, J.T)
        buffer.append((x - xd, J @ w, Jhat))
        err, vel, Jh = buffer[0]  # the sample k - D (before t = T: the resting start, sample 0)
        f = kp * err + kv * vel + ki * z
        alpha = np.maximum(uf - Jh @ f, 0.0)
        z = z + period * err
        if k == n_steps:
            break
        th, w = arm.rk4(th, w, alpha, period)
    return xs


# --------------------------------------------------------------------------
# timing
# --------------------------------------------------------------------------


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 rounds, a batch of 200 runs")
    parser.add_argument("--rounds", type=int, default=None, help="rounds of measurement (default 5)")
    args = parser.parse_args(argv)
    rounds = args.rounds or (3 if args.quick else 5)
    n_batch = 200 if args.quick else 1000

    import mujoco

    from musculo.mujoco.mjcf import export_mjcf

    scenario = musculo.load_scenario(SCENARIO)
    ctrl = scenario.controller(CONTROLLER)
    steps = scenario.n_samples()
    period_ms = scenario.sim.control_period * 1e3
    print(
        f"{SCENARIO} / {CONTROLLER}: {scenario.task.duration:g} s at {period_ms:g} ms "
        f"= {steps} control steps, RK4, delay {ctrl.delay:g} s"
    )

    # (1) the kernel, warmed up
    inputs = prepare(*resolve(scenario, ctrl))
    record = inputs.allocate()

    def kernel():
        return inputs.execute(record)

    kernel()
    reference = musculo.simulate(scenario, CONTROLLER)

    # agreement before timing: equal work
    model = mujoco.MjModel.from_xml_string(export_mjcf(scenario))
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.timestep = scenario.sim.control_period
    x_mj = mujoco_python_loop(scenario, ctrl, mujoco, model)
    x_np = numpy_loop(scenario, ctrl)
    d_mj = float(np.abs(x_mj - reference.x).max())
    d_np = float(np.abs(x_np - reference.x).max())
    print(
        f"max end-point difference to musculo over {scenario.task.duration:g} s: "
        f"MuJoCo + Python controller {d_mj:.2e} m, plain NumPy {d_np:.2e} m (accepted < {AGREEMENT:g} m)"
    )
    if max(d_mj, d_np) >= AGREEMENT:
        print("the loops do not compute the same trajectory; timings would not compare equal work")
        return 1

    # (2) the batch: small perturbations of the estimated masses
    rng = np.random.default_rng(0)
    m1, m2 = scenario.estimate.mass
    overrides = [
        {"estimate.mass": [m1 * (1 + 0.05 * rng.standard_normal()), m2 * (1 + 0.05 * rng.standard_normal())]}
        for _ in range(n_batch)
    ]
    musculo.simulate_many(scenario, overrides[:4], CONTROLLER)  # compile / load
    runs = prepare_runs(scenario, overrides, CONTROLLER)
    cores = musculo.sim.batch.numba.config.NUMBA_NUM_THREADS
    print(machine())

    def batch_kernel(workers):
        with _threads(workers):
            _run_block(runs, False)

    mj_data = mujoco.MjData(model)
    uf = feedforward_input(scenario.arm, scenario.muscles, scenario.estimate, ctrl, scenario.task.xd)
    theta0 = musculo.physics.inverse_kinematics(scenario.arm, scenario.task.x0)

    def mujoco_open_loop(nstep_in_c):
        mj_data.qpos[:] = theta0
        mj_data.qvel[:] = 0.0
        mj_data.ctrl[:] = -uf
        if nstep_in_c:
            mujoco.mj_step(model, mj_data, nstep=steps)
        else:
            for _ in range(steps):
                mujoco.mj_step(model, mj_data)

    def reproduce_six():
        for name in PAPER_SCENARIOS:
            for kind in PAPER_CONTROLLERS:
                musculo.simulate(name, kind)

    reproduce_six()
    t: dict[str, list[float]] = {}

    def add(key, seconds):
        t.setdefault(key, []).append(seconds)

    for r in range(rounds):
        print(f"round {r + 1}/{rounds} ...", file=sys.stderr, flush=True)
        add("kernel", statistics.median(timed(kernel) for _ in range(20)))
        add(
            "simulate",
            statistics.median(timed(lambda: musculo.simulate(scenario, CONTROLLER)) for _ in range(10)),
        )
        add("prepare", timed(lambda: prepare_runs(scenario, overrides, CONTROLLER)))
        add("batch_all", timed(lambda: batch_kernel(cores)))
        add("batch_one", timed(lambda: batch_kernel(1)))
        add("entry", timed(lambda: musculo.simulate_many(scenario, overrides, CONTROLLER)))
        add("mj_c", statistics.median(timed(lambda: mujoco_open_loop(True)) for _ in range(5)))
        add("mj_py", statistics.median(timed(lambda: mujoco_open_loop(False)) for _ in range(3)))
        add("mj_ctrl", timed(lambda: mujoco_python_loop(scenario, ctrl, mujoco, model)))
        add("numpy", timed(lambda: numpy_loop(scenario, ctrl)))
        add("reproduce", timed(reproduce_six))

    med = {k: statistics.median(v) for k, v in t.items()}
    spread = {k: (min(v), max(v)) for k, v in t.items()}
    us = 1e6 / steps  # seconds per run -> microseconds per step
    run_steps = n_batch * steps

    def line(label, seconds, key=None, per=us):
        lo, hi = spread[key] if key else (seconds, seconds)
        print(f"  {label:58s} {seconds * per:9.3f} us/step   (rounds {lo * per:.3f} - {hi * per:.3f})")

    print(f"\nmedian of {rounds} rounds, microseconds per control step:")
    line("(1) musculo kernel, one run", med["kernel"], "kernel")
    line("    musculo.simulate() (validation, allocation, x record)", med["simulate"], "simulate")
    print(f"  (2) musculo.simulate_many, {n_batch} runs, {cores} cores:")
    line(
        "      kernel + metrics, all cores (wall time per run-step)",
        med["batch_all"],
        "batch_all",
        1e6 / run_steps,
    )
    core_time = med["batch_all"] * cores * 1e6 / run_steps
    print(f"        the same per core (core time per run-step){core_time:19.3f} us/step")
    line("      kernel + metrics, one core (per run-step)", med["batch_one"], "batch_one", 1e6 / run_steps)
    line("      whole entry point incl. validation (per run-step)", med["entry"], "entry", 1e6 / run_steps)
    print(
        f"      per run: entry point {med['entry'] / n_batch * 1e3:.3f} ms, of which validating and packing "
        f"{med['prepare'] / n_batch * 1e3:.3f} ms"
    )
    line("(3) MuJoCo open loop, constant tensions, mj_step(nstep) in C", med["mj_c"], "mj_c")
    line("    MuJoCo open loop, one mj_step call per step from Python", med["mj_py"], "mj_py")
    line("(4) MuJoCo + the controller in Python/NumPy", med["mj_ctrl"], "mj_ctrl")
    line("(5) plain NumPy plant and controller", med["numpy"], "numpy")
    k = med["kernel"]
    print("\nratios to (1), the kernel:")
    print(
        f"  (3) MuJoCo engine alone      {med['mj_c'] / k:8.1f} x   (from Python: {med['mj_py'] / k:.1f} x)"
    )
    print(f"  (4) MuJoCo + Python control  {med['mj_ctrl'] / k:8.1f} x")
    print(f"  (5) plain NumPy              {med['numpy'] / k:8.1f} x")
    print(f"batch speed-up on {cores} cores over one core: {med['batch_one'] / med['batch_all']:.2f} x")
    print(f"batch per run-step on one core vs the single-run kernel: {med['batch_one'] / n_batch / k:.2f} x")
    print(f"musculo reproduce, the six paper runs (simulate only): {med['reproduce'] * 1e3:.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
