"""A Gymnasium environment of any chain arm with MyoSuite's reach convention: :class:`ChainReachEnv`.

An episode: the arm rests at the chain scenario's start (``[task] theta0``) at
t = 0 and must bring its end site to the scenario's target (``xd``, or the
end point at ``theta_d``), under gravity, for ``task.duration`` seconds. Each
step holds one action for one control period Ts (``[sim] control_period``)
while MuJoCo steps the model ``substeps`` times.

* **Observation** (float64), MyoSuite's reach keys in its order: the
  independent joints z (n, rad), their speeds times Ts (n, rad), the end
  point (3, m), the reach error target - end point (3, m), then the
  muscles' activation states (na).
* **Action**: each muscle's control in [0, 1] (its activation's target), or
  for a tension source its tension in [0, ``max_tension``] N; values
  outside are clipped, a non-finite one is refused.
* **Reward** per step, MyoSuite's reach weights: -d + 4 (1[d < 2 near] +
  1[d < near]) - 50 1[d > far], d the distance to the target (m), near =
  :data:`NEAR_M` (12.5 mm), far = ``far`` (0.35 m; not in the first two
  steps). ``info["solved"]`` is d < near, ``info["reach_dist"]`` is d.
* **Termination**: d > far after the first two steps (MyoSuite's ``done``),
  or a state that is not finite or a joint faster than ``sim.max_speed``
  (``info["diverged"]``: the last finite observation, reward -50).
  **Truncation**: ``task.duration`` / Ts steps. A step before the first
  reset or after the end raises :class:`~musculo.envs.env.ResetNeeded`.
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from ..config.checks import scalar
from ..errors import ParameterError
from ..run.chain import chain_plant, chain_scenario
from .env import STEP_AFTER_END, STEP_BEFORE_RESET, ResetNeeded

__all__ = ["FAR_M", "NEAR_M", "ChainReachEnv"]

#: MyoSuite's reach threshold: the end point within this of the target is solved, m.
NEAR_M = 0.0125
#: MyoSuite's reach task's far threshold: beyond it the episode ends, m.
FAR_M = 0.35


class ChainReachEnv(gymnasium.Env):
    """A chain arm reaching its scenario's target (see the module's docstring).

    Parameters
    ----------
    scenario : ChainScenario, str or Path
        The chain scenario (start, target, duration, Ts, substeps).
    plant : musculo.Plant
        A chain plant (:meth:`musculo.Plant.mujoco`).
    far : float
        The distance (m) beyond which the episode ends.
    max_tension : float
        The largest tension of a tension source's action, N.
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario, plant, *, far: float = FAR_M, max_tension: float = 500.0):
        from ..mujoco.chain_geometry import ChainGeometry
        from ..mujoco.chain_run import design, held_at_start
        from ..mujoco.mjcf import require_mujoco

        self._mujoco = require_mujoco()
        chain, scenario = held_at_start(chain_plant(plant).chain, chain_scenario(scenario))
        self.far = scalar("far", far, positive=True)
        self.max_tension = scalar("max_tension", max_tension, positive=True)
        d = design(chain, scenario)  # every check of the set-up, once; the postures
        self.chain, self.scenario, self.design = chain, scenario, d
        self.model = copy.deepcopy(chain.model)
        self.model.opt.timestep = scenario.sim.control_period / scenario.sim.substeps
        self.data = self._mujoco.MjData(self.model)
        self._geometry = ChainGeometry(chain, self.model)
        self._muscle = np.array(chain.is_muscle)
        self._per_newton = self._geometry.ctrl_per_newton()
        m, n, na = chain.m, chain.n, self.model.na
        high = np.where(self._muscle, 1.0, self.max_tension)
        self.action_space = spaces.Box(np.zeros(m), high, dtype=np.float64)
        size = 2 * n + 6 + na
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float64)
        self._steps = int(round(scenario.task.duration / scenario.sim.control_period))
        self._k = None

    def _observe(self) -> np.ndarray:
        G, d = self._geometry, self.data
        Ts = self.scenario.sim.control_period
        tip = np.array(d.site_xpos[G.site])
        return np.concatenate(
            [d.qpos[G.qadr], d.qvel[G.dadr] * Ts, tip, self.design.xd - tip, np.array(d.act)]
        ).astype(np.float64)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Put the arm at rest at the start; returns (observation, info)."""
        super().reset(seed=seed)
        mj, m, d = self._mujoco, self.model, self.data
        mj.mj_resetData(m, d)
        d.qpos[:] = self._geometry.qpos(self.design.z0)
        mj.mj_forward(m, d)
        self._k = 0
        obs = self._observe()
        self._last = obs
        return obs, self._info(obs)

    def _info(self, obs) -> dict[str, Any]:
        dist = float(np.linalg.norm(obs[2 * self.chain.n + 3 : 2 * self.chain.n + 6]))
        return {"reach_dist": dist, "solved": dist < NEAR_M}

    def step(self, action):
        """Hold ``action`` for one control period; returns (obs, reward, terminated, truncated, info)."""
        if self._k is None:
            raise ResetNeeded(STEP_BEFORE_RESET, field="reset")
        if self._k < 0:
            raise ResetNeeded(STEP_AFTER_END, field="reset")
        a = np.asarray(action, dtype=float)
        if a.shape != self.action_space.shape:
            raise ParameterError(
                f"expected {self.action_space.shape[0]} controls (one per muscle), got shape {a.shape}",
                field="action",
            )
        if not np.all(np.isfinite(a)):
            raise ParameterError("a control is not finite", field="action")
        a = np.clip(a, self.action_space.low, self.action_space.high)
        mj, m, d = self._mujoco, self.model, self.data
        d.ctrl[:] = np.where(self._muscle, a, a * self._per_newton)
        for _ in range(self.scenario.sim.substeps):
            mj.mj_step(m, d)
        mj.mj_kinematics(m, d)
        self._k += 1
        obs = self._observe()
        info = self._info(obs)
        dist = info["reach_dist"]
        speed = np.abs(d.qvel).max() if m.nv else 0.0
        broken = not (np.all(np.isfinite(obs)) and speed <= self.scenario.sim.max_speed)
        far = self._k > 2 and dist > self.far
        if broken:  # the last finite observation, MyoSuite's far penalty, and the episode ends
            obs, info = self._last, {**self._info(self._last), "diverged": True}
            reward = -50.0
        else:
            reward = -dist + 4.0 * (float(dist < 2 * NEAR_M) + float(dist < NEAR_M)) - 50.0 * float(far)
            self._last = obs
        terminated = bool(far or broken)
        truncated = bool(not terminated and self._k >= self._steps)
        if terminated or truncated:
            self._k = -1
        return obs, float(reward), terminated, truncated, info
