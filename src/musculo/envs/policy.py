"""The paper's controller as a policy of the environments: :class:`PaperPolicy`.

It reads an observation as a lab's controller reads its camera (the seen
frame's end point, velocity and posture; the target) and answers with the
tensions of :class:`musculo.Controller` (or, with Hill-type muscles, the
commands, from the muscle lengths and velocities of the proprioceptive part
of the observation). Through :class:`~musculo.envs.env.MusculoEnv` it gives
the run :func:`musculo.simulate` gives, to the bit, when the muscles have no
noise (in a simulated run the muscles' noise enters before the output limit,
which a policy applies; in an environment it acts on the action).
"""

from __future__ import annotations

import numpy as np

from ..errors import ScenarioError
from ..sim.realtime import Controller
from ._kernel import N_CAMERA

__all__ = ["PaperPolicy"]


class PaperPolicy:
    """The paper's controller acting through an environment's observations.

    Parameters
    ----------
    env : a :class:`~musculo.envs.env.MusculoEnv` (or a wrapper of one).
    controller : str
        The kind to act with (default the environment's).

    Call :meth:`reset` after each ``env.reset()``, then ``policy(observation)``
    once per step: the policy keeps the controller's integral and clock.
    """

    def __init__(self, env, controller: str | None = None):
        setup = env.unwrapped.setup
        self.setup = setup
        self.kind = setup.controller.kind if controller is None else controller
        if setup.hill and not setup.proprioception:
            raise ScenarioError(
                "with Hill-type muscles the policy needs the muscle lengths: make the environment with "
                "proprioception=True",
                field="proprioception",
            )
        self._controllers: dict[tuple[float, float], Controller] = {}
        self._ctl: Controller | None = None
        self._k = 0

    def controller_for(self, target) -> Controller:
        """The :class:`~musculo.Controller` of the environment's scenario with the target ``target`` (m)."""
        key = (float(target[0]), float(target[1]))
        ctl = self._controllers.get(key)
        if ctl is None:
            sc = self.setup.scenario.with_overrides({"task.xd": list(key)}, self.kind)
            ctl = self._controllers[key] = Controller(sc, self.kind)
        return ctl

    def reset(self) -> None:
        """Start a new episode: the next observation is its first."""
        self._ctl = None
        self._k = 0

    def __call__(self, observation) -> np.ndarray:
        """The action for ``observation``: tensions (N), or the Hill-type muscles' commands."""
        o = np.asarray(observation, dtype=np.float64)
        if self._ctl is None:
            self._ctl = self.controller_for(o[6:8])
            self._ctl.reset()
        t = self._k * self.setup.period
        self._k += 1
        if self.setup.hill:
            m = self.setup.n_muscles
            lengths = o[N_CAMERA + 4 : N_CAMERA + 4 + m]
            velocities = o[N_CAMERA + 4 + m : N_CAMERA + 4 + 2 * m]
            out = self._ctl.step_task(t, o[0:2], o[2:4], o[4:6], lengths, velocities)
            return out.command.copy()
        return self._ctl.step_task(t, o[0:2], o[2:4], o[4:6]).tension.copy()
