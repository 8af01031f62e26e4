"""The Gymnasium environment of one arm (:class:`MusculoEnv`) and what every environment shares.

An episode: the arm rests at the scenario's x0 at t = 0 and must reach a
target x_d (the scenario's, or one drawn from the task's targets), under
gravity, for ``task.duration`` seconds. Each step holds one action for one
control period Ts (1 ms) while the built-in plant integrates.

* **Observation** (float64): what the camera shows the controller, the
  frame taken at or before t - T (SPEC sec. 6, 11: delayed, held between
  frames, with the camera's noise): end point x (2, m), its velocity (2, m/s),
  the posture (2, rad); then the target x_d (2, m). With ``proprioception``
  also the arm's own state now: theta (2, rad), dtheta (2, rad/s) and, with
  Hill-type muscles, the muscle lengths (m, m) and velocities (m, m/s).
* **Action**: the muscle tensions in [0, alpha_max] N (``alpha_max`` of the
  scenario's controller, else ``max_tension``), or with Hill-type muscles
  the commands (activations) in [0, 1]; values outside are clipped (a muscle
  pulls only, up to its limit). ``[muscles] noise`` acts on the applied
  action (then clipped again), per step.
* **Reward** per step: -|x - x_d| / |x0 - x_d| - effort * mean_i (a_i / a_max)^2,
  x the true end point after the step, a the applied action: 0 at the
  target without effort; -1 where the arm started.
* **Termination**: the arm diverged (a state that is not finite, or a joint
  faster than ``sim.max_speed``); its last reward is then minus the steps
  left, counting this one, and the observation the last finite one.
  **Truncation**: the episode's time, ``task.duration`` / Ts steps, is up.
  A step before the first reset, or after a step that terminated or
  truncated the episode, raises :class:`ResetNeeded` (Gymnasium's
  ``ResetNeeded`` and a :class:`~musculo.errors.ScenarioError`): the single
  environment does not start a new episode by itself.

The compiled step is :mod:`musculo.envs._kernel`: the built-in plant's
steps and the one camera of the closed loop.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from ..config.checks import SEED_LIMIT, scalar
from ..config.checks import seed as check_seed
from ..config.controller import ControllerConfig
from ..config.load import load_scenario
from ..config.scenario import Scenario
from ..errors import MusculoError, PlantError, ScenarioError
from ..physics._hill import N_WORK
from ..run.plant import Plant
from ..sim.prepare import prepare, resolve
from ..sim.record import RUN_DTYPE, VIEW_WIDTH, max_run_bytes
from ._kernel import Arms, EnvParams, observation_size, step_arm
from .tasks import TASKS, EnvTask

__all__ = ["DEFAULT_EFFORT", "DEFAULT_MAX_TENSION", "EnvSetup", "MusculoEnv", "ResetNeeded"]

#: The action bound of a scenario whose controller sets no alpha_max, N.
DEFAULT_MAX_TENSION = 500.0
#: The weight of the effort term of the reward.
DEFAULT_EFFORT = 0.1
#: The most arms one vector environment may hold.
MAX_ARMS = 1 << 20


class ResetNeeded(ScenarioError, gymnasium.error.ResetNeeded):
    """A step the environment cannot take before a reset: Gymnasium's error, with musculo's ``field``."""


#: Gymnasium's words (its OrderEnforcing wrapper) for a step before the first reset.
STEP_BEFORE_RESET = "Cannot call env.step() before calling env.reset()"
#: The same for a step after the episode ended.
STEP_AFTER_END = (
    "Cannot call env.step() after the episode has terminated or been truncated: call env.reset() first"
)


class EnvSetup:
    """What an environment is, checked once: scenario, camera, targets, spaces, and the per-target settings.

    Parameters
    ----------
    task : str or EnvTask, optional
        A registered task (:data:`musculo.envs.tasks.TASKS`); default: the
        scenario's own target.
    scenario : Scenario or str, optional
        The scenario (default the task's); its arm, muscles, estimate, the
        camera of ``controller`` (delay, frame period, noise), muscle noise
        and duration.
    controller : str
        The kind whose camera the environment shows (a kind with feedback).
    proprioception : bool
        Also observe the arm's own state.
    effort : float
        The weight of the effort term of the reward (>= 0).
    max_tension : float
        The action bound in N when the controller sets no ``alpha_max``.
    plant : Plant or str
        The built-in arm, the only plant an environment steps (in one
        compiled step for all its arms); any other is refused naming ``plant``.
    """

    def __init__(
        self,
        task: str | EnvTask | None = None,
        scenario: Scenario | str | None = None,
        controller: str = "proposed",
        proprioception: bool = False,
        effort: float = DEFAULT_EFFORT,
        max_tension: float = DEFAULT_MAX_TENSION,
        plant: Plant | str = "builtin",
    ):
        if not Plant.of(plant).is_builtin:
            raise PlantError(
                "an environment steps the built-in arm, all its arms in one compiled step; "
                "step a MuJoCo plant with simulate() or the real-time Controller",
                field="plant",
            )
        if isinstance(task, str):
            if task not in TASKS:
                raise ScenarioError(f"unknown task {task!r}; tasks: {', '.join(TASKS)}", field="task")
            task = TASKS[task]
        if scenario is None:
            if task is None:
                raise ScenarioError("give a task or a scenario", field="task")
            scenario = task.scenario()
        scenario, ctrl = resolve(load_scenario(scenario), controller)
        if not ctrl.uses_feedback:
            raise ScenarioError(
                f"the environment shows the camera of a controller with feedback, not {ctrl.kind!r}",
                field="controller",
            )
        targets = task.targets(scenario) if task is not None else (scenario.task.xd,)
        self.task = task
        self.scenario = scenario
        self.controller: ControllerConfig = ctrl
        self.proprioception = bool(proprioception)
        self.effort = scalar("effort", effort, nonnegative=True)
        self.targets = np.array(targets, dtype=np.float64).reshape(-1, 2)
        self.prototypes = np.zeros(len(self.targets), dtype=RUN_DTYPE)
        packed = None
        for n, xd in enumerate(self.targets):
            try:
                sc = scenario.with_overrides({"task.xd": xd.tolist()}, ctrl.kind)
            except MusculoError as exc:
                raise exc.at(f"targets[{n}]: {exc.field}" if exc.field else f"targets[{n}]") from None
            if math.hypot(*np.subtract(sc.task.x0, sc.task.xd)) == 0.0:
                raise ScenarioError("the target is the start: the reward would divide by 0", field="task.xd")
            run = prepare(sc, sc.controller(ctrl.kind))
            self.prototypes[n] = run.settings
            if packed is None:
                packed = run
        self.hill = packed.is_hill
        self.n_muscles = packed.n_muscles
        self.packed = packed
        self.period = scenario.sim.control_period
        self.horizon = scenario.n_samples()
        alpha_max = ctrl.alpha_max
        if self.hill:
            self.bound = 1.0
        elif alpha_max is not None:
            self.bound = float(alpha_max)
        else:
            self.bound = scalar("max_tension", max_tension, positive=True)
        self.params = EnvParams(self.bound, self.effort, self.horizon, self.proprioception)
        m = self.n_muscles
        self.observation_space = spaces.Box(
            -np.inf, np.inf, shape=(observation_size(m, self.proprioception, self.hill),), dtype=np.float64
        )
        self.action_space = spaces.Box(0.0, self.bound, shape=(m,), dtype=np.float64)

    def arms(self, n: int) -> Arms:
        """Fresh arrays for ``n`` arms, every one due for a new episode (``n`` bounded first)."""
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_ARMS:
            raise ScenarioError(f"must be a whole number from 1 to {MAX_ARMS}, got {n!r}", field="num_envs")
        m = self.n_muscles
        s0 = self.prototypes[0]
        P = int(s0["frame_samples"])
        slots = (int(s0["delay_samples"]) + P - 1) // P + 1
        need = 8 * n * (slots * (VIEW_WIDTH + 2 * m) + m * (N_WORK + 6) + 40)
        limit = max_run_bytes()
        if need > limit:
            raise ScenarioError(
                f"{n} arms with a delay line of {slots} frames would need {need / 2**30:.3g} GiB, more than "
                f"the limit of {limit / 2**30:.3g} GiB (MUSCULO_MAX_RUN_BYTES)",
                field="num_envs",
            )
        p = self.packed
        settings = np.repeat(self.prototypes[:1], n)
        return Arms(
            settings,
            p.arm,
            np.ascontiguousarray(p.sites),
            p.arm_hat,
            np.ascontiguousarray(p.sites_hat),
            np.ascontiguousarray(p.hill),
            np.zeros((n, 4)),
            np.zeros(n, dtype=np.int64),
            np.zeros((n, slots, VIEW_WIDTH + 2 * m)),
            np.zeros((n, 2)),
            np.zeros((n, m, 2)),
            np.zeros((n, m)),
            np.zeros((n, 2, m)),
            np.zeros((n, 2, 2)),
            np.zeros((n, m)),
            np.zeros((n, 2, m)),
            np.zeros((n, 6)),
            np.zeros((n, 2)),
            np.zeros((n, 2, 2)),
            np.zeros((n, m, N_WORK)),
            np.zeros((n, m)),
            np.ones(n, dtype=np.bool_),
        )

    def begin(self, arms: Arms, which: np.ndarray, rng: np.random.Generator, options: dict | None) -> None:
        """Set the episode settings of the arms ``which`` (indices) for their next start.

        A target drawn uniformly from the targets (or ``options["target"]``,
        an index), and a noise seed drawn from ``rng`` (or
        ``options["noise_seed"]``).
        """
        options = options or {}
        k = len(which)
        if "target" in options:
            t = options["target"]
            if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or not 0 <= t < len(self.targets):
                raise ScenarioError(
                    f"must be an index from 0 to {len(self.targets) - 1}, got {t!r}", field="options.target"
                )
            choice = np.full(k, int(t))
        else:
            choice = rng.integers(len(self.targets), size=k) if len(self.targets) > 1 else np.zeros(k, int)
        if "noise_seed" in options:
            seed = options["noise_seed"]
            seeds = np.full(k, check_seed("options.noise_seed", seed, error=ScenarioError), dtype=np.uint64)
        else:
            seeds = rng.integers(0, SEED_LIMIT, size=k, dtype=np.int64).astype(np.uint64)
        arms.settings[which] = self.prototypes[choice]
        arms.settings["seed"][which] = seeds
        arms.reset[which] = True


class MusculoEnv(gymnasium.Env):
    """One arm as a Gymnasium environment (see the module docstring for its spaces and reward).

    Parameters are those of :class:`EnvSetup`. ``reset(options=...)`` takes
    ``target`` (an index into :attr:`targets`) and ``noise_seed`` (the
    episode's seed of the camera and muscle noise, SPEC sec. 11; default
    drawn from the environment's generator, which ``reset(seed=...)`` seeds).
    ``info`` holds the episode's ``target`` and ``noise_seed`` after a reset,
    nothing after a step.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        task: str | EnvTask | None = None,
        scenario: Scenario | str | None = None,
        controller: str = "proposed",
        proprioception: bool = False,
        effort: float = DEFAULT_EFFORT,
        max_tension: float = DEFAULT_MAX_TENSION,
        render_mode: str | None = None,
        plant: Plant | str = "builtin",
    ):
        if render_mode is not None:
            raise ScenarioError(
                "musculo's environments do not render; animate a run instead", field="render_mode"
            )
        self.setup = EnvSetup(task, scenario, controller, proprioception, effort, max_tension, plant)
        self.observation_space = self.setup.observation_space
        self.action_space = self.setup.action_space
        self._arms = self.setup.arms(1)
        m = self.setup.n_muscles
        self._action = np.zeros((1, m))
        self._obs = np.zeros((1, self.observation_space.shape[0]))
        self._reward = np.zeros(1)
        self._terminated = np.zeros(1, dtype=np.bool_)
        self._truncated = np.zeros(1, dtype=np.bool_)
        self._one = np.zeros(1, dtype=np.int64)
        self._refusal: str | None = STEP_BEFORE_RESET  # why a step cannot be taken now, None if it can

    @property
    def scenario(self) -> Scenario:
        return self.setup.scenario

    @property
    def targets(self) -> np.ndarray:
        """The targets an episode draws from, (K, 2), m."""
        return self.setup.targets.copy()

    @property
    def period(self) -> float:
        """The control period Ts, s: the time of one step."""
        return self.setup.period

    @property
    def state(self) -> np.ndarray:
        """The arm's state now, [th1, th2, dth1, dth2] (rad, rad/s): for analysis, not the observation."""
        return self._arms.state[0].copy()

    @property
    def end_point(self) -> np.ndarray:
        """The arm's true end point now, m."""
        return self._arms.xm[0].copy()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.setup.begin(self._arms, self._one, self.np_random, options)
        self._step()
        self._refusal = None
        s = self._arms.settings[0]
        info = {"target": np.array(s["xd"]), "noise_seed": int(s["seed"])}
        return self._obs[0].copy(), info

    def step(self, action):
        """One control period under ``action``: (observation, reward, terminated, truncated, info).

        Raises
        ------
        ResetNeeded
            Before the first :meth:`reset`, and after a step that terminated
            or truncated the episode (``field`` ``"step"``).
        ScenarioError
            An action of the wrong shape or not finite (``field`` ``"action"``).
        """
        if self._refusal is not None:
            raise ResetNeeded(self._refusal, field="step")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self._action.shape[1:] or not np.all(np.isfinite(a)):
            raise ScenarioError(
                f"expected {self._action.shape[1]} finite numbers, got {np.array2string(a, threshold=8)}",
                field="action",
            )
        self._action[0] = a
        self._step()
        if self._terminated[0] or self._truncated[0]:
            self._refusal = STEP_AFTER_END
        return (
            self._obs[0].copy(),
            float(self._reward[0]),
            bool(self._terminated[0]),
            bool(self._truncated[0]),
            {},
        )

    def _step(self) -> None:
        step_arm(
            self._arms,
            0,
            self._action,
            self._obs,
            self._reward,
            self._terminated,
            self._truncated,
            self.setup.params,
        )
