"""The geometry and statics of a :class:`~musculo.mujoco.chain_model.ChainModel`, in its coordinates z.

Every quantity is MuJoCo's, at a posture given by the independent joints z
(rad, or m for a slide) with the coupled joints where their equalities put
them (q = q(z)) and the arm at rest:

* the end point x (m, world frame) and its Jacobian J = dx/dz (3, n);
* the moment arms W = -dl/dz (n, m), l the actuators' lengths (m): the
  joint torques of tensions u are W u;
* the generalised force the muscles must supply at rest, g = T^T
  (qfrc_bias - qfrc_passive) (n,), with T = dq/dz (nv, n): gravity and the
  model's springs; equality forces are orthogonal to T and drop out;
* each muscle's passive force P(l) and full active force A(l) at zero
  velocity (N), from MuJoCo's own curves (``mju_muscleGain``,
  ``mju_muscleBias``): a tension between P and P + A is one an activation
  in [0, 1] produces; an ideal tension source has P = 0 and A its largest
  pull (inf without a control range).

:meth:`ChainGeometry.stiffness_terms` writes the feed-forward's stiffness at
a posture as an affine function of the tensions, for held activations
(SPEC sec. 13): K(u) = K0 + sum_i u_i Ku[i].
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import PlantError
from .chain_model import ChainModel
from .mjcf import require_mujoco

__all__ = ["ChainGeometry", "Statics"]

#: Step of the central differences of the stiffness terms, rad (or m).
FD_STEP = 1e-5


class Statics:
    """What :meth:`ChainGeometry.statics` measures at one posture (see the module's docstring).

    Attributes
    ----------
    z : (n,) independent joints, rad. q : (nq,) every joint. x : (3,) end point, m.
    J : (3, n). W : (n, m), m. lengths : (m,), m. g : (n,), N m.
    passive, active : (m,) N, at zero velocity.
    """

    __slots__ = ("J", "W", "active", "g", "lengths", "passive", "q", "x", "z")

    def __init__(self, **kw):
        for k, v in kw.items():
            setattr(self, k, v)


class ChainGeometry:
    """MuJoCo's geometry of a chain model at any posture z (one ``MjData`` of its own).

    Parameters
    ----------
    chain : ChainModel
        The model.
    model : mujoco.MjModel, optional
        Another compiled model of the same layout (e.g. believed masses); default ``chain.model``.
    """

    def __init__(self, chain: ChainModel, model=None):
        self.mujoco = mujoco = require_mujoco()
        self.chain = chain
        self.model = m = chain.model if model is None else model
        self.data = mujoco.MjData(m)
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name) for name in chain.joints]
        self.qadr = np.array([m.jnt_qposadr[j] for j in jid], dtype=np.int64)
        self.dadr = np.array([m.jnt_dofadr[j] for j in jid], dtype=np.int64)
        self.site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, chain.end_site)
        # couplings: joint1 = y0 + c0 + c1 d + ... + c4 d^4, d = joint2 - x0
        self.couplings = []
        index = {int(j): k for k, j in enumerate(jid)}
        for e in range(m.neq):
            if int(m.eq_type[e]) != int(mujoco.mjtEq.mjEQ_JOINT) or not m.eq_active0[e]:
                continue
            j1, j2 = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
            coef = np.array(m.eq_data[e, :5], dtype=float)
            self.couplings.append(
                (
                    int(m.jnt_qposadr[j1]),
                    int(m.jnt_dofadr[j1]),
                    float(m.qpos0[m.jnt_qposadr[j1]]),
                    index.get(j2, -1),
                    float(m.qpos0[m.jnt_qposadr[j2]]) if j2 >= 0 else 0.0,
                    coef,
                )
            )
        lo, hi = [], []
        for j in jid:
            if m.jnt_limited[j]:
                lo.append(float(m.jnt_range[j, 0]))
                hi.append(float(m.jnt_range[j, 1]))
            else:
                lo.append(-math.inf)
                hi.append(math.inf)
        #: (n,) lower and upper joint limits of z (rad; +-inf where unlimited).
        self.lower, self.upper = np.array(lo), np.array(hi)
        self.muscle = np.array(chain.is_muscle, dtype=bool)

    @property
    def n(self) -> int:
        """Independent joints."""
        return len(self.qadr)

    def default(self) -> np.ndarray:
        """(n,) the model's default angles of the independent joints (``qpos0``), rad."""
        return np.array(self.model.qpos0[self.qadr], dtype=float)

    def qpos(self, z) -> np.ndarray:
        """(nq,) every joint's position at ``z``: the coupled joints where their equalities put them."""
        q = np.array(self.model.qpos0, dtype=float)
        z = np.asarray(z, dtype=float)
        q[self.qadr] = z
        for adr1, _, y0, k, x0, c in self.couplings:
            d = (z[k] - x0) if k >= 0 else 0.0
            q[adr1] = y0 + c[0] + d * (c[1] + d * (c[2] + d * (c[3] + d * c[4])))
        return q

    def coupling(self, z) -> np.ndarray:
        """(nv, n) T = dq/dz at ``z`` (the coupled joints' rows from their polynomials)."""
        T = np.zeros((self.model.nv, self.n))
        T[self.dadr, np.arange(self.n)] = 1.0
        z = np.asarray(z, dtype=float)
        for _, dof1, _, k, x0, c in self.couplings:
            if k >= 0:
                d = z[k] - x0
                T[dof1, k] = c[1] + d * (2 * c[2] + d * (3 * c[3] + d * 4 * c[4]))
        return T

    def end_point(self, z) -> np.ndarray:
        """(3,) the end point at ``z``, m (world frame)."""
        mj, m, d = self.mujoco, self.model, self.data
        d.qpos[:] = self.qpos(z)
        mj.mj_kinematics(m, d)
        return np.array(d.site_xpos[self.site])

    def end_and_jacobian(self, z) -> tuple[np.ndarray, np.ndarray]:
        """The end point (3,) m and its Jacobian dx/dz (3, n) at ``z``."""
        mj, m, d = self.mujoco, self.model, self.data
        d.qpos[:] = self.qpos(z)
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        jacp = np.zeros((3, m.nv))
        mj.mj_jacSite(m, d, jacp, None, self.site)
        return np.array(d.site_xpos[self.site]), jacp @ self.coupling(z)

    def statics(self, z) -> Statics:
        """Everything of the module's docstring at posture ``z``, the arm at rest."""
        mj, m, d = self.mujoco, self.model, self.data
        q = self.qpos(z)
        d.qpos[:] = q
        d.qvel[:] = 0.0
        d.act[:] = 0.0
        d.ctrl[:] = 0.0
        mj.mj_forward(m, d)
        T = self.coupling(z)
        jacp = np.zeros((3, m.nv))
        mj.mj_jacSite(m, d, jacp, None, self.site)
        moment = np.zeros((m.nu, m.nv))
        mj.mju_sparse2dense(moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
        lengths = np.array(d.actuator_length)
        passive, active = self.forces(lengths)
        return Statics(
            z=np.array(z, dtype=float),
            q=q,
            x=np.array(d.site_xpos[self.site]),
            J=jacp @ T,
            W=-(moment @ T).T,
            lengths=lengths,
            g=T.T @ (np.array(d.qfrc_bias) - np.array(d.qfrc_passive)),
            passive=passive,
            active=active,
        )

    def forces(self, lengths, velocities=None) -> tuple[np.ndarray, np.ndarray]:
        """(m,) passive force P and full active force A (N) of each actuator at ``lengths`` (m).

        Parameters
        ----------
        lengths : (m,) actuator lengths, m.
        velocities : (m,) actuator velocities, m/s; default zero.

        Returns
        -------
        (passive, active) : N. An ideal tension source: 0, and its largest pull (inf without a
        control range).
        """
        mj, m = self.mujoco, self.model
        vel = np.zeros(m.nu) if velocities is None else np.asarray(velocities, dtype=float)
        P = np.zeros(m.nu)
        A = np.zeros(m.nu)
        for i in range(m.nu):
            if self.muscle[i]:
                lr = np.array(m.actuator_lengthrange[i])
                acc0 = float(m.actuator_acc0[i])
                A[i] = -mj.mju_muscleGain(lengths[i], vel[i], lr, acc0, m.actuator_gainprm[i, :9])
                P[i] = -mj.mju_muscleBias(lengths[i], lr, acc0, m.actuator_biasprm[i, :9])
            else:
                gain = float(m.actuator_gainprm[i, 0])
                if m.actuator_ctrllimited[i]:
                    lo, hi = (float(v) for v in m.actuator_ctrlrange[i])
                    A[i] = max(-gain * lo, -gain * hi, 0.0)
                else:
                    A[i] = math.inf
        return P, A

    def activation_range(self) -> tuple[np.ndarray, np.ndarray]:
        """(m,) each muscle's lowest and highest activation: its control range if limited, else 0 and 1."""
        m = self.model
        lo, hi = np.zeros(m.nu), np.ones(m.nu)
        for i in range(m.nu):
            if self.muscle[i] and m.actuator_ctrllimited[i]:
                lo[i] = max(0.0, float(m.actuator_ctrlrange[i, 0]))
                hi[i] = min(1.0, float(m.actuator_ctrlrange[i, 1]))
        return lo, hi

    def ctrl_per_newton(self) -> np.ndarray:
        """(m,) ctrl per newton of tension of each ideal tension source (0 for a muscle)."""
        m = self.model
        return np.where(self.muscle, 0.0, -1.0 / np.where(self.muscle, 1.0, m.actuator_gainprm[:, 0]))

    def stiffness_terms(self, z, step: float = FD_STEP, *, own: bool = True):
        """K0 (n, n) and Ku (m, n, n): K(u) = K0 + sum_i u_i Ku[i], the stiffness -d tau_net / dz at ``z``.

        With each muscle's activation held at a_i = (u_i - P_i) / A_i (the
        activations that give tensions u at ``z``), its tension at length l
        is t_i(l) = a_i A_i(l) + P_i(l); tau_net = W t - g. By central
        differences of W, A, P and g in z (step ``step``):
        K = -sum_i t_i dW_i/dz + W diag(dt/dl) W^T + dg/dz, with
        dt_i/dl = (u_i - P_i) A_i'/A_i + P_i', affine in u. An ideal tension
        source keeps its tension: only its moment arm's gradient counts.
        With ``own`` False every muscle is taken as such a source (its tension
        converted every sample at the current length: the ``inverse``
        mapping), which drops the muscles' own force-length stiffness.

        Parameters
        ----------
        z : (n,) the posture, rad.
        step : the central differences' step, rad.
        own : include the muscles' own force-length stiffness (held activations).

        Returns
        -------
        (K0, Ku) : N m/rad and m/rad.
        """
        z = np.asarray(z, dtype=float)
        n = self.n
        base = self.statics(z)
        mm = base.W.shape[1]
        dW = np.zeros((mm, n, n))  # dW[i, :, k] = d W[:, i] / dz_k
        dg = np.zeros((n, n))
        dl = -base.W.T  # (m, n): dl/dz
        for k in range(n):
            e = np.zeros(n)
            e[k] = step
            hi, lo = self.statics(z + e), self.statics(z - e)
            dW[:, :, k] = ((hi.W - lo.W) / (2 * step)).T
            dg[:, k] = (hi.g - lo.g) / (2 * step)
        # dA/dl, dP/dl along each muscle's own length
        h = 1e-6
        P1, A1 = self.forces(base.lengths + h)
        P0, A0 = self.forces(base.lengths - h)
        with np.errstate(invalid="ignore"):
            dA = np.where(self.muscle, (A1 - A0) / (2 * h), 0.0)
            dP = np.where(self.muscle, (P1 - P0) / (2 * h), 0.0)
        K0 = dg.copy()
        Ku = np.zeros((mm, n, n))
        W = base.W
        for i in range(mm):
            Ku[i] = -dW[i]
            if own and self.muscle[i] and base.active[i] > 0:
                ratio = dA[i] / base.active[i]
                # -W_i (dt_i/dl)(dl_i/dz) = +(dt_i/dl) W_i W_i^T, as dl_i/dz = -W_i^T
                Ku[i] += ratio * np.outer(W[:, i], -dl[i])
                K0 += (dP[i] - base.passive[i] * ratio) * np.outer(W[:, i], -dl[i])
        return K0, Ku

    def check_posture(self, z, *, name: str) -> np.ndarray:
        """``z`` as (n,) floats inside every joint's range (coupled joints' too), or a one-line refusal.

        Parameters
        ----------
        z : (n,) the posture, rad.
        name : the field that gave it.

        Returns
        -------
        (n,) floats.

        Raises
        ------
        PlantError
            A joint outside its range, named.
        """
        z = np.asarray(z, dtype=float)
        for k, joint in enumerate(self.chain.joints):
            if not self.lower[k] - 1e-9 <= z[k] <= self.upper[k] + 1e-9:
                raise PlantError(
                    f"joint {joint!r} at {z[k]:.4g} rad is outside its range "
                    f"[{self.lower[k]:.4g}, {self.upper[k]:.4g}]",
                    field=name,
                )
        q = self.qpos(z)
        mj, m = self.mujoco, self.model
        for j in range(m.njnt):
            if m.jnt_limited[j] and int(m.jnt_type[j]) in (2, 3):
                v = q[m.jnt_qposadr[j]]
                lo, hi = m.jnt_range[j]
                if not lo - 1e-6 <= v <= hi + 1e-6:
                    joint = mj.mj_id2name(m, mj.mjtObj.mjOBJ_JOINT, j)
                    raise PlantError(
                        f"coupled joint {joint!r} would be at {v:.4g} rad, "
                        f"outside its range [{lo:.4g}, {hi:.4g}]",
                        field=name,
                    )
        return z

    def inverse_kinematics(self, xd, start, *, name: str = "task.xd", tol: float = 1e-6) -> np.ndarray:
        """The posture (n,) inside the joint ranges closest to ``start`` whose end point is ``xd``.

        Minimises |z - start|^2 subject to x(z) = xd and the ranges of every
        joint (SLSQP, from ``start`` and from the centre of the ranges).

        Parameters
        ----------
        xd : (3,) the end point, m (world frame).
        start : (n,) the posture to stay close to, rad.
        name : the field that gave ``xd``.
        tol : the largest end-point error accepted, m.

        Returns
        -------
        (n,) rad.

        Raises
        ------
        PlantError
            When no posture inside the ranges reaches ``xd`` (the closest distance given).
        """
        from scipy.optimize import minimize

        xd = np.asarray(xd, dtype=float)
        start = np.asarray(start, dtype=float)
        bounds = [
            (None if not math.isfinite(a) else a, None if not math.isfinite(b) else b)
            for a, b in zip(self.lower, self.upper, strict=True)
        ]

        # the world axes the chain moves the end point along: a planar chain's normal is left out, as
        # its row of J is zero everywhere and would make the constraints' Jacobian singular
        J0 = self.end_and_jacobian(start)[1]
        rows = np.linalg.norm(J0, axis=1) > 1e-9 * max(1.0, float(np.abs(J0).max()))

        def residual(z):
            return (self.end_point(z) - xd)[rows]

        def jac(z):
            return self.end_and_jacobian(z)[1][rows]

        coupled = self._coupled_ranges()

        def range_margin(z):
            q = self.qpos(z)
            return (
                np.array([v for adr, lo, hi in coupled for v in (q[adr] - lo, hi - q[adr])])
                if coupled
                else None
            )

        constraints = [{"type": "eq", "fun": residual, "jac": jac}]
        if coupled:
            constraints.append({"type": "ineq", "fun": range_margin})
        best, best_err = None, math.inf
        centre = np.where(
            np.isfinite(self.lower) & np.isfinite(self.upper), (self.lower + self.upper) / 2, start
        )
        for guess in (start, centre):
            guess = np.clip(guess, self.lower, self.upper)
            res = minimize(
                lambda z: float(np.sum((z - start) ** 2)),
                guess,
                jac=lambda z: 2 * (z - start),
                bounds=bounds,
                constraints=constraints,
                method="SLSQP",
                options={"maxiter": 500, "ftol": 1e-12},
            )
            err = float(np.linalg.norm(self.end_point(res.x) - xd))
            if err < tol and (best is None or np.sum((res.x - start) ** 2) < np.sum((best - start) ** 2)):
                best, best_err = res.x, err
            best_err = min(best_err, err)
        if best is None:
            raise PlantError(
                f"no posture inside the joint ranges puts {self.chain.end_site!r} at "
                f"{_fmt(xd)} m (closest found {best_err * 1000:.3g} mm away)",
                field=name,
            )
        return np.clip(best, self.lower, self.upper)

    def _coupled_ranges(self):
        m = self.model
        out = []
        for adr1, *_ in self.couplings:
            j = int(np.nonzero(m.jnt_qposadr == adr1)[0][0])
            if m.jnt_limited[j]:
                out.append((adr1, float(m.jnt_range[j, 0]), float(m.jnt_range[j, 1])))
        return out

    def contacts(self, z) -> list[str]:
        """The contacts MuJoCo finds at posture ``z`` (geom pairs, with their penetration in mm)."""
        mj, m, d = self.mujoco, self.model, self.data
        d.qpos[:] = self.qpos(z)
        d.qvel[:] = 0.0
        mj.mj_forward(m, d)
        out = []
        for c in d.contact[: d.ncon]:
            if c.exclude != 0:
                continue
            a = mj.mj_id2name(m, mj.mjtObj.mjOBJ_GEOM, c.geom1) or f"geom {c.geom1}"
            b = mj.mj_id2name(m, mj.mjtObj.mjOBJ_GEOM, c.geom2) or f"geom {c.geom2}"
            out.append(f"{a}-{b} ({-c.dist * 1000:.3g} mm deep)")
        return out


def _fmt(v) -> str:
    return "(" + ", ".join(f"{float(x):.4g}" for x in v) + ")"
