"""The simulation layer: the control law, the compiled kernel, batches, metrics, results.

Bottom to top: :mod:`.record` (the kernel's settings record and status
codes), :mod:`.metrics`, :mod:`.result`, :mod:`.control` (u_f, the camera's
delay line, the control law), :mod:`.kernel` (the closed loop),
:mod:`.prepare` (scenario to kernel inputs), :mod:`.batch` (many runs in
parallel), :mod:`.realtime` (the controller alone, stepped by the caller).
Loads neither matplotlib nor mujoco.
"""

from .batch import BatchResult, prepare_runs, run_prepared, simulate_many
from .control import feedforward_input, internal_force_feedforward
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
    "feedforward_input",
    "internal_force_feedforward",
    "prepare",
    "prepare_runs",
    "resolve",
    "run_prepared",
    "simulate_many",
]
