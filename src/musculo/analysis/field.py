"""Maps of the feed-forward field: over targets, over gamma, over initial postures.

* :func:`field_map`: for every target x_d of an N x N grid over the reachable
  annulus, its own u_f (eq. 13-15) and the equilibrium that u_f holds the arm
  at (:mod:`musculo.analysis.equilibrium`): the offset |x_e - x_d|, the
  stiffness eigenvalues, stability;
* :func:`gamma_map`: for the same targets, the smallest internal force gamma
  at which the target's own equilibrium (the one Newton's method finds from
  theta_d) is stable;
* :func:`basin_map`: for the scenario's target, the initial postures (at rest)
  from which the feed-forward alone brings the arm to rest at theta_e,
  simulated with the batch kernel (:func:`musculo.sim.batch.run_prepared`).

The grid of targets has its cells' centres at -R + (i + 1/2) 2R/N on both
axes, R = L1 + L2; only centres inside the open annulus |L1 - L2| < |x| < R
are targets.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numba import prange

from .._jit import jit
from ..config.bounds import FIELD_GRID
from ..config.checks import run_count, show, whole
from ..config.controller import ControllerConfig
from ..config.scenario import Scenario
from ..config.task import Task
from ..control.feedforward import internal_force_feedforward
from ..errors import MusculoError, ParameterError, PlantError
from ..files import write_text
from ..physics._dynamics import gravity_at
from ..physics._muscles import muscles_at
from ..physics.kinematics import end_point, inverse_kinematics
from ..physics.muscles import check_rank
from ..run.plant import Plant
from ..sim.batch import run_prepared
from ..sim.prepare import prepare
from .equilibrium import (
    CLIPS,
    FOUND,
    K11,
    K12,
    K22,
    METHOD,
    METHODS,
    N_OUT,
    NEWTON,
    TH1,
    TH2,
    _equilibria,
    _feedforward_output,
    _min_eig,
    _resolve,
    _settings,
    _solve,
    equilibrium,
    feedforward_part,
)

__all__ = [
    "DEFAULT_GRID",
    "BasinMap",
    "FieldMap",
    "GammaMap",
    "basin_map",
    "check_basin",
    "check_grid",
    "field_map",
    "gamma_map",
    "target_grid",
]

#: Cells per axis of a map unless told otherwise (``musculo field --grid``, the reproduction's map).
DEFAULT_GRID = FIELD_GRID
#: The field.csv columns.
FIELD_COLUMNS = ("xd_x", "xd_y", "error_m", "eig_min", "eig_max", "stable", "method")


def check_grid(grid, field: str = "grid") -> int:
    """Cells per axis of a map: a whole number >= 2 whose N x N cells are at most MAX_RUNS.

    Checked before anything of that size is allocated.
    """
    n = whole(field, grid, low=2)
    run_count(field, float(n) * n, f"a {n} x {n} grid")
    return n


def target_grid(scenario: Scenario, grid: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cell centres (N,) in m and the reachable targets (T, 2) with their cells (T, 2) = (ix, iy)."""
    n = check_grid(grid)
    inner, outer = scenario.arm.reach
    centres = -outer + (np.arange(n) + 0.5) * (2.0 * outer / n)
    X, Y = np.meshgrid(centres, centres)
    r = np.hypot(X, Y)
    inside = (r > inner + 1e-9) & (r < outer - 1e-9)
    iy, ix = np.nonzero(inside)
    return centres, np.column_stack([X[inside], Y[inside]]), np.column_stack([ix, iy])


def _feedforward_parts(
    scenario: Scenario, targets: np.ndarray, gamma: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """theta_d (T, 2), u_f at ``gamma`` (T, m) in N, and its parts u0 (N), n (N/N) with u_f = u0 + gamma n.

    u_f is linear in gamma (eq. 14): u0 is u_f at gamma 0 (the gravity
    compensation W+ g_hat), n = (I - W+ W) [1, ..., 1]. Built from the same
    compiled geometry and the same formula as
    :func:`musculo.control.feedforward.feedforward_input`, so u_f at ``gamma`` is
    the same to the last bit.
    """
    arm = scenario.arm.packed()
    sites = scenario.muscles.packed()
    m = sites.shape[0]
    mass, com = scenario.estimate.planar(scenario.arm)
    T = targets.shape[0]
    theta_d = np.empty((T, 2))
    u0 = np.empty((T, m))
    u1 = np.empty((T, m))
    ug = np.empty((T, m))
    q = np.empty(m)
    W = np.empty((2, m))
    for t in range(T):
        th = inverse_kinematics(scenario.arm, targets[t], name="xd")
        c1, s1 = math.cos(th[0]), math.sin(th[0])
        c12, s12 = math.cos(th[0] + th[1]), math.sin(th[0] + th[1])
        muscles_at(arm, sites, c1, s1, c12, s12, q, W)
        check_rank(W, th)
        g_hat = np.array(gravity_at(arm, mass[0], mass[1], com[0], com[1], c1, c12))
        theta_d[t] = th
        u0[t] = internal_force_feedforward(W, g_hat, 0.0)
        u1[t] = internal_force_feedforward(W, g_hat, 1.0)
        ug[t] = internal_force_feedforward(W, g_hat, gamma)
    return theta_d, ug, u0, u1 - u0


@dataclass(frozen=True)
class FieldMap:
    """The feed-forward's equilibrium for every target of a grid.

    Attributes
    ----------
    controller : str
        Kind whose feed-forward part is mapped; ``gamma`` its internal force (N).
    centres : (N,) array
        Cell centres in m, the same on both axes.
    xd : (T, 2) array
        The reachable targets, m; ``cells`` (T, 2) their (ix, iy) cell.
    found : (T,) bool
        An equilibrium in the reachable postures was found.
    error_m : (T,) array
        Offset |x_e - x_d| in m (NaN where none was found).
    eigs : (T, 2) array
        Joint stiffness eigenvalues, ascending, N m/rad (NaN where none).
    stable : (T,) bool
        K positive definite at the equilibrium found.
    newton : (T,) bool
        Found by Newton's method from theta_d (the target's own
        equilibrium); else by the descent of the potential.
    pull_only : (T,) bool
        Some u_f entry is negative and held at 0 N.
    reach : (inner, outer) radii of the annulus of targets, m (the arm's or the model's).
    reasons : (T,) tuple of str, or ()
        Why no feed-forward exists at a target (e.g. no internal force of
        ``internal_force = "auto"`` keeps every tension pulling there), ""
        where one does; () where every target has one. Such a target is a
        cell of the map (:attr:`infeasible`), without an equilibrium.
    """

    controller: str
    gamma: float
    centres: np.ndarray
    xd: np.ndarray
    cells: np.ndarray
    found: np.ndarray
    error_m: np.ndarray
    eigs: np.ndarray
    stable: np.ndarray
    newton: np.ndarray
    pull_only: np.ndarray
    reach: tuple[float, float] = (0.0, 0.0)
    reasons: tuple = ()

    @property
    def infeasible(self) -> np.ndarray:
        """(T,) bool: the targets at which no feed-forward exists (:attr:`reasons`)."""
        if not self.reasons:
            return np.zeros(len(self.xd), dtype=bool)
        return np.array([bool(r) for r in self.reasons], dtype=bool)

    def image(self, values) -> np.ndarray:
        """``values`` (T,) as an (N, N) image, rows along y; NaN outside the annulus."""
        n = len(self.centres)
        img = np.full((n, n), np.nan)
        img[self.cells[:, 1], self.cells[:, 0]] = np.asarray(values, dtype=np.float64)
        return img

    def rows(self) -> list[dict]:
        """One dict per target, keyed by :data:`FIELD_COLUMNS`."""
        out = []
        infeasible = self.infeasible
        for t in range(len(self.xd)):
            method = ("newton" if self.newton[t] else "descent") if self.found[t] else "none"
            if infeasible[t]:
                method = "infeasible"
            out.append(
                dict(
                    xd_x=float(self.xd[t, 0]),
                    xd_y=float(self.xd[t, 1]),
                    error_m=float(self.error_m[t]),
                    eig_min=float(self.eigs[t, 0]),
                    eig_max=float(self.eigs[t, 1]),
                    stable=bool(self.stable[t]),
                    method=method,
                )
            )
        return out

    def write_csv(self, path: str | Path) -> Path:
        """Write :meth:`rows` as CSV (empty cells where no equilibrium was found); returns ``path``.

        Method ``infeasible``: no feed-forward at that target (:attr:`reasons`).
        """
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(FIELD_COLUMNS)
        for r in self.rows():
            w.writerow(
                [
                    ""
                    if isinstance(r[k], float) and math.isnan(r[k])
                    else (repr(r[k]) if isinstance(r[k], float) else r[k])
                    for k in FIELD_COLUMNS
                ]
            )
        write_text(path, buf.getvalue())
        return Path(path)

    def summary(self) -> str:
        """How many targets the feed-forward alone holds: stable, unstable, without an equilibrium.

        Targets without a feed-forward (:attr:`infeasible`) are counted apart, with their first reason.
        """
        stable, unstable = int(self.stable.sum()), int((self.found & ~self.stable).sum())
        infeasible = self.infeasible
        line = (
            f"the {self.controller} controller's feed-forward (gamma = {self.gamma:g} N): "
            f"{stable} of {len(self.xd)} targets stable, {unstable} unstable, "
            f"{int((~self.found & ~infeasible).sum())} without equilibrium"
        )
        if infeasible.any():
            first = next(r for r in self.reasons if r)
            line += f", {int(infeasible.sum())} without a feed-forward (e.g. {first})"
        return line

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON: the counts and one row per target (:meth:`rows`, NaN as None).

        With targets without a feed-forward: their count (``infeasible``) and each one's ``reason``.
        """
        out = {
            "controller": self.controller,
            "gamma_N": self.gamma,
            "reach_m": list(self.reach),
            "targets": len(self.xd),
            "stable": int(self.stable.sum()),
            "found": int(self.found.sum()),
            "rows": [{k: _plain(v) for k, v in r.items()} for r in self.rows()],
        }
        infeasible = self.infeasible
        if infeasible.any():
            out["infeasible"] = int(infeasible.sum())
            for row, reason in zip(out["rows"], self.reasons, strict=True):
                if reason:
                    row["reason"] = reason
        return out

    def save(self, folder: str | Path) -> Path:
        """Write ``field.csv`` and ``field.json`` (:meth:`to_dict`) into ``folder``; returns it."""
        return _save_map(folder, "field", self.write_csv, self.to_dict())

    def plot(self, *, targets=None, path: str | Path | None = None, title: str | None = None):
        """The offset map (:func:`musculo.figures.field.plot_field`) over this map's annulus."""
        from ..figures.field import plot_field

        return plot_field(self, reach=self.reach, targets=targets, path=path, title=title)


def _plain(v):
    """A float NaN as None (JSON has no NaN); other values as they are."""
    return None if isinstance(v, float) and math.isnan(v) else v


def _save_map(folder: str | Path, stem: str, write_csv: Callable[[Path], Any], data: dict) -> Path:
    """A map's ``save``: ``folder/STEM.csv`` by ``write_csv`` and ``folder/STEM.json`` of ``data``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_csv(folder / f"{stem}.csv")
    write_text(folder / f"{stem}.json", json.dumps(data, indent=1) + "\n")
    return folder


def field_map(
    scenario: Scenario | str,
    controller: str | ControllerConfig = "feedforward",
    *,
    grid: int = DEFAULT_GRID,
    plant: Plant | str = "builtin",
) -> FieldMap:
    """The equilibrium of the feed-forward of ``controller`` for every target of an N x N grid.

    Each target x_d has its own u_f (the scenario's estimate and gamma, or
    internal force); the equilibrium, offset and stiffness are those of
    :func:`musculo.analysis.equilibrium.equilibrium` for that target (the
    same compiled solver, all targets in one call). On a user's MuJoCo
    model (``plant``, as for ``equilibrium``) the grid spans that
    model's reach, its targets are those its joint ranges reach, and each
    is :func:`~musculo.analysis.equilibrium.equilibrium` on the model (in
    Python: about a hundred MuJoCo evaluations per target). With Hill-type
    muscles each target is solved as ``equilibrium`` solves it.

    Parameters
    ----------
    scenario : Scenario or str
        A scenario, a registered name or a TOML path.
    controller : str or ControllerConfig
        ``"feedforward"`` or ``"proposed"`` (its feed-forward part).
    grid : int
        N: cells per side of the grid of targets over the reach (at least 2,
        bounded by :data:`~musculo.config.checks.MAX_RUNS`).
    plant : Plant or {"builtin", "mujoco"}
        Whose field (:class:`musculo.Plant`); a user's model maps its own reach.

    Returns
    -------
    FieldMap
        Per target: found, offset ``|x_e - x_d|`` (m), stiffness
        eigenvalues (N m/rad), stable; a target where no internal force is
        feasible is a cell with its reason.

    Raises
    ------
    ParameterError
        For ``grid`` below 2 or a controller without feed-forward.
    """
    sc, ctrl = _resolve(scenario, controller)
    plant = Plant.planar_of(plant)
    if plant.own_geometry or sc.hill is not None or ctrl.internal_force is not None:
        return _field_map_by_point(sc, ctrl, grid, plant)
    centres, xd, cells = target_grid(sc, grid)
    ff = feedforward_part(ctrl)
    theta_d, uf, _, _ = _feedforward_parts(sc, xd, ctrl.gamma)
    out = np.empty((len(xd), N_OUT))
    status = np.empty(len(xd), dtype=np.int64)
    _equilibria(sc.arm.packed(), sc.muscles.packed(), _settings(sc, ff), uf, theta_d, out, status)
    found = status == FOUND
    theta_e = out[:, [TH1, TH2]]
    x_e = np.array(
        [end_point(sc.arm, th) if ok else (np.nan, np.nan) for th, ok in zip(theta_e, found, strict=True)]
    )
    error = np.where(found, np.hypot(*(x_e - xd).T), np.nan)
    mean = 0.5 * (out[:, K11] + out[:, K22])
    half = np.sqrt((0.5 * (out[:, K11] - out[:, K22])) ** 2 + out[:, K12] ** 2)
    eigs = np.where(found[:, None], np.column_stack([mean - half, mean + half]), np.nan)
    return FieldMap(
        controller=ctrl.kind,
        gamma=ctrl.gamma,
        centres=centres,
        xd=xd,
        cells=cells,
        found=found,
        error_m=error,
        eigs=eigs,
        stable=found & (eigs[:, 0] > 0.0),
        newton=found & (out[:, METHOD] == NEWTON),
        pull_only=out[:, CLIPS] > 0,
        reach=tuple(sc.arm.reach),
    )


def _field_map_by_point(sc, ctrl, grid, plant: Plant) -> FieldMap:
    """:func:`field_map` one target at a time through :func:`equilibrium` (a model, Hill muscles, k_e).

    A target beyond the joint ranges is not a target; one at which no
    feed-forward exists (:func:`_cell_infeasible`) is a cell of the map
    with its reason.
    """
    from ..errors import GeometryError

    n = check_grid(grid)
    if plant.own_geometry:
        from ..mujoco.plant import written_arm

        written_arm(sc, plant.model)
        inner, outer = plant.source.user(None).reach
    else:
        inner, outer = sc.arm.reach
    centres = -outer + (np.arange(n) + 0.5) * (2.0 * outer / n)
    X, Y = np.meshgrid(centres, centres)
    r = np.hypot(X, Y)
    iy, ix = np.nonzero((r > inner + 1e-9) & (r < outer - 1e-9))
    rows, cells, reasons = [], [], []
    for i, j in zip(iy, ix, strict=True):
        xd = (float(X[i, j]), float(Y[i, j]))
        try:
            eq = equilibrium(sc, ctrl, xd=xd, plant=plant)
        except MusculoError as exc:
            if not _cell_infeasible(exc):
                if isinstance(exc, GeometryError):
                    continue  # beyond the joint ranges: not a target
                raise
            rows.append(None)
            cells.append((j, i))
            reasons.append(_cell_reason(exc, xd))
            continue
        rows.append(eq)
        cells.append((j, i))
        reasons.append("")
    nan2 = (np.nan, np.nan)
    found = np.array([e is not None and e.found for e in rows], dtype=bool)
    eigs = np.array([e.stiffness_eigs if e is not None and e.found else nan2 for e in rows]).reshape(-1, 2)
    xd = [e.x_d if e is not None else (X[i, j], Y[i, j]) for e, (j, i) in zip(rows, cells, strict=True)]
    return FieldMap(
        controller=ctrl.kind,
        gamma=ctrl.gamma,
        centres=centres,
        xd=np.array(xd, dtype=float).reshape(-1, 2),
        cells=np.array(cells, dtype=np.int64).reshape(-1, 2),
        found=found,
        error_m=np.array([e.error_m if e is not None and e.found else np.nan for e in rows]),
        eigs=eigs,
        stable=found & (eigs[:, 0] > 0.0),
        newton=found & np.array([e is not None and e.method == METHODS[NEWTON] for e in rows], dtype=bool),
        pull_only=np.array([e is not None and bool(e.pull_only) for e in rows], dtype=bool),
        reach=(inner, outer),
        reasons=tuple(reasons) if any(reasons) else (),
    )


#: The fields of the errors that say no feed-forward exists at one target (a cell of the map, not
#: the end of it): ``internal_force = "auto"`` finding no internal force there, W losing rank there.
_CELL_FIELDS = ("controller.internal_force", "muscles")


def _cell_infeasible(exc: MusculoError) -> bool:
    """Whether ``exc``, raised for one target of a map, says that target has no feed-forward."""
    from ..errors import GeometryError

    if exc.field not in _CELL_FIELDS:
        return False
    return isinstance(exc, GeometryError) or "at x_d" in exc.problem


def _cell_reason(exc: MusculoError, xd) -> str:
    """The reason of an infeasible cell: the error's problem, said of the target ``xd`` (m)."""
    where = f"at x_d = {[round(v, 4) for v in xd]} m"
    return exc.problem.replace("at x_d", where)


# --------------------------------------------------------------------------
# gamma
# --------------------------------------------------------------------------


@jit
def _stable_at(arm, sites, s, u0, n_dir, gamma, th1, th2, q, W, hess, alpha, row):
    """The target's own equilibrium (Newton from theta_d) at this gamma is stable."""
    m = u0.shape[0]
    uf = np.empty(m)
    for j in range(m):
        uf[j] = u0[j] + gamma * n_dir[j]
    _feedforward_output(s, uf, alpha)
    status, method = _solve(arm, sites, alpha, th1, th2, q, W, hess, row)
    return status == FOUND and method == NEWTON and _min_eig(row[K11], row[K12], row[K22]) > 0.0


@jit(parallel=True)
def _gamma_scan(arm, sites, settings, u0, n_dir, theta_d, gammas, resolution, out):
    """Smallest stable gamma per target: the first stable value of ``gammas``, then bisection.

    Bisects between the last unstable and the first stable value of the
    scan down to ``resolution`` (N); NaN where no value of the scan is stable.
    """
    m = sites.shape[0]
    for t in prange(u0.shape[0]):
        s = settings[0]
        q = np.empty(m)
        W = np.empty((2, m))
        hess = np.empty((m, 2, 2))
        alpha = np.empty(m)
        row = np.zeros(N_OUT)
        th1 = theta_d[t, 0]
        th2 = theta_d[t, 1]
        best = math.nan
        for k in range(gammas.shape[0]):
            if _stable_at(arm, sites, s, u0[t], n_dir[t], gammas[k], th1, th2, q, W, hess, alpha, row):
                if k == 0:
                    best = gammas[0]
                else:
                    lo = gammas[k - 1]
                    hi = gammas[k]
                    while hi - lo > resolution:
                        mid = 0.5 * (lo + hi)
                        if _stable_at(arm, sites, s, u0[t], n_dir[t], mid, th1, th2, q, W, hess, alpha, row):
                            hi = mid
                        else:
                            lo = mid
                    best = hi
                break
        out[t] = best


@dataclass(frozen=True)
class GammaMap:
    """The smallest stable gamma (N) per target: ``gamma_min`` (T,), NaN where none in the range.

    Attributes
    ----------
    controller : str
        The kind whose feed-forward was mapped.
    gamma_range : (float, float)
        The range of gamma scanned, N.
    centres : (N,) array
        The grid's cell centres along x and along y, m.
    xd : (T, 2) array
        The targets in the reachable annulus, m.
    cells : (T, 2) int array
        Each target's cell (column, row) in the N x N grid.
    gamma_min : (T,) array
        The smallest gamma in the range at which the target's own equilibrium
        is stable, N; NaN where none is.
    reach : (float, float)
        Inner and outer radii of the annulus of targets, m.
    """

    controller: str
    gamma_range: tuple[float, float]
    centres: np.ndarray
    xd: np.ndarray
    cells: np.ndarray
    gamma_min: np.ndarray
    reach: tuple[float, float] = (0.0, 0.0)

    def image(self, values=None) -> np.ndarray:
        """``values`` (default ``gamma_min``) as an (N, N) image, NaN outside the annulus."""
        n = len(self.centres)
        img = np.full((n, n), np.nan)
        img[self.cells[:, 1], self.cells[:, 0]] = self.gamma_min if values is None else values
        return img

    def write_csv(self, path: str | Path) -> Path:
        """Columns ``xd_x, xd_y, gamma_min_N`` (empty: no gamma in the range is stable); returns ``path``."""
        lines = ["xd_x,xd_y,gamma_min_N"]
        for (x, y), g in zip(self.xd, self.gamma_min, strict=True):
            lines.append(f"{float(x)!r},{float(y)!r},{'' if math.isnan(g) else repr(float(g))}")
        write_text(path, "\n".join(lines) + "\n")
        return Path(path)

    def summary(self) -> str:
        """How many targets some gamma in the range makes stable, and the range of the smallest."""
        ok = ~np.isnan(self.gamma_min)
        lo, hi = self.gamma_range
        n = len(self.xd)
        line = f"gamma map: {int(ok.sum())} of {n} targets stable for a gamma in [{lo:g}, {hi:g}] N"
        if ok.any():
            line += f" (smallest {np.nanmin(self.gamma_min):.4g} to {np.nanmax(self.gamma_min):.4g} N)"
        return line

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON: the range, and per target its smallest stable gamma (None: none)."""
        return {
            "controller": self.controller,
            "gamma_range_N": list(self.gamma_range),
            "reach_m": list(self.reach),
            "targets": [
                {"xd_x": float(x), "xd_y": float(y), "gamma_min_N": _plain(float(g))}
                for (x, y), g in zip(self.xd, self.gamma_min, strict=True)
            ],
        }

    def save(self, folder: str | Path) -> Path:
        """Write ``gamma.csv`` and ``gamma.json`` (:meth:`to_dict`) into ``folder``; returns it."""
        return _save_map(folder, "gamma", self.write_csv, self.to_dict())

    def plot(self, *, targets=None, path: str | Path | None = None, title: str | None = None):
        """The smallest stable gamma per target (:func:`musculo.figures.field.plot_gamma`)."""
        from ..figures.field import plot_gamma

        return plot_gamma(self, reach=self.reach, targets=targets, path=path, title=title)


def gamma_map(
    scenario: Scenario | str,
    controller: str | ControllerConfig = "feedforward",
    *,
    grid: int = DEFAULT_GRID,
    gamma_range: tuple[float, float] = (50.0, 300.0),
    steps: int = 26,
    resolution: float = 0.5,
) -> GammaMap:
    """The smallest gamma in ``gamma_range`` (N) at which each target's own equilibrium is stable.

    The target's own equilibrium is the one Newton's method finds from
    theta_d (a far one the arm may fall to does not count). ``steps``
    values of gamma are scanned, then the first change to stable is
    bisected to ``resolution`` N; stability need not be monotonic in
    gamma, and a stable window narrower than the scan's step can be missed.

    Parameters
    ----------
    scenario : Scenario or str
        A scenario, a registered name or a TOML path (ideal muscles, gamma
        [1, ..., 1]).
    controller : str or ControllerConfig
        ``"feedforward"`` or ``"proposed"`` (its feed-forward part).
    grid : int
        N: cells per side of the grid of targets (at least 2).
    gamma_range : (float, float)
        lo, hi: the gammas scanned, N, 0 <= lo < hi.
    steps : int
        Values of gamma scanned evenly over the range.
    resolution : float
        Width the first change to stable is bisected to, N.

    Returns
    -------
    GammaMap
        The smallest stable gamma per target (N), NaN where none in the range.

    Raises
    ------
    ParameterError
        For a range that is not 0 <= lo < hi, ``grid`` below 2, or a
        controller without feed-forward.
    """
    lo, hi = (float(g) for g in gamma_range)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
        raise ParameterError(
            f"must be two numbers 0 <= lo < hi (N), got {show(list(gamma_range))}", field="gamma_range"
        )
    sc, ctrl = _resolve(scenario, controller)
    if sc.hill is not None or ctrl.internal_force is not None:
        what = "Hill-type muscles ([muscles.hill])" if sc.hill is not None else "controller.internal_force"
        raise ParameterError(
            f"the gamma map scans ideal tensions along gamma [1, ..., 1]; not with {what}",
            field="gamma_range",
        )
    centres, xd, cells = target_grid(sc, grid)
    ff = feedforward_part(ctrl)
    theta_d, _, u0, n_dir = _feedforward_parts(sc, xd, ctrl.gamma)
    out = np.empty(len(xd))
    _gamma_scan(
        sc.arm.packed(),
        sc.muscles.packed(),
        _settings(sc, ff),
        u0,
        n_dir,
        theta_d,
        np.linspace(lo, hi, steps),
        float(resolution),
        out,
    )
    return GammaMap(ctrl.kind, (lo, hi), centres, xd, cells, out, reach=tuple(sc.arm.reach))


# --------------------------------------------------------------------------
# basin
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class BasinMap:
    """Initial postures (at rest) from which the feed-forward alone comes to rest at theta_e.

    Attributes
    ----------
    theta1, theta2 : (N1,), (N2,) arrays
        Cell centres of the initial postures, rad.
    at_rest : (N2, N1) bool
        The run ends within ``tolerance_m`` of x_e, and stays there over its
        last second (both the final and the mean error of the last second).
    final_distance_m : (N2, N1) array
        |x(t_end) - x_e| in m (NaN for a diverged run).
    diverged : (N2, N1) bool
    equilibrium : the Equilibrium all runs are judged against.
    duration : s, per run; ``tolerance_m`` in m.
    """

    theta1: np.ndarray
    theta2: np.ndarray
    at_rest: np.ndarray
    final_distance_m: np.ndarray
    diverged: np.ndarray
    equilibrium: object
    duration: float
    tolerance_m: float

    @property
    def fraction(self) -> float:
        """Share of the initial postures in the basin."""
        return float(self.at_rest.mean())

    def summary(self) -> str:
        """The share of initial postures that come to rest at theta_e, and how many runs diverged."""
        return (
            f"basin: {100 * self.fraction:.1f} % of the {self.at_rest.size} initial postures come to rest "
            f"at theta_e within {self.tolerance_m:g} m in {self.duration:g} s; "
            f"{int(self.diverged.sum())} diverged"
        )

    def write_csv(self, path: str | Path) -> Path:
        """Write :meth:`csv` to ``path`` (as the other maps write theirs); returns ``path``."""
        write_text(path, self.csv())
        return Path(path)

    def csv(self) -> str:
        """Columns ``theta1_rad, theta2_rad, final_distance_m, at_rest, diverged``, one row per posture.

        Numbers as Python writes a float (``repr``), as in the other maps' files.
        """
        lines = ["theta1_rad,theta2_rad,final_distance_m,at_rest,diverged"]
        for i, t2 in enumerate(self.theta2):
            for j, t1 in enumerate(self.theta1):
                d = self.final_distance_m[i, j]
                lines.append(
                    f"{float(t1)!r},{float(t2)!r},{'' if np.isnan(d) else repr(float(d))},"
                    f"{bool(self.at_rest[i, j])},{bool(self.diverged[i, j])}"
                )
        return "\n".join(lines) + "\n"

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON: the grid, the verdicts and the equilibrium judged against."""
        eq = self.equilibrium
        return {
            "theta1_rad": [float(v) for v in self.theta1],
            "theta2_rad": [float(v) for v in self.theta2],
            "fraction": self.fraction,
            "at_rest": self.at_rest.tolist(),
            "diverged": self.diverged.tolist(),
            "final_distance_m": [[_plain(float(v)) for v in row] for row in self.final_distance_m],
            "duration_s": self.duration,
            "tolerance_m": self.tolerance_m,
            "equilibrium": eq.to_dict() if hasattr(eq, "to_dict") else None,
        }

    def save(self, folder: str | Path) -> Path:
        """Write ``basin.csv`` and ``basin.json`` (:meth:`to_dict`) into ``folder``; returns it."""
        return _save_map(folder, "basin", self.write_csv, self.to_dict())

    def plot(self, *, path: str | Path | None = None, title: str | None = None):
        """The basin over the initial postures (:func:`musculo.figures.field.plot_basin`)."""
        from ..figures.field import plot_basin

        return plot_basin(self, path=path, title=title)


def _basin_base(sc: Scenario, ff: ControllerConfig, xd, duration) -> Scenario:
    """The scenario of the basin's runs: reference point ``xd``, ``duration`` s, the feed-forward alone."""
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration >= 1.0):
        raise ParameterError(f"must be at least 1 s, got {duration!r}", field="duration")
    try:
        return dataclasses.replace(
            sc, task=Task(x0=sc.task.x0, xd=tuple(xd), duration=float(duration)), controllers=(ff,)
        )
    except MusculoError as exc:  # the run's length is this function's duration, not the scenario's
        raise (exc.at("duration") if exc.field == "task.duration" else exc) from None


def check_basin(
    scenario: Scenario | str,
    controller: str | ControllerConfig = "feedforward",
    *,
    grid: int = 40,
    duration: float = 5.0,
) -> None:
    """Refuse, at once, a basin :func:`basin_map` could not run: its grid, its runs' length.

    Cheap (no equilibrium, no run): for checking a command's input before its work starts.
    """
    check_grid(grid)
    sc, ctrl = _resolve(scenario, controller)
    ff = feedforward_part(ctrl)
    try:
        prepare(
            _basin_base(sc, ff, sc.task.xd, duration), ff, uf=np.zeros(len(sc.muscles)), theta0=(0.0, 1.0)
        )
    except MusculoError as exc:
        raise (exc.at("duration") if exc.field == "task.duration" else exc) from None


def basin_runs(
    scenario: Scenario | str,
    controller: str | ControllerConfig = "feedforward",
    *,
    grid: int = 40,
    duration: float = 5.0,
    plant: Plant | str = "builtin",
):
    """The prepared runs of :func:`basin_map` and its equilibrium, θ grid: (runs, eq, theta1, theta2).

    ``plant`` is one whose arm is the scenario's: the built-in arm, or the
    exported arm in MuJoCo.
    """
    plant = Plant.planar_of(plant)
    if plant.own_geometry:
        raise PlantError(
            f"the basin needs the feed-forward's equilibrium of the plant; that of the model "
            f"{plant.model!r} is not the scenario arm's: map the basin of the exported arm (no model)",
            field="model",
        )
    n = check_grid(grid)
    check_basin(scenario, controller, grid=n, duration=duration)
    sc, ctrl = _resolve(scenario, controller)
    eq = equilibrium(sc, ctrl)
    if not eq.found:
        raise ParameterError(
            f"the feed-forward holds the arm nowhere near x_d ({eq.reason}): no basin to map",
            field="basin",
        )
    ff = feedforward_part(ctrl)
    theta1 = -math.pi + (np.arange(n) + 0.5) * (2.0 * math.pi / n)
    theta2 = (np.arange(n) + 0.5) * (math.pi / n)
    # the runs' reference point is x_e: their final error is the distance from the equilibrium
    base = _basin_base(sc, ff, eq.x_e, duration)
    runs = [plant.prepare(base, ff, uf=eq.uf, theta0=(t1, t2)) for t2 in theta2 for t1 in theta1]
    return runs, eq, theta1, theta2


def basin_map(
    scenario: Scenario | str,
    controller: str | ControllerConfig = "feedforward",
    *,
    grid: int = 40,
    duration: float = 5.0,
    tolerance: float = 1e-3,
    workers: int | None = None,
    progress: Callable[[int, int], Any] | None = None,
    plant: Plant | str = "builtin",
) -> BasinMap:
    """Where the arm comes to rest from each initial posture of an N x N grid, feed-forward alone.

    Initial postures theta1 in (-pi, pi), theta2 in (0, pi) (cell centres),
    at rest; each run holds the u_f of the scenario's target for
    ``duration`` s through the batch kernel. A run is in the basin when it
    ends within ``tolerance`` m of x_e and its mean distance over the last
    second is below it too (it has come to rest there). ``progress(done,
    total)`` is called as the runs finish. ``plant`` as for
    :func:`musculo.simulate`: ``"mujoco"`` maps the basin of the
    scenario's arm exported to MuJoCo, one run per thread.

    Parameters
    ----------
    scenario : Scenario or str
        A scenario, a registered name or a TOML path.
    controller : str or ControllerConfig
        ``"feedforward"`` or ``"proposed"`` (its feed-forward part).
    grid : int
        N: initial postures per joint (N x N runs).
    duration : float
        Length of each run, s (at least 1).
    tolerance : float
        Distance from x_e within which a run has come to rest there, m.
    workers : int, optional
        Threads; default the cores numba uses.
    progress : callable, optional
        ``progress(done, total)`` as the runs finish.
    plant : Plant or {"builtin", "mujoco"}
        The built-in arm or the scenario's arm in MuJoCo (a user's model is
        refused: its equilibrium is not the scenario arm's).

    Returns
    -------
    BasinMap
        Per initial posture: at rest at x_e, the final distance from it (m),
        diverged; and the equilibrium x_e.

    Raises
    ------
    ParameterError
        For ``grid`` below 2, a controller without feed-forward, or a
        target whose feed-forward holds the arm nowhere near it.
    """
    runs, eq, theta1, theta2 = basin_runs(scenario, controller, grid=grid, duration=duration, plant=plant)
    rows = run_prepared(runs, workers=workers, progress=progress)
    n2, n1 = len(theta2), len(theta1)
    final = np.array([math.nan if r["final_error_m"] is None else r["final_error_m"] for r in rows])
    steady = np.array(
        [math.nan if r["steady_state_error_m"] is None else r["steady_state_error_m"] for r in rows]
    )
    diverged = np.array([bool(r["diverged"]) for r in rows])
    at_rest = (final < tolerance) & (steady < tolerance) & ~diverged
    return BasinMap(
        theta1=theta1,
        theta2=theta2,
        at_rest=at_rest.reshape(n2, n1),
        final_distance_m=final.reshape(n2, n1),
        diverged=diverged.reshape(n2, n1),
        equilibrium=eq,
        duration=float(duration),
        tolerance_m=float(tolerance),
    )
