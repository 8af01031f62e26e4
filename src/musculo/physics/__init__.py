"""The physics layer: kinematics, muscle geometry and dynamics of the arm.

Pure functions of the posture (and speed), each public one validating its
input and calling the compiled core the kernel inlines: one copy of the
physics. Reads the records of :mod:`musculo.config`; knows nothing of
controllers or runs.
"""

from .dynamics import coriolis, energy, forward_dynamics, gravity_stiffness, gravity_torque, inertia_matrix
from .kinematics import end_point, end_point_record, inverse_kinematics, jacobian
from .muscles import (
    check_rank,
    force_to_tension,
    moment_arm_pinv,
    moment_arms,
    muscle_length_hessians,
    muscle_lengths,
    null_space_projector,
    site_positions,
)

__all__ = [
    "check_rank",
    "coriolis",
    "end_point",
    "end_point_record",
    "energy",
    "force_to_tension",
    "forward_dynamics",
    "gravity_stiffness",
    "gravity_torque",
    "inertia_matrix",
    "inverse_kinematics",
    "jacobian",
    "moment_arm_pinv",
    "moment_arms",
    "muscle_length_hessians",
    "muscle_lengths",
    "null_space_projector",
    "site_positions",
]
