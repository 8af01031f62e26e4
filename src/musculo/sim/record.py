"""What the compiled loop reads and returns, defined once.

* :data:`RUN_DTYPE`: the scalar settings of one run as one numpy record
  (numba reads its fields by name); a batch is an array of these records.
  The arm, the muscle sites and u_f stay arrays beside it.
* :class:`Status`: how a run ended; the kernel returns its value.
* :class:`Saturation`: how the output limit is enforced, as the kernel codes it.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

__all__ = ["RUN_DTYPE", "STATUS_REASONS", "MuscleModel", "Saturation", "Status"]

#: The scalar settings of one closed-loop run (SI units; angles in rad).
RUN_DTYPE = np.dtype(
    [
        ("x0", np.float64, (2,)),  # initial end point, m (for the metrics)
        ("xd", np.float64, (2,)),  # target end point, m
        ("theta0", np.float64, (2,)),  # initial posture, at rest, rad
        ("kp", np.float64, (2,)),  # N/m; zeros without feedback
        ("kv", np.float64, (2,)),  # N s/m
        ("ki", np.float64, (2,)),  # N/(m s)
        ("period", np.float64),  # control period Ts, s
        ("substeps", np.int64),  # RK4 steps per period
        ("delay_samples", np.int64),  # camera delay T / Ts
        ("rows", np.int64),  # samples recorded, t = 0 included
        ("alpha_max", np.float64),  # tension limit, N (inf: none)
        ("saturation", np.int64),  # a Saturation code
        ("feedback", np.bool_),  # the PID term is used
        ("max_speed", np.float64),  # divergence bound on |dtheta|, rad/s
        ("muscle_model", np.int64),  # IDEAL or HILL (SPEC sec. 4b)
        ("activation", np.int64),  # Hill commands: 0 inverse, 1 proportional
    ],
    align=True,
)


class Status(IntEnum):
    """How a closed-loop run ended."""

    FINISHED = 0
    NON_FINITE = 1
    TOO_FAST = 2


#: What each status means, as ``Result.reason`` says it (empty: finished).
STATUS_REASONS = {
    Status.FINISHED: "",
    Status.NON_FINITE: "non-finite state",
    Status.TOO_FAST: "joint speed beyond sim.max_speed",
}


class Saturation(IntEnum):
    """How ``alpha_max`` is enforced (SPEC sec. 5); NONE whenever there is no limit."""

    NONE = 0
    SCALE = 1  # alpha = v alpha_bar (eq. 10, 18)
    CLIP = 2  # element-wise


class MuscleModel(IntEnum):
    """What the muscles are: ideal tension sources (the paper) or Hill-type (SPEC sec. 4b)."""

    IDEAL = 0
    HILL = 1


# plain ints for the compiled code, which reads them as constants
FINISHED, NON_FINITE, TOO_FAST = (int(s) for s in Status)
SCALE, CLIP = int(Saturation.SCALE), int(Saturation.CLIP)
HILL = int(MuscleModel.HILL)
