"""A user's planar MuJoCo arm: loaded, checked, and its geometry for the controller.

With a user model all geometry comes from MuJoCo: the end point and its
Jacobian from a site, W = -ten_J^T from the tendon Jacobian, inverse
kinematics by a Newton solve on the site position, and g_hat from a copy of
the model whose link bodies carry the estimated masses.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np

from ..config.controller import ControllerConfig
from ..errors import GeometryError, PlantError
from ..physics.muscles import check_rank
from ..sim.control import check_feedforward, internal_force_feedforward
from .checks import ModelChecks
from .mjcf import END_SITE, prepare_model, require_mujoco

__all__ = ["UserModel"]


class UserModel(ModelChecks):
    """A user's planar MuJoCo arm, checked, with its geometry for the controller.

    What the model must be; each point is checked, with an error naming what
    is wrong:

    * exactly two hinge joints, the first (shoulder) on a body fixed to the
      world, the second (elbow) on a body below it; both axes along the world
      z axis, so the arm moves in the x-y plane. Task coordinates (``x0``,
      ``xd``) are world x, y in m.
    * each joint at the origin of its body.
    * a site ``end_site`` on the elbow's body (or a body welded to it).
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
      MuJoCo integrates the activations.

    Assumed, not checked: each link body's x axis points along the link, so
    that ``estimate.com`` (m from the joint along x) places the estimated
    centre of mass (see :meth:`gravity_estimate`).

    Contacts, joint limits, springs and the other physics of the model are
    kept as the file gives them.

    Parameters
    ----------
    path : str or Path
        The MJCF file.
    end_site : str
        Name of the end-point site.
    timestep : float, optional
        When given, the model is integrated by RK4 at this step (s), as the
        closed loop needs; otherwise the file's options stay.
    allow_horizontal : bool
        A model whose gravity is not in the plane of its hinges (MuJoCo's
        default ``0 0 -9.81`` with z hinges: a horizontal arm) is refused
        unless this is True.
    compiled : mujoco.MjModel, optional
        The model already loaded from ``path`` (a copy is checked and used;
        nothing is read from the file).
    """

    def __init__(
        self,
        path: str | Path,
        end_site: str = END_SITE,
        timestep: float | None = None,
        *,
        allow_horizontal: bool = False,
        compiled=None,
    ):
        mujoco = require_mujoco()
        self._mujoco = mujoco
        path = Path(path)
        self.path = str(path)
        self.label = f"model {str(path)!r}"
        if compiled is not None:
            # a copy: the timestep below is set on the model itself
            model = copy.copy(compiled)
        elif not path.is_file():
            raise PlantError("no such file", field=self.label)
        else:
            try:
                model = mujoco.MjModel.from_xml_path(str(path))
            except ValueError as exc:
                reason = " ".join(str(exc).split())  # MuJoCo's message spans lines: keep all of it, on one
                raise PlantError(f"MuJoCo cannot load it: {reason}", field=self.label) from None
        self.model = model
        if timestep is not None:
            prepare_model(mujoco, model, timestep)
        self._check_joints()
        self._aux = mujoco.MjData(model)
        mujoco.mj_kinematics(model, self._aux)
        self._check_axes()
        self._check_gravity(allow_horizontal)
        self.site = self._find_site(end_site)
        self.end_site = end_site
        self.tendons, self.ctrl_per_newton = self._check_actuators()
        self.n_muscles = len(self.tendons)
        self.is_hill = bool(self.n_muscles) and self._is_muscle(0)
        self.hill = self._hill_parameters() if self.is_hill else None
        self._jacp = np.zeros((3, model.nv))
        self._ten_J = np.zeros((model.ntendon, model.nv))
        # the shoulder joint's fixed position and the chain's radii (shoulder-elbow,
        # elbow-end point), m
        s, e, p = self._anchors()
        self._shoulder = s
        self._radii = (float(np.hypot(*(e - s))), float(np.hypot(*(p - e))))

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

    # -- geometry -------------------------------------------------------------

    def _pose(self, theta):
        mj = self._mujoco
        self._aux.qpos[:] = theta
        mj.mj_kinematics(self.model, self._aux)
        mj.mj_comPos(self.model, self._aux)

    def _anchors(self):
        aux = self._aux
        return aux.xanchor[0, :2].copy(), aux.xanchor[1, :2].copy(), aux.site_xpos[self.site, :2].copy()

    def geometry(self, theta, x, J, W):
        """End point ``x`` (m), Jacobian ``J`` (m/rad) and moment arms ``W`` (m) at ``theta``.

        W = -(dq/dtheta)^T = -ten_J^T for the actuated tendons, in actuator order.
        """
        mj = self._mujoco
        m = self.model
        aux = self._aux
        self._pose(theta)
        mj.mj_tendon(m, aux)
        mj.mj_jacSite(m, aux, self._jacp, None, self.site)
        mj.mju_sparse2dense(self._ten_J, aux.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
        x[:] = aux.site_xpos[self.site, :2]
        J[:] = self._jacp[:2]
        W[:] = -self._ten_J[self.tendons].T

    def inverse_kinematics(self, x, *, name: str = "x") -> np.ndarray:
        """Joint angles (rad) that put the end site at world (x, y) = ``x`` (m).

        The branch is the one on which the elbow bends counter-clockwise seen
        from +z (for the built-in arm: theta2 in (0, pi)), found by Newton's
        method from a few starting postures.

        Raises
        ------
        GeometryError
            When ``x`` is outside the open annulus the chain reaches.
        """
        target = np.asarray(x, dtype=float)
        r1, r2 = self._radii
        r = float(np.hypot(*(target - self._shoulder)))
        if not (abs(r1 - r2) + 1e-9 < r < r1 + r2 - 1e-9):
            raise GeometryError(
                f"{target.tolist()} is at distance {r:.6g} m from the shoulder joint of "
                f"{self.label}; its site {self.end_site!r} reaches only "
                f"{abs(r1 - r2):.6g} m < |x| < {r1 + r2:.6g} m",
                field=name,
            )
        xm = np.empty(2)
        J = np.empty((2, 2))
        W = np.empty((2, self.n_muscles))
        for q1 in np.linspace(-math.pi, math.pi, 8, endpoint=False):
            for q2 in (math.pi / 2, -math.pi / 2):
                q = np.array([q1, q2])
                for _ in range(50):
                    self.geometry(q, xm, J, W)
                    err = target - xm
                    if np.hypot(*err) < 1e-13:
                        break
                    step = np.linalg.lstsq(J, err, rcond=None)[0]
                    q += step * min(1.0, 0.5 / max(np.abs(step).max(), 1e-300))
                else:
                    continue
                s, e, p = self._anchors()
                ue, up = e - s, p - e
                if ue[0] * up[1] - ue[1] * up[0] > 0.0:
                    return (q + math.pi) % (2.0 * math.pi) - math.pi
        raise GeometryError(f"{target.tolist()}: no posture of {self.label} found reaching it", field=name)

    def gravity_estimate(self, theta, mass, com) -> np.ndarray:
        """g_hat(theta) in N m: gravity torque with the estimated link masses (eq. 15).

        Computed by MuJoCo (``qfrc_bias`` at zero velocity) on a copy of the
        model whose shoulder and elbow bodies carry ``mass`` (kg) at
        (``com``, 0, 0) in their frames (m), the bodies welded to them no
        mass, all other bodies their own. This assumes each link body's frame
        has x along the link with the proximal joint at its origin.
        """
        mj = self._mujoco
        est = copy.copy(self.model)
        links = self.bodies
        for b in range(est.nbody):
            if b not in links and int(est.body_weldid[b]) in links:
                est.body_mass[b] = 0.0
        for b, m_hat, lg_hat in zip(links, mass, com, strict=True):
            est.body_mass[b] = m_hat
            est.body_ipos[b] = (lg_hat, 0.0, 0.0)
        data = mj.MjData(est)
        mj.mj_setConst(est, data)  # subtree masses follow the new ones
        data.qpos[:] = theta
        data.qvel[:] = 0.0
        mj.mj_forward(est, data)
        return data.qfrc_bias.copy()

    def feedforward(self, estimate, controller: ControllerConfig, xd) -> np.ndarray:
        """The feed-forward tensions u_f (N) of eq. 13-15 with this model's geometry.

        u_f = (I - W+ W) k_e + W+ g_hat at th_d = IK(x_d), as
        :func:`musculo.controllers.feedforward_input` computes for the
        built-in arm, with W from MuJoCo's tendons and g_hat from
        :meth:`gravity_estimate`.
        """
        n = self.n_muscles
        if not controller.uses_feedforward:
            return np.zeros(n)
        th_d = self.inverse_kinematics(xd, name="task.xd")
        W = np.empty((2, n))
        self.geometry(th_d, np.empty(2), np.empty((2, 2)), W)
        check_rank(W, th_d)
        g_hat = self.gravity_estimate(th_d, estimate.mass, estimate.com)
        uf = internal_force_feedforward(W, g_hat, controller.gamma)
        check_feedforward(uf, W, g_hat, controller, self.muscle_names, g_hold=self.gravity(th_d))
        return uf

    def gravity(self, theta) -> np.ndarray:
        """The model's own gravity torque at ``theta`` (rad), N m (``qfrc_bias`` at rest)."""
        mj = self._mujoco
        data = mj.MjData(self.model)
        data.qpos[:] = theta
        data.qvel[:] = 0.0
        mj.mj_forward(self.model, data)
        return data.qfrc_bias.copy()
