"""Maps over targets, gamma and initial postures, each checked against single solves or simulations."""

import numpy as np
import pytest

import musculo
from musculo.analysis import equilibrium
from musculo.analysis.field import basin_map, field_map, gamma_map, target_grid
from musculo.physics import end_point


@pytest.fixture(scope="module")
def swing_up():
    return musculo.load_scenario("swing-up")


def test_the_grid_holds_only_reachable_targets(swing_up):
    centres, xd, cells = target_grid(swing_up, 12)
    inner, outer = swing_up.arm.reach
    r = np.hypot(*xd.T)
    assert np.all((r > inner) & (r < outer))
    np.testing.assert_allclose(xd, centres[cells])
    # every cell centre inside the annulus is a target
    X, Y = np.meshgrid(centres, centres)
    R = np.hypot(X, Y)
    assert len(xd) == int(((R > inner) & (R < outer)).sum())


@pytest.mark.parametrize("grid", [0, 1, 2.5, True])
def test_a_grid_below_two_is_refused(swing_up, grid):
    with pytest.raises(musculo.ParameterError, match=">= 2|whole number") as err:
        field_map(swing_up, grid=grid)
    assert err.value.field == "grid"


@pytest.mark.parametrize("make", [field_map, gamma_map, basin_map])
def test_a_grid_too_large_to_hold_is_refused_before_it_is_made(swing_up, make):
    # 100000 x 100000 targets would need some 75 GiB, 1e10 basin runs
    with pytest.raises(musculo.ParameterError, match="10,000,000,000 runs, more than the limit") as err:
        make(swing_up, grid=100_000)
    assert err.value.field == "grid"


@pytest.mark.parametrize("duration", [0.5, 1e7, float("nan")])
def test_a_bad_basin_duration_names_the_duration(swing_up, duration):
    with pytest.raises(musculo.ParameterError) as err:
        basin_map(swing_up, grid=2, duration=duration)
    assert err.value.field == "duration"


@pytest.mark.parametrize("kind", ["feedforward", "proposed"])
def test_each_target_of_the_map_is_the_single_equilibrium_of_that_target(swing_up, kind):
    fmap = field_map(swing_up, kind, grid=9)
    assert len(fmap.xd) > 30
    for t in range(0, len(fmap.xd), 5):
        eq = equilibrium(swing_up, kind, xd=fmap.xd[t])
        assert fmap.found[t] == eq.found
        if eq.found:
            assert fmap.error_m[t] == eq.error_m  # the same u_f and solver, to the last bit
            np.testing.assert_allclose(fmap.eigs[t], eq.stiffness_eigs, rtol=1e-12, atol=1e-12)
            assert fmap.stable[t] == eq.stable
            assert fmap.newton[t] == eq.method.startswith("newton")
        assert fmap.pull_only[t] == bool(eq.pull_only)


def test_the_map_writes_its_rows(swing_up, tmp_path):
    fmap = field_map(swing_up, grid=6)
    fmap.write_csv(tmp_path / "field.csv")
    lines = (tmp_path / "field.csv").read_text().splitlines()
    assert lines[0] == "xd_x,xd_y,error_m,eig_min,eig_max,stable,method"
    assert len(lines) == len(fmap.xd) + 1
    first = lines[1].split(",")
    assert float(first[0]) == fmap.xd[0, 0] and first[5] in ("True", "False")
    img = fmap.image(fmap.error_m)
    assert img.shape == (6, 6) and np.isnan(img).sum() >= 36 - len(fmap.xd)


def test_the_smallest_stable_gamma_is_stable_and_just_below_it_is_not(swing_up):
    gmap = gamma_map(swing_up, grid=7, gamma_range=(50.0, 300.0), steps=11, resolution=0.5)
    checked = 0
    for t, g in enumerate(gmap.gamma_min):
        if np.isnan(g) or g <= 50.0:
            continue
        xd = gmap.xd[t]
        at = swing_up.with_overrides({"controller.gamma": float(g)}, controller="feedforward")
        below = swing_up.with_overrides({"controller.gamma": float(g) - 0.5}, controller="feedforward")
        eq, eq_below = equilibrium(at, xd=xd), equilibrium(below, xd=xd)
        assert eq.stable and eq.method.startswith("newton")
        assert not (eq_below.stable and eq_below.method.startswith("newton"))
        checked += 1
    assert checked >= 3


def test_a_bad_gamma_range_is_refused(swing_up):
    with pytest.raises(musculo.ParameterError) as err:
        gamma_map(swing_up, grid=3, gamma_range=(300.0, 50.0))
    assert err.value.field == "gamma_range"


def test_the_basin_agrees_with_single_simulations_from_its_postures():
    sc = musculo.load_scenario("swing-down").with_overrides(
        {"controller.gamma": 110.0}, controller="feedforward"
    )
    basin = basin_map(sc, "feedforward", grid=3, duration=3.0)
    eq = basin.equilibrium
    assert basin.at_rest.shape == (3, 3)
    for i, t2 in enumerate(basin.theta2):
        for j, t1 in enumerate(basin.theta1):
            # the same start through the ordinary entry point: x0 = x(theta0) on the IK branch
            x0 = end_point(sc.arm, (t1, t2))
            run = musculo.simulate(
                sc.with_overrides({"task.x0": list(x0), "task.duration": 3.0}, controller="feedforward"),
                "feedforward",
            )
            distance = np.hypot(*(run.x[-1] - eq.x_e))
            assert basin.final_distance_m[i, j] == pytest.approx(distance, abs=1e-9)
            assert basin.at_rest[i, j] == (
                distance < 1e-3
                and run.metrics()["steady_state_error_m"] is not None
                and np.hypot(*(run.x[-1001:] - eq.x_e).T).mean() < 1e-3
            )
