"""The paper's claims (SPEC sec. 7), judged on a set of simulation results.

:func:`evaluate` takes the results of :data:`REQUIRED_RUNS` and says, claim by
claim, whether this run shows it, with the numbers that decide. The
reproduction report prints this table; the tests check the same claims on the
raw trajectories with their own thresholds.

Thresholds are in what a reader of the paper's figures can see: the position
plots span about 0.3 m, so an offset of 10 mm is plainly visible, and an arm
within 5 mm of x_d is on target at that scale.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..config.registry import PAPER_CONTROLLERS, PAPER_SCENARIOS
from ..errors import ParameterError
from ..sim.result import Result

__all__ = ["ClaimCheck", "REQUIRED_RUNS", "TUNED_SWING_DOWN", "evaluate", "REACHED_M", "OFFSET_M"]

#: An end point this close to x_d (m) at the end of the run has reached it.
REACHED_M = 0.005
#: A final error at least this large (m) is a visible offset.
OFFSET_M = 0.010
#: Settling times within this factor of each other count as "about equal".
SETTLING_FACTOR = 1.5

#: The registered swing-down whose gains were tuned as the paper describes
#: (``musculo tune swing-down --match feedforward``): claim 6's second judgement.
TUNED_SWING_DOWN = "swing-down-tuned"

#: (scenario, controller) runs the claims need: the paper's six, the
#: delayed-feedback-only baseline on both motions, and the tuned swing-down.
REQUIRED_RUNS: tuple[tuple[str, str], ...] = (
    *((s, c) for s in PAPER_SCENARIOS for c in PAPER_CONTROLLERS),
    ("swing-up", "feedback"),
    ("swing-down", "feedback"),
    (TUNED_SWING_DOWN, "proposed"),
)


@dataclass(frozen=True)
class ClaimCheck:
    """One claim, whether the results show it, and the numbers that decide.

    ``gains`` is ``"paper"`` for a judgement on the paper's gains, ``"tuned"``
    for one on gains tuned as the paper describes its tuning. ``runs`` are
    the (scenario, controller) runs the judgement reads.
    """

    number: int
    statement: str
    shown: bool
    evidence: str
    gains: str = "paper"
    runs: tuple[tuple[str, str], ...] = ()


def _mm(value) -> str:
    return "n/a" if value is None else f"{value * 1e3:.1f} mm"


def _s(value) -> str:
    return "never" if value is None else f"{value:.2f} s"


def _error(result: Result) -> np.ndarray:
    return np.linalg.norm(result.x - np.asarray(result.scenario.task.xd), axis=1)


def _reaches(result: Result) -> bool:
    """Ends within REACHED_M of x_d, not diverged, and still closing in.

    "Closing in": the mean error over the last second is below the error at
    mid-run, so a slow integral convergence counts, an arm parked off target
    does not.
    """
    m = result.metrics()
    if m["diverged"] or m["final_error_m"] is None:
        return False
    e = _error(result)
    return m["final_error_m"] <= REACHED_M and m["steady_state_error_m"] <= e[len(e) // 2]


def _offset(result: Result) -> bool:
    m = result.metrics()
    return m["diverged"] or (m["steady_state_error_m"] or 0.0) >= OFFSET_M


def _claim1(r) -> tuple[bool, str]:
    p, f = r["swing-up", "proposed"], r["swing-up", "feedforward"]
    shown = _reaches(p) and _offset(f)
    return shown, (
        f"final error: proposed {_mm(p.metrics()['final_error_m'])}, "
        f"feed-forward {_mm(f.metrics()['final_error_m'])}"
    )


def _claim2(r) -> tuple[bool, str]:
    p, f = r["swing-up", "proposed"].metrics(), r["swing-up", "feedforward"].metrics()
    shown = p["peak_force_N"] < f["peak_force_N"] and p["mean_force_N"] < f["mean_force_N"]
    return shown, (
        f"peak tension {p['peak_force_N']:.1f} N vs {f['peak_force_N']:.1f} N, "
        f"mean {p['mean_force_N']:.1f} N vs {f['mean_force_N']:.1f} N (proposed vs feed-forward)"
    )


def _claim3(r) -> tuple[bool, str]:
    p, f = r["swing-down", "proposed"], r["swing-down", "feedforward"]
    pm = p.metrics()
    shown = _reaches(p) and _offset(f) and (pm["overshoot_m"] or 0.0) >= REACHED_M
    return shown, (
        f"final error: proposed {_mm(pm['final_error_m'])} after an overshoot of "
        f"{_mm(pm['overshoot_m'])}, feed-forward {_mm(f.metrics()['final_error_m'])}"
    )


def _claim4(r) -> tuple[bool, str]:
    lim, free = r["swing-up-limit", "proposed"], r["swing-up", "proposed"]
    ff = r["swing-up-limit", "feedforward"]
    alpha_max = lim.controller.alpha_max
    lm, fm = lim.metrics(), free.metrics()
    within = lm["peak_force_N"] <= alpha_max * (1 + 1e-12)
    slower = (lm["settling_time_s"] or np.inf) > (fm["settling_time_s"] or np.inf)
    shown = within and _reaches(lim) and slower and _offset(ff)
    return shown, (
        f"proposed with v: peak {lm['peak_force_N']:.1f} N (limit {alpha_max:.0f} N), final error "
        f"{_mm(lm['final_error_m'])}, settling {_s(lm['settling_time_s'])} vs {_s(fm['settling_time_s'])} "
        f"without limit; clipped feed-forward final error {_mm(ff.metrics()['final_error_m'])}"
    )


def _claim5(r) -> tuple[bool, str]:
    runs = [r["swing-up", "feedback"], r["swing-down", "feedback"]]
    shown = all(_offset(x) for x in runs)
    parts = [
        f"{x.scenario.name}: "
        + (
            "diverged"
            if x.diverged
            else f"mean error over the last second {_mm(x.metrics()['steady_state_error_m'])}"
        )
        for x in runs
    ]
    return shown, "; ".join(parts)


def _settling_pairs(r, proposed_runs: dict[str, str]) -> tuple[bool, str]:
    """Claim 6 on the proposed runs ``{motion: scenario}`` against each motion's feed-forward run."""
    shown = True
    parts = []
    for name, source in proposed_runs.items():
        tp = r[source, "proposed"].metrics()["settling_time_s"]
        tf = r[name, "feedforward"].metrics()["settling_time_own_s"]
        equal = tp is not None and tf is not None and max(tp, tf) <= SETTLING_FACTOR * min(tp, tf)
        shown &= equal
        which = "proposed" if source == name else f"proposed ({source})"
        parts.append(f"{name}: {which} {_s(tp)} (to x_d), feed-forward {_s(tf)} (to its own end point)")
    return shown, "; ".join(parts)


def _claim6(r) -> tuple[bool, str]:
    return _settling_pairs(r, {"swing-up": "swing-up", "swing-down": "swing-down"})


def _claim6_tuned(r) -> tuple[bool, str]:
    """The swing-down with gains tuned to the feed-forward settling time; the swing-up's
    paper gains already match theirs."""
    shown, evidence = _settling_pairs(r, {"swing-up": "swing-up", "swing-down": TUNED_SWING_DOWN})
    peak = r[TUNED_SWING_DOWN, "proposed"].metrics()["peak_force_N"]
    paper = r["swing-down", "proposed"].metrics()["peak_force_N"]
    return shown, f"{evidence}; tuned peak tension {peak:.1f} N vs {paper:.1f} N with the paper's gains"


_UP_P, _UP_F = ("swing-up", "proposed"), ("swing-up", "feedforward")
_DOWN_P, _DOWN_F = ("swing-down", "proposed"), ("swing-down", "feedforward")
#: (number, statement, judge, the runs it reads), in the paper's order.
_CLAIMS = (
    (
        1,
        "Swing-up: the proposed controller converges to x_d; "
        "the feed-forward one stops with a visible offset.",
        _claim1,
        (_UP_P, _UP_F),
    ),
    (
        2,
        "Swing-up: the proposed controller needs smaller muscle forces than the feed-forward one.",
        _claim2,
        (_UP_P, _UP_F),
    ),
    (
        3,
        "Swing-down: the feed-forward controller does not reach x_d; "
        "the proposed one does, after an overshoot.",
        _claim3,
        (_DOWN_P, _DOWN_F),
    ),
    (
        4,
        "Limit: with v every tension stays <= alpha_max and the arm still converges, more slowly; "
        "the clipped feed-forward controller does not converge.",
        _claim4,
        (("swing-up-limit", "proposed"), _UP_P, ("swing-up-limit", "feedforward")),
    ),
    (
        5,
        "Delayed feedback alone (no feed-forward) does not reach x_d.",
        _claim5,
        (("swing-up", "feedback"), ("swing-down", "feedback")),
    ),
    (
        6,
        f"The 5 % settling times of both controllers are about equal (within a factor {SETTLING_FACTOR}).",
        _claim6,
        (_UP_P, _UP_F, _DOWN_P, _DOWN_F),
    ),
)
#: Claim 6 once more, with the swing-down gains tuned as the paper says it chose its gains.
_TUNED_CLAIMS = (
    (
        6,
        f"The 5 % settling times of both controllers are about equal (within a factor {SETTLING_FACTOR}), "
        f"with the swing-down gains tuned to equal settling times ({TUNED_SWING_DOWN}).",
        _claim6_tuned,
        (_UP_P, _UP_F, (TUNED_SWING_DOWN, "proposed"), _DOWN_F, _DOWN_P),
    ),
)


def evaluate(results: Mapping[tuple[str, str], Result]) -> list[ClaimCheck]:
    """Judge claims 1-6 of SPEC sec. 7 on ``results``, keyed (scenario, controller).

    ``results`` must hold every run of :data:`REQUIRED_RUNS`. The six
    judgements on the paper's gains come first, then claim 6 again on the
    tuned swing-down (``gains="tuned"``).
    """
    missing = [key for key in REQUIRED_RUNS if key not in results]
    if missing:
        raise ParameterError(f"lack the runs {missing}", field="results")
    paper = [ClaimCheck(n, text, *fn(results), runs=runs) for n, text, fn, runs in _CLAIMS]
    tuned = [
        ClaimCheck(n, text, *fn(results), gains="tuned", runs=runs) for n, text, fn, runs in _TUNED_CLAIMS
    ]
    return paper + tuned
