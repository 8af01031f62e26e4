"""The paper's controllers (SPEC sec. 5, eq. 10-18).

A controller is data (:class:`ControllerConfig`) plus two functions:

* :func:`feedforward_input` computes the constant feed-forward vector u_f
  (eq. 13-15) once, before a run, from the controller's *estimated* masses;
* :func:`_control_law` is the compiled per-sample law: it turns the delayed
  measurement (end-point error, velocity, J_hat at the delayed posture) and
  the error integral into tensions, applies the output limit and the
  pull-only constraint. Both plants (built-in and MuJoCo) call it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._jit import jit
from .dynamics import gravity_torque
from .model import check_rank, inverse_kinematics, moment_arms
from .params import ArmParameters, Estimate, MuscleGeometry, ParameterError, _pair, _scalar

__all__ = ["KINDS", "SATURATIONS", "ControllerConfig", "feedforward_input", "internal_force_feedforward"]

#: Controller kinds: the proposed one, feed-forward alone, delayed feedback alone.
KINDS = ("proposed", "feedforward", "feedback")
#: Output-limit policies: scale by v (eq. 10, 18), clip element-wise, none.
SATURATIONS = ("scale", "clip", "none")
_DEFAULT_SATURATION = {"proposed": "scale", "feedforward": "clip", "feedback": "scale"}


@dataclass(frozen=True)
class ControllerConfig:
    """Gains and limits of one controller.

    Attributes
    ----------
    kind : str
        ``"proposed"`` (feed-forward + delayed PID + v), ``"feedforward"``
        (u_f alone) or ``"feedback"`` (delayed PID alone: no internal force,
        no gravity compensation; the paper's unstable baseline).
    gamma : float
        Internal-force magnitude, k_e = gamma [1, ..., 1] (eq. 14), in N.
        Ignored (taken as 0) by ``"feedback"``.
    kp, kv, ki : (float, float)
        Diagonals of K_p (N/m), K_v (N s/m), K_i (N/(m s)) (eq. 16).
        Ignored by ``"feedforward"``.
    delay : float
        Measurement delay T of the camera, in s (a whole number of control
        periods).
    alpha_max : float or None
        Maximum muscle tension in N; ``None`` means no limit.
    saturation : str or None
        How ``alpha_max`` is enforced: ``"scale"`` (alpha = v alpha_bar,
        eq. 10, 18), ``"clip"`` (element-wise) or ``"none"``. ``None`` picks
        the paper's choice for the kind: scale for the proposed controller,
        clip for feed-forward.
    """

    kind: str = "proposed"
    gamma: float = 125.0
    kp: tuple[float, float] = (1.7, 1.7)
    kv: tuple[float, float] = (0.8, 0.8)
    ki: tuple[float, float] = (4.0, 4.0)
    delay: float = 0.3
    alpha_max: float | None = None
    saturation: str | None = None

    def __post_init__(self):
        set_ = object.__setattr__
        if self.kind not in KINDS:
            raise ParameterError(f"controller.kind: must be one of {KINDS}, got {self.kind!r}")
        set_(self, "gamma", _scalar("controller.gamma", self.gamma, nonnegative=True))
        for key in ("kp", "kv", "ki"):
            set_(self, key, _pair(f"controller.{key}", getattr(self, key), nonnegative=True))
        set_(self, "delay", _scalar("controller.delay", self.delay, nonnegative=True))
        if self.alpha_max is not None:
            set_(self, "alpha_max", _scalar("controller.alpha_max", self.alpha_max, positive=True))
        sat = self.saturation if self.saturation is not None else _DEFAULT_SATURATION[self.kind]
        if sat not in SATURATIONS:
            raise ParameterError(
                f"controller.saturation: must be one of {SATURATIONS}, got {self.saturation!r}"
            )
        set_(self, "saturation", sat)

    @property
    def uses_feedback(self) -> bool:
        return self.kind != "feedforward"

    @property
    def uses_feedforward(self) -> bool:
        return self.kind != "feedback"

    def gains(self) -> np.ndarray:
        """``[kp1, kp2, kv1, kv2, ki1, ki2]`` for the compiled law (zeros without feedback)."""
        if not self.uses_feedback:
            return np.zeros(6)
        return np.array([*self.kp, *self.kv, *self.ki], dtype=np.float64)

    def saturation_code(self) -> int:
        """0 none, 1 scale, 2 clip; 0 whenever there is no limit."""
        if self.alpha_max is None:
            return 0
        return {"none": 0, "scale": 1, "clip": 2}[self.saturation]

    def limit(self) -> float:
        return math.inf if self.alpha_max is None else float(self.alpha_max)


def internal_force_feedforward(W_d: np.ndarray, g_hat: np.ndarray, gamma: float) -> np.ndarray:
    """u_f = (I - W+ W) k_e + W+ g_hat with k_e = gamma [1, ..., 1] (eq. 13-14).

    Parameters
    ----------
    W_d : (2, n) moment arms at the desired posture, m.
    g_hat : (2,) estimated gravity torque at the desired posture, N m.
    gamma : internal-force magnitude, N.

    Any plant's geometry can supply ``W_d`` and ``g_hat`` (the built-in arm,
    or a MuJoCo model's tendons and gravity forces).
    """
    n = W_d.shape[1]
    W_pinv = W_d.T @ np.linalg.inv(W_d @ W_d.T)
    return (np.eye(n) - W_pinv @ W_d) @ np.full(n, float(gamma)) + W_pinv @ g_hat


def feedforward_input(
    arm: ArmParameters,
    muscles: MuscleGeometry,
    estimate: Estimate,
    controller: ControllerConfig,
    xd,
) -> np.ndarray:
    """The constant feed-forward tensions u_f in N (eq. 13-15) for the built-in arm.

    u_f = (I - W+(th_d) W(th_d)) k_e + W+(th_d) g_hat(th_d), th_d = IK(x_d),
    with g_hat from the estimated masses and centres of mass and the true L1.
    Zero for the feedback-only controller.
    """
    if not controller.uses_feedforward:
        return np.zeros(len(muscles))
    th_d = inverse_kinematics(arm, xd, name="task.xd")
    W_d = moment_arms(arm, muscles, th_d)
    check_rank(W_d, th_d)
    g_hat = gravity_torque(arm, th_d, mass=estimate.mass, com=estimate.com)
    return internal_force_feedforward(W_d, g_hat, controller.gamma)


# allocates nothing: compiled without reference counting (see musculo.model)
@jit(_nrt=False)
def _control_law(uf, Jhat, ex, ey, vx, vy, z0, z1, gains, alpha_max, sat_mode, alpha):
    """One controller sample: writes tensions into ``alpha``; returns (v, clips).

    ``(ex, ey)`` is the delayed end-point error x(t-T) - x_d (m), ``(vx, vy)``
    the delayed end-point velocity (m/s), ``(z0, z1)`` the error integral
    (m s), ``Jhat`` the (n, 2) J_hat at the delayed posture.

    alpha_bar = u_f - J_hat (Kp dx + Kv dx' + Ki z) (eq. 11, 16). Output limit
    (eq. 10, 18): with ``sat_mode`` 1, if max alpha_bar >= alpha_max every
    tension is scaled by v = alpha_max / max alpha_bar; with 2 each is clipped
    at alpha_max. Pull only (eq. 12): negative tensions become 0 and are
    counted in ``clips``.
    """
    f0 = gains[0] * ex + gains[2] * vx + gains[4] * z0
    f1 = gains[1] * ey + gains[3] * vy + gains[5] * z1
    n = uf.shape[0]
    peak = -math.inf
    for j in range(n):
        a = uf[j] - (Jhat[j, 0] * f0 + Jhat[j, 1] * f1)
        alpha[j] = a
        if a > peak:
            peak = a
    v = 1.0
    if sat_mode == 1:
        if peak >= alpha_max:
            v = alpha_max / peak
            for j in range(n):
                alpha[j] *= v
    elif sat_mode == 2:
        for j in range(n):
            if alpha[j] > alpha_max:
                alpha[j] = alpha_max
    clips = 0
    for j in range(n):
        if alpha[j] < 0.0:
            alpha[j] = 0.0
            clips += 1
    return v, clips
