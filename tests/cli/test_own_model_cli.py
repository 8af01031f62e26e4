"""``musculo run --plant mujoco --model FILE`` on a model of one's own: what it says, and its refusals."""

import sys
from pathlib import Path

import pytest

pytest.importorskip("mujoco")

from musculo.cli import main  # noqa: E402

sys.path.insert(0, str(Path(__file__).parents[1] / "mujoco"))
from models import UPRIGHT_YZ, wrapping_arm_xml  # noqa: E402

TASK = "[task]\ntheta0 = [0.3, 0.9]\ntheta_d = [1.0, 1.2]\nduration = 0.3\n[controller]\ndelay = 0.1\n"


@pytest.fixture
def files(tmp_path):
    model = tmp_path / "arm.xml"
    model.write_text(
        wrapping_arm_xml(frame=("0.1 0.2 1.0", UPRIGHT_YZ), tilt=6.5, ranges=((-1.0, 2.5), (0.0, 2.3)))
    )
    toml = tmp_path / "s.toml"
    toml.write_text('base = "swing-up"\n' + TASK)
    return model, toml


def test_a_run_on_a_model_says_what_it_did_and_what_the_field_does(files, tmp_path, capsys):
    model, toml = files
    out = tmp_path / "run"
    assert main(["run", str(toml), "--plant", "mujoco", "--model", str(model), "--out", str(out)]) == 0
    captured = capsys.readouterr()
    notes = [line for line in captured.err.splitlines() if line.startswith("musculo: note: ")]
    warned = [line for line in captured.err.splitlines() if line.startswith("musculo: warning: ")]
    assert len(notes) + len(warned) == len(captured.err.splitlines())
    said = " ".join(notes)
    for needle in (
        "6.5 deg off the shoulder axis",
        "task frame: origin at the shoulder joint [0.1, 0.2, 1.0]",
        "integrator EULER are replaced",
        "the controller believes the model's own masses",
    ):
        assert needle in said, needle
    assert len(warned) == 1 and "feed-forward's field is not stable at x_d" in warned[0]
    assert f"on {model}" in captured.out and "joint stiffness eigenvalues" in captured.out
    assert (out / "trajectory.csv").is_file()


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--end-offset", "0.25,0,0"], "--end-offset: does nothing without --model"),
        (["--axis-tolerance", "5"], "--axis-tolerance: does nothing without --model"),
        (["--model-options"], "--model-options: does nothing without --model"),
        (["--model", "MODEL"], "--model: does nothing without --plant mujoco"),
        (["--plant", "mujoco", "--model", "MODEL", "--end-offset", "a,b,c"], "--end-offset: expected X,Y,Z"),
        (["--plant", "mujoco", "--model", "MODEL", "--end-site", "tip", "--end-offset", "0.2,0,0"],
         "give --end-site or --end-offset, not both"),
        (["--plant", "mujoco", "--model", "MODEL", "--axis-tolerance", "5"], "6.5 deg apart; musculo drives"),
        (["--plant", "mujoco", "--model", "MODEL", "--end-site", "s1"], "does not turn with the elbow"),
    ],
)  # fmt: skip
def test_refusals_are_one_line_and_write_nothing(files, tmp_path, capsys, args, needle):
    model, toml = files
    out = tmp_path / "never"
    args = [str(model) if a == "MODEL" else a for a in args]
    assert main(["run", str(toml), "--out", str(out), *args]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if not line.startswith("musculo: note: ")]
    assert len(err) == 1 and err[0].startswith("musculo: error: ") and needle in err[0], err
    assert not out.exists()


def test_a_start_outside_the_joint_ranges_names_the_joint(files, tmp_path, capsys):
    model, toml = files
    toml.write_text(toml.read_text().replace("theta0 = [0.3, 0.9]", "theta0 = [0.3, 2.4]"))
    out = tmp_path / "never"
    assert main(["run", str(toml), "--plant", "mujoco", "--model", str(model), "--out", str(out)]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(err) == 1 and "task.theta0" in err[0] and "joint 'elbow' (range [0, 2.3] rad)" in err[0]
    assert not out.exists()
