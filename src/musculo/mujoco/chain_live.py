"""The chain controller as a real-time component: :class:`ChainLiveController`, one sample per call.

A lab that drives a musculoskeletal arm (or a simulator of its own) calls it
every control period with the newest measurement, already late::

    ctl = ChainLiveController(scenario, plant)        # the design, once
    while running:
        out = ctl.step(z, dz)                         # joint angles (rad) and speeds (rad/s)
        send(out.activation)                          # one control per muscle

Each call is one sample of the loop of :mod:`musculo.mujoco._chain_loop`
without its delay line (the measurement's own lateness is the lab's): the
geometry at the measured posture from the model (end point, J, W, the
muscles' lengths and speeds), the task or joint PID with its left-sum
integral, the output limit v and the held or inverse activations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ._chain_loop import MIN_GAIN
from .chain_geometry import ChainGeometry
from .chain_run import prepare_chain

__all__ = ["ChainLiveController", "ChainOutput"]


@dataclass(frozen=True)
class ChainOutput:
    """One sample's command.

    Attributes
    ----------
    tension : (m,) N, after the output limit.
    activation : (m,) the controls: activations in [0, 1] for muscles, ctrl for tension sources.
    v : float
        The output limit's scale.
    clips : int
        Controls clipped this sample.
    """

    tension: np.ndarray
    activation: np.ndarray
    v: float
    clips: int


class ChainLiveController:
    """The chain scenario's controller, one sample per :meth:`step` (see the module's docstring).

    Parameters
    ----------
    chain : ChainModel
        The model (its geometry is the controller's).
    scenario : ChainScenario
        The controller, target and estimate; its delay is the measurement's, not applied here.
    """

    def __init__(self, chain, scenario):
        prepared = prepare_chain(chain, scenario, say=False)
        self.chain, self.control, self.design = prepared.chain, prepared.control, prepared.design
        self._geometry = ChainGeometry(prepared.chain, prepared.model)
        self._integral = np.zeros(len(self.control.yd))
        self._muscle = np.array(prepared.chain.is_muscle)
        self._per_newton = self._geometry.ctrl_per_newton()

    def reset(self) -> None:
        """Forget the integral: the next step is a start."""
        self._integral[:] = 0.0

    def step(self, z, dz) -> ChainOutput:
        """One sample at the measured joint angles ``z`` (rad) and speeds ``dz`` (rad/s), n each.

        Parameters
        ----------
        z, dz : (n,) floats
            The independent joints' angles and speeds, in the order of ``chain.joints``.

        Returns
        -------
        ChainOutput

        Raises
        ------
        ParameterError
            A measurement of the wrong size or not finite.
        """
        n = self.chain.n
        z = np.asarray(z, dtype=float)
        dz = np.asarray(dz, dtype=float)
        for name, v in (("z", z), ("dz", dz)):
            if v.shape != (n,):
                raise ParameterError(
                    f"expected {n} numbers ({', '.join(self.chain.joints)}), got {v.shape}", field=name
                )
            if not np.all(np.isfinite(v)):
                raise ParameterError("a measurement is not finite", field=name)
        c, G = self.control, self._geometry
        s = G.statics(z)
        speeds = -s.W.T @ dz
        uf = c.uf
        if c.feedback == 0:
            alpha = uf.copy()
        else:
            Wp = np.linalg.pinv(s.W)
            if c.feedback == 1:
                y, dy, jhat = s.x, s.J @ dz, Wp @ s.J.T
            else:
                y, dy, jhat = z, dz, Wp
            e = y - c.yd
            alpha = uf - jhat @ (c.kp * e + c.kv * dy + c.ki * self._integral)
            self._integral += c.period * e
        passive, active = G.forces(s.lengths, speeds)
        v = 1.0
        acts = np.zeros(len(alpha))
        for a in range(len(alpha)):
            if self._muscle[a]:
                if c.mapping == 1:  # held
                    acts[a] = c.af[a] + ((alpha[a] - uf[a]) / active[a] if active[a] > MIN_GAIN else 0.0)
                    if acts[a] > c.act_hi[a]:
                        v = min(v, c.act_hi[a] / acts[a])
                elif active[a] > MIN_GAIN and alpha[a] > passive[a] + c.act_hi[a] * active[a]:
                    v = min(v, (passive[a] + c.act_hi[a] * active[a]) / alpha[a])
            elif alpha[a] > c.hi[a] and alpha[a] > 0.0:
                v = min(v, c.hi[a] / alpha[a])
        alpha = alpha * v
        out = np.zeros(len(alpha))
        clips = 0
        for a in range(len(alpha)):
            if self._muscle[a]:
                if c.mapping == 1:
                    act = v * c.af[a] + ((alpha[a] - v * uf[a]) / active[a] if active[a] > MIN_GAIN else 0.0)
                elif active[a] > MIN_GAIN:
                    act = (alpha[a] - passive[a]) / active[a]
                else:
                    act = c.act_hi[a] if alpha[a] > passive[a] else c.act_lo[a]
                if act < c.act_lo[a] or act > c.act_hi[a] + 1e-12:
                    clips += 1
                out[a] = min(max(act, c.act_lo[a]), c.act_hi[a])
            else:
                if alpha[a] < 0.0:
                    alpha[a] = 0.0
                    clips += 1
                out[a] = alpha[a] * self._per_newton[a]
        return ChainOutput(alpha, out, float(v), clips)
