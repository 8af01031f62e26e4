"""Many arms as one Gymnasium vector environment, stepped by one compiled parallel loop.

:class:`MusculoVectorEnv` holds N arms of one task; :meth:`~MusculoVectorEnv.step`
takes an (N, m) array of actions and advances every arm one control period in
a numba ``prange`` over arms (:func:`musculo.envs._kernel.step_arms`): no
Python loop over arms. Spaces, reward, termination and truncation are those
of :class:`~musculo.envs.env.MusculoEnv`, arm by arm. An arm whose episode
ended is reset at the next step, which ignores its action and returns its
first observation with reward 0 (Gymnasium's ``AutoresetMode.NEXT_STEP``);
its new target and noise seed are drawn, for all such arms at once, from the
environment's generator.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..config.scenario import Scenario
from ..errors import ScenarioError
from ..run.plant import Plant
from ._kernel import step_arms, step_range
from .env import DEFAULT_EFFORT, DEFAULT_MAX_TENSION, STEP_BEFORE_RESET, EnvSetup, ResetNeeded
from .tasks import EnvTask

__all__ = ["MusculoVectorEnv"]


class MusculoVectorEnv(VectorEnv):
    """``num_envs`` arms of one task (parameters as :class:`~musculo.envs.env.EnvSetup`).

    ``workers`` threads step the arms (default every core numba uses; 1: the
    calling thread alone, which on a machine busy with other work avoids
    waiting at each step for a thread the system has put aside).

    ``reset(seed=..., options=...)`` starts every arm (``options`` as for the
    single environment: ``target``, ``noise_seed`` for all arms); ``infos``
    is empty after a step and holds each arm's ``target`` after a reset.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        task: str | EnvTask | None = None,
        scenario: Scenario | str | None = None,
        controller: str = "proposed",
        proprioception: bool = False,
        effort: float = DEFAULT_EFFORT,
        max_tension: float = DEFAULT_MAX_TENSION,
        workers: int | None = None,
        render_mode: str | None = None,
        plant: Plant | str = "builtin",
    ):
        if render_mode is not None:
            raise ScenarioError("musculo's environments do not render", field="render_mode")
        limit = numba.config.NUMBA_NUM_THREADS
        workers = limit if workers is None else workers
        if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= limit:
            raise ScenarioError(
                f"must be a whole number from 1 to {limit} (the cores numba uses), got {workers!r}",
                field="workers",
            )
        self.workers = workers
        self.setup = EnvSetup(task, scenario, controller, proprioception, effort, max_tension, plant)
        self._arms = self.setup.arms(num_envs)
        self.num_envs = num_envs
        self.single_observation_space = self.setup.observation_space
        self.single_action_space = self.setup.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        m, d = self.setup.n_muscles, self.single_observation_space.shape[0]
        self._actions = np.zeros((num_envs, m))
        self._obs = np.zeros((num_envs, d))
        self._reward = np.zeros(num_envs)
        self._terminated = np.zeros(num_envs, dtype=np.bool_)
        self._truncated = np.zeros(num_envs, dtype=np.bool_)
        self._all = np.arange(num_envs)
        self._zero = np.zeros_like(self._actions)
        self._started = False

    @property
    def period(self) -> float:
        """The control period Ts, s: the time of one step."""
        return self.setup.period

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.setup.begin(self._arms, self._all, self.np_random, options)
        self._started = True
        self._advance(self._zero)
        return self._obs.copy(), {"target": self._arms.settings["xd"].copy()}

    def step(self, actions):
        if not self._started:
            raise ResetNeeded(STEP_BEFORE_RESET, field="step")
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != self._actions.shape:
            raise ScenarioError(f"expected shape {self._actions.shape}, got {a.shape}", field="actions")
        if not np.isfinite(a).all():
            raise ScenarioError("every action must be finite", field="actions")
        due = np.flatnonzero(self._arms.reset)
        if due.size:
            self.setup.begin(self._arms, due, self.np_random, None)
        self._advance(np.ascontiguousarray(a))
        return self._obs.copy(), self._reward.copy(), self._terminated.copy(), self._truncated.copy(), {}

    def _advance(self, actions: np.ndarray) -> None:
        out = (self._obs, self._reward, self._terminated, self._truncated, self.setup.params)
        if self.workers == 1:
            step_range(self._arms, 0, self.num_envs, actions, *out)
            return
        old = numba.get_num_threads()
        numba.set_num_threads(self.workers)
        try:
            step_arms(self._arms, actions, *out)
        finally:
            numba.set_num_threads(old)
