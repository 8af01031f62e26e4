"""The checks a user's MuJoCo model must pass to be driven as musculo's arm.

:class:`ModelChecks` holds them as methods of :class:`~musculo.mujoco.user_model.UserModel`,
which calls each once, when it loads a file; each failure is a
:class:`~musculo.PlantError` naming the model and what is wrong. What a
check finds but accepts (a tilted elbow, gravity partly out of the plane, a
task frame other than the world's x-y) is kept as a note or a warning in
``messages`` for the caller to say.
"""

from __future__ import annotations

import math

import numpy as np

from ..config.bounds import AXIS_TOLERANCE
from ..config.hill_params import muscle_problem
from ..errors import PlantError, SetupNote, SetupWarning

__all__ = ["DEFAULT_AXIS_TOLERANCE", "END_SITES", "GRAVITY_OUT_OF_PLANE", "ModelChecks"]

#: Largest angle (deg) between the two hinge axes of a chain musculo treats as planar.
DEFAULT_AXIS_TOLERANCE = AXIS_TOLERANCE
#: The end-point sites looked for when none is named, in order.
END_SITES = ("tip", "end_point")
#: Share of gravity out of the plane of motion above which a model is warned about.
GRAVITY_OUT_OF_PLANE = 0.01


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _vec(v, digits: int = 4) -> list[float]:
    return [float(x) + 0.0 for x in np.round(v, digits)]


#: Where MJCF keeps each parameter of a muscle actuator (SPEC sec. 4b).
_MJCF = {
    "force": "gainprm[2], or scale / acc0 when negative",
    "lengthrange": "lengthrange",
    "range": "gainprm[0:2]",
    "lmin": "gainprm[4]",
    "lmax": "gainprm[5]",
    "vmax": "gainprm[6]",
    "fpmax": "gainprm[7]",
    "fvmax": "gainprm[8]",
    "timeconst": "dynprm[0:2]",
}


class ModelChecks:
    """What a planar two-link MuJoCo arm must satisfy (see :class:`UserModel`).

    Expects ``_mujoco``, ``model``, ``label`` and ``messages`` (a list) and,
    after :meth:`_check_joints`, ``_aux`` (an MjData after ``mj_kinematics``
    at qpos0) on the instance, and ``_force(i)``, the F0 of muscle actuator i
    in N. A muscle actuator's parameters pass the checks of a
    ``[muscles.hill]`` table (:func:`musculo.config.hill_params.muscle_problem`).
    """

    def _name(self, objtype: str, i: int) -> str:
        mj = self._mujoco
        name = mj.mj_id2name(self.model, getattr(mj.mjtObj, objtype), int(i))
        return name if name else f"#{int(i)}"

    def _note(self, text: str, field: str | None = None) -> None:
        self.messages.append(SetupNote(text, field=field or self.label))

    def _warn(self, text: str, field: str | None = None) -> None:
        self.messages.append(SetupWarning(text, field=field or self.label))

    def _check_joints(self):
        mj = self._mujoco
        m = self.model
        hinge = int(mj.mjtJoint.mjJNT_HINGE)
        kinds = {int(v): k.removeprefix("mjJNT_").lower() for k, v in mj.mjtJoint.__members__.items()}
        found = [f"{self._name('mjOBJ_JOINT', j)} ({kinds[int(m.jnt_type[j])]})" for j in range(m.njnt)]
        if m.njnt != 2 or any(int(t) != hinge for t in m.jnt_type):
            raise PlantError(
                f"expected exactly 2 hinge joints (shoulder, elbow), "
                f"found {m.njnt}: {', '.join(found) or 'none'}",
                field=self.label,
            )
        b1, b2 = (int(b) for b in m.jnt_bodyid)
        chain = b2
        while chain not in (0, b1):
            chain = int(m.body_parentid[chain])
        if chain != b1:
            raise PlantError(
                f"joint {self._name('mjOBJ_JOINT', 1)!r} is not on a body below "
                f"joint {self._name('mjOBJ_JOINT', 0)!r}; the two hinges must form a chain",
                field=self.label,
            )
        self.bodies = (b1, b2)
        self.joint_names = (self._name("mjOBJ_JOINT", 0), self._name("mjOBJ_JOINT", 1))

    def _check_axes(self, tolerance_deg: float):
        """The hinges parallel within ``tolerance_deg``; returns the elbow's tilt (deg)."""
        shoulder, elbow = (_unit(self._aux.xaxis[j]) for j in range(2))
        tilt = math.degrees(math.acos(min(1.0, abs(float(shoulder @ elbow)))))
        if tilt > tolerance_deg:
            raise PlantError(
                f"joint {self.joint_names[1]!r} turns about {_vec(elbow)} and joint "
                f"{self.joint_names[0]!r} about {_vec(shoulder)} in the world frame, {tilt:.3g} deg apart; "
                f"musculo drives a planar chain, hinges parallel within {tolerance_deg:g} deg "
                "(axis_tolerance, --axis-tolerance)",
                field=self.label,
            )
        if tilt > 1e-7:
            self._note(
                f"the elbow axis is {tilt:.3g} deg off the shoulder axis; musculo works in the plane "
                "normal to the shoulder axis, with the end point and its Jacobian projected onto it"
            )
        return tilt

    def _task_frame(self, allow_horizontal: bool):
        """The task frame: origin at the shoulder joint, in the plane normal to its axis.

        Returns (origin (3,), basis (2, 3)): rows e_x, e_y with e_x x e_y the
        shoulder axis, e_y against gravity's in-plane part (or, for an arm
        without gravity in its plane, e_x along the world x axis's in-plane part).
        """
        normal = _unit(self._aux.xaxis[0])
        origin = self._aux.xanchor[0].copy()
        g = np.asarray(self.model.opt.gravity, dtype=float)
        g_norm = float(np.linalg.norm(g))
        along = float(g @ normal)
        g_in = g - along * normal
        horizontal = g_norm == 0.0 or float(np.linalg.norm(g_in)) < GRAVITY_OUT_OF_PLANE * g_norm
        if horizontal and g_norm > 0.0 and not allow_horizontal:
            raise PlantError(
                f"gravity {g.tolist()} m/s^2 is not in the plane of the hinges (normal {_vec(normal)}): "
                "it does not act on the joints, so the arm would move as a horizontal arm; "
                'set e.g. <option gravity="0 -9.81 0"/> for hinges along z, or allow it '
                "(allow_horizontal=True, --allow-horizontal)",
                field=self.label,
            )
        if horizontal and g_norm > 0.0:
            self._note(
                f"gravity {g.tolist()} m/s^2 is along the shoulder axis {_vec(normal)}: a horizontal arm "
                "(allow_horizontal): gravity does not act on the joints, so g_hat and the holding are 0"
            )
        if horizontal:
            ref = np.eye(3)[0] if abs(normal[0]) < 0.9 else np.eye(3)[1]
            e_x = _unit(ref - (ref @ normal) * normal)
            e_y = np.cross(normal, e_x)
        else:
            e_y = -g_in / np.linalg.norm(g_in)
            e_x = np.cross(e_y, normal)
            share = abs(along) / g_norm
            if share > GRAVITY_OUT_OF_PLANE:
                self._warn(
                    f"{100 * share:.3g} % of gravity {g.tolist()} m/s^2 lies out of the plane of motion "
                    f"(normal {_vec(normal)}); MuJoCo applies all of it, the task frame's y axis is its "
                    "in-plane part"
                )
        basis = np.array([e_x, e_y])
        if np.abs(origin).max() > 1e-12 or np.abs(basis - np.eye(3)[:2]).max() > 1e-12:
            self._note(
                f"task frame: origin at the shoulder joint {_vec(origin)} m, x along {_vec(e_x)}, "
                f"y along {_vec(e_y)} (world); task.x0 and task.xd are in this frame (m)"
            )
        return origin, basis

    def _find_site(self, end_site: str | None, has_offset: bool) -> tuple[int, str]:
        """The end-point site: ``end_site``, else the first of :data:`END_SITES` there is."""
        mj = self._mujoco
        m = self.model
        names = [self._name("mjOBJ_SITE", i) for i in range(m.nsite)]
        distal = [n for i, n in enumerate(names) if int(m.body_weldid[m.site_bodyid[i]]) == self.bodies[1]]
        if end_site is None:
            for name in END_SITES:
                if mj.mj_name2id(m, mj.mjtObj.mjOBJ_SITE, name) >= 0:
                    end_site = name
                    break
            else:
                raise PlantError(
                    f"has no site named {' or '.join(repr(n) for n in END_SITES)} for the end point; name "
                    f"one (end_site, --end-site) of the sites that turn with joint {self.joint_names[1]!r}: "
                    f"{', '.join(distal) or 'none'}, or give a point in that body's frame "
                    "(end_offset, --end-offset X,Y,Z)",
                    field=self.label,
                )
        site = mj.mj_name2id(m, mj.mjtObj.mjOBJ_SITE, end_site)
        if site < 0:
            raise PlantError(
                f"no site named {end_site!r} (end_site, --end-site); "
                f"its sites are: {', '.join(names) or 'none'}",
                field=self.label,
            )
        if int(m.body_weldid[m.site_bodyid[site]]) != self.bodies[1]:
            raise PlantError(
                f"site {end_site!r} is on body "
                f"{self._name('mjOBJ_BODY', m.site_bodyid[site])!r}, which does not turn with "
                f"the elbow joint {self.joint_names[1]!r}",
                field=self.label,
            )
        return int(site), end_site

    def _is_muscle(self, i: int) -> bool:
        mj = self._mujoco
        m = self.model
        return (
            int(m.actuator_dyntype[i]) == int(mj.mjtDyn.mjDYN_MUSCLE)
            and int(m.actuator_gaintype[i]) == int(mj.mjtGain.mjGAIN_MUSCLE)
            and int(m.actuator_biastype[i]) == int(mj.mjtBias.mjBIAS_MUSCLE)
        )

    def _check_muscles(self):
        """Muscle actuators on tendons (SPEC sec. 4b): read their parameters; False if none."""
        mj = self._mujoco
        m = self.model
        muscles = [self._is_muscle(i) for i in range(m.nu)]
        if not any(muscles):
            return False
        if not all(muscles):
            raise PlantError(
                "mixes muscle and other actuators; musculo drives either motors (ideal muscles) "
                "or MuJoCo muscles (dyntype, gaintype and biastype muscle) on every tendon",
                field=self.label,
            )
        for i in range(m.nu):
            name = self._name("mjOBJ_ACTUATOR", i)
            if int(m.actuator_trntype[i]) != int(mj.mjtTrn.mjTRN_TENDON) or m.actuator_gear[i, 0] != 1.0:
                raise PlantError(
                    f"muscle actuator {name!r} must act on a tendon with gear 1 (its length is the tendon's)",
                    field=self.label,
                )
            if m.actuator_forcelimited[i] or m.actuator_actearly[i]:
                raise PlantError(
                    f"muscle actuator {name!r} limits its force or sets actearly; musculo reads the "
                    "tension as gain * act + bias with the current activation",
                    field=self.label,
                )
            g = [float(x) for x in m.actuator_gainprm[i]]
            values = {
                "force": self._force(i),
                "lengthrange": tuple(float(x) for x in m.actuator_lengthrange[i]),
                "range": (g[0], g[1]),
                **dict(zip(("lmin", "lmax", "vmax", "fpmax", "fvmax"), g[4:9], strict=True)),
                "timeconst": tuple(float(x) for x in m.actuator_dynprm[i, :2]),
            }
            # the checks of a [muscles.hill] table, against the step MuJoCo integrates the activations with
            found = muscle_problem(step=float(m.opt.timestep), **values)
            if found:
                key, problem = found
                raise PlantError(
                    f"muscle actuator {name!r}: {key} ({_MJCF[key]}) {problem}",
                    field=self.label,
                )
        return True

    def _check_actuators(self):
        mj = self._mujoco
        m = self.model
        tendons = []
        scale = []
        names = []
        if self._check_muscles():
            for i in range(m.nu):
                names.append(self._name("mjOBJ_ACTUATOR", i))
                tendons.append(int(m.actuator_trnid[i, 0]))
                scale.append(1.0)
            if len(tendons) < 3:
                raise PlantError(
                    f"{len(tendons)} muscle actuator(s); at least 3 muscles are needed to actuate 2 "
                    "joints with pull-only forces",
                    field=self.label,
                )
            self.muscle_names = tuple(names)
            return np.array(tendons), np.array(scale)
        for i in range(m.nu):
            name = self._name("mjOBJ_ACTUATOR", i)
            names.append(name)
            is_motor = (
                int(m.actuator_trntype[i]) == int(mj.mjtTrn.mjTRN_TENDON)
                and int(m.actuator_dyntype[i]) == int(mj.mjtDyn.mjDYN_NONE)
                and int(m.actuator_gaintype[i]) == int(mj.mjtGain.mjGAIN_FIXED)
                and int(m.actuator_biastype[i]) == int(mj.mjtBias.mjBIAS_NONE)
            )
            if not is_motor:
                raise PlantError(
                    f"actuator {name!r} is not a motor on a tendon; musculo drives "
                    "each muscle as <motor tendon=...> (no dynamics, fixed gain, no bias) or, "
                    "all of them, as MuJoCo muscles",
                    field=self.label,
                )
            if m.actuator_ctrllimited[i] or m.actuator_forcelimited[i]:
                raise PlantError(
                    f"actuator {name!r} limits its control or force; musculo applies "
                    "the controller's tensions unclipped (set ctrllimited and forcelimited to "
                    "false; use controller.alpha_max for a limit)",
                    field=self.label,
                )
            newton_per_ctrl = float(m.actuator_gear[i, 0] * m.actuator_gainprm[i, 0])
            if newton_per_ctrl == 0.0:
                raise PlantError(f"actuator {name!r} has zero gear or gain", field=self.label)
            tendons.append(int(m.actuator_trnid[i, 0]))
            scale.append(-1.0 / newton_per_ctrl)
        if len(tendons) < 3:
            raise PlantError(
                f"{len(tendons)} tendon actuator(s); at least 3 muscles (motors on "
                "tendons) are needed to actuate 2 joints with pull-only forces",
                field=self.label,
            )
        self.muscle_names = tuple(names)
        return np.array(tendons), np.array(scale)
