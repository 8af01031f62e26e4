"""Where the arm goes and how the run is sampled: :class:`Task` and :class:`SimSettings`."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParameterError
from .checks import pair, scalar, show
from .checks import seed as check_seed

__all__ = ["MAX_SUBSTEPS", "SimSettings", "Task"]

#: The most RK4 steps per control period (a bound on the work of one sample).
MAX_SUBSTEPS = 10_000


@dataclass(frozen=True)
class Task:
    """Where the arm starts and where it must go.

    The start and the target are end points (``x0``, ``xd``), or postures
    (``theta0``, ``theta_d``), which then take their place: a run puts the
    arm at ``theta0`` and ``x0`` becomes the plant's end point there (the
    same for ``theta_d`` and ``xd``). Points are checked against the reach
    of the plant that runs them, postures against its joint ranges.

    Attributes
    ----------
    x0 : (float, float)
        Initial end-point position in m; the arm rests there before t = 0.
    xd : (float, float)
        Desired end-point position in m.
    duration : float
        Simulated time in s.
    theta0, theta_d : (float, float) or None
        Initial and desired joint angles in rad, instead of ``x0``, ``xd``.
    """

    x0: tuple[float, float] = (-0.2, 0.2)
    xd: tuple[float, float] = (0.0, 0.4)
    duration: float = 10.0
    theta0: tuple[float, float] | None = None
    theta_d: tuple[float, float] | None = None

    def __post_init__(self):
        object.__setattr__(self, "x0", pair("task.x0", self.x0))
        object.__setattr__(self, "xd", pair("task.xd", self.xd))
        object.__setattr__(self, "duration", scalar("task.duration", self.duration, positive=True))
        for key in ("theta0", "theta_d"):
            if getattr(self, key) is not None:
                object.__setattr__(self, key, pair(f"task.{key}", getattr(self, key)))


@dataclass(frozen=True)
class SimSettings:
    """Sampling and integration.

    Attributes
    ----------
    control_period : float
        Controller sample period Ts in s (zero-order hold between samples).
    substeps : int
        RK4 steps of the plant per control period, 1 to :data:`MAX_SUBSTEPS`;
        dt = Ts / substeps.
    max_speed : float
        A joint speed above this (rad/s) marks the run as diverged.
    seed : int
        Fixes every random draw of the run (camera and muscle noise, SPEC
        sec. 11), a whole number in [0, 2**32): the same seed gives the same run,
        on either plant. Without noise nothing is drawn and the seed changes
        nothing.
    """

    control_period: float = 0.001
    substeps: int = 1
    max_speed: float = 100.0
    seed: int = 0

    def __post_init__(self):
        object.__setattr__(
            self,
            "control_period",
            scalar("sim.control_period", self.control_period, positive=True),
        )
        n = self.substeps
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_SUBSTEPS:
            raise ParameterError(
                f"must be a whole number from 1 to {MAX_SUBSTEPS}, got {show(n)}", field="sim.substeps"
            )
        object.__setattr__(self, "max_speed", scalar("sim.max_speed", self.max_speed, positive=True))
        object.__setattr__(self, "seed", check_seed("sim.seed", self.seed))
