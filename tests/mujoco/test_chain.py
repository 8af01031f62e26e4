"""Arms of any chain of joints: reading, holding, coupling, geometry, stiffness, inverse kinematics, the loop.

Every physical quantity is checked against something independent of the
code that computes it: central differences of MuJoCo's own lengths, site
positions and potential energy; MuJoCo's kinematics of the unedited model
for a held joint; a plain Python loop of ``mj_step`` for the compiled loop.
"""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import musculo  # noqa: E402
from musculo.config.chain import ChainController, ChainEstimate, ChainScenario, ChainTask  # noqa: E402
from musculo.errors import ParameterError, PlantError, ScenarioError  # noqa: E402
from musculo.mujoco.chain_geometry import ChainGeometry  # noqa: E402
from musculo.mujoco.chain_model import ChainModel  # noqa: E402
from musculo.mujoco.chain_run import design, prepare_chain  # noqa: E402

from .chain_models import (  # noqa: E402
    REACH_3D,
    REACH_COUPLED,
    REACH_HAND,
    REACH_PLANAR3,
    ball_joint_xml,
    coupled_xml,
    few_muscles_xml,
    four_joint_3d_xml,
    free_root_xml,
    hand_xml,
    three_link_planar_xml,
)


def _file(tmp_path, name, xml):
    path = tmp_path / name
    path.write_text(xml)
    return str(path)


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    folder = tmp_path_factory.mktemp("chain")
    return {
        "planar3": _file(folder, "planar3.xml", three_link_planar_xml()),
        "planar3_motors": _file(folder, "planar3m.xml", three_link_planar_xml(muscles=False)),
        "arm3d": _file(folder, "arm3d.xml", four_joint_3d_xml()),
        "coupled": _file(folder, "coupled.xml", coupled_xml()),
        "hand": _file(folder, "hand.xml", hand_xml()),
    }


def _z(chain, posture):
    return np.array([posture[j] for j in chain.joints])


# ---------------------------------------------------------------------------
# reading a model
# ---------------------------------------------------------------------------


def test_a_chain_says_its_joints_in_one_line(models):
    planar = ChainModel.load(models["planar3"])
    assert planar.joints == ("shoulder", "elbow", "wrist") and planar.chain == planar.joints
    assert planar.notes[0] == "3 joints, 0 coupled, 3 independent; 3 move the end point 'tip'"
    coupled = ChainModel.load(models["coupled"])
    assert coupled.notes[0] == "6 joints, 2 coupled, 4 independent; 4 move the end point 'tip'"
    assert coupled.coupled == ("clav_elv", "scap_rot")
    assert coupled.joints == ("shoulder_abd", "shoulder_flex", "elbow", "wrist")
    hand = ChainModel.load(models["hand"])
    # the thumb is off the chain but still a coordinate the feed-forward must balance
    assert hand.joints[-2:] == ("thumb_abd", "thumb_flex") and "thumb_abd" not in hand.chain
    assert hand.notes[0].startswith("7 joints, 0 coupled, 7 independent; 5 move the end point")


def test_holding_off_chain_joints_keeps_every_body_where_it_was(models):
    """The held copy's thumb is where MuJoCo puts the unedited thumb at the held angles."""
    angles = {"thumb_abd": 0.4, "thumb_flex": 0.9}
    held = ChainModel.load(models["hand"], hold=angles)
    assert held.joints == ("shoulder_flex", "shoulder_abd", "shoulder_rot", "elbow", "wrist")
    assert held.held == angles and "held: thumb_abd, thumb_flex" in held.notes[0]
    original = mujoco.MjModel.from_xml_path(models["hand"])
    d0, d1 = mujoco.MjData(original), mujoco.MjData(held.model)
    posture = dict(REACH_HAND, **angles)
    for j in range(original.njnt):
        d0.qpos[original.jnt_qposadr[j]] = posture[original.joint(j).name]
    d1.qpos[:] = [posture[held.model.joint(j).name] for j in range(held.model.njnt)]
    mujoco.mj_kinematics(original, d0)
    mujoco.mj_kinematics(held.model, d1)
    for body in ("thumb", "thumb_distal", "index"):
        np.testing.assert_allclose(d1.body(body).xpos, d0.body(body).xpos, atol=1e-12)
        np.testing.assert_allclose(d1.body(body).xmat, d0.body(body).xmat, atol=1e-12)
    # "off-chain" holds exactly the joints off the path to the tip, at the model's default
    off = ChainModel.load(models["hand"], hold="off-chain")
    assert off.held == {"thumb_abd": 0.0, "thumb_flex": 0.0}
    # "off-chain" and names together, as the command line writes them
    more = ChainModel.load(models["hand"], hold="off-chain, wrist")
    assert set(more.held) == {"thumb_abd", "thumb_flex", "wrist"} and "wrist" not in more.joints


@pytest.mark.parametrize(
    "xml, kwargs, match",
    [
        (ball_joint_xml, {}, r"joint 'shoulder' is a ball joint in the chain"),
        (free_root_xml, {}, r"joint 'root' is a free joint"),
        (few_muscles_xml, {}, r"2 muscles for 3 independent joints"),
        (coupled_xml, {"hold": ["clav_elv"]}, r"'clav_elv' is coupled to 'shoulder_abd'.*hold both"),
        (coupled_xml, {"hold": ["shoulder_abd"]}, r"'shoulder_abd' is coupled to 'clav_elv'"),
        (hand_xml, {"hold": ["pinky"]}, r"no joint 'pinky'"),
        (hand_xml, {"end_site": "nose"}, r"no site 'nose'"),
    ],
)
def test_models_musculo_cannot_drive_are_refused_naming_the_joint(tmp_path, xml, kwargs, match):
    path = _file(tmp_path, "bad.xml", xml())
    with pytest.raises(PlantError, match=match):
        ChainModel.load(path, **kwargs)


def test_a_planar_scenario_on_a_chain_plant_is_refused_saying_why(models):
    plant = musculo.Plant.mujoco(models["planar3"])
    assert plant.is_chain and plant.chain.n == 3
    with pytest.raises(PlantError, match=r"2 hinge joints.*it runs a chain scenario"):
        musculo.simulate("swing-up", plant=plant)
    # an option of the planar reading keeps its refusal; with hold, the chain says it is planar-only
    with pytest.raises(PlantError, match="expected exactly 2 hinge joints"):
        musculo.Plant.mujoco(models["planar3"], allow_horizontal=True)
    with pytest.raises(PlantError, match="allow_horizontal: only for a planar two-hinge model"):
        musculo.Plant.mujoco(models["planar3"], allow_horizontal=True, hold=())


# ---------------------------------------------------------------------------
# geometry and statics against central differences
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("name, posture", [("coupled", REACH_COUPLED[0]), ("arm3d", REACH_3D[1])])
def test_moment_arms_jacobian_and_gravity_are_derivatives_of_lengths_position_and_energy(
    models, name, posture
):
    chain = ChainModel.load(models[name])
    G = ChainGeometry(chain)
    z = _z(chain, posture)
    s = G.statics(z)
    h = 1e-6
    model, data = chain.model, mujoco.MjData(chain.model)

    def energy(zz):
        data.qpos[:] = G.qpos(zz)
        mujoco.mj_kinematics(model, data)
        return -sum(model.body_mass[b] * model.opt.gravity @ data.xipos[b] for b in range(model.nbody))

    for k in range(G.n):
        e = np.zeros(G.n)
        e[k] = h
        hi, lo = G.statics(z + e), G.statics(z - e)
        np.testing.assert_allclose(s.W[k], -(hi.lengths - lo.lengths) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(s.J[:, k], (hi.x - lo.x) / (2 * h), atol=1e-8)
        assert s.g[k] == pytest.approx((energy(z + e) - energy(z - e)) / (2 * h), abs=1e-6)
    # the coupled joints sit where their equalities put them: MuJoCo sees no violation
    if chain.coupled:
        data.qpos[:] = G.qpos(z)
        mujoco.mj_forward(model, data)
        rows = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        assert rows.sum() == 2 and np.abs(data.efc_pos[rows]).max() < 1e-12


def test_stiffness_terms_are_minus_the_derivative_of_the_net_torque_with_activations_held(models):
    chain = ChainModel.load(models["coupled"])
    G = ChainGeometry(chain)
    z = _z(chain, REACH_COUPLED[0])
    s = G.statics(z)
    rng = np.random.default_rng(3)
    acts = rng.uniform(0.05, 0.6, chain.m)
    u = s.passive + acts * s.active
    K0, Ku = G.stiffness_terms(z)
    K = K0 + np.tensordot(u, Ku, axes=1)

    def net_torque(zz):
        t = G.statics(zz)
        return t.W @ (t.passive + acts * t.active) - t.g

    h = 1e-5
    fd = np.column_stack(
        [
            -(net_torque(z + h * np.eye(G.n)[k]) - net_torque(z - h * np.eye(G.n)[k])) / (2 * h)
            for k in range(G.n)
        ]
    )
    np.testing.assert_allclose(K, fd, rtol=1e-4, atol=1e-4 * np.abs(fd).max())


def test_inverse_kinematics_reaches_the_target_inside_the_ranges_closest_to_the_start(models):
    chain = ChainModel.load(models["coupled"])
    G = ChainGeometry(chain)
    known = _z(chain, REACH_COUPLED[0])
    target = G.end_point(known)
    start = known + np.array([0.15, -0.1, 0.2, 0.1])
    found = G.inverse_kinematics(target, start)
    np.testing.assert_allclose(G.end_point(found), target, atol=1e-6)
    assert np.all(found >= G.lower - 1e-12) and np.all(found <= G.upper + 1e-12)
    # redundant (4 joints for 3 coordinates): no farther from the start than the posture we know
    assert np.linalg.norm(found - start) <= np.linalg.norm(known - start) + 1e-9
    with pytest.raises(PlantError, match=r"task.xd: no posture inside the joint ranges.*mm away"):
        G.inverse_kinematics(target + np.array([0.0, 0.0, 5.0]), start)
    # a planar chain: its plane's normal is no constraint (its row of J is zero), a target off the plane
    # is refused by its distance
    planar = ChainGeometry(ChainModel.load(models["planar3"]))
    z = _z(planar.chain, REACH_PLANAR3)
    moved = planar.end_point(z) + np.array([0.02, 0.0, -0.01])
    np.testing.assert_allclose(planar.end_point(planar.inverse_kinematics(moved, z)), moved, atol=1e-9)
    with pytest.raises(PlantError, match=r"closest found 30 mm away"):
        planar.inverse_kinematics(planar.end_point(z) + np.array([0.0, 0.03, 0.0]), z)


# ---------------------------------------------------------------------------
# scenarios
# ---------------------------------------------------------------------------


def test_chain_scenarios_refuse_what_cannot_mean_anything():
    with pytest.raises(ParameterError, match=r"task.xd: expected 3 numbers"):
        ChainTask(xd=(0.1, 0.2))
    with pytest.raises(ScenarioError, match="one of them"):
        ChainTask(xd=(0.1, 0.2, 0.3), theta_d={"elbow": 1.0})
    with pytest.raises(ParameterError, match="controller.activation_range"):
        ChainController(activation_range=(0.9, 0.1))
    with pytest.raises(ParameterError, match="controller.feedback"):
        ChainController(feedback="camera")
    with pytest.raises(ScenarioError, match=r"controller.kpp: unknown key"):
        ChainScenario.from_dict({"task": {"xd": [0, 0, 1]}, "controller": {"kpp": 1}})
    with pytest.raises(ParameterError, match=r"task.theta0: expected 1 to 256"):
        ChainTask(theta0=[0.0] * 300, xd=(0, 0, 1))


def test_postures_are_checked_against_the_model_by_joint_name(models):
    chain = ChainModel.load(models["coupled"])
    base = ChainScenario(
        task=ChainTask(theta_d={"elbow": 1.2}), controller=ChainController(internal_force="zero")
    )
    for theta_d, match in (
        (
            {"clav_elv": 0.1},
            r"task.theta_d.clav_elv: 'clav_elv' is not one of the independent joints.*coupled",
        ),
        ({"elbow": 3.0}, r"task.theta_d: joint 'elbow' at 3 rad is outside its range"),
        ([0.1, 0.2], r"task.theta_d: expected 4 angles"),
    ):
        scenario = dataclasses.replace(base, task=ChainTask(theta_d=theta_d))
        with pytest.raises(
            ParameterError if "expected" in match or "not one" in match else PlantError, match=match
        ):
            design(chain, scenario)


# ---------------------------------------------------------------------------
# the compiled loop against plain Python stepping
# ---------------------------------------------------------------------------


def _python_loop(prepared, chain):
    """The loop's controller and plant written plainly with MuJoCo's Python API (tension sources)."""
    m = prepared.model
    d = mujoco.MjData(m)
    G = ChainGeometry(chain, m)
    d.qpos[:] = G.qpos(prepared.design.z0)
    mujoco.mj_forward(m, d)
    c = prepared.control
    L = c.delay + 1
    frames = []
    integral = np.zeros(len(c.yd))
    xs = []
    for k in range(prepared.samples + 1):
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_tendon(m, d)
        mujoco.mj_transmission(m, d)
        x = d.site_xpos[G.site].copy()
        jacp = np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jacp, None, G.site)
        z = d.qpos[G.qadr].copy()
        T = G.coupling(z)
        J = jacp @ T
        moment = np.zeros((m.nu, m.nv))
        mujoco.mju_sparse2dense(moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
        W = -(moment @ T).T
        xs.append(x)
        frame = (x, J @ d.qvel[G.dadr], np.linalg.pinv(W) @ J.T)
        frames.append(frame if k else (x, np.zeros(3), frame[2]))
        y, dy, jhat = frames[k - c.delay] if k >= c.delay else frames[0]
        e = y - c.yd
        alpha = c.uf - jhat @ (c.kp * e + c.kv * dy + c.ki * integral)
        integral += c.period * e
        alpha = np.maximum(alpha, 0.0)
        if k == prepared.samples:
            break
        d.ctrl[:] = -alpha
        for _ in range(c.substeps):
            mujoco.mj_step(m, d)
    assert L == c.delay + 1
    return np.array(xs)


@pytest.mark.parametrize("integrator", ["RK4", "Euler"])
def test_the_compiled_loop_is_the_controller_on_mujoco_written_plainly(models, integrator, tmp_path):
    """RK4: the measurement computed on its own; Euler: mj_step1's, with mj_step2 to finish the step."""
    xml = three_link_planar_xml(muscles=False).replace('integrator="RK4"', f'integrator="{integrator}"')
    chain = ChainModel.load(_file(tmp_path, "arm.xml", xml))
    G = ChainGeometry(chain)
    zd = _z(chain, REACH_PLANAR3)
    scenario = ChainScenario(
        task=ChainTask(duration=0.3, theta0=tuple(zd + np.array([0.1, -0.15, 0.1])), theta_d=tuple(zd)),
        controller=ChainController(kp=(40.0,), kv=(3.0,), ki=(5.0,), delay=0.01, internal_force="zero"),
    )
    with pytest.warns(musculo.SetupWarning, match="a negative tension"):
        prepared = prepare_chain(chain, scenario, say=False)
    assert prepared.control.delay == 5
    result = prepared.run()
    expected = _python_loop(prepared, chain)
    np.testing.assert_allclose(result.x, expected, rtol=0, atol=1e-10)
    np.testing.assert_allclose(result.xd, G.end_point(zd), atol=1e-12)
    assert not result.diverged and result.metrics()["final_error_m"] < result.metrics()["max_error_m"]


# ---------------------------------------------------------------------------
# the feed-forward on muscles: balance, "auto", held against inverse activations
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def stiff_planar(tmp_path_factory):
    """The three-link arm with muscles of short fibres (normalised lengths 0.5-1.6 over their range).

    Their force-length curves are steep enough for a positive stiffness: "auto" finds one.
    """
    xml = three_link_planar_xml().replace("<muscle ", '<muscle range="0.5 1.6" lmin="0.1" lmax="1.9" ')
    return ChainModel.load(_file(tmp_path_factory.mktemp("stiff"), "stiff.xml", xml))


def _held_scenario(chain, **controller):
    zd = _z(chain, REACH_PLANAR3)
    return ChainScenario(
        task=ChainTask(duration=1.0, theta0=tuple(zd + np.array([0.06, -0.06, 0.06])), theta_d=tuple(zd)),
        controller=ChainController(kind="feedforward", **controller),
    )


def test_auto_balances_the_arm_within_the_bounds_and_its_stiffness_is_what_it_reports(stiff_planar):
    chain = stiff_planar
    d = design(chain, _held_scenario(chain))
    G = ChainGeometry(chain)
    s = G.statics(d.zd)
    np.testing.assert_allclose(s.W @ d.uf, s.g, atol=1e-6 * np.abs(s.g).max())
    assert np.all(d.uf >= s.passive - 1e-6) and np.all(d.uf <= s.passive + s.active + 1e-6)
    assert d.lam_min > 1.0 and "stiffest balanced feed-forward" in d.optimum
    # the reported eigenvalue is the stiffness of the held activations, by central differences
    acts = d.activations

    def net(zz):
        t = G.statics(zz)
        return t.W @ (t.passive + acts * t.active) - t.g

    h = 1e-5
    K = np.column_stack([-(net(d.zd + h * e) - net(d.zd - h * e)) / (2 * h) for e in np.eye(G.n)])
    assert np.linalg.eigvalsh((K + K.T) / 2)[0] == pytest.approx(d.lam_min, rel=1e-3)


def test_held_activations_keep_the_muscles_stiffness_and_inverse_ones_lose_it(stiff_planar):
    """The feed-forward alone from 0.06 rad off: held activations bring the arm back, converted do not."""
    chain = stiff_planar
    held = prepare_chain(chain, _held_scenario(chain, activation="held"), say=False).run()
    inverse = prepare_chain(chain, _held_scenario(chain, activation="inverse"), say=False).run()
    e_held, e_inv = held.metrics()["final_error_m"], inverse.metrics()["final_error_m"]
    assert e_held < 0.2 * held.metrics()["max_error_m"], e_held
    assert e_inv > 5 * e_held, (e_held, e_inv)
    # started at the target, the held feed-forward with exact masses keeps the arm there (MuJoCo's balance)
    at_target = dataclasses.replace(
        _held_scenario(chain), task=ChainTask(duration=0.5, theta0=tuple(held.zd), theta_d=tuple(held.zd))
    )
    still = prepare_chain(chain, at_target, say=False).run()
    assert still.metrics()["max_error_m"] < 1e-4, still.metrics()


def test_a_joint_off_the_chain_that_muscles_cannot_hold_is_named_with_the_remedy(models):
    chain = ChainModel.load(models["hand"])
    arm = {k: v for k, v in REACH_HAND.items() if not k.startswith("thumb")}
    with pytest.raises(PlantError, match=r"out of reach at thumb_abd.*thumb_flex.*--hold off-chain"):
        design(chain, ChainScenario(task=ChainTask(theta_d=arm)))


def test_auto_refuses_when_no_internal_force_makes_the_stiffness_positive(models):
    chain = ChainModel.load(models["planar3"])
    with pytest.raises(
        PlantError, match=r"controller.internal_force: no internal force.*smallest eigenvalue -"
    ):
        design(chain, _held_scenario(chain))


def test_musculo_run_on_a_chain_model_writes_its_files_and_refuses_a_planar_scenario(
    models, tmp_path, capsys
):
    from musculo.cli import main

    scenario = tmp_path / "reach.toml"
    scenario.write_text(
        "[task]\nduration = 0.2\n[task.theta_d]\nshoulder = 0.4\nelbow = 0.9\nwrist = -0.3\n"
        '[controller]\nkind = "proposed"\ninternal_force = "zero"\ndelay = 0.02\n'
    )
    out = tmp_path / "out"
    code = main(
        ["run", str(scenario), "--plant", "mujoco", "--model", models["planar3_motors"], "-o", str(out)]
    )
    assert code == 0
    metrics = __import__("json").loads((out / "metrics.json").read_text())
    assert metrics["joints"] == ["shoulder", "elbow", "wrist"] and metrics["metrics"]["status"] == "finished"
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header.startswith("t_s,shoulder_rad,elbow_rad,wrist_rad,x_m,y_m,z_m,error_m,v,SF_N")
    capsys.readouterr()
    code = main(
        [
            "run",
            "swing-up",
            "--plant",
            "mujoco",
            "--model",
            models["planar3_motors"],
            "-o",
            str(tmp_path / "o2"),
        ]
    )
    assert code != 0 and not (tmp_path / "o2").exists()
    assert "'swing-up' is a planar scenario" in capsys.readouterr().err


def test_the_output_limit_puts_the_most_active_muscle_at_full_activation_and_no_further(stiff_planar):
    """v < 1 only where some activation would pass 1; there the largest is exactly 1 (held: linear in v)."""
    chain = stiff_planar
    scenario = _held_scenario(chain)
    scenario = dataclasses.replace(
        scenario,
        controller=ChainController(kind="proposed", kp=(4000.0,), kv=(60.0,), ki=(0.0,), delay=0.004),
    )
    result = prepare_chain(chain, scenario, say=False).run()
    limited = result.v < 1.0
    assert limited.sum() > 5 and not result.diverged
    np.testing.assert_allclose(result.ctrl[limited].max(axis=1), 1.0, rtol=0, atol=1e-9)
    assert result.ctrl.max() <= 1.0 and result.ctrl[~limited].max() <= 1.0


def test_the_field_finds_where_the_feedforward_rests_with_wrong_masses(stiff_planar, tmp_path):
    """Exact masses: it rests at the target. 20 % heavy estimates: it rests elsewhere, where MuJoCo agrees."""
    from musculo.mujoco.chain_field import chain_field

    chain = stiff_planar
    exact = chain_field(chain, _held_scenario(chain))
    assert exact.found and exact.error_m < 1e-9 and exact.stable
    assert exact.eigenvalues[0] == pytest.approx(exact.design.lam_min, rel=1e-3)
    heavy = chain_field(
        chain, dataclasses.replace(_held_scenario(chain), estimate=ChainEstimate(mass_scale=1.2))
    )
    assert heavy.found and heavy.error_m > 1e-3
    # the rest posture is an equilibrium of the real dynamics: the feed-forward alone, started there, stays
    scenario = dataclasses.replace(
        _held_scenario(chain),
        estimate=ChainEstimate(mass_scale=1.2),
        task=ChainTask(duration=0.5, theta0=tuple(heavy.z_rest), theta_d=tuple(heavy.design.zd)),
    )
    still = prepare_chain(chain, scenario, say=False).run()
    assert np.abs(still.z - heavy.z_rest).max() < 1e-5
    assert heavy.save(tmp_path / "f") == tmp_path / "f"
    saved = __import__("json").loads((tmp_path / "f" / "field.json").read_text())
    assert saved["found"] and saved["error_m"] == pytest.approx(heavy.error_m)
    assert heavy.plot().axes[0].patches


def test_a_held_joint_named_in_theta0_is_held_at_that_start_angle(models):
    from musculo.mujoco.chain_run import held_at_start

    chain = ChainModel.load(models["hand"], hold="off-chain")
    arm = {k: v for k, v in REACH_HAND.items() if not k.startswith("thumb")}
    scenario = ChainScenario(task=ChainTask(theta0={**arm, "thumb_abd": 0.4}, theta_d=arm))
    held, rest = held_at_start(chain, scenario)
    assert held.held == {"thumb_abd": 0.4, "thumb_flex": 0.0} and "thumb_abd" not in rest.task.theta0
    assert held_at_start(held, rest) == (held, rest)  # nothing left to hold anew


def test_a_target_where_contacts_act_is_refused_naming_them(tmp_path):
    """A wall that the forearm's capsule touches at the reach posture: the balance would leave it out."""
    chain = ChainModel.load(_file(tmp_path, "free.xml", three_link_planar_xml()))
    G = ChainGeometry(chain)
    z = _z(chain, REACH_PLANAR3)
    tip = G.statics(z).x  # a box around the tip at the reach posture
    wall = f'<geom name="wall" type="box" size="0.05 0.2 0.05" pos="{tip[0]} 0 {tip[2]}" contype="1"'
    xml = three_link_planar_xml().replace("<worldbody>", f'<worldbody>{wall} conaffinity="1"/>', 1)
    xml = xml.replace('<geom contype="0" conaffinity="0"', '<geom contype="1" conaffinity="1"')
    walled = ChainModel.load(_file(tmp_path, "walled.xml", xml))
    with pytest.raises(PlantError, match=r"task: contacts act at the target posture \(.*wall.*mm deep"):
        design(walled, ChainScenario(task=ChainTask(theta_d=REACH_PLANAR3)))


def test_the_reach_environment_holds_the_arm_with_the_feedforward_activations(stiff_planar):
    """MyoSuite's reach convention: the held u_f as constant actions keeps the tip solved to the end."""
    gymnasium = pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env

    from musculo.envs import ChainReachEnv, ResetNeeded

    chain = stiff_planar
    plant = musculo.Plant.mujoco(chain.path, hold=())
    zd = tuple(_z(chain, REACH_PLANAR3))
    scenario = ChainScenario(task=ChainTask(duration=0.2, theta0=zd, theta_d=zd))
    env = ChainReachEnv(scenario, plant)
    with pytest.raises(ResetNeeded):
        env.step(env.action_space.sample())
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert info["solved"] and info["reach_dist"] < 1e-12 and obs.shape == env.observation_space.shape
    action = env.design.activations
    steps, truncated, terminated = 0, False, False
    while not (truncated or terminated):
        obs, reward, terminated, truncated, info = env.step(action)
        steps += 1
        assert info["solved"] and reward == pytest.approx(8.0 - info["reach_dist"])
    assert truncated and steps == 100
    with pytest.raises(musculo.ParameterError, match="action: expected 10 controls"):
        env.reset()
        env.step(np.zeros(3))
    assert isinstance(env, gymnasium.Env)


@pytest.mark.parametrize(
    "call",
    [
        lambda plant, out: musculo.simulate_many("swing-up", [{}], plant=plant),
        lambda plant, out: musculo.equilibrium("swing-up", plant=plant),
        lambda plant, out: musculo.stability("swing-up", plant=plant),
        lambda plant, out: musculo.tune("swing-up", 1.0, plant=plant),
        lambda plant, out: musculo.run_atlas("swing-up", error_rates=[0.1], samples=2, out=out, plant=plant),
    ],
    ids=["simulate_many", "equilibrium", "stability", "tune", "run_atlas"],
)
def test_the_planar_functions_refuse_a_chain_plant_before_running_anything(models, tmp_path, call):
    plant = musculo.Plant.mujoco(models["planar3"])
    with pytest.raises(PlantError, match=r"expected exactly 2 hinge joints.*it runs a chain scenario"):
        call(plant, tmp_path / "atlas")
    assert not (tmp_path / "atlas").exists()


def test_the_live_controller_driving_mujoco_is_the_compiled_loop_without_delay(stiff_planar):
    """One sample per call, from Python, on MuJoCo: the same trajectory as the compiled loop at D = 0."""
    from musculo.mujoco.chain_live import ChainLiveController

    chain = stiff_planar
    scenario = dataclasses.replace(
        _held_scenario(chain), controller=ChainController(kp=(300.0,), kv=(20.0,), ki=(50.0,), delay=0.0)
    )
    scenario = dataclasses.replace(scenario, task=dataclasses.replace(scenario.task, duration=0.3))
    prepared = prepare_chain(chain, scenario, say=False)
    expected = prepared.run()
    live = ChainLiveController(chain, scenario)
    m = prepared.model
    data = mujoco.MjData(m)
    G = ChainGeometry(chain, m)
    data.qpos[:] = G.qpos(prepared.design.z0)
    data.act[:] = np.clip(prepared.design.activations, 0.0, 1.0)
    mujoco.mj_forward(m, data)
    xs = []
    for _ in range(prepared.samples + 1):
        mujoco.mj_kinematics(m, data)
        xs.append(data.site_xpos[G.site].copy())
        out = live.step(data.qpos[G.qadr], data.qvel[G.dadr])
        data.ctrl[:] = out.activation
        for _ in range(prepared.control.substeps):
            mujoco.mj_step(m, data)
    np.testing.assert_allclose(np.array(xs), expected.x, rtol=0, atol=1e-9)
    with pytest.raises(ParameterError, match=r"z: expected 3 numbers"):
        live.step([0.1, 0.2], [0.0, 0.0, 0.0])


def test_a_muscle_control_range_above_zero_is_the_lowest_activation_of_the_design_and_the_loop(tmp_path):
    """MyoSuite's muscles take controls in [0.001, 1]: the balance counts the floor's force, or it drifts."""
    stiff = '<muscle ctrllimited="true" ctrlrange="0.05 1" range="0.5 1.6" lmin="0.1" lmax="1.9" '
    chain = ChainModel.load(_file(tmp_path, "floor.xml", three_link_planar_xml().replace("<muscle ", stiff)))
    zd = tuple(_z(chain, REACH_PLANAR3))
    scenario = ChainScenario(
        task=ChainTask(duration=1.0, theta0=zd, theta_d=zd), controller=ChainController(kind="feedforward")
    )
    d = design(chain, scenario)
    assert d.activations.min() >= 0.05 - 1e-9
    result = prepare_chain(chain, scenario, say=False).run()
    assert result.ctrl.min() >= 0.05 - 1e-12
    assert result.metrics()["max_error_m"] < 1e-5, result.metrics()


def test_the_field_map_over_two_joints_agrees_with_the_field_at_each_target(stiff_planar, tmp_path):
    from musculo.cli import main
    from musculo.mujoco.chain_field import chain_field
    from musculo.mujoco.chain_map import chain_field_map

    chain = stiff_planar
    scenario = _held_scenario(chain)
    seen = []
    fmap = chain_field_map(
        chain, scenario, joints=("elbow", "wrist"), grid=3, progress=lambda d, n: seen.append((d, n))
    )
    assert seen[-1] == (9, 9) and fmap.lam_min.shape == (3, 3)
    # one point again, by the field alone
    zd = np.array(_z(chain, REACH_PLANAR3))
    zd[1], zd[2] = fmap.a[2], fmap.b[0]
    one = chain_field(chain, dataclasses.replace(scenario, task=ChainTask(theta_d=tuple(zd))))
    assert "2,0" not in fmap.reasons and fmap.lam_min[2, 0] == pytest.approx(one.design.lam_min, rel=1e-9)
    with pytest.raises(ParameterError, match="joints: 'clavicle' is not one of the independent joints"):
        chain_field_map(chain, scenario, joints=("elbow", "clavicle"))
    with pytest.raises(ParameterError, match="grid: expected a whole number from 2 to 50"):
        chain_field_map(chain, scenario, joints=("elbow", "wrist"), grid=500)
    toml = tmp_path / "s.toml"
    toml.write_text("[task]\n[task.theta_d]\nshoulder = 0.4\nelbow = 0.9\nwrist = -0.3\n")
    out = tmp_path / "f"
    args = ["field", str(toml), "--plant", "mujoco", "--model", chain.path, "-o", str(out), "--quiet"]
    assert main([*args, "--map-joints", "elbow,wrist", "--grid", "2"]) == 0
    assert {p.name for p in out.iterdir()} == {"field.json", "field.png", "field_map.json", "field_map.png"}


def test_a_chain_sweep_writes_each_run_as_simulated_and_resumes_where_it_stopped(stiff_planar, tmp_path):
    from musculo.files import locked
    from musculo.sweep.chain_sweep import run_chain_sweep

    chain = stiff_planar
    plant = musculo.Plant.mujoco(chain.path, hold=())
    scenario = dataclasses.replace(
        _held_scenario(chain), task=dataclasses.replace(_held_scenario(chain).task, duration=0.3)
    )
    grid = {"estimate.mass_scale": [0.9, 1.1], "controller.kind": ["feedforward", "proposed"]}
    whole = run_chain_sweep(scenario, grid, plant=plant, out=tmp_path / "whole.csv", progress=False)
    assert [r["index"] for r in whole] == [0, 1, 2, 3]
    for row in whole:
        alone = musculo.simulate_chain(
            scenario.with_overrides(
                {"estimate.mass_scale": row["estimate.mass_scale"], "controller.kind": row["controller.kind"]}
            ),
            plant,
        )
        assert row["final_error_m"] == pytest.approx(alone.metrics()["final_error_m"], rel=1e-12)

    class Stop(Exception):
        pass

    def stop_after_two(done, total):
        if done == 2:
            raise Stop

    out = tmp_path / "resumed.csv"
    with pytest.raises(Stop):
        run_chain_sweep(scenario, grid, plant=plant, out=out, chunk=1, workers=1, progress=stop_after_two)
    assert len(out.read_text().splitlines()) == 3  # the header and the two finished runs
    resumed = run_chain_sweep(scenario, grid, plant=plant, out=out, chunk=1, progress=False)
    assert out.read_text() == (tmp_path / "whole.csv").read_text() and resumed == whole
    with locked(out):
        with pytest.raises(musculo.ResultsFileError):
            run_chain_sweep(scenario, grid, plant=plant, out=out, progress=False)
    with pytest.raises(ScenarioError, match=r"controller.kpp: run 0: not a key"):
        run_chain_sweep(scenario, {"controller.kpp": [1.0]}, plant=plant, out=tmp_path / "bad.csv")
    assert not (tmp_path / "bad.csv").exists()


def test_a_chain_sweep_says_how_its_designing_goes_before_the_runs(stiff_planar, tmp_path, monkeypatch):
    """Designing every run first can take minutes ("auto" per draw): its progress is said, as runs' is."""
    import musculo.sweep.chain_sweep as chain_sweep

    lines = []

    class Every(chain_sweep.StderrProgress):  # a line at every call: the moments do not depend on the clock
        def __init__(self, label, **kw):
            super().__init__(label, **{**kw, "every": 0.0, "say": lines.append})

    monkeypatch.setattr(chain_sweep, "StderrProgress", Every)
    plant = musculo.Plant.mujoco(stiff_planar.path, hold=())
    scenario = dataclasses.replace(
        _held_scenario(stiff_planar),
        task=dataclasses.replace(_held_scenario(stiff_planar).task, duration=0.1),
    )
    grid = {"estimate.mass_scale": [0.9, 1.0, 1.1]}
    chain_sweep.run_chain_sweep(scenario, grid, plant=plant, out=tmp_path / "s.csv", chunk=1, workers=1)
    designed = [line for line in lines if ": designed: " in line]
    assert [line.split(": designed: ")[1].split(" runs")[0] for line in designed] == ["1/3", "2/3", "3/3"]
    first_run = next(i for i, line in enumerate(lines) if ": designed: " not in line)
    assert first_run > lines.index(designed[-1])


def test_a_believed_centre_of_mass_is_the_gravity_of_a_model_written_with_it(stiff_planar, tmp_path):
    """estimate.com moves one body's centre of mass in the controller's model: its g_hat is that model's g."""
    chain = stiff_planar
    scenario = dataclasses.replace(
        _held_scenario(chain), estimate=ChainEstimate(com={"link2": [0.2, 0.0, 0.01]})
    )
    d = design(chain, scenario)
    xml = (
        Path(chain.path)
        .read_text()
        .replace('<inertial pos="0.15 0 0" mass="1.2"', '<inertial pos="0.2 0 0.01" mass="1.2"')
    )
    assert xml != Path(chain.path).read_text()
    written = ChainModel.load(_file(tmp_path, "moved.xml", xml))
    np.testing.assert_allclose(d.g_hat, ChainGeometry(written).statics(d.zd).g, rtol=1e-12, atol=1e-12)
    assert not np.allclose(d.g_hat, ChainGeometry(chain).statics(d.zd).g)
    with pytest.raises(ParameterError, match=r"estimate.com.nose: no body 'nose'"):
        design(chain, dataclasses.replace(scenario, estimate=ChainEstimate(com={"nose": [0, 0, 0]})))
    with pytest.raises(ParameterError, match=r"estimate.com.link2: expected \[x, y, z\]"):
        ChainEstimate(com={"link2": [0.1, 0.2]})


def test_a_chain_atlas_draws_per_body_errors_reproducibly_and_counts_what_holds(stiff_planar, tmp_path):
    from musculo.sweep.chain_atlas import run_chain_atlas

    chain = stiff_planar
    plant = musculo.Plant.mujoco(chain.path, hold=())
    zd = tuple(_z(chain, REACH_PLANAR3))
    scenario = ChainScenario(task=ChainTask(duration=0.3, theta0=zd, theta_d=zd))
    args = dict(plant=plant, error_rates=[0.0, 0.3], samples=2, tolerance=1e-3, progress=False)
    atlas = run_chain_atlas(scenario, out=tmp_path / "a", **args)
    files = {p.name for p in (tmp_path / "a").iterdir()}
    assert len(atlas.rows) == 8 and files == {"runs.csv", "summary.csv", "atlas.json"}
    exact = [r for r in atlas.rows if r["error_rate"] == 0.0]
    assert all(r["estimate.mass_scale.link2"] == 1.0 for r in exact)
    held = atlas.held
    assert held["proposed", 0.3][0] == 1.0 and held["feedforward", None][0] == 1.0  # started at the target
    assert atlas.permissible["proposed", 0.3] in (0.0, 0.3)
    wrong = [r["estimate.mass_scale.link2"] for r in atlas.rows if r["error_rate"] == 0.3]
    assert all(0.7 <= f <= 1.3 for f in wrong) and len(set(wrong)) == 2  # one draw per sample, both kinds
    again = run_chain_atlas(scenario, out=tmp_path / "b", **args)
    assert (tmp_path / "b" / "runs.csv").read_text() == (tmp_path / "a" / "runs.csv").read_text()
    assert again.held == atlas.held and again.median_error_m == atlas.median_error_m
    assert "rate" in atlas.summary() and atlas.plot().axes[0].lines
    with pytest.raises(ScenarioError, match="error_rates: give error rates in"):
        run_chain_atlas(scenario, out=tmp_path / "c", **{**args, "error_rates": [1.5]})
    assert not (tmp_path / "c").exists()


def test_a_chain_atlas_row_holds_the_believed_model_its_run_used(stiff_planar, tmp_path):
    """Each row's masses and centres of mass rebuild the run: its g_hat is the gravity of that model."""
    from musculo.sweep.chain_atlas import drawn_bodies, run_chain_atlas

    chain = stiff_planar
    plant = musculo.Plant.mujoco(chain.path, hold=())
    zd = tuple(_z(chain, REACH_PLANAR3))
    scenario = ChainScenario(task=ChainTask(duration=0.1, theta0=zd, theta_d=zd))
    atlas = run_chain_atlas(
        scenario, plant=plant, error_rates=[0.0, 0.3], samples=1, controllers=["proposed"],
        out=tmp_path / "a", progress=False,
    )  # fmt: skip
    bodies, offsets = drawn_bodies(chain)
    assert bodies == ("link1", "link2", "link3") and np.all(np.abs(offsets[:, 0]) > 0)
    true_g = ChainGeometry(chain).statics(np.array(zd)).g
    for row in atlas.rows:
        drawn = {k: row[k] for k in row if k.startswith("estimate.")}
        d = design(chain, scenario.with_overrides(drawn))
        # the believed model written out by hand from the row's factors
        model = copy.deepcopy(chain.model)
        for i, b in enumerate(bodies):
            k = model.body(b).id
            model.body_mass[k] *= row[f"estimate.mass_scale.{b}"]
            model.body_inertia[k] *= row[f"estimate.mass_scale.{b}"]
            model.body_ipos[k] = offsets[i] * row[f"com_scale.{b}"]
            np.testing.assert_allclose(row[f"estimate.com.{b}"], model.body_ipos[k], rtol=1e-15)
        np.testing.assert_allclose(d.g_hat, ChainGeometry(chain, model).statics(d.zd).g, rtol=1e-12)
        if row["error_rate"] == 0.0:
            assert all(row[f"com_scale.{b}"] == 1.0 for b in bodies)
            np.testing.assert_array_equal(d.g_hat, true_g)  # rate 0 is the model itself
        else:
            scales = [row[f"com_scale.{b}"] for b in bodies]
            assert all(0.7 <= f <= 1.3 for f in scales) and len(set(scales)) == 3
            assert np.max(np.abs(d.g_hat - true_g)) > 1e-3 * np.max(np.abs(true_g))
            # masses alone do not give this run's g_hat: the centres of mass moved too
            masses = {k: v for k, v in drawn.items() if k.startswith("estimate.mass_scale.")}
            assert not np.allclose(design(chain, scenario.with_overrides(masses)).g_hat, d.g_hat)
        alone = musculo.simulate_chain(
            scenario.with_overrides({**drawn, "controller.kind": "proposed"}), plant
        )
        assert row["final_error_m"] == pytest.approx(alone.metrics()["final_error_m"], rel=1e-12)


def test_a_chain_atlas_runs_each_draw_with_each_delay_and_summarises_each(
    stiff_planar, tmp_path, capsys, monkeypatch
):
    """The proposed controller runs every draw at every delay; the feed-forward (it measures nothing) once.

    Each draw is designed once ("auto" is a semidefinite programme): the delays and the kinds share it.
    """
    import musculo.mujoco.chain_run as chain_run
    from musculo.cli import main
    from musculo.sweep.chain_atlas import run_chain_atlas

    designed = []
    real_design = chain_run.design
    monkeypatch.setattr(chain_run, "design", lambda *a: designed.append(1) or real_design(*a))

    chain = stiff_planar
    plant = musculo.Plant.mujoco(chain.path, hold=())
    zd = _z(chain, REACH_PLANAR3)
    task = ChainTask(duration=0.2, theta0=tuple(zd + np.array([0.06, -0.06, 0.06])), theta_d=tuple(zd))
    scenario = ChainScenario(task=task, controller=ChainController(delay=0.01))
    args = dict(plant=plant, error_rates=[0.0, 0.3], samples=1, tolerance=0.05, progress=False)
    atlas = run_chain_atlas(scenario, out=tmp_path / "a", delays=[0.0, 0.04], **args)
    assert len(designed) == 2  # one per draw, for its three runs
    assert [(r["controller.kind"], r["delay"]) for r in atlas.rows] == 2 * [
        ("proposed", 0.0), ("proposed", 0.04), ("feedforward", None)
    ]  # fmt: skip
    assert atlas.lines == [("proposed", 0.0), ("proposed", 0.04), ("feedforward", None)]
    for rate in (0.0, 0.3):
        mine = [r for r in atlas.rows if r["error_rate"] == rate]
        assert (
            len({json.dumps([r[k] for k in r if k.startswith(("estimate.", "com_scale."))]) for r in mine})
            == 1
        )
    late = next(r for r in atlas.rows if r["delay"] == 0.04 and r["error_rate"] == 0.3)
    drawn = {k: late[k] for k in late if k.startswith("estimate.")}
    alone = musculo.simulate_chain(scenario.with_overrides({**drawn, "controller.delay": 0.04}), plant)
    assert late["final_error_m"] == pytest.approx(alone.metrics()["final_error_m"], rel=1e-12)
    early = next(r for r in atlas.rows if r["delay"] == 0.0 and r["error_rate"] == 0.3)
    assert early["max_error_m"] != late["max_error_m"]  # the delay is the run's
    table = atlas.table()
    assert [(t["controller"], t["delay"]) for t in table if t["line"] == "permissible"] == atlas.lines
    assert sum(t["runs"] for t in table if t["line"] == "rate") == 6
    summary = (tmp_path / "a" / "summary.csv").read_text().splitlines()
    assert summary[0].startswith("line,controller,delay,error_rate") and len(summary) == 1 + 6 + 3
    assert "proposed, T = 0.04 s: permissible error rate" in atlas.summary()
    # without delays: the scenario's own, and no controller.delay override
    own = run_chain_atlas(scenario, out=tmp_path / "own", **{**args, "error_rates": [0.0]})
    assert own.lines == [("proposed", 0.01), ("feedforward", None)]
    assert "controller.delay" not in own.rows[0]

    for bad, match in [
        ([-0.02], "delays: must be >= 0"),
        ([0.003], "delays: .*not a whole number of control periods"),
        ([0.2], r"delays: 0.2 s is as long as the run or longer \(task.duration = 0.2 s\)"),
        ([0.0, 0.0], "delays: expected distinct delays"),
        ([], "delays: expected 1 to 64 delays"),
    ]:
        with pytest.raises(ScenarioError, match=match):
            run_chain_atlas(scenario, out=tmp_path / "bad", delays=bad, **args)
        assert not (tmp_path / "bad").exists()

    toml = tmp_path / "reach.toml"
    toml.write_text(f"[task]\nduration = 0.2\ntheta_d = {list(map(float, zd))}\n[controller]\ndelay = 0.01\n")
    cli = ["atlas", str(toml), "--plant", "mujoco", "--model", chain.path, "--hold", "", "--quiet"]
    cli += ["--error-rates", "0", "--samples", "1", "--controller", "proposed"]
    assert main([*cli, "--delays", "0,0.04", "-o", str(tmp_path / "cli")]) == 0
    assert "proposed, T = 0.04 s" in capsys.readouterr().out
    # a chain's success is MyoSuite's 12.5 mm unless a tolerance is given
    assert json.loads((tmp_path / "cli" / "atlas.json").read_text())["tolerance_m"] == 0.0125
    assert main([*cli, "--tolerance", "0.002", "-o", str(tmp_path / "cli-tight")]) == 0
    assert json.loads((tmp_path / "cli-tight" / "atlas.json").read_text())["tolerance_m"] == 0.002
    capsys.readouterr()
    assert main([*cli, "--delays", "0.003", "-o", str(tmp_path / "cli-bad")]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--delays" in err[0] and "control periods" in err[0], err
    assert not (tmp_path / "cli-bad").exists()


def test_a_chain_atlas_on_a_dask_cluster_gives_the_rows_it_gives_here(
    stiff_planar, tmp_path, monkeypatch, capsys
):
    """The chunks carry their designed runs (the model too): a cluster gives the same rows, none lost."""
    pytest.importorskip("distributed")
    import pickle
    import shutil

    from distributed import LocalCluster

    import musculo.sweep.chain_sweep as chain_sweep
    from musculo.cli import main
    from musculo.sweep.chain_atlas import run_chain_atlas

    model = tmp_path / "arm.xml"
    shutil.copy(stiff_planar.path, model)
    plant = musculo.Plant.mujoco(str(model), hold=())
    chain = plant.chain
    zd = _z(chain, REACH_PLANAR3)
    task = ChainTask(duration=0.1, theta0=tuple(zd + np.array([0.06, -0.06, 0.06])), theta_d=tuple(zd))
    scenario = ChainScenario(task=task, controller=ChainController(delay=0.01, internal_force="zero"))
    args = dict(plant=plant, error_rates=[0.3], samples=1, delays=[0.0, 0.02], progress=False)
    here = run_chain_atlas(scenario, out=tmp_path / "here", **args)

    # a chunk pickles with its chain's model once, and runs where the file is not
    runs = [
        prepare_chain(chain, scenario.with_overrides({"controller.delay": d}), say=False) for d in (0, 0.02)
    ]
    sent = pickle.dumps(runs)
    assert len(sent) < 1.5 * len(pickle.dumps(chain.model))
    model.unlink()
    again = pickle.loads(sent)
    assert [r.run().metrics() for r in again] == [r.run().metrics() for r in runs]

    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, host="127.0.0.1", protocol="tcp://",
        dashboard_address=None,
    ) as cluster:  # fmt: skip
        address = cluster.scheduler_address
        there = run_chain_atlas(scenario, out=tmp_path / "there", scheduler=address, chunk=2, **args)
        assert there.rows == here.rows and there.held == here.held and there.permissible == here.permissible

        real = chain_sweep._chain_chunk

        def no_feedforward(prepared, **kw):
            if any(p.scenario.controller.kind == "feedforward" for p in prepared):
                raise RuntimeError("this worker cannot")
            return real(prepared, **kw)

        monkeypatch.setattr(chain_sweep, "_chain_chunk", no_feedforward)
        out = tmp_path / "failing"
        with pytest.raises(chain_sweep.ChunksFailed, match="1 of 3 runs did not run .*RuntimeError") as err:
            run_chain_atlas(scenario, out=out, scheduler=address, chunk=1, **args)
        assert err.value.missing == 1 and len((out / "runs.csv").read_text().splitlines()) == 1 + 2
        monkeypatch.setattr(chain_sweep, "_chain_chunk", real)
        resumed = run_chain_atlas(scenario, out=out, scheduler=address, chunk=1, **args)
        assert resumed.rows == here.rows

    with pytest.raises(ScenarioError, match="workers: a cluster's workers run each chunk on one thread"):
        run_chain_atlas(scenario, out=tmp_path / "x", scheduler="tcp://127.0.0.1:1", workers=1, **args)
    toml = tmp_path / "reach.toml"
    toml.write_text(f"[task]\nduration = 0.1\ntheta_d = {list(map(float, zd))}\n")
    shutil.copy(stiff_planar.path, model)
    cli = ["atlas", str(toml), "--plant", "mujoco", "--model", str(model), "--hold", "", "--quiet"]
    cli += ["--error-rates", "0", "--samples", "1", "-o", str(tmp_path / "cli")]
    assert main([*cli, "--scheduler", "tcp://127.0.0.1:1"]) != 0
    err = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(err) == 1 and "--scheduler: connection refused at tcp://127.0.0.1:1" in err[0], err
    assert not (tmp_path / "cli").exists()


def test_tuning_a_chain_finds_gains_that_settle_where_the_given_ones_do_not(stiff_planar):
    from musculo.analysis.chain_tune import tune_chain

    chain = stiff_planar
    plant = musculo.Plant.mujoco(chain.path, hold=())
    zd = np.array(_z(chain, REACH_PLANAR3))
    scenario = ChainScenario(
        task=ChainTask(duration=1.0, theta0=tuple(zd + [0.06, -0.06, 0.06]), theta_d=tuple(zd)),
        estimate=ChainEstimate(mass_scale=1.1),
        controller=ChainController(kp=(15.0,), kv=(0.8,), ki=(4.0,), delay=0.02),
    )
    given = musculo.simulate_chain(scenario, plant)
    assert given.metrics()["settled_s"] is None or given.metrics()["settled_s"] > 0.6
    tuned = tune_chain(scenario, plant, 0.6, tolerance=0.004, budget=36)
    assert tuned.settled and tuned.evaluations <= 36
    # the gains found, run again on their own, do what the tuning says
    again = musculo.simulate_chain(
        dataclasses.replace(
            scenario, controller=ChainController(kp=(tuned.kp,), kv=(tuned.kv,), ki=(tuned.ki,), delay=0.02)
        ),
        plant,
    )
    assert again.metrics()["final_error_m"] == pytest.approx(tuned.metrics["final_error_m"], rel=1e-12)
    assert np.max(again.error()[again.t >= 0.6]) <= 0.004
    with pytest.raises(musculo.TuningError, match="settling_time: no gains in the box settle"):
        tune_chain(scenario, plant, 0.05, tolerance=1e-6, budget=12)


def test_musculo_tune_on_a_chain_takes_the_chain_searchs_own_defaults_and_bounds(
    stiff_planar, tmp_path, capsys
):
    """Not the planar arm's 2 mm and 1,500 runs: a chain's success is MyoSuite's 12.5 mm, its budget
    12 to 100,000."""
    from musculo.cli import main

    zd = [float(v) for v in _z(stiff_planar, REACH_PLANAR3)]
    toml = tmp_path / "reach.toml"
    toml.write_text(f"[task]\nduration = 0.2\ntheta_d = {zd}\n[controller]\ndelay = 0.01\n")
    cli = ["tune", str(toml), "--plant", "mujoco", "--model", stiff_planar.path, "--hold", "", "--quiet"]
    cli += ["--settling-time", "0.01", "-o", str(tmp_path / "t")]
    assert main([*cli, "--budget", "12"]) != 0  # nothing settles in 10 ms: refused, naming the criteria
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "within 12.5 mm by 0.01 s in 12 runs" in err[0], err
    for budget, said in (("5", "from 12 to 100,000"), ("200000", "from 12 to 100,000")):
        assert main([*cli, "--budget", budget]) != 0
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("musculo: error: --budget:") and said in err[0], err
    assert not (tmp_path / "t").exists()


def test_the_plane_map_puts_each_target_where_it_says_and_agrees_with_the_field_there(stiff_planar):
    from musculo.mujoco.chain_field import chain_field
    from musculo.mujoco.chain_map import chain_target_map

    chain = stiff_planar
    scenario = _held_scenario(chain)
    fmap = chain_target_map(chain, scenario, axes=("x", "z"), span=0.03, grid=3)
    assert fmap.plane and fmap.joints == ("x", "z") and fmap.a[0] == pytest.approx(-0.03)
    G = ChainGeometry(chain)
    xd = G.end_point(_z(chain, REACH_PLANAR3))
    point = xd + np.array([fmap.a[2], 0.0, fmap.b[0]])
    zd = G.inverse_kinematics(point, _z(chain, REACH_PLANAR3))
    one = chain_field(chain, dataclasses.replace(scenario, task=ChainTask(theta_d=tuple(zd))))
    np.testing.assert_allclose(one.design.xd, point, atol=1e-6)
    assert "2,0" not in fmap.reasons and fmap.lam_min[2, 0] == pytest.approx(one.design.lam_min, rel=1e-6)
    with pytest.raises(ParameterError, match="axes: expected two different axes"):
        chain_target_map(chain, scenario, axes=("x", "x"))
    assert "plane of targets" in fmap.summary() and fmap.plot().axes
