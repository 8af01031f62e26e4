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
    capsys.readouterr()
    assert main(["animate", str(toml), "-o", str(tmp_path / "x.txt")]) == 2
    assert "--out: animate writes .gif or .mp4 files" in capsys.readouterr().err


@pytest.fixture
def drawn(monkeypatch):
    """Records every full figure draw and the data of the moving path and camera arm."""
    from matplotlib.figure import Figure

    log = {"full": 0, "path": [], "camera": []}
    draw, draw_artist = Figure.draw, Figure.draw_artist

    def counting_draw(self, renderer):
        log["full"] += 1
        return draw(self, renderer)

    def recording_draw_artist(self, a):
        if a.get_gid() in ("path", "camera"):
            log[a.get_gid()].append(np.column_stack(a.get_data()).copy())
        return draw_artist(self, a)

    monkeypatch.setattr(Figure, "draw", counting_draw)
    monkeypatch.setattr(Figure, "draw_artist", recording_draw_artist)
    return log


def test_frames_are_drawn_without_a_full_redraw_each(runs, tmp_path, drawn):
    path = animate(runs, tmp_path / "a.gif", fps=10, speed=1.0)
    assert Image.open(path).n_frames == 11
    assert drawn["full"] == 1  # the layout and the still parts, once


def test_path_goes_through_every_sample_at_speed_2(runs, tmp_path, drawn):
    animate(runs[:1], tmp_path / "a.gif", fps=2, speed=2.0)  # frames at t = 0, 1 s only
    last = drawn["path"][-1]
    np.testing.assert_array_equal(last, runs[0].x)  # not the two frame samples: no kinks


def test_faded_arm_is_the_delayed_camera_sample(runs, tmp_path, drawn):
    r = runs[0]
    animate(runs, tmp_path / "a.gif", fps=5, speed=1.0)
    lag = r.controller.delay_samples(r.scenario.sim.control_period)
    assert lag == 300
    camera = drawn["camera"]  # the proposed controller's only: feed-forward alone sees nothing
    assert len(camera) == 6
    for frame, arm in enumerate(camera):
        i = np.searchsorted(r.t, 0.2 * frame - 1e-12)
        np.testing.assert_allclose(arm[-1], r.x[max(i - lag, 0)], atol=1e-12)
    # before t = T the camera still shows the arm at rest at x0
    np.testing.assert_allclose(camera[1][-1], r.scenario.task.x0, atol=1e-9)
    assert np.linalg.norm(camera[-1][-1] - r.x[-1]) > 0.01  # it lags behind the arm


@pytest.mark.parametrize("where", ["file", "folder"])
def test_output_path_is_checked_before_rendering(runs, tmp_path, monkeypatch, where):
    from musculo.figures import animation

    def no_render(*args, **kwargs):
        raise AssertionError("rendered before checking the output path")

    monkeypatch.setattr(animation, "_render", no_render)
    (tmp_path / "plain").write_text("x")
    (tmp_path / "d.gif").mkdir()
    bad = tmp_path / "plain" / "a.gif" if where == "file" else tmp_path / "d.gif"
    with pytest.raises(musculo.ParameterError, match="path"):
        animate(runs, bad)


def test_cli_animate_checks_the_folder_before_simulating(tmp_path, monkeypatch, capsys):
    import musculo.run

    def no_simulation(*args, **kwargs):
        raise AssertionError("simulated before checking the output path")

    monkeypatch.setattr(musculo.run, "simulate", no_simulation)
    assert main(["animate", "swing-up", "-o", str(tmp_path / "missing" / "a.gif")]) == 2
    err = capsys.readouterr().err
    assert "missing" in err and "does not exist" in err


def test_animation_leaves_no_temporary(runs, tmp_path):
    animate(runs, tmp_path / "a.gif", fps=2)
    assert [p.name for p in tmp_path.iterdir()] == ["a.gif"]


def test_arms_are_drawn_in_colours_apart_from_the_tension_map(tmp_path, monkeypatch):
    """Blue, green and cyan arms against a tension map of yellows, oranges, reds and purples."""
    from matplotlib import colormaps
    from matplotlib.colors import to_rgb
    from matplotlib.figure import Figure

    from musculo.figures.animation import ARM_COLOURS, TENSION_MAP

    sc = musculo.load_scenario("swing-up").with_overrides({"task.duration": 0.4})
    runs = [musculo.simulate(sc, kind) for kind in ("proposed", "feedforward", "feedback")]
    seen = {}
    draw_artist = Figure.draw_artist

    def recording(self, a):
        if a.get_gid() in ("arm", "camera"):
            seen.setdefault(a.get_gid(), set()).add(to_rgb(a.get_color()))
        return draw_artist(self, a)

    monkeypatch.setattr(Figure, "draw_artist", recording)
    animate(runs, tmp_path / "a.gif", fps=2)
    assert seen["arm"] == {to_rgb(ARM_COLOURS[k]) for k in ("proposed", "feedforward", "feedback")}
    tension = colormaps[TENSION_MAP](np.linspace(0.0, 1.0, 256))[:, :3]
    for colour in seen["arm"] | seen["camera"]:
        assert np.min(np.linalg.norm(tension - np.array(colour), axis=1)) > 0.35, colour
