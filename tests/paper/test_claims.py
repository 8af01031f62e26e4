"""The paper's claims (SPEC sec. 7), each on its real 10 s simulation.

Thresholds are set against the scale of the paper's figures (positions span
~0.3 m, tensions ~100-200 N) and leave a wide margin to the values this model
gives, so that they test the claim, not the last digit.
"""

import numpy as np
import pytest

import musculo
from musculo.paper import claims


@pytest.fixture(scope="module")
def runs(paper_runs):
    return paper_runs


def error(result):
    return np.linalg.norm(result.x - np.array(result.scenario.task.xd), axis=1)


def every_second(result):
    """Error sampled at t = 0, 1, ..., 10 s."""
    step = round(1.0 / result.scenario.sim.control_period)
    return error(result)[::step]


def test_claim1_integral_removes_the_offset_feedforward_keeps_it(runs):
    """Proposed: ends within 5 mm of x_d (e0 = 283 mm), the error shrinks every
    second from t = 2 s on, and a 40 s run is within 0.5 mm: it converges, the
    integral removing the error the wrong g_hat leaves. Feed-forward: from
    t = 3 s on it sits still (spread < 1 mm) more than 10 mm from x_d, a
    visible offset at the figures' scale."""
    p, f = runs["swing-up", "proposed"], runs["swing-up", "feedforward"]
    ep, ef = every_second(p), every_second(f)
    assert ep[-1] < 0.005
    assert np.all(np.diff(ep[2:]) < 0)
    long = musculo.load_scenario("swing-up").with_overrides({"task.duration": 40.0}, "proposed")
    assert musculo.simulate(long, "proposed").metrics()["final_error_m"] < 0.0005
    assert np.all(ef[3:] > 0.010) and np.ptp(ef[3:]) < 0.001


def test_claim2_proposed_needs_smaller_muscle_forces(runs):
    """Peak and mean tension of the proposed controller at least 10 % below the
    feed-forward controller's (the PD term shifts force to the agonists
    instead of raising all tensions)."""
    p, f = runs["swing-up", "proposed"].alpha, runs["swing-up", "feedforward"].alpha
    assert p.max() < 0.9 * f.max()
    assert p.mean() < 0.9 * f.mean()


def test_claim3_swing_down_feedforward_misses_proposed_overshoots_then_arrives(runs):
    """Feed-forward: more than 30 mm from x_d over the last 5 s. Proposed: passes
    x_d by more than 50 mm along the movement (the overshoot of Fig. 7) and
    ends within 5 mm."""
    p, f = runs["swing-down", "proposed"], runs["swing-down", "feedforward"]
    assert np.all(every_second(f)[5:] > 0.030)
    xd, x0 = np.array(p.scenario.task.xd), np.array(p.scenario.task.x0)
    direction = (xd - x0) / np.linalg.norm(xd - x0)
    assert ((p.x - xd) @ direction).max() > 0.050
    assert error(p)[-1] < 0.005


def test_claim4_v_keeps_tensions_under_the_limit_and_still_converges(runs):
    """With v every tension at every sample is <= 130 N and v < 1 was used;
    the arm ends within 5 mm, its error shrinking every second from t = 2 s,
    and it is slower than without the limit (larger error at every second from
    1 s to 10 s). The clipped feed-forward controller ends more than 100 mm
    away: clipping breaks the balance of forces."""
    lim, free = runs["swing-up-limit", "proposed"], runs["swing-up", "proposed"]
    assert lim.alpha.max() <= 130.0 + 1e-9
    assert lim.v.min() < 1.0
    el, ef = every_second(lim), every_second(free)
    assert el[-1] < 0.005 and np.all(np.diff(el[2:]) < 0)
    assert np.all(el[1:] > ef[1:])
    clipped = runs["swing-up-limit", "feedforward"]
    assert clipped.alpha.max() <= 130.0 + 1e-9
    assert error(clipped)[-1] > 0.100


@pytest.mark.parametrize("scenario", ["swing-up", "swing-down", "swing-up-limit"])
def test_claim5_delayed_feedback_alone_does_not_reach_the_target(runs, scenario):
    """Without the feed-forward part the delayed PID does not hold the arm
    against gravity: the mean error over the last 2 s exceeds 50 mm (it
    diverges or swings the arm about, see the report's figures)."""
    r = runs[scenario, "feedback"]
    if r.diverged:
        return
    last = error(r)[-round(2.0 / r.scenario.sim.control_period) :]
    assert last.mean() > 0.050


def test_claim6_settling_times_reported_for_both_controllers(runs):
    """Swing-up: proposed (to x_d) and feed-forward (to its own end point)
    settle within a factor 1.5 of each other, as the paper tuned them. The
    swing-down comparison is reported, not asserted: there the proposed
    controller's overshoot makes it settle later (see the report)."""
    tp = runs["swing-up", "proposed"].metrics()["settling_time_s"]
    tf = runs["swing-up", "feedforward"].metrics()["settling_time_own_s"]
    assert tp is not None and tf is not None
    assert max(tp, tf) < 1.5 * min(tp, tf)
    for name in ("swing-up", "swing-down"):
        assert runs[name, "feedforward"].metrics()["settling_time_s"] is None  # never reaches x_d


def test_claims_module_agrees(runs):
    """The reproduction report's judgement shows claims 1-5 on these runs."""
    checks = claims.evaluate(runs)
    assert [c.number for c in checks] == [1, 2, 3, 4, 5, 6, 6]
    assert [c.gains for c in checks] == ["paper"] * 6 + ["tuned"]
    assert all(c.shown for c in checks[:5]), [(c.number, c.evidence) for c in checks if not c.shown]
    with pytest.raises(musculo.ParameterError, match="^results: lack the runs"):
        claims.evaluate({})


def test_claim6_shown_with_the_swing_down_tuned_as_the_paper_describes(runs):
    """With the paper's swing-down gains claim 6 is not shown (3.3 s against 0.9 s); with the
    registered tuned gains it is, and the report says so in a second row for claim 6."""
    paper, tuned = claims.evaluate(runs)[5:]
    assert not paper.shown and tuned.shown
    assert "swing-down-tuned" in tuned.evidence and "swing-down-tuned" in tuned.statement
    tp = runs["swing-down-tuned", "proposed"].metrics()["settling_time_s"]
    tf = runs["swing-down", "feedforward"].metrics()["settling_time_own_s"]
    assert max(tp, tf) < 1.05 * min(tp, tf)


@pytest.mark.parametrize("delay, stable", [(0.5, True), (0.55, False)])
def test_swing_down_delay_margin_lies_between_half_and_0_55_seconds(delay, stable):
    """Beyond the paper (its future work): with the swing-down gains the delayed
    loop still settles at T = 0.5 s and oscillates ever more at T = 0.55 s.
    Judged on the largest error in the last 10 s of a 30 s run against the
    10 s before: a decaying oscillation shrinks (by more than half), a growing
    one grows. The README quotes this margin."""
    sc = musculo.load_scenario("swing-down").with_overrides(
        {"controller.delay": delay, "task.duration": 30.0}, "proposed"
    )
    r = musculo.simulate(sc, "proposed")
    e = error(r)
    n = round(10.0 / sc.sim.control_period)
    before, last = e[-2 * n : -n].max(), e[-n:].max()
    assert (last < 0.5 * before) if stable else (last > before and last > 0.05)


class _Reading(dict):
    """A results mapping that records the keys read."""

    def __init__(self, *args):
        super().__init__(*args)
        self.read = []

    def __getitem__(self, key):
        self.read.append(key)
        return super().__getitem__(key)


def test_each_claim_names_the_runs_it_reads(paper_runs):
    """ClaimCheck.runs (what the report flags a judgement by) is what the judgement reads."""
    results = {key: paper_runs[key] for key in claims.REQUIRED_RUNS}
    judges = {(n, "paper"): fn for n, _, fn, _ in claims._CLAIMS}
    judges |= {(n, "tuned"): fn for n, _, fn, _ in claims._TUNED_CLAIMS}
    checks = claims.evaluate(results)
    assert len(checks) == len(judges)
    for check in checks:
        reading = _Reading(results)
        judges[check.number, check.gains](reading)
        assert set(reading.read) == set(check.runs), (check.number, check.gains)
        assert len(check.runs) == len(set(check.runs))
