"""Maps over targets, gamma and initial postures, each checked against single solves or simulations."""

import json
import warnings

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
    # the surface of every result: summary(), to_dict(), save(), plot()
    n_stable, n = int(fmap.stable.sum()), len(fmap.xd)
    head = f"the feedforward controller's feed-forward (gamma = {fmap.gamma:g} N): {n_stable} of {n} "
    assert fmap.summary().startswith(head)
    data = fmap.to_dict()
    assert (
        data["stable"] == n_stable and len(data["rows"]) == n and data["reach_m"] == list(swing_up.arm.reach)
    )
    assert all(r["error_m"] is None for r, ok in zip(data["rows"], fmap.found, strict=True) if not ok)
    saved = fmap.save(tmp_path / "copy")
    assert (saved / "field.csv").read_text() == (tmp_path / "field.csv").read_text()
    assert json.loads((saved / "field.json").read_text()) == json.loads(json.dumps(data))
    fig = fmap.plot(path=tmp_path / "field.png")
    assert (tmp_path / "field.png").read_bytes()[:4] == b"\x89PNG"
    offsets = fig.axes[0].collections[0].get_array()  # the first map: the offset |x_e - x_d|, mm
    assert offsets.shape == (len(fmap.centres), len(fmap.centres))  # one cell a target of the grid
    assert np.ma.count(offsets) == int(fmap.found.sum())  # the targets with an equilibrium, and only they
    assert np.ma.max(offsets) == pytest.approx(1e3 * np.nanmax(fmap.error_m))


def test_the_smallest_stable_gamma_is_stable_and_just_below_it_is_not(swing_up):
    gmap = gamma_map(swing_up, grid=7, gamma_range=(50.0, 300.0), steps=11, resolution=0.5)
    some = int((~np.isnan(gmap.gamma_min)).sum())
    assert gmap.summary().startswith(
        f"gamma map: {some} of {len(gmap.xd)} targets stable for a gamma in [50, 300] N"
    )
    data = gmap.to_dict()
    assert [t["gamma_min_N"] is None for t in data["targets"]] == list(np.isnan(gmap.gamma_min))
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
    assert basin.summary().startswith(f"basin: {100 * basin.fraction:.1f} % of the 9 initial postures")
    lines = basin.csv().splitlines()
    assert len(lines) == 10 and lines[1].split(",")[3] == str(bool(basin.at_rest[0, 0]))
    assert basin.to_dict()["at_rest"] == basin.at_rest.tolist()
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


def test_a_target_without_internal_force_is_a_cell_of_the_map_not_its_end(swing_up, tmp_path):
    """With 'auto' at gamma 20 N some targets have no internal force keeping every tension pulling.

    Each is a cell of the map with its reason (naming its target); the others are as equilibrium
    gives them. The map used to stop at the first such target.
    """
    sc = swing_up.with_overrides(
        {"controllers.feedforward.internal_force": "auto", "controllers.feedforward.gamma": 20.0}
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fmap = field_map(sc, grid=6)
    bad = fmap.infeasible
    assert 0 < bad.sum() < len(fmap.xd)
    assert not fmap.found[bad].any() and np.isnan(fmap.error_m[bad]).all()
    for t in np.nonzero(bad)[0]:
        assert f"at x_d = {[round(float(v), 4) for v in fmap.xd[t]]} m" in fmap.reasons[t]
        with pytest.raises(musculo.MusculoError):
            equilibrium(sc, xd=tuple(fmap.xd[t]))
    good = int(np.nonzero(~bad)[0][0])
    one = equilibrium(sc, xd=tuple(fmap.xd[good]))
    assert fmap.error_m[good] == one.error_m
    assert f"{int(bad.sum())} without a feed-forward" in fmap.summary()
    assert "0 without equilibrium" in fmap.summary()
    fmap.save(tmp_path)
    methods = [line.split(",")[-1] for line in (tmp_path / "field.csv").read_text().splitlines()[1:]]
    assert methods.count("infeasible") == int(bad.sum())
    data = json.loads((tmp_path / "field.json").read_text())
    assert data["infeasible"] == int(bad.sum())
    assert [bool(r.get("reason")) for r in data["rows"]] == bad.tolist()


def _small_basin():
    from musculo.analysis.field import BasinMap

    return BasinMap(
        theta1=np.array([-1.0, 0.5]),
        theta2=np.array([0.4, 2.0]),
        at_rest=np.array([[True, False], [False, True]]),
        final_distance_m=np.array([[1e-4, np.nan], [0.3, 2e-4]]),
        diverged=np.array([[False, True], [False, False]]),
        equilibrium=None,
        duration=5.0,
        tolerance_m=1e-3,
    )


def test_every_map_writes_its_csv_and_saves_into_a_folder_alike(tmp_path):
    basin = _small_basin()
    written = basin.write_csv(tmp_path / "b.csv")
    assert written == tmp_path / "b.csv"
    assert written.read_text() == (
        "theta1_rad,theta2_rad,final_distance_m,at_rest,diverged\n"
        "-1.0,0.4,0.0001,True,False\n0.5,0.4,,False,True\n-1.0,2.0,0.3,False,False\n0.5,2.0,0.0002,True,False\n"
    )
    assert basin.save(tmp_path / "saved") == tmp_path / "saved"
    assert (tmp_path / "saved" / "basin.csv").read_text() == written.read_text()
    import inspect

    from musculo.analysis.field import FieldMap, GammaMap

    for cls in (FieldMap, GammaMap, type(basin)):
        assert list(inspect.signature(cls.save).parameters) == ["self", "folder"]
        assert list(inspect.signature(cls.write_csv).parameters) == ["self", "path"]


def test_the_gamma_map_writes_plain_numbers(swing_up, tmp_path):
    gmap = gamma_map(swing_up, grid=4, steps=3)
    rows = gmap.write_csv(tmp_path / "g.csv").read_text().splitlines()[1:]
    assert [float(r.split(",")[0]) for r in rows] == gmap.xd[:, 0].tolist()
