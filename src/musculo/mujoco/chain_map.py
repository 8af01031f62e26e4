"""The feed-forward's field over two joints of a chain arm: :func:`chain_field_map` (SPEC sec. 13).

For each target posture of a grid over two chosen joints (the scenario's
target posture with those two replaced), :func:`~musculo.mujoco.chain_field.chain_field`
designs the feed-forward and finds where it rests with the true masses: the
map holds the smallest eigenvalue of its stiffness at the target (held
activations, N m/rad), the distance from the target to the rest posture's end
point (m), and whether it is stable there; a target the design refuses holds
NaN and its reason.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import MusculoError, ParameterError
from ..files import write_text
from .chain_field import chain_field
from .chain_geometry import ChainGeometry
from .chain_model import ChainModel
from .chain_run import held_at_start, postures

__all__ = ["MAX_MAP_GRID", "ChainFieldMap", "chain_field_map", "chain_target_map"]

#: The most targets per joint of a map.
MAX_MAP_GRID = 50


@dataclass(frozen=True, eq=False)
class ChainFieldMap:
    """The feed-forward over a grid of target postures of two joints.

    Attributes
    ----------
    scenario, model : str
    joints : (str, str)
        The two joints varied; ``a`` (grid,) and ``b`` (grid,) their target angles, rad. For a
        map over a plane of targets (``plane``), the two world axes and the end point's offsets
        from the scenario's target along them, m.
    lam_min : (grid, grid) N m/rad
        Smallest stiffness eigenvalue at each target (NaN where refused), row i for a[i].
    error_m : (grid, grid) m
        The rest posture's distance to the target (NaN where none).
    stable : (grid, grid) bool
    reasons : dict
        "i,j" -> why that target was refused or has no rest posture.
    """

    scenario: str
    model: str
    joints: tuple
    a: np.ndarray
    b: np.ndarray
    lam_min: np.ndarray
    error_m: np.ndarray
    stable: np.ndarray
    reasons: dict
    plane: bool = False

    def summary(self) -> str:
        """A few lines: how much of the grid the feed-forward holds, and its range of stiffness."""
        total = self.lam_min.size
        held = int(self.stable.sum())
        finite = self.lam_min[np.isfinite(self.lam_min)]
        over = "a plane of targets" if self.plane else "two joints' targets"
        lines = [
            f"{self.scenario} on {self.model}: the feed-forward over {over}, "
            f"{self.joints[0]} x {self.joints[1]}, {len(self.a)} x {len(self.b)} targets",
            f"  stable at {held} of {total}; refused at {len(self.reasons)}",
        ]
        if finite.size:
            lines.append(f"  smallest stiffness eigenvalue {finite.min():.4g} to {finite.max():.4g} N m/rad")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON (NaN as None), SI units."""

        def plain(v):
            return [[None if not math.isfinite(x) else float(x) for x in row] for row in v]

        return {
            "scenario": self.scenario,
            "model": self.model,
            "joints": list(self.joints),
            "a_rad": [float(x) for x in self.a],
            "b_rad": [float(x) for x in self.b],
            "lam_min_Nm_per_rad": plain(self.lam_min),
            "error_m": plain(self.error_m),
            "stable": self.stable.tolist(),
            "reasons": dict(self.reasons),
            "plane": self.plane,
        }

    def save(self, folder: str | Path) -> Path:
        """Write ``field_map.json`` into ``folder`` (created), atomically; the folder."""
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        write_text(out / "field_map.json", json.dumps(self.to_dict(), indent=2) + "\n")
        return out

    def plot(self, path: str | Path | None = None):
        """The smallest stiffness eigenvalue over the two joints' targets; a matplotlib Figure."""
        from ..figures.chain import plot_chain_field_map

        return plot_chain_field_map(self, path=path)


def _check_grid(grid) -> None:
    if isinstance(grid, bool) or not isinstance(grid, int) or not 2 <= grid <= MAX_MAP_GRID:
        raise ParameterError(f"expected a whole number from 2 to {MAX_MAP_GRID}, got {grid!r}", field="grid")


def chain_field_map(
    chain: ChainModel,
    scenario,
    *,
    joints: tuple[str, str],
    grid: int = 7,
    spans: tuple | None = None,
    progress=None,
) -> ChainFieldMap:
    """The feed-forward's field over ``grid`` x ``grid`` target angles of two joints.

    Parameters
    ----------
    chain : ChainModel
    scenario : ChainScenario
        Its target posture gives the other joints' angles.
    joints : (str, str)
        Two independent joints.
    grid : int
        Targets per joint, 2 to :data:`MAX_MAP_GRID`.
    spans : ((lo, hi), (lo, hi)), optional
        The two joints' target ranges, rad; default their joint ranges, each
        shrunk by 2 % at both ends.
    progress : callable, optional
        Called with (done, total) after each target.

    Returns
    -------
    ChainFieldMap

    Raises
    ------
    ParameterError
        A joint that is not independent, twice the same joint, a grid out of
        bounds, a span outside the joint's range or a joint without one.
    """
    _check_grid(grid)
    chain, scenario = held_at_start(chain, scenario)
    joints = tuple(joints)
    if len(joints) != 2 or joints[0] == joints[1]:
        raise ParameterError(f"expected two different joints, got {joints!r}", field="joints")
    for j in joints:
        if j not in chain.joints:
            raise ParameterError(
                f"{j!r} is not one of the independent joints ({', '.join(chain.joints)})", field="joints"
            )
    G = ChainGeometry(chain)
    idx = [chain.joints.index(j) for j in joints]
    axes = []
    for k, (i, j) in enumerate(zip(idx, joints, strict=True)):
        lo, hi = G.lower[i], G.upper[i]
        if spans is not None:
            a, b = (float(v) for v in spans[k])
            if not lo - 1e-12 <= a < b <= hi + 1e-12:
                raise ParameterError(
                    f"[{a}, {b}] is not inside {j!r}'s range [{lo:.4g}, {hi:.4g}]", field="spans"
                )
        elif not (math.isfinite(lo) and math.isfinite(hi)):
            raise ParameterError(f"{j!r} has no range: give its span", field="spans")
        else:
            pad = 0.02 * (hi - lo)
            a, b = lo + pad, hi - pad
        axes.append(np.linspace(a, b, grid))
    _, target = postures(G, scenario.task)

    def posture(a, b):
        zd = np.array(target)
        zd[idx[0]], zd[idx[1]] = a, b
        return zd

    return _map(chain, scenario, joints, axes[0], axes[1], posture, plane=False, progress=progress)


def _map(chain, scenario, names, a_values, b_values, posture, *, plane: bool, progress) -> ChainFieldMap:
    """The field at the target posture ``posture(a, b)`` of each grid point: the map's one loop.

    A posture that cannot be had, or a field the design refuses, leaves NaN there and its reason.
    """
    grid_a, grid_b = len(a_values), len(b_values)
    lam = np.full((grid_a, grid_b), np.nan)
    err = np.full((grid_a, grid_b), np.nan)
    stable = np.zeros((grid_a, grid_b), dtype=bool)
    reasons: dict[str, str] = {}
    total = grid_a * grid_b
    for i, a in enumerate(a_values):
        for j, b in enumerate(b_values):
            try:
                task = dataclasses.replace(scenario.task, theta_d=tuple(posture(a, b)), xd=None)
                f = chain_field(chain, dataclasses.replace(scenario, task=task))
            except MusculoError as exc:
                reasons[f"{i},{j}"] = exc.problem
            else:
                lam[i, j] = f.design.lam_min
                if f.found:
                    err[i, j] = f.error_m
                    stable[i, j] = f.stable
                else:
                    reasons[f"{i},{j}"] = f.reason
            if progress is not None:
                progress(i * grid_b + j + 1, total)
    return ChainFieldMap(
        scenario=scenario.name,
        model=Path(chain.path).name,
        joints=tuple(names),
        a=np.array(a_values),
        b=np.array(b_values),
        lam_min=lam,
        error_m=err,
        stable=stable,
        reasons=reasons,
        plane=plane,
    )


#: The world axes a plane of targets may span.
AXES = ("x", "y", "z")


def chain_target_map(
    chain: ChainModel,
    scenario,
    *,
    axes: tuple[str, str] = ("x", "z"),
    span: float = 0.05,
    grid: int = 5,
    progress=None,
) -> ChainFieldMap:
    """The feed-forward's field over a plane of end-point targets around the scenario's target.

    Each target is the scenario's end point moved by (a, b) along two world
    axes, a and b in [-span, span]; its posture is the one inside the joint
    ranges closest to the scenario's target posture that reaches it (inverse
    kinematics), then designed and rested as by
    :func:`~musculo.mujoco.chain_field.chain_field`. A target no posture
    reaches is refused there, with its reason.

    Parameters
    ----------
    chain : ChainModel
    scenario : ChainScenario
    axes : (str, str)
        Two of "x", "y", "z".
    span : float
        Half the side of the plane, m, in (0, 1].
    grid : int
        Targets per axis, 2 to :data:`MAX_MAP_GRID`.
    progress : callable, optional
        Called with (done, total) after each target.

    Returns
    -------
    ChainFieldMap
        With ``plane`` True: ``joints`` the axes, ``a`` and ``b`` the offsets (m).

    Raises
    ------
    ParameterError
        Axes that are not two different world axes, a span or grid out of bounds.
    """
    _check_grid(grid)
    axes = tuple(axes)
    if len(axes) != 2 or axes[0] == axes[1] or any(a not in AXES for a in axes):
        raise ParameterError(f"expected two different axes of x, y, z, got {axes!r}", field="axes")
    if isinstance(span, bool) or not isinstance(span, (int, float)) or not 0.0 < span <= 1.0:
        raise ParameterError(f"expected a half-side in (0, 1] m, got {span!r}", field="span")
    chain, scenario = held_at_start(chain, scenario)
    G = ChainGeometry(chain)
    _, target = postures(G, scenario.task)
    xd = G.end_point(target)
    offsets = np.linspace(-float(span), float(span), grid)
    k0, k1 = AXES.index(axes[0]), AXES.index(axes[1])

    def posture(a, b):
        point = xd.copy()
        point[k0] += a
        point[k1] += b
        return G.inverse_kinematics(point, target, name="task.xd")

    return _map(chain, scenario, axes, offsets, offsets, posture, plane=True, progress=progress)
