"""The notes and warnings of a batch's preparation: each said once, with the count of runs it
concerns and its varying numbers as their range; none for a batch refused; per run off the main thread."""

import threading
import warnings

import pytest

import musculo
from musculo.errors import SetupNote, SetupWarning
from musculo.sim.batch import grouped_notes, prepare_runs

#: Tension limits below the 26.84 N that holding the swing-up's target needs: one warning per run.
LOW = [{"controller.alpha_max": a, "task.duration": 0.5} for a in (20.0, 22.5, 25.0)]


def said(call) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        call()
    return [str(w.message) for w in caught if issubclass(w.category, musculo.MusculoWarning)]


def test_a_warning_of_every_run_is_said_once_with_its_range_and_count():
    one = said(lambda: prepare_runs("swing-up", LOW[:1]))
    assert len(one) == 1 and one[0].startswith("controller.alpha_max: 20 N is below the 26.84 N")
    assert "runs)" not in one[0]
    lines = said(lambda: prepare_runs("swing-up", LOW))
    assert lines == [one[0].replace("20 N", "20 to 25 N") + " (3 of 3 runs)"]


def test_the_callers_filters_decide_as_for_the_runs_own_warnings():
    """A filter by category or by module ignores the grouped warning as it did each run's."""
    rules = ({"category": musculo.SetupWarning}, {"module": "musculo"}, {"message": "controller.alpha_max"})
    for rule in rules:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            warnings.filterwarnings("ignore", **rule)
            prepare_runs("swing-up", LOW)
        assert caught == [], rule


def test_a_batch_refused_says_only_its_error():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(musculo.ScenarioError) as err:
            prepare_runs("swing-up", [*LOW, {"controller.delay": -0.1}])
    assert err.value.field == "overrides[3].controller.delay"
    assert caught == []


def test_off_the_main_thread_each_run_says_its_own_warning():
    """The warning filters are the process's: another thread leaves them alone."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        worker = threading.Thread(target=prepare_runs, args=("swing-up", LOW))
        worker.start()
        worker.join()
    lines = [str(w.message) for w in caught]
    assert len(lines) == 3 and not any("runs)" in t for t in lines)


def test_grouping_keeps_kinds_fields_and_words_apart():
    a = SetupNote("timestep 0.002 s replaced by 0.001 s and RK4", field="model 'a.xml'")
    b = SetupWarning("timestep 0.002 s replaced by 0.001 s and RK4", field="model 'a.xml'")
    c = SetupNote("masses [1.3, 0.9] kg", field="estimate")
    d = SetupNote("masses [1.5, 0.9] kg", field="estimate")
    e = SetupNote("masses [1.5, 0.9] kg", field="estimate.mass")
    out = grouped_notes([[a, b, c, c], [a, d], [e]])
    assert [(type(n), n.field, n.problem) for n in out] == [
        (SetupNote, "model 'a.xml'", "timestep 0.002 s replaced by 0.001 s and RK4 (2 of 3 runs)"),
        (SetupWarning, "model 'a.xml'", "timestep 0.002 s replaced by 0.001 s and RK4 (1 of 3 runs)"),
        (SetupNote, "estimate", "masses [1.3 to 1.5, 0.9] kg (2 of 3 runs)"),
        (SetupNote, "estimate.mass", "masses [1.5, 0.9] kg (1 of 3 runs)"),
    ]
