"""The feed-forward's static field on a user's MuJoCo model, from MuJoCo's own forces.

Held alone, the feed-forward's desired tensions alpha make the net torque at
rest

    F(theta) = qfrc_actuator + qfrc_passive - qfrc_bias     (N m, qvel = 0)

exactly as the plant integrates it: MuJoCo's tendon geometry (wrapping
included), its gravity and springs, and, for muscle actuators, the force its
muscle model produces at the activation the controller's mapping holds there
(:meth:`ModelField.activations`). The joint stiffness K = -dF/dtheta has no
analytic form in MuJoCo: it is the five-point central difference of F with
step :data:`STEP` (truncation error ~ STEP^4 F^(5) / 30, rounding ~ 1e-16
|F| / STEP: below 1e-9 N m/rad on smooth geometry; where a tendon starts or
stops wrapping, K is not defined and the difference smooths it over
2 STEP). The potential V (F = -dV/dtheta) is MuJoCo's potential energy
(``mj_energyPos``: gravity and springs) plus sum_j of the integral of each
tension over its tendon's length.

:mod:`musculo.analysis.equilibrium` solves F = 0 and reports the
equilibrium, as for the built-in arm.
"""

from __future__ import annotations

import numpy as np

__all__ = ["STEP", "ModelField", "derivative"]

#: Step of the finite differences of MuJoCo quantities, rad.
STEP = 1e-3
_GAUSS = np.polynomial.legendre.leggauss(16)


def derivative(f, theta, h: float = STEP) -> np.ndarray:
    """d f / d theta at ``theta`` (2,) by the five-point central difference; shape f's + (2,).

    (f(-2h) - 8 f(-h) + 8 f(h) - f(2h)) / (12 h) along each joint.
    """
    theta = np.asarray(theta, dtype=float)
    columns = []
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        fp2, fp1, fm1, fm2 = (np.array(f(theta + s * e), dtype=float) for s in (2.0, 1.0, -1.0, -2.0))
        columns.append((fm2 - 8.0 * fm1 + 8.0 * fp1 - fp2) / (12.0 * h))
    return np.stack(columns, axis=-1)


class ModelField:
    """The static field of constant desired tensions on a :class:`~musculo.mujoco.user_model.UserModel`.

    Parameters
    ----------
    user : UserModel
    desired : (m,) array
        The tensions the controller sends (N): u_f after its limit and pull-only rule.
    activation : {"inverse", "proportional"} or None
        For muscle actuators, the controller's mapping (SPEC sec. 4b); None: inverse.
    """

    def __init__(self, user, desired, activation: str | None = None):
        mj = user._mujoco
        self._mujoco = mj
        self.user = user
        self.model = user.model  # read only
        self.data = mj.MjData(self.model)
        self.desired = np.asarray(desired, dtype=float)
        self.is_hill = user.is_hill
        self.mapping = activation or "inverse"
        m = self.model
        self._tendons = user.tendons
        self._ctrl_per_newton = np.asarray(user.ctrl_per_newton, dtype=float)
        if self.is_hill:
            n = user.n_muscles
            self._lo = np.zeros(n)
            self._hi = np.ones(n)
            for i in range(n):
                if m.actuator_ctrllimited[i]:
                    self._lo[i] = max(self._lo[i], m.actuator_ctrlrange[i, 0])
                    self._hi[i] = min(self._hi[i], m.actuator_ctrlrange[i, 1])
                if m.actuator_actlimited[i]:
                    self._lo[i] = max(self._lo[i], m.actuator_actrange[i, 0])
                    self._hi[i] = min(self._hi[i], m.actuator_actrange[i, 1])
        self._reference = None

    # -- the muscles ----------------------------------------------------------

    def _curves(self, i: int, length: float) -> tuple[float, float]:
        """(F0 FL, F0 FP) of muscle actuator i at ``length`` (m), at rest: MuJoCo's functions."""
        mj = self._mujoco
        m = self.model
        lr = m.actuator_lengthrange[i]
        acc0 = float(m.actuator_acc0[i])
        active = -mj.mju_muscleGain(length, 0.0, lr, acc0, m.actuator_gainprm[i, :9])
        passive = -mj.mju_muscleBias(length, lr, acc0, m.actuator_biasprm[i, :9])
        return active, passive

    def activation(self, i: int, length: float) -> float:
        """The activation (in its range) that the mapping holds muscle i at, at ``length`` and rest."""
        a = self.desired[i]
        if self.mapping == "proportional":
            force = self.user._force(i)
            u = a / force
        else:
            active, passive = self._curves(i, length)
            u = (a - passive) / max(active, 1e-9)
        return float(min(max(u, self._lo[i]), self._hi[i]))

    def tension(self, i: int, length: float) -> float:
        """The tension muscle i produces at ``length`` (m), at rest, N."""
        if not self.is_hill:
            return float(self.desired[i])
        active, passive = self._curves(i, length)
        return active * self.activation(i, length) + passive

    # -- the field --------------------------------------------------------------

    def _set(self, theta):
        mj = self._mujoco
        m, d = self.model, self.data
        d.qpos[:] = theta
        d.qvel[:] = 0.0
        mj.mj_fwdPosition(m, d)
        if self.is_hill:
            lengths = d.ten_length[self._tendons]
            for i in range(len(self.desired)):
                d.act[i] = self.activation(i, float(lengths[i]))
            d.ctrl[:] = d.act[: m.nu]
        else:
            d.ctrl[:] = self.desired * self._ctrl_per_newton
        mj.mj_fwdVelocity(m, d)
        mj.mj_fwdActuation(m, d)

    def torque(self, theta) -> np.ndarray:
        """F(theta) = qfrc_actuator + qfrc_passive - qfrc_bias at rest, N m."""
        self._set(theta)
        d = self.data
        return d.qfrc_actuator + d.qfrc_passive - d.qfrc_bias

    def stiffness(self, theta) -> np.ndarray:
        """K = -dF/dtheta (N m/rad), symmetrised, by :func:`derivative`."""
        K = -derivative(self.torque, theta)
        return 0.5 * (K + K.T)

    def produced(self, theta) -> np.ndarray:
        """The tensions (N) the muscles produce at ``theta`` at rest."""
        lengths = self.user.lengths(theta)
        return np.array([self.tension(i, float(q)) for i, q in enumerate(lengths)])

    def potential(self, theta) -> float:
        """V(theta), J: MuJoCo's potential energy plus each tension integrated over its tendon's length.

        Lengths are integrated from their values at the first posture asked
        (16-point Gauss-Legendre for muscle actuators); V is defined up to a
        constant.
        """
        mj = self._mujoco
        m, d = self.model, self.data
        d.qpos[:] = theta
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        mj.mj_tendon(m, d)
        d.energy[:] = 0.0
        mj.mj_energyPos(m, d)
        lengths = d.ten_length[self._tendons].copy()
        if self._reference is None:
            self._reference = lengths
        v = float(d.energy[0])
        nodes, weights = _GAUSS
        for i, (q, q0) in enumerate(zip(lengths, self._reference, strict=True)):
            if not self.is_hill:
                v += self.desired[i] * (q - q0)
                continue
            half, mid = 0.5 * (q - q0), 0.5 * (q + q0)
            v += half * sum(w * self.tension(i, mid + half * x) for x, w in zip(nodes, weights, strict=True))
        return v
