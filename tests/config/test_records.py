"""Scenario files: the TOML schema, inheritance with ``base =``, and one-line errors naming the field."""

import re
from pathlib import Path

import pytest

import musculo
from musculo import (
    ArmParameters,
    ControllerConfig,
    Estimate,
    MuscleGeometry,
    ScenarioError,
    SimSettings,
    Task,
)
from musculo.config import scenario_from_dict

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

FULL = """
[task]
x0 = [-0.2, 0.2]          # m
xd = [0.0, 0.4]           # m
duration = 10.0           # s
[controller]
kind = "proposed"         # "proposed" | "feedforward" | "feedback"
gamma = 125.0             # N
kp = [1.7, 1.7]
kv = [0.8, 0.8]
ki = [4.0, 4.0]
delay = 0.3               # s
alpha_max = 130.0         # N; omitted = no limit
saturation = "scale"      # "scale" (v) | "clip" | "none"
[estimate]                # omitted = paper Table 3
mass = [1.678, 0.950]
com = [0.158, 0.117]
[arm]                     # omitted = paper Table 1 / Table 2
mass = [1.439, 1.089]
[sim]
control_period = 0.001
substeps = 1
"""


def load(tmp_path, text, name="scenario.toml"):
    path = tmp_path / name
    path.write_text(text)
    return musculo.load_scenario(path)


def test_full_schema_gives_the_written_values(tmp_path):
    s = load(tmp_path, FULL, "full.toml")
    assert s.name == "full"  # no name key: the file's stem
    assert s.task == Task(x0=(-0.2, 0.2), xd=(0.0, 0.4), duration=10.0)
    assert s.controllers == (
        ControllerConfig(
            kind="proposed",
            gamma=125.0,
            kp=(1.7, 1.7),
            kv=(0.8, 0.8),
            ki=(4.0, 4.0),
            delay=0.3,
            alpha_max=130.0,
            saturation="scale",
        ),
    )
    assert s.estimate == Estimate(mass=(1.678, 0.950), com=(0.158, 0.117))
    # [arm] sets the masses; every other field keeps Table 1
    assert s.arm == ArmParameters(mass=(1.439, 1.089))
    assert s.arm.length == (0.315, 0.234) and s.arm.inertia == (0.011, 0.004)
    assert s.sim == SimSettings(control_period=0.001, substeps=1)
    assert s.muscles == MuscleGeometry.paper(length1=0.315)
    assert s.n_samples() == 10000 and s.controller().delay_samples(s.sim.control_period) == 300


def test_schema_round_trips_through_to_dict(tmp_path):
    s = load(tmp_path, FULL)
    assert scenario_from_dict(s.to_dict()) == s
    for name, factory in musculo.REGISTRY.items():
        assert scenario_from_dict(factory().to_dict()) == factory(), name


def test_omitted_sections_are_the_paper_tables(tmp_path):
    s = load(tmp_path, "[task]\nxd = [0.0, 0.4]\n")
    assert s.arm == ArmParameters()
    assert s.estimate == Estimate()
    assert s.estimate.mass == (1.678, 0.950)  # Table 3, not the true masses
    assert s.controllers == (ControllerConfig(),)
    assert s.controller().alpha_max is None and s.controller().saturation == "scale"


def test_base_inherits_and_overrides(tmp_path):
    s = load(tmp_path, 'base = "swing-down"\n[estimate]\nmass = [1.5, 1.0]\n')
    down = musculo.REGISTRY["swing-down"]()
    assert s.task == down.task
    assert s.controllers == down.controllers
    assert s.estimate.mass == (1.5, 1.0)
    assert s.estimate.com == down.estimate.com  # keys not given are inherited


def test_base_with_one_controller_merges_that_kind(tmp_path):
    s = load(tmp_path, 'base = "swing-up-limit"\n[controller]\nkind = "feedforward"\ngamma = 140.0\n')
    # the file's controller first, the base's others kept (the file changes only what it names)
    assert s.controller_kinds == ("feedforward", "proposed", "feedback")
    assert s.controllers[1:] == musculo.REGISTRY["swing-up-limit"]().controllers[::2]
    c = s.controller()
    assert (c.gamma, c.alpha_max, c.saturation) == (140.0, 130.0, "clip")
    # kind omitted: the proposed controller, with the base's gains
    s = load(tmp_path, 'base = "swing-down"\n[controller]\nki = [10.0, 10.0]\n')
    c = s.controller()
    assert (c.kind, c.gamma, c.kp, c.ki) == ("proposed", 110.0, (22.0, 22.0), (10.0, 10.0))


def test_muscle_offsets_and_sites(tmp_path):
    s = load(tmp_path, 'base = "swing-up"\n[muscles]\na = 0.14\n')
    assert s.muscles == MuscleGeometry.paper(length1=0.315, a=0.14)
    assert s.muscles != MuscleGeometry.paper(length1=0.315)
    sites = "\n".join(
        f'[[muscles.sites]]\nname = "m{j}"\norigin_body = "{ob}"\norigin = [{ox}, 0.02]\n'
        f'insertion_body = "{ib}"\ninsertion = [0.12, {iy}]\n'
        for j, (ob, ox, ib, iy) in enumerate(
            [
                ("world", -0.05, "link1", 0.01),
                ("world", 0.05, "link1", -0.01),
                ("link1", 0.265, "link2", 0.01),
                ("link1", 0.365, "link2", -0.01),
            ]
        )
    )
    s = load(tmp_path, sites)
    assert s.muscles.names == ("m0", "m1", "m2", "m3")
    assert s.muscles.muscles[2] == musculo.Muscle("m2", "link1", (0.265, 0.02), "link2", (0.12, 0.01))


def test_estimate_from_the_file_reaches_the_controller(tmp_path):
    # with the true masses as the estimate, g_hat is exact and feed-forward alone ends on x_d
    exact = load(tmp_path, 'base = "swing-up"\n[estimate]\nmass = [1.439, 1.089]\ncom = [0.147, 0.119]\n')
    wrong = musculo.REGISTRY["swing-up"]()
    e_exact = musculo.simulate(exact, "feedforward").metrics()["final_error_m"]
    e_wrong = musculo.simulate(wrong, "feedforward").metrics()["final_error_m"]
    assert e_exact < 1e-4 < 1e-2 < e_wrong


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_examples_load(path):
    s = musculo.load_scenario(path)
    assert s.name == musculo.load_scenario(str(path)).name
    assert s.controller_kinds


def test_example_with_changed_estimate():
    s = musculo.load_scenario(EXAMPLES / "swing-down-exact-estimate.toml")
    down = musculo.REGISTRY["swing-down"]()
    assert s.task == down.task and s.controllers == down.controllers
    assert s.estimate == Estimate(mass=s.arm.mass, com=s.arm.com) != down.estimate


@pytest.mark.parametrize(
    "text, key",
    [
        ("[task]\nx1 = [0.1, 0.2]\n", "task.x1"),
        ("[controller]\ngian = 3.0\n", "controller.gian"),
        ("[controllers.proposed]\ngian = 3.0\n", "controllers.proposed.gian"),
        ("[estimate]\nmas = [1.0, 1.0]\n", "estimate.mas"),
        ("[arm]\nlenght = [0.3, 0.2]\n", "arm.lenght"),
        ("[sim]\nperiod = 0.001\n", "sim.period"),
        ("[muscles]\nz = 0.1\n", "muscles.z"),
        ("gravity = 9.81\n", "gravity"),
    ],
)
def test_unknown_keys_are_named(tmp_path, text, key):
    with pytest.raises(ScenarioError, match=f"unknown key '{key}'"):
        load(tmp_path, text)


@pytest.mark.parametrize(
    "text, field",
    [
        # wrong types
        ('[controller]\nkp = "abc"\n', "controller.kp"),
        ("[controller]\nkp = [1.0]\n", "controller.kp"),
        ('[controller]\ngamma = "125.0"\n', "controller.gamma"),
        ("[controller]\ngamma = true\n", "controller.gamma"),
        ('[task]\nx0 = [-0.2, "0.2"]\n', "task.x0"),
        ('[arm]\nmass = ["a", 1.0]\n', "arm.mass"),
        ('[muscles]\na = "0.12"\n', "muscles.a"),
        ("task = 3\n", "[task]"),
        # NaN and infinity, quoted or as TOML literals
        ('[controller]\ngamma = "nan"\n', "controller.gamma"),
        ("[controller]\ngamma = nan\n", "controller.gamma"),
        ("[controller]\nki = [inf, 4.0]\n", "controller.ki"),
        ("[estimate]\ncom = [nan, 0.1]\n", "estimate.com"),
        # bad values
        ("[controller]\ndelay = -0.1\n", "controller.delay"),
        ("[controller]\ndelay = 0.3005\n", "controller.delay"),
        ("[sim]\ncontrol_period = 0.004\n[controller]\ndelay = 0.31\n", "controller.delay"),
        ("[task]\nxd = [1.0, 1.0]\n", "task.xd"),
        ("[task]\nxd = [0.0, 0.05]\n", "task.xd"),  # inside the inner radius |L1 - L2|
        ("[task]\nx0 = [0.0, 0.6]\n", "task.x0"),
        ('[controller]\nkind = "pid"\n', "controller.kind"),
        ('[controller]\nsaturation = "soft"\n', "controller.saturation"),
        ("[controller]\nalpha_max = 0.0\n", "controller.alpha_max"),
        ("[controller]\nkv = [-0.8, 0.8]\n", "controller.kv"),
        ("[sim]\nsubsteps = 0\n", "sim.substeps"),
        ("[sim]\nsubsteps = 1.5\n", "sim.substeps"),
        ("[sim]\ncontrol_period = -0.001\n", "sim.control_period"),
        ("[task]\nduration = 0.0\n", "task.duration"),
        ("[task]\nduration = 1.0005\n", "task.duration"),
        ("[estimate]\nmass = [-1.0, 1.0]\n", "estimate.mass"),
        ("[arm]\nlength = [0.3, -0.2]\n", "arm.length"),
        ('base = "swing-sideways"\n', "base"),
    ],
)
def test_bad_values_name_the_field(tmp_path, text, field):
    """Refused when the file is read, or (the reach, which depends on the plant) before a run."""
    with pytest.raises(musculo.MusculoError) as info:
        scenario = load(tmp_path, text)
        scenario.check_run(scenario.controller())
    message = str(info.value)
    assert field in message
    assert "\n" not in message


def test_file_problems(tmp_path):
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load(tmp_path, "[task\nx0 = 1\n")
    with pytest.raises(ScenarioError, match="does not exist"):
        musculo.load_scenario(tmp_path / "missing.toml")
    with pytest.raises(ScenarioError, match="unknown scenario 'swing-sideways'"):
        musculo.load_scenario("swing-sideways")


def test_registered_names_win_over_files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("swing-up").write_text("[task]\nxd = [0.1, 0.3]\n")
    assert musculo.load_scenario("swing-up").task.xd == (0.0, 0.4)


def test_overrides_reach_the_paper_muscles_and_refuse_unknown_paths():
    import numpy as np

    base = musculo.load_scenario("swing-up")
    longer = base.with_overrides({"muscles.a": 0.13}, "proposed")
    expected = musculo.MuscleGeometry.paper(length1=base.arm.length[0], a=0.13)
    assert longer.muscles == expected and longer.muscles != base.muscles
    # the arm's length still carries the paper geometry along
    moved = base.with_overrides({"arm.length": [0.3, 0.25]}, "proposed")
    assert moved.muscles == musculo.MuscleGeometry.paper(length1=0.3)
    assert np.isclose(moved.arm.length[0], 0.3)
    for key in ("nothing.mass", "task.x0.first", "controllers.pid.gamma"):
        with pytest.raises(musculo.ScenarioError, match=re.escape(repr(key))):
            base.with_overrides({key: 1.0}, "proposed")


def test_an_estimate_remembers_what_was_written_through_its_dict_form():
    """Left out stays left out (a user model's own inertials); written stays written, Table 3 or not."""
    from musculo.config.load import scenario_from_dict

    base = musculo.load_scenario("swing-up")
    assert base.estimate.written == frozenset()
    assert "mass" not in base.to_dict()["estimate"] and "com" not in base.to_dict()["estimate"]
    table3 = base.with_overrides({"estimate.mass": [1.678, 0.95]})
    assert table3.estimate == base.estimate and table3.estimate.written == {"mass"}
    again = scenario_from_dict(table3.to_dict())
    assert again.estimate.written == {"mass"} and again == table3
    assert again.with_overrides({"controller.gamma": 100.0}).estimate.written == {"mass"}
    other = musculo.Estimate(mass=(1.5, 1.0))
    assert other.written == {"mass"}  # differs from Table 3: written, even from Python
    assert musculo.Estimate(written=frozenset({"com"})).written == {"com"}
    with pytest.raises(musculo.ParameterError, match="estimate.written"):
        musculo.Estimate(written=frozenset({"length"}))
    assert "written" not in musculo.config.schema.TYPES["estimate"]  # no key of the file
