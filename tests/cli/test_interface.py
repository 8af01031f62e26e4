"""One vocabulary of flags, one-line errors naming them, bounded work, nothing left behind on exit 2.

In-process (``musculo.cli.main``) with runs of a fraction of a second; the
parser itself is walked for what every option must show.
"""

import argparse
import contextlib
import io
import socket
from pathlib import Path

import pytest

from musculo import cli
from musculo.cli import build_parser, main

#: A scenario whose name would climb out of out/ if it named a path.
EVIL = 'base = "swing-up"\nname = "../../../escaped"\n[task]\nduration = 0.4\n'
SHORT = 'base = "swing-up"\nname = "short"\n[task]\nduration = 0.4\n'
#: A bound on the wall time of a refusal: generous (a machine four times slower passes), never a benchmark.
#: A refusal is at once: a hang in any test here fails it (a bound, not a benchmark).
pytestmark = pytest.mark.timeout(300)


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main([str(a) for a in argv])
    return status, out.getvalue(), err.getvalue()


def one_error_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("musculo: error: ") and "Traceback" not in stderr
    return lines[0]


def refused(argv, flag: str, *words: str) -> str:
    """``argv`` exits 2 at once with one line naming ``flag`` (and ``words``); returns the line."""
    status, stdout, stderr = run(argv)
    assert status == 2, stderr
    line = one_error_line(stderr)
    assert line.startswith(f"musculo: error: {flag}: "), line
    for w in words:
        assert w in line, line
    return line


def files_under(folder: Path) -> set[Path]:
    return {p.relative_to(folder) for p in folder.rglob("*")}


# --------------------------------------------------------------------------
# 1. a scenario's name never leads a default output out of out/
# --------------------------------------------------------------------------


@pytest.fixture
def deep(tmp_path, monkeypatch):
    """A working folder three levels down, holding the evil scenario; returns (cwd, scenario file)."""
    cwd = tmp_path / "a" / "b" / "c"
    cwd.mkdir(parents=True)
    (cwd / "evil.toml").write_text(EVIL)
    monkeypatch.chdir(cwd)
    return cwd, cwd / "evil.toml"


@pytest.mark.parametrize(
    "argv, written",
    [
        (["run", "{toml}"], "escaped-proposed"),
        (["sweep", "{toml}", "--grid", "controller.gamma=150", "--quiet"], "sweep-escaped-grid.csv"),
        (["animate", "{toml}", "--controller", "feedforward", "--fps", "1", "--quiet"], "escaped.gif"),
        (["field", "{toml}", "--grid", "2", "--quiet"], "field-escaped"),
        (
            [
                "atlas",
                "{toml}",
                "--error-rates",
                "0",
                "--samples",
                "1",
                "--controller",
                "feedforward",
                "--quiet",
            ],
            "atlas-escaped",
        ),
        (["export-mjcf", "{toml}"], "escaped.xml"),
    ],
    ids=lambda v: v[0] if isinstance(v, list) else "",
)
def test_every_default_output_stays_inside_out(deep, argv, written):
    cwd, toml = deep
    if argv[0] == "export-mjcf":
        pytest.importorskip("mujoco")
    if argv[0] == "atlas":
        pytest.importorskip("pyarrow")
    root = cwd.parents[2]
    before = files_under(root)
    status, _, stderr = run([a.format(toml=toml) for a in argv])
    assert status == 0, stderr
    new = files_under(root) - before
    inside = cwd.relative_to(root) / "out"
    assert new and all(p.is_relative_to(inside) for p in new), sorted(map(str, new))
    assert sorted(p.name for p in (cwd / "out").iterdir()) == [written]


def test_tune_names_its_default_folder_after_the_file_through_the_same_stem(deep, monkeypatch):
    from musculo.analysis import tune as tune_module

    cwd, toml = deep
    saved = []

    class Found:  # what tune returns, reduced to what the command uses after the search
        controller = type(
            "C", (), {"kind": "proposed", "gamma": 1.0, "kp": (1, 1), "kv": (1, 1), "ki": (1, 1)}
        )
        settling_time_s = target_s = 0.9
        final_error_m = peak_force_N = wall_time_s = 0.0
        evaluations = 16

        def save(self, out):
            saved.append(Path(out))
            return out / "tuned.toml", out / "tuning.json"

        def summary(self):
            return "proposed: tuned"

    monkeypatch.setattr(tune_module, "tune", lambda *a, **k: Found())
    weird = cwd / "...toml"  # a file whose stem is ".."
    weird.write_text(EVIL)
    for path in (toml, weird):
        status, _, stderr = run(["tune", path, "--settling-time", "0.3", "--quiet"])
        assert status == 0, stderr
    assert saved == [Path("out/tune-evil"), Path("out/tune-scenario")]


def test_default_out_is_the_one_safe_stem():
    assert cli.default_out("field", "../../../../tmp/x") == Path("out/field-tmp-x")
    assert cli.default_out("atlas", "a/b", suffix=".csv") == Path("out/atlas-a-b.csv")
    assert cli.default_out("..", "..") == Path("out/scenario-scenario")


# --------------------------------------------------------------------------
# 2. a scheduler address is checked at once; connect and handshake are bounded
# --------------------------------------------------------------------------


@pytest.fixture
def silent_port():
    """A port that accepts TCP connections (the kernel's backlog) and never says a word."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    yield server.getsockname()[1]
    server.close()


@pytest.fixture
def closed_port():
    """A port nothing listens on: connections are refused."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _atlas(out, *extra):
    return ["atlas", "swing-up", "--error-rates", "0", "--samples", "1", "--out", out, "--quiet", *extra]


def _sweep(out, *extra):
    return ["sweep", "swing-up", "--grid", "controller.gamma=150", "--out", out, "--quiet", *extra]


@pytest.mark.parametrize("command", [_atlas, _sweep], ids=["atlas", "sweep"])
def test_a_server_that_is_no_dask_scheduler_is_given_up_on_within_the_timeout(tmp_path, silent_port, command):
    pytest.importorskip("distributed")
    out = tmp_path / "deep" / ("atlas" if command is _atlas else "s.csv")
    address = f"tcp://127.0.0.1:{silent_port}"
    line = refused(
        command(out, "--scheduler", address, "--connect-timeout", "0.3"),
        "--scheduler",
        "within 0.3 s",
        "does not speak dask",
    )
    assert address in line
    assert list(tmp_path.iterdir()) == []  # no folder, results file, lock, manifest or parts


def test_a_refused_port_is_said_at_once(tmp_path, closed_port):
    pytest.importorskip("distributed")
    refused(_atlas(tmp_path / "a", "--scheduler", f"tcp://127.0.0.1:{closed_port}"), "--scheduler", "refused")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "address, words",
    [
        ("http://x:8786", "tcp://HOST:PORT or tls://HOST:PORT"),
        ("inproc://x", "tcp://HOST:PORT or tls://HOST:PORT"),
        ("tcp://x:99999", "from 1 to 65535"),
        ("tcp://x:0", "from 1 to 65535"),
        ("tcp://:8786", "no host"),
        ("tcp://x", "no port"),
        ("x:8786", "tcp://HOST:PORT"),
    ],
)
def test_a_bad_address_is_refused_before_anything(tmp_path, address, words):
    for argv in (
        _atlas(tmp_path / "a", "--scheduler", address),
        _sweep(tmp_path / "s.csv", "--scheduler", address),
    ):
        refused(argv, "--scheduler", words)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("value", ["0", "-1", "nan", "1e9"])
def test_a_bad_connect_timeout_is_refused(tmp_path, value):
    refused(
        _atlas(tmp_path / "a", "--scheduler", "tcp://x:8786", "--connect-timeout", value), "--connect-timeout"
    )


def test_cluster_options_that_do_nothing_are_errors(tmp_path):
    refused(_atlas(tmp_path / "a", "--connect-timeout", "5"), "--connect-timeout", "without --scheduler")
    refused(_sweep(tmp_path / "s.csv", "--connect-timeout", "5"), "--connect-timeout", "without --scheduler")
    refused(
        _atlas(tmp_path / "a", "--scheduler", "tcp://x:8786", "--workers", "1"), "--workers", "--scheduler"
    )
    refused(_sweep(tmp_path / "s.csv", "--scheduler", "tcp://x:8786", "--backend", "dask"), "--backend")
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------
# 3. every size a user can type is bounded before anything is allocated
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["field", "swing-up", "--grid", "100000"], "--grid"),
        (["field", "swing-up", "--basin", "--basin-grid", "100000"], "--basin-grid"),
        (["tune", "swing-up", "--settling-time", "0.9", "--budget", "1e12"], "--budget"),
        (["atlas", "swing-up", "--error-rates", "0", "--samples", "1e12"], "--samples"),
        (["atlas", "swing-up", "--error-rates", "0,0.1", "--samples", "600000"], "--samples"),
        (["sweep", "swing-up", "--grid", "controller.delay=0..0.6+1e-9"], "--grid"),
    ],
)
def test_work_too_large_is_refused_naming_the_flag_and_the_limit(tmp_path, argv, flag):
    refused([*argv, "--out", tmp_path / ("s.csv" if argv[0] == "sweep" else "o")], flag, "1,000,000")
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------
# 4. atlas: --workers refused first; a rate is never stated from runs that did not run
# --------------------------------------------------------------------------


@pytest.mark.parametrize("workers", ["cores+1", "0", "-1", "1000", "2.5"])
def test_atlas_refuses_a_bad_workers_before_anything(tmp_path, workers):
    import numba

    if workers == "cores+1":
        workers = str(numba.config.NUMBA_NUM_THREADS + 1)
    refused(_atlas(tmp_path / "a", "--workers", workers), "--workers")
    refused(_sweep(tmp_path / "s.csv", "--workers", workers), "--workers")
    assert list(tmp_path.iterdir()) == []


def test_an_atlas_with_failed_chunks_states_no_rate_and_exits_1(tmp_path, monkeypatch):
    pytest.importorskip("pyarrow")
    import csv

    from musculo.sweep import atlas as atlas_module

    real = atlas_module._chunk_rows

    def broken(data, kinematics, items, plant=None, threads=None):
        if any(kind == "proposed" for _, kind, _, _ in items):
            raise RuntimeError("worker lost its disk")
        return real(data, kinematics, items, threads=threads)

    monkeypatch.setattr(atlas_module, "_chunk_rows", broken)
    out = tmp_path / "a"
    toml = tmp_path / "short.toml"
    toml.write_text(SHORT)
    argv = ["atlas", toml, "--error-rates", "0", "--samples", "2", "--chunk", "1", "--out", out, "--quiet"]
    status, stdout, stderr = run(argv)
    assert status == cli.CHECK_FAILED
    assert "proposed, T = 0.3 s: permissible error rate not measured: 2 runs failed" in stdout
    assert (
        "feedforward, T = 0.3 s: permissible error rate 0 %" in stdout or "feedforward, T = 0.3 s: " in stdout
    )
    line = one_error_line(stderr)
    assert (
        "atlas incomplete" in line and "worker lost its disk" in line and "run the same command again" in line
    )
    with open(out / "summary.csv") as fh:
        perm = {r["controller"]: r for r in csv.DictReader(fh) if r["line"] == "permissible"}
    assert perm["proposed"]["error_rate"] == "" and perm["proposed"]["failed"] == "2"
    assert perm["feedforward"]["failed"] == "0"
    # once the chunks run, the same command completes and states every rate
    monkeypatch.setattr(atlas_module, "_chunk_rows", real)
    status, stdout, _ = run(argv)
    assert status == 0 and "not measured" not in stdout


# --------------------------------------------------------------------------
# 5. one seed check for every command with a seed
# --------------------------------------------------------------------------


@pytest.mark.parametrize("seed", ["1e23", "-1", str(2**32), "0.5", "nan"])
@pytest.mark.parametrize("command", ["tune", "atlas"])
def test_a_seed_out_of_range_is_one_line_in_every_command(tmp_path, command, seed):
    argv = (
        ["tune", "swing-up", "--settling-time", "0.9"]
        if command == "tune"
        else ["atlas", "swing-up", "--error-rates", "0", "--samples", "1"]
    )
    line = refused([*argv, "--seed", seed, "--out", tmp_path / "o"], "--seed")
    assert "whole number" in line and "2**32" in line
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------
# 6. exit codes and files: nothing behind an exit 2, no lock behind a finished run
# --------------------------------------------------------------------------


def test_sweep_plot_that_cannot_be_drawn_is_refused_before_anything_runs(tmp_path):
    out = tmp_path / "s.csv"
    grids = ["controller.gamma=140,150", "controller.delay=0.1,0.2", "task.duration=0.3,0.4"]
    argv = ["sweep", "swing-up", *sum((["--grid", g] for g in grids), []), "--out", out, "--plot"]
    refused(argv, "--plot", "heat map", "task.duration varies too")
    assert list(tmp_path.iterdir()) == []


def test_no_lock_file_is_left_beside_a_finished_sweep_or_atlas(tmp_path):
    toml = tmp_path / "short.toml"
    toml.write_text(SHORT)
    status, _, stderr = run(
        ["sweep", toml, "--grid", "controller.gamma=140,150", "--out", tmp_path / "s.csv", "--quiet"]
    )
    assert status == 0, stderr
    assert not list(tmp_path.glob("*.lock"))
    pytest.importorskip("pyarrow")
    argv = ["atlas", toml, "--error-rates", "0", "--samples", "1", "--out", tmp_path / "atlas", "--quiet"]
    status, _, stderr = run(argv)
    assert status == 0, stderr
    assert not list(tmp_path.rglob("*.lock"))


def test_another_plant_gets_its_own_default_folder(tmp_path, monkeypatch):
    pytest.importorskip("mujoco")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "short.toml").write_text(SHORT)
    assert run(["run", "short.toml"])[0] == 0
    assert run(["run", "short.toml", "--plant", "mujoco"])[0] == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["short-proposed", "short-proposed-mujoco"]
    builtin = (tmp_path / "out" / "short-proposed" / "metrics.json").read_text()
    assert '"plant": "builtin"' in builtin


# --------------------------------------------------------------------------
# 7. the interface: help text, one vocabulary, defaults shown, options that do nothing
# --------------------------------------------------------------------------


def _subparsers():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return parser, sub.choices


def _in_required_group(p, action) -> bool:
    return any(g.required and action in g._group_actions for g in p._mutually_exclusive_groups)


def test_every_help_reads_as_text():
    parser, subs = _subparsers()
    for name, p in [("musculo", parser), *subs.items()]:
        text = p.format_help()
        assert "%%" not in text and "{'" not in text and "%(" not in text, name
    top = parser.format_help()
    assert "5 % settling time" in top and "'prog'" not in top
    assert "95 % success" in " ".join(subs["atlas"].format_help().split())


def test_one_vocabulary_and_every_default_shown():
    _, subs = _subparsers()
    for name, p in subs.items():
        for action in p._actions:
            if not action.option_strings or isinstance(action, argparse._HelpAction):
                continue
            flags = action.option_strings
            # the output is -o/--out everywhere; no synonyms
            assert not any(f in ("--output", "--out-dir", "--dir") for f in flags), (name, flags)
            if action.dest == "out":
                assert flags == ["-o", "--out"], (name, flags)
            if action.dest == "controller":
                assert "KIND" in action.metavar, name
            takes_value = action.nargs != 0
            if takes_value and not action.required and not _in_required_group(p, action):
                assert "(default: " in action.help, (name, flags)
    # every command that writes something takes --out; every long one takes --quiet
    for name in ("run", "reproduce", "export-mjcf", "sweep", "animate", "field", "atlas", "tune"):
        assert "out" in {a.dest for a in subs[name]._actions}, name
    for name in ("reproduce", "sweep", "animate", "field", "atlas", "tune"):
        assert "quiet" in {a.dest for a in subs[name]._actions}, name


@pytest.mark.parametrize(
    "argv, flag, words",
    [
        (["run", "swing-up", "--tolerance", "0.01"], "--tolerance", ["without --check"]),
        (["run", "swing-up", "--end-site", "tip"], "--end-site", []),
        (["field", "swing-up", "--basin-grid", "10"], "--basin-grid", ["without --basin"]),
        (["field", "swing-up", "--basin-duration", "3"], "--basin-duration", ["without --basin"]),
        (["field", "swing-up", "--grid", "nan"], "--grid", ["whole number", "nan"]),
        (["field", "swing-up", "--basin", "--basin-duration", "1e7"], "--basin-duration", ["GiB"]),
        (["field", "swing-up", "--gamma-range", "300,50"], "--gamma-range", ["0 <= lo < hi", "300,50"]),
        (["tune", "swing-up", "--settling-time", "20"], "--settling-time", ["shorter than the run"]),
        (["tune", "swing-up", "--settling-time", "0.9", "--budget", "3"], "--budget", ["from 17"]),
        (["tune", "swing-up", "--settling-time", "0.9", "--controller", "feedforward"], "--controller", []),
        (["atlas", "swing-up", "--error-rates", "0,1", "--samples", "1"], "--error-rates", ["< 1"]),
        (["atlas", "swing-up", "--error-rates", "0", "--samples", "0"], "--samples", ["from 1"]),
        (["atlas", "swing-up", "--error-rates", "0", "--samples", "1", "--delays", "0.3005"], "--delays", []),
        (
            ["atlas", "swing-up", "--error-rates", "0", "--samples", "1", "--controller", "pid"],
            "--controller",
            [],
        ),
        (["animate", "swing-up", "--fps", "1000"], "--fps", ["from 1 to 100"]),
        (["sweep", "swing-up", "--grid", "controller.delay=nan..1+0.1"], "--grid", ["finite"]),
    ],
)
def test_errors_name_the_flag_the_user_typed(tmp_path, argv, flag, words):
    out = tmp_path / ("o.gif" if argv[0] == "animate" else "s.csv" if argv[0] == "sweep" else "o")
    line = refused([*argv, "--out", out], flag, *words)
    assert "(" not in line.split(": ", 2)[2][:1]  # no Python tuple at the start of the problem
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "argv, words",
    [
        (["run", "swing-up", "--out", "{tmp}/r.csv"], "writes a folder"),
        (["field", "swing-up", "--out", "{tmp}/f.png"], "writes a folder"),
        (
            ["atlas", "swing-up", "--error-rates", "0", "--samples", "1", "--out", "{tmp}/a.parquet"],
            "writes a folder",
        ),
        (["tune", "swing-up", "--settling-time", "0.9", "--out", "{tmp}/t.toml"], "writes a folder"),
        (["reproduce", "--out", "{tmp}/r.md"], "writes a folder"),
        (["sweep", "swing-up", "--study", "delay", "--out", "{tmp}/s.txt"], ".csv"),
        (["animate", "swing-up", "--out", "{tmp}/a.png"], ".gif or .mp4"),
        (["export-mjcf", "swing-up", "--out", "{tmp}/arm.json"], ".xml"),
        (["export-mjcf", "swing-up", "--out", "{tmp}"], ".xml"),
        (["export-mjcf", "swing-up", "--out", "{tmp}/dir.xml"], "is a folder"),
    ],
)
def test_an_out_the_command_does_not_write_is_refused(tmp_path, argv, words):
    (tmp_path / "dir.xml").mkdir()
    before = files_under(tmp_path)
    refused([a.format(tmp=tmp_path) for a in argv], "--out", words)
    assert files_under(tmp_path) == before


def test_controller_takes_kinds_the_same_way_where_a_command_runs_several(tmp_path):
    out = tmp_path / "a.gif"
    toml = tmp_path / "short.toml"
    toml.write_text(SHORT)
    twice = ["animate", toml, "--out", out, "--fps", "1", "--quiet", "--controller", "proposed"]
    assert run([*twice, "--controller", "feedforward"])[0] == 0
    assert run([*twice[:-2], "--controller", "proposed,feedforward"])[0] == 0
    refused([*twice, "--controller", "proposed"], "--controller", "given twice")


# --------------------------------------------------------------------------
# 8. progress on long work goes to standard error, one line each, silent with --quiet
# --------------------------------------------------------------------------


def test_field_says_what_it_does_before_each_long_step_and_is_quiet_with_quiet(tmp_path):
    argv = ["field", "swing-up", "--grid", "3", "--basin", "--basin-grid", "2", "--basin-duration", "1"]
    status, stdout, stderr = run([*argv, "--out", tmp_path / "a"])
    assert status == 0
    lines = stderr.strip().splitlines()
    steps = [line for line in lines if line.startswith("field: ")]
    assert [s.split(":")[1].split()[0] for s in steps] == ["equilibrium", "map", "basin"]
    assert any(line.startswith("field basin: 4/4 runs") for line in lines)
    status, _, quiet = run(["field", "swing-up", "--grid", "2", "--out", tmp_path / "b", "--quiet"])
    assert status == 0 and quiet == ""
