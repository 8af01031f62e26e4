"""Reading a user's MJCF file as MuJoCo compiles it, and what musculo adds to it.

:func:`read_model` compiles the file through MuJoCo's model editor
(``MjSpec``), so that two things a published model may need happen before
the model exists:

* when MuJoCo's own length-range computation for muscle actuators fails (it
  simulates each muscle pulling, and does not converge on some wrapping
  tendons, e.g. MuJoCo's ``model/tendon_arm/arm26.xml`` under MuJoCo 4),
  the file is compiled without it and each such muscle's range is the
  minimum and maximum of its tendon's length over a sweep of the joint
  ranges (:func:`sweep_length_ranges`); a note says so;
* an end point given as an offset in the frame of the distal body (the body
  the second hinge turns) becomes a site, :data:`OFFSET_SITE`, on that body.

Nothing else of the file changes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import PlantError
from .mjcf import require_mujoco

__all__ = ["LENGTH_RANGE_GRID", "OFFSET_SITE", "read_model", "sweep_length_ranges"]

#: Name of the site musculo adds for ``end_offset``.
OFFSET_SITE = "musculo_end"
#: Postures per joint of the sweep that computes a length range MuJoCo could not (ends included).
LENGTH_RANGE_GRID = 61


def _reason(exc: Exception) -> str:
    return " ".join(str(exc).split())  # MuJoCo's message spans lines: keep all of it, on one


def joint_span(model, j: int) -> tuple[float, float]:
    """The range of hinge ``j`` (rad): its limits when it is limited, else [-pi, pi]."""
    if model.jnt_limited[j]:
        lo, hi = (float(v) for v in model.jnt_range[j])
        return lo, hi
    return -math.pi, math.pi


def sweep_length_ranges(mujoco, model, actuators, n: int = LENGTH_RANGE_GRID) -> np.ndarray:
    """(k, 2) min and max length (m) of each actuator's tendon over the joint ranges.

    Each joint spans its range (limited) or [-pi, pi]. The lengths are
    MuJoCo's (``mj_kinematics``, ``mj_tendon``) on an n x n grid, end points
    included; each extreme is then refined around its grid point by three
    finer 11 x 11 grids (each spanning two cells of the one before), so an
    extreme inside the ranges (a wrapping tendon's length need not be
    monotonic) is found to about 1e-4 of a cell.
    """
    data = mujoco.MjData(model)
    tendons = [int(model.actuator_trnid[i, 0]) for i in actuators]
    spans = [joint_span(model, j) for j in range(2)]

    def lengths(a, b):
        data.qpos[:2] = (a, b)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_tendon(model, data)
        return data.ten_length[tendons].copy()

    grids = [np.linspace(lo, hi, n) for lo, hi in spans]
    table = np.array([[lengths(a, b) for b in grids[1]] for a in grids[0]])  # (n, n, k)
    out = np.empty((len(tendons), 2))
    cell = [(hi - lo) / (n - 1) for lo, hi in spans]
    for k in range(len(tendons)):
        for side, pick in ((0, np.argmin), (1, np.argmax)):
            i, j = np.unravel_index(pick(table[:, :, k]), table.shape[:2])
            centre, width = [grids[0][i], grids[1][j]], list(cell)
            best = table[i, j, k]
            for _ in range(3):
                axes = [
                    np.clip(np.linspace(c - w, c + w, 11), lo, hi)
                    for c, w, (lo, hi) in zip(centre, width, spans, strict=True)
                ]
                for a in axes[0]:
                    for b in axes[1]:
                        v = lengths(a, b)[k]
                        if (v < best) if side == 0 else (v > best):
                            best, centre = v, [a, b]
                width = [w / 5.0 for w in width]
            out[k, side] = best
    return out


def _is_muscle(mujoco, model, i: int) -> bool:
    return (
        int(model.actuator_dyntype[i]) == int(mujoco.mjtDyn.mjDYN_MUSCLE)
        and int(model.actuator_gaintype[i]) == int(mujoco.mjtGain.mjGAIN_MUSCLE)
        and int(model.actuator_biastype[i]) == int(mujoco.mjtBias.mjBIAS_MUSCLE)
    )


def read_model(path: str | Path, *, end_offset=None, label: str | None = None):
    """The compiled model of the MJCF file ``path``, and the notes of what was done to it.

    Parameters
    ----------
    path : the MJCF file.
    end_offset : (3,) floats, optional
        A point (m) in the frame of the body the second hinge turns, made the
        site :data:`OFFSET_SITE`.
    label : how messages name the model (default ``model 'PATH'``).

    Returns
    -------
    (mujoco.MjModel, list of str)

    Raises
    ------
    PlantError
        When the file is missing or MuJoCo cannot read or compile it (its
        message kept whole, on one line), or when ``end_offset`` cannot be
        placed (fewer than two joints: the model's checks say why later).
    """
    mujoco = require_mujoco()
    path = Path(path)
    label = label or f"model {str(path)!r}"
    if not path.is_file():
        raise PlantError("no such file", field=label)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        raise PlantError(f"MuJoCo cannot load it: {_reason(exc)}", field=label) from None
    notes = []
    failed = None
    try:
        model = spec.compile()
    except ValueError as exc:
        if "lengthrange" not in str(exc).lower():
            raise PlantError(f"MuJoCo cannot load it: {_reason(exc)}", field=label) from None
        failed = _reason(exc)
        spec.compiler.LRopt.mode = mujoco.mjtLRMode.mjLRMODE_NONE
        try:
            model = spec.compile()
        except ValueError as exc2:
            raise PlantError(f"MuJoCo cannot load it: {_reason(exc2)}", field=label) from None
    if end_offset is not None and model.njnt >= 2:
        body = int(model.jnt_bodyid[1])
        spec.bodies[body].add_site(name=OFFSET_SITE, pos=[float(v) for v in end_offset])
        model = spec.compile()
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, OFFSET_SITE)
        if site < 0 or int(model.site_bodyid[site]) != body:  # pragma: no cover - MjSpec's body order
            raise PlantError("could not place the end-point offset on the distal body", field="end_offset")
    if failed is not None:
        muscles = [
            i
            for i in range(model.nu)
            if _is_muscle(mujoco, model, i)
            and not model.actuator_lengthrange[i, 0] < model.actuator_lengthrange[i, 1]
        ]
        if muscles and model.njnt == 2:
            model.actuator_lengthrange[muscles] = sweep_length_ranges(mujoco, model, muscles)
            names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) or f"#{i}" for i in muscles]
            notes.append(
                f"MuJoCo's length-range computation failed ({failed}); the length ranges of "
                f"{', '.join(names)} are the min and max of their tendons' lengths over a "
                f"{LENGTH_RANGE_GRID} x {LENGTH_RANGE_GRID} sweep of the joint ranges"
            )
    return model, notes
