"""The simulation layer: the kernel's record, the compiled closed loop, batches, metrics, results.

Bottom to top: :mod:`.record` (the kernel's settings record, status codes
and bundles), :mod:`.metrics`, :mod:`.result`, :mod:`._control_law` (one
compiled controller sample: the camera's delay line, the control law, the
limit), :mod:`._loop` (the closed loop every plant runs), :mod:`.prepare`
(scenario to kernel inputs), :mod:`.batch` (many prepared runs in
parallel, in SIMD lanes where they can), :mod:`.loop_maps` (the loop as maps
of a state, for the stability analysis), :mod:`.realtime` (the controller
alone, stepped by the caller). What the controller computes before a run
(u_f) is :mod:`musculo.control`; :func:`musculo.simulate_many` runs a
scenario's overrides. Loads neither matplotlib nor mujoco.
"""

from .batch import BatchResult, prepare_runs, run_prepared
from .prepare import PreparedRun, prepare, resolve
from .realtime import Controller, ControllerOutput
from .record import RUN_DTYPE, STATUS_REASONS, Saturation, Status
from .result import Result

__all__ = [
    "RUN_DTYPE",
    "STATUS_REASONS",
    "BatchResult",
    "Controller",
    "ControllerOutput",
    "PreparedRun",
    "Result",
    "Saturation",
    "Status",
    "prepare",
    "prepare_runs",
    "resolve",
    "run_prepared",
]
