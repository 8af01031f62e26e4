"""The result of a run on a chain arm: :class:`ChainResult` (``summary``, ``to_dict``, ``save``, ``plot``)."""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..files import write_text
from ..sim.record import Status

__all__ = ["REACH_TOLERANCE_M", "ChainResult"]

#: The distance to the target within which a reach counts as done (MyoSuite's reach tasks), m.
REACH_TOLERANCE_M = 0.0125


def _plain(v):
    if isinstance(v, np.ndarray):
        return [_plain(x) for x in v.tolist()] if v.ndim else _plain(v.item())
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return _plain(v.item())
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


@dataclass(frozen=True, eq=False)
class ChainResult:
    """One run on a chain arm, one row per control sample (t = 0 included).

    Attributes
    ----------
    scenario, controller, model : str
        The scenario's name, the controller's kind, the model's file.
    joints, muscles : tuple of str
        The independent joints (columns of ``z``) and the muscles (of ``tension``).
    t : (K+1,) s. z : (K+1, n) rad. x : (K+1, 3) m, world frame.
    tension : (K+1, m) N, commanded. ctrl : (K+1, m) the controls (activations).
    v : (K+1,) the output limit's scale.
    xd, zd, uf : the target end point (m), posture (rad), feed-forward (N).
    lam_min : float or None
        The feed-forward's smallest stiffness eigenvalue, N m/rad.
    weak_joints : tuple of str
    optimum : str
    status : Status
        How the run ended; ``samples`` the control samples it ran.
    clips : int
        Activations clipped to [0, 1] (or tensions to >= 0) over the run.
    """

    scenario: str
    controller: str
    model: str
    joints: tuple
    muscles: tuple
    t: np.ndarray
    z: np.ndarray
    x: np.ndarray
    tension: np.ndarray
    ctrl: np.ndarray
    v: np.ndarray
    xd: np.ndarray
    zd: np.ndarray
    uf: np.ndarray
    lam_min: float | None
    weak_joints: tuple
    optimum: str
    status: Status
    samples: int
    clips: int

    @classmethod
    def assemble(cls, prepared, rec, status: Status, samples: int, clips: int) -> ChainResult:
        """The result of ``prepared``'s record ``rec`` (rows past the last sample dropped)."""
        rows = min(samples + 1, rec.z.shape[0]) if status != Status.FINISHED else rec.z.shape[0]
        Ts = prepared.control.period
        d = prepared.design
        return cls(
            scenario=prepared.scenario.name,
            controller=prepared.scenario.controller.kind,
            model=Path(prepared.chain.path).name,
            joints=prepared.chain.joints,
            muscles=prepared.chain.muscles,
            t=np.arange(rows) * Ts,
            z=rec.z[:rows].copy(),
            x=rec.x[:rows].copy(),
            tension=rec.tension[:rows].copy(),
            ctrl=rec.ctrl[:rows].copy(),
            v=rec.v[:rows].copy(),
            xd=np.array(d.xd),
            zd=np.array(d.zd),
            uf=np.array(d.uf),
            lam_min=d.lam_min,
            weak_joints=d.weak_joints,
            optimum=d.optimum,
            status=status,
            samples=samples,
            clips=clips,
        )

    @property
    def diverged(self) -> bool:
        """Whether the run stopped before its end."""
        return self.status != Status.FINISHED

    @property
    def reason(self) -> str:
        """Why the run stopped, in words ("finished" when it did not)."""
        return self.status.reason

    def error(self) -> np.ndarray:
        """(K+1,) the end point's distance to the target, m."""
        return np.linalg.norm(self.x - self.xd, axis=1)

    def metrics(self, tolerance: float = REACH_TOLERANCE_M) -> dict[str, Any]:
        """The run's figures: final and steady-state error, settling, oscillation (SI units).

        Parameters
        ----------
        tolerance : float
            The distance to the target that counts as reached, m.

        Returns
        -------
        dict
            ``final_error_m``; ``steady_state_error_m`` (the mean over the last
            10 % of the run); ``max_error_m``; ``settled_s`` (the time from which
            the error stays within ``tolerance``, None if it does not);
            ``swing_m`` (the error's peak to peak over the last 20 %: a limit
            cycle shows there); ``diverged``, ``status``.
        """
        e = self.error()
        finite = e[np.isfinite(e)]
        tail = finite[int(0.9 * len(finite)) :] if len(finite) else finite
        late = finite[int(0.8 * len(finite)) :] if len(finite) else finite
        inside = e <= tolerance
        settled = None
        if not self.diverged and len(e) and inside[-1]:
            outside = np.nonzero(~inside)[0]
            settled = float(self.t[outside[-1] + 1]) if len(outside) else 0.0
        return {
            "final_error_m": float(finite[-1]) if len(finite) else None,
            "steady_state_error_m": None if self.diverged or not len(tail) else float(np.mean(tail)),
            "max_error_m": float(np.max(finite)) if len(finite) else None,
            "settled_s": settled,
            "tolerance_m": tolerance,
            "swing_m": float(np.ptp(late)) if len(late) else None,
            "clips": self.clips,
            "diverged": self.diverged,
            "status": self.status.name.lower(),
        }

    def summary(self) -> str:
        """One line: the run's outcome."""
        m = self.metrics()
        head = f"{self.scenario} / {self.controller} on {self.model}"
        if self.diverged:
            return f"{head}: {self.status.reason} at t = {self.t[-1]:.3g} s"
        settled = "never within" if m["settled_s"] is None else f"within {1e3 * m['tolerance_m']:.3g} mm from"
        when = "" if m["settled_s"] is None else f" t = {m['settled_s']:.3g} s"
        return (
            f"{head}: final error {1e3 * m['final_error_m']:.3g} mm, {settled}"
            f"{when if when else ' ' + format(1e3 * m['tolerance_m'], '.3g') + ' mm'}, "
            f"last-20% swing {1e3 * m['swing_m']:.3g} mm"
        )

    def to_dict(self) -> dict[str, Any]:
        """The run's set-up and figures as plain JSON data (the trajectory is in ``save``'s CSV)."""
        return {
            "scenario": self.scenario,
            "controller": self.controller,
            "model": self.model,
            "joints": list(self.joints),
            "muscles": list(self.muscles),
            "xd_m": _plain(self.xd),
            "theta_d_rad": dict(zip(self.joints, _plain(self.zd), strict=True)),
            "uf_N": dict(zip(self.muscles, _plain(self.uf), strict=True)),
            "lam_min_Nm_per_rad": _plain(self.lam_min),
            "weak_joints": list(self.weak_joints),
            "optimum": self.optimum,
            "samples": self.samples,
            "metrics": _plain(self.metrics()),
        }

    def csv(self) -> str:
        """The trajectory: t, the joints, the end point, its error, v, then each muscle's tension."""
        out = io.StringIO()
        w = csv.writer(out, lineterminator="\n")
        w.writerow(
            ["t_s", *[f"{j}_rad" for j in self.joints], "x_m", "y_m", "z_m", "error_m", "v"]
            + [f"{mu}_N" for mu in self.muscles]
        )
        e = self.error()
        for k in range(len(self.t)):
            w.writerow(
                [f"{self.t[k]:.6g}", *(f"{v:.9g}" for v in self.z[k]), *(f"{v:.9g}" for v in self.x[k])]
                + [f"{e[k]:.9g}", f"{self.v[k]:.9g}", *(f"{v:.9g}" for v in self.tension[k])]
            )
        return out.getvalue()

    def save(self, folder: str | Path) -> Path:
        """Write ``trajectory.csv`` and ``metrics.json`` into ``folder`` (created), atomically; the folder."""
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        write_text(out / "trajectory.csv", self.csv())
        write_text(out / "metrics.json", json.dumps(self.to_dict(), indent=2) + "\n")
        return out

    def plot(self, path: str | Path | None = None):
        """The end point's error and the joint angles over time; a matplotlib Figure (saved at ``path``)."""
        from ..figures.chain import plot_chain_run

        return plot_chain_run(self, path=path)
