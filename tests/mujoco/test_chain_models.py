"""The n-joint test models of :mod:`chain_models`, checked with MuJoCo alone: they compile with the
options, joints and muscles their docstrings list, their length ranges hold the tendons' lengths,
their moment arms by finite differences of the tendon lengths are MuJoCo's own, every joint on the
path to the tip can be driven both ways at the reach postures, the equalities hold the coupled joints,
and the weak thumb and the weak muscle cannot do what they must not."""

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

sys.path.insert(0, str(Path(__file__).parent))
import chain_models as cm  # noqa: E402
from models import wrapping_arm_xml  # noqa: E402

#: Central differences of the tendon lengths against MuJoCo's tendon Jacobian: agreement, m/rad.
FD_TOLERANCE = 1e-6
#: Smallest moment arm (m) of either sign that counts as driving a joint that way.
DRIVES = 1e-3
#: The planar tendons wrap over cylinders of this radius: each joint's muscles keep at least this
#: moment arm of each sign everywhere in the ranges (a little less for rounding), m.
PLANAR_LEAST_ARM = 0.95 * cm.WRAP_RADIUS

#: Every model: its name, the MJCF function, the joints in MuJoCo's order and those on the path to
#: the tip (from the world), and the muscles.
ARM3D_MUSCLES = tuple(cm.ARM3D_PATHS)
MODELS = {
    "three_link": (
        cm.three_link_planar_xml,
        ("shoulder", "elbow", "wrist"),
        None,
        ("SF", "SE", "EF", "EE", "WF", "WE", "SEF", "SEE", "EWF", "EWE"),
    ),
    "two_hinge": (
        cm.planar_two_hinge_xml,
        ("shoulder", "elbow"),
        None,
        ("SF", "SE", "EF", "EE", "SEF", "SEE"),
    ),
    "four_joint_3d": (
        cm.four_joint_3d_xml,
        ("shoulder_flex", "shoulder_abd", "shoulder_rot", "elbow"),
        None,
        ARM3D_MUSCLES,
    ),
    "coupled": (
        cm.coupled_xml,
        ("clav_elv", "scap_rot", "shoulder_abd", "shoulder_flex", "elbow", "wrist"),
        None,
        tuple(cm.COUPLED_PATHS),
    ),
    "hand": (
        cm.hand_xml,
        ("shoulder_flex", "shoulder_abd", "shoulder_rot", "elbow", "wrist", "thumb_abd", "thumb_flex"),
        ("shoulder_flex", "shoulder_abd", "shoulder_rot", "elbow", "wrist"),
        ARM3D_MUSCLES + ("wrist_flex", "wrist_ext", "thumb_abductor", "thumb_flexor"),
    ),
    "hand_no_thumb_muscles": (
        lambda **kw: cm.hand_xml(thumb="none", **kw),
        ("shoulder_flex", "shoulder_abd", "shoulder_rot", "elbow", "wrist", "thumb_abd", "thumb_flex"),
        ("shoulder_flex", "shoulder_abd", "shoulder_rot", "elbow", "wrist"),
        ARM3D_MUSCLES + ("wrist_flex", "wrist_ext"),
    ),
    "hand_no_wrist": (
        lambda **kw: cm.hand_xml(wrist=False, **kw),
        ("shoulder_flex", "shoulder_abd", "shoulder_rot", "elbow", "thumb_abd", "thumb_flex"),
        ("shoulder_flex", "shoulder_abd", "shoulder_rot", "elbow"),
        ARM3D_MUSCLES + ("thumb_abductor", "thumb_flexor"),
    ),
    "saturating": (
        lambda **kw: cm.three_link_planar_xml(forces=cm.SATURATING, **kw),
        ("shoulder", "elbow", "wrist"),
        None,
        ("SF", "SE", "EF", "EE", "WF", "WE", "SEF", "SEE", "EWF", "EWE"),
    ),
    "ball": (cm.ball_joint_xml, ("shoulder", "elbow"), None, ARM3D_MUSCLES),
    "free_root": (
        cm.free_root_xml,
        ("root", "shoulder", "elbow", "wrist"),
        None,
        ("SF", "SE", "EF", "EE", "WF", "WE", "SEF", "SEE", "EWF", "EWE"),
    ),
    "few_muscles": (cm.few_muscles_xml, ("shoulder", "elbow", "wrist"), None, ("SEF", "SEE")),
}


def _compile(xml):
    return mujoco.MjModel.from_xml_string(xml)


def _joint_names(m):
    return tuple(m.joint(i).name for i in range(m.njnt))


def _path_joints(m, site="tip"):
    """The joints on the bodies from the world to ``site``'s body, from the world."""
    body, joints = int(m.site_bodyid[m.site(site).id]), []
    while body != 0:
        adr, num = int(m.body_jntadr[body]), int(m.body_jntnum[body])
        joints = [m.joint(j).name for j in range(adr, adr + num)] + joints
        body = int(m.body_parentid[body])
    return tuple(joints)


def _qpos(m, posture):
    """qpos0 with the hinges of ``posture`` (joint -> rad) set."""
    q = m.qpos0.copy()
    for name, value in posture.items():
        q[m.jnt_qposadr[m.joint(name).id]] = value
    return q


def _lengths(m, d, q):
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_tendon(m, d)
    return d.ten_length.copy()


def _moment_arms(m, q, h=1e-6):
    """W = -d(tendon length)/d(qpos) (nq x ntendon) by central differences, for hinge-only models."""
    assert m.nq == m.nv
    d = mujoco.MjData(m)
    w = np.empty((m.nq, m.ntendon))
    for i in range(m.nq):
        up, down = q.copy(), q.copy()
        up[i] += h
        down[i] -= h
        w[i] = -(_lengths(m, d, up) - _lengths(m, d, down)) / (2 * h)
    return w


def _sparse(values, rownnz, rowadr, colind, shape):
    dense = np.zeros(shape)
    mujoco.mju_sparse2dense(dense, values, rownnz, rowadr, colind)
    return dense


def _mujoco_moment_arms(m, q):
    """MuJoCo's own: -ten_J^T and -actuator_moment^T (nv x ntendon, nv x nu) after mj_fwdPosition."""
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_fwdPosition(m, d)
    if hasattr(m, "ten_J_rownnz"):
        ten_j = _sparse(d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind, (m.ntendon, m.nv))
    else:
        ten_j = d.ten_J.reshape(m.ntendon, m.nv)
    if hasattr(d, "moment_rownnz"):
        act = _sparse(d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind, (m.nu, m.nv))
    else:
        act = d.actuator_moment.reshape(m.nu, m.nv)
    return -ten_j.T, -act.T


def _coupling_map(m):
    """dq/dq_independent (nq x 4) of the coupled model, from its equalities as compiled."""
    names = _joint_names(m)
    t = np.zeros((m.nq, len(cm.INDEPENDENT)))
    for k, j in enumerate(cm.INDEPENDENT):
        t[names.index(j), k] = 1.0
    for e in range(m.neq):
        j1, j2 = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
        t[j1, cm.INDEPENDENT.index(names[j2])] = m.eq_data[e, 1]
    return t


def _full_forces(m, q):
    """Every actuator's force (N, <= 0 pulls) at full activation and zero velocity, and qfrc_bias there."""
    d = mujoco.MjData(m)
    d.qpos[:] = q
    d.act[:] = 1.0
    mujoco.mj_forward(m, d)
    return d.actuator_force.copy(), d.qfrc_bias.copy()


def _capacity(w, full):
    """The greatest torque (N m) the muscles can give each joint each way: (positive, negative)."""
    torques = w * -full  # a muscle pulling with |F| gives W |F|
    return torques.clip(min=0).sum(axis=1), torques.clip(max=0).sum(axis=1)


#: Every muscle's length range, m.
LENGTH_RANGES = {**cm.PLANAR_LENGTH_RANGES, **cm.ARM3D_LENGTH_RANGES, **cm.HAND_LENGTH_RANGES}


@pytest.mark.parametrize("muscles", [True, False])
@pytest.mark.parametrize("name", list(MODELS))
def test_every_model_compiles_with_its_joints_muscles_and_options(name, muscles):
    make, joints, path, names = MODELS[name]
    m = _compile(make(muscles=muscles))
    assert _joint_names(m) == joints
    assert _path_joints(m) == (path or joints)
    assert tuple(m.actuator(i).name for i in range(m.nu)) == names
    assert tuple(m.tendon(i).name for i in range(m.ntendon)) == names
    np.testing.assert_array_equal(m.opt.gravity, [0.0, 0.0, -9.81])
    assert m.opt.timestep == 0.002 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert all(m.actuator_trntype == mujoco.mjtTrn.mjTRN_TENDON)
    # spatial tendons: each starts at a site and passes at least one more
    assert all(m.wrap_type[m.tendon_adr[i]] == mujoco.mjtWrap.mjWRAP_SITE for i in range(m.ntendon))
    assert all(m.tendon_num >= 2)
    one_dof = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
    assert all(m.jnt_limited[i] for i in range(m.njnt) if m.jnt_type[i] in one_dof), "hinges have ranges"
    kind = mujoco.mjtDyn.mjDYN_MUSCLE if muscles else mujoco.mjtDyn.mjDYN_NONE
    assert all(m.actuator_dyntype == kind)
    if muscles:
        table = cm.COUPLED_LENGTH_RANGES if name == "coupled" else LENGTH_RANGES
        np.testing.assert_array_equal(m.actuator_lengthrange, [table[n] for n in names])
    else:
        assert not any(m.actuator_ctrllimited) and all(m.actuator_gainprm[:, 0] == 1.0)


@pytest.mark.parametrize(
    "xml, ranges, muscles",
    [
        (cm.three_link_planar_xml, cm.PLANAR_RANGES, None),
        (cm.four_joint_3d_xml, cm.ARM3D_RANGES, None),
        (cm.coupled_xml, {j: cm.COUPLED_RANGES[j] for j in cm.INDEPENDENT}, None),
        # the wrist's and the thumb's muscles span only these joints
        (cm.hand_xml, cm.HAND_RANGES, tuple(cm.HAND_LENGTH_RANGES)),
    ],
    ids=["three_link", "four_joint_3d", "coupled", "hand"],
)
def test_length_ranges_hold_every_sampled_length_and_are_tight(xml, ranges, muscles):
    """On a grid over the joint ranges (the coupled joints where the equalities put them) every tendon
    length lies inside its muscle's length range, which is positive and at most 5 cm wider."""
    m = _compile(xml())
    d = mujoco.MjData(m)
    lo = np.full(m.ntendon, np.inf)
    hi = -lo
    for values in itertools.product(*(np.linspace(a, b, 6) for a, b in ranges.values())):
        posture = dict(zip(ranges, values, strict=True))
        if xml is cm.coupled_xml:
            posture.update({j: c * posture[f] for j, (f, c) in cm.COUPLING.items()})
        length = _lengths(m, d, _qpos(m, posture))
        lo, hi = np.minimum(lo, length), np.maximum(hi, length)
    rows = [m.actuator(n).id for n in muscles] if muscles else list(range(m.nu))
    lr = m.actuator_lengthrange[rows]
    assert np.all(lr[:, 0] > 0)
    assert np.all(lr[:, 0] <= lo[rows]) and np.all(hi[rows] <= lr[:, 1])
    assert np.all((lr[:, 1] - lr[:, 0]) - (hi[rows] - lo[rows]) < 0.05)


#: The documented reach postures of the hinge-only models.
REACH = [
    ("three_link", cm.REACH_PLANAR3),
    ("two_hinge", cm.REACH_PLANAR2),
    *[("four_joint_3d", p) for p in cm.REACH_3D],
    *[("coupled", p) for p in cm.REACH_COUPLED],
    ("hand", cm.REACH_HAND),
    ("hand_no_thumb_muscles", cm.REACH_HAND),
    ("hand_no_wrist", {j: v for j, v in cm.REACH_HAND.items() if j != "wrist"}),
    ("saturating", cm.REACH_PLANAR3),
    ("few_muscles", cm.REACH_PLANAR3),
]


@pytest.mark.parametrize("name, posture", REACH, ids=[f"{n}-{i}" for i, (n, _) in enumerate(REACH)])
def test_moment_arms_by_differences_are_mujocos_own(name, posture):
    """W by central differences of ten_length over qpos equals -ten_J^T and -actuator_moment^T."""
    m = _compile(MODELS[name][0]())
    assert set(posture) == set(_joint_names(m))
    q = _qpos(m, posture)
    w = _moment_arms(m, q)
    tendon, actuator = _mujoco_moment_arms(m, q)
    assert np.abs(w).max() > 0.01
    np.testing.assert_allclose(w, tendon, atol=FD_TOLERANCE, rtol=0)
    np.testing.assert_allclose(w, actuator, atol=FD_TOLERANCE, rtol=0)


def _driven_both_ways(w):
    return [bool(row.max() > DRIVES and row.min() < -DRIVES) for row in w]


@pytest.mark.parametrize(
    "name, posture",
    [r for r in REACH if r[0] not in ("coupled", "few_muscles")],
    ids=[f"{n}-{i}" for i, (n, _) in enumerate(REACH) if n not in ("coupled", "few_muscles")],
)
def test_every_path_joint_is_driven_both_ways_at_the_reach_postures(name, posture):
    """At each documented posture W restricted to the joints on the path to the tip (n x m) has rank n,
    and each of those joints has muscles of either sign."""
    m = _compile(MODELS[name][0]())
    path = [_joint_names(m).index(j) for j in _path_joints(m)]
    w = _moment_arms(m, _qpos(m, posture))[path]
    assert np.linalg.matrix_rank(w, tol=1e-4) == len(path)
    assert all(_driven_both_ways(w)), dict(zip(_path_joints(m), _driven_both_ways(w), strict=True))


def test_too_few_muscles_cannot_have_full_rank():
    m = _compile(cm.few_muscles_xml())
    w = _moment_arms(m, _qpos(m, cm.REACH_PLANAR3))
    assert m.nu == 2 < m.njnt == 3 and np.linalg.matrix_rank(w, tol=1e-4) == 2


def test_the_planar_joints_are_driven_both_ways_throughout_their_ranges():
    """On a 7 x 7 x 7 grid over the three-link arm's ranges every joint keeps, through the wraps over the
    joint cylinders, a flexor of moment arm >= r and an extensor of <= -r (r the wrap radius); the flexors
    ``*F`` are positive and the extensors ``*E`` negative everywhere at every joint they span."""
    m = _compile(cm.three_link_planar_xml())
    names = [m.tendon(i).name for i in range(m.ntendon)]
    flexor = np.array([n.endswith("F") for n in names])
    least_pos, least_neg = np.inf, np.inf
    for values in itertools.product(*(np.linspace(a, b, 7) for a, b in cm.PLANAR_RANGES.values())):
        w, _ = _mujoco_moment_arms(m, np.array(values))
        spans = np.abs(w) > 1e-9
        assert np.all(w[spans & flexor] > 0) and np.all(w[spans & ~flexor] < 0)
        least_pos = min(least_pos, w.max(axis=1).min())
        least_neg = min(least_neg, (-w).max(axis=1).min())
    assert least_pos >= PLANAR_LEAST_ARM and least_neg >= PLANAR_LEAST_ARM


def test_the_planar_arms_move_in_the_world_xz_plane():
    """The hinges of both planar arms (and of the wrapping arm in the documented frame) lie along -y,
    and the tip stays at y = 0."""
    arms = [
        (cm.three_link_planar_xml(), cm.REACH_PLANAR3),
        (cm.planar_two_hinge_xml(), cm.REACH_PLANAR2),
        (wrapping_arm_xml(muscles=True, frame=("0 0 0", "1 0 0 0 0 1")), {"shoulder": 0.4, "elbow": 0.9}),
    ]
    for xml, posture in arms:
        m = _compile(xml)
        d = mujoco.MjData(m)
        d.qpos[:] = _qpos(m, posture)
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(d.xaxis, np.tile([0.0, -1.0, 0.0], (m.njnt, 1)), atol=1e-12)
        tip = d.site_xpos[m.site("tip").id]
        assert abs(tip[1]) < 1e-12 and tip[2] > 0.1, "the reach posture raises the tip"


def test_the_equalities_couple_the_girdle_joints_as_documented():
    m = _compile(cm.coupled_xml())
    names = _joint_names(m)
    assert m.neq == 2 and all(m.eq_type == mujoco.mjtEq.mjEQ_JOINT)
    compiled = {
        names[m.eq_obj1id[e]]: (names[m.eq_obj2id[e]], m.eq_data[e, :5].tolist()) for e in range(m.neq)
    }
    assert compiled == {j: (f, [0.0, c, 0.0, 0.0, 0.0]) for j, (f, c) in cm.COUPLING.items()}
    assert {c > 0 for _, c in cm.COUPLING.values()} == {True, False}, "one coefficient of each sign"
    assert set(cm.COUPLING) | set(cm.INDEPENDENT) == set(names) == set(_path_joints(m))
    for j, (f, c) in cm.COUPLING.items():
        lo, hi = cm.COUPLED_RANGES[f]
        assert (
            cm.COUPLED_RANGES[j][0] <= min(c * lo, c * hi) and max(c * lo, c * hi) <= cm.COUPLED_RANGES[j][1]
        )


@pytest.mark.parametrize("posture", cm.REACH_COUPLED)
def test_at_the_coupled_postures_the_equality_residuals_vanish(posture):
    """After mj_forward at a documented posture the equality rows' efc_pos are 0; moving a coupled joint
    by 0.05 rad off its equality shows in its row as 0.05."""
    m = _compile(cm.coupled_xml())
    d = mujoco.MjData(m)
    for j, (f, c) in cm.COUPLING.items():
        assert posture[j] == pytest.approx(c * posture[f], abs=1e-15)
    d.qpos[:] = _qpos(m, posture)
    mujoco.mj_forward(m, d)
    rows = d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    assert rows.sum() == 2
    np.testing.assert_allclose(d.efc_pos[: d.nefc][rows], 0.0, atol=1e-12)
    d.qpos[m.jnt_qposadr[m.joint("clav_elv").id]] += 0.05
    mujoco.mj_forward(m, d)
    rows = d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    np.testing.assert_allclose(sorted(np.abs(d.efc_pos[: d.nefc][rows])), [0.0, 0.05], atol=1e-12)


@pytest.mark.parametrize("posture", cm.REACH_COUPLED)
def test_the_muscles_drive_every_independent_joint_both_ways_through_the_coupling(posture):
    """The moment arms on the independent joints, W_ind = T^T W with T = dq/dq_ind from the compiled
    equalities (4 x 13), have rank 4 and both signs at each; muscles span both coupled joints."""
    m = _compile(cm.coupled_xml())
    q = _qpos(m, posture)
    w = _moment_arms(m, q)
    w_ind = _coupling_map(m).T @ w
    assert np.linalg.matrix_rank(w_ind, tol=1e-4) == len(cm.INDEPENDENT) < m.nu
    assert all(_driven_both_ways(w_ind))
    names = _joint_names(m)
    for j in cm.COUPLING:
        assert np.sum(np.abs(w[names.index(j)]) > DRIVES) >= 2
    # the coupled joints' own moment arms matter: without them the shoulder abduction's row differs
    abd = cm.INDEPENDENT.index("shoulder_abd")
    assert np.abs(w_ind[abd] - w[names.index("shoulder_abd")]).max() > 0.01


def test_the_refusal_models_have_the_joints_they_are_refused_for():
    ball = _compile(cm.ball_joint_xml())
    assert ball.jnt_type[ball.joint("shoulder").id] == mujoco.mjtJoint.mjJNT_BALL
    assert "shoulder" in _path_joints(ball) and ball.nq == 5 and ball.nv == 4
    free = _compile(cm.free_root_xml())
    root = free.joint("root").id
    assert free.jnt_type[root] == mujoco.mjtJoint.mjJNT_FREE and free.jnt_bodyid[root] == free.body("base").id
    assert free.body_parentid[free.body("base").id] == 0 and _path_joints(free)[0] == "root"
    assert (free.nq, free.nv) == (10, 9)
    few = _compile(cm.few_muscles_xml())
    hinges = sum(few.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
    assert few.nu == 2 < hinges == 3 and few.neq == 0


def test_the_weak_thumb_cannot_hold_itself_against_gravity():
    """At the reach posture, zero velocity, the thumb's muscles at full force give each thumb joint less
    than half the torque gravity needs there (qfrc_bias) in its direction, while the arm's muscles can
    hold every joint on the path with room to spare."""
    m = _compile(cm.hand_xml())
    q = _qpos(m, cm.REACH_HAND)
    full, bias = _full_forces(m, q)
    w = _moment_arms(m, q)
    pos, neg = _capacity(w, full)
    names = _joint_names(m)
    thumb = [names.index(j) for j in ("thumb_abd", "thumb_flex")]
    thumb_muscles = [m.actuator(n).id for n in cm.THUMB_PATHS]
    assert np.all(np.abs(w[np.ix_(thumb, thumb_muscles)]).max(axis=1) > DRIVES), "muscles span the thumb"
    assert np.all(m.actuator_gainprm[thumb_muscles, 2] == cm.THUMB_FORCE)
    for i in thumb:
        need = bias[i]
        reach = pos[i] if need > 0 else -neg[i]
        assert abs(need) > 1e-3 and reach < 0.5 * abs(need), (names[i], need, reach)
    for i in (names.index(j) for j in _path_joints(m)):
        assert neg[i] < -2 * abs(bias[i]) and pos[i] > 2 * abs(bias[i]), names[i]


def test_the_thumb_without_muscles_has_no_moment_arm_but_feels_gravity():
    m = _compile(cm.hand_xml(thumb="none"))
    q = _qpos(m, cm.REACH_HAND)
    w = _moment_arms(m, q)
    _, bias = _full_forces(m, q)
    names = _joint_names(m)
    for j in ("thumb_abd", "thumb_flex"):
        assert j not in _path_joints(m)
        assert np.abs(w[names.index(j)]).max() < 1e-12 and abs(bias[names.index(j)]) > 1e-3


def test_the_saturating_muscle_is_too_weak_for_its_joint_but_the_others_are_not():
    """With SATURATING, SF at full force gives the shoulder less than a tenth of the gravity torque at
    the reach posture (at its default force it gives more than all of it), and the arm's muscles can
    still hold every joint: a tension solver bounded by the forces must put SF at its bound."""
    ((muscle, weak),) = cm.SATURATING.items()
    for forces, alone in ((cm.SATURATING, lambda t, g: t < 0.1 * g), (None, lambda t, g: t > g)):
        m = _compile(cm.three_link_planar_xml(forces=forces))
        q = _qpos(m, cm.REACH_PLANAR3)
        full, bias = _full_forces(m, q)
        w = _moment_arms(m, q)
        k = m.actuator(muscle).id
        assert m.actuator_gainprm[k, 2] == (weak if forces else 1000.0)
        assert bias[0] > 1.0, "gravity pulls the raised arm down: the shoulder needs a flexing torque"
        assert alone(w[0, k] * -full[k], bias[0])
        pos, neg = _capacity(w, full)
        assert np.all(pos > 2 * np.abs(bias)) and np.all(neg < -2 * np.abs(bias))
