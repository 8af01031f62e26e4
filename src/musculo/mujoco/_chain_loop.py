"""The sampled, delayed closed loop on a chain model, compiled, calling MuJoCo's C library (SPEC sec. 13).

At each control sample t_k = k Ts the loop measures the model (MuJoCo's
kinematics, tendons and transmission at the current state): the
independent joints z and their speeds, the end point x (world frame) and
its Jacobian J (3, n), the moment arms W (n, m) and the actuators' lengths
and speeds. The controller sees the frame measured D = T / Ts samples
before (before t = 0, the frame of the start at rest), either

* ``TASK``: y = x, y' = J z', J_hat = W^+ J^T (m, 3); or
* ``JOINT``: y = z, y' = z', J_hat = W^+ (m, n),

with W^+ the pseudo-inverse of W at the measured posture (W^T (W W^T)^-1 where W
has full rank), and computes

    alpha = v (u_f - J_hat (Kp e + Kv y' + Ki int e)),  e = y - y_d,

v <= 1 the output limit: the largest scale that keeps every muscle's
activation at most its highest (1, or the model's control range: its tension
at most its full force at the current length and speed) and every tension
source's tension at most its bound hi_i. The tensions become controls by the bundle's mapping:

* ``INVERSE``: a_i = (alpha_i - P_i(l, l')) / A_i(l, l'), the activation
  giving that tension at the current length and speed (this makes each
  muscle a pure tension source: its force-length stiffness is cancelled);
* ``HELD``: a_i = v a_f,i + (alpha_i - v u_f,i) / A_i(l, l'), a_f the
  activations that give u_f at the target's lengths (computed once): the
  feed-forward is held as activations and keeps the muscles' own stiffness;
  only the feedback is converted;
* ideal tension sources: ctrl = max(alpha_i, 0) ctrl_per_newton_i.

Where a muscle's full active force A_i(l, l') is below :data:`MIN_GAIN` (beyond
its force-length or force-velocity range) no activation changes its force:
the feedback is not converted (held), or the activation is its lowest or
highest by the sign of the tension asked beyond the passive one (inverse).
Activations are clipped to each muscle's control range, [0, 1] unless the
model limits it (each clip counted). The controls are
held for one period: ``substeps`` calls of ``mj_step``.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from .._jit import jit
from ..sim.record import FINISHED, NON_FINITE, PLANT_FAILED, TOO_FAST
from ._plant_steps import _call_bias, _call_gain, _call_jac_site, _call_model_data, _row, addresses

__all__ = ["CHAIN_FUNCTIONS", "ChainBundle", "ChainControl", "ChainRecord", "chain_addresses", "chain_loop"]

#: MuJoCo's C functions the chain loop calls, in this order.
CHAIN_FUNCTIONS = (
    "mj_step",
    "mj_kinematics",
    "mj_comPos",
    "mj_tendon",
    "mj_transmission",
    "mj_jacSite",
    "mju_muscleGain",
    "mju_muscleBias",
    "mj_step1",
    "mj_step2",
)
STEP, KIN, COM, TEN, TRN, JAC, GAIN, BIAS, STEP1, STEP2 = range(len(CHAIN_FUNCTIONS))
#: Feedback kinds and activation mappings (the bundle's ``feedback`` and ``mapping``).
NONE, TASK, JOINT = 0, 1, 2
INVERSE, HELD = 0, 1

#: A muscle's full active force (N) below which no activation can be solved for: the feedback's
#: tension is then not converted (held) and the activation is 0 or 1 by its sign (inverse).
MIN_GAIN = 1e-6

def chain_addresses(mujoco) -> np.ndarray:
    """The addresses of :data:`CHAIN_FUNCTIONS` in the library the ``mujoco`` module uses."""
    return np.array(addresses(mujoco, CHAIN_FUNCTIONS), dtype=np.int64)


#: One model and its data, as the loop reads them: ``model``, ``data`` addresses, ``fn``
#: (:func:`chain_addresses`); views of mjData: ``qpos``, ``qvel``, ``ctrl``, ``site_xpos``,
#: ``moment`` (sparse actuator_moment), ``moment_rownnz``, ``moment_rowadr``, ``moment_colind``,
#: ``act_length``, ``warnings``; ``site``; ``qadr``, ``dadr`` (n,) of the independent joints;
#: the couplings ``cp_adr``, ``cp_dof``, ``cp_y0``, ``cp_k``, ``cp_x0`` (c,), ``cp_coef`` (c, 5);
#: ``is_muscle`` (m,) bool, ``lengthrange``, ``gainprm``, ``biasprm``, ``acc0``, ``ctrl_per_newton``;
#: ``watch`` the warnings that fail a run; scratch ``jacp`` (3, nv), ``T`` (nv, n); ``split``: the
#: model's integrator allows ``mj_step1`` / ``mj_step2`` (not RK4), so the measurement is the first
#: half of the period's first step and nothing is computed twice.
ChainBundle = namedtuple(
    "ChainBundle",
    [
        "model",
        "data",
        "fn",
        "qpos",
        "qvel",
        "ctrl",
        "site_xpos",
        "moment",
        "moment_rownnz",
        "moment_rowadr",
        "moment_colind",
        "act_length",
        "warnings",
        "site",
        "qadr",
        "dadr",
        "cp_adr",
        "cp_dof",
        "cp_y0",
        "cp_k",
        "cp_x0",
        "cp_coef",
        "is_muscle",
        "lengthrange",
        "gainprm",
        "biasprm",
        "acc0",
        "ctrl_per_newton",
        "watch",
        "jacp",
        "T",
        "split",
    ],
)

#: The controller: ``feedback`` (NONE, TASK, JOINT), ``mapping`` (INVERSE, HELD), ``delay``
#: samples D, ``period`` Ts (s), ``substeps``, ``max_speed`` (rad/s); ``yd`` (d,) the target of
#: y; ``kp``, ``kv``, ``ki`` (d,); ``uf`` (m,) N; ``af`` (m,) held activations; ``hi`` (m,) the
#: tensions' bounds, N (inf: none); ``act_lo``, ``act_hi`` (m,) each muscle's control range (0 and 1
#: unless the model limits it, e.g. MyoSuite's 0.001 to 1).
ChainControl = namedtuple(
    "ChainControl",
    [
        "feedback",
        "mapping",
        "delay",
        "period",
        "substeps",
        "max_speed",
        "yd",
        "kp",
        "kv",
        "ki",
        "uf",
        "af",
        "hi",
        "act_lo",
        "act_hi",
    ],
)

#: The record, one row per sample (K + 1 rows, t = 0 included): ``z`` (K+1, n) rad, ``x``
#: (K+1, 3) m, ``tension`` (K+1, m) N (commanded, after the limit), ``ctrl`` (K+1, m), ``v``
#: (K+1,), ``clips`` (K+1,) int; ``line_y`` (D+1, d), ``line_dy`` (D+1, d), ``line_jhat``
#: (D+1, m, d) the delay line.
ChainRecord = namedtuple(
    "ChainRecord", ["z", "x", "tension", "ctrl", "v", "clips", "line_y", "line_dy", "line_jhat"]
)


@jit(nogil=True)
def _coupling(p, z):
    """T = dq/dz at z into ``p.T``; the coupled joints' positions into ``p.qpos``."""
    T = p.T
    T[:, :] = 0.0
    for k in range(p.qadr.shape[0]):
        T[p.dadr[k], k] = 1.0
    for c in range(p.cp_adr.shape[0]):
        k = p.cp_k[c]
        co = p.cp_coef[c]
        if k >= 0:
            d = z[k] - p.cp_x0[c]
            T[p.cp_dof[c], k] = co[1] + d * (2.0 * co[2] + d * (3.0 * co[3] + d * 4.0 * co[4]))


@jit(nogil=True)
def _measure(p, z, dz, x, J, W, lengths, speeds):
    """MuJoCo's geometry at the current state: z, z', x, J (3, n), W (n, m), lengths and speeds."""
    fn = p.fn
    if p.split:  # everything that depends on the state, as mj_step computes it before integrating
        _call_model_data(fn[STEP1], p.model, p.data)
    else:
        _call_model_data(fn[KIN], p.model, p.data)
        _call_model_data(fn[COM], p.model, p.data)
        _call_model_data(fn[TEN], p.model, p.data)
        _call_model_data(fn[TRN], p.model, p.data)
    _call_jac_site(fn[JAC], p.model, p.data, p.jacp.ctypes.data, p.site)
    n = z.shape[0]
    for k in range(n):
        z[k] = p.qpos[p.qadr[k]]
        dz[k] = p.qvel[p.dadr[k]]
    _coupling(p, z)
    T = p.T
    nv = T.shape[0]
    for r in range(3):
        x[r] = p.site_xpos[p.site, r]
        for k in range(n):
            acc = 0.0
            for i in range(nv):
                acc += p.jacp[r, i] * T[i, k]
            J[r, k] = acc
    m = lengths.shape[0]
    for a in range(m):
        lengths[a] = p.act_length[a]
        for k in range(n):
            W[k, a] = 0.0
        sp = 0.0
        start = p.moment_rowadr[a]
        for e in range(start, start + p.moment_rownnz[a]):
            col = p.moment_colind[e]
            val = p.moment[e]
            sp += val * p.qvel[col]
            for k in range(n):
                W[k, a] -= val * T[col, k]
        speeds[a] = sp


@jit(nogil=True)
def _pseudo_inverse(W, out, M):
    """W^+ (m, n) of W (n, m) into ``out``: W^T (W W^T)^-1 by Cholesky, by SVD if W W^T is near singular."""
    n, m = W.shape
    for i in range(n):
        for j in range(i + 1):
            acc = 0.0
            for a in range(m):
                acc += W[i, a] * W[j, a]
            M[i, j] = acc
    scale = 0.0
    for i in range(n):
        scale = max(scale, M[i, i])
    for j in range(n):  # Cholesky, lower triangle in place
        d = M[j, j]
        for k in range(j):
            d -= M[j, k] * M[j, k]
        if not d > 1e-12 * scale:
            out[:, :] = np.linalg.pinv(W)
            return
        d = np.sqrt(d)
        M[j, j] = d
        for i in range(j + 1, n):
            acc = M[i, j]
            for k in range(j):
                acc -= M[i, k] * M[j, k]
            M[i, j] = acc / d
    for a in range(m):  # out[a] solves (L L^T) y = W[:, a]
        for i in range(n):
            acc = W[i, a]
            for k in range(i):
                acc -= M[i, k] * out[a, k]
            out[a, i] = acc / M[i, i]
        for i in range(n - 1, -1, -1):
            acc = out[a, i]
            for k in range(i + 1, n):
                acc -= M[k, i] * out[a, k]
            out[a, i] = acc / M[i, i]


@jit(nogil=True)
def _warned(p):
    n = 0
    for w in p.watch:
        n += p.warnings[w]
    return n


@jit(nogil=True)
def chain_loop(p, c, rec):
    """Run the loop of the module's docstring into ``rec``; returns (status, samples done, clips).

    ``p`` a :data:`ChainBundle` (the data at the start posture, at rest),
    ``c`` a :data:`ChainControl`, ``rec`` a :data:`ChainRecord`.
    """
    n = rec.z.shape[1]
    m = rec.tension.shape[1]
    K = rec.z.shape[0] - 1
    d = c.yd.shape[0]
    L = rec.line_y.shape[0]
    z = np.empty(n)
    dz = np.empty(n)
    x = np.empty(3)
    J = np.empty((3, n))
    W = np.empty((n, m))
    lengths = np.empty(m)
    speeds = np.empty(m)
    y = np.empty(d)
    dy = np.empty(d)
    integral = np.zeros(d)
    alpha = np.empty(m)
    Wp = np.empty((m, n))
    WWt = np.empty((n, n))
    gains = np.zeros(m)
    biases = np.zeros(m)
    f = np.empty(d)
    total_clips = 0
    status = FINISHED
    for k in range(K + 1):
        before = _warned(p)
        _measure(p, z, dz, x, J, W, lengths, speeds)
        for i in range(n):
            rec.z[k, i] = z[i]
        for i in range(3):
            rec.x[k, i] = x[i]
        finite = True
        for i in range(n):
            if not (np.isfinite(z[i]) and np.isfinite(dz[i])):
                finite = False
            elif abs(dz[i]) > c.max_speed:
                status = TOO_FAST
        if not finite:
            return NON_FINITE, k, total_clips
        if status == TOO_FAST:
            return TOO_FAST, k, total_clips
        # the frame measured now, into the delay line
        if c.feedback != NONE:
            put = k % L
            _pseudo_inverse(W, Wp, WWt)  # (m, n)
            if c.feedback == TASK:
                for r in range(3):
                    y[r] = x[r]
                    acc = 0.0
                    for i in range(n):
                        acc += J[r, i] * dz[i]
                    dy[r] = acc
            else:
                for i in range(n):
                    y[i] = z[i]
                    dy[i] = dz[i]
            for a in range(m):
                for r in range(d):
                    if c.feedback == TASK:
                        acc = 0.0
                        for i in range(n):
                            acc += Wp[a, i] * J[r, i]
                    else:
                        acc = Wp[a, r]
                    rec.line_jhat[put, a, r] = acc
            for r in range(d):
                rec.line_y[put, r] = y[r]
                rec.line_dy[put, r] = dy[r]
            if k == 0:  # before t = 0 the arm rested where it starts
                for s in range(1, L):
                    for r in range(d):
                        rec.line_y[s, r] = y[r]
                        rec.line_dy[s, r] = 0.0
                        for a in range(m):
                            rec.line_jhat[s, a, r] = rec.line_jhat[0, a, r]
            # L = D + 1 slots: the frame of sample k - D is in slot (k + 1) % L; for k < D that
            # slot still holds the start's
            get = (k + 1) % L
            for r in range(d):
                e = rec.line_y[get, r] - c.yd[r]
                f[r] = c.kp[r] * e + c.kv[r] * rec.line_dy[get, r] + c.ki[r] * integral[r]
                integral[r] += c.period * e
            for a in range(m):
                acc = c.uf[a]
                for r in range(d):
                    acc -= rec.line_jhat[get, a, r] * f[r]
                alpha[a] = acc
        else:
            for a in range(m):
                alpha[a] = c.uf[a]
        # the output limit v: every muscle's activation at most 1 (its tension at most its full force at
        # the current length and speed), every tension source's tension at most its bound
        v = 1.0
        for a in range(m):
            if p.is_muscle[a]:
                gain = -_call_gain(
                    p.fn[GAIN], lengths[a], speeds[a], _row(p.lengthrange, a), p.acc0[a], _row(p.gainprm, a)
                )
                bias = -_call_bias(
                    p.fn[BIAS], lengths[a], _row(p.lengthrange, a), p.acc0[a], _row(p.biasprm, a)
                )
                gains[a] = gain
                biases[a] = bias
                if c.mapping == HELD:
                    act = c.af[a]
                    if gain > MIN_GAIN:
                        act += (alpha[a] - c.uf[a]) / gain
                    if act > c.act_hi[a]:  # held: the activation is v times this
                        v = min(v, c.act_hi[a] / act)
                elif gain > MIN_GAIN and alpha[a] > bias + c.act_hi[a] * gain:
                    v = min(v, (bias + c.act_hi[a] * gain) / alpha[a])
            elif alpha[a] > c.hi[a] and alpha[a] > 0.0:
                v = min(v, c.hi[a] / alpha[a])
        clips = 0
        for a in range(m):
            alpha[a] *= v
            if p.is_muscle[a]:
                gain = gains[a]
                if c.mapping == HELD:
                    act = v * c.af[a]
                    if gain > MIN_GAIN:
                        act += (alpha[a] - v * c.uf[a]) / gain
                elif gain > MIN_GAIN:
                    act = (alpha[a] - biases[a]) / gain
                else:  # no activation changes this muscle's force here: full or none, by the sign
                    act = c.act_hi[a] if alpha[a] > biases[a] else c.act_lo[a]
                if act < c.act_lo[a]:
                    act = c.act_lo[a]
                    clips += 1
                elif act > c.act_hi[a] + 1e-12:
                    act = c.act_hi[a]
                    clips += 1
                elif act > c.act_hi[a]:
                    act = c.act_hi[a]
                p.ctrl[a] = act
            else:
                if alpha[a] < 0.0:
                    alpha[a] = 0.0
                    clips += 1
                p.ctrl[a] = alpha[a] * p.ctrl_per_newton[a]
            rec.tension[k, a] = alpha[a]
            rec.ctrl[k, a] = p.ctrl[a]
        rec.v[k] = v
        rec.clips[k] = clips
        total_clips += clips
        if k == K:
            break
        first = 0
        if p.split:
            _call_model_data(p.fn[STEP2], p.model, p.data)
            first = 1
        for _ in range(first, c.substeps):
            _call_model_data(p.fn[STEP], p.model, p.data)
        if _warned(p) != before:
            return PLANT_FAILED, k + 1, total_clips
    return status, K + 1, total_clips
