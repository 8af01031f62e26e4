"""Robustness sweeps: grids, the results file written chunk by chunk, resuming."""

import math
import re

import numpy as np
import pytest

import musculo
from musculo import ScenarioError, simulate_many
from musculo.figures.sweep import plot_sweep
from musculo.sim.metrics import METRIC_KEYS
from musculo.sweep import (
    STUDIES,
    delay_study,
    expand_grid,
    mass_error_study,
    parse_grid_option,
    read_results,
    run_sweep,
)

BASE = musculo.load_scenario("swing-up").with_overrides({"task.duration": 0.5}, controller="proposed")
GRID = {"controller.delay": [0.0, 0.1, 0.2], "estimate.mass": [[1.5, 1.0], [1.678, 0.95]]}


def data_lines(path):
    if not path.exists():
        return 0
    text = path.read_text()
    lines = text.splitlines()
    return len(lines) - (1 if path.suffix == ".csv" and lines else 0)


def test_mapping_grid_is_the_cartesian_product_first_key_slowest():
    g = expand_grid(GRID)
    assert [tuple(d.items()) for d in g.overrides] == [
        (("controller.delay", t), ("estimate.mass", m))
        for t in GRID["controller.delay"]
        for m in GRID["estimate.mass"]
    ]
    assert g.axes == ("controller.delay",)  # the pairs are not a plottable axis
    explicit = [{"controller.kp": [1.0, 1.0]}, {"controller.kp": [2.0, 2.0], "controller.delay": 0.1}]
    assert expand_grid(explicit).overrides == tuple(explicit)
    assert expand_grid(explicit).columns == ("controller.kp", "controller.delay")
    with pytest.raises(ScenarioError, match="controller.delay"):
        expand_grid({"controller.delay": []})
    with pytest.raises(ScenarioError, match="controller.delay"):
        expand_grid({"controller.delay": 0.1})


def test_grid_option_parses_lists_pairs_and_ranges():
    assert parse_grid_option("controller.delay=0..0.1+0.05") == ("controller.delay", [0.0, 0.05, 0.1])
    assert parse_grid_option("controller.delay=0,0.3") == ("controller.delay", [0, 0.3])
    assert parse_grid_option("estimate.mass=[1.5,1.0],[1.7,0.95]") == (
        "estimate.mass",
        [[1.5, 1.0], [1.7, 0.95]],
    )
    for bad in ("controller.delay", "=1,2", "controller.delay=a,b", "controller.delay=1:0:0.1"):
        with pytest.raises(ScenarioError, match="--grid"):
            parse_grid_option(bad)


def test_studies_cover_the_stated_ranges():
    sc = musculo.load_scenario("swing-up")
    g = mass_error_study(sc)
    ratios = sorted({lab["mass1_ratio"] for lab in g.labels})
    assert ratios[0] == 0.5 and ratios[-1] == 1.5 and len(g) == len(ratios) ** 2
    for d, lab in zip(g.overrides, g.labels, strict=True):
        np.testing.assert_allclose(
            d["estimate.mass"], [lab["mass1_ratio"] * 1.439, lab["mass2_ratio"] * 1.089], rtol=1e-12
        )
    delays = [d["controller.delay"] for d in delay_study(sc).overrides]
    assert delays[0] == 0.0 and delays[-1] == 0.6
    assert all(abs(t / 0.001 - round(t / 0.001)) < 1e-9 for t in delays)
    assert set(STUDIES) >= {"mass-error", "delay"}


def test_sweep_rows_are_the_batch_rows_read_back_exactly(tmp_path):
    rows = run_sweep(BASE, GRID, out=tmp_path / "s.csv", progress=False)
    batch = simulate_many(BASE, expand_grid(GRID).overrides)
    assert [r["index"] for r in rows] == list(range(6))
    for row, ref in zip(rows, batch, strict=True):
        assert {k: row[k] for k in METRIC_KEYS} == {k: ref[k] for k in METRIC_KEYS}
        assert row["controller.delay"] == ref["controller.delay"]
        assert row["estimate.mass"] == ref["estimate.mass"]


@pytest.mark.parametrize("suffix", [".csv", ".jsonl"])
def test_rows_are_written_as_each_chunk_completes(tmp_path, suffix):
    path = tmp_path / f"s{suffix}"
    seen = []
    run_sweep(BASE, GRID, out=path, chunk=4, progress=lambda d, n: seen.append((d, n, data_lines(path))))
    # first the rows found (none), then after each chunk its rows are in the file
    assert [(d, n) for d, n, _ in seen] == [(0, 6), (4, 6), (6, 6)]
    assert [lines for _, _, lines in seen[1:]] == [4, 6]


@pytest.mark.parametrize("suffix", [".csv", ".jsonl"])
def test_interrupted_sweep_resumes_to_the_same_file(tmp_path, suffix):
    whole = tmp_path / f"whole{suffix}"
    run_sweep(BASE, GRID, out=whole, chunk=2, progress=False)

    part = tmp_path / f"part{suffix}"

    def interrupt(done, total):
        if done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(BASE, GRID, out=part, chunk=2, progress=interrupt)
    assert data_lines(part) == 2
    # a row cut short by a hard stop is dropped and run again
    with part.open("a") as fh:
        fh.write("4,swing-up,propo" if suffix == ".csv" else '{"index": 4, "scen')
    started = []
    rows = run_sweep(BASE, GRID, out=part, chunk=2, progress=lambda d, n: started.append(d))
    assert started[0] == 2  # the two rows already written were not run again
    assert part.read_bytes() == whole.read_bytes()
    assert len(rows) == 6


def test_resume_refuses_a_file_of_another_sweep(tmp_path):
    path = tmp_path / "s.csv"
    run_sweep(BASE, {"controller.delay": [0.0, 0.1]}, out=path, progress=False)
    with pytest.raises(musculo.ResultsFileError, match="another sweep"):
        run_sweep(BASE, {"controller.delay": [0.0, 0.2]}, out=path, progress=False)
    with pytest.raises(musculo.ResultsFileError, match="another sweep"):
        run_sweep(BASE, {"controller.delay": [0.0, 0.1]}, "feedback", out=path, progress=False)
    with pytest.raises(musculo.ResultsFileError, match="other columns"):
        run_sweep(BASE, {"controller.kp": [[1.0, 1.0]]}, out=path, progress=False)


def test_bad_grid_point_raises_before_anything_is_written(tmp_path):
    path = tmp_path / "s.csv"
    with pytest.raises(ScenarioError, match=r"overrides\[4\].*controller.delay"):
        run_sweep(BASE, {"controller.delay": [0.0, 0.1, 0.2, 0.3, -0.1]}, out=path, progress=False)
    assert not path.exists()
    with pytest.raises(ScenarioError, match="study"):
        run_sweep(BASE, "mass-errors", out=path, progress=False)


def test_dask_backend_writes_the_same_file(tmp_path):
    pytest.importorskip("dask")
    a, b = tmp_path / "numba.csv", tmp_path / "dask.csv"
    run_sweep(BASE, GRID, out=a, chunk=2, progress=False)
    run_sweep(BASE, GRID, out=b, chunk=2, progress=False, backend="dask", workers=2)
    assert a.read_bytes() == b.read_bytes()


def test_default_progress_prints_to_stderr(tmp_path, capsys):
    run_sweep(BASE, {"controller.delay": [0.0, 0.1]}, out=tmp_path / "s.csv")
    lines = capsys.readouterr().err.splitlines()
    # the end only (a short sweep prepares and runs within the first few seconds), its rate not yet known
    assert len(lines) == 1 and re.fullmatch(r"sweep custom: 2/2 runs \(100 %\), \d+\.\d s", lines[0]), lines


def test_a_large_sweep_says_it_prepares_before_it_runs(tmp_path, capsys, monkeypatch):
    from musculo.sweep import runner

    monkeypatch.setattr(runner, "PREPARE_NOTE_RUNS", 3)
    monkeypatch.setattr(runner.StderrProgress, "__init__", _every_call(runner.StderrProgress.__init__))
    run_sweep(BASE, {"controller.delay": [0.0, 0.1, 0.2]}, out=tmp_path / "s.csv", chunk=1)
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == "sweep custom: preparing 3 runs (about 3.6e-05 GB) before the first one runs"
    assert [ln.split(" runs")[0] for ln in lines[1:5]] == [
        f"sweep custom: prepared: {k}/3" for k in (1, 2, 3)
    ] + ["sweep custom: 1/3"]


def _every_call(init):
    """StderrProgress.__init__ with ``every`` 0: a line at every call (no clock in the test)."""

    def patched(self, label="sweep", every=5.0, stream=None, say=None, final=True):
        init(self, label, 0.0, stream, say, final)

    return patched


def test_a_sweep_too_large_to_prepare_is_refused_naming_the_grid_before_any_file(tmp_path, monkeypatch):
    from musculo.sim import batch

    grid = {"controller.delay": [0.0, 0.1, 0.2]}
    monkeypatch.setattr(batch, "MAX_PREPARED_BYTES", 2 * batch.PREPARED_RUN_BYTES)
    with pytest.raises(musculo.ScenarioError) as err:
        run_sweep(BASE, grid, out=tmp_path / "s.csv", progress=False)
    assert err.value.field == "grid" and "3 runs" in str(err.value) and "at most 2 runs" in str(err.value)
    assert not (tmp_path / "s.csv").exists()
    with pytest.raises(musculo.ScenarioError) as err:
        musculo.simulate_many(BASE, [{"controller.delay": d} for d in grid["controller.delay"]])
    assert err.value.field == "overrides"
    monkeypatch.undo()
    assert batch.MAX_PREPARED_BYTES // batch.PREPARED_RUN_BYTES == 357_913  # the stated bound


def test_heat_map_shows_the_metric_of_each_grid_point(tmp_path):
    pytest.importorskip("matplotlib")
    grid = {"controller.delay": [0.0, 0.1, 0.2], "controller.gamma": [100.0, 125.0]}
    path = tmp_path / "s.csv"
    run_sweep(BASE, grid, out=path, progress=False)
    fig = plot_sweep(path, ("controller.delay", "controller.gamma"), path=tmp_path / "map.png")
    assert (tmp_path / "map.png").stat().st_size > 0
    mesh = fig.axes[0].collections[0]
    shown = np.ma.filled(mesh.get_array(), math.nan).reshape(2, 3)  # rows: gamma, columns: delay
    for row in read_results(path):
        i = [100.0, 125.0].index(row["controller.gamma"])
        j = [0.0, 0.1, 0.2].index(row["controller.delay"])
        assert shown[i, j] == pytest.approx(row["final_error_m"] * 1e3, rel=1e-12)


def test_command_line_sweep_writes_results_and_plot(tmp_path, capsys):
    from musculo.cli import main

    out = tmp_path / "delay.csv"
    argv = [
        "sweep",
        "swing-up",
        "--grid",
        "controller.delay=0..0.1+0.05",
        "--out",
        str(out),
        "--plot",
        "--quiet",
    ]
    assert main(argv) == 0
    rows = read_results(out)
    assert [r["controller.delay"] for r in rows] == [0.0, 0.05, 0.1]
    assert rows == run_sweep("swing-up", {"controller.delay": [0.0, 0.05, 0.1]}, out=out, progress=False)
    assert out.with_suffix(".png").stat().st_size > 0
    assert "wrote" in capsys.readouterr().out
    assert (
        main(["sweep", "swing-up", "--grid", "controller.delay=-0.1", "--out", str(tmp_path / "x.csv")]) == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "controller.delay" in err[0]
    assert main(["sweep", "swing-up", "--study", "nope"]) == 2


def test_parquet_sweep_resumes_from_its_parts_and_holds_the_json_values(tmp_path):
    import pyarrow.parquet as pq

    json_rows = run_sweep(BASE, GRID, out=tmp_path / "s.jsonl", chunk=2, progress=False)
    whole = tmp_path / "whole.parquet"
    rows = run_sweep(BASE, GRID, out=whole, chunk=2, progress=False)
    assert rows == json_rows == read_results(whole)
    assert pq.read_table(whole).column_names[:3] == ["index", "scenario", "controller"]
    assert not (tmp_path / "whole.parquet.parts").exists()

    part = tmp_path / "part.parquet"

    def interrupt(done, total):
        if done >= 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(BASE, GRID, out=part, chunk=2, progress=interrupt)
    assert not part.exists()  # never a file that looks complete
    assert len(list((tmp_path / "part.parquet.parts").iterdir())) == 2
    started = []
    again = run_sweep(BASE, GRID, out=part, chunk=2, progress=lambda d, n: started.append(d))
    assert started == [4, 6]  # the four rows in the parts were not run again
    assert again == rows
    assert pq.read_table(part).equals(pq.read_table(whole))
    # a finished file is read back, not rerun, and belongs to one sweep
    assert run_sweep(BASE, GRID, out=part, chunk=2, progress=False) == rows
    with pytest.raises(musculo.ResultsFileError, match="another sweep"):
        run_sweep(BASE, {**GRID, "controller.delay": [0.0, 0.3, 0.2]}, out=part, progress=False)


def test_a_chunk_that_keeps_failing_on_a_cluster_writes_no_rows_so_the_same_sweep_runs_it(
    tmp_path, monkeypatch, capsys
):
    """Not a row standing for the runs that never ran, which a resumed sweep would take as done."""
    pytest.importorskip("distributed")
    from distributed import LocalCluster

    import musculo.sweep.runner as runner
    from musculo.cli import main
    from musculo.sweep.cluster import ChunksFailed

    grid = {"controller.delay": [0.0, 0.1, 0.2]}
    here = run_sweep(BASE, grid, out=tmp_path / "here.csv", progress=False)
    real = runner._sweep_chunk

    def not_the_second(data, kind, overrides, plant=None, **kw):
        if overrides[0]["controller.delay"] == 0.1:
            raise RuntimeError("this worker cannot")
        return real(data, kind, overrides, plant, **kw)

    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, host="127.0.0.1", protocol="tcp://",
        dashboard_address=None,
    ) as cluster:  # fmt: skip
        address = cluster.scheduler_address
        monkeypatch.setattr(runner, "_sweep_chunk", not_the_second)
        out = tmp_path / "there.csv"
        lost = r"1 of 3 runs did not run \(chunk failed: RuntimeError"
        with pytest.raises(ChunksFailed, match=lost) as err:
            run_sweep(BASE, grid, out=out, progress=False, chunk=1, scheduler=address)
        assert err.value.missing == 1 and err.value.field == "scheduler"
        assert sorted(r["index"] for r in read_results(out)) == [0, 2]
        # the command says so in one line and exits 1; the rows it has are kept
        scenario = tmp_path / "short.toml"
        scenario.write_text('base = "swing-up"\n[task]\nduration = 0.5\n')
        cli = ["sweep", str(scenario), "--grid", "controller.delay=0,0.1,0.2", "--chunk", "1", "--quiet"]
        cli += ["--scheduler", address, "-o", str(tmp_path / "cli.csv")]
        assert main(cli) == 1
        said = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
        assert len(said) == 1 and "sweep incomplete: 1 of 3 runs did not run" in said[0], said
        monkeypatch.setattr(runner, "_sweep_chunk", real)
        again = run_sweep(BASE, grid, out=out, progress=False, chunk=1, scheduler=address)
    assert [r["final_error_m"] for r in again] == [r["final_error_m"] for r in here]
