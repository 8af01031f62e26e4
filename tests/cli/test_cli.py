"""The command line, the reproduction and the figures, mostly in-process via ``musculo.cli.main``."""

import csv
import json
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

import musculo
from musculo.cli import main
from musculo.figures.plots import plot_results
from musculo.paper import claims

HEADER = [
    "t", "theta1", "theta2", "dtheta1", "dtheta2", "x", "y", "dx", "dy",
    "alpha1", "alpha2", "alpha3", "alpha4", "alpha5", "alpha6", "v",
]  # fmt: skip
METRICS = {
    "final_error_m", "steady_state_error_m", "settling_time_s", "settling_time_own_s", "overshoot_m",
    "peak_force_N", "mean_force_N", "saturated_fraction", "pull_clips", "diverged",
    "end_speed_m_s", "at_rest", "infeasible_fraction",
}  # fmt: skip
METADATA = {"reason", "scenario", "controller", "plant"}
PNG = b"\x89PNG\r\n\x1a\n"

# a short run: 2 s at Ts = 2 ms, so 1001 rows; the delay 0.3 s is 150 periods
SHORT = """
base = "swing-up"
name = "short"
[task]
duration = 2.0
[sim]
control_period = 0.002
"""


def read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def one_error_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("musculo: error: ")
    assert "Traceback" not in stderr
    return lines[0]


@pytest.fixture
def short_toml(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    return path


# --------------------------------------------------------------------------
# musculo run
# --------------------------------------------------------------------------


def test_run_toml_writes_trajectory_and_metrics(tmp_path, short_toml, capsys):
    out = tmp_path / "result"
    assert main(["run", str(short_toml), "--out", str(out)]) == 0
    stdout = capsys.readouterr().out
    assert stdout.startswith("short / proposed (builtin plant)")

    header, rows = read_csv(out / "trajectory.csv")
    assert header == HEADER
    assert len(rows) == round(2.0 / 0.002) + 1
    table = np.array(rows, dtype=float)
    assert table[0, 0] == 0.0 and table[-1, 0] == pytest.approx(2.0)
    # the file holds exactly what the Python API computes (floats written in full precision)
    expected = musculo.simulate(short_toml)
    np.testing.assert_array_equal(table, expected.table())

    meta = json.loads((out / "metrics.json").read_text())
    assert set(meta) - METADATA == METRICS
    assert {k: meta[k] for k in METRICS} == expected.metrics()
    assert (meta["scenario"], meta["controller"], meta["plant"], meta["reason"]) == (
        "short", "proposed", "builtin", "",
    )  # fmt: skip
    assert meta == json.loads(json.dumps(expected.to_dict()))  # the result's plain data, as written


def test_run_default_directory_controller_and_plot(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "swing-down", "--controller", "feedforward", "--plot"]) == 0
    out = tmp_path / "out" / "swing-down-feedforward"
    meta = json.loads((out / "metrics.json").read_text())
    assert meta["controller"] == "feedforward" and meta["scenario"] == "swing-down"
    assert meta["final_error_m"] == pytest.approx(
        musculo.simulate("swing-down", "feedforward").metrics()["final_error_m"]
    )
    png = out / "trajectory.png"
    assert png.read_bytes()[:8] == PNG
    image = imread(png)
    assert image.shape[0] > 300 and image.shape[1] > 300 and image.std() > 0.05  # not blank
    assert "wrote" in capsys.readouterr().out


def test_run_without_controller_takes_the_first(tmp_path):
    toml = tmp_path / "ff.toml"
    toml.write_text(SHORT + '[controller]\nkind = "feedforward"\n')
    assert main(["run", str(toml), "--out", str(tmp_path / "o")]) == 0
    assert json.loads((tmp_path / "o" / "metrics.json").read_text())["controller"] == "feedforward"


@pytest.mark.parametrize(
    "text, field",
    [
        ("[controller]\ngian = 3.0\n", "controller.gian"),
        ('[controller]\nkp = "high"\n', "controller.kp"),
        ("[task]\nxd = [1.0, 1.0]\n", "task.xd"),
        ("[controller]\ndelay = 0.3005\n", "controller.delay"),
        ("[sim]\nsubsteps = 0\n", "sim.substeps"),
        ("[task\n", "not valid TOML"),
    ],
)
def test_bad_file_exits_2_with_one_line(tmp_path, capsys, text, field):
    toml = tmp_path / "bad.toml"
    toml.write_text(text)
    out = tmp_path / "never"
    assert main(["run", str(toml), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert field in one_error_line(captured.err)
    assert captured.out == ""
    assert not out.exists()


@pytest.mark.parametrize(
    "args, words",
    [
        (["run", "missing.toml"], "does not exist"),
        (["run", "swing-sideways"], "unknown scenario 'swing-sideways'"),
        (["run", "swing-up", "--model", "arm.xml"], "--plant mujoco"),
        (["export-mjcf", "swing-sideways", "-o", "arm.xml"], "unknown scenario"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(tmp_path, monkeypatch, capsys, args, words):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    assert words in one_error_line(capsys.readouterr().err)


def test_output_path_that_is_a_file(tmp_path, capsys):
    blocker = tmp_path / "taken"
    blocker.write_text("not a directory")
    assert main(["run", "swing-up", "--out", str(blocker)]) == 2
    assert str(blocker) in one_error_line(capsys.readouterr().err)
    assert blocker.read_text() == "not a directory"


@pytest.mark.parametrize(
    "args",
    [[], ["run"], ["run", "swing-up", "--controller", "pid"], ["frobnicate"], ["run", "swing-up", "--bogus"]],
)
def test_usage_errors_exit_2_with_one_line_pointing_to_the_help(capsys, args):
    assert main(args) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "--help)" in line and "usage:" not in line


def test_scenarios_lists_the_registry(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    names = [line for line in out.splitlines() if line and not line.startswith(" ")]
    assert names == ["swing-up", "swing-down", "swing-up-limit", "swing-down-tuned"]
    for name in names:
        s = musculo.REGISTRY[name]()
        block = out.split(name + "\n", 1)[1]
        assert s.description in block
        assert f"x0 = {list(s.task.x0)} m, x_d = {list(s.task.xd)} m" in block
        assert ", ".join(s.controller_kinds) in block


# --------------------------------------------------------------------------
# MuJoCo
# --------------------------------------------------------------------------


def test_mujoco_plant_without_mujoco(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now raises ImportError
    assert main(["run", "swing-up", "--plant", "mujoco", "--out", str(tmp_path / "o")]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line.endswith('mujoco is not installed: pip install "musculo[mujoco]"')


def test_export_mjcf(tmp_path, capsys):
    mjcf = pytest.importorskip("musculo.mujoco.mjcf")
    path = tmp_path / "arm.xml"
    assert main(["export-mjcf", "swing-up", "-o", str(path)]) == 0
    text = path.read_text()
    assert text == mjcf.export_mjcf("swing-up")
    root = ET.fromstring(text)
    assert root.tag == "mujoco"
    assert len(root.findall("./tendon/spatial")) == len(musculo.REGISTRY["swing-up"]().muscles)


def test_run_with_the_mujoco_plant(tmp_path, short_toml):
    pytest.importorskip("mujoco")
    pytest.importorskip("musculo.mujoco.plant")
    out = tmp_path / "mj"
    assert main(["run", str(short_toml), "--plant", "mujoco", "--out", str(out)]) == 0
    meta = json.loads((out / "metrics.json").read_text())
    assert meta["plant"] == "mujoco"
    header, rows = read_csv(out / "trajectory.csv")
    assert header == HEADER and len(rows) == 1001


# --------------------------------------------------------------------------
# the installed entry points, as real processes
# --------------------------------------------------------------------------


def test_python_dash_m_runs(tmp_path):
    out = tmp_path / "sub"
    command = [sys.executable, "-m", "musculo", "run", "swing-up", "--controller", "feedforward"]
    proc = subprocess.run([*command, "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "swing-up / feedforward" in proc.stdout
    header, rows = read_csv(out / "trajectory.csv")
    assert header == HEADER and len(rows) == 10001
    assert json.loads((out / "metrics.json").read_text())["controller"] == "feedforward"


def test_console_script_reports_errors_in_one_line(tmp_path):
    script = shutil.which("musculo")
    command = [script] if script else [sys.executable, "-m", "musculo"]
    bad = tmp_path / "bad.toml"
    bad.write_text("[controller]\ngian = 3.0\n")
    proc = subprocess.run([*command, "run", str(bad)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "controller.gian" in one_error_line(proc.stderr)


# --------------------------------------------------------------------------
# musculo reproduce
# --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def fresh_runs(paper_runs):
    return {key: paper_runs[key] for key in claims.REQUIRED_RUNS}


def expected_runs():
    from musculo.config import PAPER_CONTROLLERS, PAPER_SCENARIOS

    runs = [(s, c) for s in PAPER_SCENARIOS for c in PAPER_CONTROLLERS]
    return runs + [key for key in claims.REQUIRED_RUNS if key not in runs]


def test_reproduce_writes_figures_tables_and_report(reproduction):
    # the session's reproduction (tests/conftest.py), run to the end where killed runs left off
    out, status, stdout, stderr = reproduction[:4]
    assert status == 0
    assert stdout.strip().splitlines()[-1] == str(out / "report.md")
    figures = sorted(p.name for p in out.glob("fig*.png"))
    assert figures == [f"fig{n:02d}.png" for n in range(3, 15)]
    for name in figures:
        assert (out / name).read_bytes()[:8] == PNG
    for name in ("metrics.csv", "metrics.md", "report.md"):
        assert (out / name).stat().st_size > 0
    # progress: one line per run and per figure, each with the elapsed time
    lines = stderr.strip().splitlines()
    assert sum(" run " in line for line in lines) == len(expected_runs())
    assert sum(" figure fig" in line for line in lines) == 12
    assert all(line.startswith("[") and " s] " in line for line in lines)
    # before the first run (which may compile the kernels for tens of seconds), and through the atlas
    assert "compiled kernels" in lines[0] and " run " not in lines[0]
    atlas = [line for line in lines if "] atlas swing-up: " in line]
    assert len(atlas) >= 3 and any(re.search(r"atlas swing-up: (\d+)/\1 runs \(100 %\)", x) for x in atlas)
    # no lock is left beside a finished output (the atlas locks its folder while it runs)
    assert not list(out.rglob("*.lock"))


def test_reproduce_saves_every_run(reproduction, fresh_runs):
    out = reproduction[0]
    for name, kind in expected_runs():
        run = out / "runs" / f"{name}-{kind}"
        header, rows = read_csv(run / "trajectory.csv")
        assert header == HEADER and len(rows) == 10001
        meta = json.loads((run / "metrics.json").read_text())
        assert (meta["scenario"], meta["controller"]) == (name, kind)
        if (name, kind) in fresh_runs:
            assert {k: meta[k] for k in METRICS} == fresh_runs[name, kind].metrics()


def test_reproduce_metrics_tables(reproduction):
    out = reproduction[0]
    header, rows = read_csv(out / "metrics.csv")
    assert header[:2] == ["scenario", "controller"] and set(header[2:]) == METRICS
    assert [tuple(r[:2]) for r in rows] == expected_runs()
    for row in rows:
        meta = json.loads((out / "runs" / f"{row[0]}-{row[1]}" / "metrics.json").read_text())
        for key, cell in zip(header[2:], row[2:], strict=True):
            if meta[key] is None:
                assert cell == ""
            elif isinstance(meta[key], bool):
                assert cell == str(meta[key])
            else:
                assert float(cell) == meta[key]
    md = (out / "metrics.md").read_text().strip().splitlines()
    assert md[0] == "| " + " | ".join(header) + " |"
    assert len(md) == 2 + len(rows)
    assert all(line.count("|") == len(header) + 1 for line in md)


def test_report_tables_name_their_units_and_explain_each_metric(reproduction, report_section):
    from musculo.sim.metrics import METRIC_KEYS

    section = "\n".join(report_section(reproduction[0], "## Metrics"))
    header = next(line for line in section.splitlines() if line.startswith("| scenario |"))
    cells = [c.strip() for c in header.strip("|").split("|")][2:]
    assert len(cells) == len(METRIC_KEYS)
    units = {"_m": "(m)", "_s": "(s)", "_N": "(N)", "_m_s": "(m/s)", "_fraction": "(of "}
    for key, cell in zip(METRIC_KEYS, cells, strict=True):
        suffix = next(
            (u for s, u in sorted(units.items(), key=lambda x: -len(x[0])) if key.endswith(s)), None
        )
        assert suffix is None or suffix in cell, (key, cell)
        assert "_" not in cell, cell  # words, not the CSV's keys
    # what the less obvious columns count
    prose = " ".join(section.split())
    assert "*saturated fraction*: the share of control samples at which the output limit acted" in prose
    assert "*pull clips*: how many (sample, muscle) tensions" in prose


def test_reproduce_report_judges_every_claim(reproduction, fresh_runs, report_section):
    out = reproduction[0]
    report = (out / "report.md").read_text()
    checks = claims.evaluate(fresh_runs)
    assert [c.number for c in checks] == [1, 2, 3, 4, 5, 6, 6]
    rows = [line for line in report.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert len(rows) == len(checks)
    for row, check in zip(rows, checks, strict=True):
        cells = [c.strip() for c in row.strip("|").split("|")]
        # the second test of claim 6 is told apart from the first
        assert cells[0] == (str(check.number) if check.gains == "paper" else f"{check.number} (tuned gains)")
        assert cells[1] == check.statement
        assert cells[2] == ("yes" if check.shown else "**no**")
        assert cells[3] == check.evidence
    paper = [c for c in checks if c.gains == "paper"]
    assert f"shows {sum(c.shown for c in paper)} of the 6 claims with the paper's gains" in report
    assert (
        f"With gains tuned as the paper describes, claim 6 is {'shown' if checks[-1].shown else 'not'}"
        in report
    )
    # every figure is embedded, under the heading of its scenario, in the paper's numbering
    for name, first in (("swing-up", 3), ("swing-down", 7), ("swing-up-limit", 11)):
        section = "\n".join(report_section(reproduction[0], f"## {name} (Fig. {first}-{first + 3})"))
        for n in range(first, first + 4):
            assert f"(fig{n:02d}.png)" in section


# --------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------


def test_figures_show_what_the_results_hold():
    runs = [musculo.simulate("swing-up-limit", kind) for kind in ("proposed", "feedforward")]
    fig = plot_results(runs, kind="position", title="limit")
    assert [ax.get_ylabel() for ax in fig.axes] == ["x (m)", "y (m)"]
    assert fig.axes[-1].get_xlabel() == "time (s)"
    lines = fig.axes[1].get_lines()
    np.testing.assert_array_equal(lines[0].get_ydata(), runs[0].x[:, 1])
    np.testing.assert_array_equal(lines[1].get_ydata(), runs[1].x[:, 1])
    assert lines[2].get_ydata()[0] == 0.4  # x_d marked
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["proposed", "feedforward", "target $x_d$"]
    assert fig.get_suptitle() == "limit"

    fig = plot_results(runs, kind="tension")
    panels = [ax for ax in fig.axes if ax.get_visible() and ax.get_ylabel() != "v"]  # v: its own panel
    assert len(panels) == 6
    for j, ax in enumerate(panels):
        np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), runs[0].alpha[:, j])
        assert any(np.all(line.get_ydata() == 130.0) for line in ax.get_lines())  # alpha_max marked
    assert "swing-up-limit" in fig.get_suptitle()

    fig = plot_results(runs[0], kind="path")
    main_ax = fig.axes[0]
    np.testing.assert_array_equal(main_ax.get_lines()[0].get_xydata(), runs[0].x)
    assert (main_ax.get_xlabel(), main_ax.get_ylabel()) == ("x (m)", "y (m)")
    with pytest.raises(musculo.ParameterError, match="^kind: must be one of"):
        plot_results(runs, kind="phase")


def test_result_plot_writes_the_overview(tmp_path):
    path = tmp_path / "deep" / "overview.png"
    result = musculo.simulate("swing-up")
    fig = result.plot(path=path)
    assert path.read_bytes()[:8] == PNG
    assert len(fig.axes) == 6
    first = [np.asarray(ax.get_lines()[0].get_ydata()) for ax in fig.axes]
    np.testing.assert_array_equal(first[0], result.x[:, 0])  # x(t), then y(t), the speeds, the path
    np.testing.assert_array_equal(first[1], result.x[:, 1])
    np.testing.assert_array_equal(first[2], result.dx[:, 0])
    np.testing.assert_array_equal(first[5], result.alpha[:, 0])  # the tensions, muscle 1 first
    assert Path(path).stat().st_size > 10_000


def test_readme_table_is_the_reproduction(reproduction):
    """The metrics quoted in the README are those the reproduction writes today."""
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    rows = [line for line in readme.splitlines() if line.startswith("| swing-")]
    quoted = {}
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        quoted[cells[0], cells[1].split()[0]] = cells[2:]
    assert sorted(quoted) == sorted(expected_runs())
    out = reproduction[0]
    for (name, kind), cells in quoted.items():
        m = json.loads((out / "runs" / f"{name}-{kind}" / "metrics.json").read_text())

        def s(value):
            return "never" if value is None else f"{value:.2f}"

        moving = m["at_rest"] is False  # marked, and no settling to an end it never reached
        assert cells == [
            f"{1e3 * m['final_error_m']:.1f}" + (" (moving)" if moving else ""), s(m["settling_time_s"]),
            "not at rest" if moving else s(m["settling_time_own_s"]),
            f"{1e3 * m['overshoot_m']:.1f}", f"{m['peak_force_N']:.1f}", f"{m['mean_force_N']:.1f}",
            f"{1e3 * m['end_speed_m_s']:.1f}",
        ], f"README table, {name} / {kind}: update it from reproduction/metrics.md"  # fmt: skip


def test_reproduce_writes_the_swing_up_atlas(reproduction):
    import pyarrow.parquet as pq

    from musculo.paper.atlas_section import ATLAS

    out = reproduction[0]
    assert (out / "atlas-swing-up.png").read_bytes()[:8] == PNG
    rows = pq.read_table(out / "atlas-swing-up" / "runs.parquet").to_pylist()
    assert len(rows) == len(ATLAS["error_rates"]) * ATLAS["samples"] * 2
    assert all(r["success"] for r in rows if r["error_rate"] == 0.0 and r["controller"] == "proposed")
    report = (out / "report.md").read_text()
    assert "## Beyond the paper: permissible estimation errors (atlas)" in report
    assert "![success rate against estimation error, swing-up](atlas-swing-up.png)" in report


def test_readme_quotes_the_reproduction_atlas(reproduction, report_section):
    """The README's atlas table is the one the reproduction's report writes today."""
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    section = report_section(reproduction[0], "## Beyond the paper: permissible estimation errors (atlas)")
    table = [line for line in section if line.startswith("| proposed (") or line.startswith("| feedf")]
    assert len(table) == 2
    for line in table:
        assert line in readme.splitlines(), f"README atlas table: update it from report.md: {line}"


def test_reproduce_writes_the_delay_and_stability_section(reproduction):
    """Each paper scenario's verdict and margin (stability.csv, report), its chart, the basin sentence."""
    from musculo.analysis.stability import stability
    from musculo.config import PAPER_SCENARIOS
    from musculo.paper.stability_section import BASIN, basin_runs

    out = reproduction[0]
    report = (out / "report.md").read_text()
    assert "## Delay and stability" in report
    header, rows = read_csv(out / "stability.csv")
    assert header[:3] == ["scenario", "delay_s", "stable"] and [r[0] for r in rows] == list(PAPER_SCENARIOS)
    for name, row in zip(PAPER_SCENARIOS, rows, strict=True):
        assert (out / f"stability-{name}.png").read_bytes()[:8] == PNG
        r = stability(name, "proposed", margin=True, max_delay=30.0)
        cells = dict(zip(header, row, strict=True))
        assert float(cells["decay_time_s"]) == pytest.approx(r.decay_time_s, rel=1e-9)
        assert int(cells["margin_samples"]) == r.margin.margin_samples
        assert f"| {name} | {r.spectral_radius:.7f} | {r.decay_time_s:.2f} s |" in report
    margin = float(dict(zip(header, rows[PAPER_SCENARIOS.index(BASIN["scenario"])], strict=True))["margin_s"])
    runs = basin_runs(margin)
    came = [t for t, ok in runs if ok]
    assert came and f"at every delay tried up to {max(came):.2f} s" in report
