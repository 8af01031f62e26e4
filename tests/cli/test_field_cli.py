"""``musculo field``: the files it writes and the input it refuses."""

import contextlib
import csv
import io
import json

import numpy as np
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


def test_field_writes_the_equilibrium_the_map_the_gamma_map_and_the_basin(tmp_path):
    out = tmp_path / "f"
    status, stdout, stderr = run(
        ["field", "swing-up", "--grid", "5", "--out", str(out), "--gamma-range", "50,300", "--basin",
         "--basin-grid", "2", "--basin-duration", "2"]
    )  # fmt: skip
    assert status == 0, stderr
    eq = json.loads((out / "equilibrium.json").read_text())
    assert {"theta_e", "x_e", "error_m", "stiffness_eigs", "stable"} <= set(eq)
    ref = musculo.equilibrium("swing-up", "feedforward")
    assert eq["error_m"] == ref.error_m and eq["stable"] is True
    np.testing.assert_array_equal(eq["stiffness_eigs"], ref.stiffness_eigs)
    with open(out / "field.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:6] == ["xd_x", "xd_y", "error_m", "eig_min", "eig_max", "stable"]
    assert len(rows) > 5
    assert (out / "gamma.csv").read_text().startswith("xd_x,xd_y,gamma_min_N\n")
    basin = (out / "basin.csv").read_text().splitlines()
    assert basin[0] == "theta1_rad,theta2_rad,final_distance_m,at_rest,diverged" and len(basin) == 5
    for name in ("field.png", "gamma.png", "basin.png"):
        assert (out / name).read_bytes()[:8] == PNG
    assert "stable" in stdout and f"wrote {out}" in stdout


def test_field_with_the_proposed_controller_maps_its_feedforward_part(tmp_path):
    status, stdout, _ = run(
        ["field", "swing-down", "--controller", "proposed", "--grid", "3", "--out", str(tmp_path)]
    )
    assert status == 0
    eq = json.loads((tmp_path / "equilibrium.json").read_text())
    assert eq["controller"] == "proposed" and eq["gamma"] == 110.0
    assert "feed-forward part of proposed" in stdout


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--grid", "1"], "--grid: must be a whole number >= 2"),
        (["--controller", "feedback"], "controller: the 'feedback' controller has no feed-forward"),
        (["--gamma-range", "50"], "--gamma-range: expected LO,HI"),
        (["--gamma-range", "300,50"], "--gamma-range: must be two numbers 0 <= lo < hi"),
        (["--basin", "--basin-grid", "1"], "--basin-grid: must be a whole number >= 2"),
    ],
)
def test_bad_input_gives_one_line_and_status_2(tmp_path, args, needle):
    status, _, stderr = run(["field", "swing-up", "--grid", "3", "--out", str(tmp_path), *args])
    assert status == 2
    assert needle in one_error_line(stderr)


def test_a_target_outside_the_annulus_gives_one_line_and_status_2(tmp_path):
    toml = tmp_path / "far.toml"
    toml.write_text('base = "swing-up"\n[task]\nxd = [0.0, 0.6]\n')
    status, _, stderr = run(["field", str(toml), "--out", str(tmp_path / "o")])
    assert status == 2
    assert "task.xd" in one_error_line(stderr) and "reaches only" in stderr
