"""MuJoCo as the plant of musculo's sampled, delayed closed loop.

:func:`simulate_mujoco` runs the loop of :func:`musculo.simulator._closed_loop`
step for step, with MuJoCo in place of the built-in RK4 plant: the same
controller code (:func:`~musculo.controllers.feedforward_input`,
:func:`~musculo.controllers._control_law`), the same zero-order hold over the
control period Ts, the same camera delay line (SPEC sec. 6) and the same
record, one row per control sample including t = 0. MuJoCo integrates with
its classical RK4 at timestep Ts / ``sim.substeps``: ``substeps`` calls of
``mj_step`` per sample.

Two kinds of plant model:

* the scenario's own arm (the default), exported by
  :func:`musculo.mjcf.export_mjcf`. The controller's geometry (end point,
  J, moment arms W, J_hat) comes from :mod:`musculo.model` at the measured
  posture, which MuJoCo shares joint for joint.
* a user's planar MJCF model (``model=`` a path, ``end_site=`` a site name).
  Then all geometry comes from MuJoCo: the end point and its Jacobian from
  the site, W = -ten_J^T from the tendon Jacobian, inverse kinematics by a
  Newton solve on the site position, and g_hat from a copy of the model whose
  link bodies carry the estimated masses. :class:`UserModel` lists what such
  a model must satisfy.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np

from .controllers import ControllerConfig, _control_law, internal_force_feedforward
from .mjcf import END_SITE, export_mjcf, require_mujoco
from .model import (
    GeometryError,
    _end_point,
    _force_to_tension,
    _jacobian,
    _muscles,
    check_rank,
)
from .result import Result
from .scenarios import Scenario, ScenarioError, load_scenario
from .simulator import KernelInputs, _resolve

__all__ = ["UserModel", "require_mujoco", "simulate_mujoco"]


def _prepare(mujoco, model, timestep: float):
    """Set the integration options every plant model runs with, in place."""
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.timestep = timestep
    # a bad state must show as one (and end the run), not be reset to qpos0
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)


class _ExportedArm:
    """The scenario's own arm in MuJoCo; the controller's geometry from musculo's model."""

    def __init__(self, mujoco, scenario: Scenario, timestep: float):
        self.model = mujoco.MjModel.from_xml_string(export_mjcf(scenario))
        _prepare(mujoco, self.model, timestep)
        self.n_muscles = len(scenario.muscles)
        self.muscle_names = scenario.muscles.names
        self.ctrl_per_newton = np.full(self.n_muscles, -1.0)
        self._arm = scenario.arm.packed()
        self._sites = scenario.muscles.packed()
        self._q = np.empty(self.n_muscles)

    def geometry(self, theta, x, J, W):
        """End point ``x`` (m), Jacobian ``J`` and moment arms ``W`` (m) at ``theta``."""
        c1 = math.cos(theta[0])
        s1 = math.sin(theta[0])
        c12 = math.cos(theta[0] + theta[1])
        s12 = math.sin(theta[0] + theta[1])
        _end_point(self._arm, c1, s1, c12, s12, x)
        _jacobian(self._arm, c1, s1, c12, s12, J)
        _muscles(self._arm, self._sites, c1, s1, c12, s12, self._q, W)


class UserModel:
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
    """

    def __init__(self, path: str | Path, end_site: str = END_SITE, timestep: float | None = None):
        mujoco = require_mujoco()
        self._mujoco = mujoco
        path = Path(path)
        self.label = f"model {str(path)!r}"
        if not path.is_file():
            raise ScenarioError(f"{self.label}: no such file")
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as exc:
            raise ScenarioError(f"{self.label}: MuJoCo cannot load it: {exc}") from None
        self.model = model
        if timestep is not None:
            _prepare(mujoco, model, timestep)
        self._check_joints()
        self._aux = mujoco.MjData(model)
        mujoco.mj_kinematics(model, self._aux)
        self._check_axes()
        self.site = self._find_site(end_site)
        self.end_site = end_site
        self.tendons, self.ctrl_per_newton = self._check_actuators()
        self.n_muscles = len(self.tendons)
        self._jacp = np.zeros((3, model.nv))
        self._ten_J = np.zeros((model.ntendon, model.nv))
        # the shoulder joint's fixed position and the chain's radii (shoulder-elbow,
        # elbow-end point), m
        s, e, p = self._anchors()
        self._shoulder = s
        self._radii = (float(np.hypot(*(e - s))), float(np.hypot(*(p - e))))

    # -- validation -----------------------------------------------------------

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
            raise ScenarioError(
                f"{self.label}: expected exactly 2 hinge joints (shoulder, elbow), "
                f"found {m.njnt}: {', '.join(found) or 'none'}"
            )
        b1, b2 = (int(b) for b in m.jnt_bodyid)
        chain = b2
        while chain not in (0, b1):
            chain = int(m.body_parentid[chain])
        if chain != b1:
            raise ScenarioError(
                f"{self.label}: joint {self._name('mjOBJ_JOINT', 1)!r} is not on a body below "
                f"joint {self._name('mjOBJ_JOINT', 0)!r}; the two hinges must form a chain"
            )
        for j in range(2):
            if np.any(np.abs(m.jnt_pos[j]) > 1e-12):
                raise ScenarioError(
                    f"{self.label}: joint {self._name('mjOBJ_JOINT', j)!r} is at "
                    f"{m.jnt_pos[j].tolist()} in the frame of body "
                    f"{self._name('mjOBJ_BODY', m.jnt_bodyid[j])!r}; each link body's origin must be "
                    "at its joint (estimate.com is measured from there along the body's x axis)"
                )
        self.bodies = (b1, b2)

    def _check_axes(self):
        for j in range(2):
            axis = self._aux.xaxis[j]
            if abs(abs(axis[2]) - 1.0) > 1e-9:
                raise ScenarioError(
                    f"{self.label}: joint {self._name('mjOBJ_JOINT', j)!r} turns about "
                    f"{np.round(axis, 6).tolist()} in the world frame; musculo needs planar motion "
                    "in the x-y plane (hinge axes along z)"
                )

    def _find_site(self, end_site: str) -> int:
        mj = self._mujoco
        m = self.model
        site = mj.mj_name2id(m, mj.mjtObj.mjOBJ_SITE, end_site)
        if site < 0:
            names = [self._name("mjOBJ_SITE", i) for i in range(m.nsite)]
            raise ScenarioError(
                f"{self.label}: no site named {end_site!r} (end_site, --end-site); "
                f"its sites are: {', '.join(names) or 'none'}"
            )
        if int(m.body_weldid[m.site_bodyid[site]]) != self.bodies[1]:
            raise ScenarioError(
                f"{self.label}: site {end_site!r} is on body "
                f"{self._name('mjOBJ_BODY', m.site_bodyid[site])!r}, which does not turn with "
                f"the elbow joint {self._name('mjOBJ_JOINT', 1)!r}"
            )
        return int(site)

    def _check_actuators(self):
        mj = self._mujoco
        m = self.model
        tendons = []
        scale = []
        names = []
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
                raise ScenarioError(
                    f"{self.label}: actuator {name!r} is not a motor on a tendon; musculo drives "
                    "each muscle as <motor tendon=...> (no dynamics, fixed gain, no bias)"
                )
            if m.actuator_ctrllimited[i] or m.actuator_forcelimited[i]:
                raise ScenarioError(
                    f"{self.label}: actuator {name!r} limits its control or force; musculo applies "
                    "the controller's tensions unclipped (set ctrllimited and forcelimited to "
                    "false; use controller.alpha_max for a limit)"
                )
            newton_per_ctrl = float(m.actuator_gear[i, 0] * m.actuator_gainprm[i, 0])
            if newton_per_ctrl == 0.0:
                raise ScenarioError(f"{self.label}: actuator {name!r} has zero gear or gain")
            tendons.append(int(m.actuator_trnid[i, 0]))
            scale.append(-1.0 / newton_per_ctrl)
        if len(tendons) < 3:
            raise ScenarioError(
                f"{self.label}: {len(tendons)} tendon actuator(s); at least 3 muscles (motors on "
                "tendons) are needed to actuate 2 joints with pull-only forces"
            )
        self.muscle_names = tuple(names)
        return np.array(tendons), np.array(scale)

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
                f"{name} = {target.tolist()} is at distance {r:.6g} m from the shoulder joint of "
                f"{self.label}; its site {self.end_site!r} reaches only "
                f"{abs(r1 - r2):.6g} m < |x| < {r1 + r2:.6g} m"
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
        raise GeometryError(f"{name} = {target.tolist()}: no posture of {self.label} found reaching it")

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
        return internal_force_feedforward(W, g_hat, controller.gamma)


def simulate_mujoco(
    scenario: Scenario | str,
    ctrl: str | ControllerConfig | None = None,
    model: str | Path | None = None,
    end_site: str | None = None,
) -> Result:
    """Run the closed loop with MuJoCo as the plant (``simulate(..., plant="mujoco")``).

    Parameters
    ----------
    scenario : Scenario or str
        The scenario (or a registered name or TOML path).
    ctrl : ControllerConfig or str, optional
        The controller, or its kind in the scenario.
    model : str or Path, optional
        A user's MJCF file (see :class:`UserModel`); default: the scenario's
        arm exported by :func:`musculo.mjcf.export_mjcf`. With a user model
        the scenario's ``arm`` and ``muscles`` are not used for the plant or
        the controller (the scenario must still be valid, so its arm must
        reach ``x0`` and ``xd``); its ``estimate`` gives g_hat.
    end_site : str, optional
        The user model's end-point site; default ``"end_point"``.

    Returns
    -------
    Result
        ``plant = "mujoco"``; ``theta``, ``dtheta`` are MuJoCo's qpos, qvel.
        ``x``, ``dx`` come from musculo's kinematics for the exported arm and
        from the MuJoCo site for a user model. A run whose state becomes
        non-finite or whose joint speed exceeds ``sim.max_speed`` stops with
        ``reason`` set; it does not raise.
    """
    mujoco = require_mujoco()
    scenario = load_scenario(scenario)
    if not (isinstance(ctrl, ControllerConfig) and ctrl in scenario.controllers):
        scenario, ctrl = _resolve(scenario, ctrl)
    inputs = KernelInputs(scenario, ctrl)
    dt = inputs.period / inputs.substeps
    uf, theta0 = inputs.uf, inputs.theta0
    if model is None:
        if end_site not in (None, END_SITE):
            raise ScenarioError(
                f"end_site: the exported arm's end point is {END_SITE!r}; got {end_site!r} without a model"
            )
        plant = _ExportedArm(mujoco, scenario, dt)
    else:
        plant = UserModel(model, END_SITE if end_site is None else end_site, timestep=dt)
        uf = plant.feedforward(scenario.estimate, ctrl, scenario.task.xd)
        theta0 = plant.inverse_kinematics(scenario.task.x0, name="task.x0")
    status, rows, clips, record = _run(mujoco, plant, inputs, uf, theta0)
    theta, dtheta, x, dx, alpha, v = (a[:rows] for a in record)
    return inputs.result(
        theta,
        dtheta,
        alpha,
        v,
        status=status,
        clips=clips,
        x=x,
        dx=dx,
        plant="mujoco",
        muscle_names=plant.muscle_names,
    )


def _run(mujoco, plant, inputs: KernelInputs, uf, theta0):
    """The loop of :func:`musculo.simulator._closed_loop`, with MuJoCo stepping the plant.

    Each row's measurement (end point, its velocity, J_hat) is computed when
    the row is recorded and read again D = T / Ts samples later by the
    controller; before t = 0 the controller sees the arm at rest at
    ``theta0``.
    """
    model = plant.model
    data = mujoco.MjData(model)
    m = plant.n_muscles
    rows = inputs.rows
    theta = np.empty((rows, 2))
    dtheta = np.empty((rows, 2))
    x = np.empty((rows, 2))
    dx = np.empty((rows, 2))
    jhat = np.empty((rows, m, 2))
    alpha = np.empty((rows, m))
    v = np.empty(rows)
    J = np.empty((2, 2))
    W = np.empty((2, m))

    def measure(th, w, xk, dxk, jhat_k):
        plant.geometry(th, xk, J, W)
        _force_to_tension(W, J, jhat_k)
        dxk[0] = J[0, 0] * w[0] + J[0, 1] * w[1]
        dxk[1] = J[1, 0] * w[0] + J[1, 1] * w[1]

    rest_x = np.empty(2)
    rest_dx = np.empty(2)
    rest_jhat = np.empty((m, 2))
    measure(theta0, np.zeros(2), rest_x, rest_dx, rest_jhat)

    gains, xd, period = inputs.gains, inputs.xd, inputs.period
    delay, alpha_max, sat_mode = inputs.delay, inputs.alpha_max, inputs.sat_mode
    feedback, max_speed, substeps = inputs.feedback, inputs.max_speed, inputs.substeps
    qpos, qvel, ctrl = data.qpos, data.qvel, data.ctrl
    # MuJoCo sets a non-finite or huge control to 0 with this warning, where the
    # built-in plant would diverge
    bad_ctrl = data.warning[int(mujoco.mjtWarning.mjWARN_BADCTRL)]
    qpos[:] = theta0
    qvel[:] = 0.0
    a = np.empty(m)
    no_jhat = np.zeros((m, 2))
    z0 = z1 = ex = ey = vx = vy = 0.0
    clips = 0
    record = (theta, dtheta, x, dx, alpha, v)
    for k in range(rows):
        theta[k] = qpos
        dtheta[k] = qvel
        measure(theta[k], dtheta[k], x[k], dx[k], jhat[k])
        Jh = no_jhat
        if feedback:
            # the camera: the state D samples ago, or the resting start
            if k >= delay:
                xm, vm, Jh = x[k - delay], dx[k - delay], jhat[k - delay]
            else:
                xm, vm, Jh = rest_x, rest_dx, rest_jhat
            ex = xm[0] - xd[0]
            ey = xm[1] - xd[1]
            vx = vm[0]
            vy = vm[1]
        vk, c = _control_law(uf, Jh, ex, ey, vx, vy, z0, z1, gains, alpha_max, sat_mode, a)
        clips += c
        z0 += period * ex
        z1 += period * ey
        alpha[k] = a
        v[k] = vk
        if k == rows - 1:
            break
        np.multiply(a, plant.ctrl_per_newton, out=ctrl)
        warned = bad_ctrl.number
        for _ in range(substeps):
            mujoco.mj_step(model, data)
        w1, w2 = qvel
        if not math.isfinite(qpos[0] + qpos[1] + w1 + w2) or bad_ctrl.number != warned:
            return 1, k + 1, clips, record
        if abs(w1) > max_speed or abs(w2) > max_speed:
            return 2, k + 1, clips, record
    return 0, rows, clips, record
