"""The checks a user's MuJoCo model must pass to be driven as musculo's arm.

:class:`ModelChecks` holds them as methods of :class:`~musculo.mujoco.user_model.UserModel`,
which calls each once, when it loads a file; each failure is a
:class:`~musculo.PlantError` naming the model and what is wrong.
"""

from __future__ import annotations

import numpy as np

from ..config.hill import muscle_problem
from ..errors import PlantError

__all__ = ["ModelChecks"]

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

    Expects ``_mujoco``, ``model``, ``label`` and, after :meth:`_check_joints`,
    ``_aux`` (an MjData after ``mj_kinematics``) on the instance, and
    ``_force(i)``, the F0 of muscle actuator i in N. A muscle actuator's
    parameters pass the checks of a ``[muscles.hill]`` table
    (:func:`musculo.config.hill.muscle_problem`).
    """

    def _name(self, objtype: str, i: int) -> str:
        mj = self._mujoco
        name = mj.mj_id2name(self.model, getattr(mj.mjtObj, objtype), int(i))
        return name if name else f"#{int(i)}"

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
        for j in range(2):
            if np.any(np.abs(m.jnt_pos[j]) > 1e-12):
                raise PlantError(
                    f"joint {self._name('mjOBJ_JOINT', j)!r} is at "
                    f"{m.jnt_pos[j].tolist()} in the frame of body "
                    f"{self._name('mjOBJ_BODY', m.jnt_bodyid[j])!r}; each link body's origin must be "
                    "at its joint (estimate.com is measured from there along the body's x axis)",
                    field=self.label,
                )
        self.bodies = (b1, b2)

    def _check_axes(self):
        for j in range(2):
            axis = self._aux.xaxis[j]
            if abs(abs(axis[2]) - 1.0) > 1e-9:
                raise PlantError(
                    f"joint {self._name('mjOBJ_JOINT', j)!r} turns about "
                    f"{np.round(axis, 6).tolist()} in the world frame; musculo needs planar motion "
                    "in the x-y plane (hinge axes along z)",
                    field=self.label,
                )

    def _check_gravity(self, allow_horizontal: bool):
        g = np.asarray(self.model.opt.gravity, dtype=float)
        # the hinges turn about world z (checked before): gravity must lie in x-y
        if abs(g[2]) > 1e-9 * max(float(np.linalg.norm(g)), 1e-300) and not allow_horizontal:
            raise PlantError(
                f"gravity {g.tolist()} m/s^2 is not in the plane of the hinges (x-y): its {g[2]:g} m/s^2 "
                "along z does not act on the joints, so the arm would move as a (partly) horizontal arm; "
                'set <option gravity="0 -9.81 0"/>, or allow it (allow_horizontal=True, --allow-horizontal)',
                field=self.label,
            )

    def _find_site(self, end_site: str) -> int:
        mj = self._mujoco
        m = self.model
        site = mj.mj_name2id(m, mj.mjtObj.mjOBJ_SITE, end_site)
        if site < 0:
            names = [self._name("mjOBJ_SITE", i) for i in range(m.nsite)]
            raise PlantError(
                f"no site named {end_site!r} (end_site, --end-site); "
                f"its sites are: {', '.join(names) or 'none'}",
                field=self.label,
            )
        if int(m.body_weldid[m.site_bodyid[site]]) != self.bodies[1]:
            raise PlantError(
                f"site {end_site!r} is on body "
                f"{self._name('mjOBJ_BODY', m.site_bodyid[site])!r}, which does not turn with "
                f"the elbow joint {self._name('mjOBJ_JOINT', 1)!r}",
                field=self.label,
            )
        return int(site)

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
