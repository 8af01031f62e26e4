"""Random scenario files through the command line, in-process: a result, or one line naming the field.

Each example writes a TOML file built from random tables, keys and values
(the schema's keys and unknown ones, numbers of every size, NaN and inf,
booleans, strings, dates, lists of the wrong shape, nested tables, ``base =``
variants), optionally corrupted byte by byte, and runs it through
``musculo.cli.main(["run", ...])``. Every case must either finish (exit 0,
metrics finite or the run marked diverged; exit 1 only with ``--check``) or
print one line ``musculo: error: ...`` naming what is wrong and exit 2;
never any other exception. Durations are kept at 0.2 s or less and control
periods at 0.1 ms or more, so each case is bounded in time.

A short profile runs by default; ``MUSCULO_FUZZ_EXAMPLES=2000`` runs more.
"""

import contextlib
import io
import json
import math
import os
import re
import tempfile
from datetime import date, timedelta
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import musculo
from musculo.cli import main
from musculo.config.schema import PAPER_OFFSETS, TYPES

EXAMPLES = int(os.environ.get("MUSCULO_FUZZ_EXAMPLES", "100"))
#: A field as the user writes it: ``task.duration``, ``controllers.proposed.kp``, ``muscles.sites[2]``,
#: or the option typed on the command line (``--controller``).
FIELD = (
    r"(name|description|base|scenario|\[[\w.]+\]|--[a-z][a-z-]*"
    r"|(task|arm|estimate|sim|controller|controllers|muscles)(\.\w+|\[\d+\])*)"
)
#: What a refusal must look like: the field first, or a message that names it (an unknown key, the file).
NAMED = re.compile(
    rf"^musculo: error: ({FIELD}: |unknown key '|unknown scenario '"
    r"|\S+\.toml: not (valid TOML|a UTF-8 text file)|scenario file '|muscle '\w+': )"
)
#: The same for a sweep: the run's index and the key, or the --grid option.
NAMED_IN_SWEEP = re.compile(rf"^musculo: error: (overrides\[\d+\]\.\S+: |--grid[ :]|{FIELD}: )")

# -- values --------------------------------------------------------------------

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
odd_numbers = st.one_of(
    st.just(math.nan),
    st.just(math.inf),
    st.just(-math.inf),
    st.integers(),
    st.integers(min_value=2**62, max_value=2**63 - 1),
    st.floats(min_value=-1e308, max_value=1e308),
    st.just(0.0),
    st.just(-0.0),
)
scalars = st.one_of(
    finite, odd_numbers, st.booleans(), st.text(max_size=8), st.dates(min_value=date(1900, 1, 1))
)
anything = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=4), inner, max_size=3)
    ),
    max_leaves=8,
)


def near(*values: float):
    """Plausible values: each given one scaled a little, so that many cases run."""
    return st.sampled_from(values).flatmap(lambda v: st.floats(0.8, 1.25).map(lambda r: round(v * r, 6)))


def pair(*values: float):
    return st.tuples(near(*values), near(*values)).map(list)


PLAUSIBLE = {
    "task.x0": st.sampled_from([[-0.2, 0.2], [0.2, 0.4], [0.1, 0.3]]),
    "task.xd": st.sampled_from([[0.0, 0.4], [-0.2, 0.2], [0.25, 0.25]]),
    "task.duration": st.sampled_from([0.05, 0.1, 0.2]),
    "sim.control_period": st.sampled_from([0.001, 0.002, 0.0005]),
    "sim.substeps": st.integers(1, 4),
    "sim.max_speed": near(100.0, 10.0),
    "controller.kind": st.sampled_from(["proposed", "feedforward", "feedback"]),
    "controller.gamma": near(125.0, 20.0, 300.0),
    "controller.kp": pair(1.7, 22.0),
    "controller.kv": pair(0.8, 3.6),
    "controller.ki": pair(4.0, 14.0),
    "controller.delay": st.sampled_from([0.0, 0.01, 0.02, 0.04]),
    "controller.alpha_max": near(130.0, 20.0, 500.0),
    "controller.saturation": st.sampled_from(["scale", "clip", "none"]),
    "arm.length": pair(0.3, 0.25),
    "arm.mass": pair(1.4, 1.0),
    "arm.com": pair(0.15, 0.12),
    "arm.inertia": pair(0.011, 0.004),
    "arm.viscosity": pair(1.0, 0.5),
    "arm.gravity": near(9.81, 1.0),
    "estimate.mass": pair(1.6, 0.95),
    "estimate.com": pair(0.15, 0.12),
    **{
        f"muscles.{k}": st.one_of(near(0.02, 0.05), st.lists(near(0.02, 0.05), min_size=4, max_size=4))
        for k in PAPER_OFFSETS
    },
}
# the run's length is always bounded: a duration of at most 0.2 s, control periods of 0.1 ms or more
BOUNDED = {
    "task.duration": st.one_of(
        st.floats(1e-3, 0.2), st.floats(max_value=0.0), st.sampled_from([math.nan, -math.inf])
    ),
    "sim.control_period": st.one_of(st.floats(1e-4, 0.05), st.floats(max_value=0.0), st.just(math.nan)),
}


def value_for(key: str, wild: bool):
    """A value for a schema key: a plausible one, or (``wild``) often anything at all."""
    if not wild:
        return PLAUSIBLE.get(key, anything)
    if key in BOUNDED:
        return st.one_of(
            PLAUSIBLE[key], BOUNDED[key], scalars.filter(lambda v: not isinstance(v, (int, float)))
        )
    if key in PLAUSIBLE:
        return st.one_of(PLAUSIBLE[key], PLAUSIBLE[key], anything)
    return anything


def table(schema_name: str, wild: bool, max_size: int | None = None):
    keys = sorted(k for k in TYPES[schema_name] if wild or f"{schema_name}.{k}" in PLAUSIBLE)
    known = st.lists(st.sampled_from(keys), unique=True, max_size=max_size or len(keys)).flatmap(
        lambda ks: st.fixed_dictionaries({k: value_for(f"{schema_name}.{k}", wild) for k in ks})
    )
    if not wild:
        return known
    unknown = st.dictionaries(st.text("abcdgnx_", min_size=1, max_size=6), anything, max_size=1)
    return st.tuples(known, st.one_of(st.just({}), st.just({}), unknown)).map(lambda t: {**t[0], **t[1]})


BODY_PAIRS = [
    ("world", "link1"),
    ("link1", "world"),
    ("link1", "link2"),
    ("world", "link2"),
    ("link2", "world"),
]


@st.composite
def sites(draw):
    """An explicit muscle arrangement: 3 to 6 muscles between random bodies, sites near the links."""
    out = []
    for j in range(draw(st.integers(3, 6))):
        origin_body, insertion_body = draw(st.sampled_from(BODY_PAIRS))
        coordinate = st.floats(-0.4, 0.4).map(lambda v: round(v, 4))
        out.append(
            {
                "name": f"m{j}",
                "origin_body": origin_body,
                "origin": [draw(coordinate), draw(coordinate)],
                "insertion_body": insertion_body,
                "insertion": [draw(coordinate), draw(coordinate)],
            }
        )
    return {"sites": out}


@st.composite
def documents(draw, wild: bool):
    """A scenario file as nested data: plausible values only, or (``wild``) anything anywhere."""
    doc = {}
    bases = st.sampled_from(["swing-up", "swing-down", "swing-up-limit"])
    if wild:
        bases = st.one_of(st.none(), bases, st.sampled_from(["swing-sideways", "", "../swing-up"]), anything)
    base = draw(st.one_of(st.none(), bases))
    if base is not None:
        doc["base"] = base
    for section in ("task", "arm", "estimate", "sim"):
        if draw(st.booleans()):
            tables = table(section, wild, None if wild else 2)
            doc[section] = draw(st.one_of(tables, tables, anything) if wild else tables)
    # the run's length is bounded whatever the base: a small duration and a short delay
    task = doc.get("task")
    if isinstance(task, dict):
        if not wild or draw(st.integers(0, 9)):
            task.setdefault("duration", draw(PLAUSIBLE["task.duration"]))
    elif not wild or draw(st.integers(0, 9)):
        doc["task"] = {"duration": draw(PLAUSIBLE["task.duration"])}
    if draw(st.booleans()):
        doc["controller"] = draw(
            st.one_of(table("controller", wild), anything) if wild else table("controller", False, 3)
        )
    elif wild and draw(st.integers(0, 4)) == 0:
        kinds = st.sampled_from(["proposed", "feedforward", "feedback", "pid"])
        doc["controllers"] = draw(st.dictionaries(kinds, table("controller", wild), max_size=3))
    if isinstance(doc.get("controller"), dict):
        if not wild or draw(st.integers(0, 3)):
            doc["controller"].setdefault("delay", draw(PLAUSIBLE["controller.delay"]))
    elif "controllers" not in doc and (not wild or draw(st.integers(0, 3))):
        doc["controller"] = {"delay": draw(PLAUSIBLE["controller.delay"])}
    if draw(st.integers(0, 4)) == 0:
        muscles = st.one_of(table("muscles", wild), sites())
        doc["muscles"] = draw(st.one_of(muscles, anything) if wild else muscles)
    if draw(st.integers(0, 3)) == 0:
        names = st.one_of(
            st.text(st.characters(categories=("L", "N", "P", "S", "Zs")), max_size=10),
            st.sampled_from(["../../x", "/abs", "a/b", ".."]),
        )
        doc["name"] = draw(st.one_of(names, anything) if wild else names)
    if wild and draw(st.integers(0, 6)) == 0:
        doc[draw(st.text("xyz", min_size=1, max_size=3))] = draw(anything)
    return doc


# -- TOML writing (wrong types included: that is the point) ---------------------


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, date):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)  # pragma: no cover


def toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def to_toml(doc: dict) -> str:
    lines = [f"{toml_key(k)} = {toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines.append(f"[{toml_key(k)}]")
            lines.extend(f"{toml_key(kk)} = {toml_value(vv)}" for kk, vv in v.items())
    return "\n".join(lines) + "\n"


@st.composite
def corrupted(draw, data: bytes) -> bytes:
    """``data`` with a few bytes flipped, inserted or deleted (or re-encoded)."""
    how = draw(st.sampled_from(["none", "none", "none", "bytes", "utf16", "truncate"]))
    if how == "utf16":
        return data.decode().encode("utf-16")
    if how == "truncate":
        return data[: draw(st.integers(0, len(data)))]
    if how == "bytes":
        buf = bytearray(data)
        for _ in range(draw(st.integers(1, 4))):
            i = draw(st.integers(0, len(buf)))
            op = draw(st.sampled_from(["flip", "insert", "delete"]))
            if op == "insert" or not buf:
                buf.insert(i, draw(st.integers(0, 255)))
            elif op == "delete":
                del buf[min(i, len(buf) - 1)]
            else:
                buf[min(i, len(buf) - 1)] = draw(st.integers(0, 255))
        return bytes(buf)
    return data


# -- the property -----------------------------------------------------------------


@pytest.fixture(scope="module", autouse=True)
def compiled():
    """Compile the kernel before the timed examples."""
    musculo.simulate(
        musculo.load_scenario("swing-up").with_overrides({"task.duration": 0.05, "controller.delay": 0.01})
    )


@st.composite
def cases(draw):
    """A file, the options, and whether the output folder is the default: a third of the files wild."""
    wild = draw(st.integers(0, 2)) == 0
    doc = draw(documents(wild))
    data = to_toml(doc).encode()
    if wild:
        data = draw(corrupted(data))
    args = []
    if draw(st.booleans()):
        args += ["--controller", draw(st.sampled_from(["proposed", "feedforward", "feedback"]))]
    if draw(st.integers(0, 3)) == 0:
        args += ["--check"]
    return data, args, draw(st.booleans())


def run_case(data: bytes, args: list[str], default_out: bool):
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        path = folder / "case.toml"
        path.write_bytes(data)
        work = folder / "work"
        work.mkdir()
        out = work / "out" / "run"
        stdout, stderr = io.StringIO(), io.StringIO()
        cwd = os.getcwd()
        os.chdir(work)
        try:
            with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
                status = main(["run", str(path), *args, *([] if default_out else ["--out", str(out)])])
        finally:
            os.chdir(cwd)
        err = stderr.getvalue()
        lines = err.strip().splitlines()
        assert all(line.startswith("musculo: ") for line in lines), err
        written = [p for p in folder.rglob("*") if p.is_file() and p != path]
        assert all(p.is_relative_to(work / "out") for p in written), written
        if status == 2:
            errors = [line for line in lines if line.startswith("musculo: error: ")]
            assert len(errors) == 1 and lines[-1] == errors[0], err
            assert NAMED.match(errors[0]), errors[0]
            assert not written, written
            return "refused"
        assert status == 0 or (status == 1 and "--check" in args), (status, err)
        assert not any(line.startswith("musculo: error: ") for line in lines), err
        (meta_path,) = [p for p in written if p.name == "metrics.json"]
        meta = json.loads(meta_path.read_text())
        if meta["diverged"]:
            assert meta["reason"] and meta["final_error_m"] is None
            return "diverged"
        assert all(math.isfinite(meta[k]) for k in ("final_error_m", "peak_force_N", "mean_force_N"))
        assert "DIVERGED" not in stdout.getvalue()
        return "ran"


@settings(
    max_examples=EXAMPLES,
    deadline=timedelta(seconds=20),
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
)
@given(cases())
def test_random_scenario_files_run_or_are_refused_naming_the_field(case):
    run_case(*case)


def test_the_fuzz_reaches_every_outcome():
    """The generator is not all refusals: runs that finish and runs that are refused both occur.

    Its own examples, drawn the same way every time (``derandomize``), so
    that it holds whichever tests ran before it, in this process or another.
    """
    outcomes: dict[str, int] = {}

    @settings(
        max_examples=40,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
    )
    @given(cases())
    def count(case):
        outcome = run_case(*case)
        outcomes[outcome] = outcomes.get(outcome, 0) + 1

    count()
    assert outcomes.get("ran", 0) > 0 and outcomes.get("refused", 0) > 0, outcomes


# -- sweeps: random --grid options ---------------------------------------------------

GRID_KEYS = [
    "controller.delay", "controller.gamma", "controller.kp", "task.xd", "estimate.mass", "sim.substeps",
    "muscles.a", "controller", "task", "x", "controller.gian", "controllers.proposed.ki", "name", "base",
]  # fmt: skip
grid_values = st.one_of(
    st.text("0123456789.,:[]-e", max_size=14),
    st.lists(st.one_of(finite, odd_numbers, st.booleans()), min_size=1, max_size=3).map(
        lambda vs: ",".join(json.dumps(v) if isinstance(v, bool) else toml_value(v) for v in vs)
    ),
    st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(1e-9, 1)).map(lambda t: ":".join(map(str, t))),
    st.sampled_from(["[1.5,1.0],[1.7,0.95]", "0:0.04:0.02", "[1,2],[3]", '"x"', "{}", "[]"]),
)
SWEEP_BASE = 'base = "swing-up"\n[task]\nduration = 0.05\n[controller]\ndelay = 0.01\n'


@settings(max_examples=max(10, EXAMPLES // 4), deadline=timedelta(seconds=20), database=None)
@given(st.lists(st.tuples(st.sampled_from(GRID_KEYS), grid_values), min_size=1, max_size=3))
def test_random_grid_options_run_or_are_refused_naming_the_option(grids):
    import musculo.sweep.grid as grid_module

    limit = grid_module.MAX_RUNS
    grid_module.MAX_RUNS = 20  # bounded in time: a larger grid is refused, which is tested too
    try:
        with tempfile.TemporaryDirectory() as tmp:
            toml = Path(tmp) / "base.toml"
            toml.write_text(SWEEP_BASE)
            out = Path(tmp) / "s.csv"
            args = ["sweep", str(toml), "--out", str(out), "--quiet"]
            for key, values in grids:
                args += ["--grid", f"{key}={values}"]
            stdout, stderr = io.StringIO(), io.StringIO()
            with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
                status = main(args)
            lines = stderr.getvalue().strip().splitlines()
            assert all(line.startswith("musculo: ") for line in lines), stderr.getvalue()
            if status == 2:
                assert lines and NAMED_IN_SWEEP.match(lines[-1]), lines
                assert not out.exists()
            else:
                assert status == 0, (status, lines)
                assert "wrote" in stdout.getvalue() and out.exists()
    finally:
        grid_module.MAX_RUNS = limit
