"""The loop's linearisation at its equilibrium: central differences of the compiled maps (SPEC sec. 10).

:func:`linearise` differentiates the period map and control law
(:mod:`musculo.sim.loop_maps`, built from the kernel's own functions), one
coordinate at a time with the steps of :data:`STEPS`: A = dPhi/ds,
B = dPhi/du, C = du/ds_{k-D}, C0 = du/ds_k (Hill commands read the current
muscle lengths and velocities), E = du/dz, P = de/ds_{k-D} (the integral's
step). The output limit v, the clip and pull-only are differentiated where
they act (a muscle held at 0 N has no derivative; v scales the
derivative); a limit that changes within the stencil is named in
``switching``. :func:`limits_acting` says which limits act at the
equilibrium, each with its margin.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...sim.loop_maps import C_EX, C_EY, C_V, LoopMaps
from ...sim.record import Saturation
from ..delay_map import DelayMap
from .equilibrium import INTEGRAL_SCALE, STEPS, LoopEquilibrium

__all__ = ["Linearisation", "limits_acting", "linearise"]


@dataclass(frozen=True)
class Linearisation:
    """The loop's derivatives at its equilibrium (SPEC sec. 10), by central differences.

    Attributes
    ----------
    A : (n, n): d(one period)/d(state), the output held.
    B : (n, m): d(one period)/d(output).
    C : (m, n): d(output)/d(state of sample k - D) (the camera's view).
    C0 : (m, n): d(output)/d(state of sample k) (Hill commands; zero for ideal muscles).
    E : (m, r): d(output)/d(integral), the components that feed back.
    P : (r, n): d(end-point error of sample k - D)/d(state), those components.
    period : Ts, s.
    steps : the central-difference step of each kind of coordinate, in its units.
    switching : tuple of str
        Limits that change within the stencil (the map has a kink there).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    C0: np.ndarray
    E: np.ndarray
    P: np.ndarray
    period: float
    steps: dict[str, float] = field(default_factory=dict)
    switching: tuple[str, ...] = ()

    def delay_map(self) -> DelayMap:
        """The loop's linear map: A + B C0, B C, B E, P with the integral's gain Ts."""
        return DelayMap(self.A + self.B @ self.C0, self.B @ self.C, self.B @ self.E, self.P, self.period)


def _pattern(loop: LoopMaps, desired: np.ndarray, info: np.ndarray, output: np.ndarray) -> np.ndarray:
    """Which limits act, per row: v < 1, each tension at 0 N or at alpha_max, each command at 0 or 1."""
    cols = [info[:, C_V] < 1.0, desired <= 0.0]
    if loop.saturation == Saturation.CLIP:
        cols.append(desired >= loop.alpha_max)
    if loop.commands:
        cols += [output <= 0.0, output >= 1.0]
    return np.column_stack(cols)


def linearise(loop: LoopMaps, eq: LoopEquilibrium, *, scale: float = 1.0) -> Linearisation:
    """Central differences of ``loop``'s period map and control law at ``eq``, steps :data:`STEPS` x scale.

    Parameters
    ----------
    loop : LoopMaps
        The loop's maps over one control period (one side of a Hill-type kink).
    eq : LoopEquilibrium
        Where to linearise (found).
    scale : float
        Multiplies every step of :data:`STEPS`.

    Returns
    -------
    Linearisation
        With ``switching`` naming the limits that change within the stencil.
    """
    n, m = loop.n_state, loop.n_input
    mask = eq.integral
    s, u, z = eq.state, eq.output, eq.z
    hs = STEPS["state"] * scale * np.asarray(loop.state_scale, dtype=float)
    hu = STEPS["input"] * scale * np.asarray(loop.input_scale, dtype=float)
    hz = STEPS["integral"] * scale * np.maximum(np.abs(z), INTEGRAL_SCALE)

    # the plant: one period with the output held
    states = np.repeat(s[None], 2 * (n + m), axis=0)
    inputs = np.repeat(u[None], 2 * (n + m), axis=0)
    for i in range(n):
        states[2 * i, i] += hs[i]
        states[2 * i + 1, i] -= hs[i]
    for j in range(m):
        inputs[2 * (n + j), j] += hu[j]
        inputs[2 * (n + j) + 1, j] -= hu[j]
    out = loop.period_map(states, inputs)
    d = out[0::2] - out[1::2]
    A = (d[:n] / (2.0 * hs)[:, None]).T
    B = (d[n:] / (2.0 * hu)[:, None]).T

    # the controller: the delayed view, the current state (Hill), the integral
    k = 2 * (2 * n + 2)
    delayed = np.repeat(s[None], k, axis=0)
    current = np.repeat(s[None], k, axis=0)
    zz = np.repeat(z[None], k, axis=0)
    for i in range(n):
        delayed[2 * i, i] += hs[i]
        delayed[2 * i + 1, i] -= hs[i]
        current[2 * (n + i), i] += hs[i]
        current[2 * (n + i) + 1, i] -= hs[i]
    for a in range(2):
        zz[2 * (2 * n + a), a] += hz[a]
        zz[2 * (2 * n + a) + 1, a] -= hz[a]
    rows = np.vstack([s[None], delayed])
    cur = np.vstack([s[None], current])
    zs = np.vstack([z[None], zz])
    y, desired, info = loop.control(rows, zs, cur)
    dy = y[1::2] - y[2::2]
    de = info[1::2, [C_EX, C_EY]] - info[2::2, [C_EX, C_EY]]
    C = (dy[:n] / (2.0 * hs)[:, None]).T
    C0 = (dy[n : 2 * n] / (2.0 * hs)[:, None]).T if n > 4 else np.zeros((m, n))
    E = (dy[2 * n :] / (2.0 * hz)[:, None]).T[:, mask]
    P = (de[:n] / (2.0 * hs)[:, None]).T[mask]
    if not loop.feedback:
        C = np.zeros((m, n))
        E = np.zeros((m, 0))
        P = np.zeros((0, n))

    pattern = _pattern(loop, desired, info, y)
    switching = tuple(
        sorted({_limit_name(loop, c) for c in np.nonzero(np.any(pattern != pattern[0], axis=0))[0]})
    )
    kinds = ("theta_rad", "dtheta_rad_s")
    steps = {kinds[0]: float(hs[0]), kinds[1]: float(hs[2])}
    if n > 4:
        steps["activation"] = float(hs[4])
    steps["command" if n > 4 else "tension_N"] = float(hu[0])
    steps["integral_m_s"] = float(hz.min())
    return Linearisation(A, B, C, C0, E, P, float(loop.period), steps, switching)


def _limit_name(loop: LoopMaps, column: int) -> str:
    names = ["v (the output limit's scale)"] + [f"pull-only on {name}" for name in loop.names]
    if loop.saturation == Saturation.CLIP:
        names += [f"the clip at alpha_max on {name}" for name in loop.names]
    if loop.commands:
        names += [f"the command of {name} at 0" for name in loop.names]
        names += [f"the command of {name} at 1" for name in loop.names]
    return names[column]


def limits_acting(loop: LoopMaps, eq: LoopEquilibrium) -> tuple[str, ...]:
    """The limits acting at the equilibrium, each with its margin."""
    names = loop.names
    out = []
    alpha_max = loop.alpha_max
    if loop.saturation == Saturation.SCALE and eq.v < 1.0:
        j = int(np.argmax(eq.demand))
        out.append(
            f"v = {eq.v:.6f}: the largest demand ({names[j]}, {eq.demand[j]:.4g} N) is above alpha_max "
            f"= {alpha_max:g} N by {eq.demand[j] - alpha_max:.4g} N; every tension is scaled"
        )
    if loop.saturation == Saturation.CLIP:
        for j in np.nonzero(eq.demand >= alpha_max)[0]:
            out.append(f"{names[j]} clipped at alpha_max = {alpha_max:g} N (demand {eq.demand[j]:.4g} N)")
    for j in np.nonzero(eq.tensions <= 0.0)[0]:
        raw = eq.demand[j] * (eq.v if loop.saturation == Saturation.SCALE else 1.0)
        out.append(f"pull-only holds {names[j]} at 0 N (its demand is {raw:.4g} N)")
    if loop.commands:
        for j in np.nonzero((eq.output <= 0.0) | (eq.output >= 1.0))[0]:
            out.append(
                f"the command of {names[j]} is clipped at {eq.output[j]:g} (the tension asked is infeasible)"
            )
    return tuple(out)
