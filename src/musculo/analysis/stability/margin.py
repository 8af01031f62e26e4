"""The spectrum of the loop's delay map at one delay, and the delay margin over every delay at once.

:func:`spectra` reads the dominant eigenvalues of each side's map at D
samples (:meth:`musculo.analysis.delay_map.DelayMap.dominant`);
:func:`search_margin` counts the unstable eigenvalues at every delay
0 ... D_max from the count without delay and the frequencies where the
loop's gain crosses 1 (:meth:`~musculo.analysis.delay_map.DelayMap.unstable_counts`),
so the whole range costs about as much as one delay: a :class:`DelayMargin`.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...config.bounds import MAX_DELAY_S
from ...errors import ParameterError
from ...sim.record import max_run_bytes
from ..delay_map import ARNOLDI_K, DelayMap, Spectrum, SpectrumError
from ._surface import draw, plain, save_text, seconds

__all__ = ["DEFAULT_MAX_DELAY_S", "MAX_DELAY_SAMPLES", "DelayMargin", "search_margin", "spectra"]

#: The longest delay :func:`~musculo.analysis.stability.delay_margin` searches by default, s.
DEFAULT_MAX_DELAY_S = MAX_DELAY_S
#: The most delay samples a margin search may span (checked before anything is computed).
MAX_DELAY_SAMPLES = 10_000_000
#: Vectors of the map's dimension that reading the dominant eigenvalues holds at once (ARPACK's
#: 2 k + 1 Krylov vectors, at least 20, and its work space): the memory is this x 8 bytes x N.
SPECTRUM_VECTORS = max(2 * ARNOLDI_K + 1, 20) + 4


@dataclass(frozen=True)
class DelayMargin:
    """The delays (whole samples) at which the equilibrium is stable, searched from 0 to ``searched``.

    Attributes
    ----------
    margin_samples : int or None
        The largest D such that the loop is stable at every delay 0 ... D;
        None when it is unstable without delay.
    margin_s : float or None
        The same in s (D Ts).
    searched : int
        The longest delay searched, samples; ``searched_s`` in s.
    beyond : bool
        No delay in the range destabilises the loop (the margin is at least ``searched``).
    returns : bool
        Stability returns at a longer delay in the range after it was lost.
    windows : tuple of (int, int)
        Every range of delays [first, last] (samples) in which the loop is stable.
    crossings_hz : tuple of float
        The frequencies (Hz) at which eigenvalues cross the unit circle as the
        delay grows (where the loop's gain crosses 1); none: the delay never
        changes stability.
    period : Ts, s.
    lost_hz : float or None
        The frequency (Hz) of the pair that leaves the unit disk just beyond
        the margin (None if none does in the range).
    """

    margin_samples: int | None
    searched: int
    beyond: bool
    returns: bool
    windows: tuple[tuple[int, int], ...]
    crossings_hz: tuple[float, ...]
    period: float
    lost_hz: float | None = None

    @property
    def margin_s(self) -> float | None:
        """The margin in s (D Ts, to 12 digits); None when unstable without delay."""
        return None if self.margin_samples is None else seconds(self.margin_samples, self.period)

    @property
    def searched_s(self) -> float:
        """The longest delay searched, s."""
        return seconds(self.searched, self.period)

    def summary(self) -> str:
        """One line for the terminal: the margin, the frequency it is lost to, whether stability returns."""
        if self.margin_samples is None:
            head = "unstable without delay"
        elif self.beyond:
            head = f"stable at every delay up to {self.searched_s:g} s ({self.searched} samples) searched"
        else:
            head = f"delay margin {self.margin_s:.4g} s ({self.margin_samples} samples)"
            if self.lost_hz is not None:
                head += f", lost to a {self.lost_hz:.3g} Hz oscillation"
        if self.returns:
            later = [w for w in self.windows if self.margin_samples is None or w[0] > self.margin_samples + 1]
            shown = ", ".join(f"{a * self.period:.4g}-{b * self.period:.4g} s" for a, b in later[:4])
            head += f"; stability returns at longer delays ({shown}{', ...' if len(later) > 4 else ''})"
        elif not self.beyond:
            head += f"; it does not return at longer delays up to {self.searched_s:g} s"
        return head

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON: the fields, ``margin_s`` and ``searched_s`` (s)."""
        out = {f.name: plain(getattr(self, f.name)) for f in dataclasses.fields(self)}
        out["margin_s"] = self.margin_s
        out["searched_s"] = self.searched_s
        return out

    def save(self, folder: str | Path) -> Path:
        """Write ``margin.json`` into ``folder`` (created), atomically; return the folder."""
        return save_text(folder, "margin.json", json.dumps(self.to_dict(), indent=2) + "\n")

    def plot(self, path: str | Path | None = None):
        """The stable windows over the delay searched; a Figure, saved at ``path`` if given."""
        return draw("plot_margin", self, path)


def _from_counts(counts: np.ndarray, crossings_hz, period: float) -> DelayMargin:
    stable = counts == 0
    windows = []
    i = 0
    N = len(counts)
    while i < N:
        if stable[i]:
            j = i
            while j + 1 < N and stable[j + 1]:
                j += 1
            windows.append((int(i), int(j)))
            i = j + 1
        else:
            i += 1
    margin = windows[0][1] if stable[0] else None
    beyond = bool(stable.all())
    returns = len(windows) > (1 if stable[0] else 0)
    return DelayMargin(margin, N - 1, beyond, bool(returns), tuple(windows), tuple(crossings_hz), period)


def max_samples(max_delay: float | None, period: float) -> int:
    """The longest delay a margin search spans, samples: ``max_delay`` s (:data:`DEFAULT_MAX_DELAY_S`).

    Raises
    ------
    ParameterError
        (field ``max_delay``) For a value that is not a number of s > 0, or
        that spans more than :data:`MAX_DELAY_SAMPLES` periods of ``period`` s.
    """
    limit = DEFAULT_MAX_DELAY_S if max_delay is None else max_delay
    if (
        isinstance(limit, bool)
        or not isinstance(limit, (int, float))
        or not math.isfinite(limit)
        or limit <= 0
    ):
        raise ParameterError(f"must be a number of s > 0, got {max_delay!r}", field="max_delay")
    samples = limit / period
    if samples > MAX_DELAY_SAMPLES:
        raise ParameterError(
            f"{limit:g} s is {samples:.3g} control periods, more than the {MAX_DELAY_SAMPLES:,} a search "
            "may span",
            field="max_delay",
        )
    return max(1, int(math.floor(samples + 1e-9)))


def check_map_size(m: DelayMap, delay: int, period: float) -> None:
    """Refuse a delay whose map is too large to read in memory, before anything is allocated.

    Raises
    ------
    ParameterError
        (field ``controller.delay``) When the dominant eigenvalues of the
        n (D + 1) + r dimensional map would need more than
        :func:`musculo.sim.record.max_run_bytes` (the memory one run may take).
    """
    need = 8 * SPECTRUM_VECTORS * m.size(delay)
    limit = max_run_bytes()
    if need > limit:
        raise ParameterError(
            f"{seconds(delay, period):g} s is {delay:,} control periods: its map of {m.size(delay):,} "
            f"numbers would need {need / 2**30:.3g} GiB to read, more than the "
            f"{limit / 2**30:.3g} GiB a run may take (MUSCULO_MAX_RUN_BYTES)",
            field="controller.delay",
        )


def spectra(maps: dict[str, DelayMap], delay: int, period: float, guesses=None) -> dict[str, Spectrum]:
    """The dominant eigenvalues of each side's map at ``delay`` samples (sizes checked first).

    Parameters
    ----------
    maps : dict of DelayMap
        One map per side ("" for a smooth loop; "activating", "deactivating").
    delay : int
        D, samples.
    period : float
        Ts, s (for the message of a map too large).
    guesses : array, optional
        Eigenvalues at a nearby delay, polished by Newton's method.

    Returns
    -------
    dict of Spectrum

    Raises
    ------
    ParameterError
        (field ``controller.delay``) For a map too large to read
        (:func:`check_map_size`), or too large to solve densely where the
        fast methods' certificate fails.
    """
    for m in maps.values():
        check_map_size(m, delay, period)
    try:
        return {name: m.dominant(delay, guesses=guesses) for name, m in maps.items()}
    except SpectrumError as exc:
        raise ParameterError(
            f"{seconds(delay, period):g} s: {exc}; a shorter delay can be read", field="controller.delay"
        ) from None


def search_margin(maps: dict[str, DelayMap], feedback: bool, period: float, upto: int) -> DelayMargin:
    """The delay margin of the maps (the worse side at every delay), over the delays 0 ... ``upto``.

    Parameters
    ----------
    maps : dict of DelayMap
        One map per side.
    feedback : bool
        The delayed view enters the control law (without it the count is that of D = 0 at every D).
    period : float
        Ts, s.
    upto : int
        The longest delay searched, samples (:func:`max_samples`).

    Returns
    -------
    DelayMargin
    """
    counts = None
    hz: list[float] = []
    outward: list[tuple[float, float]] = []  # (delay, Hz) of every pair leaving the unit disk
    for m in maps.values():
        if feedback:
            c = m.unstable_counts(upto)
            for x in m.crossings():
                hz.append(x.omega / (2 * math.pi * period))
                if x.direction > 0:
                    outward += [(float(d), hz[-1]) for d in x.delays(upto)]
        else:
            c = np.full(upto + 1, int(np.sum(np.abs(m.eigenvalues(0)) > 1.0)))
        counts = c if counts is None else np.maximum(counts, c)
    out = _from_counts(counts, sorted(set(round(h, 12) for h in hz)), period)
    if out.margin_samples is not None and not out.beyond:
        beyond = [(d, f) for d, f in outward if out.margin_samples < d <= out.margin_samples + 1]
        if beyond:
            out = dataclasses.replace(out, lost_hz=min(beyond)[1])
    return out
