"""Any MuJoCo arm as musculo controls it: the chain of joints to the end point (SPEC sec. 13).

:class:`ChainModel` reads a model once and says what it found, in one line
("20 joints, 11 coupled, 9 independent; 7 move the end point"):

* the **chain**: the hinge and slide joints on the path from the world to
  the end-point site's body, in order from the world;
* **coupled** joints: those a MuJoCo joint equality ties to another joint
  (``joint1 = p(joint2)``, p the equality's polynomial); the rest are the
  **independent** coordinates z, and every joint position is q(z), with
  velocities qdot = T(z) zdot (T the (nv, n) coupling matrix);
* **held** joints (``hold``): fixed at an angle in a copy of the model made
  with MuJoCo's own model editing (``mujoco.MjSpec``): the joint is deleted
  and its body turned to that angle about the joint's anchor, so the body,
  its geoms, sites and muscles' path points stay where they were at that
  angle.

The controller's coordinates are all independent joints of the (held)
model, on the chain or not: the feed-forward must balance every one of
them. Joints off the chain do not move the end point (their columns of J
are zero); a joint off the chain whose muscles cannot balance it is named
when the feed-forward is made, with ``hold`` as the remedy.

Refused in one line naming the joint or muscle: a ball or free joint in the
chain (or off it and not held), a held joint coupled to a kept one, fewer
muscles than independent joints, an end-point site that does not exist.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PlantError
from .mjcf import require_mujoco
from .model_file import _is_muscle, _reason

__all__ = ["DEFAULT_END_SITES", "MAX_JOINTS", "ChainModel", "hold_joints", "read_chain_spec"]

#: The most independent joints a chain may have (bounds every array made from it).
MAX_JOINTS = 64
#: The word of ``hold`` for every joint off the path from the world to the end point.
OFF_CHAIN = "off-chain"
#: The end-point sites looked for, in order, when none is named.
DEFAULT_END_SITES = ("tip", "end_point", "IFtip")

_HINGE, _SLIDE = 3, 2


def read_chain_spec(path: str | Path, *, label: str | None = None):
    """The ``MjSpec`` of the MJCF file ``path``, and its compiled model.

    Parameters
    ----------
    path : str or Path
        The MJCF file.
    label : str, optional
        How messages name the model (default ``model 'PATH'``).

    Returns
    -------
    (mujoco.MjSpec, mujoco.MjModel)

    Raises
    ------
    PlantError
        The file is missing, or MuJoCo cannot read or compile it (MuJoCo's
        located message, on one line).
    """
    mujoco = require_mujoco()
    path = Path(path)
    label = label or f"model {str(path)!r}"
    if not path.is_file():
        raise PlantError("no such file", field=label)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        model = spec.compile()
    except ValueError as exc:
        raise PlantError(f"MuJoCo cannot load it: {_reason(exc)}", field=label) from None
    return spec, model


def _quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def _rotate(quat, v):
    w, x, y, z = quat
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return R @ np.asarray(v, dtype=float)


def hold_joints(spec, model, angles: dict[str, float]):
    """A copy of ``spec`` with each joint of ``angles`` fixed at its angle (rad, or m for a slide).

    The joint is deleted and its body's frame turned (moved, for a slide) to
    where the joint put it at that angle, about the joint's anchor; the
    joints of a body are folded in their order, so a held joint must come
    before every kept joint of its body. Keyframes (sized for the old
    joints) and actuators that drive a held joint directly are removed.

    Parameters
    ----------
    spec : mujoco.MjSpec
        The model's spec (not changed).
    model : mujoco.MjModel
        ``spec`` compiled.
    angles : dict
        Joint name to the angle it is held at.

    Returns
    -------
    (mujoco.MjSpec, mujoco.MjModel, list of str)
        The edited spec, it compiled, and notes of what was removed.

    Raises
    ------
    PlantError
        A joint named twice or unknown, a held joint after a kept one in its
        body, a held joint tied by an equality or a fixed tendon, or a copy
        whose body poses do not match the original's at the held angles.
    """
    mujoco = require_mujoco()
    spec = spec.copy()
    notes = []
    by_body: dict[int, list[int]] = {}
    for name, angle in angles.items():
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            raise PlantError(f"no joint {name!r} in the model", field="hold")
        if int(model.jnt_type[j]) == 0:
            raise PlantError(f"joint {name!r} is a free joint: it cannot be held", field="hold")
        if not math.isfinite(float(angle)):
            raise PlantError(f"the angle of joint {name!r} is {angle}", field="hold")
        by_body.setdefault(int(model.jnt_bodyid[j]), []).append(j)
    for e in range(model.neq):
        if int(model.eq_type[e]) != int(mujoco.mjtEq.mjEQ_JOINT):
            continue
        j1, j2 = int(model.eq_obj1id[e]), int(model.eq_obj2id[e])
        names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in (j1, j2) if j >= 0}
        held = names & set(angles)
        if held and names - set(angles):
            name = sorted(held)[0]
            other = sorted(names - set(angles))[0]
            raise PlantError(
                f"joint {name!r} is coupled to {other!r} by an equality: hold both or neither", field="hold"
            )
    for t in range(model.ntendon):
        for w in range(model.tendon_adr[t], model.tendon_adr[t] + model.tendon_num[t]):
            if int(model.wrap_type[w]) == int(mujoco.mjtWrap.mjWRAP_JOINT):
                name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(model.wrap_objid[w]))
                if name in angles:
                    raise PlantError(
                        f"joint {name!r} is part of a fixed tendon; it cannot be held", field="hold"
                    )
    for b, joints in by_body.items():
        first = int(model.body_jntadr[b])
        order = list(range(first, first + int(model.body_jntnum[b])))
        if sorted(joints) != order[: len(joints)]:
            kept = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in order if j not in joints]
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, max(joints))
            raise PlantError(
                f"joint {name!r} comes after {kept[0]!r} in its body: hold {kept[0]!r} too", field="hold"
            )
        pos = np.array(model.body_pos[b], dtype=float)
        quat = np.array(model.body_quat[b], dtype=float)
        for j in sorted(joints):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
            q = float(angles[name]) - float(model.qpos0[model.jnt_qposadr[j]])
            axis = np.array(model.jnt_axis[j], dtype=float)
            anchor = np.array(model.jnt_pos[j], dtype=float)
            if int(model.jnt_type[j]) == _HINGE:
                turn = np.concatenate([[math.cos(q / 2)], math.sin(q / 2) * axis])
                pos = pos + _rotate(quat, anchor - _rotate(turn, anchor))
                quat = _quat_mul(quat, turn)
            elif int(model.jnt_type[j]) == _SLIDE:
                pos = pos + _rotate(quat, q * axis)
            spec.delete(spec.joint(name))
        body = spec.bodies[b]
        body.pos = pos
        body.quat = quat / np.linalg.norm(quat)
        body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    for a in list(spec.actuators):
        if a.target in angles:
            notes.append(f"actuator {a.name!r} drove held joint {a.target!r}; removed")
            spec.delete(a)
    for key in list(spec.keys):
        spec.delete(key)
    try:
        out = spec.compile()
    except ValueError as exc:
        raise PlantError(f"MuJoCo cannot compile the held copy: {_reason(exc)}", field="hold") from None
    _check_held(mujoco, model, out, angles)
    return spec, out, notes


def _check_held(mujoco, model, held, angles) -> None:
    """The held copy's bodies are where the original's are with the held joints at their angles."""
    d0, d1 = mujoco.MjData(model), mujoco.MjData(held)
    d0.qpos[:] = model.qpos0
    for name, angle in angles.items():
        d0.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = angle
    d1.qpos[:] = held.qpos0
    mujoco.mj_kinematics(model, d0)
    mujoco.mj_kinematics(held, d1)
    for b in range(held.nbody):
        name = mujoco.mj_id2name(held, mujoco.mjtObj.mjOBJ_BODY, b)
        b0 = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) if name else -1
        if b0 < 0:
            continue
        if not np.allclose(d0.xpos[b0], d1.xpos[b], atol=1e-9) or not np.allclose(
            d0.xmat[b0], d1.xmat[b], atol=1e-9
        ):
            raise PlantError(f"the held copy moved body {name!r}: its frame cannot be held", field="hold")


def _name(mujoco, model, kind, i) -> str:
    return mujoco.mj_id2name(model, kind, i) or f"#{i}"


@dataclass(frozen=True, eq=False)
class ChainModel:
    """A MuJoCo arm of any chain of hinge and slide joints, read and checked once.

    Build it with :meth:`load`. It pickles (the compiled model goes with it).

    Attributes
    ----------
    path : str
        The MJCF file.
    model : mujoco.MjModel
        The model musculo runs: the file's, with the held joints fixed.
    end_site : str
        The end point's site.
    joints : tuple of str
        The independent joints, the controller's coordinates z, in the
        model's order (chain joints first, from the world).
    chain : tuple of str
        The joints (independent or coupled) on the path from the world to
        the end point's body, from the world.
    coupled : tuple of str
        Joints tied by a joint equality to another (not coordinates).
    held : dict
        Joint name to the angle (rad) it is held at.
    muscles : tuple of str
        The actuators, in the order of the tensions.
    is_muscle : tuple of bool
        Whether each actuator is a MuJoCo muscle (else an ideal tension
        source: a general actuator of fixed gain on a tendon).
    notes : tuple of str
        What was found or done, to be said once.
    """

    path: str
    model: Any
    end_site: str
    joints: tuple
    chain: tuple
    coupled: tuple
    held: dict
    muscles: tuple
    is_muscle: tuple
    notes: tuple = ()
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def load(
        cls,
        path: str | Path,
        end_site: str | None = None,
        *,
        hold: dict | tuple | list | str | None = None,
    ) -> ChainModel:
        """Read the model at ``path``, hold the joints of ``hold``, and check it.

        Parameters
        ----------
        path : str or Path
            The MJCF file.
        end_site : str, optional
            The end point's site; default the first of :data:`DEFAULT_END_SITES` the model has.
        hold : dict, sequence of str, or str, optional
            Joints to fix: a dict of name to angle (rad), or names (each held
            at the model's default angle; a string separates them by commas),
            where ``"off-chain"`` stands for every joint that is not on the
            path to the end point.

        Returns
        -------
        ChainModel

        Raises
        ------
        PlantError
            When the model cannot be driven (see the module's docstring).
        """
        mujoco = require_mujoco()
        spec, model = read_chain_spec(path)
        site = _end_site(mujoco, model, end_site)
        chain_ids = _path_joints(mujoco, model, site)
        angles = _hold_angles(mujoco, model, chain_ids, hold)
        notes = []
        if angles:
            spec, model, removed = hold_joints(spec, model, angles)
            notes += removed
            site = _end_site(mujoco, model, end_site)
            chain_ids = _path_joints(mujoco, model, site)
        for j in range(model.njnt):
            if int(model.jnt_type[j]) not in (_HINGE, _SLIDE):
                kind = "free" if int(model.jnt_type[j]) == 0 else "ball"
                name = _name(mujoco, model, mujoco.mjtObj.mjOBJ_JOINT, j)
                where = "in the chain to the end point" if j in chain_ids else "off the chain"
                raise PlantError(
                    f"joint {name!r} is a {kind} joint {where}: musculo drives hinge and slide joints"
                    + ("" if j in chain_ids else f"; hold it (hold={name!r})"),
                    field="model",
                )
        coupled = _coupled(mujoco, model)
        names = [_name(mujoco, model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
        independent = [j for j in range(model.njnt) if j not in coupled]
        independent.sort(key=lambda j: (j not in chain_ids, j))
        if not chain_ids:
            raise PlantError(f"no joint moves the end point {_name(mujoco, model, 6, site)!r}", field="model")
        if len(independent) > MAX_JOINTS:
            raise PlantError(f"{len(independent)} independent joints; at most {MAX_JOINTS}", field="model")
        muscles, flags = _actuators(mujoco, model)
        if len(muscles) < len(independent):
            raise PlantError(
                f"{len(muscles)} muscles for {len(independent)} independent joints "
                f"({', '.join(names[j] for j in independent)}): each needs a muscle of its own at least",
                field="model",
            )
        moving = [j for j in independent if j in chain_ids]
        notes.insert(
            0,
            f"{_count(model.njnt, 'joint')}, {len(coupled)} coupled, {len(independent)} independent; "
            f"{len(moving)} {'moves' if len(moving) == 1 else 'move'} the end point "
            f"{_name(mujoco, model, mujoco.mjtObj.mjOBJ_SITE, site)!r}"
            + (f"; held: {', '.join(angles)}" if angles else ""),
        )
        return cls(
            str(path),
            model,
            _name(mujoco, model, mujoco.mjtObj.mjOBJ_SITE, site),
            tuple(names[j] for j in independent),
            tuple(names[j] for j in chain_ids),
            tuple(names[j] for j in sorted(coupled)),
            dict(angles),
            tuple(muscles),
            tuple(flags),
            tuple(notes),
        )

    def __getstate__(self):
        return {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "_cache"}

    def __setstate__(self, state):
        for k, v in state.items():
            object.__setattr__(self, k, v)
        object.__setattr__(self, "_cache", {})

    @property
    def n(self) -> int:
        """The number of independent joints (the controller's coordinates)."""
        return len(self.joints)

    @property
    def m(self) -> int:
        """The number of muscles."""
        return len(self.muscles)

    def summary(self) -> str:
        """One line: the model's joints, couplings and muscles."""
        return f"{Path(self.path).name}: {self.notes[0]}; {self.m} muscles"


def _count(n: int, what: str) -> str:
    return f"{n} {what}" if n == 1 else f"{n} {what}s"


def _end_site(mujoco, model, end_site) -> int:
    if end_site is not None:
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, str(end_site))
        if site < 0:
            raise PlantError(f"no site {end_site!r} in the model", field="end_site")
        return site
    for name in DEFAULT_END_SITES:
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
        if site >= 0:
            return site
    moving = [
        _name(mujoco, model, mujoco.mjtObj.mjOBJ_SITE, s)
        for s in range(model.nsite)
        if int(model.body_jntnum[model.site_bodyid[s]]) > 0 or _moves(model, int(model.site_bodyid[s]))
    ]
    shown = ", ".join(moving[-8:]) if moving else "none"
    raise PlantError(
        f"the model has none of the sites {', '.join(DEFAULT_END_SITES)}: name the end point's site "
        f"(--end-site; sites on moving bodies, last: {shown})",
        field="end_site",
    )


def _moves(model, body: int) -> bool:
    """Whether a joint turns ``body`` (one on it or on a body between it and the world)."""
    while body > 0:
        if int(model.body_jntnum[body]) > 0:
            return True
        body = int(model.body_parentid[body])
    return False


def _path_joints(mujoco, model, site: int) -> list[int]:
    """The joints of the bodies from the world to ``site``'s body, from the world."""
    bodies = []
    b = int(model.site_bodyid[site])
    while b > 0:
        bodies.append(b)
        b = int(model.body_parentid[b])
    out = []
    for b in reversed(bodies):
        first = int(model.body_jntadr[b])
        out += list(range(first, first + int(model.body_jntnum[b]))) if first >= 0 else []
    return out


def _hold_angles(mujoco, model, chain_ids, hold) -> dict[str, float]:
    if hold is None:
        return {}
    if isinstance(hold, str):
        hold = [h.strip() for h in hold.split(",") if h.strip()]
    if not isinstance(hold, dict) and OFF_CHAIN in hold:  # every joint off the path, and those named
        off = [
            _name(mujoco, model, mujoco.mjtObj.mjOBJ_JOINT, j)
            for j in range(model.njnt)
            if j not in chain_ids and int(model.jnt_type[j]) in (_HINGE, _SLIDE)
        ]
        hold = off + [h for h in hold if h != OFF_CHAIN and h not in off]
    if isinstance(hold, dict):
        items = list(hold.items())
    else:
        items = []
        for name in hold:
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, str(name))
            if j < 0:
                raise PlantError(f"no joint {name!r} in the model", field="hold")
            items.append((str(name), float(model.qpos0[model.jnt_qposadr[j]])))
    out: dict[str, float] = {}
    for name, angle in items:
        if name in out:
            raise PlantError(f"joint {name!r} is held twice", field="hold")
        try:
            out[str(name)] = float(angle)
        except (TypeError, ValueError):
            raise PlantError(
                f"the angle of joint {name!r} must be a number, not {angle!r}", field="hold"
            ) from None
    return out


def _coupled(mujoco, model) -> dict[int, int]:
    """Joint -> the joint an active joint equality ties it to (-1: to a constant)."""
    out = {}
    for e in range(model.neq):
        if int(model.eq_type[e]) != int(mujoco.mjtEq.mjEQ_JOINT) or not model.eq_active0[e]:
            continue
        j1, j2 = int(model.eq_obj1id[e]), int(model.eq_obj2id[e])
        if j1 in out:
            raise PlantError(
                f"joint {_name(mujoco, model, mujoco.mjtObj.mjOBJ_JOINT, j1)!r} is tied by two equalities",
                field="model",
            )
        out[j1] = j2
    for j1, j2 in out.items():
        if j2 in out:
            raise PlantError(
                f"joint {_name(mujoco, model, mujoco.mjtObj.mjOBJ_JOINT, j1)!r} is tied to "
                f"{_name(mujoco, model, mujoco.mjtObj.mjOBJ_JOINT, j2)!r}, itself tied to another",
                field="model",
            )
    return out


def _actuators(mujoco, model) -> tuple[list[str], list[bool]]:
    names, flags = [], []
    for i in range(model.nu):
        name = _name(mujoco, model, mujoco.mjtObj.mjOBJ_ACTUATOR, i)
        if int(model.actuator_trntype[i]) != int(mujoco.mjtTrn.mjTRN_TENDON):
            raise PlantError(
                f"actuator {name!r} does not pull on a tendon: musculo's muscles are tendon actuators",
                field="model",
            )
        muscle = _is_muscle(mujoco, model, i)
        if not muscle and (
            int(model.actuator_gaintype[i]) != int(mujoco.mjtGain.mjGAIN_FIXED)
            or int(model.actuator_biastype[i]) != int(mujoco.mjtBias.mjBIAS_NONE)
            or model.actuator_gainprm[i, 0] == 0.0
        ):
            raise PlantError(
                f"actuator {name!r} is neither a MuJoCo muscle nor a tension source of fixed gain",
                field="model",
            )
        names.append(name)
        flags.append(bool(muscle))
    return names, flags
