"""MyoSuite's myoArm as its reach task builds it: rigid fingers, IFtip on the index, a target site.

MyoSuite's ``myoArmReachFixed-v0`` loads MyoHub/myo_sim's ``arm/myoarm.xml``
and edits it with ``edit_fn_arm_reaching``
(``myosuite/envs/myo/myoedits/__init__.py``): every phalanx of the five
digits is deleted and added back as a body of its own meshes without a joint
(the fingers become rigid; the thumb keeps its two carpometacarpal joints),
the index's ``IFtip`` site is put back on ``distph2`` at twice its size, and a
world site ``IFtip_target`` marks (-0.2, -0.2, 1.2) m. This script makes the
same edit with ``mujoco.MjSpec`` and saves the model next to ``myoarm.xml``
(so its mesh paths resolve), as ``myoarm_reach.xml``.

Run ``python build_model.py PATH/TO/myo_sim``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco

DIGITS = ("firstmc", "secondmc", "thirdmc", "fourthmc", "fifthmc")
TARGET = (-0.2, -0.2, 1.2)


def reach_spec(path: Path) -> mujoco.MjSpec:
    """The spec of ``myoarm.xml`` at ``path`` with MyoSuite's reach edit."""
    spec = mujoco.MjSpec.from_file(str(path))
    phalanges = {}
    for root in DIGITS:
        phalanges[root] = []
        child = spec.body(root).first_body()
        while child is not None:
            meshes = [g.name for g in child.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH]
            phalanges[root].append((child.name, child.pos.copy(), meshes))
            child = child.first_body()
    site = spec.site("IFtip")
    tip = {"name": site.name, "size": site.size.copy(), "pos": site.pos.copy(), "rgba": site.rgba.copy()}
    for root in DIGITS:
        child = spec.body(root).first_body()
        if child is not None:
            spec.delete(child)
    for root in DIGITS:
        body = spec.body(root)
        for name, pos, meshes in phalanges[root]:
            body.add_body(name=name, pos=pos)
            for mesh in meshes:
                spec.body(name).add_geom(meshname=mesh, name=name, type=mujoco.mjtGeom.mjGEOM_MESH)
            if name == "distph2":
                spec.body(name).add_site(
                    name=tip["name"], size=tip["size"] * 2, pos=tip["pos"], rgba=tip["rgba"]
                )
            body = spec.body(name)
    spec.body("world").add_site(
        name="IFtip_target",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[0.02, 0.02, 0.02],
        pos=list(TARGET),
        rgba=[0.0, 0.0, 1.0, 0.3],
    )
    return spec


def build(myo_sim: Path) -> Path:
    """Write ``arm/myoarm_reach.xml`` into the myo_sim checkout ``myo_sim``; its path."""
    source = myo_sim / "arm" / "myoarm.xml"
    if not source.is_file():
        raise SystemExit(f"build_model.py: {source} does not exist (give the folder of a myo_sim checkout)")
    spec = reach_spec(source)
    spec.compile()
    out = source.with_name("myoarm_reach.xml")
    tmp = out.with_suffix(".xml.part")
    tmp.write_text(spec.to_xml())
    tmp.replace(out)
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("myo_sim", type=Path, help="a checkout of MyoHub/myo_sim")
    print(f"wrote {build(parser.parse_args().myo_sim)}")
