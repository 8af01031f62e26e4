"""An atlas of a MuJoCo model on a local dask cluster: wall time with one worker against two.

The atlas runs ``--samples`` draws at each of three error rates with both
controllers on the wrapping-tendon arm with MuJoCo muscles
(tests/mujoco/models.py), as ``musculo atlas --plant mujoco --model ARM.xml
--scheduler ADDRESS`` runs it: the rows are prepared here and the chunks run
on the cluster's workers, one thread each. The cluster is
``distributed.LocalCluster`` with worker processes (``processes=True``), as
``dask worker`` processes would be; each worker imports musculo and loads the
compiled loop once, before the timing (a warm-up atlas).

Each figure is the median wall time over ``--rounds`` rounds of the same
atlas into a new folder; the speed-up is one worker's median over two
workers'. Measure on an idle machine: another job on the second core halves
it. The rows of both clusters are checked equal.

Run ``python benchmarks/atlas_dask.py [--rounds 3] [--samples 10]``.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import warnings
from pathlib import Path

from mujoco_threads import wrapping_arm  # this folder's: the same arm and swing-up

from musculo.sweep.atlas import run_atlas


def _atlas(plant, scenario, samples: int, out: Path, address: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the set-up notes of the arm, said once per atlas
        return _run(plant, scenario, samples, out, address)


def _run(plant, scenario, samples: int, out: Path, address: str):
    return run_atlas(
        scenario,
        error_rates=(0.0, 0.1, 0.2),
        samples=samples,
        out=out,
        plant=plant,
        scheduler=address,
        chunk=4,
        progress=False,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--samples", type=int, default=10)
    args = parser.parse_args()
    from distributed import LocalCluster

    folder = Path(tempfile.mkdtemp())
    plant, scenario = wrapping_arm(folder)
    times: dict[int, list[float]] = {1: [], 2: []}
    rows = {}
    for workers in (1, 2):
        with LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster:
            address = cluster.scheduler_address
            _atlas(plant, scenario, 2, folder / f"warm-{workers}", address)  # imports and loads the loop
            for r in range(args.rounds):
                start = time.perf_counter()
                atlas = _atlas(plant, scenario, args.samples, folder / f"w{workers}-{r}", address)
                times[workers].append(time.perf_counter() - start)
            rows[workers] = [{k: v for k, v in row.items() if k != "wall_s"} for row in atlas.rows]
    runs = len(rows[1])
    one, two = statistics.median(times[1]), statistics.median(times[2])
    print(f"atlas of {runs} rows on the wrapping-tendon arm (MuJoCo muscles), 2 s runs, chunks of 4")
    print(f"  1 worker : {one:6.2f} s (rounds {', '.join(f'{t:.2f}' for t in times[1])})")
    print(f"  2 workers: {two:6.2f} s (rounds {', '.join(f'{t:.2f}' for t in times[2])})")
    print(f"  speed-up {one / two:.2f} x; rows equal: {rows[1] == rows[2]}")


if __name__ == "__main__":
    main()
