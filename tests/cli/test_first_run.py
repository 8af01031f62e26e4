"""A first ``musculo run`` on a cold cache goes uncompiled: the same files, and what decides it.

The uncompiled run is the same loop run as plain Python (``NUMBA_DISABLE_JIT=1``); these tests hold
a whole run's files to the compiled run's, byte for byte, and the ledger that says when a loop is
compiled to what it may believe.
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from musculo.cli import first_run, main
from musculo.errors import MusculoError

SHORT = "base = 'swing-up'\nname = 'short'\n[task]\nduration = 1.0\n"
HILL = SHORT + "[muscles.hill]\nforce = 500.0\ntimeconst = [0.01, 0.04]\n"


CASES = ("builtin-ideal", "builtin-hill", "mujoco-hill")


def _argv(name, folder):
    (folder / "sc.toml").write_text(HILL if name.endswith("hill") else SHORT)
    if name.startswith("builtin"):
        return ["run", "sc.toml"]
    assert main(["export-mjcf", str(folder / "sc.toml"), "-o", str(folder / "arm.xml"), "--quiet"]) == 0
    return ["run", "sc.toml", "--plant", "mujoco", "--model", "arm.xml"]


@pytest.fixture(scope="module")
def uncompiled(tmp_path_factory):
    """Each case run uncompiled, in one process (``NUMBA_DISABLE_JIT=1``): {case: (folder, argv)}."""
    import importlib.util

    root = tmp_path_factory.mktemp("first-run")
    names = [n for n in CASES if n.startswith("builtin") or importlib.util.find_spec("mujoco")]
    cases = {}
    for name in names:
        (root / name).mkdir()
        cases[name] = (root / name, _argv(name, root / name))
    code = (
        "import os, sys, json\nfrom musculo.cli import main\n"
        "for folder, argv in json.loads(sys.argv[1]):\n"
        "    os.chdir(folder)\n    assert main([*argv, '-o', 'slow', '--quiet']) == 0\n"
    )
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    todo = json.dumps([(str(folder), argv) for folder, argv in cases.values()])
    done = subprocess.run(
        [sys.executable, "-c", code, todo], env=env, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    return cases


@pytest.mark.parametrize("name", CASES)
def test_an_uncompiled_run_writes_the_files_of_the_compiled_run_to_the_byte(name, uncompiled, monkeypatch):
    """Built-in plant with ideal and Hill-type muscles; a user's MuJoCo model (MuJoCo's C calls by ctypes)."""
    if name not in uncompiled:
        pytest.skip("needs mujoco")
    folder, argv = uncompiled[name]
    monkeypatch.chdir(folder)
    assert main([*argv, "-o", "fast", "--quiet"]) == 0
    for f in ("trajectory.csv", "metrics.json"):
        assert (folder / "slow" / f).read_bytes() == (folder / "fast" / f).read_bytes(), f


def _args(scenario="swing-up", plant="builtin"):
    return argparse.Namespace(scenario=scenario, controller=None, plant=plant, argv_=("run", scenario))


def _ledger(tmp_path, key, **entry):
    context = {
        "digest": first_run.package_digest(),
        "numba_cache_dir": os.environ.get("NUMBA_CACHE_DIR", ""),
        "package": str(first_run.PACKAGE),
    }
    (tmp_path / f"musculo-compiled-{key}.json").write_text(json.dumps({**context, **entry}))


def test_a_cold_short_run_goes_uncompiled_and_starts_a_compile(tmp_path, monkeypatch):
    monkeypatch.delenv(first_run.FIRST_RUN_VARIABLE, raising=False)
    plan = first_run.plan(_args(), numba_loaded=False, folder=tmp_path)
    assert plan == first_run.FirstRun("builtin-ideal", 10_000, True, ("run", "swing-up"))
    assert plan.message().endswith("while a second process compiles it for the next runs")
    # numba loaded already (a run within Python), or switched off by the user: as before
    assert first_run.plan(_args(), numba_loaded=True, folder=tmp_path) is None
    monkeypatch.setenv("NUMBA_DISABLE_JIT", "1")
    assert first_run.plan(_args(), numba_loaded=False, folder=tmp_path) is None


def test_a_long_run_or_an_unreadable_scenario_compiles_as_before(tmp_path, monkeypatch):
    monkeypatch.delenv(first_run.FIRST_RUN_VARIABLE, raising=False)
    (tmp_path / "30s.toml").write_text("base = 'swing-up'\n[task]\nduration = 30.0\n")  # 30,000 steps
    assert first_run.plan(_args(str(tmp_path / "30s.toml")), numba_loaded=False, folder=tmp_path) is not None
    (tmp_path / "long.toml").write_text("base = 'swing-up'\n[task]\nduration = 31.0\n")
    assert first_run.plan(_args(str(tmp_path / "long.toml")), numba_loaded=False, folder=tmp_path) is None
    (tmp_path / "hill.toml").write_text(HILL.replace("duration = 1.0", "duration = 13.0"))
    assert first_run.plan(_args(str(tmp_path / "hill.toml")), numba_loaded=False, folder=tmp_path) is None
    assert first_run.plan(_args("no-such-scenario"), numba_loaded=False, folder=tmp_path) is None


def test_the_ledger_believes_a_compiled_loop_only_for_these_sources_and_this_cache(tmp_path, monkeypatch):
    monkeypatch.delenv(first_run.FIRST_RUN_VARIABLE, raising=False)
    index = tmp_path / "closed_loop.nbi"
    index.write_bytes(b"")
    _ledger(tmp_path, "builtin-ideal", state="compiled", index=str(index))
    assert first_run.entry_state("builtin-ideal", tmp_path) == "compiled"
    assert first_run.plan(_args(), numba_loaded=False, folder=tmp_path) is None
    assert first_run.entry_state("builtin-hill", tmp_path) is None  # another loop
    assert first_run.plan(_args(plant="mujoco"), numba_loaded=False, folder=tmp_path).key == "mujoco-ideal"
    index.unlink()  # the cache was emptied
    assert first_run.entry_state("builtin-ideal", tmp_path) is None
    index.write_bytes(b"")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "elsewhere"))
    assert first_run.entry_state("builtin-ideal", tmp_path) is None
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    entry = tmp_path / "musculo-compiled-builtin-ideal.json"
    written = json.loads(entry.read_text())
    entry.write_text(json.dumps({**written, "digest": "0" * 64}))  # other sources
    assert first_run.entry_state("builtin-ideal", tmp_path) is None
    entry.write_text("{not json")
    assert first_run.entry_state("builtin-ideal", tmp_path) is None


def test_a_loop_being_compiled_is_not_compiled_twice(tmp_path, monkeypatch):
    monkeypatch.delenv(first_run.FIRST_RUN_VARIABLE, raising=False)
    _ledger(tmp_path, "builtin-ideal", state="compiling", pid=os.getpid(), started=time.time())
    plan = first_run.plan(_args(), numba_loaded=False, folder=tmp_path)
    assert plan.compile is False and plan.message().endswith("while another process compiles it")
    late = time.time() + first_run.COMPILE_TIMEOUT_S + 1
    assert first_run.entry_state("builtin-ideal", tmp_path, now=late) is None  # given up on
    gone = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    )
    _ledger(tmp_path, "builtin-ideal", state="compiling", pid=int(gone.stdout), started=time.time())
    assert first_run.plan(_args(), numba_loaded=False, folder=tmp_path).compile is True


def test_the_variable_chooses_and_a_bad_value_names_it(tmp_path, monkeypatch):
    index = tmp_path / "closed_loop.nbi"
    index.write_bytes(b"")
    _ledger(tmp_path, "builtin-ideal", state="compiled", index=str(index))
    monkeypatch.setenv(first_run.FIRST_RUN_VARIABLE, "uncompiled")
    plan = first_run.plan(_args(), numba_loaded=False, folder=tmp_path)
    assert plan is not None and plan.compile is False
    assert plan.message() == (
        "the loop of ideal muscles on the builtin plant is not compiled on this machine yet: this run "
        "goes uncompiled (the same numbers, to the bit) as MUSCULO_FIRST_RUN asks"
    )
    monkeypatch.setenv(first_run.FIRST_RUN_VARIABLE, "compiled")
    index.unlink()
    assert first_run.plan(_args(), numba_loaded=False, folder=tmp_path) is None
    monkeypatch.setenv(first_run.FIRST_RUN_VARIABLE, "fast")
    with pytest.raises(MusculoError) as bad:
        first_run.plan(_args(), numba_loaded=False, folder=tmp_path)
    assert bad.value.field == "MUSCULO_FIRST_RUN" and "auto, compiled, uncompiled" in str(bad.value)


def test_the_second_process_compiles_into_a_folder_it_removes_and_notes_the_loop(tmp_path, monkeypatch):
    """In this process (its numba is loaded, so the run compiles): the ledger says compiled after."""
    monkeypatch.setattr(first_run, "ledger", lambda folder=None: tmp_path / "ledger")
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr("tempfile.tempdir", str(scratch))
    (tmp_path / "sc.toml").write_text(SHORT)
    assert first_run.compile_main(["builtin-ideal", "run", str(tmp_path / "sc.toml"), "-o", "anywhere"]) == 0
    assert list(scratch.iterdir()) == [] and not Path("anywhere").exists()
    assert first_run.entry_state("builtin-ideal") == "compiled"
    # a run that fails leaves no entry saying it is compiling
    assert first_run.compile_main(["builtin-hill", "run", str(tmp_path / "missing.toml")]) == 2
    assert first_run.entry_state("builtin-hill") is None
    assert not (tmp_path / "ledger" / "musculo-compiled-builtin-hill.json").exists()


def test_parsing_the_command_line_loads_no_numba():
    """The run decides how to run before anything compiled is imported."""
    code = (
        "import sys\nfrom musculo.cli import _parse\n_parse(['run', 'swing-up'])\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'numba')[:3])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.strip() == "[]"


def test_a_ledger_that_cannot_be_written_means_compiling_as_before(tmp_path, monkeypatch):
    """Else no run could ever be remembered as compiled, and every one would go uncompiled."""
    monkeypatch.delenv(first_run.FIRST_RUN_VARIABLE, raising=False)
    monkeypatch.setattr(first_run, "writable", lambda folder: False)
    assert first_run.plan(_args(), numba_loaded=False, folder=tmp_path) is None


def test_writable_asks_the_nearest_folder_that_exists(tmp_path):
    assert first_run.writable(tmp_path / "not" / "yet")
    (tmp_path / "file").write_text("")
    assert not first_run.writable(tmp_path / "file" / "below")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        assert first_run.writable(locked / "ledger") == os.access(locked, os.W_OK)  # root writes anyway
    finally:
        locked.chmod(0o700)


def test_the_ledger_moves_to_the_user_cache_where_the_package_cannot_be_written(tmp_path, monkeypatch):
    monkeypatch.setattr(first_run, "writable", lambda folder: False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert first_run.ledger() == tmp_path / "musculo"
