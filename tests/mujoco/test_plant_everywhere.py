"""The MuJoCo plant in every command that runs many: sweep, atlas, tune, the basin map.

The exported arm is the built-in arm integrated by the same RK4, so its runs equal the
built-in plant's to rounding; the rows must say which plant made them, and a job of one
plant never resumes into the file of another.
"""

import json
import pickle
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")

import musculo  # noqa: E402
from musculo import Plant  # noqa: E402
from musculo.analysis.field import basin_map  # noqa: E402
from musculo.analysis.tune import tune  # noqa: E402
from musculo.cli import main  # noqa: E402
from musculo.sweep import runner  # noqa: E402
from musculo.sweep.atlas import run_atlas  # noqa: E402
from musculo.sweep.runner import run_sweep  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from models import wrapping_arm_xml  # noqa: E402

#: How far the exported arm's metrics may be from the built-in plant's (m, s, N): rounding.
ROUNDING = 1e-9

SHORT = musculo.load_scenario("swing-up").with_overrides({"task.duration": 1.5})
GRID = {"controller.kp": [[1.0, 1.0], [2.5, 2.5]], "estimate.mass": [[1.4, 0.9], [1.8, 1.1]]}


def _close(a: dict, b: dict, keys) -> None:
    for k in keys:
        if isinstance(a[k], float) and isinstance(b[k], float):
            assert a[k] == pytest.approx(b[k], rel=0, abs=ROUNDING), k
        else:
            assert a[k] == b[k], k


def test_a_mujoco_sweep_is_the_batch_of_its_runs_and_says_its_plant(tmp_path):
    out = tmp_path / "mj.csv"
    rows = run_sweep(SHORT, GRID, out=out, progress=False, plant="mujoco")
    assert [r["plant"] for r in rows] == ["mujoco"] * 4 and {r["model"] for r in rows} == {"exported"}
    overrides = [
        {"controller.kp": kp, "estimate.mass": m}
        for kp in GRID["controller.kp"]
        for m in GRID["estimate.mass"]
    ]
    many = musculo.simulate_many(SHORT, overrides, plant="mujoco")
    builtin = run_sweep(SHORT, GRID, out=tmp_path / "b.csv", progress=False)
    keys = ("final_error_m", "settling_time_s", "peak_force_N", "diverged")
    for row, one, b in zip(rows, many, builtin, strict=True):
        _close(row, one, keys)
        _close(row, b, keys)
    assert "plant" not in builtin[0]
    # the built-in file is another sweep's for the MuJoCo plant
    with pytest.raises(musculo.ResultsFileError):
        run_sweep(SHORT, GRID, out=tmp_path / "b.csv", progress=False, plant="mujoco")


def test_a_sweep_chunk_carries_a_users_model_to_a_worker(tmp_path):
    """A cluster's chunk is pickled with the plant source: the worker needs no file."""
    path = tmp_path / "w.xml"
    path.write_text(wrapping_arm_xml())
    sc = SHORT.with_overrides({"task.x0": [0.25, -0.2], "task.xd": [0.1, 0.35]})
    source = Plant.mujoco(path, end_site="tip").source
    overrides = [{"controller.kp": [kp, kp]} for kp in (1.0, 3.0)]
    here = runner._sweep_chunk(sc.to_dict(), "proposed", overrides, source)
    shipped = pickle.loads(pickle.dumps((runner._sweep_chunk, sc.to_dict(), "proposed", overrides, source)))
    path.unlink()
    there = shipped[0](*shipped[1:], threads=1)
    assert there == here and here[0]["final_error_m"] != here[1]["final_error_m"]


def test_an_atlas_on_mujoco_matches_the_builtin_one_and_is_another_atlas(tmp_path):
    kw = dict(error_rates=(0.0, 0.2), samples=2, progress=False, controllers=("proposed",))
    mj = run_atlas(SHORT, out=tmp_path / "mj", plant="mujoco", **kw)
    b = run_atlas(SHORT, out=tmp_path / "b", **kw)
    keys = ("final_error_m", "steady_state_error_m", "peak_force_N", "diverged")
    for x, y in zip(mj.rows, b.rows, strict=True):
        _close(x, y, keys)
    assert json.loads((tmp_path / "mj" / "atlas.json").read_text())["plant"] == "mujoco"
    with pytest.raises(musculo.ResultsFileError):
        run_atlas(SHORT, out=tmp_path / "b", plant="mujoco", **kw)


def test_tuning_on_mujoco_finds_the_builtin_plants_gains():
    kw = dict(settling_time=0.9, budget=17, seed=3)
    sc = musculo.load_scenario("swing-up").with_overrides({"task.duration": 2.0})
    mj = tune(sc, plant="mujoco", **kw)
    b = tune(sc, **kw)
    assert mj.controller.kp == pytest.approx(b.controller.kp, rel=1e-9)
    assert mj.peak_force_N == pytest.approx(b.peak_force_N, abs=ROUNDING)


def test_the_basin_on_mujoco_is_the_builtin_basin(tmp_path):
    kw = dict(grid=3, duration=1.0)
    mj = basin_map("swing-up", plant="mujoco", **kw)
    b = basin_map("swing-up", **kw)
    assert np.array_equal(mj.at_rest, b.at_rest)
    np.testing.assert_allclose(mj.final_distance_m, b.final_distance_m, rtol=0, atol=ROUNDING)
    path = tmp_path / "w.xml"
    path.write_text(wrapping_arm_xml())
    with pytest.raises(musculo.PlantError) as err:
        basin_map("swing-up", plant=Plant.mujoco(str(path), end_site="tip"), **kw)
    assert err.value.field == "model"


def test_the_command_line_takes_the_plant_in_every_command_that_runs_many(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    toml = tmp_path / "short.toml"
    toml.write_text('base = "swing-up"\n[task]\nduration = 1.0\n')
    assert (
        main(["sweep", str(toml), "--grid", "controller.gamma=120,130", "--plant", "mujoco", "--quiet"]) == 0
    )
    written = list((tmp_path / "out").glob("sweep-*mujoco*.csv"))
    assert written, list((tmp_path / "out").iterdir())
    # the field's equilibrium and maps are the arm's: the plant only moves the basin's runs
    assert main(["field", str(toml), "--plant", "mujoco", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--plant" in err and "--basin" in err and len(err.strip().splitlines()) == 1
