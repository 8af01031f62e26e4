"""The result of one simulation: time series, status, metrics, saving."""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ParameterError
from ..files import write_text
from ..physics.hill import check_length_range, hill_parameters
from .metrics import N_METRICS, NO_STEP_M, _metrics, has_step, metrics_dict
from .record import Status

if TYPE_CHECKING:  # pragma: no cover
    from ..config.controller import ControllerConfig
    from ..config.scenario import Scenario

__all__ = ["Result", "TRAJECTORY_COLUMNS"]


def trajectory_columns(n_muscles: int = 6, hill: bool = False) -> tuple[str, ...]:
    """Header of ``trajectory.csv``: SI units, one row per control sample.

    With Hill-type muscles the muscle commands ``ctrl1..m`` and activations
    ``act1..m`` (dimensionless) follow ``v``.
    """
    extra = (*(f"ctrl{j + 1}" for j in range(n_muscles)), *(f"act{j + 1}" for j in range(n_muscles)))
    return (
        "t",
        "theta1",
        "theta2",
        "dtheta1",
        "dtheta2",
        "x",
        "y",
        "dx",
        "dy",
        *(f"alpha{j + 1}" for j in range(n_muscles)),
        "v",
        *(extra if hill else ()),
    )


TRAJECTORY_COLUMNS = trajectory_columns(6)


@dataclass(frozen=True, eq=False)
class Result:
    """Time series of one run, one row per control sample including t = 0.

    Attributes
    ----------
    t : (n,) time in s.
    theta, dtheta : (n, 2) joint angles (rad) and speeds (rad/s).
    x, dx : (n, 2) end-point position (m) and velocity (m/s).
    alpha : (n, m) muscle tensions applied from each sample on (N); with
        Hill-type muscles, the tensions they produce at each sample.
    v : (n,) the output-limit scale v of eq. 18 (1 when not limiting).
    pull_clips : number of (sample, muscle) tensions the pull-only rule set to 0.
    status : how the run ended, a :class:`~musculo.sim.record.Status`; its
        ``reason`` (also :attr:`reason`) says why it stopped early, empty when
        it finished.
    scenario, controller : what was simulated.
    plant : ``"builtin"`` or ``"mujoco"``.
    muscle_names : one name per column of ``alpha`` (default: the scenario's
        muscles; a MuJoCo user model's actuator names).
    ctrl, act : (n, m) muscle commands and activations in [0, 1] of Hill-type
        muscles (SPEC sec. 4b); None for ideal muscles.
    infeasible : number of (sample, muscle) desired tensions a Hill-type
        muscle could not produce at that sample.

    Warns
    -----
    SetupWarning
        When built for a run of the built-in arm with Hill-type muscles whose
        muscles left their length ranges over the run
        (:func:`musculo.physics.hill.check_length_range`).
    """

    scenario: Scenario
    controller: ControllerConfig
    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    x: np.ndarray
    dx: np.ndarray
    alpha: np.ndarray
    v: np.ndarray
    pull_clips: int = 0
    status: Status = Status.FINISHED
    plant: str = "builtin"
    muscle_names: tuple[str, ...] = ()
    ctrl: np.ndarray | None = None
    act: np.ndarray | None = None
    infeasible: int = 0
    _metrics_cache: dict = field(default_factory=dict, repr=False)

    @property
    def reason(self) -> str:
        """Why the run stopped early (its :attr:`status`'s reason); empty when it finished."""
        return self.status.reason

    @property
    def diverged(self) -> bool:
        """True when the run stopped early (non-finite state, excessive speed, a failing plant)."""
        return self.status.diverged

    def __post_init__(self):
        if not self.muscle_names:
            object.__setattr__(self, "muscle_names", self.scenario.muscles.names)
        if len(self.muscle_names) != self.alpha.shape[1]:
            raise ParameterError(
                f"{len(self.muscle_names)} names for {self.alpha.shape[1]} tension columns",
                field="muscle_names",
            )
        sc = self.scenario
        if self.plant == "builtin" and self.ctrl is not None and sc.hill is not None:
            # the muscles of the built-in arm: did the run keep them in their length ranges?
            params = hill_parameters(sc.hill, sc.arm, sc.muscles)
            check_length_range(params, sc.arm, sc.muscles, self.theta)

    def metrics(self) -> dict:
        """The metrics of SPEC sec. 9, as written to ``metrics.json``.

        Keys: ``final_error_m``, ``steady_state_error_m``, ``settling_time_s``,
        ``settling_time_own_s``, ``overshoot_m``, ``peak_force_N``,
        ``mean_force_N``, ``saturated_fraction``, ``pull_clips``,
        ``diverged``, ``end_speed_m_s`` (mean end-point speed over the last
        second), ``at_rest`` (end speed at most
        :data:`~musculo.sim.metrics.REST_SPEED_M_S`) and
        ``infeasible_fraction`` (Hill-type muscles only). A value that does
        not exist (a run that never settles, the error of a diverged run, the
        settling to its own end of an arm still moving, the infeasible
        fraction of ideal muscles, the settling time to x_d and the overshoot
        of a task with no step, ``|x0 - x_d|`` below
        :data:`~musculo.sim.metrics.NO_STEP_M`) is ``None``.
        """
        if not self._metrics_cache:
            out = np.empty(N_METRICS)
            _metrics(
                np.ascontiguousarray(self.x),
                np.ascontiguousarray(self.dx),
                np.ascontiguousarray(self.alpha),
                np.ascontiguousarray(self.v),
                len(self.t),
                self.scenario.sim.control_period,
                np.array(self.scenario.task.x0),
                np.array(self.scenario.task.xd),
                self.diverged,
                out,
            )
            frac = None if self.ctrl is None else self.infeasible / max(1, self.alpha.size)
            self._metrics_cache.update(metrics_dict(out, self.pull_clips, self.diverged, frac))
        return dict(self._metrics_cache)

    def table(self) -> np.ndarray:
        """The trajectory as one (n, 10 + m) array (Hill: 10 + 3 m) in the column order of the CSV."""
        cols = [self.t, self.theta, self.dtheta, self.x, self.dx, self.alpha, self.v]
        if self.ctrl is not None:
            cols += [self.ctrl, self.act]
        return np.column_stack(cols)

    def save(self, folder: str | Path) -> Path:
        """Write ``trajectory.csv`` and ``metrics.json`` into ``folder`` (created); returns the folder."""
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        buf = io.StringIO(newline="")
        writer = csv.writer(buf, lineterminator="\n")  # not csv's default "\r\n"
        writer.writerow(trajectory_columns(self.alpha.shape[1], hill=self.ctrl is not None))
        writer.writerows((self.table() + 0.0).tolist())  # + 0.0 turns -0.0 into 0.0
        write_text(out / "trajectory.csv", buf.getvalue())
        write_text(out / "metrics.json", json.dumps(self.to_dict(), indent=2) + "\n")
        return out

    def to_dict(self) -> dict:
        """Plain data for JSON, the content of ``metrics.json``: the metrics, the reason and what ran.

        The time series are :meth:`table` (``trajectory.csv``).
        """
        return {
            **{k: v + 0.0 if isinstance(v, float) else v for k, v in self.metrics().items()},
            "reason": self.reason,
            "scenario": self.scenario.name,
            "controller": self.controller.kind,
            "plant": self.plant,
        }

    def summary(self) -> str:
        """A few lines for a terminal."""
        m = self.metrics()

        def fmt(value, unit, scale=1.0, digits=2):
            if value is None:
                return "n/a"
            shown = value * scale
            # a huge number (a run that blows up) to 4 significant digits, not hundreds of them
            return f"{shown:.{digits}f} {unit}" if abs(shown) < 1e9 else f"{shown:.4g} {unit}"

        task = self.scenario.task
        step = has_step(task.x0, task.xd)
        no_step = f"none (no step: |x0 - x_d| < {NO_STEP_M * 1e6:g} um)"
        lines = [
            f"{self.scenario.name} / {self.controller.kind} ({self.plant} plant): "
            + ("DIVERGED: " + self.reason if self.diverged else f"{self.t[-1]:.3f} s simulated"),
            f"  final error        {fmt(m['final_error_m'], 'mm', 1e3)}",
            f"  steady-state error {fmt(m['steady_state_error_m'], 'mm', 1e3)}",
            f"  settling time (5%) {fmt(m['settling_time_s'], 's') if step else no_step} to target, "
            + (
                f"{fmt(m['settling_time_own_s'], 's')} to own final position"
                if m["at_rest"] is not False
                else "none to its own end: still moving"
            ),
            f"  end speed          {fmt(m['end_speed_m_s'], 'mm/s', 1e3)} over the last second"
            + (" (NOT AT REST)" if m["at_rest"] is False else ""),
            f"  overshoot          {fmt(m['overshoot_m'], 'mm', 1e3) if step else no_step}",
            f"  tension            peak {fmt(m['peak_force_N'], 'N', digits=1)}, "
            f"mean {fmt(m['mean_force_N'], 'N', digits=1)}",
            f"  v < 1 on {100 * (m['saturated_fraction'] or 0):.1f} % of samples; "
            f"{m['pull_clips']} pull-only clips",
        ]
        if self.act is not None:
            lines.append(
                f"  Hill-type muscles  {self.controller.activation or 'inverse'} mapping; activation "
                f"{self.act.min():.3f} to {self.act.max():.3f}; desired tension infeasible on "
                f"{100 * m['infeasible_fraction']:.1f} % of (sample, muscle) pairs"
            )
        return "\n".join(lines)

    def plot(self, path: str | Path | None = None, **kwargs):
        """Plot this result, saved to ``path`` when given (see :func:`musculo.figures.plots.plot_results`)."""
        from ..figures.plots import plot_results

        return plot_results([self], path=path, **kwargs)
