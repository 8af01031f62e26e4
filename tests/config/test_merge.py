"""``base = "NAME"``: a file changes only what it names, and errors show what the user typed."""

import dataclasses
import re
from pathlib import Path

import pytest

import musculo
from musculo import MusculoError, Scenario
from musculo.cli import main
from musculo.config import REGISTRY, ControllerConfig

ROOT = Path(__file__).resolve().parents[2]


def load(tmp_path, text: str) -> Scenario:
    path = tmp_path / "b.toml"
    path.write_text(text)
    return musculo.load_scenario(path)


def test_a_controller_table_merges_into_its_kind_and_keeps_the_others(tmp_path):
    """It replaced the base's other controllers: ``--controller feedforward`` then failed."""
    base = musculo.load_scenario("swing-up")
    sc = load(tmp_path, 'base = "swing-up"\n[controller]\ngamma = 130.0\n')
    assert sc.controller_kinds == base.controller_kinds
    assert sc.controller("proposed") == dataclasses.replace(base.controller("proposed"), gamma=130.0)
    for kind in ("feedforward", "feedback"):
        assert sc.controller(kind) == base.controller(kind)
    # a kind named: that controller, merged, becomes the file's default; the others stay, in order
    sc = load(tmp_path, 'base = "swing-up"\n[controller]\nkind = "feedforward"\nkp = [3.0, 3.0]\n')
    assert sc.controller_kinds == ("feedforward", "proposed", "feedback")
    assert sc.controller() == dataclasses.replace(base.controller("feedforward"), kp=(3.0, 3.0))
    assert sc.controller("proposed") == base.controller("proposed")


def test_controllers_tables_merge_kind_by_kind(tmp_path, monkeypatch):
    base = musculo.load_scenario("swing-down")
    sc = load(tmp_path, 'base = "swing-down"\n[controllers.feedforward]\ngamma = 200.0\n')
    assert sc.controller_kinds == base.controller_kinds  # the base's first stays the default
    assert sc.controller("feedforward") == dataclasses.replace(base.controller("feedforward"), gamma=200.0)
    assert sc.controller("proposed") == base.controller("proposed")
    # a kind the base lacks is added after the base's own
    only = Scenario(name="only-proposed", controllers=(ControllerConfig(gamma=140.0),))
    monkeypatch.setitem(REGISTRY, "only-proposed", lambda: only)
    sc = load(tmp_path, 'base = "only-proposed"\n[controllers.feedback]\nkp = [2.0, 2.0]\n')
    assert sc.controller_kinds == ("proposed", "feedback")
    assert sc.controller("proposed").gamma == 140.0
    assert sc.controller("feedback") == ControllerConfig(kind="feedback", kp=(2.0, 2.0))


def test_an_array_of_controller_tables_is_refused_with_what_to_write(tmp_path):
    """There are no [[controllers]] lists: several controllers are [controllers.KIND] tables."""
    with pytest.raises(MusculoError) as err:
        load(tmp_path, 'base = "swing-up"\n[[controllers]]\nkind = "proposed"\ngamma = 130.0\n')
    assert err.value.field == "[controllers]" and "[controllers.KIND]" in err.value.problem


def test_the_shipped_hill_example_keeps_every_controller_of_its_base():
    """examples/swing-up-hill.toml failed under the field's and the atlas's default controllers."""
    base = musculo.load_scenario("swing-up")
    sc = musculo.load_scenario(ROOT / "examples" / "swing-up-hill.toml")
    assert sc.controller_kinds == base.controller_kinds
    assert sc.controller("proposed") == dataclasses.replace(base.controller("proposed"), activation="inverse")
    assert sc.controller("feedforward") == base.controller("feedforward")
    short = sc.with_overrides({"task.duration": 0.5}, controller="feedforward")
    r = musculo.simulate(short, "feedforward")
    assert r.act is not None and not r.diverged


def test_run_with_another_controller_of_the_base(tmp_path, capsys):
    path = tmp_path / "b.toml"
    path.write_text('base = "swing-up"\n[task]\nduration = 0.5\n[controller]\ngamma = 130.0\n')
    assert main(["run", str(path), "--controller", "feedforward", "--out", str(tmp_path / "ff")]) == 0
    assert (tmp_path / "ff" / "metrics.json").exists()
    capsys.readouterr()


@pytest.mark.parametrize(
    "make, shown",
    [
        (
            lambda: ControllerConfig(kind="fast"),
            'must be "proposed", "feedforward" or "feedback", got "fast"',
        ),
        (lambda: ControllerConfig(saturation="cut"), 'must be "scale", "clip" or "none", got "cut"'),
        (
            lambda: musculo.Muscle("m", "hand", (0.0, 0.1), "link1", (0.1, 0.0)),
            'must be "world", "link1" or "link2", got "hand"',
        ),
        (lambda: Scenario(controllers=(ControllerConfig(),) * 2), 'got ["proposed", "proposed"]'),
        (lambda: musculo.load_scenario("swing-up").controller("fast"), "known kinds: proposed, feedforward"),
        (
            lambda: Scenario(name="one", controllers=(ControllerConfig(),)).controller("feedback"),
            "it defines proposed",
        ),
        (lambda: musculo.HillMuscles(force=(500.0, "x")), 'got [500.0, "x"]'),
    ],
)
def test_errors_show_what_the_user_typed_not_python_tuples(make, shown):
    with pytest.raises(MusculoError) as err:
        make()
    message = str(err.value)
    assert shown in message
    assert not re.search(r"\('|\(\d", message), message  # no Python tuple
