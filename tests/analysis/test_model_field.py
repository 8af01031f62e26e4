"""The feed-forward's field on a user's MuJoCo model and with Hill-type muscles.

The exported built-in arm, run as a user's model, must give the built-in field (its equilibria and
stiffness eigenvalues to 1e-9: MuJoCo's forces and finite differences against musculo's analytic
formulas and compiled solver); Hill-type muscles add their own force-length stiffness, which a
simulation of the feed-forward alone confirms by coming to rest where the Hill field says.
"""

import dataclasses
import json

import numpy as np
import pytest

import musculo
from musculo import Plant  # noqa: E402
from musculo.analysis.equilibrium import HillField, equilibrium
from musculo.analysis.field import field_map, gamma_map
from musculo.cli import main
from musculo.config.dump import scenario_toml
from musculo.physics.hill import hill_parameters
from musculo.physics.muscles import muscle_lengths

mujoco = pytest.importorskip("mujoco")

from musculo.mujoco.mjcf import export_mjcf  # noqa: E402

#: Agreement of MuJoCo's field (forces and five-point differences) with the built-in one.
SAME_FIELD = 1e-9
#: An estimate other than Table 3 (on a model, Table 3 means "the model's own inertials").
ESTIMATE = {"estimate.mass": [1.6, 1.0], "estimate.com": [0.15, 0.12]}


def _exported(tmp_path, scenario):
    path = tmp_path / "arm.xml"
    export_mjcf(scenario, path)
    return str(path)


@pytest.mark.parametrize(
    "name, kind, overrides, method",
    [
        ("swing-up", "feedforward", {}, "newton from theta_d"),
        ("swing-up-limit", "feedforward", {}, "newton from theta_d"),
        # the swing-down's proposed feed-forward has no equilibrium near x_d: found by the descent
        (
            "swing-down",
            "proposed",
            {"estimate.mass": [1.7, 0.95], "estimate.com": [0.158, 0.1171]},
            "descent",
        ),
    ],
)
def test_the_exported_arm_as_a_model_has_the_builtin_field(tmp_path, name, kind, overrides, method):
    sc = musculo.load_scenario(name).with_overrides({**ESTIMATE, **overrides})
    builtin = equilibrium(sc, kind)
    model = equilibrium(sc, kind, plant=Plant.mujoco(_exported(tmp_path, sc)))
    assert (
        builtin.found and model.found and model.method.startswith(method) and builtin.method == model.method
    )
    assert "the controller believes masses [" in model.summary()
    np.testing.assert_allclose(model.theta_e, builtin.theta_e, rtol=0, atol=SAME_FIELD)
    np.testing.assert_allclose(model.x_e, builtin.x_e, rtol=0, atol=SAME_FIELD)
    np.testing.assert_allclose(model.stiffness_eigs, builtin.stiffness_eigs, rtol=0, atol=SAME_FIELD)
    np.testing.assert_allclose(model.tensions, builtin.tensions, rtol=0, atol=1e-9)
    assert model.stable == builtin.stable and model.model.endswith("arm.xml") and builtin.model == ""


def test_field_model_writes_the_builtin_field(tmp_path, capsys):
    """``musculo field --model`` on the exported arm: the built-in equilibrium.json and field.csv."""
    sc = musculo.load_scenario("swing-up").with_overrides(ESTIMATE)
    toml = tmp_path / "s.toml"
    toml.write_text(scenario_toml(sc))
    model = _exported(tmp_path, sc)
    assert main(["field", str(toml), "--grid", "6", "--out", str(tmp_path / "b")]) == 0
    assert main(["field", str(toml), "--grid", "6", "--out", str(tmp_path / "m"), "--model", model]) == 0
    out = capsys.readouterr().out
    assert f"on {model}" in out
    b, m = (json.loads((tmp_path / d / "equilibrium.json").read_text()) for d in ("b", "m"))
    assert set(b) == set(m) and m["model"] == model
    for key in ("theta_e", "x_e", "stiffness_eigs", "endpoint_stiffness", "tensions", "uf"):
        np.testing.assert_allclose(m[key], b[key], rtol=0, atol=1e-8, err_msg=key)
    rows = [(tmp_path / d / "field.csv").read_text().splitlines() for d in ("b", "m")]
    assert len(rows[0]) == len(rows[1]) > 10
    for rb, rm in zip(*rows, strict=True):
        for vb, vm in zip(rb.split(","), rm.split(","), strict=True):
            try:
                assert float(vm) == pytest.approx(float(vb), abs=SAME_FIELD)
            except ValueError:
                assert vm == vb


def test_field_model_refusals_are_one_line_and_write_nothing(tmp_path, capsys):
    model = _exported(tmp_path, musculo.load_scenario("swing-up"))
    for args, needle in [
        (["--model", model, "--basin"], "--basin: not with --model"),
        (["--model", model, "--gamma-range", "50,300"], "--gamma-range: not with --model"),
        (["--end-offset", "0.1,0,0"], "--end-offset: does nothing without --model"),
        (["--model", model, "--end-offset", "0.1,0"], "--end-offset: expected X,Y,Z"),
        (["--model", str(tmp_path / "none.xml")], "--model: file"),
    ]:
        out = tmp_path / "never"
        assert main(["field", "swing-up", "--grid", "3", "--out", str(out), *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], err
        assert not out.exists()


# --------------------------------------------------------------------------
# Hill-type muscles
# --------------------------------------------------------------------------


def _hill(mapping: str):
    return musculo.load_scenario("swing-up").with_overrides(
        {"muscles.hill.force": 500.0, "controller.activation": mapping}, controller="feedforward"
    )


def _ideal(sc):
    return dataclasses.replace(
        sc, hill=None, controllers=tuple(dataclasses.replace(c, activation=None) for c in sc.controllers)
    )


def test_hill_stiffness_is_minus_the_derivative_of_the_hill_torque():
    """K of the Hill field (analytic curve slopes) against a central difference of its torque."""
    sc = _hill("proportional")
    eq = equilibrium(sc, "feedforward")
    params = hill_parameters(sc.hill, sc.arm, sc.muscles)
    for mapping in ("proportional", "inverse"):
        field = HillField(sc.arm, sc.muscles, params, eq.tensions, mapping)
        for q in (eq.theta_d, eq.theta_e, np.array([0.9, 1.7])):
            h = 1e-6
            fd = -np.column_stack(
                [(field.torque(q + h * e) - field.torque(q - h * e)) / (2 * h) for e in np.eye(2)]
            )
            np.testing.assert_allclose(field.stiffness(q), 0.5 * (fd + fd.T), rtol=1e-6, atol=1e-6)


def test_hill_muscles_move_the_field_and_a_run_comes_to_rest_where_it_says():
    """Proportional mapping: the activations are u_f / F0, so the muscles' force-length curves
    move the equilibrium 0.16 m from the ideal one and stiffen it; the feed-forward alone,
    simulated, comes to rest at the Hill equilibrium. Inverse mapping: the command holds each
    tension whatever the length, so the field is the ideal one."""
    prop = _hill("proportional")
    hill_eq, ideal_eq = equilibrium(prop, "feedforward"), equilibrium(_ideal(prop), "feedforward")
    assert hill_eq.found and np.hypot(*(hill_eq.x_e - ideal_eq.x_e)) > 0.1
    assert hill_eq.stiffness_eigs[0] > ideal_eq.stiffness_eigs[0] + 1.0
    assert hill_eq.produced is not None and np.abs(hill_eq.produced - hill_eq.tensions).max() > 1.0
    assert "Hill-type muscles produce" in hill_eq.summary()
    run = musculo.simulate(prop, "feedforward")
    assert np.hypot(*(run.x[-1] - hill_eq.x_e)) < 1e-6
    inverse = _hill("inverse")
    inv_eq = equilibrium(inverse, "feedforward")
    np.testing.assert_allclose(inv_eq.theta_e, ideal_eq.theta_e, rtol=0, atol=1e-12)
    np.testing.assert_allclose(inv_eq.stiffness_eigs, ideal_eq.stiffness_eigs, rtol=0, atol=1e-9)
    q = muscle_lengths(inverse.arm, inverse.muscles, inv_eq.theta_e)
    params = hill_parameters(inverse.hill, inverse.arm, inverse.muscles)
    field = HillField(inverse.arm, inverse.muscles, params, inv_eq.tensions, "inverse")
    np.testing.assert_allclose(field.tensions(q)[0], inv_eq.tensions, rtol=0, atol=1e-9)


def test_a_models_muscles_give_the_builtin_hill_field(tmp_path):
    """MuJoCo's muscle actuators on the exported arm: the same Hill field as musculo's curves."""
    sc = _hill("proportional").with_overrides(ESTIMATE)
    builtin = equilibrium(sc, "feedforward")
    model = equilibrium(sc, "feedforward", plant=Plant.mujoco(_exported(tmp_path, sc)))
    np.testing.assert_allclose(model.theta_e, builtin.theta_e, rtol=0, atol=SAME_FIELD)
    np.testing.assert_allclose(model.stiffness_eigs, builtin.stiffness_eigs, rtol=0, atol=SAME_FIELD)
    np.testing.assert_allclose(model.produced, builtin.produced, rtol=0, atol=1e-8)


def test_the_gamma_map_refuses_what_it_cannot_scan():
    with pytest.raises(musculo.ParameterError, match="gamma_range.*Hill-type muscles"):
        gamma_map(_hill("inverse"), "feedforward", grid=3)
    auto = musculo.load_scenario("swing-up").with_overrides(
        {"controller.internal_force": "auto"}, "feedforward"
    )
    with pytest.raises(musculo.ParameterError, match="gamma_range.*internal_force"):
        gamma_map(auto, "feedforward", grid=3)


def test_internal_force_in_the_field():
    """The equilibrium records the internal force; a map with one runs target by target."""
    sc = musculo.load_scenario("swing-up").with_overrides(
        {"controller.internal_force": "auto"}, "feedforward"
    )
    eq = equilibrium(sc, "feedforward")
    assert eq.internal_force_how == "auto" and "chose k_e" in eq.note and eq.stable
    assert np.linalg.norm(eq.internal_force) == pytest.approx(150.0 * np.sqrt(6), rel=1e-9)
    assert "internal force 'auto'" in eq.summary()
    fmap = field_map(sc, "feedforward", grid=3)
    assert len(fmap.xd) > 0 and fmap.found.any()
