"""The atlas of permissible estimation errors: draws, success, part files, resuming."""

import csv
import json

import numpy as np
import pyarrow.parquet as pq
import pytest

import musculo
from musculo.cli import main
from musculo.sweep import atlas as atlas_module
from musculo.sweep.atlas import atlas_parameters, run_atlas, success

# the swing-down's strong integral reaches x_d within 5 mm in 10 s
BASE = musculo.load_scenario("swing-down")
RATES = (0.0, 0.3)


def table(out):
    return pq.read_table(out / "runs.parquet").to_pylist()


def test_same_seed_same_table_another_seed_another(tmp_path):
    a = run_atlas(BASE, error_rates=RATES, samples=3, seed=1, out=tmp_path / "a", chunk=5, progress=False)
    b = run_atlas(BASE, error_rates=RATES, samples=3, seed=1, out=tmp_path / "b", chunk=7, progress=False)
    c = run_atlas(BASE, error_rates=RATES, samples=3, seed=2, out=tmp_path / "c", chunk=5, progress=False)
    assert table(tmp_path / "a") == table(tmp_path / "b") == a.rows == b.rows
    assert table(tmp_path / "c") == c.rows != a.rows
    names, truth = atlas_parameters(BASE, False)
    assert names[:2] == ("estimate.mass[0]", "estimate.mass[1]")
    rows = a.rows
    assert len(rows) == len(RATES) * 3 * 2
    for r in rows:
        drawn = np.array([r[n] for n in names])
        # every estimate is the truth times (1 + u), |u| <= e
        assert np.all(np.abs(drawn / truth - 1.0) <= r["error_rate"] + 1e-15)
        # both controllers see the same draw
        twin = next(
            o
            for o in rows
            if o["controller"] != r["controller"]
            and o["sample"] == r["sample"]
            and o["error_rate"] == r["error_rate"]
        )
        assert [twin[n] for n in names] == [r[n] for n in names]
        assert r["success"] == success(r, 0.005)
    exact = [r for r in rows if r["error_rate"] == 0.0]
    assert all(r[n] == t for r in exact for n, t in zip(names, truth, strict=True))
    assert all(r["success"] for r in exact if r["controller"] == "proposed")
    # the 30 % draws are not all alike: the draws really vary
    assert len({r["estimate.mass[0]"] for r in rows if r["error_rate"] == 0.3}) == 3


def test_metrics_are_those_of_the_run_itself(tmp_path):
    a = run_atlas(
        BASE, error_rates=(0.2,), samples=2, out=tmp_path, controllers=("proposed",), progress=False
    )
    r = a.rows[1]
    sc = BASE.with_overrides(
        {
            "estimate.mass": [r["estimate.mass[0]"], r["estimate.mass[1]"]],
            "estimate.com": [r["estimate.com[0]"], r["estimate.com[1]"]],
        }
    )
    assert musculo.simulate(sc, "proposed").metrics()["final_error_m"] == r["final_error_m"]


def test_resume_after_an_interruption_recomputes_nothing_finished(tmp_path):
    # 4 distinct runs (the three draws of rate 0 are one run) in two chunks
    kw = dict(error_rates=RATES, samples=3, chunk=2, controllers=("proposed",))
    whole = run_atlas(BASE, out=tmp_path / "whole", progress=False, **kw)
    assert whole.runs == 4 and len(whole.rows) == 6

    def interrupt(done, total):
        if done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_atlas(BASE, out=tmp_path / "part", progress=interrupt, **kw)
    assert sorted(p.name for p in (tmp_path / "part" / "parts").iterdir()) == ["chunk-000000.parquet"]
    assert not (tmp_path / "part" / "runs.parquet").exists()
    again = run_atlas(BASE, out=tmp_path / "part", progress=False, **kw)
    assert again.computed == (1,)
    assert again.rows == whole.rows
    assert table(tmp_path / "part") == table(tmp_path / "whole")
    # finished: nothing left to run; a new tolerance is judged without running
    strict = run_atlas(BASE, out=tmp_path / "part", progress=False, tolerance=1e-4, **kw)
    assert strict.computed == ()
    assert not any(r["success"] for r in strict.rows)
    with pytest.raises(musculo.ResultsFileError, match="other settings"):
        run_atlas(BASE, out=tmp_path / "part", progress=False, **{**kw, "samples": 4})


def test_a_chunk_that_keeps_failing_becomes_failed_rows_and_is_retried_on_resume(tmp_path, monkeypatch):
    real = atlas_module._chunk_rows
    calls = []

    def flaky(data, kinematics, items, plant=None, threads=None):
        calls.append(items[0][0])
        if items[0][0] == 2:
            raise RuntimeError("worker lost its disk")
        return real(data, kinematics, items, plant, threads=threads)

    monkeypatch.setattr(atlas_module, "_chunk_rows", flaky)
    kw = dict(error_rates=(0.1,), samples=2, chunk=2, progress=False)
    a = run_atlas(BASE, out=tmp_path / "a", **kw)
    assert calls.count(2) == 3  # tried, then retried twice
    bad = [r for r in a.rows if r["index"] in (2, 3)]
    assert all(not r["diverged"] and not r["success"] for r in bad)
    assert all(r["reason"] == "chunk failed: RuntimeError: worker lost its disk" for r in bad)
    # indices 2, 3: the second draw with each controller
    assert [s["failed"] for s in a.table[:2]] == [1, 1]
    assert [s["refused"] for s in a.table[:2]] == [0, 0]
    # a rate that was not measured is not stated: no permissible rate, the failed runs counted
    assert not a.complete and a.permissible == {}
    assert a.failed == {("proposed", 0.3): 1, ("feedforward", 0.3): 1}
    perm = [s for s in a.table if s["line"] == "permissible"]
    assert [(s["error_rate"], s["failed"]) for s in perm] == [(None, 1), (None, 1)]
    # its summary says so, and so does its plain data
    assert "proposed, T = 0.3 s: permissible error rate not measured: 1 runs failed" in a.summary()
    assert a.to_dict()["complete"] is False and a.to_dict()["failed"][0]["rows"] == 1
    monkeypatch.setattr(atlas_module, "_chunk_rows", real)
    b = run_atlas(BASE, out=tmp_path / "a", **kw)
    assert b.computed == (1,) and b.complete
    assert b.rows == run_atlas(BASE, out=tmp_path / "whole", **kw).rows
    # the surface of every result: summary(), to_dict(), save(), plot()
    rate = b.permissible["proposed", 0.3]
    said = "none (fails at the smallest error rate asked, 10 %)" if rate is None else f"{100 * rate:g} %"
    assert f"proposed, T = 0.3 s: permissible error rate {said}" in b.summary().splitlines()
    assert b.summary().splitlines()[-1] == f"{len(b.rows)} rows from {b.runs} distinct runs, 0 refused"
    data = b.to_dict()
    assert data["complete"] and data["rows"] == len(b.rows) and data["table"] == b.table
    saved = b.save(tmp_path / "copy")
    assert (saved / "summary.csv").read_text() == (tmp_path / "a" / "summary.csv").read_text()
    assert json.loads((saved / "atlas-result.json").read_text())["runs"] == b.runs
    fig = b.plot(path=tmp_path / "atlas.png")
    assert (tmp_path / "atlas.png").read_bytes()[:4] == b"\x89PNG"
    # one curve per controller, its success rate at each error rate, labelled with its permissible rate
    (ax,) = fig.axes
    rates = [s for s in b.table if s["line"] == "rate"]
    curves = {line.get_label(): line for line in ax.get_lines() if not line.get_label().startswith("_")}
    for kind in ("proposed", "feedforward"):
        rate = b.permissible[kind, 0.3]
        label = f"{kind} (permissible {100 * rate:g} %)" if rate is not None else f"{kind} (none permissible)"
        mine = [s for s in rates if s["controller"] == kind]
        assert list(curves[label].get_ydata()) == [100 * s["success_rate"] for s in mine], label


def test_kinematics_at_rate_zero_are_the_truth_and_a_large_rate_refuses_unreachable_beliefs(tmp_path):
    sc = musculo.load_scenario("swing-up").with_overrides({"task.duration": 1.0})
    kw = dict(samples=6, controllers=("proposed",), progress=False)
    plain = run_atlas(sc, error_rates=(0.0,), out=tmp_path / "p", **kw)
    kin = run_atlas(sc, error_rates=(0.0, 0.6), out=tmp_path / "k", kinematics=True, **kw)
    names, truth = atlas_parameters(sc, True)
    assert "estimate.length[0]" in names and "estimate.muscles.elbow_flexor.origin[0]" in names
    # the elbow flexor's link-1 site is drawn as an offset from the elbow: -h
    assert truth[names.index("estimate.muscles.elbow_flexor.origin[0]")] == pytest.approx(-0.05)
    for a, b in zip(plain.rows, kin.rows[:6], strict=True):
        assert a["final_error_m"] == b["final_error_m"] and a["peak_force_N"] == b["peak_force_N"]
    refused = [r for r in kin.rows if r["reason"].startswith("refused")]
    assert refused and all(not r["success"] and "estimate.length" in r["reason"] for r in refused)
    assert all(r["estimate.length[0]"] + r["estimate.length[1]"] < 0.4 + 1e-9 for r in refused)


def test_bad_arguments_name_the_option(tmp_path):
    for kw, field in [
        ({"error_rates": (0.0, 1.0)}, "error_rates"),
        ({"error_rates": (-0.1,)}, "error_rates"),
        ({"samples": 0}, "samples"),
        ({"samples": 10**12}, "samples"),  # refused before the draws are made
        ({"samples": 2.5}, "samples"),
        ({"seed": 2**32}, "seed"),
        ({"seed": -1}, "seed"),
        ({"workers": 0}, "workers"),
        ({"workers": 1000}, "workers"),
        ({"scheduler": "inproc://x"}, "scheduler"),
        ({"scheduler": "tcp://localhost:1", "workers": 1}, "workers"),
        ({"delays": (20.0,)}, "delays"),  # as long as the run
        ({"delays": (0.3005,)}, "delays"),
        ({"controllers": ("pid",)}, "controller"),
    ]:
        args = {"error_rates": (0.0,), "samples": 1, "out": tmp_path, "progress": False, **kw}
        with pytest.raises(musculo.MusculoError) as err:
            run_atlas(BASE, **args)
        assert err.value.field == field


def test_command_line_atlas_writes_table_summary_and_figure(tmp_path, capsys):
    out = tmp_path / "atlas"
    code = main(
        [
            "atlas",
            "swing-down",
            "--error-rates",
            "0,0.2",
            "--samples",
            "2",
            "--delays",
            "0.3,0.4",
            "--out",
            str(out),
            "--quiet",
            "--settle-by",
            "5",
        ]
    )
    assert code == 0
    said = capsys.readouterr().out
    assert "proposed, T = 0.3 s: permissible error rate" in said
    rows = table(out)
    assert len(rows) == 2 * 2 * 2 * 2 and {r["delay"] for r in rows} == {0.3, 0.4}
    with open(out / "summary.csv") as fh:
        lines = list(csv.DictReader(fh))
    perm = [line for line in lines if line["line"] == "permissible"]
    assert {(p["controller"], p["delay"]) for p in perm} == {
        (k, d) for k in ("proposed", "feedforward") for d in ("0.3", "0.4")
    }
    first = next(line for line in lines if line["line"] == "rate")
    assert (
        float(first["success_rate"])
        == sum(
            r["success"]
            for r in rows
            if r["controller"] == first["controller"] and r["delay"] == 0.3 and r["error_rate"] == 0.0
        )
        / 2
    )
    assert (out / "atlas.png").read_bytes()[:4] == b"\x89PNG"
    assert (
        main(
            [
                "atlas",
                "swing-down",
                "--error-rates",
                "0",
                "--samples",
                "1",
                "--controller",
                "pid",
                "--out",
                str(out),
            ]
        )
        == 2
    )


def test_each_distinct_set_up_runs_once_and_its_rows_are_as_if_run_alone(tmp_path, monkeypatch):
    """Feed-forward ignores the camera (one run for every delay); rate 0 is one draw for every sample."""
    from musculo.sim import batch

    sc = BASE.with_overrides({"task.duration": 2.0})
    ran = []
    real = batch.run_prepared

    def counting(runs, *args, **kwargs):
        ran.append(len(runs))
        return real(runs, *args, **kwargs)

    monkeypatch.setattr(batch, "run_prepared", counting)
    a = run_atlas(sc, error_rates=(0.0, 0.2), samples=3, delays=(0.3, 0.4), out=tmp_path, progress=False)
    assert len(a.rows) == 2 * 3 * 2 * 2
    # rate 0: proposed at 2 delays + feed-forward once; rate 0.2: 3 draws x (2 + 1)
    assert sum(ran) == a.runs == 3 + 3 * 3
    # every row as the old, one-run-per-row atlas made it: each set-up run on its own
    names, _ = atlas_parameters(sc, False)
    items = [(r["index"], r["controller"], r["delay"], tuple(r[n] for n in names)) for r in a.rows]
    alone = atlas_module._chunk_rows(sc.to_dict(), False, items)
    assert sum(ran) == a.runs + len(items)
    for row, ref in zip(a.rows, alone, strict=True):
        assert {k: row[k] for k in ref} == ref


def test_a_controller_without_a_permissible_rate_is_said_to_fail_at_the_smallest_rate_asked(tmp_path):
    """Not "at error rate 0" when 0 was never asked: the summary names the rate that failed."""
    import dataclasses

    kw = dict(samples=2, out=tmp_path, controllers=("proposed",), progress=False)
    a = run_atlas(BASE, error_rates=(0.0, 0.3), **kw)
    failing = [dict(line, success_rate=0.0) if line["line"] == "rate" else line for line in a.table]
    none = {key: None for key in a.permissible}
    b = dataclasses.replace(a, table=failing, permissible=none)
    said = "proposed, T = 0.3 s: permissible error rate none (fails even with exact estimates, error rate 0)"
    assert said in b.summary()
    later = [line for line in failing if line.get("error_rate") != 0.0]
    c = dataclasses.replace(a, table=later, permissible=none)
    assert "permissible error rate none (fails at the smallest error rate asked, 30 %)" in c.summary()
