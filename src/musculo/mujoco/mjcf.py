"""MJCF export of a scenario's arm, for MuJoCo.

:func:`export_mjcf` writes the plant of a scenario (SPEC sec. 1-4) as a MuJoCo
model: the plane of motion is x-y with gravity along -y, the shoulder and the
elbow are hinge joints about z, each link is a body whose frame has x along
the link and its origin at the proximal joint, so a muscle site of
:class:`~musculo.params.MuscleGeometry` keeps its coordinates. Each muscle is
a spatial tendon between its two sites, driven by a ``motor`` actuator of the
same name. MuJoCo's positive tendon force pushes (lengthens), so a tension
alpha >= 0 is applied as ``ctrl = -alpha``. With Hill-type muscles
(``[muscles.hill]``, SPEC sec. 4b) each actuator is instead MuJoCo's muscle,
``<general dyntype="muscle" gaintype="muscle" biastype="muscle">``, with
explicit ``lengthrange``, ``gainprm``, ``biasprm``, ``dynprm`` and
``ctrlrange="0 1"``: ``ctrl`` is the muscle command.

Geoms are for looking at the model only: they neither collide nor carry mass
(``inertiafromgeom="false"``; each link's mass, centre of mass and inertia
are its ``<inertial>``).

The export needs no MuJoCo; loading the file does. :func:`require_mujoco` is
the one place that imports the optional dependency.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from ..config.load import load_scenario
from ..config.scenario import Scenario
from ..files import write_text
from ..physics import _hill as H
from ..physics.hill import hill_parameters

__all__ = ["END_SITE", "JOINTS", "export_mjcf", "prepare_model", "require_mujoco", "site_names"]

#: Name of the end-point site of an exported arm.
END_SITE = "end_point"
#: Names of the exported hinge joints, proximal first.
JOINTS = ("shoulder", "elbow")

_LINK_RADIUS = 0.012  # m, drawing only
_SITE_SIZE = 0.006  # m, drawing only


def require_mujoco():
    """Import and return the ``mujoco`` module, or explain how to install it.

    Returns
    -------
    module
        The imported ``mujoco`` package.

    Raises
    ------
    ImportError
        When MuJoCo (the optional ``mujoco`` extra) is not installed.
    """
    try:
        import mujoco
    except ImportError:
        raise ImportError('mujoco is not installed: pip install "musculo[mujoco]"') from None
    return mujoco


def site_names(muscle_name: str) -> tuple[str, str]:
    """Names of the origin and insertion sites of a muscle in an exported model."""
    return f"{muscle_name}_origin", f"{muscle_name}_insertion"


def _num(*values: float) -> str:
    # repr is the shortest string that reads back as the same double
    return " ".join(repr(float(v)) for v in values)


def export_mjcf(scenario: Scenario | str, path: str | Path | None = None) -> str:
    """The scenario's arm and muscles as an MJCF document.

    Parameters
    ----------
    scenario : Scenario or str
        A scenario, a registered name or a TOML path.
    path : str or Path, optional
        Where to write the file; nothing is written when omitted.

    Returns
    -------
    str
        The MJCF text. It holds the two links (true masses, centres of mass
        and inertias of ``scenario.arm``), hinge joints ``shoulder`` and
        ``elbow`` with damping = joint viscosity (N m s/rad), no armature,
        limits, friction loss or contacts; one site per muscle origin and
        insertion (``<muscle>_origin``, ``<muscle>_insertion``), one spatial
        tendon and one unlimited ``motor`` per muscle, and the site
        ``end_point`` at (L2, 0, 0) on link 2. The timestep is
        ``sim.control_period / sim.substeps`` (s) with the RK4 integrator.

    Notes
    -----
    The inertia about z of each link is I_n about its centre of mass; the two
    other principal moments play no part in planar motion and are set equal
    to I_n, which is a valid inertia.
    """
    sc = load_scenario(scenario)
    arm = sc.arm
    root = ET.Element("mujoco", model=f"musculo-{sc.name}")
    ET.SubElement(root, "compiler", inertiafromgeom="false", autolimits="true")
    ET.SubElement(
        root,
        "option",
        gravity=_num(0.0, -arm.gravity, 0.0),
        integrator="RK4",
        timestep=_num(sc.sim.control_period / sc.sim.substeps),
    )
    default = ET.SubElement(root, "default")
    ET.SubElement(
        default, "joint", type="hinge", axis="0 0 1", limited="false", armature="0", frictionloss="0"
    )
    ET.SubElement(default, "geom", contype="0", conaffinity="0", group="1")
    ET.SubElement(default, "site", size=_num(_SITE_SIZE), group="2")

    world = ET.SubElement(root, "worldbody")
    bodies = {"world": world}
    for n, (name, joint) in enumerate(zip(("link1", "link2"), JOINTS, strict=True)):
        # link 1 turns about the world origin, link 2 about the elbow (L1, 0, 0) of link 1
        body = ET.Element("body", name=name, pos=_num(arm.length[0] if n else 0.0, 0.0, 0.0))
        ET.SubElement(body, "joint", name=joint, damping=_num(arm.viscosity[n]))
        ET.SubElement(
            body,
            "inertial",
            pos=_num(arm.com[n], 0.0, 0.0),
            mass=_num(arm.mass[n]),
            diaginertia=_num(*[arm.inertia[n]] * 3),
        )
        ET.SubElement(
            body,
            "geom",
            name=name,
            type="capsule",
            size=_num(_LINK_RADIUS),
            fromto=_num(0.0, 0.0, 0.0, arm.length[n], 0.0, 0.0),
        )
        bodies[name] = body

    tendons = ET.Element("tendon")
    actuators = ET.Element("actuator")
    hill = None if sc.hill is None else hill_parameters(sc.hill, sc.arm, sc.muscles)
    for j, muscle in enumerate(sc.muscles.muscles):
        origin, insertion = site_names(muscle.name)
        ET.SubElement(bodies[muscle.origin_body], "site", name=origin, pos=_num(*muscle.origin, 0.0))
        ET.SubElement(bodies[muscle.insertion_body], "site", name=insertion, pos=_num(*muscle.insertion, 0.0))
        spatial = ET.SubElement(tendons, "spatial", name=muscle.name, width="0.003")
        ET.SubElement(spatial, "site", site=origin)
        ET.SubElement(spatial, "site", site=insertion)
        if hill is not None:
            p = hill[j]
            # MuJoCo's muscle: prm = (range, force, scale, lmin, lmax, vmax, fpmax, fvmax);
            # scale is unused with a positive force
            prm = _num(
                p[H.R0], p[H.R1], p[H.F0], 200.0, p[H.LMIN], p[H.LMAX], p[H.VMAX], p[H.FPMAX], p[H.FVMAX]
            )
            ET.SubElement(
                actuators,
                "general",
                name=muscle.name,
                tendon=muscle.name,
                gear="1",
                dyntype="muscle",
                gaintype="muscle",
                biastype="muscle",
                lengthrange=_num(p[H.LO], p[H.HI]),
                gainprm=prm,
                biasprm=prm,
                dynprm=_num(p[H.TAU_ACT], p[H.TAU_DEACT], 0.0),
                ctrllimited="true",
                ctrlrange="0 1",
                actlimited="true",
                actrange="0 1",
                forcelimited="false",
            )
            continue
        # ctrl = -tension: a positive tendon force pushes
        ET.SubElement(
            actuators,
            "motor",
            name=muscle.name,
            tendon=muscle.name,
            gear="1",
            ctrllimited="false",
            forcelimited="false",
        )
    ET.SubElement(bodies["link2"], "site", name=END_SITE, pos=_num(arm.length[1], 0.0, 0.0))
    # the links are attached last, so that each body lists its own sites first
    bodies["link1"].append(bodies["link2"])
    world.append(bodies["link1"])
    root.extend([tendons, actuators])

    ET.indent(root)
    if hill is None:
        text = "<!-- exported by musculo; actuator ctrl = -(muscle tension in N) -->\n"
    else:
        text = "<!-- exported by musculo; Hill-type muscles: actuator ctrl = muscle command in [0, 1] -->\n"
    text += ET.tostring(root, encoding="unicode") + "\n"
    if path is not None:
        write_text(path, text)
    return text


def prepare_model(mujoco, model, timestep: float):
    """Set the integration options every plant model runs with, in place."""
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.timestep = timestep
    # a bad state must show as one (and end the run), not be reset to qpos0
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
