"""A batch on a MuJoCo model starts each run while it prepares the next: the same rows, the same refusals."""

import sys
import threading
import warnings
from pathlib import Path

import numba
import pytest

mujoco = pytest.importorskip("mujoco")

import musculo  # noqa: E402
from musculo import Plant, ScenarioError  # noqa: E402
from musculo.sim import pipeline  # noqa: E402
from musculo.sim.batch import prepare_runs, run_prepared  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from models import wrapping_arm_xml  # noqa: E402

pytestmark = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="one thread: nothing to overlap")

TASK = {"task.x0": [0.25, -0.2], "task.xd": [0.1, 0.35], "task.duration": 0.3, "controller.delay": 0.05}


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    path = tmp_path_factory.mktemp("pipeline") / "arm.xml"
    path.write_text(wrapping_arm_xml(muscles=True))
    return Plant.mujoco(str(path), end_site="tip")


#: The longest the last run but one waits for the first run to begin, s: a safety, not a
#: measure (it returns as soon as the run begins; without the overlap it would never).
PATIENCE = 120.0


@pytest.fixture
def started(monkeypatch):
    """The indices of the runs prepared, in order; before its last run but one is handed on, the batch
    waits until its first has begun on a thread (``began``), which it does only if runs start while
    preparing."""
    seen = []
    began = threading.Event()
    real = pipeline.prepare_runs
    real_run = pipeline.run_on_plant

    def running(run, metrics):
        began.set()
        return real_run(run, metrics)

    def preparing(scenario, items, *args, ready, **kwargs):
        def noting(i, run):
            if i == len(items) - 2:
                began.wait(PATIENCE)
                seen.append("began" if began.is_set() else "not begun")
            seen.append(i)
            ready(i, run)

        return real(scenario, items, *args, ready=noting, **kwargs)

    monkeypatch.setattr(pipeline, "run_on_plant", running)
    monkeypatch.setattr(pipeline, "prepare_runs", preparing)
    return seen


def items(n):
    return [{"estimate.mass": [1.2 + 0.02 * i, 0.9]} for i in range(n)]


def test_runs_start_while_the_rest_are_prepared_and_give_the_rows_of_preparing_first(arm, started):
    base = musculo.load_scenario("swing-up").with_overrides(TASK)
    overrides = items(8)
    calls = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        got = musculo.simulate_many(
            base, overrides, workers=2, plant=arm, progress=lambda d, n: calls.append(d)
        )
        want = run_prepared(prepare_runs(base, overrides, plant=arm.source), overrides, workers=2)
    assert [dict(r) for r in got] == [dict(r) for r in want]
    # the first run had begun before the last ones were prepared
    assert started == [*range(6), "began", 6, 7]
    assert calls == sorted(set(calls)) and calls[-1] == 8


def test_a_bad_override_after_runs_started_is_refused_alone(arm, started):
    base = musculo.load_scenario("swing-up").with_overrides(TASK)
    overrides = items(6) + [{"controller.delay": 0.0005}]
    calls = []
    before = threading.active_count()
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        with pytest.raises(ScenarioError, match=r"overrides\[6\]\.controller\.delay"):
            musculo.simulate_many(
                base, overrides, workers=2, plant=arm, progress=lambda d, n: calls.append(d)
            )
    assert started == [*range(5), "began", 5]  # runs had begun when the seventh was refused
    assert calls == [] and said == []
    assert threading.active_count() == before
