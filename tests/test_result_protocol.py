"""Every result type follows one protocol: summary(), to_dict(), save(folder) -> folder, plot(path=None)."""

import inspect
import json
import math

import numpy as np
import pytest
from matplotlib.figure import Figure

import musculo
from musculo.protocol import ResultProtocol

SHORT = musculo.load_scenario("swing-up").with_overrides({"task.duration": 0.4, "controller.delay": 0.05})


def _result():
    return musculo.simulate(SHORT, "proposed")


def _batch():
    return musculo.simulate_many(SHORT, [{}, {"controller.gamma": 110.0}])


def _equilibrium():
    return musculo.equilibrium("swing-up", "feedforward")


def _field_map():
    from musculo.analysis.field import field_map

    return field_map("swing-up", "feedforward", grid=4)


def _gamma_map():
    from musculo.analysis.field import gamma_map

    return gamma_map("swing-up", "feedforward", grid=4, gamma_range=(50.0, 200.0))


def _basin_map():
    from musculo.analysis.field import basin_map

    return basin_map("swing-up", "feedforward", grid=2, duration=1.0)


def _stability():
    return musculo.stability("swing-up", "proposed")


def _loop_equilibrium():
    return musculo.stability("swing-up", "proposed").equilibrium


def _delay_margin():
    from musculo.analysis.stability import delay_margin

    return delay_margin("swing-up", "proposed", max_delay=0.35)


def _chart():
    from musculo.analysis.stability import stability_chart

    return stability_chart(
        "swing-up", "proposed", x=("controller.delay", [0.0, 0.3]), y=("controller.gamma", [125.0])
    )


def _atlas(tmp_path_factory):
    return musculo.run_atlas(
        SHORT,
        error_rates=[0.0, 0.1],
        samples=2,
        out=tmp_path_factory.mktemp("atlas"),
        progress=False,
        lanes=False,
    )


def _tuning():
    return musculo.tune("swing-up", 0.9, seed=0, budget=64)  # as tests/analysis/test_tune.py finds gains


def _chain_model(tmp_path_factory):
    pytest.importorskip("mujoco")
    from tests.mujoco.chain_models import REACH_PLANAR3, three_link_planar_xml

    path = tmp_path_factory.mktemp("chain") / "arm3.xml"
    stiff = '<muscle range="0.5 1.6" lmin="0.1" lmax="1.9" '
    path.write_text(three_link_planar_xml().replace("<muscle ", stiff))
    plant = musculo.Plant.mujoco(str(path))
    zd = tuple(REACH_PLANAR3[j] for j in plant.chain.joints)
    task = musculo.config.ChainTask(duration=0.3, theta0=tuple(z + 0.05 for z in zd), theta_d=zd)
    return plant, musculo.ChainScenario(task=task)


def _chain_result(tmp_path_factory):
    return musculo.simulate_chain(*reversed(_chain_model(tmp_path_factory)))


def _chain_field(tmp_path_factory):
    from musculo.mujoco.chain_field import chain_field

    plant, scenario = _chain_model(tmp_path_factory)
    return chain_field(plant.chain, scenario)


MAKERS = {
    "ChainResult": _chain_result,
    "ChainField": _chain_field,
    "Result": _result,
    "BatchResult": _batch,
    "Equilibrium": _equilibrium,
    "FieldMap": _field_map,
    "GammaMap": _gamma_map,
    "BasinMap": _basin_map,
    "StabilityResult": _stability,
    "DelayMargin": _delay_margin,
    "LoopEquilibrium": _loop_equilibrium,
    "StabilityChart": _chart,
    "Atlas": _atlas,
    "Tuning": _tuning,
}


@pytest.fixture(scope="module", params=sorted(MAKERS))
def made(request, tmp_path_factory):
    make = MAKERS[request.param]
    args = [tmp_path_factory] if "tmp_path_factory" in inspect.signature(make).parameters else []
    return request.param, make(*args)


def _plain(value) -> bool:
    """JSON-serialisable with no NaN smuggled in as a float the standard forbids."""
    text = json.dumps(value, allow_nan=True)
    return isinstance(json.loads(text), dict)


def test_every_result_type_follows_the_protocol(made, tmp_path):
    name, result = made
    assert type(result).__name__ == name
    assert isinstance(result, ResultProtocol)
    # the four methods, with the protocol's own parameter names
    assert list(inspect.signature(result.save).parameters)[:1] == ["folder"], name
    assert "path" in inspect.signature(result.plot).parameters, name

    text = result.summary()
    assert isinstance(text, str) and text.strip() and "\n\n\n" not in text
    assert "nan" not in text.lower().split(), text  # no bare NaN printed for a number

    data = result.to_dict()
    assert isinstance(data, dict) and data and _plain(data)

    folder = tmp_path / "deep" / name
    returned = result.save(folder)
    assert returned == folder  # the folder itself, made if missing
    written = sorted(p.name for p in folder.iterdir())
    assert written, f"{name}.save wrote nothing"
    assert not [w for w in written if w.startswith(".") or w.endswith(".tmp")], written

    fig = result.plot(path=tmp_path / f"{name}.png")
    assert isinstance(fig, Figure)
    assert (tmp_path / f"{name}.png").stat().st_size > 0
    drawn = [ln for ax in fig.axes for ln in ax.lines] + [im for ax in fig.axes for im in ax.images]
    drawn += [c for ax in fig.axes for c in ax.collections] + [b for ax in fig.axes for b in ax.patches]
    assert drawn, f"{name}.plot drew no data"


def test_the_equilibrium_saves_what_to_dict_says(tmp_path):
    eq = _equilibrium()
    eq.save(tmp_path)
    saved = json.loads((tmp_path / "equilibrium.json").read_text())
    expected = json.loads(json.dumps(eq.to_dict()))
    assert saved == expected
    assert math.isclose(saved["error_m"], eq.error_m)
    assert np.allclose(saved["x_e"], eq.x_e)
