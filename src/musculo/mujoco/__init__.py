"""MuJoCo interoperability: MJCF export, user models, MuJoCo as the plant.

Needs the ``mujoco`` extra only to load or step a model
(:func:`~musculo.mujoco.mjcf.require_mujoco`); the export is plain XML.
"""

from .chain_geometry import ChainGeometry, Statics
from .chain_model import ChainModel, hold_joints
from .mjcf import END_SITE, export_mjcf, require_mujoco

__all__ = [
    "END_SITE",
    "ChainGeometry",
    "ChainModel",
    "Statics",
    "export_mjcf",
    "hold_joints",
    "require_mujoco",
]
