"""Where the feed-forward alone holds a chain arm, and how stiffly: :func:`chain_field` (SPEC sec. 13).

The feed-forward u_f is designed with the believed masses
(:func:`~musculo.mujoco.chain_run.design`); applied as held activations to
the true arm, it holds it where the net torque W t - g vanishes, t the
muscles' tensions at those activations and the arm's lengths there. Newton's
method from the target, z <- z + K^-1 (W t - g), K = -d(W t - g)/dz by central
differences, finds that rest posture; its distance to the target and the
stiffness there (the eigenvalues of the symmetric part of K, the weak
directions in joint names) are what the feed-forward alone does.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..files import write_text
from .chain_geometry import ChainGeometry
from .chain_model import ChainModel
from .chain_run import ChainDesign, design, held_at_start

__all__ = ["ChainField", "chain_field"]

#: Newton's iterations and the torque (N m) below which the rest posture is found.
NEWTON_STEPS = 50
NEWTON_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class ChainField:
    """The feed-forward's rest posture and stiffness on a chain arm.

    Attributes
    ----------
    scenario, model : str
    joints : tuple of str
    design : ChainDesign
        The feed-forward as designed (believed masses): u_f, its stiffness at the target.
    found : bool
        Whether Newton's method found a rest posture near the target.
    z_rest : (n,) rad, or None. x_rest : (3,) m, or None.
    error_m : float or None
        The rest posture's end point's distance to the target, m.
    eigenvalues : (n,) N m/rad
        Of the symmetric part of the true stiffness at the rest posture (at the target if none).
    weak_joints : tuple of str
        The joints of the smallest eigenvalue's direction.
    contacts : tuple of str
        The contacts MuJoCo finds at the rest posture.
    reason : str
        Why no rest posture was found ("" when one was).
    """

    scenario: str
    model: str
    joints: tuple
    design: ChainDesign
    found: bool
    z_rest: np.ndarray | None
    x_rest: np.ndarray | None
    error_m: float | None
    eigenvalues: np.ndarray
    weak_joints: tuple
    contacts: tuple
    reason: str = ""

    @property
    def stable(self) -> bool:
        """Whether the rest posture exists and the stiffness there is positive definite."""
        return self.found and float(self.eigenvalues[0]) > 0.0

    def summary(self) -> str:
        """A few lines: the design, the rest posture, its stiffness."""
        d = self.design
        lines = [
            f"{self.scenario} on {self.model}: {d.optimum}",
            f"  at the target: smallest stiffness eigenvalue {d.lam_min:.4g} N m/rad held "
            f"({d.lam_min_sources:.4g} as tension sources), weakest along {', '.join(d.weak_joints) or '-'}",
        ]
        if not self.found:
            lines.append(f"  no rest posture near the target: {self.reason}")
            return "\n".join(lines)
        verdict = "stable" if self.stable else "NOT stable"
        lines.append(
            f"  the feed-forward alone rests {1e3 * self.error_m:.3g} mm from the target, {verdict}: "
            f"smallest eigenvalue {self.eigenvalues[0]:.4g} N m/rad along "
            f"{', '.join(self.weak_joints) or '-'}"
        )
        if self.contacts:
            lines.append(f"  contacts there: {', '.join(self.contacts)}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON, SI units."""
        d = self.design

        def named(v):
            return None if v is None else dict(zip(self.joints, (float(x) for x in v), strict=True))

        return {
            "scenario": self.scenario,
            "model": self.model,
            "joints": list(self.joints),
            "optimum": d.optimum,
            "theta_d_rad": named(d.zd),
            "xd_m": [float(x) for x in d.xd],
            "lam_min_held_Nm_per_rad": d.lam_min,
            "lam_min_sources_Nm_per_rad": d.lam_min_sources,
            "weak_joints_at_target": list(d.weak_joints),
            "uf_N": [float(x) for x in d.uf],
            "found": self.found,
            "reason": self.reason,
            "theta_rest_rad": named(self.z_rest),
            "x_rest_m": None if self.x_rest is None else [float(x) for x in self.x_rest],
            "error_m": self.error_m,
            "eigenvalues_Nm_per_rad": [float(x) for x in self.eigenvalues],
            "weak_joints": list(self.weak_joints),
            "stable": self.stable,
            "contacts": list(self.contacts),
        }

    def save(self, folder: str | Path) -> Path:
        """Write ``field.json`` into ``folder`` (created), atomically; the folder."""
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        write_text(out / "field.json", json.dumps(self.to_dict(), indent=2) + "\n")
        return out

    def plot(self, path: str | Path | None = None):
        """The stiffness's eigenvalues at the target and at the rest posture; a matplotlib Figure."""
        from ..figures.chain import plot_chain_field

        return plot_chain_field(self, path=path)


def chain_field(chain: ChainModel, scenario) -> ChainField:
    """The feed-forward of ``scenario`` on ``chain``: its design, rest posture and stiffness.

    Parameters
    ----------
    chain : ChainModel
    scenario : ChainScenario

    Returns
    -------
    ChainField

    Raises
    ------
    PlantError, ParameterError
        As :func:`~musculo.mujoco.chain_run.design`.
    """
    chain, scenario = held_at_start(chain, scenario)
    d = design(chain, scenario)
    G = ChainGeometry(chain)
    muscle = G.muscle
    acts = np.where(muscle, d.activations, 0.0)  # tension sources keep u_f
    z = np.array(d.zd, dtype=float)
    found, reason = False, ""
    for _ in range(NEWTON_STEPS):
        tau, K = _stiffness_any(G, z, acts, d.uf, muscle)
        if np.max(np.abs(tau)) < NEWTON_TOL:
            found = True
            break
        try:
            step = np.linalg.solve(K, tau)
        except np.linalg.LinAlgError:
            reason = "the stiffness is singular on the way"
            break
        z = np.clip(z + step, G.lower, G.upper)
    else:
        reason = (
            f"Newton's method did not converge in {NEWTON_STEPS} steps "
            f"(torque left {np.abs(tau).max():.3g} N m)"
        )
    if not found and not reason:
        reason = "no rest posture"
    at = z if found else np.array(d.zd)
    _, K = _stiffness_any(G, at, acts, d.uf, muscle)
    lam, vec = np.linalg.eigh((K + K.T) / 2)
    weak = tuple(chain.joints[k] for k in np.argsort(-np.abs(vec[:, 0])) if abs(vec[k, 0]) >= 0.3)
    x = G.end_point(z) if found else None
    return ChainField(
        scenario=scenario.name,
        model=Path(chain.path).name,
        joints=chain.joints,
        design=d,
        found=found,
        z_rest=z if found else None,
        x_rest=x,
        error_m=None if x is None else float(np.linalg.norm(x - d.xd)),
        eigenvalues=lam,
        weak_joints=weak,
        contacts=tuple(G.contacts(z)) if found else (),
        reason=reason,
    )


def _stiffness_any(G: ChainGeometry, z, acts, uf, muscle, h: float = 1e-5):
    """Net torque and stiffness with muscles' activations held and sources' tensions held."""
    n = G.n

    def net(zz):
        s = G.statics(zz)
        t = np.where(muscle, s.passive + acts * np.where(muscle, s.active, 0.0), uf)
        return s.W @ t - s.g

    K = np.column_stack([-(net(z + h * e) - net(z - h * e)) / (2 * h) for e in np.eye(n)])
    return net(z), K
