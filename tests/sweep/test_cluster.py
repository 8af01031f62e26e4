"""Sweeps and atlases on a dask.distributed cluster: a scheduler and two workers on loopback.

The cluster runs in processes of its own (``dask scheduler``, ``dask worker``),
which import musculo from the same tree as the tests. One worker is killed
while an atlas runs: its chunk is run again on the other, and nothing is lost.
So that it dies holding a chunk, that worker's atlas chunks hang (a preload
script wraps the chunk function in a long sleep).
"""

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

import musculo
from musculo import Plant  # noqa: E402
from musculo.sweep import run_sweep
from musculo.sweep.atlas import run_atlas

# a mark, not an import: distributed takes a second to import, which every worker would pay to collect
pytestmark = pytest.mark.skipif(importlib.util.find_spec("distributed") is None, reason="needs distributed")

SRC = str(Path(musculo.__file__).resolve().parents[1])
#: Longest wait for any step of the cluster, s (ample on a machine four times slower than a loaded one).
WAIT = 300


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    env["NUMBA_NUM_THREADS"] = "1"
    env["MPLBACKEND"] = "Agg"
    return env


def _start(args, log, cwd):
    # a session of its own: the process and whatever it starts are stopped together
    return subprocess.Popen(
        args, stdout=log, stderr=subprocess.STDOUT, env=_env(), start_new_session=True, cwd=cwd
    )


def _stop(proc):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)


def _wait_for(predicate, what):
    deadline = time.monotonic() + WAIT
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"no {what} after {WAIT} s")
        time.sleep(0.1)


#: Preloaded by worker w1: every atlas chunk sent to it hangs until it is killed.
HANG = """
import time
import musculo.sweep.atlas as atlas

_real = atlas._chunk_rows


def _hang(*args, **kwargs):
    time.sleep(600)
    return _real(*args, **kwargs)


atlas._chunk_rows = _hang
"""


@pytest.fixture
def cluster(tmp_path):
    """(address, worker processes) of a scheduler and two single-thread workers on 127.0.0.1."""
    from distributed import Client

    # `dask scheduler` and `dask worker`, run by this interpreter
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    info = tmp_path / "scheduler.json"
    procs = []
    logs = []
    try:
        log = open(tmp_path / "scheduler.log", "w")
        logs.append(log)
        procs.append(
            _start(
                [
                    *dask,
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    "--no-dashboard",
                    "--scheduler-file",
                    str(info),
                ],
                log,
                tmp_path,
            )
        )
        _wait_for(lambda: info.exists() and info.stat().st_size > 0, "scheduler file")
        address = json.loads(info.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        workers = []
        for name in ("w1", "w2"):
            log = open(tmp_path / f"{name}.log", "w")
            logs.append(log)
            args = [sys.executable, "-m", "distributed.cli.dask_worker", address, "--name", name]
            args += ["--nthreads", "1", "--no-nanny", "--no-dashboard", "--host", "127.0.0.1"]
            args += ["--death-timeout", str(WAIT)]
            if name == "w1":
                (tmp_path / "hang.py").write_text(HANG)
                args += ["--preload", str(tmp_path / "hang.py")]
            workers.append(_start(args, log, tmp_path))
        procs += workers
        with Client(address, timeout=WAIT) as client:
            client.wait_for_workers(2, timeout=WAIT)
        yield address, workers
    finally:
        for proc in reversed(procs):
            _stop(proc)
        for log in logs:
            log.close()


def test_sweep_and_atlas_on_a_cluster_lose_nothing_when_a_worker_dies(cluster, tmp_path):
    from distributed import Client

    address, (w1, _) = cluster
    base = musculo.load_scenario("swing-down").with_overrides({"task.duration": 2.0})
    grid = {"controller.delay": [0.0, 0.1, 0.2, 0.3]}
    here = run_sweep(base, grid, out=tmp_path / "here.jsonl", chunk=1, progress=False)
    there = run_sweep(base, grid, out=tmp_path / "there.jsonl", chunk=1, progress=False, scheduler=address)
    assert there == here

    # a user's MuJoCo model on the workers (the chunks carry it compiled:
    # tests/mujoco/test_plant_everywhere.py runs a chunk without the file)
    pytest.importorskip("mujoco")
    sys.path.insert(0, str(Path(__file__).parents[1] / "mujoco"))
    from models import wrapping_arm_xml

    model = tmp_path / "wrapping.xml"
    model.write_text(wrapping_arm_xml())
    arm = base.with_overrides({"task.x0": [0.25, -0.2], "task.xd": [0.1, 0.35], "task.duration": 1.0})
    grid = {"controller.gamma": [100.0, 140.0]}
    mj = dict(progress=False, chunk=1, plant=Plant.mujoco(str(model), end_site="tip"))
    here = run_sweep(arm, grid, out=tmp_path / "mj-here.jsonl", **mj)
    there = run_sweep(arm, grid, out=tmp_path / "mj-there.jsonl", scheduler=address, **mj)
    assert there == here and {r["plant"] for r in there} == {"mujoco"}
    assert here[0]["final_error_m"] != here[1]["final_error_m"]

    # the same atlas here and, by the command line, on the cluster
    out = tmp_path / "atlas"
    args = ["--error-rates", "0,0.3", "--samples", "4", "--chunk", "4"]
    scenario = tmp_path / "sd.toml"
    scenario.write_text('base = "swing-down"\n[task]\nduration = 4.0\n')
    local = run_atlas(
        scenario, error_rates=(0.0, 0.3), samples=4, chunk=4, out=tmp_path / "local", progress=False
    )
    with open(tmp_path / "atlas.log", "w") as log:
        cli = subprocess.Popen(
            [sys.executable, "-m", "musculo", "atlas", str(scenario), *args, "--out", str(out), "--quiet"]
            + ["--scheduler", address],
            stdout=log,
            stderr=subprocess.STDOUT,
            env=_env(),
        )
        try:
            parts = out / "parts"

            # w2 runs what it gets; w1 holds one chunk or more (dask may queue two on it)
            def count():
                return len(list(parts.glob("chunk-*.parquet"))) if parts.is_dir() else 0

            _wait_for(lambda: count() >= 1, "a finished chunk")
            # until w2 has nothing left to run and w1 holds a chunk, as the scheduler sees them
            with Client(address, timeout=WAIT) as client:
                names = {info["name"]: a for a, info in client.scheduler_info()["workers"].items()}

                def idle_and_held():
                    tasks = client.processing()
                    return not tasks.get(names["w2"]) and bool(tasks.get(names["w1"]))

                _wait_for(idle_and_held, "w2 idle while w1 holds a chunk")
            assert 1 <= count() < 4 and not (out / "runs.parquet").exists()
            os.killpg(w1.pid, signal.SIGKILL)  # a worker dies mid-atlas, holding a chunk
            w1.wait(10)
            assert cli.wait(WAIT) == 0, (tmp_path / "atlas.log").read_text()
        finally:
            if cli.poll() is None:
                cli.kill()
                cli.wait(10)
    rows = pq.read_table(out / "runs.parquet").to_pylist()
    assert len(rows) == 16
    assert not any(r["reason"] for r in rows)
    assert rows == local.rows
