"""The second process of a cold reproduction (musculo.paper._warm): what it runs, and that it ends."""

import io
import os
import signal
import subprocess
import sys
import time

import pytest

from musculo.paper import _warm


@pytest.fixture
def steps(monkeypatch):
    done = []

    def step(name):
        def run():
            done.append(name)
            if name == "field":
                raise RuntimeError("a failed step is the process's own")

        return run

    monkeypatch.setattr(_warm, "STEPS", {name: step(name) for name in (*_warm.BEFORE, *_warm.AFTER)})
    # main() runs in this process here: the kernel must not be told to kill it with its parent
    monkeypatch.setattr(_warm, "_killed_with_parent", lambda: None)
    return done


def test_the_steps_that_call_the_loop_wait_until_it_is_compiled(monkeypatch, steps):
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))  # the reproduction ended first
    assert _warm.main() == 0
    assert steps == list(_warm.BEFORE)
    steps.clear()
    monkeypatch.setattr(sys, "stdin", io.StringIO("ready\n"))
    assert _warm.main() == 0
    assert steps == [*_warm.BEFORE, *_warm.AFTER]


def test_a_process_whose_parent_is_gone_before_it_starts_runs_nothing(monkeypatch, steps):
    """The reproduction passes its own id: a second process that starts after it was killed ends at once
    (it took the parent it was given to, init, for its own and ran every step)."""
    monkeypatch.setattr(sys, "stdin", io.StringIO("ready\n"))
    assert _warm.main(os.getppid()) == 0 and steps == [*_warm.BEFORE, *_warm.AFTER]
    steps.clear()
    assert _warm.main(os.getpid()) == 0 and steps == []  # any id but its parent's: that one is gone


def test_a_warm_cache_needs_no_second_process():
    import musculo
    from musculo.analysis.field import field_map

    hill = musculo.load_scenario("swing-up").with_overrides({"muscles.hill": {}, "task.duration": 0.5})
    musculo.simulate(hill, "proposed")  # the Hill-type muscles' loop, now cached
    field_map("swing-up", "feedforward", grid=3)  # the field's equilibria
    assert _warm.cached()
    with _warm.Warmer() as warmer:
        assert warmer._process is None
        warmer.loop_ready()


def test_the_second_process_ends_with_the_reproduction(monkeypatch):
    monkeypatch.setattr(_warm, "cached", lambda: False)
    with _warm.Warmer() as warmer:
        process = warmer._process
        assert process is not None and process.poll() is None
        warmer.loop_ready()
        warmer.loop_ready()  # a second time: nothing
    assert process.poll() is not None


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, ended but not yet reaped by whoever adopted it, does not)."""
    if os.path.isdir("/proc"):
        try:
            with open(f"/proc/{pid}/stat") as f:
                return f.read().rsplit(")", 1)[1].split()[0] != "Z"
        except FileNotFoundError:
            return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_a_killed_reproduction_leaves_no_second_process(tmp_path):
    # a parent that starts the second process, says its pid and waits to be killed
    parent = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\n"
            "from musculo.paper import _warm\n"
            "_warm.cached = lambda: False\n"
            "w = _warm.Warmer().__enter__()\n"
            "print(w._process.pid, flush=True)\n"
            "time.sleep(600)\n",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    child = int(parent.stdout.readline())
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    for _ in range(600):  # the child checks for its parent every 0.2 s
        if not _alive(child):
            break
        time.sleep(0.1)
    else:
        os.kill(child, signal.SIGKILL)
        pytest.fail("the second process outlived its killed parent by a minute")


def test_a_section_waits_only_for_a_step_the_second_process_is_compiling():
    import threading

    warmer = _warm.Warmer()
    warmer.wait_for("field", timeout=60.0)  # not started: at once
    warmer._started.add("hill")
    finished = []

    def finish():
        finished.append(True)
        with warmer._changed:
            warmer._done.add("hill")
            warmer._changed.notify_all()

    timer = threading.Timer(0.2, finish)
    timer.start()
    warmer.wait_for("hill", timeout=60.0)
    assert finished == [True]
    timer.join()


def test_while_the_second_process_compiles_the_field_it_runs_last_and_is_reported_in_place(
    monkeypatch, tmp_path
):
    """The field's kernels are the second process's last step: the reproduction runs the sections it
    has compiled by then first, rather than compile the field itself meanwhile; the report keeps the
    sections' own order. With no second process (a warm cache) they run in that order too."""
    from musculo.paper import reproduce

    ran = []

    def section(name):
        def make(out, results, say):
            ran.append(name)
            return [f"## {name}"]

        return make

    first, field, last = section("first"), section("field"), section("last")
    monkeypatch.setitem(reproduce._WARMED, field, "field")
    reported = {}
    monkeypatch.setattr(reproduce.claims, "evaluate", lambda results: [])
    monkeypatch.setattr(reproduce, "_write_metrics", lambda out, results: None)
    monkeypatch.setattr(
        reproduce, "_report", lambda out, results, checks, figures, extra: reported.setdefault("extra", extra)
    )
    compiling = _warm.Warmer()
    compiling._process = object()  # started (never run here: nothing waits on it)
    assert compiling.running and not _warm.Warmer().running
    for warmer, order in ((compiling, ["first", "last", "field"]), (None, ["first", "field", "last"])):
        ran.clear()
        reported.clear()
        reproduce._reproduce(tmp_path, lambda line: None, [], False, [first, field, last], warmer, False)
        assert ran == order
        assert reported["extra"] == ["", "## first", "", "## field", "", "## last"]
    assert reproduce._in_order(reproduce.SECTIONS, compiling)[-1] is reproduce.field_section
    assert reproduce._in_order(reproduce.SECTIONS, None) == list(reproduce.SECTIONS)
