"""A user's planar MuJoCo arm: loaded, checked, and its geometry for the controller.

With a user model all geometry comes from MuJoCo, in the model's own plane
of motion (the task frame, :meth:`UserModel.geometry`): the end point and
its Jacobian from a site, projected onto the plane normal to the shoulder
axis with the shoulder joint as origin; W = -ten_J^T from the tendon
Jacobian; inverse kinematics inside the joint ranges; and g_hat from a copy
of the model whose link bodies carry the masses the controller believes.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np

from ..config.params import Estimate
from ..errors import GeometryError, PlantError
from .mjcf import prepare_model, require_mujoco
from .model_checks import DEFAULT_AXIS_TOLERANCE, ModelChecks
from .model_file import OFFSET_SITE, joint_span, read_model

__all__ = ["ELBOW_GRID", "UserModel", "written"]

#: Elbow angles on which the chain's reach r(theta2) is tabulated (ends included).
ELBOW_GRID = 721
#: Inverse kinematics is polished until the end point is this close to the target, m.
IK_TOLERANCE = 1e-13
#: Postures within this of a singular elbow (|x| at its extreme) are not reachable, rad.
SINGULAR_MARGIN = 1e-6

#: The end point must be at least this share of the upper link's length from the elbow's axis.
END_AXIS_SHARE = 1e-3
#: An end offset is at most this many times the upper link's length (shoulder to elbow joint) long.
END_OFFSET_REACH = 10.0


class UserModel(ModelChecks):
    """A user's planar MuJoCo arm, checked, with its geometry for the controller.

    What the model must be; each point is checked, with an error naming what
    is wrong:

    * exactly two hinge joints, the first (shoulder) on a body fixed to the
      world, the second (elbow) on a body below it, their axes parallel
      within ``axis_tolerance`` degrees. The arm moves in the plane normal to
      the shoulder axis, whichever way it points; task coordinates (``x0``,
      ``xd``, m) are in the task frame: origin at the shoulder joint, y
      against gravity's in-plane part, x completing a right-handed frame
      with the shoulder axis (so joint angles turn counter-clockwise in it).
      End point, Jacobian and gravity's direction are projected onto that
      plane; a tilted elbow is noted, gravity more than 1 % out of the plane
      is warned about, and gravity along the shoulder axis (a horizontal
      arm) is refused unless ``allow_horizontal``.
    * an end point on the elbow's body (or a body welded to it): the site
      ``end_site``, or a point ``end_offset`` (m) in the frame of the body
      the elbow turns, or by default a site named ``tip`` or ``end_point``.
    * at least three actuators, each a ``motor`` on a tendon (no actuator
      dynamics, fixed gain, no bias, no control or force limit: the
      controller's tensions are applied unclipped; use ``controller.alpha_max``
      for a limit). A tension alpha >= 0 (N) pulls: ``ctrl = -alpha / (gear
      gain)``.
    * or, all of them, MuJoCo muscles on tendons (dyntype, gaintype and
      biastype ``muscle``, gear 1, no force limit, no ``actearly``): Hill-type
      muscles (SPEC sec. 4b) whose F0, length ranges and curve parameters are
      the model's; the controller's inverse mapping evaluates MuJoCo's own
      ``mju_muscleGain`` and ``mju_muscleBias`` (:meth:`muscle_terms`), and
      MuJoCo integrates the activations. A length range MuJoCo cannot compute
      is swept over the joint ranges (:mod:`musculo.mujoco.model_file`).

    Joint ranges are the model's: inverse kinematics takes the branch inside
    them, and a start or target outside them is an error naming the joint.
    Contacts, joint limits, springs and the other physics of the model are
    kept as the file gives them (the feed-forward's static field includes
    the constraint forces that act at rest: :mod:`musculo.mujoco.model_forces`);
    its timestep and integrator are replaced by ``timestep`` and RK4 unless
    ``model_options``.

    Parameters
    ----------
    path : str or Path
        The MJCF file.
    end_site : str, optional
        Name of the end-point site; default ``tip``, else ``end_point``.
    timestep : float, optional
        When given (and not ``model_options``), the model is integrated by
        RK4 at this step (s), as the closed loop needs; otherwise the file's
        options stay.
    allow_horizontal : bool
        Run a model whose gravity does not act in its plane of motion.
    compiled : mujoco.MjModel, optional
        The model as :func:`~musculo.mujoco.model_file.read_model` made it
        from ``path`` (a copy is checked and used; nothing is read).
    axis_tolerance : float
        Largest angle between the hinge axes, deg.
    end_offset : (3,) floats, optional
        The end point in the frame of the elbow's body, m (not with ``end_site``).
    model_options : bool
        Keep the file's timestep and integrator.

    Attributes
    ----------
    messages : list of SetupNote or SetupWarning
        What loading found and accepted, for the caller to say once.
    origin, basis : (3,), (2, 3) arrays
        The task frame in world coordinates: x_task = basis (p - origin).
    ranges : tuple of two (lo, hi) or None
        The joints' ranges (rad), None for an unlimited joint.
    """

    def __init__(
        self,
        path: str | Path,
        end_site: str | None = None,
        timestep: float | None = None,
        *,
        allow_horizontal: bool = False,
        compiled=None,
        axis_tolerance: float = DEFAULT_AXIS_TOLERANCE,
        end_offset=None,
        model_options: bool = False,
    ):
        mujoco = require_mujoco()
        self._mujoco = mujoco
        path = Path(path)
        self.path = str(path)
        self.label = f"model {str(path)!r}"
        self.messages = []
        tolerance = _axis_tolerance(axis_tolerance)
        offset = _offset(end_offset, end_site)
        if compiled is not None:
            # a copy: the timestep below is set on the model itself
            model = copy.copy(compiled)
        else:
            model, notes = read_model(path, end_offset=offset, label=self.label)
            for text in notes:
                self._note(text)
        self.model = model
        self.file_options = (float(model.opt.timestep), int(model.opt.integrator))
        self.model_options = bool(model_options)
        if timestep is not None:
            if model_options:
                model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
            else:
                prepare_model(mujoco, model, timestep)
        self._check_joints()
        self._aux = mujoco.MjData(model)
        mujoco.mj_kinematics(model, self._aux)
        self.tilt_deg = self._check_axes(tolerance)
        self.origin, self.basis = self._task_frame(allow_horizontal)
        self.site, self.end_site = self._find_site(OFFSET_SITE if offset is not None else end_site, False)
        self._check_end(offset)
        self.tendons, self.ctrl_per_newton = self._check_actuators()
        self.n_muscles = len(self.tendons)
        self.is_hill = bool(self.n_muscles) and self._is_muscle(0)
        self.hill = self._hill_parameters() if self.is_hill else None
        self.ranges = tuple(
            tuple(float(v) for v in model.jnt_range[j]) if model.jnt_limited[j] else None for j in range(2)
        )
        self._jacp = np.zeros((3, model.nv))
        self._ten_J = np.zeros((model.ntendon, model.nv))
        self._elbow = self._elbow_curve()
        self._believed = {}

    def _check_end(self, offset) -> None:
        """Refuse an end point the task cannot use: one on the elbow's axis, or an offset far off the model.

        The end point, projected onto the plane of motion, must be at least
        :data:`END_AXIS_SHARE` of the upper link's length (the projected
        distance from the shoulder to the elbow axis) from the elbow axis:
        on it, turning the elbow does not move the end point, the task
        Jacobian loses rank everywhere and no target is reached. An
        ``end_offset`` is at most :data:`END_OFFSET_REACH` times the upper
        link's length (shoulder to elbow joint) long: a forearm, not a point
        far off the model.
        """
        m = self.model
        field = "end_offset" if offset is not None else "end_site"
        self._aux.qpos[:] = 0.0
        self._mujoco.mj_kinematics(m, self._aux)
        anchors = self._aux.xanchor
        elbow = self._planar(anchors[1])
        end = self._planar(self._aux.site_xpos[self.site])
        upper = float(np.hypot(*elbow))
        forearm = float(np.hypot(*(end - elbow)))
        if offset is not None:
            size = float(np.linalg.norm(anchors[1] - anchors[0]))
            length = float(np.linalg.norm(offset))
            if length > END_OFFSET_REACH * size:
                raise PlantError(
                    f"{list(offset)} m is {length:.4g} m from the elbow's body, more than "
                    f"{END_OFFSET_REACH:g} times the upper link of {self.label} "
                    f"({size:.4g} m, shoulder to elbow)",
                    field="end_offset",
                )
        if forearm <= END_AXIS_SHARE * max(upper, 1e-12):
            what = f"{list(offset)} m" if offset is not None else f"the site {self.end_site!r}"
            raise PlantError(
                f"{what} puts the end point {forearm:.3g} m from the elbow's axis (the upper link is "
                f"{upper:.4g} m): turning the elbow would not move it, and no target could be reached; "
                "give a point along the forearm",
                field=field,
            )

    # -- Hill-type muscles ---------------------------------------------------

    def _force(self, i: int) -> float:
        """F0 of muscle actuator i (N): gainprm[2], or MuJoCo's scale / acc0 when negative."""
        m = self.model
        force = float(m.actuator_gainprm[i, 2])
        if force < 0:
            force = float(m.actuator_gainprm[i, 3]) / max(1e-15, float(m.actuator_acc0[i]))
        return force

    def _hill_parameters(self) -> np.ndarray:
        """The model's muscle parameters, packed as :mod:`musculo.physics.hill` reads them."""
        from ..physics.hill import N_HILL, complete

        m = self.model
        out = np.empty((self.n_muscles, N_HILL))
        for i in range(self.n_muscles):
            g = m.actuator_gainprm[i]
            lo, hi = m.actuator_lengthrange[i]
            tau = m.actuator_dynprm[i, :2]
            out[i] = [self._force(i), lo, hi, g[0], g[1], g[4], g[5], g[6], g[7], g[8], *tau]
        return complete(out)

    def muscle_terms(self, theta, dtheta) -> tuple[np.ndarray, np.ndarray]:
        """(F0 FL FV, F0 FP) of each muscle (N) at ``theta``, ``dtheta``, by MuJoCo's functions.

        The negatives of ``mju_muscleGain`` and ``mju_muscleBias`` at the
        actuator's length (its tendon's) and velocity ten_J dtheta.
        """
        mj = self._mujoco
        m = self.model
        aux = self._aux
        self._pose(theta)
        mj.mj_tendon(m, aux)
        mj.mju_sparse2dense(self._ten_J, aux.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
        active = np.empty(self.n_muscles)
        passive = np.empty(self.n_muscles)
        w = np.asarray(dtheta, dtype=float)
        for i, t in enumerate(self.tendons):
            length = float(aux.ten_length[t])
            vel = float(self._ten_J[t] @ w)
            lr = m.actuator_lengthrange[i]
            acc0 = float(m.actuator_acc0[i])
            active[i] = -mj.mju_muscleGain(length, vel, lr, acc0, m.actuator_gainprm[i, :9])
            passive[i] = -mj.mju_muscleBias(length, lr, acc0, m.actuator_biasprm[i, :9])
        return active, passive

    # -- geometry in the task frame --------------------------------------------

    def _pose(self, theta):
        mj = self._mujoco
        self._aux.qpos[:] = theta
        mj.mj_kinematics(self.model, self._aux)
        mj.mj_comPos(self.model, self._aux)

    def _planar(self, point) -> np.ndarray:
        return self.basis @ (np.asarray(point, dtype=float) - self.origin)

    def _end(self, theta) -> np.ndarray:
        """The end point (m, task frame) at ``theta``."""
        self._aux.qpos[:] = theta
        self._mujoco.mj_kinematics(self.model, self._aux)
        return self._planar(self._aux.site_xpos[self.site])

    def end_point(self, theta) -> np.ndarray:
        """The end point at ``theta`` (rad), m, in the task frame."""
        return self._end(theta).copy()

    def geometry(self, theta, x, J, W):
        """End point ``x`` (m), Jacobian ``J`` (m/rad) and moment arms ``W`` (m) at ``theta``.

        ``x`` and ``J`` are in the task frame (projected onto the plane of
        motion); W = -(dq/dtheta)^T = -ten_J^T for the actuated tendons, in
        actuator order.
        """
        mj = self._mujoco
        m = self.model
        aux = self._aux
        self._pose(theta)
        mj.mj_tendon(m, aux)
        mj.mj_jacSite(m, aux, self._jacp, None, self.site)
        mj.mju_sparse2dense(self._ten_J, aux.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
        x[:] = self._planar(aux.site_xpos[self.site])
        J[:] = self.basis @ self._jacp
        W[:] = -self._ten_J[self.tendons].T

    def lengths(self, theta) -> np.ndarray:
        """The actuated tendons' lengths (m) at ``theta``."""
        self._pose(theta)
        self._mujoco.mj_tendon(self.model, self._aux)
        return self._aux.ten_length[self.tendons].copy()

    # -- reach and inverse kinematics -----------------------------------------

    def _elbow_curve(self):
        """Elbow angles over its range (rad) and the end point's distance from the shoulder there (m).

        Turning the shoulder rotates the projected end point about the origin
        (the plane is normal to the shoulder axis, which passes through the
        origin), so the distance depends on theta2 alone: the reachable set
        is the annulus between its extremes (a sector of it with a limited
        shoulder).
        """
        grid = np.linspace(*joint_span(self.model, 1), ELBOW_GRID)
        radius = np.array([float(np.hypot(*self._end((0.0, t2)))) for t2 in grid])
        return grid, radius

    def _radius(self, t2: float) -> float:
        return float(np.hypot(*self._end((0.0, t2))))

    @property
    def reach(self) -> tuple[float, float]:
        """The smallest and largest distance of the end point from the shoulder joint, m."""
        r = self._elbow[1]
        return float(r.min()), float(r.max())

    def _joint_text(self, j: int) -> str:
        lo, hi = self.ranges[j]
        return f"joint {self.joint_names[j]!r} (range [{lo:.6g}, {hi:.6g}] rad)"

    def check_posture(self, theta, *, name: str) -> np.ndarray:
        """``theta`` (rad) as two floats, if each limited joint is inside its range.

        Raises
        ------
        GeometryError
            Naming ``name`` and the joint and its range.
        """
        from ..config.checks import pair

        q = np.array(pair(name, theta))
        for j in range(2):
            rng = self.ranges[j]
            if rng is not None and not (rng[0] <= q[j] <= rng[1]):
                raise GeometryError(
                    f"{q.tolist()} rad puts {self._joint_text(j)} at {q[j]:.6g} rad, outside its range",
                    field=name,
                )
        return q

    def _in_range(self, j: int, q: float):
        """``q`` (rad) shifted by whole turns into joint j's range, or None.

        An unlimited joint's angle is wrapped to (-pi, pi].
        """
        rng = self.ranges[j]
        if rng is None:
            return q - 2.0 * math.pi * math.floor((q + math.pi) / (2.0 * math.pi))
        lo, hi = rng
        k = math.ceil((lo - q) / (2.0 * math.pi) - 1e-12)
        shifted = q + 2.0 * math.pi * k
        return shifted if shifted <= hi + 1e-12 else None

    def _polish(self, target, q) -> np.ndarray | None:
        """Newton's method on the projected end point from ``q``; None if it does not converge."""
        xm = np.empty(2)
        J = np.empty((2, 2))
        W = np.empty((2, self.n_muscles))
        q = np.array(q, dtype=float)
        for _ in range(50):
            self.geometry(q, xm, J, W)
            err = target - xm
            if np.hypot(*err) < IK_TOLERANCE:
                return q
            step = np.linalg.lstsq(J, err, rcond=None)[0]
            q += step * min(1.0, 0.5 / max(np.abs(step).max(), 1e-300))
        return q if np.hypot(*err) < 1e3 * IK_TOLERANCE else None

    def _counter_clockwise(self, q) -> bool:
        self._aux.qpos[:] = q
        self._mujoco.mj_kinematics(self.model, self._aux)
        e = self._planar(self._aux.xanchor[1])
        p = self._planar(self._aux.site_xpos[self.site])
        return bool(e[0] * (p[1] - e[1]) - e[1] * (p[0] - e[0]) > 0.0)

    def inverse_kinematics(self, x, *, name: str = "x") -> np.ndarray:
        """Joint angles (rad) that put the end point at ``x`` (m, task frame), inside the joint ranges.

        The elbow angle comes from the distance |x| (a root of r(theta2) =
        |x| on the tabulated curve, refined by bisection), the shoulder angle
        from the direction; Newton's method polishes both. Of the postures
        inside the joint ranges, the one on which the elbow bends
        counter-clockwise in the task frame is taken (for the built-in arm:
        theta2 in (0, pi)), else the other.

        Raises
        ------
        GeometryError
            When ``x`` is outside the annulus the chain reaches, or every
            posture reaching it has a joint outside its range (named).
        """
        from scipy.optimize import brentq

        from ..config.checks import pair

        target = np.array(pair(name, x))
        grid, radius = self._elbow
        rmin, rmax = float(radius.min()), float(radius.max())
        r = float(np.hypot(*target))
        if not (rmin + 1e-9 < r < rmax - 1e-9):
            within = (
                "" if self.ranges[1] is None else f" with the elbow in its range {list(self.ranges[1])} rad"
            )
            raise GeometryError(
                f"{target.tolist()} is at distance {r:.6g} m from the shoulder joint of {self.label}; "
                f"its end point {self.end_site!r} reaches only {rmin:.6g} m < |x| < {rmax:.6g} m{within}",
                field=name,
            )
        d = radius - r
        roots = []
        for i in range(len(grid) - 1):
            if d[i] == 0.0:
                roots.append(float(grid[i]))
            elif d[i] * d[i + 1] < 0.0:
                roots.append(brentq(lambda t: self._radius(t) - r, grid[i], grid[i + 1], xtol=1e-15))
        if d[-1] == 0.0:
            roots.append(float(grid[-1]))
        found, outside = [], []
        for t2 in roots:
            p = self._end((0.0, t2))
            t1 = math.atan2(target[1], target[0]) - math.atan2(p[1], p[0])
            q = self._polish(target, (t1, t2))
            if q is None:
                continue
            a, b = self._in_range(0, q[0]), self._in_range(1, q[1])
            if a is None or b is None:
                outside.append((q, 0 if a is None else 1))
                continue
            found.append(np.array([a, b]))
        if found:
            ccw = [q for q in found if self._counter_clockwise(q)]
            return (ccw or found)[0]
        if outside:
            q, j = outside[0]
            raise GeometryError(
                f"{target.tolist()} m needs {self._joint_text(j)} at {q[j]:.6g} rad (posture "
                f"{np.round(q, 6).tolist()} rad), outside its range"
                + (" on every branch" if len(outside) > 1 else ""),
                field=name,
            )
        raise GeometryError(f"{target.tolist()}: no posture of {self.label} found reaching it", field=name)

    def branch(self, theta_d) -> tuple[tuple[float, float], tuple[float, float]]:
        """The reachable postures around ``theta_d``: a (lo, hi) interval per joint, rad.

        A limited joint: its range. An unlimited shoulder: any angle. An
        unlimited elbow: the branch of theta_d, between the extremes of
        r(theta2) around it (for the built-in arm (0, pi)), SINGULAR_MARGIN
        inside.
        """
        from scipy.optimize import minimize_scalar

        out = [self.ranges[0] or (-math.inf, math.inf)]
        if self.ranges[1] is not None:
            out.append(self.ranges[1])
            return tuple(out)
        grid, radius = self._elbow
        t = float(theta_d[1])
        t = t - 2.0 * math.pi * math.floor((t + math.pi) / (2.0 * math.pi))
        slope = np.sign(np.diff(radius))
        turns = [i + 1 for i in range(len(slope) - 1) if slope[i] != slope[i + 1] and slope[i] != 0]
        edges = [float(grid[0])]
        for i in turns:
            kind = 1.0 if slope[i - 1] > 0 else -1.0  # a maximum, or a minimum
            a, b = float(grid[i - 1]), float(grid[i + 1])
            res = minimize_scalar(
                lambda v, k=kind: -k * self._radius(v),
                bounds=(a, b),
                method="bounded",
                options={"xatol": 1e-12},
            )
            edges.append(float(res.x))
        edges.append(float(grid[-1]))
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            if lo <= t <= hi:
                if abs(lo + math.pi) < 1e-9 and abs(hi - math.pi) < 1e-9:
                    break
                out.append((lo + SINGULAR_MARGIN, hi - SINGULAR_MARGIN))
                return tuple(out)
        out.append((-math.inf, math.inf))
        return tuple(out)

    def target(self, task, which: str) -> tuple[np.ndarray, np.ndarray]:
        """The posture (rad) and end point (m, task frame) of ``task``'s start or target.

        ``which`` is ``"start"`` (``theta0``, else IK of ``x0``) or
        ``"target"`` (``theta_d``, else IK of ``xd``).
        """
        angles, point, names = (
            (task.theta0, task.x0, ("task.theta0", "task.x0"))
            if which == "start"
            else (task.theta_d, task.xd, ("task.theta_d", "task.xd"))
        )
        if angles is not None:
            q = self.check_posture(angles, name=names[0])
            return q, self.end_point(q)
        return self.inverse_kinematics(point, name=names[1]), np.array(point, dtype=float)

    # -- the feed-forward -----------------------------------------------------------

    def moment_arms(self, theta) -> np.ndarray:
        """W (2, m) at ``theta``, m."""
        W = np.empty((2, self.n_muscles))
        self.geometry(theta, np.empty(2), np.empty((2, 2)), W)
        return W

    def feedforward(self, estimate: Estimate, controller, theta_d, *, check: bool = True):
        """The feed-forward tensions u_f (N) of eq. 13-15 with this model's geometry, and their k_e.

        u_f = (I - W+ W) k_e + W+ g_hat at ``theta_d`` (rad), as
        :func:`musculo.control.feedforward.feedforward_input` computes for the
        built-in arm, with W from MuJoCo's tendons, g_hat from
        :meth:`gravity_estimate` and k_e from
        :func:`musculo.control.feedforward.internal_force` (for ``"auto"`` with the
        stiffness of the believed model, :meth:`stiffness_terms`). With
        ``check`` a u_f that asks a muscle to push is refused and the
        choice of an ``"auto"`` k_e is said (a SetupNote).

        Returns
        -------
        (uf (m,) N, InternalForce)
        """
        from ..control.feedforward import check_feedforward, internal_force_feedforward
        from ..control.internal_force import InternalForce, internal_force
        from ..physics.muscles import check_rank

        n = self.n_muscles
        if not controller.uses_feedforward:
            return np.zeros(n), InternalForce(np.zeros(n), "none")
        W = self.moment_arms(theta_d)
        check_rank(W, theta_d)
        believed = self.believed_model(estimate)
        g_hat = self.gravity(theta_d, believed)
        chosen = internal_force(
            W,
            g_hat,
            controller,
            self.muscle_names,
            lambda: self.stiffness_terms(theta_d, believed),
            (lambda: self.producible(theta_d)) if self.is_hill else None,
        )
        uf = internal_force_feedforward(W, g_hat, controller.gamma, chosen.k_e)
        if check:
            if chosen.note:
                import warnings

                from ..errors import SetupNote

                warnings.warn(SetupNote(chosen.note, field="controller.internal_force"), stacklevel=3)
            check_feedforward(uf, W, g_hat, controller, self.muscle_names, g_hold=self.gravity(theta_d))
        return uf, chosen

    def producible(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """The least and most tension (N) each muscle actuator produces at ``theta``, at rest.

        F0 FL a + F0 FP at the least and the most activation its ranges allow
        (``ctrlrange``, ``actrange``; [0, 1] otherwise), by MuJoCo's curves.
        """
        active, passive = self.muscle_terms(theta, np.zeros(2))
        m = self.model
        lo, hi = np.zeros(self.n_muscles), np.ones(self.n_muscles)
        for i in range(self.n_muscles):
            for limited, rng in ((m.actuator_ctrllimited[i], m.actuator_ctrlrange[i]),
                                 (m.actuator_actlimited[i], m.actuator_actrange[i])):  # fmt: skip
                if limited:
                    lo[i], hi[i] = max(lo[i], rng[0]), min(hi[i], rng[1])
        return active * lo + passive, active * hi + passive

    def stiffness_terms(self, theta, model=None):
        """(K0, H) with K(alpha) = K0 + sum_j alpha_j H[j]: the stiffness of tensions alpha at ``theta``.

        H[j] = d2q_j/dtheta2 (m/rad^2), the tendon's length Hessian, and K0 =
        -d(qfrc_passive - qfrc_bias)/dtheta at rest (N m/rad: gravity and
        springs) of ``model`` (default this one), both by the five-point
        central difference of MuJoCo's ten_J and forces with step
        :data:`musculo.mujoco.model_forces.STEP`. The tensions are taken as produced
        (ideal muscles; Hill-type muscles under the inverse mapping). Where
        constraints act at ``theta`` (contacts, limits) K0 adds their
        stiffness, -d(qfrc_constraint)/dtheta at rest with the force that
        holds the arm at ``theta`` applied (as the feed-forward does), so
        that ``"auto"`` counts the contacts' stiffness as the field does
        (:mod:`musculo.mujoco.model_forces`).
        """
        from .model_forces import derivative

        model = self.model if model is None else model
        data = self._mujoco.MjData(model)

        def grads(q):
            return -self.moment_arms(q).T  # (m, 2): the rows dq_j/dtheta

        def rest(q):
            return self._rest_force(model, data, q)

        H = derivative(grads, theta)  # (m, 2, 2)
        K0 = -derivative(rest, theta)
        Kc = self._constraint_stiffness(model, theta)
        if Kc is not None:
            K0 = K0 + Kc
        return 0.5 * (K0 + K0.T), 0.5 * (H + np.transpose(H, (0, 2, 1)))

    def _constraint_stiffness(self, model, theta) -> np.ndarray | None:
        """-d(qfrc_constraint)/dtheta (N m/rad) at rest, the arm held at ``theta``; None where none acts."""
        from .model_forces import STEP, can_constrain, constraint_force, derivative, solver_model

        if not can_constrain(model):
            return None
        mj = self._mujoco
        solver = solver_model(model)
        data = mj.MjData(solver)
        held = -self._rest_force(solver, data, theta)
        acted = []

        def force(q):
            self._rest_force(solver, data, q)
            mj.mj_fwdActuation(solver, data)
            data.qfrc_applied[:] = held
            out = constraint_force(mj, solver, data)
            acted.append(out is not None)
            return np.zeros(model.nv) if out is None else out

        K = -derivative(force, theta, STEP)
        return K if any(acted) else None

    def _rest_force(self, model, data, theta) -> np.ndarray:
        """qfrc_passive - qfrc_bias at rest at ``theta`` with no actuation, N m."""
        mj = self._mujoco
        data.qpos[:] = theta
        data.qvel[:] = 0.0
        data.ctrl[:] = 0.0
        if data.act.size:
            data.act[:] = 0.0
        mj.mj_fwdPosition(model, data)
        mj.mj_fwdVelocity(model, data)
        return data.qfrc_passive - data.qfrc_bias

    # -- inertials and gravity --------------------------------------------------

    def link_inertials(self) -> tuple[np.ndarray, np.ndarray]:
        """Each link's mass (kg) and centre of mass (m, in its body's frame).

        A link is the body its joint turns and every body welded to it.
        """
        m = self.model
        aux = self._aux
        self._pose(np.zeros(2))
        mass = np.zeros(2)
        com = np.zeros((2, 3))
        for n, link in enumerate(self.bodies):
            R = aux.xmat[link].reshape(3, 3)
            for b in range(m.nbody):
                if int(m.body_weldid[b]) == link:
                    mass[n] += m.body_mass[b]
                    com[n] += m.body_mass[b] * (R.T @ (aux.xipos[b] - aux.xpos[link]))
            if mass[n] > 0.0:
                com[n] /= mass[n]
        return mass, com

    def believed_inertials(self, estimate: Estimate) -> tuple[np.ndarray, np.ndarray, str]:
        """The masses (kg) and centres of mass (m, body frames) the controller believes, and how.

        On a model each of ``estimate.mass`` and ``estimate.com`` the user
        wrote is used as written; one left out (:func:`written`) means the
        model's own value; ``mass_scale`` scales the model's own masses;
        ``com`` as two numbers is (c, 0, 0) in each link body's frame, as two
        [x, y, z] points those points.
        """
        own_mass, own_com = self.link_inertials()
        said = []
        if estimate.mass_scale is not None:
            mass = own_mass * np.array(estimate.mass_scale)
            said.append(f"masses {np.round(mass, 4).tolist()} kg ({list(estimate.mass_scale)} x the model's)")
        elif written(estimate, "mass"):
            mass = np.array(estimate.mass, dtype=float)
            said.append(f"masses {list(estimate.mass)} kg")
        else:
            mass = own_mass
            said.append(f"the model's own masses {np.round(mass, 4).tolist()} kg")
        com_given = written(estimate, "com")
        if com_given and estimate.com_points is not None:
            com = np.array(estimate.com_points, dtype=float)
            said.append(f"centres of mass {com.tolist()} m (body frames)")
        elif com_given:
            com = np.array([[c, 0.0, 0.0] for c in estimate.com])
            said.append(f"centres of mass {com.tolist()} m (body frames)")
        else:
            com = own_com
            said.append(f"the model's own centres of mass {np.round(com, 4).tolist()} m (body frames)")
        return mass, com, "the controller believes " + " and ".join(said)

    def believed_model(self, estimate: Estimate):
        """A copy of the model whose links carry the believed inertials (or the model, if they are its own).

        Each link body gets the believed mass at the believed centre of mass;
        the bodies welded to it no mass; all other bodies their own.
        """
        key = ("believed", estimate.mass, estimate.com, estimate.mass_scale, written(estimate, "mass"),
               written(estimate, "com"))  # fmt: skip
        cached = self._believed.get(key)
        if cached is not None:
            return cached
        mass, com, _ = self.believed_inertials(estimate)
        own_mass, own_com = self.link_inertials()
        if np.array_equal(mass, own_mass) and np.array_equal(com, own_com):
            self._believed[key] = self.model
            return self.model
        mj = self._mujoco
        est = copy.copy(self.model)
        links = self.bodies
        for b in range(est.nbody):
            if b not in links and int(est.body_weldid[b]) in links:
                est.body_mass[b] = 0.0
        for b, m_hat, c_hat in zip(links, mass, com, strict=True):
            est.body_mass[b] = m_hat
            # ipos is in the body frame, as the centre of mass is given
            est.body_ipos[b] = c_hat
        mj.mj_setConst(est, mj.MjData(est))  # subtree masses follow the new ones
        self._believed[key] = est
        return est

    def gravity_estimate(self, theta, estimate: Estimate, believed=None) -> np.ndarray:
        """g_hat(theta) in N m: gravity torque with the believed inertials (eq. 15).

        Computed by MuJoCo (``qfrc_bias`` at zero velocity) on
        :meth:`believed_model` (or ``believed``, one already made).
        """
        return self.gravity(theta, self.believed_model(estimate) if believed is None else believed)

    def gravity(self, theta, model=None) -> np.ndarray:
        """The model's own gravity torque at ``theta`` (rad), N m (``qfrc_bias`` at rest)."""
        mj = self._mujoco
        model = self.model if model is None else model
        data = mj.MjData(model)
        data.qpos[:] = theta
        data.qvel[:] = 0.0
        mj.mj_forward(model, data)
        return data.qfrc_bias.copy()


def written(estimate: Estimate, key: str) -> bool:
    """Whether the user wrote ``estimate.KEY`` (``"mass"`` or ``"com"``), rather than leaving it out.

    :attr:`musculo.config.params.Estimate.written` decides: the keys a
    scenario file's ``[estimate]`` table or an override named, and any value
    other than Table 3.

    Parameters
    ----------
    estimate : Estimate
    key : {"mass", "com"}

    Returns
    -------
    bool
    """
    return key in estimate.written


def _axis_tolerance(value) -> float:
    from ..config.checks import scalar

    tol = scalar("axis_tolerance", value, nonnegative=True)
    if tol >= 90.0:
        raise PlantError(f"must be below 90 deg, got {tol:g}", field="axis_tolerance")
    return tol


def _offset(end_offset, end_site):
    if end_offset is None:
        return None
    if end_site is not None:
        raise PlantError("give an end-point site or an offset, not both", field="end_site, end_offset")
    arr = np.asarray(end_offset, dtype=float) if not isinstance(end_offset, str) else np.array([np.nan])
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise PlantError(f"expected three finite numbers (m), got {end_offset!r}", field="end_offset")
    return tuple(float(v) for v in arr)
