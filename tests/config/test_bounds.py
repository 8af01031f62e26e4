"""What an arm and its muscles can be: geometry and Hill parameters beyond it are refused, naming the field.

Each refusal is checked as the user meets it (a scenario file through
``load_scenario``, or one override), and its bound against the values just
inside it, so that the stated multiple is the one enforced and nothing an
arm can be is refused.
"""

import dataclasses
import glob
import math
import random
from pathlib import Path

import pytest

import musculo
from musculo import MusculoError
from musculo.config import REGISTRY
from musculo.config.hill_params import MAX_FORCE, HillMuscles, muscle_problem
from musculo.config.params import COM_REACH, ESTIMATE_FACTOR, SITE_REACH

ROOT = Path(__file__).resolve().parents[2]
SPAN = 0.315 + 0.234  # L1 + L2 of the paper's arm, m


def refusal(tmp_path, text: str) -> MusculoError:
    """The error of loading ``base = "swing-up"`` plus ``text``: one line, naming its field."""
    path = tmp_path / "scenario.toml"
    path.write_text('base = "swing-up"\n' + text)
    with pytest.raises(MusculoError) as info:
        musculo.load_scenario(path)
    assert "\n" not in str(info.value)
    return info.value


# --------------------------------------------------------------------------
# geometry
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, field",
    [
        ("[muscles]\nh = 1e300\n", "muscles.h"),  # was: LinAlgError: SVD did not converge
        ("[muscles]\nh = 1e10\n", "muscles.h"),  # was: a muscle 1e10 m long, 0.60 mm final error
        ("[muscles]\nh = [0.05, 0.05, 0.05, 0.9]\n", "muscles.h"),  # the elbow extensor, 1.2 m out
        ("[muscles]\nd = -2.0\n", "muscles.d"),
        ("[arm]\ncom = [1.0, 1.0]\n", "arm.com"),  # beyond a 0.315 m link
        ("[arm]\ncom = [0.1, -0.3]\n", "arm.com"),
        ("[estimate]\ncom = [0.2, 0.3]\n", "estimate.com"),
        ("[estimate]\nlength = [0.6, 0.6]\ncom = [0.2, 0.31]\n", "estimate.com"),  # the true link's 0.234 m
        ("[estimate]\nmass = [1e300, 1.0]\n", "estimate.mass"),
        ("[estimate]\nlength = [1e6, 1e6]\n", "estimate.length"),  # was blamed on `muscles`
        ("[estimate.muscles]\na = 5.0\n", "estimate.muscles.a"),
        ("[estimate]\nlength = [2.5, 2.3]\n[estimate.muscles]\na = 5.0\n", None),  # 5 m < 2 x 4.8 m: fine
    ],
)
def test_geometry_beyond_an_arm_is_refused_naming_the_field(tmp_path, text, field):
    if field is None:
        path = tmp_path / "scenario.toml"
        path.write_text('base = "swing-up"\n' + text)
        musculo.load_scenario(path)
        return
    assert refusal(tmp_path, text).field == field


def test_explicit_sites_beyond_the_reach_name_the_site(tmp_path):
    sites = "".join(
        f'[[muscles.sites]]\norigin_body = "world"\norigin = [{x}, 0.1]\n'
        f'insertion_body = "{body}"\ninsertion = [0.1, 0.01]\n'
        for x, body in ((-0.05, "link1"), (0.05, "link1"), (-0.05, "link2"), (5.0, "link2"))
    )
    err = refusal(tmp_path, sites)
    assert err.field == "muscles.sites[3].origin" and "from the shoulder" in err.problem


def test_the_stated_multiples_are_the_bounds():
    """At the bounds (SITE_REACH (L1 + L2), COM_REACH L, ESTIMATE_FACTOR): allowed; beyond: refused."""
    base = musculo.load_scenario("swing-up")
    limit = SITE_REACH * SPAN
    # the a offsets place insertions (a, +-s) on link 1 (from the shoulder) and link 2 (from the elbow)
    inside = math.sqrt(limit**2 - 0.01**2) * (1 - 1e-12)
    base.with_overrides({"muscles.a": inside})
    with pytest.raises(MusculoError, match=r"^muscles\.a: .* within 2 \(L1 \+ L2\) = 1\.098 m") as err:
        base.with_overrides({"muscles.a": inside * (1 + 1e-9)})
    assert "muscle 'shoulder_flexor'" in err.value.problem
    base.with_overrides({"arm.com": [COM_REACH * 0.315, -COM_REACH * 0.234]})
    with pytest.raises(MusculoError, match=r"^arm\.com: .*link 2"):
        base.with_overrides({"arm.com": [0.1, 0.234 * (1 + 1e-9)]})
    base.with_overrides({"estimate.mass": [ESTIMATE_FACTOR * 1.439, 0.0]})
    with pytest.raises(MusculoError, match=r"^estimate\.mass: "):
        base.with_overrides({"estimate.mass": [1.0, ESTIMATE_FACTOR * 1.089 * (1 + 1e-9)]})
    # believed sites are measured against the believed arm, believed centres of mass against the true one
    believed = musculo.MuscleGeometry.paper(length1=2.0, a=7.9)
    big = dataclasses.replace(base, estimate=musculo.Estimate(length=(2.0, 2.0), muscles=believed))
    assert big.controller_muscles.muscles[0].insertion == (7.9, 0.01)
    with pytest.raises(MusculoError, match=r"^estimate\.muscles\.a: "):
        dataclasses.replace(big, estimate=musculo.Estimate(length=(1.0, 1.0), muscles=believed))
    with pytest.raises(MusculoError, match=r"^estimate\.com: .*arm\.length\[0\]"):
        big.with_overrides({"estimate.com": [0.4, 0.1]})


def test_every_registered_scenario_and_example_is_within_the_bounds():
    """Nothing an arm of this package describes is refused, nor what the atlas draws at 50 %."""
    for name in REGISTRY:
        musculo.load_scenario(name)
    examples = sorted(glob.glob(str(ROOT / "examples" / "*.toml")))
    assert [Path(p).stem for p in examples] == [
        "swing-down-30s",
        "swing-down-exact-estimate",
        "swing-up-30s",
        "swing-up-hill",
        "swing-up-limit",
        "swing-up-longer-moment-arms",
    ]
    for path in examples:
        musculo.load_scenario(path)
    base = musculo.load_scenario("swing-up")
    # the atlas draws believed values as the truth times (1 + u), |u| <= e < 1; at e = 0.5, every corner
    for s in (0.5, 1.5):
        for t in (0.5, 1.5):
            est = dataclasses.replace(
                base.estimate,
                mass=(base.estimate.mass[0] * s, base.estimate.mass[1] * t),
                com=(base.estimate.com[0] * s, base.estimate.com[1] * s),
                length=(0.315 * t, 0.234 * 1.5),
            )
            dataclasses.replace(base, estimate=est)


def test_doubled_prefix_and_believed_lengths_name_what_the_user_typed(tmp_path):
    # the offsets of [estimate.muscles] were reported as estimate.muscles.muscles.h
    assert refusal(tmp_path, "[estimate.muscles]\nh = nan\n").field == "estimate.muscles.h"
    assert (
        refusal(tmp_path, "[estimate.muscles]\nh = [1.0, 2.0, 3.0, 4.0, 5.0]\n").field == "estimate.muscles.h"
    )
    # believed links with which the believed arrangement holds no internal force: the believed lengths
    sc = musculo.load_scenario("swing-up").with_overrides(
        {"estimate.length": [0.2, 0.4], "task.duration": 0.5}
    )
    with pytest.raises(MusculoError) as err:
        musculo.simulate(sc, "proposed")
    assert err.value.field == "estimate.length" and "internal force" in err.value.problem


# --------------------------------------------------------------------------
# Hill-type muscles
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, field, words",
    [
        ("range = [-1.0, 0.5]", "muscles.hill.range", "0 < r0 < r1"),
        ("range = [2.0, 3.0]", "muscles.hill.range", "beyond lmax = 1.6"),
        ("range = [0.1, 0.3]\nlmin = 0.4", "muscles.hill.range", "below lmin = 0.4"),
        ("lmin = -5", "muscles.hill.lmin", ">= 0 and < 1"),
        ("force = 1e300", "muscles.hill.force", "at most"),
        ("force = [500.0, 500.0, 500.0, 500.0, 500.0, 0.0]", "muscles.hill.force", "> 0"),
        ("lengthrange = " + str([[-0.1, 0.2]] * 6), "muscles.hill.lengthrange", "0 < lo < hi"),
        ("fpmax = 1e300", "muscles.hill.fpmax", "at most 100"),
        ("fvmax = 0.5", "muscles.hill.fvmax", ">= 1"),
        ("timeconst = [0.0, 0.0]", "muscles.hill.timeconst", "> 0"),
        ("timeconst = [0.0005, 0.04]", "muscles.hill.timeconst", "raise sim.substeps"),
    ],
)
def test_hill_parameters_that_describe_no_muscle_are_refused(tmp_path, text, field, words):
    err = refusal(tmp_path, f"[muscles.hill]\n{text}\n")
    assert err.field == field and words in err.problem


def test_hill_bounds_admit_what_a_muscle_can_be(tmp_path):
    base = musculo.load_scenario("swing-up")
    HillMuscles(force=MAX_FORCE, lmin=0.0, fpmax=0.0, fvmax=1.0, range=(0.5, 1.7))
    # a time constant below the control period runs once the integration step is below it
    fine = base.with_overrides({"muscles.hill.timeconst": [0.0005, 0.04], "sim.substeps": 2})
    assert fine.hill.timeconst == (0.0005, 0.04)
    assert muscle_problem(range=(1.5, 2.0), lmax=1.6) is None  # part of it still pulls
    assert muscle_problem(timeconst=(0.001, 0.001), step=0.001) is None
    assert muscle_problem(force=math.nextafter(MAX_FORCE, math.inf))[0] == "force"


def test_a_length_range_the_arm_never_reaches_is_refused():
    sc = musculo.load_scenario("swing-up").with_overrides(
        {"muscles.hill.lengthrange": [[0.01, 0.02]] * 4 + [[0.25, 0.3]] * 2, "task.duration": 0.5}
    )
    with pytest.raises(MusculoError, match=r"never brings it into its length range") as err:
        musculo.simulate(sc, "proposed")
    assert err.value.field == "muscles.hill.lengthrange" and "'shoulder_flexor'" in err.value.problem


# --------------------------------------------------------------------------
# the controller's forces and settings that mean nothing
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("[controllers.proposed]\ngamma = 1e300\n", "controllers.proposed.gamma"),
        ("[controllers.proposed]\nalpha_max = 2e6\n", "controllers.proposed.alpha_max"),
        (
            "[controllers.proposed]\ninternal_force = [1, 1, 1, 1, 1, -3e6]\n",
            "controllers.proposed.internal_force[5]",
        ),
        ('[controllers.proposed]\nsaturation = "clip"\n', "controllers.proposed.saturation"),
        (
            "[controllers.feedback]\ninternal_force = [10, 10, 10, 10, 10, 10]\n",
            "controllers.feedback.internal_force",
        ),
    ],
)
def test_controller_forces_beyond_a_muscle_and_settings_that_do_nothing_are_refused(tmp_path, text, field):
    err = refusal(tmp_path, text)
    assert err.field == field, str(err)


def test_the_force_bound_admits_what_a_muscle_can_give_and_every_override_path_checks_it():
    from musculo.config.checks import MAX_FORCE_N

    assert MAX_FORCE_N == MAX_FORCE == 1e6
    up = musculo.load_scenario("swing-up")
    assert up.with_overrides({"controller.gamma": MAX_FORCE_N}).controller().gamma == MAX_FORCE_N
    limited = up.with_overrides({"controller.alpha_max": 130.0, "controller.saturation": "clip"})
    assert limited.controller().saturation == "clip"
    for key, value in (("controller.gamma", 1e300), ("controller.alpha_max", math.nextafter(1e6, 2e6))):
        with pytest.raises(MusculoError) as err:
            up.with_overrides({key: value})
        assert err.value.field == key
    with pytest.raises(MusculoError) as err:
        up.with_overrides({"controller.saturation": "clip"})
    assert err.value.field == "controller.saturation" and "alpha_max" in str(err.value)
    # the feed-forward's own "clip" without a limit still round-trips
    ff = up.with_overrides({"controller.gamma": 140.0}, controller="feedforward").controller("feedforward")
    assert (ff.gamma, ff.saturation, ff.alpha_max) == (140.0, "clip", None)


def test_a_summary_shows_a_huge_tension_in_a_few_digits():
    r = musculo.simulate(musculo.load_scenario("swing-up").with_overrides({"task.duration": 0.4}), "proposed")
    huge = dataclasses.replace(r, alpha=r.alpha * 1e300, _metrics_cache={})
    line = next(ln for ln in huge.summary().splitlines() if "tension" in ln)
    assert "e+302 N" in line and len(line) < 80, line
    assert r.summary() == dataclasses.replace(r, _metrics_cache={}).summary()  # ordinary numbers unchanged


def test_a_geometry_that_reached_one_arm_is_still_refused_on_a_shorter_one():
    """A geometry remembers its farthest site, not a verdict: each arm it is checked on is judged."""
    geometry = musculo.MuscleGeometry.paper(a=0.6)  # insertions 0.6 m from their joints
    geometry.check_reach((0.315, 0.234))  # within 2 (L1 + L2) = 1.098 m
    with pytest.raises(MusculoError, match=r"^muscles\.a: .* within 2 \(L1 \+ L2\) = 0\.5 m"):
        geometry.check_reach((0.125, 0.125))
    farthest = max(math.hypot(*site) for m in geometry.muscles for site in (m.origin, m.insertion))
    limit = farthest / SITE_REACH
    geometry.check_reach((limit / 2, limit / 2))  # at the bound: allowed
    with pytest.raises(MusculoError, match=r"^muscles\.a: "):
        geometry.check_reach((limit / 2 * (1 - 1e-12), limit / 2))


def test_whole_periods_remembers_counts_and_never_a_refusal():
    from musculo.config.checks import _whole_periods, whole_periods

    assert whole_periods("controller.delay", 0.3, 0.001, allow_zero=True) == 300
    assert whole_periods("controller.delay", 0.3, 0.001, allow_zero=True) == 300
    for _ in range(2):  # refused each time, naming the field of each call
        with pytest.raises(MusculoError, match=r"^controller\.delay: 0\.0003 s is not a whole number"):
            whole_periods("controller.delay", 0.0003, 0.001, allow_zero=True)
    assert whole_periods("controller.delay", 0.0, 0.001, allow_zero=True) == 0
    with pytest.raises(MusculoError, match=r"^controller\.camera_period: "):
        whole_periods("controller.camera_period", 0.0, 0.001, allow_zero=False)
    rng = random.Random(3)
    for _ in range(300):
        period = rng.choice((0.001, 0.002, 0.0005, 1 / 3))
        value = rng.choice((rng.randint(0, 500) * period, rng.uniform(0, 1), -period, 0.0, -0.0))
        for allow_zero in (True, False):
            try:
                expected = _whole_periods("d", value, period, allow_zero=allow_zero)
            except MusculoError as exc:
                with pytest.raises(MusculoError) as again:
                    whole_periods("d", value, period, allow_zero=allow_zero)
                assert str(again.value) == str(exc)
            else:
                assert whole_periods("d", value, period, allow_zero=allow_zero) == expected
                assert type(whole_periods("d", value, period, allow_zero=allow_zero)) is int
