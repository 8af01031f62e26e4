"""The closed loop: sampled controller, camera delay line, RK4 plant (SPEC sec. 6).

At each control sample t_k = k Ts the controller sees the state measured at
t_k - T (before t = 0 the arm rests at x0), computes the tensions and holds
them for one period, during which the plant is integrated by classical RK4
with ``substeps`` steps. The error integral is the sum
z_{k+1} = z_k + Ts (x(t_k - T) - x_d); sample k uses z_k.

The camera's view of each sample (end-point error and velocity, J_hat) is
computed once, from the same trigonometry and muscle geometry as the first
RK4 stage of that period, and kept in a delay line of D + 1 entries,
D = T / Ts: the measurement at sample k is that of sample k - D.
:func:`_closed_loop` is the one compiled kernel; :func:`simulate` validates,
prepares and calls it.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit
from .controllers import ControllerConfig, _control_law, feedforward_input
from .dynamics import _geometry, _rk4_step_at
from .model import _end_point, _force_to_tension, _jacobian, end_point_record, inverse_kinematics
from .result import Result
from .scenarios import Scenario, ScenarioError, load_scenario

__all__ = ["simulate", "STATUS_REASONS"]

#: Kernel status codes and what they mean.
STATUS_REASONS = {
    0: "",
    1: "non-finite state",
    2: "joint speed beyond sim.max_speed",
}


@jit
def _closed_loop(
    arm,
    sites,
    uf,
    gains,
    xd,
    theta0,
    period,
    substeps,
    delay,
    alpha_max,
    sat_mode,
    feedback,
    max_speed,
    theta,
    dtheta,
    alpha,
    v,
):
    """Run the sampled, delayed closed loop; fill the record in place.

    Parameters
    ----------
    arm, sites : packed ArmParameters and MuscleGeometry.
    uf : (m,) feed-forward tensions, N.
    gains : [kp1, kp2, kv1, kv2, ki1, ki2].
    xd : (2,) target, m.   theta0 : (2,) initial posture (at rest), rad.
    period : control period Ts, s.   substeps : RK4 steps per period.
    delay : measurement delay in samples.   alpha_max : limit, N (inf = none).
    sat_mode : 0 none, 1 scale by v, 2 clip.   feedback : use the PID term.
    max_speed : divergence bound on |dtheta|, rad/s.
    theta, dtheta : (n+1, 2) record of the state at each sample.
    alpha : (n+1, m), v : (n+1,) record of the controller output.

    Returns
    -------
    status : 0 finished, 1 non-finite state, 2 joint speed beyond max_speed.
    rows : number of valid rows in the record.
    clips : number of (sample, muscle) tensions set to 0 by the pull-only rule.
    """
    rows = theta.shape[0]
    m = sites.shape[0]
    q = np.empty(m)
    W = np.empty((2, m))
    Jm = np.empty((2, 2))
    Jhat = np.zeros((m, 2))
    xm = np.empty(2)
    a = np.empty(m)
    state = np.empty(4)
    state[0] = theta0[0]
    state[1] = theta0[1]
    state[2] = 0.0
    state[3] = 0.0
    # the camera's delay line: [ex, ey, vx, vy, J_hat row by row] of the last
    # delay + 1 samples
    slots = delay + 1 if feedback else 1
    seen = np.zeros((slots, 4 + 2 * m))
    dt = period / substeps
    z0 = 0.0
    z1 = 0.0
    ex = 0.0
    ey = 0.0
    vx = 0.0
    vy = 0.0
    clips = 0
    for k in range(rows):
        theta[k, 0] = state[0]
        theta[k, 1] = state[1]
        dtheta[k, 0] = state[2]
        dtheta[k, 1] = state[3]
        # trigonometry and muscles at the sample: what the camera sees now,
        # and the first RK4 stage of this period
        trig = _geometry(arm, sites, state[0], state[1], q, W)
        if feedback:
            c1, s1, _, _, c12, s12 = trig
            _end_point(arm, c1, s1, c12, s12, xm)
            _jacobian(arm, c1, s1, c12, s12, Jm)
            _force_to_tension(W, Jm, Jhat)
            put = k % slots
            seen[put, 0] = xm[0] - xd[0]
            seen[put, 1] = xm[1] - xd[1]
            seen[put, 2] = Jm[0, 0] * state[2] + Jm[0, 1] * state[3]
            seen[put, 3] = Jm[1, 0] * state[2] + Jm[1, 1] * state[3]
            for j in range(m):
                seen[put, 4 + 2 * j] = Jhat[j, 0]
                seen[put, 5 + 2 * j] = Jhat[j, 1]
            # the controller gets the sample D periods ago; before t = T the
            # resting start, which is sample 0
            get = (k - delay) % slots if k >= delay else 0
            ex = seen[get, 0]
            ey = seen[get, 1]
            vx = seen[get, 2]
            vy = seen[get, 3]
            for j in range(m):
                Jhat[j, 0] = seen[get, 4 + 2 * j]
                Jhat[j, 1] = seen[get, 5 + 2 * j]
        vk, c = _control_law(uf, Jhat, ex, ey, vx, vy, z0, z1, gains, alpha_max, sat_mode, a)
        clips += c
        z0 += period * ex
        z1 += period * ey
        for j in range(m):
            alpha[k, j] = a[j]
        v[k] = vk
        if k == rows - 1:
            break
        for i in range(substeps):
            if i > 0:
                trig = _geometry(arm, sites, state[0], state[1], q, W)
            _rk4_step_at(arm, sites, a, state, dt, q, W, trig)
        if not (
            math.isfinite(state[0])
            and math.isfinite(state[1])
            and math.isfinite(state[2])
            and math.isfinite(state[3])
        ):
            return 1, k + 1, clips
        if abs(state[2]) > max_speed or abs(state[3]) > max_speed:
            return 2, k + 1, clips
    return 0, rows, clips


class KernelInputs:
    """The packed arrays one run of :func:`_closed_loop` needs, built and checked once."""

    __slots__ = (
        "scenario",
        "controller",
        "arm",
        "sites",
        "uf",
        "gains",
        "xd",
        "theta0",
        "period",
        "substeps",
        "delay",
        "alpha_max",
        "sat_mode",
        "feedback",
        "max_speed",
        "rows",
    )

    def __init__(self, scenario: Scenario, controller: ControllerConfig):
        self.scenario = scenario
        self.controller = controller
        self.arm = scenario.arm.packed()
        self.sites = scenario.muscles.packed()
        try:
            self.uf = feedforward_input(
                scenario.arm, scenario.muscles, scenario.estimate, controller, scenario.task.xd
            )
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
        self.gains = controller.gains()
        self.xd = np.array(scenario.task.xd, dtype=np.float64)
        self.theta0 = inverse_kinematics(scenario.arm, scenario.task.x0, name="task.x0")
        self.period = scenario.sim.control_period
        self.substeps = scenario.sim.substeps
        self.delay = scenario.delay_samples(controller.kind)
        self.alpha_max = controller.limit()
        self.sat_mode = controller.saturation_code()
        self.feedback = controller.uses_feedback
        self.max_speed = scenario.sim.max_speed
        self.rows = scenario.n_samples() + 1

    def run(self, theta, dtheta, alpha, v):
        return _closed_loop(
            self.arm,
            self.sites,
            self.uf,
            self.gains,
            self.xd,
            self.theta0,
            self.period,
            self.substeps,
            self.delay,
            self.alpha_max,
            self.sat_mode,
            self.feedback,
            self.max_speed,
            theta,
            dtheta,
            alpha,
            v,
        )

    def result(
        self,
        theta,
        dtheta,
        alpha,
        v,
        *,
        status: int,
        clips: int,
        x=None,
        dx=None,
        plant: str = "builtin",
        muscle_names: tuple[str, ...] = (),
    ) -> Result:
        """The :class:`Result` of a run of these inputs from its valid record rows.

        ``x`` and ``dx`` default to the built-in arm's kinematics of ``theta``.
        """
        if x is None:
            x, dx = end_point_record(self.scenario.arm, theta, dtheta)
        return Result(
            scenario=self.scenario,
            controller=self.controller,
            t=np.arange(len(theta)) * self.period,
            theta=theta,
            dtheta=dtheta,
            x=x,
            dx=dx,
            alpha=alpha,
            v=v,
            pull_clips=int(clips),
            reason=STATUS_REASONS[int(status)],
            plant=plant,
            muscle_names=muscle_names,
        )

    def allocate(self):
        m = self.sites.shape[0]
        return (
            np.empty((self.rows, 2)),
            np.empty((self.rows, 2)),
            np.empty((self.rows, m)),
            np.empty(self.rows),
        )


def _resolve(scenario, controller) -> tuple[Scenario, ControllerConfig]:
    scenario = load_scenario(scenario)
    if isinstance(controller, ControllerConfig):
        # a free-standing controller must satisfy the same checks as a scenario's
        scenario = Scenario(
            name=scenario.name,
            description=scenario.description,
            task=scenario.task,
            arm=scenario.arm,
            muscles=scenario.muscles,
            estimate=scenario.estimate,
            controllers=(controller,),
            sim=scenario.sim,
        )
        return scenario, controller
    return scenario, scenario.controller(controller)


def simulate(
    scenario: Scenario | str,
    controller: str | ControllerConfig | None = None,
    *,
    plant: str = "builtin",
    model: str | None = None,
    end_site: str | None = None,
) -> Result:
    """Simulate one scenario with one controller and return its :class:`Result`.

    Parameters
    ----------
    scenario : Scenario or str
        A scenario, a registered name (``"swing-up"``) or a TOML path.
    controller : str or ControllerConfig, optional
        ``"proposed"``, ``"feedforward"`` or ``"feedback"`` (the scenario's
        controller of that kind), or a :class:`ControllerConfig`. Default:
        the scenario's first controller.
    plant : {"builtin", "mujoco"}
        Integrate the built-in model, or step MuJoCo (needs the ``mujoco``
        extra) with the same sampling, delay and recording.
    model, end_site : str, optional
        With ``plant="mujoco"``: a user's MJCF file and the name of its
        end-point site; default: the scenario's arm exported to MJCF.

    Returns
    -------
    Result
        The recorded time series. A run that diverges returns with
        ``result.diverged`` set and ``result.reason`` saying why; it does not
        raise.
    """
    scenario, ctrl = _resolve(scenario, controller)
    if plant == "mujoco":
        from .mujoco_plant import simulate_mujoco

        return simulate_mujoco(scenario, ctrl, model=model, end_site=end_site)
    if plant != "builtin":
        raise ScenarioError(f"plant: must be 'builtin' or 'mujoco', got {plant!r}")
    if model is not None or end_site is not None:
        raise ScenarioError("model, end_site: only with plant='mujoco'")
    inputs = KernelInputs(scenario, ctrl)
    theta, dtheta, alpha, v = inputs.allocate()
    status, rows, clips = inputs.run(theta, dtheta, alpha, v)
    return inputs.result(theta[:rows], dtheta[:rows], alpha[:rows], v[:rows], status=status, clips=clips)
