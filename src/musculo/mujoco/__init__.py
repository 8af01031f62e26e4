"""MuJoCo interoperability: MJCF export, user models, MuJoCo as the plant.

Needs the ``mujoco`` extra only to load or step a model
(:func:`~musculo.mujoco.mjcf.require_mujoco`); the export is plain XML.
"""

from .mjcf import END_SITE, export_mjcf, require_mujoco

__all__ = ["END_SITE", "export_mjcf", "require_mujoco"]
