"""The atlas of permissible estimation errors: every estimate off by up to e, drawn at random.

For each error rate e and sample, every parameter the controller estimates
(each link's mass and centre of mass; with ``kinematics`` also the link
lengths and the muscle site offsets) is the TRUE value times (1 + u), u
uniform in [-e, e]. The draws depend on the seed alone: one matrix U of
uniforms in [-1, 1] per seed, scaled by e, so every rate, delay and
controller sees the same standardised draws (and rate 0 is the truth
itself). Each draw runs with each controller and camera delay and, for a
scenario with noise (SPEC sec. 11), with each of ``noise_seeds`` seeds
(``sim.seed`` 0, 1, ...), so that a success rate counts the noise too.

A run **succeeds** when it does not diverge, its steady-state error (the
mean over the last second, SPEC sec. 9) is under ``tolerance`` and, with
``settle_by``, its 5 % settling time is at most that. The **permissible
error rate** of a controller and delay is the largest rate up to which
every rate's success rate is at least 95 %.

Site offsets are measured from the joint the site turns about: a site on
link 1 of a muscle whose other end is on link 2 (an elbow muscle) from the
elbow, every other site from its body's origin. A believed elbow-muscle
site on link 1 is therefore L1_hat + (x - L1)(1 + u), as the paper's
offsets h would place it.

:func:`run_atlas` runs the draws chunk by chunk (local cores, or a dask
cluster through :mod:`musculo.sweep.cluster`), writes each finished chunk to
its own Parquet part file under ``DIR/parts/``, and, when every chunk is
there, ``DIR/runs.parquet`` and ``DIR/summary.csv``. An interrupted atlas
resumes from its parts; finished chunks are never run again.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import re
from collections import namedtuple
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config.checks import run_count, whole
from ..config.checks import seed as check_seed
from ..config.load import load_scenario, scenario_from_dict
from ..config.params import Estimate, Muscle, MuscleGeometry
from ..config.scenario import Scenario
from ..errors import MusculoError, PlantError, ResultsFileError, ScenarioError
from ..files import locked, replacing, write_text
from ..run.plant import Plant
from ..sim.metrics import METRIC_KEYS
from ..sim.record import check_run_size
from .cluster import (
    CONNECT_TIMEOUT,
    FAILED,
    check_cluster_options,
    connect,
    run_chunks,
)
from .progress import StderrProgress

__all__ = ["SUCCESS_LEVEL", "Atlas", "atlas_parameters", "failed", "run_atlas", "success", "summarize"]

#: The most noise seeds an atlas runs each set-up with.
MAX_NOISE_SEEDS = 10_000
#: The success rate a rate must reach to be permissible.
SUCCESS_LEVEL = 0.95
#: Columns describing a run, before its drawn values.
LABEL_KEYS = ("index", "error_rate", "sample", "delay", "controller")
_PART = re.compile(r"chunk-(\d{6})(-failed)?\.parquet$")


def _pyarrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise PlantError('Parquet needs pyarrow: pip install "musculo[parquet]"', field="out") from None
    return pa, pq


# --------------------------------------------------------------------------
# what is drawn
# --------------------------------------------------------------------------


def _spans_elbow_only(m: Muscle, end: str) -> bool:
    other = m.insertion_body if end == "origin" else m.origin_body
    return getattr(m, f"{end}_body") == "link1" and other == "link2"


def atlas_parameters(scenario: Scenario, kinematics: bool) -> tuple[tuple[str, ...], np.ndarray]:
    """Names and true values of the drawn parameters (SI units).

    Masses and centres of mass always; with ``kinematics`` the link lengths
    and, per muscle, the offsets of its origin and insertion (x, y), an
    elbow muscle's link-1 site measured from the elbow.
    """
    arm = scenario.arm
    names = ["estimate.mass[0]", "estimate.mass[1]", "estimate.com[0]", "estimate.com[1]"]
    values = [*arm.mass, *arm.com]
    if kinematics:
        names += ["estimate.length[0]", "estimate.length[1]"]
        values += list(arm.length)
        for m in scenario.muscles.muscles:
            for end in ("origin", "insertion"):
                x, y = getattr(m, end)
                if _spans_elbow_only(m, end):
                    x = x - arm.length[0]
                names += [f"estimate.muscles.{m.name}.{end}[0]", f"estimate.muscles.{m.name}.{end}[1]"]
                values += [x, y]
    return tuple(names), np.array(values, dtype=np.float64)


def _believed_estimate(scenario: Scenario, kinematics: bool, values: np.ndarray) -> Estimate:
    """The controller's estimate for one draw of :func:`atlas_parameters` ``values``."""
    base = scenario.estimate
    mass = (float(values[0]), float(values[1]))
    com = (float(values[2]), float(values[3]))
    if not kinematics:
        return dataclasses.replace(base, mass=mass, com=com)
    length = (float(values[4]), float(values[5]))
    k = 6
    muscles = []
    for m in scenario.muscles.muscles:
        ends = {}
        for end in ("origin", "insertion"):
            x, y = float(values[k]), float(values[k + 1])
            k += 2
            if _spans_elbow_only(m, end):
                x = length[0] + x
            ends[end] = (x, y)
        muscles.append(dataclasses.replace(m, **ends))
    return Estimate(mass=mass, com=com, length=length, muscles=MuscleGeometry(tuple(muscles)))


def _draws(scenario: Scenario, seed: int, samples: int) -> np.ndarray:
    """The standardised draws U (samples, every parameter) in [-1, 1] of one seed.

    Always as wide as the parameters with kinematics, so the mass draws do
    not depend on whether the kinematics are drawn too.
    """
    width = 6 + 4 * len(scenario.muscles)
    return np.random.default_rng(seed).uniform(-1.0, 1.0, size=(samples, width))


# --------------------------------------------------------------------------
# one chunk (runs wherever it is sent)
# --------------------------------------------------------------------------


def _chunk_rows(
    scenario_data: dict,
    kinematics: bool,
    items: Sequence[tuple],
    plant=None,
    *,
    threads: int | None = None,
    lanes: bool = True,
):
    """Run one chunk: ``items`` of (index, kind, delay, drawn values); one row per item.

    Rows hold ``index``, the metrics and ``reason``. A draw the controller
    cannot use (e.g. believed links that do not reach x_d) is a row with
    ``reason = "refused: ..."``, not an error. ``plant`` is None (the
    built-in plant) or the atlas's plant source, which carries its model.
    """
    from ..sim.batch import run_prepared
    from ..sim.prepare import prepare

    base = scenario_from_dict(scenario_data)
    prepared, where, rows = [], [], []
    for index, kind, delay, values, *noise in items:
        row = {"index": int(index), **dict.fromkeys(METRIC_KEYS), "diverged": False, "reason": ""}
        try:
            ctrl = dataclasses.replace(base.controller(kind), delay=delay)
            estimate = _believed_estimate(base, kinematics, np.asarray(values, dtype=np.float64))
            sc = dataclasses.replace(base, estimate=estimate, controllers=(ctrl,))
            if noise:  # (noise seed,): the run's sim.seed
                sc = dataclasses.replace(sc, sim=dataclasses.replace(sc.sim, seed=int(noise[0])))
            prepared.append(prepare(sc, ctrl) if plant is None else plant.prepare(sc, ctrl))
            where.append(len(rows))
        except MusculoError as exc:
            row["reason"] = f"refused: {exc}"
        rows.append(row)
    if prepared:
        for i, out in zip(where, run_prepared(prepared, workers=threads, lanes=lanes), strict=True):
            rows[i].update(out)
    return rows


# --------------------------------------------------------------------------
# success and the summary
# --------------------------------------------------------------------------


def success(row: dict, tolerance: float, settle_by: float | None = None) -> bool:
    """Whether one run did its job (see the module docstring)."""
    if row.get("diverged") or row.get("reason"):
        return False
    sse = row.get("steady_state_error_m")
    if sse is None or not math.isfinite(sse) or sse >= tolerance:
        return False
    if settle_by is not None:
        ts = row.get("settling_time_s")
        if ts is None or not math.isfinite(ts) or ts > settle_by:
            return False
    return True


SUMMARY_KEYS = (
    "line",
    "controller",
    "delay",
    "error_rate",
    "runs",
    "successes",
    "success_rate",
    "diverged",
    "refused",
    "failed",
    "sse_p50_m",
    "sse_p90_m",
    "sse_p95_m",
    "sse_max_m",
)


def failed(row: dict) -> bool:
    """Whether a row stands for a run that never ran: its chunk failed (a rerun retries it)."""
    return str(row.get("reason") or "").startswith(FAILED)


def summarize(
    rows: Sequence[dict], rates: Sequence[float]
) -> tuple[list[dict], dict[tuple[str, float], Any]]:
    """Per controller, delay and rate: success rate and steady-state error quantiles.

    ``rows`` carry ``success``. Returns the summary lines (``line = "rate"``)
    followed by one ``line = "permissible"`` per controller and delay, and
    ``{(controller, delay): permissible rate or None}`` (None: it fails at
    the first rate already). A controller and delay with runs that never
    ran (``failed``: their chunk failed) has no permissible rate: it was
    not measured, so its ``permissible`` line leaves ``error_rate`` empty
    and counts the failed runs, and it is not in the returned dict.
    """
    groups: dict[tuple[str, float, float], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["controller"], r["delay"], r["error_rate"]), []).append(r)
    lines, permissible, missing = [], {}, {}
    pairs = sorted({(k[0], k[1]) for k in groups}, key=lambda p: (p[0] != "proposed", p[0], p[1]))
    for kind, delay in pairs:
        best, ok, lost = None, True, 0
        for rate in sorted(rates):
            g = groups.get((kind, delay, rate), [])
            sse = np.array(
                [r["steady_state_error_m"] for r in g if r.get("steady_state_error_m") is not None],
                dtype=float,
            )
            n_ok = sum(bool(r["success"]) for r in g)
            n_failed = sum(failed(r) for r in g)
            lost += n_failed
            q = np.quantile(sse, [0.5, 0.9, 0.95]) if sse.size else [math.nan] * 3
            line = {
                "line": "rate",
                "controller": kind,
                "delay": delay,
                "error_rate": rate,
                "runs": len(g),
                "successes": n_ok,
                "success_rate": n_ok / len(g) if g else math.nan,
                "diverged": sum(bool(r["diverged"]) for r in g),
                "refused": sum(bool(r["reason"]) and not r["diverged"] and not failed(r) for r in g),
                "failed": n_failed,
                "sse_p50_m": float(q[0]),
                "sse_p90_m": float(q[1]),
                "sse_p95_m": float(q[2]),
                "sse_max_m": float(sse.max()) if sse.size else math.nan,
            }
            lines.append(line)
            ok = ok and bool(g) and line["success_rate"] >= SUCCESS_LEVEL
            if ok:
                best = rate
        if lost:
            missing[kind, delay] = lost
        else:
            permissible[kind, delay] = best
    for kind, delay in pairs:
        lines.append(
            {
                "line": "permissible",
                "controller": kind,
                "delay": delay,
                "error_rate": permissible.get((kind, delay)),
            }
            | dict.fromkeys(SUMMARY_KEYS[4:])
            | {"failed": missing.get((kind, delay), 0)}
        )
    return lines, permissible


def _cell(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return repr(v) if isinstance(v, float) else str(v)


def _summary_csv(lines: Sequence[dict]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(SUMMARY_KEYS)
    for line in lines:
        w.writerow([_cell(line.get(k)) for k in SUMMARY_KEYS])
    return buf.getvalue()


# --------------------------------------------------------------------------
# the atlas
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Atlas:
    """A finished atlas, as :func:`run_atlas` returns it.

    Attributes
    ----------
    rows : list of dict
        One per run, in index order: labels, drawn values, metrics, ``reason``, ``success``.
    table : list of dict
        The lines of ``summary.csv`` (``line = "rate"``: one per controller,
        delay and error rate; ``line = "permissible"``: one per controller and delay).
    permissible : dict
        ``{(controller, delay): largest permissible rate, or None}``; a
        controller and delay with failed runs is left out (see ``failed``).
    computed : tuple of int
        The chunks this call ran (the others came from part files).
    out : Path
        The output folder.
    runs : int
        Distinct runs behind the rows: a draw the controller sees the same
        way under several delays (the feed-forward, which has no camera) or
        the identical draws of rate 0 are run once and their row repeated.
    """

    rows: list[dict]
    table: list[dict]
    permissible: dict
    computed: tuple[int, ...]
    out: Path
    runs: int = 0

    @property
    def failed(self) -> dict[tuple[str, float], int]:
        """``{(controller, delay): rows whose chunk failed}``, for the pairs with any.

        Those rows never ran, so the pair's permissible rate is not known; the
        same :func:`run_atlas` call again runs them (their part files are dropped).
        """
        return {
            (line["controller"], line["delay"]): line["failed"]
            for line in self.table
            if line["line"] == "permissible" and line["failed"]
        }

    @property
    def complete(self) -> bool:
        """Whether every run ran (no chunk failed)."""
        return not self.failed

    @property
    def refused(self) -> int:
        """Rows whose set-up was refused (the reason says why), not run."""
        return sum(bool(r["reason"]) and not r["diverged"] and not failed(r) for r in self.rows)

    def summary(self) -> str:
        """A line per controller and delay: its permissible rate or why it is unknown; then the counts."""
        missing = self.failed
        lines = []
        for line in self.table:
            if line["line"] != "permissible":
                continue
            kind, delay = line["controller"], line["delay"]
            if (kind, delay) in missing:
                said = f"not measured: {missing[kind, delay]} runs failed"
            else:
                rate = self.permissible[kind, delay]
                said = f"{100 * rate:g} %" if rate is not None else self._none(kind, delay)
            lines.append(f"{kind}, T = {delay:g} s: permissible error rate {said}")
        lines.append(f"{len(self.rows)} rows from {self.runs} distinct runs, {self.refused} refused")
        return "\n".join(lines)

    def _none(self, kind: str, delay: float) -> str:
        """Why a controller and delay has no permissible rate: it fails at the smallest rate asked."""
        first = min(
            line["error_rate"]
            for line in self.table
            if line["line"] == "rate" and line["controller"] == kind and line["delay"] == delay
        )
        if first == 0:
            return "none (fails even with exact estimates, error rate 0)"
        return f"none (fails at the smallest error rate asked, {100 * first:g} %)"

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON: the rates and counts (the rows are in ``runs.parquet``)."""
        return {
            "out": str(self.out),
            "rows": len(self.rows),
            "runs": self.runs,
            "refused": self.refused,
            "complete": self.complete,
            "permissible": [
                {"controller": kind, "delay_s": delay, "rate": rate}
                for (kind, delay), rate in self.permissible.items()
            ],
            "failed": [{"controller": k, "delay_s": d, "rows": n} for (k, d), n in self.failed.items()],
            "table": self.table,
        }

    def save(self, folder: str | Path) -> Path:
        """Write ``summary.csv`` and ``atlas-result.json`` (:meth:`to_dict`) into ``folder``; returns it."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        write_text(folder / "summary.csv", _summary_csv(self.table))
        write_text(folder / "atlas-result.json", json.dumps(self.to_dict(), indent=1, default=str) + "\n")
        return folder

    def plot(self, *, path: str | Path | None = None, title: str | None = None):
        """The success rate against the error rate (:func:`musculo.figures.atlas.plot_atlas`)."""
        from ..figures.atlas import plot_atlas

        return plot_atlas(self.table, path=path, title=title)


def _floats(name: str, values, *, low: float = 0.0) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ScenarioError(f"expected numbers, got {values!r}", field=name) from None
    if not out or any(not math.isfinite(v) or v < low for v in out) or len(set(out)) != len(out):
        raise ScenarioError(f"expected distinct finite numbers >= {low:g}, got {list(values)}", field=name)
    return out


def _schema(names: Sequence[str], *, with_success: bool, noise: bool = False):
    pa, _ = _pyarrow()
    fields = [
        ("index", pa.int64()),
        ("error_rate", pa.float64()),
        ("sample", pa.int64()),
        ("delay", pa.float64()),
        ("controller", pa.string()),
        *([("noise_seed", pa.int64())] if noise else []),
        *[(n, pa.float64()) for n in names],
        *[(k, pa.float64()) for k in METRIC_KEYS if k not in ("pull_clips", "diverged")],
        ("pull_clips", pa.int64()),
        ("diverged", pa.bool_()),
        ("reason", pa.string()),
    ]
    if with_success:
        fields.append(("success", pa.bool_()))
    return pa.schema(fields)


def run_atlas(
    scenario: Scenario | str,
    *,
    error_rates: Sequence[float],
    samples: int,
    out: str | Path,
    seed: int = 0,
    controllers: Sequence[str] = ("proposed", "feedforward"),
    delays: Sequence[float] | None = None,
    tolerance: float = 0.005,
    settle_by: float | None = None,
    kinematics: bool = False,
    noise_seeds: int = 1,
    chunk: int = 256,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Callable[[int, int], Any] | bool = True,
    connect_timeout: float = CONNECT_TIMEOUT,
    plant: Plant | str = "builtin",
    lanes: bool = True,
) -> Atlas:
    """Draw, run and summarise the atlas into the folder ``out`` (see the module docstring).

    Parameters
    ----------
    scenario : Scenario or str
        The true plant, task and controllers (registered name or TOML path).
    error_rates : sequence of float
        The rates e (0.1 = 10 %), each >= 0.
    samples : int
        Draws per rate; rates x samples x delays x controllers rows are at
        most :data:`~musculo.config.checks.MAX_RUNS`.
    out : path
        Folder for ``runs.parquet``, ``summary.csv``, the part files and
        ``atlas.json`` (what the atlas is: resuming into a folder of another
        atlas is refused). ``tolerance`` and ``settle_by`` are judged when the
        table is written, so they may change on a resume.
    seed : int
        Seed of the draws, a whole number in [0, 2**32); the same seed gives the same table.
    controllers : sequence of str
        Controller kinds of the scenario, each run on every draw.
    delays : sequence of float, optional
        Camera delays T in s, each run on every draw; default each
        controller's own.
    tolerance : float
        Largest steady-state error of a successful run, m.
    settle_by : float, optional
        Latest 5 % settling time of a successful run, s.
    kinematics : bool
        Also draw the link lengths and muscle site offsets.
    noise_seeds : int
        Run each set-up (draw, controller, delay) with this many noise seeds,
        ``sim.seed`` = 0 ... N - 1 (a column ``noise_seed``); more than one
        needs a scenario with noise (``controller.camera_noise``,
        ``camera_velocity_noise`` or ``muscles.noise``). A run that draws no
        noise (the feed-forward controller under camera noise alone) runs once.
    chunk : int
        Distinct runs per chunk (one part file each).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running dask scheduler; default the local cores.
        It is reached (within ``connect_timeout`` s) before anything is
        written, so one that cannot be reached leaves no file behind.
    workers : int, optional
        Local threads, 1 to the cores numba uses (default all); not with a
        scheduler, whose workers run each chunk on one thread.
    progress : callable or bool
        ``progress(done, total)`` in distinct runs after each chunk; True
        prints to standard error, False is silent.
    connect_timeout : float
        Seconds to reach the scheduler and hear it answer.
    plant : Plant or {"builtin", "mujoco"}
        The plant of every run, as for :func:`musculo.simulate`: on MuJoCo
        each run steps its own ``MjData`` of the one model (one run per
        thread; on a cluster the chunks carry the model). The plant is part
        of what the atlas is (``atlas.json``).
    lanes : bool
        Whether runs of one shape may run side by side in the batch's lanes
        (:func:`musculo.sim.run_prepared`); the rows are the same either way.

    Each distinct set-up runs once: the feed-forward controller ignores the
    camera, so its run of a draw is the same under every delay, and every
    draw of rate 0 is the truth; such rows share one run (``Atlas.runs``
    counts the runs), and are as they would be run one by one.

    Returns
    -------
    Atlas
        The rows, the summary table, the permissible rates and what this
        call computed; its files are in ``out``.

    Raises
    ------
    ScenarioError
        For an argument that cannot be used, before anything runs or is
        written, naming it (``error_rates``, ``samples``, ``seed``,
        ``controller``, ``noise_seeds``, ``tolerance``, ``settle_by``,
        ``workers``, ``kinematics``, ...), or a scenario that cannot be loaded.
    GeometryError
        A target out of reach of the scenario's arm.
    PlantError
        (field ``out``) when pyarrow, needed for the Parquet files, is missing.
    ResultsFileError
        (field ``out``) when ``out`` holds an atlas of other settings.
    """
    p = _validate(
        scenario,
        error_rates=error_rates,
        samples=samples,
        seed=seed,
        controllers=controllers,
        delays=delays,
        tolerance=tolerance,
        settle_by=settle_by,
        kinematics=kinematics,
        noise_seeds=noise_seeds,
        chunk=chunk,
        scheduler=scheduler,
        workers=workers,
        connect_timeout=connect_timeout,
        source=Plant.planar_of(plant).source,
    )
    rows = _lay_out(p)
    return _run(p, rows, Path(out), progress, lanes=bool(lanes))


#: A validated atlas (:func:`_validate`): what :func:`run_atlas` was given, checked, in SI units.
AtlasPlan = namedtuple(
    "AtlasPlan",
    [
        "base", "rates", "samples", "seed", "kinds", "seeds", "noise_seeds", "tolerance", "settle_by",
        "delays", "kinematics", "chunk", "scheduler", "workers", "connect_timeout", "source",
    ],
)  # fmt: skip
#: The rows of an atlas (:func:`_lay_out`): ``names`` of the drawn parameters, ``labels`` one per
#: row, ``runs_of`` per row the row whose run it shares, ``items`` the distinct runs and
#: ``chunks`` their row indices, chunk by chunk.
AtlasRows = namedtuple("AtlasRows", ["names", "labels", "runs_of", "items", "chunks"])


def _validate(
    scenario, *, error_rates, samples, seed, controllers, delays, tolerance, settle_by, kinematics,
    noise_seeds, chunk, scheduler, workers, connect_timeout, source,
) -> AtlasPlan:  # fmt: skip
    """Check every argument of :func:`run_atlas` before anything runs or is written."""
    base = load_scenario(scenario)
    rates = _floats("error_rates", error_rates)
    if any(r >= 1.0 for r in rates):
        raise ScenarioError(
            f"must be < 1 (a factor 1 + u must stay positive), got {list(rates)}", field="error_rates"
        )
    samples = whole("samples", samples, low=1, error=ScenarioError)
    chunk = whole("chunk", chunk, low=1, error=ScenarioError)
    seed = check_seed("seed", seed, error=ScenarioError)
    kinds = tuple(base.controller(k).kind for k in controllers)
    if not kinds or len(set(kinds)) != len(kinds):
        raise ScenarioError(
            f"expected distinct controller kinds, got {list(controllers)}", field="controller"
        )
    noise_seeds = whole("noise_seeds", noise_seeds, low=1, high=MAX_NOISE_SEEDS, error=ScenarioError)
    if noise_seeds > 1 and not any(_draws_noise(base, base.controller(k)) for k in kinds):
        raise ScenarioError(
            f"{noise_seeds} noise seeds, but the scenario has no noise (controller.camera_noise, "
            "camera_velocity_noise, muscles.noise): every seed would give the same run",
            field="noise_seeds",
        )
    seeds = (None,) if noise_seeds == 1 else tuple(range(noise_seeds))
    if not (isinstance(tolerance, (int, float)) and math.isfinite(tolerance) and tolerance > 0):
        raise ScenarioError(f"must be > 0, got {tolerance!r}", field="tolerance")
    if settle_by is not None and not (math.isfinite(settle_by) and settle_by > 0):
        raise ScenarioError(f"must be > 0, got {settle_by!r}", field="settle_by")
    delay_list = None if delays is None else _floats("delays", delays)
    run_count(
        "samples",
        len(rates) * samples * (1 if delay_list is None else len(delay_list)) * len(kinds) * noise_seeds,
        f"{len(rates)} rates x {samples} samples"
        + ("" if delay_list is None else f" x {len(delay_list)} delays")
        + f" x {len(kinds)} controllers"
        + ("" if noise_seeds == 1 else f" x {noise_seeds} noise seeds"),
        error=ScenarioError,
    )
    _check_delays(base, kinds, delay_list)
    check_cluster_options(scheduler, workers, connect_timeout)
    _pyarrow()
    if source is None or not source.own_geometry:
        base.check_reach()  # the scenario's own arm runs it: a target out of its reach is refused at once
    if source is not None and source.own_geometry and kinematics:
        raise ScenarioError(
            f"the plant is the model {source.path!r}: believed link lengths and muscle sites describe "
            "the built-in arm; draw no kinematics, or run the exported arm (no model)",
            field="kinematics",
        )

    return AtlasPlan(
        base, rates, samples, seed, kinds, seeds, noise_seeds, tolerance, settle_by, delay_list,
        bool(kinematics), chunk, scheduler, workers, connect_timeout, source,
    )  # fmt: skip


def _lay_out(p: AtlasPlan) -> AtlasRows:
    """The atlas's rows, and the distinct runs behind them, in chunks."""
    base, rates, samples, kinds, seeds = p.base, p.rates, p.samples, p.kinds, p.seeds
    delay_list, kinematics, seed, chunk = p.delays, p.kinematics, p.seed, p.chunk
    names, truth = atlas_parameters(base, kinematics)
    U = _draws(base, seed, samples)[:, : len(truth)]
    labels, items, first = [], [], {}
    runs_of = []  # per row: the index of the row whose run it shares
    for rate in rates:
        for j in range(samples):
            values = truth * (1.0 + rate * U[j])
            drawn = tuple(values.tolist())
            for d in delay_list if delay_list is not None else (None,):
                for kind in kinds:
                    ctrl = base.controller(kind)
                    delay = ctrl.delay if d is None else d
                    noisy = _draws_noise(base, ctrl)
                    for noise in seeds:
                        index = len(labels)
                        label = {"index": index, "error_rate": rate, "sample": j, "delay": delay}
                        label["controller"] = kind
                        if noise is not None:
                            label["noise_seed"] = noise
                        labels.append(label | dict(zip(names, drawn, strict=True)))
                        # what the run depends on: without feedback the camera (its delay) is not
                        # used; a run that draws no noise is the same under every seed
                        key = (kind, delay if ctrl.uses_feedback else None, drawn, noise if noisy else None)
                        runs_of.append(first.setdefault(key, index))
                        if runs_of[-1] == index:
                            item = (index, kind, delay, drawn)
                            items.append(item if noise is None else (*item, noise))
    chunks = [[it[0] for it in items[s : s + chunk]] for s in range(0, len(items), chunk)]
    return AtlasRows(names, labels, runs_of, items, chunks)


def _run(p: AtlasPlan, layout: AtlasRows, folder: Path, progress, *, lanes: bool = True) -> Atlas:
    """Run the chunks not yet in ``folder/parts`` (locally or on the cluster), then assemble the atlas."""
    base, rates, samples, seed, kinds = p.base, p.rates, p.samples, p.seed, p.kinds
    delay_list, kinematics, chunk, source = p.delays, p.kinematics, p.chunk, p.source
    noise_seeds = p.noise_seeds
    scheduler, workers, connect_timeout = p.scheduler, p.workers, p.connect_timeout
    tolerance, settle_by = p.tolerance, p.settle_by
    names, labels, runs_of, items, chunks = layout
    by_index = {it[0]: it for it in items}
    client = connect(scheduler, timeout=connect_timeout) if scheduler is not None else None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        data = base.to_dict()
        manifest = json.dumps(
            {
                "scenario": data,
                "error_rates": list(rates),
                "samples": samples,
                "seed": seed,
                "controllers": list(kinds),
                "delays": None if delay_list is None else list(delay_list),
                "kinematics": bool(kinematics),
                "chunk": chunk,
                **({} if source is None else source.describe()),
                # left out when 1, so that an atlas from before noise seeds resumes
                **({"noise_seeds": noise_seeds} if noise_seeds > 1 else {}),
            },
            indent=1,
            sort_keys=True,
        )
        with locked(folder, field="out"):
            parts = folder / "parts"
            mpath = folder / "atlas.json"
            if mpath.exists() and mpath.read_text(encoding="utf-8") != manifest:
                raise ResultsFileError(
                    f"{folder} holds an atlas of other settings (see {mpath.name}); "
                    "give a new folder or delete it",
                    field="out",
                )
            parts.mkdir(exist_ok=True)
            write_text(mpath, manifest)
            have = _finished_parts(parts, chunks)
            todo = [c for c in range(len(chunks)) if c not in have]

            report = StderrProgress(f"atlas {base.name}") if progress is True else (progress or None)
            done_runs = sum(len(chunks[c]) for c in have)
            if report is not None:
                report(done_runs, len(items))
            schema = _schema(names, with_success=False, noise=noise_seeds > 1)
            computed = []

            def done(cid: int, rows: list[dict]) -> None:
                nonlocal done_runs
                full = [labels[r["index"]] | r for r in rows]
                gave_up = all(failed(r) for r in rows)
                _write_part(parts, cid, full, schema, failed=gave_up)
                computed.append(cid)
                done_runs += len(rows)
                if report is not None:
                    report(done_runs, len(items))

            def failed_rows(cid: int, reason: str) -> list[dict]:
                empty = dict.fromkeys(METRIC_KEYS)
                return [{"index": i, **empty, "diverged": False, "reason": reason} for i in chunks[cid]]

            switch = {} if lanes else {"lanes": False}  # (named only when off)
            tasks = {
                c: (_chunk_rows, (data, bool(kinematics), [by_index[i] for i in chunks[c]], source))
                for c in todo
            }
            run_chunks(
                tasks,
                done,
                failed_rows,
                client=client,
                local_args={"threads": workers, **switch},
                remote_args={"threads": 1, **switch},
            )
            return _combine(
                folder,
                parts,
                chunks,
                names,
                rates,
                tolerance,
                settle_by,
                tuple(sorted(computed)),
                labels,
                runs_of,
                noise_seeds > 1,
            )
    finally:
        if client is not None:
            client.close()


def _draws_noise(scenario: Scenario, controller) -> bool:
    """Whether a run of ``controller`` draws noise (SPEC sec. 11): its camera's, or the muscles'."""
    return bool(scenario.muscle_noise) or (controller.uses_feedback and controller.noisy_camera)


def _check_delays(base: Scenario, kinds: Sequence[str], delays: Sequence[float] | None) -> None:
    """Refuse, before anything runs, a delay no run could use (so no row is refused for its delay)."""
    period = base.sim.control_period
    for k in kinds:
        for d in delays if delays is not None else (None,):
            ctrl = base.controller(k) if d is None else dataclasses.replace(base.controller(k), delay=d)
            try:
                base.check_run(ctrl)
                check_run_size(base.n_samples() + 1, len(base.muscles), ctrl.delay_samples(period))
            except MusculoError as exc:
                raise (exc if delays is None else exc.at("delays")) from None


def _finished_parts(parts: Path, chunks: list[list[int]]) -> set[int]:
    """Chunks whose part file is whole and holds that chunk's runs; a failed chunk's part is dropped."""
    _, pq = _pyarrow()
    have = set()
    for p in sorted(parts.iterdir()):
        m = _PART.match(p.name)
        if m is None:
            continue
        cid = int(m.group(1))
        if m.group(2) or cid >= len(chunks):
            p.unlink()  # run a failed chunk again
            continue
        try:
            index = pq.read_table(p, columns=["index"]).column("index").to_pylist()
        except Exception:  # not a part we can read: run the chunk again
            p.unlink()
            continue
        if index == chunks[cid]:
            have.add(cid)
        else:
            p.unlink()
    return have


def _write_part(parts: Path, cid: int, rows: list[dict], schema, *, failed: bool) -> None:
    pa, pq = _pyarrow()
    table = pa.Table.from_pylist(rows, schema=schema)
    path = parts / f"chunk-{cid:06d}{'-failed' if failed else ''}.parquet"
    with replacing(path) as tmp:
        pq.write_table(table, tmp)


def _combine(
    folder, parts, chunks, names, rates, tolerance, settle_by, computed, labels, runs_of, noise=False
) -> Atlas:
    """The rows of every label from the part files (each run's row repeated for the rows that share it)."""
    pa, pq = _pyarrow()
    tables = []
    for cid in range(len(chunks)):
        for suffix in ("", "-failed"):
            p = parts / f"chunk-{cid:06d}{suffix}.parquet"
            if p.exists():
                tables.append(pq.read_table(p))
                break
        else:  # pragma: no cover - run_chunks reports every chunk
            raise ResultsFileError(f"chunk {cid} has no part file in {parts}", field="out")
    table = (
        pa.concat_tables(tables) if tables else _schema(names, with_success=False, noise=noise).empty_table()
    )
    ran = {r["index"]: r for r in table.to_pylist()}
    own = ("index", *labels[0]) if labels else ("index",)
    rows = []
    for label, shared in zip(labels, runs_of, strict=True):
        result = {k: v for k, v in ran[shared].items() if k not in own}
        rows.append(label | result)
    for r in rows:
        r["success"] = success(r, tolerance, settle_by)
    final = pa.Table.from_pylist(rows, schema=_schema(names, with_success=True, noise=noise))
    with replacing(folder / "runs.parquet") as tmp:
        pq.write_table(final, tmp)
    lines, permissible = summarize(rows, rates)
    write_text(folder / "summary.csv", _summary_csv(lines))
    return Atlas(
        rows=rows, table=lines, permissible=permissible, computed=computed, out=folder, runs=len(ran)
    )
