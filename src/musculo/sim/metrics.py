"""Metrics of a run (SPEC sec. 9), compiled so batch runs compute them in place.

All take the recorded end-point path ``x`` (n, 2) in m, its velocity ``dx``
(n, 2) in m/s, tensions ``alpha`` (n, m) in N and the scale ``v`` (n,), one
row per control sample.

A run whose arm still moves at its end (``at_rest`` false: mean end-point
speed over the last second above :data:`REST_SPEED_M_S`) has no "own end" to
settle to: its ``settling_time_own_s`` is NaN, and its final error is the
error of one moment of a swing, not of a resting arm.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit

__all__ = ["METRIC_KEYS", "N_METRICS", "REST_SPEED_M_S"]

#: Keys of :meth:`musculo.Result.metrics`, in the order of the compiled array
#: (``pull_clips``, ``diverged`` and ``infeasible_fraction`` come from the run itself).
METRIC_KEYS = (
    "final_error_m",
    "steady_state_error_m",
    "settling_time_s",
    "settling_time_own_s",
    "overshoot_m",
    "peak_force_N",
    "mean_force_N",
    "saturated_fraction",
    "pull_clips",
    "diverged",
    "end_speed_m_s",
    "at_rest",
    "infeasible_fraction",
)
N_METRICS = len(METRIC_KEYS)
_END_SPEED = METRIC_KEYS.index("end_speed_m_s")
_AT_REST = METRIC_KEYS.index("at_rest")
#: Largest mean end-point speed over the last second (m/s) of a run that has
#: come to rest: 5 mm/s, so the end point travels about a third of the 5 %
#: settling band of the paper's motions (0.05 e0 = 14 mm) in that second. The
#: paper's runs that settle end below 0.7 mm/s (the integral's creep); delayed
#: feedback alone still swings at 0.3 m/s (swing-up) and 2.7 m/s (swing-down).
REST_SPEED_M_S = 5e-3


@jit
def _settling_index(x, n, cx, cy, e0):
    """First row after which |x - c| stays <= 0.05 e0; n if it never does."""
    thr = 0.05 * e0
    last = -1
    for i in range(n):
        dx = x[i, 0] - cx
        dy = x[i, 1] - cy
        if math.sqrt(dx * dx + dy * dy) > thr:
            last = i
    return last + 1


@jit
def _metrics(x, dx, alpha, v, n, period, x0, xd, diverged, out):
    """Write the metrics of the first ``n`` rows into ``out`` (see METRIC_KEYS).

    Errors, settling times, overshoot, end speed and ``at_rest`` (1.0 or
    0.0) are NaN for a diverged run: its end point means nothing. A settling
    time is NaN when the run never settles; the settling time to its own end
    also when the arm is not at rest at the end.
    """
    for k in range(out.shape[0]):
        out[k] = math.nan
    if n == 0:
        return
    # tensions
    peak = -math.inf
    total = 0.0
    m = alpha.shape[1]
    saturated = 0
    for i in range(n):
        for j in range(m):
            a = alpha[i, j]
            total += a
            if a > peak:
                peak = a
        if v[i] < 1.0:
            saturated += 1
    out[5] = peak
    out[6] = total / (n * m)
    out[7] = saturated / n
    if diverged:
        return
    ex = x[n - 1, 0] - xd[0]
    ey = x[n - 1, 1] - xd[1]
    out[0] = math.sqrt(ex * ex + ey * ey)
    # mean error over the last second (all rows if the run is shorter)
    first = max(0, n - 1 - int(round(1.0 / period)))
    acc = 0.0
    for i in range(first, n):
        ex = x[i, 0] - xd[0]
        ey = x[i, 1] - xd[1]
        acc += math.sqrt(ex * ex + ey * ey)
    out[1] = acc / (n - first)
    # mean end-point speed over the same last second
    acc = 0.0
    for i in range(first, n):
        acc += math.sqrt(dx[i, 0] * dx[i, 0] + dx[i, 1] * dx[i, 1])
    out[_END_SPEED] = acc / (n - first)
    at_rest = out[_END_SPEED] <= REST_SPEED_M_S
    out[_AT_REST] = 1.0 if at_rest else 0.0
    nx = xd[0] - x0[0]
    ny = xd[1] - x0[1]
    e0 = math.sqrt(nx * nx + ny * ny)
    if e0 > 0.0:
        i = _settling_index(x, n, xd[0], xd[1], e0)
        out[2] = i * period if i < n else math.nan
        best = 0.0
        for i in range(n):
            s = ((x[i, 0] - xd[0]) * nx + (x[i, 1] - xd[1]) * ny) / e0
            if s > best:
                best = s
        out[4] = best
    else:
        out[2] = 0.0
        out[4] = 0.0
    if not at_rest:
        return
    fx = x[n - 1, 0]
    fy = x[n - 1, 1]
    e0own = math.sqrt((x0[0] - fx) ** 2 + (x0[1] - fy) ** 2)
    if e0own > 0.0:
        i = _settling_index(x, n, fx, fy, e0own)
        out[3] = i * period if i < n else math.nan
    else:
        out[3] = 0.0


def metrics_dict(
    values: np.ndarray, pull_clips: int, diverged: bool, infeasible_fraction: float | None = None
) -> dict:
    """The compiled metrics array as the dict written to ``metrics.json``.

    ``infeasible_fraction`` is the share of (sample, muscle) pairs whose
    desired tension a Hill-type muscle could not produce there (SPEC sec. 4b);
    None for ideal muscles.
    """
    pairs = zip(METRIC_KEYS, values, strict=True)
    d = {k: (None if math.isnan(float(val)) else float(val)) for k, val in pairs}
    d["pull_clips"] = int(pull_clips)
    d["diverged"] = bool(diverged)
    if d["at_rest"] is not None:
        d["at_rest"] = bool(d["at_rest"])
    d["infeasible_fraction"] = None if infeasible_fraction is None else float(infeasible_fraction)
    return d
