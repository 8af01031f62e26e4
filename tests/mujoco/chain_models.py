"""MJCF arms with n joints on the path from the world to the end point, written for the tests.

Every model has gravity ``0 0 -9.81``, RK4 at 2 ms, an end-point site ``tip``,
joint ranges, and its actuators on ``<spatial>`` tendons through sites (in the
planar arms also over wrapping cylinders): with ``muscles`` (the default here,
unlike :mod:`models`) MuJoCo ``<muscle>`` actuators of peak force ``force`` (N) with
explicit ``lengthrange`` (sampled over the joint ranges and rounded outwards,
so MuJoCo need not compute them), else ``<motor>`` actuators on the same
tendons as in :mod:`models` (no control limit: a tension alpha >= 0 pulls with
``ctrl = -alpha``). Geoms do not collide; the inertials are explicit; joint damping 0.5 N m s/rad.

* :func:`planar_chain_xml` and its forms :func:`three_link_planar_xml` and
  :func:`planar_two_hinge_xml`: planar arms in the world x-z plane, hinges
  along -y (a positive angle raises the link), mono-articular muscle pairs at
  every joint and bi-articular pairs over neighbouring joints.
* :func:`four_joint_3d_xml`: a non-planar arm, a shoulder of three hinges on
  nested bodies (two massless phantom bodies of tiny inertia, as in arms
  converted from OpenSim) and an elbow, 12 muscles.
* :func:`coupled_xml`: six chain joints of which two (the shoulder girdle's)
  follow the shoulder by MuJoCo joint equalities, as in MyoSuite's myoArm.
* :func:`hand_xml`: the 3D arm with a wrist and a hand whose thumb (two
  hinges on a branch off the path to the tip) has weak muscles or none.
* Refusals: :func:`ball_joint_xml` (a ball joint in the chain),
  :func:`free_root_xml` (a free joint at the root), :func:`few_muscles_xml`
  (fewer muscles than independent joints).

Each docstring lists the joints from the world to the tip, the muscles, and
the reach postures at which the tests check the moment-arm matrix
``W = -d(tendon length)/d(qpos)`` (``REACH_*``, joint -> rad). The planar arm
in the world x-z plane with the wrapping tendons of :mod:`models` is
``models.wrapping_arm_xml(frame=("0 0 0", "1 0 0 0 0 1"))``: its arm x along
world x, its y along world z, its hinges along world -y.
"""

from __future__ import annotations

#: The options of every model.
OPTION = '<option timestep="0.002" integrator="RK4" gravity="0 0 -9.81"/>'
#: Hinges of the planar arms (a positive angle turns a link from +x towards +z).
PLANAR_AXIS = "0 -1 0"
#: A phantom body's inertial: massless in effect, but MuJoCo compiles it.
PHANTOM = '<inertial pos="0 0 0" mass="1e-4" diaginertia="1e-7 1e-7 1e-7"/>'


def _fmt(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def _wrap(joint: str, side: int) -> tuple:
    """A wrap over the cylinder ``<joint>_wrap`` on the side of the site ``<joint>_up`` (or ``_dn``)."""
    return ("wrap", f"{joint}_wrap", f"{joint}_{'up' if side > 0 else 'dn'}")


def _path_element(item) -> str:
    if isinstance(item, tuple):
        return f'<geom geom="{item[1]}" sidesite="{item[2]}"/>'
    return f'<site site="{item}"/>'


def _document(
    name: str,
    bodies: str,
    tendons: list,
    ranges: dict,
    *,
    muscles: bool,
    force: float,
    forces: dict | None,
    equality: str = "",
) -> str:
    """The whole MJCF: ``tendons`` are (name, ((site, ...))), ``ranges`` name -> (lo, hi)."""
    forces = dict(forces or {})
    unknown = set(forces) - {n for n, _ in tendons}
    if unknown:
        raise ValueError(f"no muscles named {sorted(unknown)}")
    spatial = "\n    ".join(
        f'<spatial name="{n}">' + "".join(_path_element(s) for s in sites) + "</spatial>"
        for n, sites in tendons
    )
    if muscles:
        acts = "\n    ".join(
            f'<muscle name="{n}" tendon="{n}" force="{forces.get(n, force)!r}" '
            f'lengthrange="{ranges[n][0]!r} {ranges[n][1]!r}"/>'
            for n, _ in tendons
        )
    else:
        acts = "\n    ".join(f'<motor name="{n}" tendon="{n}"/>' for n, _ in tendons)
    eq = f"\n  <equality>\n    {equality}\n  </equality>" if equality else ""
    return f"""<mujoco model="{name}">
  <compiler angle="radian" autolimits="true"/>
  {OPTION}
  <default>
    <joint type="hinge" damping="0.5"/>
    <geom contype="0" conaffinity="0" mass="0"/>
    <site size="0.005"/>
  </default>
  <worldbody>
    {bodies}
  </worldbody>
  <tendon>
    {spatial}
  </tendon>{eq}
  <actuator>
    {acts}
  </actuator>
</mujoco>
"""


# ---------------------------------------------------------------------------------------------
# Planar chains


#: Radius (m) of the cylinders at the planar joints that the tendons wrap over.
WRAP_RADIUS = 0.02
#: Joint names of the planar chains, from the world.
PLANAR_JOINTS = ("shoulder", "elbow", "wrist")
#: Link lengths (m) and masses (kg) of the three-link arm.
PLANAR_LENGTHS = (0.3, 0.3, 0.15)
PLANAR_MASSES = (1.5, 1.2, 0.4)
#: Joint ranges (rad) of the planar chains.
PLANAR_RANGES = {"shoulder": (-1.4, 1.6), "elbow": (-0.3, 1.7), "wrist": (-1.2, 1.2)}
#: The posture at which the tests check the three-link arm (the arm reaching forward and up).
REACH_PLANAR3 = {"shoulder": 0.4, "elbow": 0.9, "wrist": -0.3}
#: ... and the two-hinge arm.
REACH_PLANAR2 = {"shoulder": 0.4, "elbow": 0.9}
#: Muscle letters of each joint (flexor, extensor): a flexor's moment arm is positive.
_MONO = {"shoulder": ("SF", "SE"), "elbow": ("EF", "EE"), "wrist": ("WF", "WE")}
_BI = {("shoulder", "elbow"): ("SEF", "SEE"), ("elbow", "wrist"): ("EWF", "EWE")}
#: Muscle length ranges (m) of the planar chains, sampled over the joint ranges and rounded out.
PLANAR_LENGTH_RANGES = {
    "SF": (0.08, 0.24),
    "SE": (0.1, 0.25),
    "EF": (0.07, 0.22),
    "EE": (0.17, 0.25),
    "WF": (0.11, 0.23),
    "WE": (0.11, 0.23),
    "SEF": (0.22, 0.56),
    "SEE": (0.36, 0.59),
    "EWF": (0.25, 0.54),
    "EWE": (0.38, 0.57),
}
#: A muscle of the three-link arm and a peak force (N) so low that the muscle saturates at
#: :data:`REACH_PLANAR3`: its full force's torque is below a tenth of the gravity torque at its joint.
SATURATING = {"SF": 5.0}


def planar_chain_xml(
    n: int = 3,
    *,
    muscles: bool = True,
    force: float = 1000.0,
    forces: dict | None = None,
    keep: tuple | None = None,
    free_root: bool = False,
) -> str:
    """A planar arm of ``n`` (2 or 3) hinges moving in the world x-z plane, the shoulder at the origin.

    Links along their bodies' x axes, of lengths and masses
    :data:`PLANAR_LENGTHS`, :data:`PLANAR_MASSES` (the first ``n``); hinges
    along -y (:data:`PLANAR_AXIS`: at zero the arm is horizontal along +x, a
    positive angle raises a link) in :data:`PLANAR_RANGES`; ``tip`` at the end
    of the last link. Muscles through sites 3-4 cm off the links' axes, over
    the cylinder ``<joint>_wrap`` (radius :data:`WRAP_RADIUS`, at each joint on
    its child link) on the side of the site ``<joint>_up`` or ``<joint>_dn``
    (5 cm above or below the joint): at each joint a flexor (``+z`` side,
    positive moment arm) and an extensor (``-z`` side): ``SF, SE``, ``EF, EE``,
    ``WF, WE``; bi-articular pairs over the shoulder and elbow ``SEF, SEE`` and
    over the elbow and wrist ``EWF, EWE`` (through a site at mid-link), each of
    one sign at both its joints. The wraps keep every moment arm of its sign,
    at least the cylinder's radius, throughout the ranges, so every joint has
    muscles of both signs everywhere.

    Parameters
    ----------
    n : the number of hinges: 3 is :func:`three_link_planar_xml`, 2 :func:`planar_two_hinge_xml`.
    muscles : MuJoCo muscles of peak ``force`` (N) with length ranges, else motors.
    forces : peak forces of some muscles by name (e.g. :data:`SATURATING`), the others ``force``.
    keep : the names of the muscles to keep (in their order here); default all.
    free_root : the shoulder's base body ``base`` (1 kg) on a free joint ``root`` instead of fixed.
    """
    if n not in (2, 3):
        raise ValueError("n must be 2 or 3")
    joints = PLANAR_JOINTS[:n]
    lengths, masses = PLANAR_LENGTHS[:n], PLANAR_MASSES[:n]
    bodies = ["base"] + [f"link{k + 1}" for k in range(n)]
    sites: dict[str, list[str]] = {b: [] for b in bodies}
    tendons = []

    def site(body, name, x, z):
        sites[body].append(f'<site name="{name}" pos="{x!r} 0 {z!r}"/>')
        return name

    start = [0.0] + list(lengths)  # where link k's joint sits in its parent's frame
    for k, j in enumerate(joints):
        parent, child = bodies[k], bodies[k + 1]
        reach = min(0.1, 0.6 * lengths[k])
        for side, label in ((1, "up"), (-1, "dn")):
            site(parent, f"{j}_{label}", start[k], 0.05 * side)
        for name, side in zip(_MONO[j], (1, -1), strict=True):
            h = 0.03 * side
            tendons.append(
                (
                    name,
                    (
                        site(parent, f"{name}_o", start[k] - 0.1, h),
                        _wrap(j, side),
                        site(child, f"{name}_i", reach, h),
                    ),
                )
            )
    for k in range(n - 1):
        pair = _BI[joints[k], joints[k + 1]]
        for name, side in zip(pair, (1, -1), strict=True):
            h = 0.04 * side
            tendons.append(
                (
                    name,
                    (
                        site(bodies[k], f"{name}_o", start[k] - 0.1, h),
                        _wrap(joints[k], side),
                        site(bodies[k + 1], f"{name}_v", lengths[k] / 2, h),
                        _wrap(joints[k + 1], side),
                        site(bodies[k + 2], f"{name}_i", min(0.1, 0.6 * lengths[k + 1]), h),
                    ),
                )
            )
    if keep is not None:
        missing = set(keep) - {t for t, _ in tendons}
        if missing:
            raise ValueError(f"no muscles named {sorted(missing)}")
        tendons = [t for t in tendons if t[0] in keep]
        used = {x for _, ss in tendons for s in ss for x in ((s[2],) if isinstance(s, tuple) else (s,))}
        for b in sites:
            sites[b] = [s for s in sites[b] if s.split('"')[1] in used]
    sites[bodies[-1]].append(f'<site name="tip" pos="{lengths[-1]!r} 0 0"/>')

    inner = ""
    for k in reversed(range(n)):
        L, m = lengths[k], masses[k]
        lo, hi = PLANAR_RANGES[joints[k]]
        inertia = _fmt((m * 0.0004, m * L * L / 12, m * L * L / 12))
        inner = f"""<body name="{bodies[k + 1]}" pos="{start[k]!r} 0 0">
      <joint name="{joints[k]}" axis="{PLANAR_AXIS}" range="{lo!r} {hi!r}"/>
      <inertial pos="{L / 2!r} 0 0" mass="{m!r}" diaginertia="{inertia}"/>
      <geom type="capsule" size="0.015" fromto="0 0 0 {L!r} 0 0"/>
      <geom name="{joints[k]}_wrap" type="cylinder" size="{WRAP_RADIUS!r} 0.03" zaxis="0 1 0"/>
      {" ".join(sites[bodies[k + 1]])}
      {inner}
    </body>"""
    base_sites = " ".join(sites["base"])
    if free_root:
        world = f"""<body name="base">
      <freejoint name="root"/>
      <inertial pos="-0.1 0 0" mass="1.0" diaginertia="0.01 0.01 0.01"/>
      {base_sites}
      {inner}
    </body>"""
    else:
        world = f"{base_sites}\n    {inner}"
    return _document(
        f"planar chain {n}", world, tendons, PLANAR_LENGTH_RANGES, muscles=muscles, force=force, forces=forces
    )


def three_link_planar_xml(*, muscles: bool = True, force: float = 1000.0, forces: dict | None = None) -> str:
    """The three-link planar arm: :func:`planar_chain_xml` with ``n=3``.

    Joints from the world: ``shoulder, elbow, wrist`` (hinges along -y, the arm in
    the world x-z plane), links 0.3, 0.3, 0.15 m of 1.5, 1.2, 0.4 kg. Muscles
    (10): ``SF, SE, EF, EE, WF, WE, SEF, SEE, EWF, EWE``. Checked at
    :data:`REACH_PLANAR3` ``{"shoulder": 0.4, "elbow": 0.9, "wrist": -0.3}``
    and on a grid over the ranges. With ``forces=SATURATING`` the muscle ``SF``
    is too weak to hold the shoulder at the reach posture (muscles at their bounds).
    """
    return planar_chain_xml(3, muscles=muscles, force=force, forces=forces)


def planar_two_hinge_xml(*, muscles: bool = True, force: float = 1000.0) -> str:
    """The planar two-hinge arm: :func:`planar_chain_xml` with ``n=2``, the n-joint form of the planar arm.

    Joints from the world: ``shoulder, elbow`` (hinges along -y, the arm in the
    world x-z plane), links 0.3, 0.3 m of 1.5, 1.2 kg; ``tip`` at the forearm's
    end. Muscles (6): ``SF, SE, EF, EE, SEF, SEE``. Checked at
    :data:`REACH_PLANAR2` ``{"shoulder": 0.4, "elbow": 0.9}``.
    """
    return planar_chain_xml(2, muscles=muscles, force=force)


def few_muscles_xml(*, muscles: bool = True) -> str:
    """A refusal: the three-link planar arm with two muscles (``SEF, SEE``) for three independent joints."""
    return planar_chain_xml(3, muscles=muscles, keep=("SEF", "SEE"))


def free_root_xml(*, muscles: bool = True) -> str:
    """A refusal: the three-link planar arm whose base body ``base`` floats on a free joint ``root``.

    Joints: ``root`` (free), ``shoulder, elbow, wrist``; the ten muscles of
    :func:`three_link_planar_xml`, their origins on ``base``.
    """
    return planar_chain_xml(3, muscles=muscles, free_root=True)


# ---------------------------------------------------------------------------------------------
# Arms in 3D


def _site_paths(paths: dict) -> tuple[dict, list]:
    """Sites and tendons of muscles given as ``name -> ((body, (x, y, z)), ...)`` points in body frames.

    The k-th point of muscle ``name`` is the site ``name_k``; returns
    ``{body: "<site .../> ..."}`` and the tendons for :func:`_document`.
    """
    sites: dict[str, list[str]] = {}
    tendons = []
    for name, points in paths.items():
        names = []
        for k, (body, pos) in enumerate(points):
            names.append(f"{name}_{k}")
            sites.setdefault(body, []).append(f'<site name="{name}_{k}" pos="{_fmt(pos)}"/>')
        tendons.append((name, tuple(names)))
    return {b: " ".join(s) for b, s in sites.items()}, tendons


#: Joints of :func:`four_joint_3d_xml` from the world, with their ranges (rad).
ARM3D_RANGES = {
    "shoulder_flex": (-0.5, 2.0),
    "shoulder_abd": (-0.3, 1.2),
    "shoulder_rot": (-1.0, 1.0),
    "elbow": (0.0, 2.3),
}
#: Reach postures (rad) at which the tests check the 3D arm; the first is the reach posture.
REACH_3D = (
    {"shoulder_flex": 1.0, "shoulder_abd": 0.2, "shoulder_rot": 0.3, "elbow": 1.2},
    {"shoulder_flex": 0.3, "shoulder_abd": 0.6, "shoulder_rot": -0.4, "elbow": 0.5},
    {"shoulder_flex": 1.6, "shoulder_abd": 0.0, "shoulder_rot": 0.0, "elbow": 1.8},
)
#: Muscle paths of the 3D arm: points in the frames of ``thorax`` (the world, shoulder at the origin),
#: ``humerus`` (the upper arm along -z, 0.3 m) and ``forearm`` (along -z from the elbow, 0.27 m).
ARM3D_PATHS = {
    "delt_ant": (("thorax", (0.05, 0.03, 0.06)), ("humerus", (0.025, 0.0, -0.12))),
    "delt_post": (("thorax", (-0.05, 0.03, 0.06)), ("humerus", (-0.025, 0.0, -0.12))),
    "delt_mid": (("thorax", (0.0, 0.07, 0.05)), ("humerus", (0.0, 0.025, -0.12))),
    "pec": (("thorax", (0.07, -0.12, -0.02)), ("humerus", (0.015, 0.01, -0.07))),
    "lat": (("thorax", (-0.06, -0.12, -0.15)), ("humerus", (-0.01, -0.015, -0.08))),
    "infraspinatus": (("thorax", (-0.07, -0.05, 0.0)), ("humerus", (0.0, 0.025, -0.03))),
    "subscapularis": (("thorax", (0.07, -0.05, 0.0)), ("humerus", (0.0, 0.025, -0.03))),
    "teres": (("thorax", (-0.06, -0.06, -0.1)), ("humerus", (-0.02, 0.0, -0.08))),
    "biceps": (
        ("thorax", (0.03, 0.02, 0.03)),
        ("humerus", (0.03, 0.0, -0.15)),
        ("forearm", (0.02, 0.0, -0.05)),
    ),
    "triceps_long": (
        ("thorax", (-0.03, 0.01, -0.03)),
        ("humerus", (-0.03, 0.0, -0.2)),
        ("forearm", (-0.025, 0.0, 0.025)),
    ),
    "brachialis": (("humerus", (0.015, 0.0, -0.18)), ("forearm", (0.02, 0.0, -0.04))),
    "triceps_lat": (("humerus", (-0.02, 0.0, -0.18)), ("forearm", (-0.025, 0.0, 0.025))),
}


def _place_sites(bodies: str, sites: dict) -> str:
    """``bodies`` with each body's sites in place of its marker ``<!--sites:body-->``."""
    for body, text in sites.items():
        if f"<!--sites:{body}-->" not in bodies:
            raise ValueError(f"muscle sites on a body the model lacks: {body}")
        bodies = bodies.replace(f"<!--sites:{body}-->", text)
    return bodies


def _arm3d(paths: dict, *, ball: bool = False, hand: str = "") -> tuple[str, list]:
    """The bodies of the 3D arm (sites from ``paths``) and its tendons; ``hand`` goes in the forearm."""
    sites, tendons = _site_paths(paths)
    r = ARM3D_RANGES
    if ball:
        shoulder = """<body name="humerus">
        <joint name="shoulder" type="ball" range="0 1.5"/>
        {humerus}
      </body>"""
    else:
        shoulder = f"""<body name="humerus_flex">
        <joint name="shoulder_flex" axis="0 -1 0" range="{_fmt(r["shoulder_flex"])}"/>
        {PHANTOM}
        <body name="humerus_abd">
          <joint name="shoulder_abd" axis="1 0 0" range="{_fmt(r["shoulder_abd"])}"/>
          {PHANTOM}
          <body name="humerus">
            <joint name="shoulder_rot" axis="0 0 1" range="{_fmt(r["shoulder_rot"])}"/>
            {{humerus}}
          </body>
        </body>
      </body>"""
    humerus = f"""<inertial pos="0 0 -0.15" mass="1.8" diaginertia="0.014 0.014 0.002"/>
            <geom type="capsule" size="0.025" fromto="0 0 0 0 0 -0.3"/>
            <!--sites:humerus-->
            <body name="forearm" pos="0 0 -0.3">
              <joint name="elbow" axis="0 -1 0" range="{_fmt(r["elbow"])}"/>
              <inertial pos="0 0 -0.12" mass="1.2" diaginertia="0.008 0.008 0.001"/>
              <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.27"/>
              <!--sites:forearm-->
              {hand or '<site name="tip" pos="0 0 -0.27"/>'}
            </body>"""
    bodies = f"""<body name="thorax">
      <geom type="box" size="0.08 0.12 0.2" pos="0 -0.18 -0.15"/>
      <!--sites:thorax-->
      {shoulder.replace("{humerus}", humerus)}
    </body>"""
    return _place_sites(bodies, sites), tendons


#: Muscle length ranges (m) of the 3D arm, sampled over the joint ranges and rounded out.
ARM3D_LENGTH_RANGES = {
    "delt_ant": (0.03, 0.22),
    "delt_post": (0.1, 0.22),
    "delt_mid": (0.04, 0.21),
    "pec": (0.08, 0.22),
    "lat": (0.11, 0.29),
    "infraspinatus": (0.05, 0.14),
    "subscapularis": (0.05, 0.14),
    "teres": (0.03, 0.22),
    "biceps": (0.19, 0.41),
    "triceps_long": (0.22, 0.4),
    "brachialis": (0.06, 0.18),
    "triceps_lat": (0.08, 0.17),
}


def four_joint_3d_xml(*, muscles: bool = True, force: float = 1000.0, forces: dict | None = None) -> str:
    """A non-planar arm: a shoulder of three hinges on nested bodies and an elbow, 12 muscles.

    Joints from the world (:data:`ARM3D_RANGES`): ``shoulder_flex`` (about
    -y: positive raises the arm forward, on the phantom body ``humerus_flex``),
    ``shoulder_abd`` (about x: positive raises it sideways to +y, on the phantom
    ``humerus_abd``), ``shoulder_rot`` (about the upper arm's long axis z, on
    ``humerus``), ``elbow`` (about -y of the humerus: positive flexes). At zero
    the arm hangs along -z from the shoulder at the origin; ``tip`` at the
    forearm's end (the hand), 0.57 m below the shoulder. The thorax is a fixed
    body at the origin. Muscles (:data:`ARM3D_PATHS`, straight segments through
    sites): shoulder ``delt_ant, delt_post, delt_mid, pec, lat, infraspinatus,
    subscapularis, teres``, over shoulder and elbow ``biceps, triceps_long``,
    elbow ``brachialis, triceps_lat``. At the postures :data:`REACH_3D` (the
    first, ``{"shoulder_flex": 1.0, "shoulder_abd": 0.2, "shoulder_rot": 0.3,
    "elbow": 1.2}``, is the reach posture) W (4 x 12) has rank 4 and each joint
    muscles of both signs.
    """
    bodies, tendons = _arm3d(ARM3D_PATHS)
    return _document(
        "four joint arm", bodies, tendons, ARM3D_LENGTH_RANGES, muscles=muscles, force=force, forces=forces
    )


def ball_joint_xml(*, muscles: bool = True) -> str:
    """A refusal: the 3D arm with its three shoulder hinges replaced by one ball joint ``shoulder``.

    Joints from the world: ``shoulder`` (ball, cone range 1.5 rad), ``elbow``;
    bodies ``thorax, humerus, forearm``; the 12 muscles of :func:`four_joint_3d_xml`.
    """
    bodies, tendons = _arm3d(ARM3D_PATHS, ball=True)
    return _document(
        "ball joint arm", bodies, tendons, ARM3D_LENGTH_RANGES, muscles=muscles, force=1000.0, forces=None
    )


# ---------------------------------------------------------------------------------------------
# Coupled joints


#: Joints of :func:`coupled_xml` from the world, with their ranges (rad).
COUPLED_RANGES = {
    "clav_elv": (-0.1, 0.4),
    "scap_rot": (-0.45, 0.15),
    "shoulder_abd": (-0.2, 1.4),
    "shoulder_flex": (-0.5, 2.0),
    "elbow": (0.0, 2.3),
    "wrist": (-0.8, 0.8),
}
#: The coupled joints of :func:`coupled_xml`: joint -> (the joint it follows, coefficient), i.e.
#: ``q[joint] = coefficient * q[followed]`` (polycoef ``0 coefficient 0 0 0``).
COUPLING = {"clav_elv": ("shoulder_abd", 0.25), "scap_rot": ("shoulder_flex", -0.2)}
#: The independent joints of :func:`coupled_xml`, from the world.
INDEPENDENT = ("shoulder_abd", "shoulder_flex", "elbow", "wrist")
#: Reach postures (rad) of :func:`coupled_xml`, the coupled joints where the equalities put them.
REACH_COUPLED = (
    {
        "clav_elv": 0.1,
        "scap_rot": -0.2,
        "shoulder_abd": 0.4,
        "shoulder_flex": 1.0,
        "elbow": 1.2,
        "wrist": -0.2,
    },
    {
        "clav_elv": 0.025,
        "scap_rot": -0.06,
        "shoulder_abd": 0.1,
        "shoulder_flex": 0.3,
        "elbow": 0.6,
        "wrist": 0.4,
    },
)
#: Muscle paths of :func:`coupled_xml` in the frames of ``thorax`` (the world), ``clavicle`` (along +y,
#: 0.14 m), ``scapula``, ``humerus`` (along -z, 0.3 m), ``forearm`` (along -z, 0.26 m) and ``hand``.
COUPLED_PATHS = {
    "trapezius": (("thorax", (0.0, 0.0, 0.1)), ("clavicle", (0.0, 0.1, 0.01))),
    "serratus": (("thorax", (0.05, 0.0, -0.1)), ("scapula", (0.0, 0.0, -0.05))),
    "delt_ant": (("scapula", (0.05, 0.01, 0.03)), ("humerus", (0.025, 0.0, -0.12))),
    "delt_post": (("scapula", (-0.05, 0.01, 0.03)), ("humerus", (-0.025, 0.0, -0.12))),
    "delt_mid": (("scapula", (0.0, 0.04, 0.03)), ("humerus", (0.0, 0.025, -0.12))),
    "pec": (("thorax", (0.07, 0.0, -0.05)), ("humerus", (0.015, -0.01, -0.07))),
    "lat": (("thorax", (-0.06, 0.0, -0.2)), ("humerus", (-0.01, -0.015, -0.08))),
    "biceps": (
        ("scapula", (0.03, 0.0, 0.0)),
        ("humerus", (0.03, 0.0, -0.15)),
        ("forearm", (0.02, 0.0, -0.05)),
    ),
    "triceps_long": (
        ("scapula", (-0.03, 0.0, -0.03)),
        ("humerus", (-0.03, 0.0, -0.2)),
        ("forearm", (-0.025, 0.0, 0.025)),
    ),
    "brachialis": (("humerus", (0.015, 0.0, -0.18)), ("forearm", (0.02, 0.0, -0.04))),
    "triceps_lat": (("humerus", (-0.02, 0.0, -0.18)), ("forearm", (-0.025, 0.0, 0.025))),
    "wrist_flex": (("forearm", (0.02, 0.0, -0.2)), ("hand", (0.02, 0.0, -0.02))),
    "wrist_ext": (("forearm", (-0.02, 0.0, -0.2)), ("hand", (-0.02, 0.0, -0.02))),
}
#: Muscle length ranges (m) of :func:`coupled_xml`, sampled over the independent joints' ranges.
COUPLED_LENGTH_RANGES = {
    "trapezius": (0.11, 0.17),
    "serratus": (0.15, 0.22),
    "delt_ant": (0.04, 0.2),
    "delt_post": (0.11, 0.21),
    "delt_mid": (0.09, 0.19),
    "pec": (0.14, 0.29),
    "lat": (0.17, 0.37),
    "biceps": (0.2, 0.41),
    "triceps_long": (0.23, 0.39),
    "brachialis": (0.06, 0.18),
    "triceps_lat": (0.08, 0.17),
    "wrist_flex": (0.04, 0.11),
    "wrist_ext": (0.04, 0.11),
}


def coupled_xml(*, muscles: bool = True, force: float = 1000.0, forces: dict | None = None) -> str:
    """A shoulder girdle whose two joints follow the shoulder by joint equalities, as in MyoSuite's myoArm.

    Joints from the world (:data:`COUPLED_RANGES`): ``clav_elv`` (about x on
    ``clavicle``: positive raises its lateral end), ``scap_rot`` (about -y on
    ``scapula``), ``shoulder_abd`` (about x, on the phantom ``humerus_abd``),
    ``shoulder_flex`` (about -y, on ``humerus``), ``elbow`` (about -y), ``wrist``
    (about -y, on ``hand``); ``tip`` 0.1 m beyond the wrist. Six chain joints:
    two coupled (:data:`COUPLING`: ``clav_elv = 0.25 shoulder_abd`` by
    ``<joint joint1="clav_elv" joint2="shoulder_abd" polycoef="0 0.25 0 0 0"/>``,
    ``scap_rot = -0.2 shoulder_flex``), four independent (:data:`INDEPENDENT`).
    Muscles (13, :data:`COUPLED_PATHS`): ``trapezius`` (clavicle only),
    ``serratus`` (both girdle joints), ``delt_ant, delt_post, delt_mid``,
    ``pec, lat`` (from the thorax over the girdle and the shoulder), ``biceps,
    triceps_long`` (shoulder and elbow), ``brachialis, triceps_lat`` (elbow),
    ``wrist_flex, wrist_ext``. At :data:`REACH_COUPLED` (the first, ``{"clav_elv":
    0.1, "scap_rot": -0.2, "shoulder_abd": 0.4, "shoulder_flex": 1.0, "elbow":
    1.2, "wrist": -0.2}``, is the reach posture) the moment arms on the
    independent joints, ``W_ind = W_indep + W_coupled * coefficient`` (4 x 13),
    have rank 4 and both signs at every independent joint.
    """
    r = {j: _fmt(v) for j, v in COUPLED_RANGES.items()}
    bodies = f"""<body name="thorax">
      <geom type="box" size="0.08 0.1 0.2" pos="0 -0.12 -0.15"/>
      <!--sites:thorax-->
      <body name="clavicle" pos="0 0.02 0">
        <joint name="clav_elv" axis="1 0 0" range="{r["clav_elv"]}"/>
        <inertial pos="0 0.07 0" mass="0.15" diaginertia="0.0003 0.00002 0.0003"/>
        <geom type="capsule" size="0.01" fromto="0 0 0 0 0.14 0"/>
        <!--sites:clavicle-->
        <body name="scapula" pos="0 0.14 0">
          <joint name="scap_rot" axis="0 -1 0" range="{r["scap_rot"]}"/>
          <inertial pos="-0.03 0 -0.05" mass="0.3" diaginertia="0.0005 0.0005 0.0003"/>
          <!--sites:scapula-->
          <body name="humerus_abd" pos="0 0.02 -0.02">
            <joint name="shoulder_abd" axis="1 0 0" range="{r["shoulder_abd"]}"/>
            {PHANTOM}
            <body name="humerus">
              <joint name="shoulder_flex" axis="0 -1 0" range="{r["shoulder_flex"]}"/>
              <inertial pos="0 0 -0.15" mass="1.8" diaginertia="0.014 0.014 0.002"/>
              <geom type="capsule" size="0.025" fromto="0 0 0 0 0 -0.3"/>
              <!--sites:humerus-->
              <body name="forearm" pos="0 0 -0.3">
                <joint name="elbow" axis="0 -1 0" range="{r["elbow"]}"/>
                <inertial pos="0 0 -0.12" mass="1.2" diaginertia="0.008 0.008 0.001"/>
                <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.26"/>
                <!--sites:forearm-->
                <body name="hand" pos="0 0 -0.26">
                  <joint name="wrist" axis="0 -1 0" range="{r["wrist"]}"/>
                  <inertial pos="0 0 -0.05" mass="0.4" diaginertia="0.0004 0.0004 0.0001"/>
                  <geom type="box" size="0.02 0.04 0.05" pos="0 0 -0.05"/>
                  <!--sites:hand-->
                  <site name="tip" pos="0 0 -0.1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>"""
    sites, tendons = _site_paths(COUPLED_PATHS)
    equality = "\n    ".join(
        f'<joint name="{j}_follows" joint1="{j}" joint2="{f}" polycoef="0 {c!r} 0 0 0"/>'
        for j, (f, c) in COUPLING.items()
    )
    return _document(
        "coupled arm",
        _place_sites(bodies, sites),
        tendons,
        COUPLED_LENGTH_RANGES,
        muscles=muscles,
        force=force,
        forces=forces,
        equality=equality,
    )


# ---------------------------------------------------------------------------------------------
# A hand with a thumb off the path to the tip


#: Ranges (rad) of the hand's joints: the wrist on the path to the tip, the thumb's two off it.
HAND_RANGES = {"wrist": (-0.8, 0.8), "thumb_abd": (-0.5, 1.0), "thumb_flex": (-0.2, 1.2)}
#: The reach posture of :func:`hand_xml` (rad): the 3D arm's, the wrist and the thumb's joints.
REACH_HAND = {**REACH_3D[0], "wrist": -0.2, "thumb_abd": 0.3, "thumb_flex": 1.1}
#: Peak force (N) of each thumb muscle: too weak to hold the thumb against gravity at the reach posture.
THUMB_FORCE = 0.05
#: Muscle paths of the wrist and the thumb in the frames of ``forearm``, ``hand`` (its origin at the wrist),
#: ``thumb`` and ``thumb_distal``.
WRIST_PATHS = {
    "wrist_flex": (("forearm", (0.02, 0.0, -0.21)), ("hand", (0.02, 0.0, -0.02))),
    "wrist_ext": (("forearm", (-0.02, 0.0, -0.21)), ("hand", (-0.02, 0.0, -0.02))),
}
THUMB_PATHS = {
    "thumb_abductor": (("hand", (0.015, 0.07, -0.03)), ("thumb", (0.02, 0.008, 0.0))),
    "thumb_flexor": (
        ("hand", (0.02, 0.02, -0.07)),
        ("thumb", (0.03, 0.0, -0.01)),
        ("thumb_distal", (0.015, 0.0, -0.008)),
    ),
}
#: Muscle length ranges (m) of the wrist's and the thumb's muscles, sampled over their joints' ranges.
HAND_LENGTH_RANGES = {
    "wrist_flex": (0.05, 0.11),
    "wrist_ext": (0.05, 0.11),
    "thumb_abductor": (0.01, 0.06),
    "thumb_flexor": (0.04, 0.1),
}


def hand_xml(
    *,
    thumb: str = "weak",
    wrist: bool = True,
    muscles: bool = True,
    force: float = 1000.0,
    thumb_force: float = THUMB_FORCE,
) -> str:
    """The 3D arm with a hand: the tip on a rigid finger, a thumb of two hinges on a branch off the path.

    Joints from the world to the tip: those of :func:`four_joint_3d_xml`
    (``shoulder_flex, shoulder_abd, shoulder_rot, elbow``), then ``wrist`` (about
    -y of ``hand``, if ``wrist``); the tip site ``tip`` is on the rigid finger
    body ``index`` (welded to ``hand``, 0.15 m beyond the wrist). Off the path:
    the thumb, body ``thumb`` on ``hand`` with ``thumb_abd`` (about the hand's
    long axis z) and body ``thumb_distal`` with ``thumb_flex`` (about y), in
    :data:`HAND_RANGES`; MuJoCo's joint order is ``shoulder_flex, shoulder_abd,
    shoulder_rot, elbow, [wrist,] thumb_abd, thumb_flex``. Muscles: the 12 of
    the 3D arm, ``wrist_flex, wrist_ext`` with ``wrist``, and with ``thumb="weak"``
    ``thumb_abductor`` (over ``thumb_abd``) and ``thumb_flexor`` (over both thumb
    joints) of peak force ``thumb_force`` (N): at :data:`REACH_HAND` their full
    force cannot hold the thumb against gravity, so a controller must hold it;
    with ``thumb="none"`` the thumb has no muscles. With ``muscles`` False all are motors.
    """
    if thumb not in ("weak", "none"):
        raise ValueError('thumb must be "weak" or "none"')
    r = {j: _fmt(v) for j, v in HAND_RANGES.items()}
    wrist_joint = f'<joint name="wrist" axis="0 -1 0" range="{r["wrist"]}"/>' if wrist else ""
    hand = f"""<body name="hand" pos="0 0 -0.27">
                {wrist_joint}
                <inertial pos="0 0 -0.04" mass="0.35" diaginertia="0.0003 0.0003 0.0001"/>
                <geom type="box" size="0.015 0.04 0.04" pos="0 0 -0.04"/>
                <!--sites:hand-->
                <body name="index" pos="0 0 -0.08">
                  <inertial pos="0 0 -0.035" mass="0.03" diaginertia="1.2e-5 1.2e-5 1e-6"/>
                  <geom type="capsule" size="0.008" fromto="0 0 0 0 0 -0.07"/>
                  <site name="tip" pos="0 0 -0.07"/>
                </body>
                <body name="thumb" pos="0.015 0.03 -0.02">
                  <joint name="thumb_abd" axis="0 0 1" range="{r["thumb_abd"]}"/>
                  <inertial pos="0.02 0 0" mass="0.02" diaginertia="1e-6 3e-6 3e-6"/>
                  <geom type="capsule" size="0.009" fromto="0 0 0 0.04 0 0"/>
                  <!--sites:thumb-->
                  <body name="thumb_distal" pos="0.04 0 0">
                    <joint name="thumb_flex" axis="0 1 0" range="{r["thumb_flex"]}"/>
                    <inertial pos="0.015 0 0" mass="0.015" diaginertia="5e-7 1.5e-6 1.5e-6"/>
                    <geom type="capsule" size="0.008" fromto="0 0 0 0.03 0 0"/>
                    <!--sites:thumb_distal-->
                  </body>
                </body>
              </body>"""
    paths = dict(ARM3D_PATHS)
    if wrist:
        paths.update(WRIST_PATHS)
    if thumb == "weak":
        paths.update(THUMB_PATHS)
    bodies, tendons = _arm3d(paths, hand=hand)
    forces = {n: thumb_force for n in THUMB_PATHS} if thumb == "weak" else None
    ranges = {**ARM3D_LENGTH_RANGES, **HAND_LENGTH_RANGES}
    return _document("arm with a hand", bodies, tendons, ranges, muscles=muscles, force=force, forces=forces)
