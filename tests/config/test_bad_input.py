"""Bad scenario files: every value type-checked against the schema, the field named as the user typed it."""

import dataclasses
import os
import typing

import numpy as np
import pytest

import musculo
from musculo import MuscleGeometry, MusculoError, ScenarioError
from musculo.config import schema
from musculo.config.checks import four, pair, scalar
from musculo.config.load import scenario_from_dict


def load_bytes(tmp_path, data: bytes):
    path = tmp_path / "scenario.toml"
    path.write_bytes(data)
    return musculo.load_scenario(path)


def error_of(tmp_path, data: bytes) -> MusculoError:
    with pytest.raises(MusculoError) as info:
        load_bytes(tmp_path, data)
    message = str(info.value)
    assert "\n" not in message and "Traceback" not in message
    return info.value


@pytest.mark.parametrize(
    "data, words",
    [
        ("[task]\nduration = 1.0\n".encode("utf-16"), "not a UTF-8 text file"),
        (bytes(range(256)), "not a UTF-8 text file"),
        (b"[task]\nxd = [0.0, 0.4]\n\xff\xfe\n", "not a UTF-8 text file"),
        (b"[task\n", "not valid TOML"),
    ],
)
def test_files_that_are_not_utf8_or_not_toml(tmp_path, data, words):
    assert words in str(error_of(tmp_path, data))


@pytest.mark.parametrize(
    "text, field",
    [
        ('base = ["swing-up"]\n', "base"),
        ("base = {name = 'swing-up'}\n", "base"),
        ("base = 5\n", "base"),
        ('base = "swing-up"\ncontroller = 5\n', "[controller]"),
        ('base = "swing-up"\ntask = [1, 2]\n', "[task]"),
        ("[muscles]\nh = {k = 0}\n", "muscles.h"),
        ("[muscles]\nh = [[], 1, 1, [0, 1]]\n", "muscles.h"),
        ("[muscles]\na = [0.1, 0.1, 0.1]\n", "muscles.a"),
        ("[muscles]\na = true\n", "muscles.a"),
        ("[arm]\nmass = [true, 1.0]\n", "arm.mass"),
        ("[arm]\ngravity = false\n", "arm.gravity"),
        ("[task]\nxd = [[0.0], [0.4]]\n", "task.xd"),
        ("[task]\nduration = 1979-05-27\n", "task.duration"),
        ("[sim]\nsubsteps = true\n", "sim.substeps"),
        ("[sim]\nsubsteps = 100000\n", "sim.substeps"),
        ("[controller]\nalpha_max = true\n", "controller.alpha_max"),
        ("[controller]\nkind = 3\n", "controller.kind"),
        ("[controllers]\nproposed = 3\n", "[controllers.proposed]"),
        ("name = 3\n", "name"),
        ('name = "two\\nlines"\n', "name"),
        ("[[muscles.sites]]\norigin_body = true\n", "muscles.sites[0].origin_body"),
        ("[muscles]\nsites = 3\n", "muscles.sites"),
        ("[arm]\ngravity = " + "9" * 400 + "\n", "arm.gravity"),
    ],
)
def test_wrong_types_are_refused_naming_the_field(tmp_path, text, field):
    err = error_of(tmp_path, text.encode())
    assert field in str(err)


def test_unknown_keys_after_base_are_named_as_typed(tmp_path):
    err = error_of(tmp_path, b'base = "swing-up"\n[controller]\ngian = 3.0\n')
    assert "unknown key 'controller.gian'" in str(err)
    assert "controllers.proposed" not in str(err)
    # range errors in a [controller] table merged into the base's controller, too
    err = error_of(tmp_path, b'base = "swing-up"\n[controller]\ngamma = -3.0\n')
    assert err.field == "controller.gamma"
    # a [controllers.KIND] table is named as written
    err = error_of(tmp_path, b"[controllers.proposed]\ngamma = -3.0\n")
    assert err.field == "controllers.proposed.gamma"


def test_booleans_are_never_numbers():
    for check in (lambda v: scalar("x", v), lambda v: pair("x", [v, 1.0]), lambda v: four("a", v)):
        for value in (True, False, np.bool_(True)):
            with pytest.raises(musculo.ParameterError, match="got"):
                check(value)
    with pytest.raises(musculo.ParameterError, match="muscles.a"):
        MuscleGeometry.paper(a=True)
    with pytest.raises(musculo.ParameterError, match="arm.mass"):
        musculo.ArmParameters(mass=np.array([True, True]))
    base = musculo.load_scenario("swing-up")
    for key, value in (("controller.kp", True), ("muscles.a", True), ("arm.mass", [True, 1.0])):
        with pytest.raises(MusculoError, match=key.replace(".", r"\.")):
            base.with_overrides({key: value})


def test_unknown_override_keys_name_the_key_as_given():
    base = musculo.load_scenario("swing-up")
    with pytest.raises(
        ScenarioError, match=r"^controller\.gian: unknown key 'gian' in override 'controller\.gian'"
    ):
        base.with_overrides({"controller.gian": 1.0})
    with pytest.raises(ScenarioError, match=r"^task\.dur: "):
        base.with_overrides({"task.dur": 1.0})
    for table in ("controller", "task", "muscles"):
        with pytest.raises(ScenarioError, match=f"^{table}: is a table, not a value"):
            base.with_overrides({table: 1.0})
    # a sweep names the run and the key once
    with pytest.raises(ScenarioError, match=r"^overrides\[1\]\.x: unknown key 'x'"):
        musculo.simulate_many(base, [{}, {"x": 1}])


def test_huge_numbers_are_refused_not_overflowed(tmp_path):
    err = error_of(tmp_path, b"[controller]\ndelay = 9223372036854775807\n")
    assert err.field == "controller.delay"
    err = error_of(tmp_path, b"[sim]\ncontrol_period = 1e-300\n[task]\nduration = 1e300\n")
    assert err.field in ("task.duration", "controller.delay")


def test_the_schema_types_every_field_of_every_record():
    """TYPES names each record field, no more: a new field cannot escape the type check."""
    for section, cls in {**schema.SECTIONS, "controller": musculo.ControllerConfig}.items():
        in_file = {f.name for f in dataclasses.fields(cls) if f.metadata.get("file", True)}
        assert set(schema.TYPES[section]) == in_file, section
        # each typed for real: a field whose annotation the schema cannot read needs an entry
        untyped = [k for k, expect in schema.TYPES[section].items() if expect is schema.ANY]
        assert not untyped, (section, untyped)
    assert set(schema.TYPES["muscles.sites"]) == {f.name for f in dataclasses.fields(musculo.Muscle)}
    assert set(schema.TYPES["muscles"]) == set(schema.PAPER_OFFSETS)
    assert set(typing.get_type_hints(MuscleGeometry.paper)) - {"return", "length1", "cls"} == set("abdhus")


# --------------------------------------------------------------------------
# one way to make a variant, one answer
# --------------------------------------------------------------------------


def test_replace_and_with_overrides_give_the_same_muscles():
    base = musculo.load_scenario("swing-up")
    replaced = dataclasses.replace(base, arm=dataclasses.replace(base.arm, length=(0.35, 0.234)))
    overridden = base.with_overrides({"arm.length": [0.35, 0.234]})
    assert replaced == overridden
    # the elbow muscles' origins are h3 and h4 from the elbow: at L1 - h3 and L1 + h4
    origins = {m.name: m.origin for m in replaced.muscles.muscles}
    assert origins["elbow_flexor"] == pytest.approx((0.35 - 0.05, 0.02))
    assert origins["elbow_extensor"] == pytest.approx((0.35 + 0.05, 0.02))
    # offsets other than the paper's default follow too, either way
    moved = base.with_overrides({"muscles.h": [0.05, 0.05, 0.03, 0.04]})
    a = dataclasses.replace(moved, arm=dataclasses.replace(moved.arm, length=(0.30, 0.234)))
    b = moved.with_overrides({"arm.length": [0.30, 0.234]})
    assert a == b and a.muscles == MuscleGeometry.paper(length1=0.30, h=[0.05, 0.05, 0.03, 0.04])
    # explicit sites stay where they are given
    sites = MuscleGeometry(base.muscles.muscles)
    fixed = dataclasses.replace(base, muscles=sites, arm=dataclasses.replace(base.arm, length=(0.35, 0.234)))
    assert fixed.muscles.muscles[2].origin == (0.265, 0.02)


@pytest.mark.parametrize("depth", [17, 500, 100_000])
def test_arrays_nested_too_deeply_are_refused_naming_the_file(tmp_path, depth):
    path = tmp_path / "deep.toml"
    path.write_text('base = "swing-up"\n[task]\nxd = ' + "[" * depth + "]" * depth + "\n")
    with pytest.raises(musculo.ScenarioError) as err:
        musculo.load_scenario(path)
    assert str(err.value) == (
        f"{path}: arrays or tables nested too deeply (a scenario nests at most 16 levels)"
    )
    xd = [1.0]
    for _ in range(16):
        xd = [xd]
    nested = {"task": {"xd": xd}}
    with pytest.raises(musculo.ScenarioError) as err:
        scenario_from_dict(nested)
    assert err.value.field == "scenario" and "nested too deeply" in str(err.value)


def test_a_byte_order_mark_is_not_part_of_the_toml(tmp_path):
    text = 'base = "swing-up"\n[task]\nduration = 2.0\n'
    plain, marked = tmp_path / "plain.toml", tmp_path / "marked.toml"
    plain.write_text(text, encoding="utf-8")
    marked.write_bytes(b"\xef\xbb\xbf" + text.encode())
    want = musculo.load_scenario(plain).to_dict() | {"name": "marked"}
    assert musculo.load_scenario(marked).to_dict() == want


def test_a_device_or_a_pipe_is_not_a_scenario_file(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    for path in ("/dev/null", str(fifo)):
        with pytest.raises(musculo.ScenarioError, match=r"is not a regular file") as err:
            musculo.load_scenario(path)
        assert "does not exist" not in str(err.value)
    with pytest.raises(musculo.ScenarioError, match="does not exist"):
        musculo.load_scenario(tmp_path / "missing.toml")


def test_overrides_that_are_not_a_mapping_are_refused_naming_them():
    sc = musculo.load_scenario("swing-up")
    for bad in ([("task.duration", 1.0)], "task.duration=1", None):
        with pytest.raises(musculo.ScenarioError) as err:
            sc.with_overrides(bad)
        assert err.value.field == "overrides"


def test_controller_beside_controllers_says_what_to_write_instead(tmp_path):
    err = error_of(tmp_path, b'[controller]\ngamma = 100.0\n[controllers.feedforward]\ngamma = 150.0\n')
    assert err.field == "[controller]"
    assert "rename it [controllers.KIND] for its kind (e.g. [controllers.proposed])" in str(err)
    text = b"[controllers.proposed]\ngamma = 100.0\n[controllers.feedforward]\ngamma = 150.0\n"
    fixed = load_bytes(tmp_path, text)
    assert [(c.kind, c.gamma) for c in fixed.controllers] == [("proposed", 100.0), ("feedforward", 150.0)]


def test_pairs_of_numpy_floats_are_python_floats_as_by_way_of_numpy():
    """Floats of numpy and arrays of two give the Python floats the way through an array gives."""
    for value in ([np.float64(1.5), np.float64(-0.0)], (np.float64(0.1), 2.0), np.array([0.25, -3.0])):
        got = pair("x", value)
        assert [type(v) for v in got] == [float, float]
        assert [v.hex() for v in got] == [float(v).hex() for v in np.asarray(value, dtype=float)]
    for value in ([np.float64(np.nan), 1.0], np.array([1.0, np.inf])):
        with pytest.raises(musculo.ParameterError, match="finite"):
            pair("x", value)
    with pytest.raises(musculo.ParameterError, match="> 0"):
        pair("x", np.array([1.0, 0.0]), positive=True)
    with pytest.raises(musculo.ParameterError, match=">= 0"):
        pair("x", [np.float64(-1.0), 1.0], nonnegative=True)
