"""Robustness sweeps: how large may the parameter errors and the delay be?

A sweep is a list of runs of one scenario, each with its own overrides
(dotted keys as in the TOML file), run with :func:`musculo.simulate_many`
chunk by chunk. Every chunk's rows are appended to a results file (CSV, or
JSON lines for a ``.jsonl`` path) as soon as the chunk is done, so an
interrupted sweep resumes where it stopped: running it again skips the rows
already in the file and produces the same file as an uninterrupted run.

>>> from musculo.sweep import expand_grid
>>> [g["controller.delay"] for g in expand_grid({"controller.delay": [0.0, 0.1]}).overrides]
[0.0, 0.1]

Named studies (:data:`STUDIES`) answer the paper's open questions:

* ``mass-error``: the estimated link masses from 0.5 to 1.5 times the true
  ones, each independently (a heat map of the final error);
* ``delay``: the camera delay T from 0 to 0.6 s (a curve);
* ``delay-mass``: both at once, with one common mass ratio.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .batch import ROW_KEYS, prepare_runs, simulate_many
from .scenarios import Scenario, ScenarioError, load_scenario

__all__ = [
    "STUDIES",
    "Grid",
    "StderrProgress",
    "delay_mass_study",
    "delay_study",
    "expand_grid",
    "mass_error_study",
    "parse_grid_option",
    "plot_sweep",
    "read_results",
    "run_sweep",
]

#: Columns every results file starts with.
HEAD_KEYS = ("index", "scenario", "controller")


@dataclass(frozen=True)
class Grid:
    """The runs of a sweep.

    Attributes
    ----------
    overrides : tuple of dict
        What each run changes, dotted keys as in the TOML file.
    labels : tuple of dict
        Plain numbers describing each run (e.g. ``mass1_ratio``), written
        as columns before the overrides; empty, or one dict per run with the
        same keys.
    axes : tuple of str
        The one or two columns the sweep varies, for plotting.
    name, description : str
        What the sweep is.
    """

    overrides: tuple[Mapping[str, Any], ...]
    labels: tuple[Mapping[str, Any], ...] = ()
    axes: tuple[str, ...] = ()
    name: str = "custom"
    description: str = ""

    def __post_init__(self):
        object.__setattr__(self, "overrides", tuple(self.overrides))
        object.__setattr__(self, "labels", tuple(self.labels))
        object.__setattr__(self, "axes", tuple(self.axes))
        if not self.overrides:
            raise ScenarioError("grid: a sweep needs at least one run")
        if self.labels and len(self.labels) != len(self.overrides):
            raise ScenarioError(
                f"grid: {len(self.labels)} labels for {len(self.overrides)} runs; give one per run"
            )
        if self.labels and any(set(lab) != set(self.labels[0]) for lab in self.labels):
            raise ScenarioError("grid: every run's labels must have the same keys")

    def __len__(self) -> int:
        return len(self.overrides)

    @property
    def columns(self) -> tuple[str, ...]:
        """The descriptive columns: labels, then every override key in first-seen order."""
        keys = list(self.labels[0]) if self.labels else []
        for d in self.overrides:
            keys.extend(str(k) for k in d if str(k) not in keys)
        return tuple(keys)


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def expand_grid(grid: Grid | Mapping[str, Sequence] | Sequence[Mapping[str, Any]]) -> Grid:
    """A :class:`Grid` from a mapping of dotted keys to value lists, or from a list of overrides.

    A mapping gives the cartesian product of its value lists, the first key
    varying slowest: ``{"controller.delay": [0, 0.1], "estimate.mass": [[1.5,
    1.0], [1.7, 0.95]]}`` is four runs. A list of dicts is taken as it is.
    """
    if isinstance(grid, Grid):
        return grid
    if isinstance(grid, Mapping):
        keys = [str(k) for k in grid]
        values = []
        for key in keys:
            vals = grid[key]
            if isinstance(vals, (str, bytes, Mapping)) or not isinstance(vals, (Sequence, np.ndarray)):
                raise ScenarioError(f"grid[{key!r}]: expected a list of values, got {vals!r}")
            vals = [v.tolist() if isinstance(v, np.ndarray) else v for v in vals]
            if not vals:
                raise ScenarioError(f"grid[{key!r}]: the list of values is empty")
            values.append([v.item() if isinstance(v, np.generic) else v for v in vals])
        overrides = [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*values)]
        axes = tuple(
            k for k, vals in zip(keys, values, strict=True) if len(vals) > 1 and all(map(_is_number, vals))
        )
        return Grid(overrides, axes=axes[:2])
    if isinstance(grid, (str, bytes)):
        raise ScenarioError(f"grid: expected a mapping or a list of overrides, got {grid!r}")
    overrides = list(grid)
    for i, d in enumerate(overrides):
        if not isinstance(d, Mapping):
            raise ScenarioError(f"grid[{i}]: expected a dict of dotted keys, got {type(d).__name__}")
    common = [k for k in (overrides[0] if overrides else {}) if all(k in d for d in overrides)]
    axes = tuple(
        k for k in common if all(_is_number(d[k]) for d in overrides) and len({d[k] for d in overrides}) > 1
    )
    return Grid(overrides, axes=axes[:2])


# --------------------------------------------------------------------------
# named studies
# --------------------------------------------------------------------------


def _ratios(lo: float, hi: float, step: float) -> list[float]:
    n = int(round((hi - lo) / step))
    return [round(lo + i * step, 10) for i in range(n + 1)]


def mass_error_study(scenario: Scenario | str = "swing-up", ratios: Sequence[float] | None = None) -> Grid:
    """Estimated link masses m_hat_i = r_i m_i, each ratio r_i from 0.5 to 1.5 (step 0.05).

    r = 1 is a perfect estimate; the paper's Table 3 is r = (1.17, 0.87).
    Columns ``mass1_ratio``, ``mass2_ratio``; a heat map.
    """
    sc = load_scenario(scenario)
    rs = _ratios(0.5, 1.5, 0.05) if ratios is None else [float(r) for r in ratios]
    m1, m2 = sc.arm.mass
    overrides, labels = [], []
    for r1, r2 in itertools.product(rs, rs):
        overrides.append({"estimate.mass": [r1 * m1, r2 * m2]})
        labels.append({"mass1_ratio": r1, "mass2_ratio": r2})
    return Grid(
        overrides,
        labels,
        axes=("mass1_ratio", "mass2_ratio"),
        name="mass-error",
        description="estimated link masses as ratios of the true ones",
    )


def delay_study(scenario: Scenario | str = "swing-up", delays: Sequence[float] | None = None) -> Grid:
    """The camera delay T from 0 to 0.6 s in steps of 25 ms (whole control periods).

    Column ``controller.delay`` (s); a curve.
    """
    sc = load_scenario(scenario)
    ts = _ratios(0.0, 0.6, 0.025) if delays is None else [float(t) for t in delays]
    period = sc.sim.control_period
    ts = [round(round(t / period) * period, 12) for t in ts]
    return Grid(
        [{"controller.delay": t} for t in ts],
        axes=("controller.delay",),
        name="delay",
        description="measurement delay T of the camera",
    )


def delay_mass_study(
    scenario: Scenario | str = "swing-up",
    delays: Sequence[float] | None = None,
    ratios: Sequence[float] | None = None,
) -> Grid:
    """Delay T (0-0.6 s, step 50 ms) against one common mass ratio r (0.5-1.5, step 0.1).

    m_hat_i = r m_i for both links. Columns ``controller.delay`` and
    ``mass_ratio``; a heat map.
    """
    sc = load_scenario(scenario)
    ts = delay_study(sc, _ratios(0.0, 0.6, 0.05) if delays is None else delays).overrides
    rs = _ratios(0.5, 1.5, 0.1) if ratios is None else [float(r) for r in ratios]
    m1, m2 = sc.arm.mass
    overrides, labels = [], []
    for d, r in itertools.product(ts, rs):
        overrides.append({**d, "estimate.mass": [r * m1, r * m2]})
        labels.append({"mass_ratio": r})
    return Grid(
        overrides,
        labels,
        axes=("controller.delay", "mass_ratio"),
        name="delay-mass",
        description="measurement delay against a common error of the estimated masses",
    )


#: Named studies: name -> function(scenario) returning the :class:`Grid`.
STUDIES: dict[str, Callable[..., Grid]] = {
    "mass-error": mass_error_study,
    "delay": delay_study,
    "delay-mass": delay_mass_study,
}


def _study(name: str, scenario: Scenario) -> Grid:
    if name not in STUDIES:
        raise ScenarioError(f"study: unknown {name!r}; known studies: {', '.join(STUDIES)}")
    return STUDIES[name](scenario)


def parse_grid_option(text: str) -> tuple[str, list]:
    """Parse ``KEY=VALUES`` from the command line into ``(key, [values])``.

    VALUES is a comma-separated list of JSON values (``0,0.1,0.2`` or
    ``[1.5,1.0],[1.7,0.95]``) or an inclusive range ``START:STOP:STEP``.
    """
    key, sep, rhs = text.partition("=")
    key = key.strip()
    if not sep or not key or not rhs.strip():
        raise ScenarioError(f"--grid {text!r}: expected KEY=VALUES, e.g. controller.delay=0:0.6:0.05")
    parts = rhs.split(":")
    if len(parts) == 3 and not rhs.lstrip().startswith("["):
        try:
            lo, hi, step = (float(p) for p in parts)
        except ValueError:
            raise ScenarioError(f"--grid {text!r}: START:STOP:STEP must be numbers") from None
        if not (step > 0 and hi >= lo) or not all(map(math.isfinite, (lo, hi, step))):
            raise ScenarioError(f"--grid {text!r}: need STEP > 0 and STOP >= START")
        return key, _ratios(lo, hi, step)
    try:
        values = json.loads(f"[{rhs}]")
    except json.JSONDecodeError:
        raise ScenarioError(
            f"--grid {text!r}: VALUES must be comma-separated numbers or [a,b] pairs, or START:STOP:STEP"
        ) from None
    return key, values


# --------------------------------------------------------------------------
# the results file
# --------------------------------------------------------------------------


def _cell(value) -> str:
    """Text of one CSV cell: numbers as repr (exact round trip), lists as JSON, None empty."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value)
    return str(value)


def _parse_cell(text: str):
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    if text[0] in "[{":
        try:
            return json.loads(text)
        except json.JSONDecodeError:
            return text
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _jsonable(value):
    if isinstance(value, tuple):
        return list(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class _ResultsFile:
    """Append-only results table with a fixed header, CSV or JSON lines."""

    def __init__(self, path: Path, columns: Sequence[str]):
        self.path = path
        self.columns = list(columns)
        self.jsonl = path.suffix.lower() in (".jsonl", ".ndjson")

    def format(self, rows: Sequence[Mapping[str, Any]]) -> str:
        if self.jsonl:
            return "".join(
                json.dumps({c: _jsonable(row.get(c)) for c in self.columns}) + "\n" for row in rows
            )
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerows([[_cell(row.get(c)) for c in self.columns] for row in rows])
        return buf.getvalue()

    def header(self) -> str:
        if self.jsonl:
            return ""
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(self.columns)
        return buf.getvalue()

    def existing(self) -> list[dict]:
        """Rows already written; drops a last line cut short by an interruption."""
        if not self.path.exists() or self.path.stat().st_size == 0:
            return []
        raw = self.path.read_bytes()
        if not raw.endswith(b"\n"):
            keep = raw.rfind(b"\n") + 1
            with self.path.open("r+b") as fh:
                fh.truncate(keep)
            raw = raw[:keep]
        text = raw.decode("utf-8")
        if self.jsonl:
            return [json.loads(line) for line in text.splitlines() if line.strip()]
        lines = list(csv.reader(io.StringIO(text)))
        if not lines:
            return []
        if lines[0] != self.columns:
            raise ScenarioError(
                f"out: {self.path} holds a sweep with other columns ({', '.join(lines[0][:6])}, ...); "
                "give a new file or delete it"
            )
        return [dict(zip(self.columns, line, strict=True)) for line in lines[1:]]

    def append(self, rows: Sequence[Mapping[str, Any]]) -> None:
        new = not self.path.exists() or self.path.stat().st_size == 0
        with self.path.open("a", encoding="utf-8", newline="") as fh:
            fh.write((self.header() if new else "") + self.format(rows))
            fh.flush()
            os.fsync(fh.fileno())


def read_results(path: str | Path) -> list[dict]:
    """The rows of a results file written by :func:`run_sweep`, values parsed."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"results file {str(path)!r} does not exist")
    text = path.read_text(encoding="utf-8")
    if path.suffix.lower() in (".jsonl", ".ndjson"):
        return [json.loads(line) for line in text.splitlines() if line.strip()]
    reader = csv.DictReader(io.StringIO(text))
    return [{k: _parse_cell(v) for k, v in row.items()} for row in reader]


class StderrProgress:
    """The default progress report: one line on standard error every ``every`` seconds."""

    def __init__(self, label: str = "sweep", every: float = 5.0, stream=None):
        self.label = label
        self.every = every
        self.stream = stream
        self._start = time.monotonic()
        self._last = -math.inf
        self._first_done: int | None = None

    def __call__(self, done: int, total: int) -> None:
        now = time.monotonic()
        if self._first_done is None:  # rows found in the file do not count for the rate
            self._first_done = done
            self._start = now
            self._last = now
            return
        if done < total and now - self._last < self.every:
            return
        self._last = now
        elapsed = now - self._start
        rate = (done - self._first_done) / elapsed if elapsed > 0 else 0.0
        eta = f", about {(total - done) / rate:.0f} s left" if rate > 0 and done < total else ""
        print(
            f"{self.label}: {done}/{total} runs ({100 * done / total:.0f} %), {elapsed:.1f} s{eta}",
            file=self.stream if self.stream is not None else sys.stderr,
            flush=True,
        )


# --------------------------------------------------------------------------
# running
# --------------------------------------------------------------------------


def _run_chunk(scenario: Scenario, overrides, kind: str, workers: int | None):
    return list(simulate_many(scenario, overrides, kind, workers=workers))


def _rows_numba(scenario, chunks, kind, workers):
    for idx, overrides in chunks:
        yield idx, _run_chunk(scenario, overrides, kind, workers)


def _rows_dask(scenario, chunks, kind, workers):
    import dask

    # several chunks at a time, each single-threaded, as dask tasks; their
    # rows are written in order as each group completes
    width = workers if workers is not None else max(1, os.cpu_count() or 1)
    chunks = list(chunks)
    for start in range(0, len(chunks), width):
        group = chunks[start : start + width]
        tasks = [dask.delayed(_run_chunk)(scenario, ov, kind, 1) for _, ov in group]
        for (idx, _), rows in zip(group, dask.compute(*tasks), strict=True):
            yield idx, rows


def run_sweep(
    scenario: Scenario | str,
    grid: Grid | Mapping[str, Sequence] | Sequence[Mapping[str, Any]] | str,
    controller: str = "proposed",
    *,
    out: str | Path,
    chunk: int = 128,
    progress: Callable[[int, int], Any] | bool = True,
    backend: str = "numba",
    workers: int | None = None,
) -> list[dict]:
    """Run every point of ``grid`` and append the rows to ``out`` chunk by chunk.

    Parameters
    ----------
    scenario : Scenario or str
        The base scenario (registered name or TOML path).
    grid : Grid, mapping, list of dict or str
        A mapping of dotted keys to value lists (their cartesian product), an
        explicit list of override dicts, a :class:`Grid`, or the name of a
        study in :data:`STUDIES` (built for ``scenario``).
    controller : str
        Controller kind of every run.
    out : path
        The results file: CSV, or JSON lines if it ends in ``.jsonl``. Rows
        already there (from an interrupted sweep) are kept and not run again.
    chunk : int
        Runs per chunk; each finished chunk is appended at once.
    progress : callable or bool
        ``progress(done, total)`` after each chunk; ``True`` prints a line to
        standard error every few seconds, ``False`` is silent.
    backend : {"numba", "dask"}
        ``"numba"`` runs each chunk on all cores with :func:`simulate_many`;
        ``"dask"`` runs chunks as ``dask.delayed`` tasks (``pip install
        musculo[dask]``; a running ``dask.distributed`` client is used).
    workers : int, optional
        Threads per chunk (numba) or chunks at a time (dask).

    Returns
    -------
    list of dict
        Every row of the file, in grid order, values parsed as by
        :func:`read_results`.

    Raises
    ------
    ScenarioError
        Before anything runs: a bad override (naming its index and key), a
        results file from another sweep, bad arguments.
    """
    base = load_scenario(scenario)
    kind = base.controller(controller).kind
    g = _study(grid, base) if isinstance(grid, str) else expand_grid(grid)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise ScenarioError(f"chunk: must be a whole number >= 1, got {chunk!r}")
    if backend not in ("numba", "dask"):
        raise ScenarioError(f"backend: must be 'numba' or 'dask', got {backend!r}")
    if backend == "dask":
        try:
            import dask  # noqa: F401
        except ImportError:
            raise ScenarioError('backend "dask" needs dask: pip install "musculo[dask]"') from None
    # every override is checked before anything runs or is written
    prepare_runs(base, g.overrides, kind)

    path = Path(out)
    if path.parent != Path(""):
        path.parent.mkdir(parents=True, exist_ok=True)
    table = _ResultsFile(path, (*HEAD_KEYS, *g.columns, *ROW_KEYS))
    descr = [_describe(base.name, kind, g, i) for i in range(len(g))]
    have = set()
    for row in table.existing():
        i = _check_row(row, descr, table, path)
        have.add(i)
    todo = [i for i in range(len(g)) if i not in have]
    chunks = [
        (todo[s : s + chunk], [g.overrides[i] for i in todo[s : s + chunk]])
        for s in range(0, len(todo), chunk)
    ]

    report = StderrProgress(f"sweep {g.name}") if progress is True else (progress or None)
    total = len(g)
    done = len(have)
    if report is not None:
        report(done, total)
    runner = _rows_dask if backend == "dask" else _rows_numba
    for idx, rows in runner(base, chunks, kind, workers):
        table.append([{**descr[i], **row} for i, row in zip(idx, rows, strict=True)])
        done += len(idx)
        if report is not None:
            report(done, total)
    rows = read_results(path)
    rows.sort(key=lambda r: r["index"])
    return rows


def _describe(scenario_name: str, kind: str, g: Grid, i: int) -> dict:
    row = {"index": i, "scenario": scenario_name, "controller": kind}
    if g.labels:
        row.update(g.labels[i])
    row.update({str(k): v for k, v in g.overrides[i].items()})
    return row


def _check_row(row: Mapping[str, Any], descr: list[dict], table: _ResultsFile, path: Path) -> int:
    """The index of a row already in the file, after checking it belongs to this sweep."""
    try:
        i = int(row["index"])
    except (KeyError, TypeError, ValueError):
        raise ScenarioError(f"out: {path} has a row without a valid index; give a new file") from None
    if not 0 <= i < len(descr):
        raise ScenarioError(f"out: {path} has row index {i}, beyond this sweep's {len(descr)} runs")
    for c in table.columns[: table.columns.index(ROW_KEYS[0])]:
        want = descr[i].get(c)
        same = row.get(c) == _jsonable(want) if table.jsonl else row.get(c) == _cell(want)
        if not same:
            raise ScenarioError(
                f"out: {path} row {i} was written by another sweep ({c} = {row.get(c)!r}, "
                f"this sweep has {want!r}); give a new file or delete it"
            )
    return i


# --------------------------------------------------------------------------
# plotting
# --------------------------------------------------------------------------


def plot_sweep(
    rows: str | Path | Sequence[Mapping[str, Any]],
    axes: Sequence[str],
    *,
    metric: str = "final_error_m",
    path: str | Path | None = None,
    title: str | None = None,
    by: Sequence[str] = (),
):
    """A curve (one axis) or heat map (two axes) of ``metric`` over the swept columns.

    Errors are drawn in mm on a log scale; diverged or never-settling runs
    (no value) are marked. With one axis, ``by`` names further columns that
    vary: one curve per combination of their values. Returns the matplotlib
    Figure; with ``path`` also saves it (PNG).
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    data = read_results(rows) if isinstance(rows, (str, Path)) else list(rows)
    axes = list(axes)
    if not 1 <= len(axes) <= 2:
        raise ScenarioError(f"plot: give one or two swept columns, got {axes}")
    for a in [*axes, metric]:
        if not data or a not in data[0]:
            raise ScenarioError(f"plot: no column {a!r} in the results")
    scale, unit = (1e3, "mm") if metric.endswith("_m") else (1.0, "")
    label = f"{metric} ({unit})" if unit else metric

    def value(row):
        v = row.get(metric)
        return math.nan if v is None else float(v) * scale

    fig, ax = plt.subplots(figsize=(6.4, 4.8), layout="constrained")
    by = [b for b in by if b not in axes]
    if len(axes) == 2 and by:
        raise ScenarioError(f"plot: a heat map shows two columns, but {', '.join(by)} vary too")
    if len(axes) == 1:
        curves: dict[str, list] = {}
        for r in data:
            key = ", ".join(f"{b}={json.dumps(r.get(b))}" for b in by)
            curves.setdefault(key, []).append((float(r[axes[0]]), value(r)))
        marked = False
        for key, pts in curves.items():
            pts.sort()
            xs = np.array([p[0] for p in pts])
            ys = np.array([p[1] for p in pts])
            ok = np.isfinite(ys) & (ys > 0)
            (line,) = ax.plot(xs[ok], ys[ok], "o-", label=key or label)
            bad = ~np.isfinite(ys)
            if bad.any():
                top = np.nanmax(ys[ok]) if ok.any() else 1.0
                ax.plot(
                    xs[bad],
                    np.full(bad.sum(), top),
                    "x",
                    color=line.get_color(),
                    ms=9,
                    label=None if marked else "diverged / no value",
                )
                marked = True
        ax.set_yscale("log")
        ax.set_xlabel(axes[0])
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    else:
        xs = sorted({float(r[axes[0]]) for r in data})
        ys = sorted({float(r[axes[1]]) for r in data})
        Z = np.full((len(ys), len(xs)), math.nan)
        for r in data:
            Z[ys.index(float(r[axes[1]])), xs.index(float(r[axes[0]]))] = value(r)
        finite = Z[np.isfinite(Z) & (Z > 0)]
        norm = LogNorm(vmin=finite.min(), vmax=finite.max()) if finite.size else None
        ax.set_facecolor("0.75")  # no value: diverged (or never settled)
        mesh = ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(Z), norm=norm, cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=label)
        ax.set_xlabel(axes[0])
        ax.set_ylabel(axes[1])
        if np.isnan(Z).any():
            ax.text(0.01, 0.01, "grey: diverged / no value", transform=ax.transAxes, fontsize=8)
    if title:
        ax.set_title(title)
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


def _edges(centres: Sequence[float]) -> np.ndarray:
    c = np.asarray(centres, dtype=float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])
