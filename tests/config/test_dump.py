"""Scenario files written by musculo read back to the same scenario."""

import dataclasses
import tomllib

import pytest

import musculo
from musculo.config.dump import scenario_toml, toml_text
from musculo.config.load import scenario_from_dict


@pytest.mark.parametrize("name", list(musculo.REGISTRY))
def test_every_registered_scenario_round_trips(name, tmp_path):
    scenario = musculo.REGISTRY[name]()
    path = tmp_path / "s.toml"
    path.write_text(scenario_toml(scenario, header="first line\nsecond line"))
    assert path.read_text().startswith("# first line\n# second line\n")
    assert musculo.load_scenario(path) == scenario


def test_changed_muscles_and_awkward_numbers_round_trip():
    base = musculo.load_scenario("swing-up-limit")
    muscles = dataclasses.replace(base.muscles, muscles=base.muscles.muscles[:5])
    task = dataclasses.replace(base.task, x0=(-0.1 / 3, 0.2 + 1e-12))
    odd = dataclasses.replace(base, muscles=muscles, task=task, description='quote " and ümlaut')
    text = scenario_toml(odd)
    assert text.count("[[muscles.sites]]") == 5
    assert scenario_from_dict(tomllib.loads(text)) == odd


def test_values_toml_cannot_hold_are_refused():
    with pytest.raises(musculo.MusculoError) as info:
        toml_text({"task": {"duration": float("nan")}})
    assert info.value.field == "task.duration"
    data = {"a": float("inf"), "b": [True, 2]}
    assert tomllib.loads(toml_text(data)) == data
