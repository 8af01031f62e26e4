"""The animation writes the frames it promises and refuses what it cannot write."""

import numpy as np
import pytest
from PIL import Image

import musculo
from musculo.cli import main
from musculo.figures.animation import animate


@pytest.fixture(scope="module")
def runs():
    sc = musculo.load_scenario("swing-up").with_overrides({"task.duration": 1.0}, "proposed")
    return [musculo.simulate(sc, "proposed"), musculo.simulate(sc, "feedforward")]


def test_gif_has_one_frame_per_step_and_the_arm_moves(runs, tmp_path):
    seen = []
    path = animate(runs, tmp_path / "a.gif", fps=5, speed=1.0, progress=lambda d, n: seen.append((d, n)))
    im = Image.open(path)
    assert im.n_frames == 6  # t = 0, 0.2, ..., 1.0 s
    assert seen[-1] == (6, 6)
    im.seek(0)
    first = np.asarray(im.convert("RGB"), dtype=int)
    im.seek(5)
    last = np.asarray(im.convert("RGB"), dtype=int)
    assert first.shape[1] > first.shape[0]  # two panels side by side
    assert np.mean(np.any(first != last, axis=-1)) > 0.002  # the arms are elsewhere


@pytest.mark.parametrize(
    "kwargs, field",
    [({"fps": 0}, "fps"), ({"speed": -1.0}, "speed"), ({"path": "a.png"}, "path")],
)
def test_bad_animation_arguments_name_the_field(runs, tmp_path, kwargs, field):
    path = tmp_path / kwargs.pop("path", "a.gif")
    with pytest.raises(musculo.ParameterError, match=field):
        animate(runs, path, **kwargs)


def test_cli_animate(tmp_path, capsys):
    toml = tmp_path / "short.toml"
    toml.write_text('base = "swing-down"\n[task]\nduration = 0.5\n')
    out = tmp_path / "sd.gif"
    assert main(["animate", str(toml), "-o", str(out), "--fps", "4", "--controller", "proposed"]) == 0
    assert Image.open(out).n_frames == 3
    assert main(["animate", str(toml), "-o", str(tmp_path / "x.txt")]) == 2
    assert "path" in capsys.readouterr().err
