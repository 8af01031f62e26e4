"""``musculo stability``: the files it writes, its margin and chart, and the input it refuses."""

import contextlib
import csv
import io
import json

import pytest

import musculo
from musculo.cli import main

PNG = b"\x89PNG\r\n\x1a\n"


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(argv)
    return status, out.getvalue(), err.getvalue()


def one_error_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("musculo: error: ") and "Traceback" not in stderr
    return lines[0]


def test_stability_writes_the_verdict_margin_and_chart(tmp_path):
    out = tmp_path / "s"
    status, stdout, stderr = run(
        ["stability", "swing-down", "-o", str(out), "--delay-margin", "--max-delay", "1", "--plot",
         "--chart", "controller.delay=0.2..0.8/3", "--chart", "controller.kp=10..30/2"]
    )  # fmt: skip
    assert status == 0, stderr
    data = json.loads((out / "stability.json").read_text())
    ref = musculo.stability("swing-down", margin=True, max_delay=1.0)
    assert data["stable"] is True and data["decay_time_s"] == ref.decay_time_s
    assert data["margin"]["margin_samples"] == ref.margin.margin_samples
    with open(out / "chart.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:4] == ["controller.delay", "controller.kp", "found", "stable"] and len(rows) == 7
    assert all((r[3] == "True") == (float(r[4]) < 1.0) for r in rows[1:])  # stable: rho < 1
    for name in ("stability.png", "chart.png"):
        assert (out / name).read_bytes()[:8] == PNG
    assert "delay margin 0.565 s" in stdout and f"wrote {out}" in stdout


def test_stability_default_folder_and_an_unstable_controller(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status, stdout, _ = run(["stability", "swing-up", "--controller", "feedback"])
    assert status == 0 and "UNSTABLE" in stdout
    data = json.loads((tmp_path / "out" / "stability-swing-up-feedback" / "stability.json").read_text())
    assert data["stable"] is False and data["decay_time_s"] is None and data["growth_time_s"] > 0


@pytest.mark.parametrize(
    "argv, field",
    [
        (["--chart", "controller.delay=0..1/3"], "--chart: give exactly two axes"),
        (
            ["--chart", "controller.delay=0..1/3", "--chart", "controller.delay=0..1/2"],
            "--chart: both axes override 'controller.delay'",
        ),
        (["--chart", "controller.delay=0..0.6/999", "--chart", "controller.kp=1..2/2"], "--chart"),
        (["--chart", "controller.gian=0..1/2", "--chart", "controller.kp=1..2/2"], "controller.gian"),
        (["--chart", "controller.delay=-1..0/2", "--chart", "controller.kp=1..2/2"], "controller.delay"),
        (["--delay-margin", "--max-delay", "-1"], "--max-delay"),
        (["--delay-margin", "--max-delay", "1e12"], "--max-delay"),
        (["--controller", "nonsense"], "invalid choice"),
        (["--time-limit", "5"], "--time-limit: does nothing without --chart"),
        (["--model", "arm.xml"], "--model: does nothing without --plant mujoco"),
        (
            [
                "--chart",
                "controller.delay=0..0.6/4",
                "--chart",
                "controller.kp=10..30/3",
                "--time-limit",
                "1e-6",
            ],
            "--time-limit: this 4 x 3 chart would take about",
        ),
    ],
)
def test_stability_refuses_in_one_line(tmp_path, argv, field):
    status, stdout, stderr = run(["stability", "swing-down", "-o", str(tmp_path / "x"), *argv])
    assert status == 2
    if field != "invalid choice":
        assert field in one_error_line(stderr)
        assert not (tmp_path / "x").exists()  # refused before anything is computed or written


def test_stability_on_mujoco_gives_the_builtin_verdict_and_chart(tmp_path, monkeypatch):
    """--plant mujoco: the exported arm's verdict, margin and chart, in the plant's default folder."""
    pytest.importorskip("mujoco")
    monkeypatch.chdir(tmp_path)
    status, stdout, stderr = run(
        ["stability", "swing-down", "--plant", "mujoco", "--delay-margin", "--max-delay", "1",
         "--chart", "controller.delay=0.3,0.6", "--chart", "controller.kp=22,30"]
    )  # fmt: skip
    assert status == 0, stderr
    folder = tmp_path / "out" / "stability-swing-down-proposed-mujoco"
    data = json.loads((folder / "stability.json").read_text())
    ref = musculo.stability("swing-down", margin=True, max_delay=1.0)
    assert data["plant"] == "mujoco" and data["model"] == "exported"
    assert abs(data["spectral_radius"] - ref.spectral_radius) < 1e-9
    assert data["margin"]["margin_samples"] == ref.margin.margin_samples
    with open(folder / "chart.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert len(rows) == 5 and [r[3] for r in rows[1:]] == ["True", "False", "True", "False"]
    assert "plant mujoco (exported)" in stdout and "on mujoco (exported)" in stdout
