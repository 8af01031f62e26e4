"""The exact local stability of the sampled, delayed closed loop on a chain arm: :func:`chain_stability`.

The map analysed is the compiled loop's (:mod:`musculo.mujoco._chain_loop`),
one control sample at a time, about its equilibrium (SPEC sec. 13):

* Equilibrium. The arm at rest at z*, the integral at I*, the tensions
  alpha* = u_f - J_hat(z*) f*, f* = Kp e(z*) + Ki I*. Unknowns (z, f), n + d
  equations: the net torque W(z) t - g(z) = 0, t the tensions the loop's
  mapping gives at zero speed (held: the held activations' tensions plus
  alpha - u_f; inverse and tension sources: alpha); and on every axis with
  Ki > 0 the integral at rest, e(z) = 0, on an axis with Ki = 0 the
  proportional force f = Kp e(z). With exact masses this is z* = z_d, f* = 0.
  It is solved with ``scipy.optimize.root`` from (z_d, 0); when that fails the
  result says so (no equilibrium) and carries no eigenvalues. The feed-forward
  alone (``kind = "feedforward"``: no measurement, no delay line) is analysed
  too: its equilibrium is where the held activations rest the arm.
* Plant. MuJoCo's state s = (qpos, qvel, act) in tangent space (2 nv + na),
  one step linearised by ``mjd_transitionFD`` (centred), ``substeps`` steps
  with the controls held composed: A_S = A^S, B_S = sum_i A^i B (for the RK4
  integrator, which it does not support: central differences of the
  ``substeps`` steps).
* Controller. The measurement at sample k enters the delay line; the tensions
  at sample k come from the one of sample k - D and the integral (a left
  sum: I_{k+1} = I_k + Ts e_{k-D}); the controls from the tensions and the
  current lengths and speeds. The three maps (controls of state and tensions,
  tensions of the delayed state, the error of the delayed state) are
  central differences of the loop's own formulas written in Python, the
  output limit v included; J_hat's dependence on the delayed posture counts
  wherever f* != 0. A muscle whose activation sits on a bound (0 or 1) at the
  equilibrium is a kink of the map: it is linearised as not clipped (the
  side inside the bounds) and named in the result (``at_bounds``).
* Closed loop. X_k = [ds_k, dI_k, w_{k-1}, ..., w_{k-D}], w = Wr ds the
  delayed outputs' minimal coordinates (the rank r of the map from ds to the
  integral's error and the tensions: 2 d with f* = 0), dimension
  2 nv + na + d_I + D r. Its spectral radius decides: stable iff < 1. Small
  loops are solved densely (all eigenvalues); large ones with ARPACK
  (``scipy.sparse.linalg.eigs``) on the operator, for the few largest in
  magnitude. The integral enters in the directions the delayed error moves
  only: one along an axis the end point cannot move (e.g. out of a planar
  arm's plane) never changes, an eigenvalue 1 that nothing excites.

MuJoCo's muscles activate and deactivate with different time constants
(``dynprm`` 0 and 1); without ``tausmooth`` the switch between them at
ctrl = act is a kink at every rest, where no linearisation is exact. The
verdict is then the centred one (the mean of the two rates: the first
harmonic of a small oscillation), bracketed by the loop with every such
muscle on one side: deactivation made as fast as activation at its
activation ("activating"), or activation as slow as deactivation
("deactivating").

Each dominant mode is reported by its eigenvalue, its frequency
|angle| / (2 pi Ts) (Hz), its factor per sample |lambda| and the independent
joints that move most in it (its eigenvector's joint part, each joint at
least 0.3 of the largest).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..files import write_text
from ._chain_loop import HELD, JOINT, MIN_GAIN, NONE, TASK
from .chain_geometry import ChainGeometry
from .chain_model import ChainModel
from .chain_run import ChainDesign, prepare_chain
from .mjcf import require_mujoco

__all__ = ["ChainMode", "ChainStability", "DENSE_LIMIT", "chain_stability"]

#: Closed-loop dimensions up to which every eigenvalue is computed densely; above, ARPACK.
DENSE_LIMIT = 800
#: Central differences' steps: the state (rad, rad/s, activation) and the tensions (N, relative).
STATE_STEP = 1e-6
TENSION_STEP = 1e-6
#: Singular values (relative to the largest) below which the delayed outputs' map has no rank:
#: above the central differences' rounding (~1e-10).
RANK_TOL = 1e-7
#: mjd_transitionFD's step.
TRANSITION_STEP = 1e-6
#: The equilibrium's residual (N m, m) above which it is not found.
ROOT_TOL = 1e-7
#: A joint moves in a mode if its share of the eigenvector is at least this much of the largest.
JOINT_SHARE = 0.3
_KINDS = {NONE: "none", TASK: "task", JOINT: "joint"}
#: The two sides of a muscle's activation dynamics' kink at rest.
SIDES = ("activating", "deactivating")


@dataclass(frozen=True)
class ChainMode:
    """One eigenvalue of the closed loop's sample map and what moves in it.

    Attributes
    ----------
    eigenvalue : complex
        Per sample.
    frequency_hz : float
        |angle(eigenvalue)| / (2 pi Ts), Hz.
    factor : float
        |eigenvalue|: the mode's amplitude ratio per sample.
    joints : tuple of str
        The independent joints that move most, largest first.
    shares : tuple of float
        Their share of the eigenvector's joint part (the largest is 1).
    """

    eigenvalue: complex
    frequency_hz: float
    factor: float
    joints: tuple
    shares: tuple

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON."""
        return {
            "eigenvalue": [float(self.eigenvalue.real), float(self.eigenvalue.imag)],
            "factor_per_sample": self.factor,
            "frequency_hz": self.frequency_hz,
            "joints": list(self.joints),
            "shares": list(self.shares),
        }


@dataclass(frozen=True, eq=False)
class ChainStability:
    """The local stability of a chain scenario's closed loop about its equilibrium.

    Attributes
    ----------
    scenario, model : str
    joints, muscles : tuple of str
    feedback : str
        ``"task"``, ``"joint"`` or ``"none"`` (the feed-forward alone).
    activation : str
        ``"held"`` or ``"inverse"``.
    delay_samples : int
        D.
    period : float
        Ts, s.
    substeps : int
    design : ChainDesign
    found : bool
        Whether the equilibrium was found.
    reason : str
        Why not ("" when it was).
    z_eq : (n,) rad. x_eq : (3,) m. integral_eq : (d,) the integral I* (m s or rad s).
    tension_eq : (m,) N
        alpha*, the tensions the loop commands there.
    ctrl_eq : (m,)
        The controls there.
    v_eq : float
        The output limit there (1: not limiting).
    at_bounds : tuple of str
        The muscles whose activation sits on 0 or 1 there (kinks of the map).
    drift : float
        The largest change of the state over one sample from the equilibrium (a check: ~0).
    equality_offset : float
        How far MuJoCo's rest puts any joint from where the couplings q(z) put it, rad (soft
        equalities hold under load only slightly violated; 0 without couplings).
    dimension : int
        Of the closed-loop state X.
    method : str
        ``"dense"`` or ``"arnoldi"``.
    eigenvalues : (k,) complex
        Every eigenvalue (dense) or the largest in magnitude found (ARPACK), largest first.
    radius : float or None
        The spectral radius (None without an equilibrium).
    modes : tuple of ChainMode
        The dominant ones (one of each conjugate pair), largest first.
    switching : tuple of str
        The muscles whose activation dynamics switch at rest (MuJoCo's ``tausmooth`` 0:
        activation and deactivation have different time constants, a kink at ctrl = act).
    sides : dict
        With any: ``"activating"`` and ``"deactivating"`` -> the dominant ChainMode of the loop
        with every such muscle on that side of its kink (the bracket of the verdict).
    seconds : float
        The analysis' wall time, s.
    """

    scenario: str
    model: str
    joints: tuple
    muscles: tuple
    feedback: str
    activation: str
    delay_samples: int
    period: float
    substeps: int
    design: ChainDesign
    found: bool
    reason: str
    z_eq: np.ndarray | None
    x_eq: np.ndarray | None
    integral_eq: np.ndarray | None
    tension_eq: np.ndarray | None
    ctrl_eq: np.ndarray | None
    v_eq: float | None
    at_bounds: tuple
    drift: float | None
    equality_offset: float | None
    dimension: int
    method: str
    eigenvalues: np.ndarray
    radius: float | None
    modes: tuple = field(default=())
    switching: tuple = field(default=())
    sides: dict = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def stable(self) -> bool:
        """Whether the equilibrium exists and the spectral radius is below 1."""
        return self.found and self.radius is not None and self.radius < 1.0

    def summary(self) -> str:
        """A few lines: the equilibrium, the verdict, the dominant modes."""
        head = (
            f"{self.scenario} on {self.model}: {self.feedback} feedback, {self.activation} activations, "
            f"D = {self.delay_samples} samples of {1e3 * self.period:g} ms"
        )
        if not self.found:
            return f"{head}\n  no equilibrium: {self.reason}"
        err = float(np.linalg.norm(self.x_eq - self.design.xd))
        lines = [
            head,
            f"  equilibrium {1e3 * err:.3g} mm from the target, "
            f"|I*| = {np.linalg.norm(self.integral_eq):.3g}, "
            f"v = {self.v_eq:.4g}, couplings off by {self.equality_offset:.2g} rad, drift {self.drift:.2g}",
        ]
        if self.at_bounds:
            shown = ", ".join(self.at_bounds[:6]) + (", ..." if len(self.at_bounds) > 6 else "")
            lines.append(
                f"  {len(self.at_bounds)} muscles at an activation bound there ({shown}): "
                "linearised as not clipped"
            )
        verdict = "STABLE" if self.stable else "NOT stable"
        lines.append(
            f"  {verdict}: spectral radius {self.radius:.6f} per sample "
            f"({self.dimension} states, {self.method}, {self.seconds:.1f} s)"
        )
        if self.sides:
            a, d = self.sides["activating"], self.sides["deactivating"]
            lines.append(
                f"  {len(self.switching)} muscles' activation dynamics switch at rest (tausmooth 0): "
                f"the central linearisation above; all activating {a.factor:.6f} at {a.frequency_hz:.4g} Hz, "
                f"all deactivating {d.factor:.6f} at {d.frequency_hz:.4g} Hz"
            )
        for mode in self.modes:
            lam = mode.eigenvalue
            lines.append(
                f"    |lambda| {mode.factor:.6f}  {mode.frequency_hz:8.4g} Hz  "
                f"({lam.real:+.6f}{lam.imag:+.6f}j)  {', '.join(mode.joints) or '-'}"
            )
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON, SI units."""

        def plain(v):
            return None if v is None else [float(x) for x in v]

        return {
            "scenario": self.scenario,
            "model": self.model,
            "joints": list(self.joints),
            "feedback": self.feedback,
            "activation": self.activation,
            "delay_samples": self.delay_samples,
            "period_s": self.period,
            "substeps": self.substeps,
            "found": self.found,
            "reason": self.reason,
            "theta_eq_rad": None
            if self.z_eq is None
            else dict(zip(self.joints, (float(x) for x in self.z_eq), strict=True)),
            "x_eq_m": plain(self.x_eq),
            "xd_m": plain(self.design.xd),
            "integral_eq": plain(self.integral_eq),
            "tension_eq_N": plain(self.tension_eq),
            "ctrl_eq": plain(self.ctrl_eq),
            "v_eq": self.v_eq,
            "at_bounds": list(self.at_bounds),
            "drift": self.drift,
            "equality_offset_rad": self.equality_offset,
            "dimension": self.dimension,
            "method": self.method,
            "stable": self.stable,
            "spectral_radius": self.radius,
            "modes": [m.to_dict() for m in self.modes],
            "switching": list(self.switching),
            "sides": {k: v.to_dict() for k, v in self.sides.items()},
            "eigenvalues": [[float(z.real), float(z.imag)] for z in self.eigenvalues],
        }

    def save(self, folder: str | Path) -> Path:
        """Write ``stability.json`` into ``folder`` (created), atomically.

        Parameters
        ----------
        folder : str or Path

        Returns
        -------
        Path
            The folder.
        """
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        write_text(out / "stability.json", json.dumps(self.to_dict(), indent=2) + "\n")
        return out

    def plot(self, path: str | Path | None = None):
        """The eigenvalues near the unit circle and the dominant modes; a matplotlib Figure.

        Parameters
        ----------
        path : str or Path, optional
            Where to save it (its suffix picks the format).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..figures.chain_stability import plot_chain_stability

        return plot_chain_stability(self, path=path)


class _Loop:
    """The loop's formulas at any state, in Python, on its own ``MjData`` (see the module's docstring)."""

    def __init__(self, prepared):
        self.mj = mj = require_mujoco()
        self.m = m = prepared.model
        self.d = mj.MjData(m)
        self.c = prepared.control
        self.G = ChainGeometry(prepared.chain, m)
        self.muscle = self.G.muscle
        self.cpn = self.G.ctrl_per_newton()
        self.ns = 2 * m.nv + m.na

    # -- the state ------------------------------------------------------------------------------
    def state(self, qpos, qvel, act) -> tuple:
        return np.array(qpos, dtype=float), np.array(qvel, dtype=float), np.array(act, dtype=float)

    def moved(self, s, ds) -> tuple:
        """The state ``s`` moved by the tangent vector ``ds``."""
        m = self.m
        qpos = np.array(s[0])
        self.mj.mj_integratePos(m, qpos, np.asarray(ds[: m.nv], dtype=float), 1.0)
        return qpos, s[1] + ds[m.nv : 2 * m.nv], s[2] + ds[2 * m.nv :]

    def geometry(self, qpos, qvel):
        """As the loop measures: z, z', x, J, W, lengths, speeds."""
        mj, m, d, G = self.mj, self.m, self.d, self.G
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        mj.mj_tendon(m, d)
        mj.mj_transmission(m, d)
        jacp = np.zeros((3, m.nv))
        mj.mj_jacSite(m, d, jacp, None, G.site)
        z = np.array(qpos[G.qadr])
        dz = np.array(qvel[G.dadr])
        T = G.coupling(z)
        moment = np.zeros((m.nu, m.nv))
        mj.mju_sparse2dense(moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
        return (
            z,
            dz,
            np.array(d.site_xpos[G.site]),
            jacp @ T,
            -(moment @ T).T,
            np.array(d.actuator_length),
            moment @ qvel,
        )

    def measure(self, qpos, qvel):
        """The frame the delay line holds: y, y', J_hat."""
        z, dz, x, J, W, _, _ = self.geometry(qpos, qvel)
        Wp = np.linalg.pinv(W)
        if self.c.feedback == TASK:
            return x, J @ dz, Wp @ J.T
        return z, dz, Wp

    def tensions(self, frame, integral) -> np.ndarray:
        """alpha from a delayed frame and the integral (before the output limit)."""
        c = self.c
        y, dy, jhat = frame
        return c.uf - jhat @ (c.kp * (y - c.yd) + c.kv * dy + c.ki * integral)

    def forces(self, lengths, speeds):
        """(m,) full active force A(l, l') and passive force P(l), as the loop calls MuJoCo."""
        mj, m = self.mj, self.m
        A = np.zeros(m.nu)
        P = np.zeros(m.nu)
        for a in range(m.nu):
            if self.muscle[a]:
                lr, acc0 = np.array(m.actuator_lengthrange[a]), float(m.actuator_acc0[a])
                A[a] = -mj.mju_muscleGain(lengths[a], speeds[a], lr, acc0, m.actuator_gainprm[a, :9])
                P[a] = -mj.mju_muscleBias(lengths[a], lr, acc0, m.actuator_biasprm[a, :9])
        return A, P

    def mapping(self, alpha, lengths, speeds, *, clip: bool = True):
        """The loop's output limit and mapping.

        Returns (ctrl, the actuators' forces at zero speed, v, the activations before clipping,
        the tensions commanded v alpha).
        """
        c = self.c
        A, P = self.forces(lengths, speeds)
        v = 1.0
        for a in range(len(alpha)):
            if self.muscle[a]:
                if c.mapping == HELD:
                    act = c.af[a] + ((alpha[a] - c.uf[a]) / A[a] if A[a] > MIN_GAIN else 0.0)
                    if act > 1.0:
                        v = min(v, 1.0 / act)
                elif A[a] > MIN_GAIN and alpha[a] > P[a] + A[a]:
                    v = min(v, (P[a] + A[a]) / alpha[a])
            elif alpha[a] > c.hi[a] and alpha[a] > 0.0:
                v = min(v, c.hi[a] / alpha[a])
        alpha = v * np.asarray(alpha, dtype=float)
        ctrl = np.empty(len(alpha))
        raw = np.empty(len(alpha))
        for a in range(len(alpha)):
            if self.muscle[a]:
                if c.mapping == HELD:
                    act = v * c.af[a] + ((alpha[a] - v * c.uf[a]) / A[a] if A[a] > MIN_GAIN else 0.0)
                elif A[a] > MIN_GAIN:
                    act = (alpha[a] - P[a]) / A[a]
                else:
                    act = 1.0 if alpha[a] > P[a] else 0.0
                raw[a] = act
                ctrl[a] = min(max(act, 0.0), 1.0) if clip else act
            else:
                raw[a] = alpha[a]
                ctrl[a] = (max(alpha[a], 0.0) if clip else alpha[a]) * self.cpn[a]
        tension = np.where(self.muscle, ctrl * A + P, ctrl / np.where(self.muscle, 1.0, self.cpn))
        return ctrl, tension, v, raw, alpha

    def act_of(self, ctrl) -> np.ndarray:
        """(na,) the activations at rest under ``ctrl``: each muscle's equal to its control."""
        m = self.m
        act = np.zeros(m.na)
        for a in range(m.nu):
            if m.actuator_actadr[a] >= 0:
                act[m.actuator_actadr[a]] = ctrl[a]
        return act

    # -- the equilibrium ------------------------------------------------------------------------
    def alpha_at(self, z, f):
        """alpha = u_f - J_hat(z) f at posture z, at rest."""
        if len(f) == 0:
            return np.array(self.c.uf, dtype=float)
        qpos = self.G.qpos(z)
        _, _, jhat = self.measure(qpos, np.zeros(self.m.nv))
        return self.c.uf - jhat @ f

    def net_torque(self, z, f):
        """W t - g at posture z, at rest, the loop commanding u_f - J_hat f."""
        s = self.G.statics(z)
        alpha = self.alpha_at(z, f)
        _, t, _, _, _ = self.mapping(alpha, s.lengths, np.zeros(self.m.nu))
        return s.W @ t - s.g

    def error(self, z) -> np.ndarray:
        """e = y - y_d at posture z."""
        y = self.G.end_point(z) if self.c.feedback == TASK else np.asarray(z, dtype=float)
        return y - self.c.yd


def _equilibrium(loop: _Loop, zd):
    """(z*, f*, reason): the closed loop's rest posture and feedback force, or why none was found."""
    from scipy.optimize import root

    c, n = loop.c, len(zd)
    if c.feedback == NONE:
        d = 0

        def fun(u):
            return loop.net_torque(u, np.zeros(0))
    else:
        d = len(c.yd)
        integrating = c.ki > 0

        def fun(u):
            z, f = u[:n], u[n:]
            e = loop.error(z)
            return np.concatenate([loop.net_torque(z, f), np.where(integrating, e, f - c.kp * e)])

    start = np.concatenate([zd, np.zeros(d)])
    if np.abs(fun(start)).max() < ROOT_TOL:
        return start[:n], start[n:], ""
    sol = root(fun, start, method="hybr", options={"xtol": 1e-13})
    left = float(np.abs(fun(sol.x)).max())
    if left > ROOT_TOL:
        return (
            None,
            None,
            (
                f"no equilibrium near the target: scipy.optimize.root did not converge "
                f"({sol.message.strip()}; residual {left:.3g})"
            ),
        )
    z = sol.x[:n]
    G = loop.G
    if np.any(z < G.lower - 1e-9) or np.any(z > G.upper + 1e-9):
        out = [j for k, j in enumerate(G.chain.joints) if not G.lower[k] - 1e-9 <= z[k] <= G.upper[k] + 1e-9]
        return None, None, f"the balance found puts {', '.join(out)} outside the joint ranges"
    return z, sol.x[n:], ""


def _rest(loop: _Loop, z, f):
    """MuJoCo's rest near posture ``z``: (qpos, f, reason), every joint free, qacc = 0.

    The equalities that couple joints are soft in MuJoCo: under load they hold only slightly
    violated, so the rest has every joint (not only q(z)) as unknown: nv + d equations, the
    accelerations zero and the integral's (or the proportional force's) condition.
    """
    from scipy.optimize import root

    mj, m, c = loop.mj, loop.m, loop.c
    q0 = loop.G.qpos(z)
    data = mj.MjData(m)
    d = len(f)

    def state(u):
        qpos = np.array(q0)
        mj.mj_integratePos(m, qpos, np.asarray(u[: m.nv], dtype=float), 1.0)
        frame = loop.measure(qpos, np.zeros(m.nv))
        lengths = np.array(loop.d.actuator_length)
        alpha = loop.tensions(frame, np.zeros(d)) if d else np.array(c.uf, dtype=float)
        if d:  # u_f - J_hat f, f standing for Kp e + Ki I
            alpha = c.uf - frame[2] @ u[m.nv :]
        return qpos, frame, alpha, lengths

    def fun(u):
        qpos, frame, alpha, lengths = state(u)
        ctrl = loop.mapping(alpha, lengths, np.zeros(m.nu))[0]
        data.qpos[:], data.qvel[:], data.act[:] = qpos, 0.0, loop.act_of(ctrl)
        data.ctrl[:] = ctrl
        mj.mj_forward(m, data)
        if not d:
            return np.array(data.qacc)
        e = frame[0] - c.yd
        return np.concatenate([data.qacc, np.where(c.ki > 0, e, u[m.nv :] - c.kp * e)])

    start = np.concatenate([np.zeros(m.nv), f])
    if np.abs(fun(start)).max() < ROOT_TOL:
        return q0, np.array(f, dtype=float), ""
    sol = root(fun, start, method="hybr", options={"xtol": 1e-13})
    left = float(np.abs(fun(sol.x)).max())
    if left > 1e3 * ROOT_TOL:
        return (
            None,
            None,
            (
                f"no rest of MuJoCo's arm near the balanced posture: scipy.optimize.root did not converge "
                f"({sol.message.strip()}; acceleration left {left:.3g})"
            ),
        )
    return state(sol.x)[0], sol.x[m.nv :], ""


def _jacobian(fun, x0, steps) -> np.ndarray:
    """Central differences of ``fun`` (a vector) at ``x0`` along each coordinate, step ``steps[i]``."""
    cols = []
    for i, h in enumerate(steps):
        e = np.zeros(len(x0))
        e[i] = h
        cols.append((fun(x0 + e) - fun(x0 - e)) / (2 * h))
    return np.column_stack(cols) if cols else np.zeros((len(fun(x0)), 0))


def _plant_map(loop: _Loop, s, ctrl):
    """(A_S, B_S, drift): the state after ``substeps`` steps with ``ctrl`` held, linearised.

    One step by ``mjd_transitionFD`` (centred), composed; for the RK4 integrator, which it does not
    support, central differences of the ``substeps`` steps themselves. ``drift`` is the largest
    change of the state over one sample from ``s`` (zero at an exact rest).
    """
    mj, m = loop.mj, loop.m
    base = mj.MjData(m)
    base.qpos[:], base.qvel[:], base.act[:] = s
    base.ctrl[:] = ctrl
    mj.mj_forward(m, base)
    ns, S = loop.ns, loop.c.substeps
    work = mj.MjData(m)

    def after(ds, du):
        mj.mj_copyData(work, m, base)
        work.qpos[:], work.qvel[:], work.act[:] = loop.moved(s, ds)
        work.ctrl[:] = ctrl + du
        for _ in range(S):
            mj.mj_step(m, work)
        out = np.empty(ns)
        mj.mj_differentiatePos(m, out[: m.nv], 1.0, s[0], work.qpos)
        out[m.nv : 2 * m.nv] = work.qvel - s[1]
        out[2 * m.nv :] = work.act - s[2]
        return out

    drift = float(np.abs(after(np.zeros(ns), np.zeros(m.nu))).max())
    if int(m.opt.integrator) == int(mj.mjtIntegrator.mjINT_RK4):
        AS = _jacobian(lambda ds: after(ds, np.zeros(m.nu)), np.zeros(ns), np.full(ns, TRANSITION_STEP))
        BS = _jacobian(lambda du: after(np.zeros(ns), du), np.zeros(m.nu), np.full(m.nu, TRANSITION_STEP))
        return AS, BS, drift
    A = np.zeros((ns, ns))
    B = np.zeros((ns, m.nu))
    mj.mjd_transitionFD(m, base, TRANSITION_STEP, True, A, B, None, None)
    AS, BS = np.eye(ns), np.zeros((ns, m.nu))
    for _ in range(S):
        BS = A @ BS + B
        AS = A @ AS
    return AS, BS, drift


class _ClosedLoop:
    """X_{k+1} = M X_k, X = [ds, dI, w_{k-1}, ..., w_{k-D}] (see the module's docstring)."""

    def __init__(self, Acl, P_alpha, BG, U_int, Wr, D):
        self.Acl, self.P, self.BG, self.U, self.Wr, self.D = Acl, P_alpha, BG, U_int, Wr, D
        self.ns, self.ni, self.r = Acl.shape[0], BG.shape[1], Wr.shape[0]
        self.size = self.ns + self.ni + D * self.r

    def dense(self) -> np.ndarray:
        ns, ni, r, D = self.ns, self.ni, self.r, self.D
        M = np.zeros((self.size, self.size))
        M[:ns, :ns] = self.Acl
        M[:ns, ns : ns + ni] = self.BG
        M[ns : ns + ni, ns : ns + ni] = np.eye(ni)
        if D == 0:
            M[:ns, :ns] += self.P @ self.Wr
            M[ns : ns + ni, :ns] = self.U @ self.Wr
            return M
        o = ns + ni
        last = o + (D - 1) * r
        M[:ns, last : last + r] = self.P
        M[ns : ns + ni, last : last + r] = self.U
        M[o : o + r, :ns] = self.Wr
        for j in range(1, D):
            M[o + j * r : o + (j + 1) * r, o + (j - 1) * r : o + j * r] = np.eye(r)
        return M

    def matvec(self, X):
        ns, ni, r, D = self.ns, self.ni, self.r, self.D
        X = np.asarray(X).ravel()
        ds, dI = X[:ns], X[ns : ns + ni]
        if D == 0:
            w = self.Wr @ ds
            return np.concatenate([self.Acl @ ds + self.P @ w + self.BG @ dI, dI + self.U @ w])
        W = X[ns + ni :].reshape(D, r)
        w = W[-1]
        out = np.empty_like(X)
        out[:ns] = self.Acl @ ds + self.P @ w + self.BG @ dI
        out[ns : ns + ni] = dI + self.U @ w
        out[ns + ni : ns + ni + r] = self.Wr @ ds
        out[ns + ni + r :] = W[:-1].ravel()
        return out


def _linearise(loop: _Loop, s, alpha, integral):
    """The closed loop about the equilibrium state ``s`` (tensions ``alpha``, integral ``integral``)."""
    c, m = loop.c, loop.m
    ns, nu = loop.ns, m.nu
    zero = np.zeros(ns)

    def controls(ds, da):
        qpos, qvel, _ = loop.moved(s, ds)
        _, _, _, _, _, lengths, speeds = loop.geometry(qpos, qvel)
        return loop.mapping(alpha + da, lengths, speeds, clip=False)[0]

    # muscles strictly past a bound are clipped whatever a small change does: no feedback reaches them
    _, _, _, _, _, lengths, speeds = loop.geometry(s[0], s[1])
    raw = loop.mapping(alpha, lengths, speeds)[3]
    deaf = loop.muscle & ((raw < -1e-9) | (raw > 1.0 + 1e-9))
    steps_s = np.full(ns, STATE_STEP)
    Ms = _jacobian(lambda ds: controls(ds, np.zeros(nu)), zero, steps_s)
    Ma = _jacobian(lambda da: controls(zero, da), np.zeros(nu), TENSION_STEP * np.maximum(1.0, np.abs(alpha)))
    Ms[deaf] = 0.0
    Ma[deaf] = 0.0
    AS, BS, drift = _plant_map(loop, s, loop.mapping(alpha, lengths, speeds)[0])
    Acl = AS + BS @ Ms
    if c.feedback == NONE:
        return _ClosedLoop(
            Acl, np.zeros((ns, 0)), np.zeros((ns, 0)), np.zeros((0, 0)), np.zeros((0, ns)), 0
        ), drift
    integrating = np.nonzero(c.ki > 0)[0]

    def delayed(ds):
        qpos, qvel, _ = loop.moved(s, ds)
        frame = loop.measure(qpos, qvel)
        return np.concatenate([c.period * frame[0][integrating], loop.tensions(frame, integral)])

    C = _jacobian(delayed, zero, steps_s)  # (d_I + m, ns)
    # the delayed outputs' minimal coordinates: C = U Wr, by an SVD of the blocks scaled alike
    ni = len(integrating)
    scale = np.ones(C.shape[0])
    for rows in (slice(0, ni), slice(ni, None)):
        size = np.abs(C[rows]).max() if C[rows].size else 0.0
        scale[rows] = size if size > 0 else 1.0
    U, S, Vt = np.linalg.svd(C / scale[:, None], full_matrices=False)
    r = int(np.sum(S > RANK_TOL * S[0])) if S.size and S[0] > 0 else 0
    U = scale[:, None] * U[:, :r]
    Wr = S[:r, None] * Vt[:r]
    # the integral's directions the delayed error moves (an axis the end point cannot move along
    # never changes: an eigenvalue 1 that nothing excites and that is left out)
    Ui = U[:ni]
    if Ui.size:
        Qu, Su, _ = np.linalg.svd(Ui, full_matrices=False)
        Q = Qu[:, : int(np.sum(Su > 1e-10 * Su[0]))] if Su[0] > 0 else np.zeros((ni, 0))
    else:
        Q = np.zeros((ni, 0))
    _, _, jhat = loop.measure(s[0], s[1])
    BMa = BS @ Ma
    BG = BMa @ (-jhat[:, integrating] * c.ki[integrating]) @ Q
    return _ClosedLoop(Acl, BMa @ U[ni:], BG, Q.T @ Ui, Wr, c.delay), drift


def _spectrum(L: _ClosedLoop, k: int, method: str):
    """(eigenvalues largest first, their eigenvectors' state parts (ns, k), method used)."""
    if method == "auto" or L.size < 20:  # ARPACK needs more states than the eigenvalues it keeps
        method = "dense" if L.size <= DENSE_LIMIT else "arnoldi"
    if method == "dense":
        lam, vec = np.linalg.eig(L.dense())
    else:
        from scipy.sparse.linalg import LinearOperator, eigs

        op = LinearOperator((L.size, L.size), matvec=L.matvec, dtype=float)
        want = min(max(2 * k + 2, 12), L.size - 2)  # a dozen at least: ARPACK converges faster
        lam, vec = eigs(
            op,
            k=want,
            which="LM",
            ncv=min(L.size, max(4 * want, 60)),
            tol=1e-12,
            maxiter=50 * L.size,
            v0=np.ones(L.size),
        )
    order = np.argsort(-np.abs(lam), kind="stable")
    return lam[order], vec[: L.ns, order], method


def _modes(lam, vec, loop: _Loop, k: int) -> tuple:
    out = []
    dadr = loop.G.dadr
    names = loop.G.chain.joints
    for i, z in enumerate(lam):
        if z.imag < -1e-12 * max(1.0, abs(z)):
            continue
        part = np.abs(vec[dadr, i])
        top = part.max()
        share = part / top if top > 0 else part
        idx = [j for j in np.argsort(-share, kind="stable") if share[j] >= JOINT_SHARE]
        out.append(
            ChainMode(
                eigenvalue=complex(z),
                frequency_hz=float(abs(np.angle(z)) / (2 * math.pi * loop.c.period)),
                factor=float(abs(z)),
                joints=tuple(names[j] for j in idx),
                shares=tuple(float(share[j]) for j in idx),
            )
        )
        if len(out) == k:
            break
    return tuple(out)


def _switching(loop: _Loop) -> np.ndarray:
    """The actuators whose activation dynamics switch time constant at ctrl = act (indices)."""
    m, mj = loop.m, loop.mj
    return np.array(
        [
            a
            for a in range(m.nu)
            if int(m.actuator_dyntype[a]) == int(mj.mjtDyn.mjDYN_MUSCLE)
            and m.actuator_actadr[a] >= 0
            and m.actuator_dynprm[a, 2] <= 0.0
            and m.actuator_dynprm[a, 0] != m.actuator_dynprm[a, 1]
        ],
        dtype=np.int64,
    )


def _none(common, reason, started) -> ChainStability:
    return ChainStability(
        **common,
        found=False,
        reason=reason,
        z_eq=None,
        x_eq=None,
        integral_eq=None,
        tension_eq=None,
        ctrl_eq=None,
        v_eq=None,
        at_bounds=(),
        drift=None,
        equality_offset=None,
        dimension=0,
        method="-",
        eigenvalues=np.zeros(0, dtype=complex),
        radius=None,
        seconds=time.perf_counter() - started,
    )


def chain_stability(chain: ChainModel, scenario, *, modes: int = 6, method: str = "auto") -> ChainStability:
    """The local stability of ``scenario``'s closed loop on ``chain`` (see the module's docstring).

    Parameters
    ----------
    chain : ChainModel
    scenario : ChainScenario
    modes : int
        How many dominant modes to report (one per conjugate pair), 1 to 50.
    method : str
        ``"auto"`` (dense up to :data:`DENSE_LIMIT` states, else ARPACK), ``"dense"`` or
        ``"arnoldi"`` (dense all the same below 20 states).

    Returns
    -------
    ChainStability
        Without an equilibrium, ``found`` is False and ``reason`` says why (it does not raise).

    Raises
    ------
    ParameterError, PlantError
        As :func:`~musculo.mujoco.chain_run.prepare_chain`; ``modes`` or ``method`` out of range.
    """
    started = time.perf_counter()
    if isinstance(modes, bool) or not isinstance(modes, int) or not 1 <= modes <= 50:
        raise ParameterError(f"expected a whole number from 1 to 50, got {modes!r}", field="modes")
    if method not in ("auto", "dense", "arnoldi"):
        raise ParameterError(f'expected "auto", "dense" or "arnoldi", got {method!r}', field="method")
    prepared = prepare_chain(chain, scenario, say=False)
    loop = _Loop(prepared)
    c, d = loop.c, prepared.design
    common = dict(
        scenario=scenario.name,
        model=Path(chain.path).name,
        joints=chain.joints,
        muscles=chain.muscles,
        feedback=_KINDS[c.feedback],
        activation="held" if c.mapping == HELD else "inverse",
        delay_samples=int(c.delay) if c.feedback != NONE else 0,
        period=float(c.period),
        substeps=int(c.substeps),
        design=d,
    )
    z, f, reason = _equilibrium(loop, np.array(d.zd, dtype=float))
    if z is None:
        return _none(common, reason, started)
    qpos, f, reason = _rest(loop, z, f)
    if qpos is None:
        return _none(common, reason, started)
    m = loop.m
    z = np.array(qpos[loop.G.qadr])
    offset = float(np.abs(qpos - loop.G.qpos(z)).max())
    frame = loop.measure(qpos, np.zeros(m.nv))
    lengths = np.array(loop.d.actuator_length)
    if c.feedback == NONE:
        integral = np.zeros(0)
        alpha = np.array(c.uf, dtype=float)
    else:
        e = frame[0] - c.yd
        integral = np.where(c.ki > 0, (f - c.kp * e) / np.where(c.ki > 0, c.ki, 1.0), 0.0)
        alpha = c.uf - frame[2] @ f
    ctrl, _, v, raw, tension = loop.mapping(alpha, lengths, np.zeros(m.nu))
    s = loop.state(qpos, np.zeros(m.nv), loop.act_of(ctrl))
    edge = loop.muscle & ((np.abs(raw) < 1e-9) | (np.abs(raw - 1.0) < 1e-9))
    L, drift = _linearise(loop, s, alpha, integral)
    lam, vec, used = _spectrum(L, modes, method)
    switching = _switching(loop)
    sides = {}
    if switching.size:
        rates = np.array(m.actuator_dynprm[:, :2])
        a = np.clip(ctrl, 0.0, 1.0)
        try:
            for side in SIDES:
                if side == "activating":  # deactivation as fast as activation, at this activation
                    m.actuator_dynprm[switching, 1] = rates[switching, 0] * (0.5 + 1.5 * a[switching]) ** 2
                else:
                    m.actuator_dynprm[switching, 0] = rates[switching, 1] / (0.5 + 1.5 * a[switching]) ** 2
                Ls, _ = _linearise(loop, s, alpha, integral)
                ls, vs, _ = _spectrum(Ls, 1, method)
                sides[side] = _modes(ls, vs, loop, 1)[0]
                m.actuator_dynprm[:, :2] = rates
        finally:
            m.actuator_dynprm[:, :2] = rates
    return ChainStability(
        **common,
        found=True,
        reason="",
        z_eq=z,
        x_eq=loop.geometry(qpos, np.zeros(m.nv))[2],
        integral_eq=integral,
        tension_eq=tension,
        ctrl_eq=ctrl,
        v_eq=float(v),
        at_bounds=tuple(chain.muscles[a] for a in np.nonzero(edge)[0]),
        drift=drift,
        equality_offset=offset,
        dimension=L.size,
        method=used,
        eigenvalues=lam,
        radius=float(np.abs(lam[0])),
        modes=_modes(lam, vec, loop, modes),
        switching=tuple(chain.muscles[a] for a in switching),
        sides=sides,
        seconds=time.perf_counter() - started,
    )
