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

**Constraints** (contacts above all, also joint and tendon limits and
equality constraints) act on the plant at rest like any other force, and a
user's model may have them at its target: a published arm whose bone meshes
touch its wrapping geoms pushes the arm off the target at which the
feed-forward alone would hold it. The field therefore includes them: at rest
under the held tensions MuJoCo's constraint force depends on the applied
force, so F(theta) is MuJoCo's own net force at qvel = 0,

    F(theta) = qfrc_smooth + qfrc_constraint,

from one forward pass with the actuator forces applied (F = M qacc). Its
zeros are exactly the postures at which the plant rests (qacc = 0 at qvel =
0), whatever the contacts' softness, so the equilibrium is where the run
comes to rest, the stiffness K includes the contacts' (its finite
difference through the constraint solver, solved to :data:`SOLVER_TOLERANCE`
from a cold start at each posture, so that it depends on the posture
alone), and the stability analysis starts from there. Refusing such a model
would refuse the arms users bring (arm26 as MyoConverter writes it has nine
contacts at rest); ignoring the contacts said "offset 0 mm" of a run that
drifts. Where no constraint force acts, F is the sum above without its last
term, bit for bit. :meth:`ModelField.contacts` names the contacts that act
at a posture, for the messages. The potential V adds the constraint force's
work along the straight path from the first posture asked (16-point
Gauss-Legendre), a potential only where that force is conservative (soft
normal contacts; friction holds nothing at rest in MuJoCo's soft contact
model, whose steady friction force vanishes).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

__all__ = [
    "SOLVER_TOLERANCE",
    "STEP",
    "Contact",
    "ModelField",
    "acting_contacts",
    "can_constrain",
    "constraint_force",
    "contact_text",
    "derivative",
    "solver_model",
]

#: Step of the finite differences of MuJoCo quantities, rad.
STEP = 1e-3
#: The constraint solver's tolerance for the static forces (MuJoCo's ``opt.tolerance``).
SOLVER_TOLERANCE = 1e-14
#: ... and its largest number of iterations there.
SOLVER_ITERATIONS = 1000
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


def solver_model(model):
    """A copy of ``model`` whose constraint solver runs to :data:`SOLVER_TOLERANCE` (or ``model``).

    A model that can have no constraint row is returned as it is.
    """
    if not can_constrain(model):
        return model
    out = copy.copy(model)
    out.opt.tolerance = SOLVER_TOLERANCE
    out.opt.iterations = max(int(out.opt.iterations), SOLVER_ITERATIONS)
    out.opt.ls_tolerance = min(float(out.opt.ls_tolerance), 1e-6)
    return out


def can_constrain(model) -> bool:
    """Whether ``model`` can have a constraint row at all: geoms that collide, pairs, equalities, limits."""
    if model.npair or model.neq:
        return True
    if np.any(model.jnt_limited) or (model.ntendon and np.any(model.tendon_limited)):
        return True
    if np.any(model.dof_frictionloss) or (model.ntendon and np.any(model.tendon_frictionloss)):
        return True
    return bool(np.any((model.geom_contype != 0) | (model.geom_conaffinity != 0)))


def constraint_force(mujoco, model, data) -> np.ndarray | None:
    """qfrc_constraint (N m) of ``data`` after ``mj_fwdPosition``, velocity and actuation; None if zero.

    The solver starts cold (zero warm start), so the force depends on the
    state alone.
    """
    if data.nefc == 0:
        return None
    mujoco.mj_fwdAcceleration(model, data)
    data.qacc_warmstart[:] = 0.0
    mujoco.mj_fwdConstraint(model, data)
    force = data.qfrc_constraint
    return force.copy() if np.any(force != 0.0) else None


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
        self._solver = solver_model(self.model)
        self._reference = None
        self._reference_theta = None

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
        """F(theta) = qfrc_actuator + qfrc_passive - qfrc_bias (+ qfrc_constraint if any), N m, at rest.

        See the module docstring.
        """
        self._set(theta)
        d = self.data
        F = d.qfrc_actuator + d.qfrc_passive - d.qfrc_bias
        constraint = constraint_force(self._mujoco, self._solver, d)
        return F if constraint is None else F + constraint

    def constraint(self, theta) -> np.ndarray:
        """The constraint force at rest under the held tensions at ``theta`` (rad), N m (zero if none)."""
        self._set(theta)
        constraint = constraint_force(self._mujoco, self._solver, self.data)
        return np.zeros(self.model.nv) if constraint is None else constraint

    def contacts(self, theta) -> list[Contact]:
        """The contacts that push at rest under the held tensions at ``theta`` (rad), strongest first."""
        self._set(theta)
        if constraint_force(self._mujoco, self._solver, self.data) is None:
            return []
        return acting_contacts(self._mujoco, self._solver, self.data)

    def contact_text(self, theta, where: str = "theta_d") -> str:
        """One line naming the contacts that act at ``theta`` (rad) and their torque, or ""."""
        return contact_text(self.contacts(theta), where)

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
        theta = np.asarray(theta, dtype=float)
        if self._reference_theta is None:
            self._reference_theta = theta.copy()
        if self._solver is not self.model:
            # the constraint force's work along the straight path from the first posture asked
            step = theta - self._reference_theta
            work = 0.0
            for x, w in zip(nodes, weights, strict=True):
                q = self._reference_theta + 0.5 * (1.0 + x) * step
                work += 0.5 * w * float(self.constraint(q) @ step)
            v -= work
        for i, (q, q0) in enumerate(zip(lengths, self._reference, strict=True)):
            if not self.is_hill:
                v += self.desired[i] * (q - q0)
                continue
            half, mid = 0.5 * (q - q0), 0.5 * (q + q0)
            v += half * sum(w * self.tension(i, mid + half * x) for x, w in zip(nodes, weights, strict=True))
        return v


@dataclass(frozen=True)
class Contact:
    """A contact that pushes at rest.

    Attributes
    ----------
    geoms : (str, str)
        The two geoms' names (``geom N`` for an unnamed one).
    bodies : (str, str)
        The bodies they belong to (``body N`` for an unnamed one).
    normal : float
        The contact's normal force, N.
    torque : (nv,) array
        The joint torque of this contact's force, N m.
    """

    geoms: tuple[str, str]
    bodies: tuple[str, str]
    normal: float
    torque: np.ndarray

    def label(self) -> str:
        """``body/body (geoms 'a', 'b')``."""
        return f"{self.bodies[0]}/{self.bodies[1]} (geoms {self.geoms[0]!r}, {self.geoms[1]!r})"


_CONTACT_TYPES = ("mjCNSTR_CONTACT_FRICTIONLESS", "mjCNSTR_CONTACT_PYRAMIDAL", "mjCNSTR_CONTACT_ELLIPTIC")


def _name(mujoco, model, kind, i: int, what: str) -> str:
    return mujoco.mj_id2name(model, kind, int(i)) or f"{what} {int(i)}"


def acting_contacts(mujoco, model, data) -> list[Contact]:
    """The contacts of ``data`` (after a forward pass) whose force is not zero, strongest torque first."""
    kinds = {int(getattr(mujoco.mjtConstraint, k)) for k in _CONTACT_TYPES}
    obj = mujoco.mjtObj
    out = []
    wrench = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        adr = int(c.efc_address)
        if adr < 0 or int(data.efc_type[adr]) not in kinds:
            continue
        rows = (
            int(c.dim)
            if int(data.efc_type[adr]) != int(mujoco.mjtConstraint.mjCNSTR_CONTACT_PYRAMIDAL)
            else max(1, 2 * (int(c.dim) - 1))
        )
        force = np.zeros(data.nefc)
        force[adr : adr + rows] = data.efc_force[adr : adr + rows]
        if not np.any(force != 0.0):
            continue
        torque = np.zeros(model.nv)
        mujoco.mj_mulJacTVec(model, data, torque, force)
        mujoco.mj_contactForce(model, data, i, wrench)
        g = (int(c.geom[0]), int(c.geom[1]))
        out.append(
            Contact(
                geoms=tuple(_name(mujoco, model, obj.mjOBJ_GEOM, k, "geom") for k in g),
                bodies=tuple(_name(mujoco, model, obj.mjOBJ_BODY, model.geom_bodyid[k], "body") for k in g),
                normal=float(wrench[0]),
                torque=torque,
            )
        )
    out.sort(key=lambda k: -float(np.abs(k.torque).sum()))
    return out


def contact_text(contacts, where: str = "theta_d") -> str:
    """One line naming ``contacts`` (:func:`acting_contacts`) and their summed torque, or ""."""
    if not contacts:
        return ""
    total = np.sum([k.torque for k in contacts], axis=0)
    shown = contacts[:4]
    more = f" and {len(contacts) - len(shown)} more" if len(contacts) > len(shown) else ""
    which = ", ".join(f"{k.label()} {k.normal:.3g} N" for k in shown) + more
    n = len(contacts)
    return (
        f"{n} contact{'s' if n > 1 else ''} act{'' if n > 1 else 's'} at {where}: {which}; "
        f"together {np.round(total, 3).tolist()} N m at the joints, which the field, its equilibrium "
        "and stiffness include"
    )
