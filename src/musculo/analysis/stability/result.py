"""The verdict at one delay: :class:`StabilityResult`, from the spectrum of each side's map.

rho is the spectral radius (with Hill-type muscles, the larger of the two
sides'); the loop is stable when no side has an eigenvalue outside the unit
circle. decay_time_s is -Ts / ln rho for rho < 1 and None otherwise (an
unstable loop has growth_time_s = Ts / ln rho instead; a JSON file cannot
hold inf).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._surface import draw, plain, save_text
from .analyse import Analysis
from .equilibrium import LoopEquilibrium
from .margin import DelayMargin, spectra

__all__ = ["N_DOMINANT", "StabilityResult", "mode_line", "verdict"]

#: Eigenvalues reported.
N_DOMINANT = 6


def mode_line(lam: complex, frequency_hz: float, period: float) -> str:
    """One eigenvalue for the terminal: its modulus, frequency and decay (or growth) time, s."""
    rho = abs(lam)
    if rho < 1.0:
        time = f"decay {-period / math.log(rho):.4g} s"
    elif rho > 1.0:
        time = f"growing, growth time {period / math.log(rho):.4g} s"
    else:
        time = "on the unit circle"
    return f"  eigenvalue |{rho:.9f}| at {frequency_hz:.4g} Hz ({time})"


@dataclass(frozen=True)
class StabilityResult:
    """The local stability of a scenario's closed loop at its equilibrium (SPEC sec. 10).

    Attributes
    ----------
    scenario, controller : str
        The scenario's name and the controller's kind.
    delay_samples : int
        D = T / Ts; ``delay_s`` is T, ``period_s`` Ts.
    equilibrium : LoopEquilibrium
    found : bool
        An equilibrium exists (else ``reason`` says why, and nothing below is computed).
    spectral_radius : float or None
        rho, the largest modulus of the map's eigenvalues (with Hill-type
        muscles, the larger of the two sides).
    stable : bool
        rho < 1: every small perturbation decays.
    decay_time_s : float or None
        -Ts / ln rho, the time a perturbation takes to shrink by e (s), for a
        stable loop; None otherwise.
    growth_time_s : float or None
        Ts / ln rho for an unstable loop (its fastest growth, s); None otherwise.
    unstable : int
        Eigenvalues outside the unit circle.
    eigenvalues : (k,) complex array
        The dominant eigenvalues, largest modulus first, one per conjugate pair.
    frequencies_hz : (k,) array
        arg(lambda) / (2 pi Ts) of each.
    dimension : int
        Of the map: n (D + 1) + r (n without feedback: the delay then plays no part).
    delay_enters : bool
        The delayed view enters the control law.
    limits : tuple of str
        The limits acting at the equilibrium, with their margins.
    one_sided : bool
        The map is not differentiable at the equilibrium; ``one_sided_reason`` says why.
    sides : dict
        With Hill-type muscles: the spectral radius of each side
        ("activating", "deactivating").
    method : str
        How the spectrum was read (dense, or certified shift-invert Arnoldi).
    bound : float or None
        No eigenvalue's modulus exceeds this (certified).
    steps : dict
        The central-difference steps.
    margin : DelayMargin or None
        With ``margin=True``.
    plant : str
        ``"builtin"`` or ``"mujoco"``: whose period map was linearised.
    model : str
        With ``plant="mujoco"``: the user's model file, or ``"exported"``
        (the scenario's arm exported to MJCF).
    """

    scenario: str
    controller: str
    delay_samples: int
    delay_s: float
    period_s: float
    equilibrium: LoopEquilibrium
    found: bool
    reason: str = ""
    spectral_radius: float | None = None
    stable: bool = False
    decay_time_s: float | None = None
    growth_time_s: float | None = None
    unstable: int = 0
    eigenvalues: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))
    frequencies_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    dimension: int = 0
    delay_enters: bool = True
    limits: tuple[str, ...] = ()
    one_sided: bool = False
    one_sided_reason: str = ""
    sides: dict[str, float] = field(default_factory=dict)
    method: str = ""
    bound: float | None = None
    steps: dict[str, float] = field(default_factory=dict)
    margin: DelayMargin | None = None
    plant: str = "builtin"
    model: str = ""

    def summary(self) -> str:
        """A few lines for the terminal: the verdict, the equilibrium, the dominant modes, the limits."""
        head = f"{self.scenario} / {self.controller}, T = {self.delay_s:g} s ({self.delay_samples} samples)"
        if self.plant != "builtin":
            head += f", plant {self.plant} ({self.model or 'exported'})"
        if not self.found:
            return f"{head}\nno equilibrium: {self.reason}"
        lines = [head, self.equilibrium.summary()]
        verdict = (
            "STABLE" if self.stable else f"UNSTABLE ({self.unstable} eigenvalues outside the unit circle)"
        )
        rho = f"spectral radius {self.spectral_radius:.9f}"
        if self.stable:
            lines.append(f"{verdict}: {rho}, decay time {self.decay_time_s:.4g} s")
        else:
            lines.append(f"{verdict}: {rho}, growth time {self.growth_time_s:.4g} s")
        if not self.delay_enters:
            lines.append("no feedback: the delay plays no part")
        for lam, f in list(zip(self.eigenvalues, self.frequencies_hz, strict=True))[:4]:
            lines.append(mode_line(lam, f, self.period_s))
        lines += [f"limit: {text}" for text in self.limits]
        if self.one_sided:
            lines.append(f"one-sided: {self.one_sided_reason}")
        if self.margin is not None:
            lines.append(self.margin.summary())
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON: complex numbers as [re, im], SI units."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name in ("equilibrium", "margin"):
                value = None if value is None else value.to_dict()
            else:
                value = plain(value)
            out[f.name] = value
        return out

    def save(self, folder: str | Path) -> Path:
        """Write ``stability.json`` into ``folder`` (created), atomically; return the folder."""
        return save_text(folder, "stability.json", json.dumps(self.to_dict(), indent=2) + "\n")

    def plot(self, path: str | Path | None = None):
        """The eigenvalues near the unit circle (and the stable windows over the delay); a Figure."""
        return draw("plot_stability", self, path)


def verdict(a: Analysis, delay: int, margin: DelayMargin | None = None, guesses=None) -> StabilityResult:
    """The :class:`StabilityResult` of an analysis at ``delay`` samples.

    Parameters
    ----------
    a : Analysis
        The equilibrium and linear maps (:func:`~musculo.analysis.stability.analyse.analyse`).
    delay : int
        D, samples (0 plays no part without feedback).
    margin : DelayMargin, optional
        Carried into the result.
    guesses : array, optional
        Eigenvalues at a nearby delay, polished by Newton's method.

    Returns
    -------
    StabilityResult

    Raises
    ------
    ParameterError
        For a delay whose map is too large to read (field ``controller.delay``).
    """
    run = a.run
    period = a.period
    base = dict(
        scenario=run.scenario.name,
        controller=run.controller.kind,
        delay_samples=int(delay),
        delay_s=delay * period,
        period_s=period,
        equilibrium=a.equilibrium,
        **a.plant,
    )
    if not a.equilibrium.found:
        return StabilityResult(found=False, reason=a.equilibrium.reason, **base)
    feedback = a.loop.feedback
    D = int(delay) if feedback else 0
    sides = spectra(a.maps, D, period, guesses=guesses)
    worst = max(sides, key=lambda k: sides[k].radius)
    sp = sides[worst]
    rho = sp.radius
    ev = sp.eigenvalues
    ev = ev[ev.imag >= 0.0][:N_DOMINANT]
    stable = all(s.unstable == 0 for s in sides.values())
    return StabilityResult(
        found=True,
        spectral_radius=rho,
        stable=bool(stable),
        decay_time_s=(-period / math.log(rho)) if stable and rho < 1.0 else None,
        growth_time_s=(period / math.log(rho)) if rho > 1.0 else None,
        unstable=max(s.unstable for s in sides.values()),
        eigenvalues=ev,
        frequencies_hz=np.angle(ev) / (2.0 * math.pi * period),
        dimension=next(iter(a.maps.values())).size(D),
        delay_enters=feedback,
        limits=a.limits,
        one_sided=bool(a.one_sided_reason),
        one_sided_reason=a.one_sided_reason,
        sides={k: s.radius for k, s in sides.items()} if len(sides) > 1 else {},
        method=sp.method + ("" if sp.certified else " (not certified)"),
        bound=sp.bound,
        steps=a.steps,
        margin=margin,
        **base,
    )
