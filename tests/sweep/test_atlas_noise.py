"""The atlas with noise seeds: each set-up run once per seed, the success rate over all of them."""

import pyarrow.parquet as pq
import pytest

import musculo
from musculo import ScenarioError
from musculo.cli import main
from musculo.sweep.atlas import atlas_parameters, run_atlas

# a noisy camera and noisy muscles on the swing-down, 4 s: the noise decides some runs
NOISY = musculo.load_scenario("swing-down").with_overrides(
    {"task.duration": 4.0, "controller.camera_noise": 0.002, "muscles.noise": 0.05}, "proposed"
)


def test_each_setup_runs_with_each_noise_seed_and_the_summary_counts_them_all(tmp_path):
    a = run_atlas(
        NOISY,
        error_rates=(0.0, 0.2),
        samples=2,
        noise_seeds=3,
        controllers=("proposed",),
        tolerance=0.02,
        out=tmp_path,
        chunk=4,
        progress=False,
    )
    rows = a.rows
    assert len(rows) == 2 * 2 * 3 and [r["noise_seed"] for r in rows[:3]] == [0, 1, 2]
    assert pq.read_table(tmp_path / "runs.parquet").column("noise_seed").to_pylist() == [0, 1, 2] * 4
    names, _ = atlas_parameters(NOISY, False)
    # the seeds of one draw share its estimate, and their runs differ
    same = [r for r in rows if r["error_rate"] == 0.2 and r["sample"] == 1]
    assert len({tuple(r[n] for n in names) for r in same}) == 1
    assert len({r["steady_state_error_m"] for r in same}) == 3
    # each row is the run of its set-up with sim.seed = its noise seed
    r = same[2]
    sc = NOISY.with_overrides(
        {"estimate.mass": [r["estimate.mass[0]"], r["estimate.mass[1]"]]}
        | {"estimate.com": [r["estimate.com[0]"], r["estimate.com[1]"]], "sim.seed": 2},
        "proposed",
    )
    assert musculo.simulate(sc, "proposed").metrics()["steady_state_error_m"] == r["steady_state_error_m"]
    line = next(s for s in a.summary if s["line"] == "rate" and s["error_rate"] == 0.2)
    assert line["runs"] == 6 and line["successes"] == sum(
        bool(r["success"]) for r in rows if r["error_rate"] == 0.2
    )


def test_noise_seeds_need_noise_and_a_sensible_count(tmp_path):
    for bad, scenario in ((3, "swing-down"), (0, NOISY), (True, NOISY), (10**6, NOISY)):
        with pytest.raises(ScenarioError) as err:
            run_atlas(scenario, error_rates=(0.0,), samples=1, noise_seeds=bad, out=tmp_path, progress=False)
        assert err.value.field == "noise_seeds"


def test_the_command_line_takes_noise_seeds(tmp_path, capsys):
    path = tmp_path / "noisy.toml"
    path.write_text('base = "swing-down"\n[task]\nduration = 2.0\n[controller]\ncamera_noise = 0.001\n')
    out = tmp_path / "atlas"
    code = main(
        ["atlas", str(path), "--error-rates", "0", "--samples", "1", "--noise-seeds", "2"]
        + ["--controller", "proposed", "--out", str(out), "--quiet"]
    )
    assert code == 0
    assert pq.read_table(out / "runs.parquet").column("noise_seed").to_pylist() == [0, 1]
    assert (
        main(
            [
                "atlas",
                "swing-down",
                "--error-rates",
                "0",
                "--samples",
                "1",
                "--noise-seeds",
                "2",
                "--out",
                str(tmp_path / "no"),
            ]
        )
        == 2
    )
    assert "--noise-seeds: 2 noise seeds, but the scenario has no noise" in capsys.readouterr().err
