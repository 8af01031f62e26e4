"""The physics layer: kinematics, muscle geometry and dynamics of the arm, Hill-type muscles.

Pure functions of the posture (and speed), each public one validating its
input and calling the compiled core the kernel inlines: one copy of the
physics. Reads the records of :mod:`musculo.config`; knows nothing of
controllers or runs.
"""

from .dynamics import coriolis, energy, forward_dynamics, gravity_stiffness, gravity_torque, inertia_matrix
from .hill import (
    activation_rate,
    default_length_range,
    hill_parameters,
    muscle_command,
    muscle_curves,
    muscle_tension,
)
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
    "activation_rate",
    "check_rank",
    "coriolis",
    "default_length_range",
    "end_point",
    "end_point_record",
    "energy",
    "force_to_tension",
    "forward_dynamics",
    "gravity_stiffness",
    "gravity_torque",
    "hill_parameters",
    "inertia_matrix",
    "inverse_kinematics",
    "jacobian",
    "moment_arm_pinv",
    "moment_arms",
    "muscle_length_hessians",
    "muscle_command",
    "muscle_curves",
    "muscle_lengths",
    "muscle_tension",
    "null_space_projector",
    "site_positions",
]
