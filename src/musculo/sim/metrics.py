"""Metrics of a run (SPEC sec. 9), compiled so batch runs compute them in place.

All take the recorded end-point path ``x`` (n, 2) in m, its velocity ``dx``
(n, 2) in m/s, tensions ``alpha`` (n, m) in N and the scale ``v`` (n,), one
row per control sample.

A run whose arm still moves at its end (``at_rest`` false: mean end-point
speed over the last second above :data:`REST_SPEED_M_S`) has no "own end" to
settle to: its ``settling_time_own_s`` is NaN, and its final error is the
error of one moment of a swing, not of a resting arm.

A run with no step to make (``|x0 - x_d|`` below :data:`NO_STEP_M`, such as
``x0 == x_d``) has no settling time to the target and no overshoot: their
band and direction are fractions of a step of length 0, so every drift would
be outside the band and no direction is "past" x_d. Both are NaN (None in
:meth:`musculo.Result.metrics`), and the summary says "no step".
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .._jit import jit

__all__ = ["METRIC_KEYS", "NO_STEP_M", "N_METRICS", "REST_SPEED_M_S", "has_step"]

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
#: Shortest step |x0 - x_d| (m) that has a 5 % settling time and an overshoot:
#: 1 um, whose band (50 nm) is still far above the integration's rounding; the
#: paper's steps are 0.28 m and 0.33 m. A shorter step, x0 == x_d among them,
#: has neither (NaN): the band of a step of length 0 has width 0.
NO_STEP_M = 1e-6


def has_step(x0, xd) -> bool:
    """Whether the task x0 -> x_d (m) is a step with a settling time (|x0 - x_d| >= :data:`NO_STEP_M`).

    Parameters
    ----------
    x0, xd : array_like, shape (2,)
        Start and target end points, m.

    Returns
    -------
    bool
    """
    return math.hypot(float(xd[0]) - float(x0[0]), float(xd[1]) - float(x0[1])) >= NO_STEP_M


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


# The metrics are sums and extremes over the rows, taken row by row by the
# helpers below, each quantity in the order of the rows: the one-run metrics
# (:func:`_metrics`, a pass over a recorded run) and the batch's lanes (the
# same helpers at every sample, over many runs side by side, with no record
# but the end points) get the same bits.


@jit(inline="always")
def metrics_frame(x0, xd, n, period):
    """What the row helpers need of a run: (nx, ny) = xd - x0, e0 = |xd - x0|, the band, the first row
    of the last second.

    ``n`` is the number of rows the run records; the last-second means start at
    the returned row (every row if the run is shorter than a second).
    """
    nx = xd[0] - x0[0]
    ny = xd[1] - x0[1]
    e0 = math.sqrt(nx * nx + ny * ny)
    return nx, ny, e0, 0.05 * e0, max(0, n - 1 - int(round(1.0 / period)))


@jit(inline="always")
def tension_row(a, total, peak):
    """One tension ``a`` (N) added to the running sum and maximum."""
    return total + a, (a if a > peak else peak)


@jit(inline="always")
def path_row(i, first, px, py, vx, vy, xd0, xd1, nx, ny, band, far, best, error, speed):
    """Row i (end point ``(px, py)``, velocity ``(vx, vy)``) added to the running path metrics.

    ``far`` is the last row outside the band about x_d, ``best`` the largest
    travel past x_d along xd - x0 (times e0), ``error`` and ``speed`` the sums
    of |x - x_d| and |dx| from row ``first`` on.
    """
    ex = px - xd0
    ey = py - xd1
    d = math.sqrt(ex * ex + ey * ey)
    if d > band:
        far = i
    s = ex * nx + ey * ny
    if s > best:
        best = s
    if i >= first:
        error += d
        speed += math.sqrt(vx * vx + vy * vy)
    return far, best, error, speed


@jit(inline="always")
def metrics_end(n, m, period, e0, total, peak, saturated, diverged, first, far, best, error, speed, out):
    """Write the metrics of the running sums into ``out`` (the own-end settling time excepted).

    ``saturated`` counts the rows whose v < 1. A step shorter than
    :data:`NO_STEP_M` leaves the settling time and the overshoot NaN. Returns
    whether the run is at rest at its end (then :func:`own_settling` gives ``out[3]``).
    """
    for k in range(out.shape[0]):
        out[k] = math.nan
    if n == 0:
        return False
    out[5] = peak
    out[6] = total / (n * m)
    out[7] = saturated / n
    if diverged:
        return False
    out[1] = error / (n - first)
    out[_END_SPEED] = speed / (n - first)
    at_rest = out[_END_SPEED] <= REST_SPEED_M_S
    out[_AT_REST] = 1.0 if at_rest else 0.0
    if e0 >= NO_STEP_M:
        i = far + 1
        out[2] = i * period if i < n else math.nan
        # a largest travel s / e0 is the largest s over e0: the division rounds monotonically
        out[4] = best / e0
    # else no step: no settling time to the target, no overshoot (NaN, module docstring)
    return at_rest


@jit(inline="always")
def own_settling(x, n, x0, period, out):
    """The final error and the settling time to the run's own end (``out[0]``, ``out[3]``) from its path x."""
    fx = x[n - 1, 0]
    fy = x[n - 1, 1]
    e0own = math.sqrt((x0[0] - fx) ** 2 + (x0[1] - fy) ** 2)
    if e0own > 0.0:
        i = _settling_index(x, n, fx, fy, e0own)
        out[3] = i * period if i < n else math.nan
    else:
        out[3] = 0.0


@jit(inline="always")
def final_error(x, n, xd, out):
    """|x - x_d| at the last row into ``out[0]``."""
    ex = x[n - 1, 0] - xd[0]
    ey = x[n - 1, 1] - xd[1]
    out[0] = math.sqrt(ex * ex + ey * ey)


@jit
def _metrics(x, dx, alpha, v, n, period, x0, xd, diverged, out):
    """Write the metrics of the first ``n`` rows into ``out`` (see METRIC_KEYS).

    Errors, settling times, overshoot, end speed and ``at_rest`` (1.0 or
    0.0) are NaN for a diverged run: its end point means nothing. A settling
    time is NaN when the run never settles; the settling time to its own end
    also when the arm is not at rest at the end; the settling time to x_d and
    the overshoot also when there is no step (|x0 - x_d| < :data:`NO_STEP_M`).
    """
    nx, ny, e0, band, first = metrics_frame(x0, xd, n, period)
    m = alpha.shape[1]
    total = 0.0
    peak = -math.inf
    saturated = 0
    far = -1
    best = 0.0
    error = 0.0
    speed = 0.0
    for i in range(n):
        for j in range(m):
            total, peak = tension_row(alpha[i, j], total, peak)
        saturated += v[i] < 1.0
        far, best, error, speed = path_row(
            i, first, x[i, 0], x[i, 1], dx[i, 0], dx[i, 1], xd[0], xd[1], nx, ny, band,
            far, best, error, speed,
        )  # fmt: skip
    at_rest = metrics_end(
        n, m, period, e0, total, peak, saturated, diverged, first, far, best, error, speed, out
    )  # fmt: skip
    if n == 0 or diverged:
        return
    final_error(x, n, xd, out)
    if at_rest:
        own_settling(x, n, x0, period, out)


def metrics_dict(
    values: np.ndarray | Sequence[float],
    pull_clips: int,
    diverged: bool,
    infeasible_fraction: float | None = None,
) -> dict:
    """The compiled metrics array (or its list of floats) as the dict written to ``metrics.json``.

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
