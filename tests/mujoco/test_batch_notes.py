"""A batch on a user's MuJoCo model says each of its runs' set-up notes once, with the count of runs
it concerns, its varying numbers as their range and rounded; a single run says its notes as before."""

import sys
import warnings
from pathlib import Path

import pytest

mujoco = pytest.importorskip("mujoco")

import musculo  # noqa: E402
from musculo import Plant  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from models import wrapping_arm_xml  # noqa: E402

#: A short swing-up the wrapping arm reaches (its task frame is its own plane).
TASK = {"task.x0": [0.25, -0.2], "task.xd": [0.1, 0.35], "task.duration": 0.4, "controller.delay": 0.1}
#: Estimated masses as a grid computes them: 1.3 + 0.1 * i is 1.4000000000000001 for i = 1.
MASSES = [{"estimate.mass": [1.3 + 0.1 * i, 0.9]} for i in range(5)]


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    path = tmp_path_factory.mktemp("notes") / "arm.xml"
    path.write_text(wrapping_arm_xml(muscles=True))
    return str(path)


def said(call) -> list[warnings.WarningMessage]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        call()
    return [w for w in caught if issubclass(w.category, musculo.MusculoWarning)]


def test_a_batch_says_each_note_once_with_the_runs_it_concerns(model):
    sc = musculo.load_scenario("swing-up").with_overrides(TASK)
    plant = Plant.mujoco(model, end_site="tip")
    notes = said(lambda: musculo.simulate_many(sc, MASSES, plant=plant, workers=1))
    texts = [str(w.message) for w in notes]
    # one line per note, not one per run and note; each for all five runs
    keys = [(w.category, w.message.field) for w in notes]
    assert len(keys) == len(set(keys)) >= 2, texts
    assert all(t.endswith("(5 of 5 runs)") for t in texts), texts
    assert sum("timestep" in t for t in texts) == 1
    # the masses that vary, as their range, rounded; the one that does not, as it is
    believed = [t for t in texts if t.startswith("estimate: the controller believes")]
    assert len(believed) == 1 and "masses [1.3 to 1.7, 0.9] kg" in believed[0], believed
    assert "1.4000000000000001" not in " ".join(texts)


def test_notes_of_some_runs_only_say_how_many(model):
    """Two runs believe the model's own masses, one the same masses written: two notes, each with its
    count; the notes the three share, once for all three."""
    sc = musculo.load_scenario("swing-up").with_overrides(TASK)
    plant = Plant.mujoco(model, end_site="tip")
    overrides = [{}, {"estimate.mass": [1.4, 1.1]}, {}]
    each = [
        [str(w.message) for w in said(lambda o=o: musculo.simulate(sc.with_overrides(o), plant=plant))]
        for o in overrides
    ]
    grouped = [str(w.message) for w in said(lambda: musculo.simulate_many(sc, overrides, plant=plant))]
    distinct = list(dict.fromkeys(t for texts in each for t in texts))
    assert len(distinct) == len(each[0]) + 1  # the written masses' note is the one more
    assert grouped == [f"{t} ({sum(t in texts for texts in each)} of 3 runs)" for t in distinct]
    assert sum("(2 of 3 runs)" in t for t in grouped) == 1


def test_a_single_run_says_its_notes_once_as_before(model):
    sc = musculo.load_scenario("swing-up").with_overrides({**TASK, **MASSES[1]})
    plant = Plant.mujoco(model, end_site="tip")
    one = [str(w.message) for w in said(lambda: musculo.simulate(sc, "proposed", plant=plant))]
    batch = [str(w.message) for w in said(lambda: musculo.simulate_many(sc, [{}], plant=plant))]
    assert batch == one
    assert len(one) == len(set(one)) >= 2 and not any("runs)" in t for t in one)
    assert any("masses [1.4, 0.9] kg" in t for t in one), one
