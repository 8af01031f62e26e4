"""What the compiled loop reads and returns, defined once.

* :data:`RUN_DTYPE`: the scalar settings of one run as one numpy record
  (numba reads its fields by name); a batch is an array of these records.
* :class:`Inputs` and :class:`Record`: the two bundles the compiled loop
  takes, what a run reads (the settings record beside the packed arrays)
  and what it writes (the time series).
* :class:`Status`: how a run ended; the kernel returns its value.
* :class:`Saturation`: how the output limit is enforced, as the kernel codes it.
"""

from __future__ import annotations

import math
import os
from collections import namedtuple
from enum import IntEnum
from types import SimpleNamespace

import numba
import numpy as np

from .._jit import jit
from ..config.params import INSERTION_BODY, ORIGIN_BODY
from ..errors import MusculoError, ParameterError

__all__ = [
    "LANE_FIELDS",
    "DEFAULT_MAX_RUN_BYTES",
    "RUN_DTYPE",
    "Inputs",
    "Lanes",
    "Record",
    "MuscleModel",
    "STATUS_REASONS",
    "VIEW_WIDTH",
    "Saturation",
    "Status",
    "check_run_size",
    "empty_record",
    "fields_of",
    "loop_settings",
    "lane_shape",
    "max_run_bytes",
    "plain_camera",
    "run_bytes",
]


class Fields(SimpleNamespace):
    """A run's settings record as plain attributes, for the uncompiled loop (:func:`fields_of`)."""

    def __getitem__(self, name: str):
        return getattr(self, name)


def fields_of(settings) -> Fields:
    """The fields of a :data:`RUN_DTYPE` record as a :class:`Fields`: the same numpy values, by name.

    The uncompiled loop (``NUMBA_DISABLE_JIT=1``) reads them as the compiled
    one reads the record; an np.record's attribute costs microseconds,
    this a plain attribute's lookup.
    """
    return Fields(**{name: settings[name] for name in settings.dtype.names})


def loop_settings(settings):
    """A run's settings record as the loop reads it: the record compiled, :func:`fields_of` it uncompiled."""
    return fields_of(settings) if numba.config.DISABLE_JIT else settings


def max_run_bytes() -> int:
    """The most memory one run may allocate, in bytes: ``MUSCULO_MAX_RUN_BYTES``, else 2 GiB.

    Read when a run is sized, not when musculo is imported: a bad value stops
    the runs it would limit, never ``musculo --help``.

    Returns
    -------
    int
        :data:`DEFAULT_MAX_RUN_BYTES` when the variable is unset or empty.

    Raises
    ------
    MusculoError
        (``field`` ``"MUSCULO_MAX_RUN_BYTES"``) A value that is not a positive
        whole number of bytes (``abc``, ``-5``, ``0``, ``1.5``).
    """
    text = os.environ.get("MUSCULO_MAX_RUN_BYTES", "").strip()
    if not text:
        return DEFAULT_MAX_RUN_BYTES
    try:
        value = int(text)
    except ValueError:
        try:
            number = float(text)
        except ValueError:
            number = math.nan
        value = int(number) if math.isfinite(number) and number.is_integer() else None
    if value is None or value <= 0:
        raise MusculoError(
            f"must be a positive whole number of bytes (e.g. {DEFAULT_MAX_RUN_BYTES}), got {text!r}",
            field="MUSCULO_MAX_RUN_BYTES",
        )
    return value


def __getattr__(name: str):
    if name == "MAX_RUN_BYTES":  # the limit in force, read now (see max_run_bytes)
        return max_run_bytes()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: Numbers of one camera frame besides J_hat: end point (2), velocity (2), posture (2).
VIEW_WIDTH = 6

#: The most memory one run may allocate, in bytes, unless the environment
#: variable ``MUSCULO_MAX_RUN_BYTES`` says otherwise (:func:`max_run_bytes`). A
#: run that would need more is refused before anything is allocated, with the
#: size it would need.
DEFAULT_MAX_RUN_BYTES = 2 * 1024**3


def run_bytes(rows: int, n_muscles: int, delay_samples: int) -> int:
    """What one run allocates, in bytes, at most, for ``rows`` samples of ``n_muscles`` muscles.

    The record and the :class:`~musculo.Result` built from it (t, theta, dtheta,
    x, dx, alpha, v: 10 + m columns; the MuJoCo plant records the same), the
    table :meth:`~musculo.Result.save` writes from (as many again), and the
    camera's delay line of at most D + 1 frames of :data:`VIEW_WIDTH` + 2 m
    numbers; float64 each.
    """
    return 8 * (rows * 2 * (10 + n_muscles) + (delay_samples + 1) * (VIEW_WIDTH + 2 * n_muscles))


def check_run_size(rows: int, n_muscles: int, delay_samples: int, limit: int | None = None) -> int:
    """Raise :class:`~musculo.ParameterError` if a run would allocate more than ``limit`` bytes.

    ``limit`` defaults to :func:`max_run_bytes`. The error names
    ``task.duration`` (or ``controller.delay`` when the delay line is the
    larger part) and says how much the run would need. Returns the bytes.
    """
    limit = max_run_bytes() if limit is None else limit
    need = run_bytes(rows, n_muscles, delay_samples)
    if need > limit:
        line = 8 * (delay_samples + 1) * (VIEW_WIDTH + 2 * n_muscles)
        field = "controller.delay" if 2 * line > need else "task.duration"
        raise ParameterError(
            f"the run would need {need / 2**30:.3g} GiB ({rows} samples of {n_muscles} muscles, "
            f"a delay of {delay_samples} samples), more than the limit of {limit / 2**30:.3g} GiB "
            "(MUSCULO_MAX_RUN_BYTES); shorten task.duration or lengthen sim.control_period",
            field=field,
        )
    return need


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
        ("believed", np.bool_),  # J_hat from the believed arm and sites (estimated kinematics)
        ("muscle_model", np.int64),  # IDEAL or HILL (SPEC sec. 4b)
        ("activation", np.int64),  # Hill commands: 0 inverse, 1 proportional
        # a camera like a camera (SPEC sec. 11); a run without these is the
        # camera of sec. 6 (frame_samples 1, no noise: nothing is drawn), see
        # :func:`plain_camera`
        ("frame_samples", np.int64),  # camera period Tc / Ts: a frame every this many samples (0 as 1)
        ("camera_noise", np.float64),  # m, standard deviation of a frame's end point (x and y)
        ("velocity_noise", np.float64),  # m/s, of a frame's velocity when measured (not from frames)
        ("velocity_from_frames", np.bool_),  # velocity = difference of successive noisy frames / Tc
        ("muscle_noise", np.float64),  # standard deviation of each tension relative to it
        ("seed", np.uint64),  # sim.seed: the noise is a function of (seed, sample, draw)
    ],
    align=True,
)


def plain_camera(settings) -> bool:
    """True when a run's camera is that of SPEC sec. 6: a frame every sample, nothing drawn.

    Otherwise the run uses sec. 11 (a frame period, camera or muscle noise),
    which only the one compiled controller sample implements.
    """
    return (
        int(settings["frame_samples"]) <= 1
        and float(settings["camera_noise"]) == 0.0
        and float(settings["velocity_noise"]) == 0.0
        and float(settings["muscle_noise"]) == 0.0
    )


#: How the batch's lane loop (:func:`musculo.sim._loop.lane_loop`, many runs side
#: by side) reads each field of :data:`RUN_DTYPE`, defined here beside it so that
#: a new field is placed once:
#:
#: * ``"lane"``: its own value per run, laid out across the lanes (a field of :class:`Lanes`);
#: * ``"shared"``: one value for all the runs of a lane group, part of the group's shape;
#: * ``"plain"``: the lane loop implements only the camera of SPEC sec. 6
#:   (:func:`plain_camera`: a frame every sample, no noise, nothing drawn); a
#:   run with the camera or noise of sec. 11 runs in the one-run loop
#:   (:func:`musculo.sim._loop.closed_loop`).
#:
#: A test checks that every field is placed; a field placed as ``"shared"``
#: needs nothing else; a ``"lane"`` field needs the lane loop to read it.
LANE_FIELDS = {
    "x0": "lane",
    "xd": "lane",
    "theta0": "lane",
    "kp": "lane",
    "kv": "lane",
    "ki": "lane",
    "period": "shared",
    "substeps": "shared",
    "delay_samples": "lane",
    "rows": "lane",
    "alpha_max": "lane",
    "saturation": "shared",
    "feedback": "shared",
    "max_speed": "lane",
    "believed": "shared",
    "muscle_model": "shared",
    "activation": "shared",  # read only for Hill-type muscles
    "frame_samples": "plain",
    "camera_noise": "plain",
    "velocity_noise": "plain",
    "velocity_from_frames": "plain",  # read only with noise
    "muscle_noise": "plain",
    "seed": "plain",  # read only with noise
}


def _field_bytes(name: str) -> slice:
    dtype, offset = RUN_DTYPE.fields[name][:2]
    return slice(offset, offset + dtype.itemsize)


# where each shared field's bytes are in a record
_SHARED = tuple(_field_bytes(f) for f, how in LANE_FIELDS.items() if how == "shared")


def lane_shape(settings, sites: np.ndarray, sites_hat: np.ndarray) -> tuple | None:
    """The shape of a run for the lane loop: runs of equal shape can run side by side.

    The values of the ``"shared"`` fields of :data:`LANE_FIELDS` and the
    bodies the muscles' sites sit on (in ``sites`` and the believed
    ``sites_hat``, packed), as bytes, or None if the run's camera is not the
    plain one (:func:`plain_camera`; then it runs alone). ``settings`` is one
    record of :data:`RUN_DTYPE`.
    """
    if not plain_camera(settings):
        return None
    raw = settings.tobytes()
    return (
        *[raw[where] for where in _SHARED],
        sites[:, ORIGIN_BODY].tobytes(),
        sites[:, INSERTION_BODY].tobytes(),
        sites_hat[:, ORIGIN_BODY].tobytes(),
        sites_hat[:, INSERTION_BODY].tobytes(),
    )


#: What one run reads, as the compiled loop takes it (numba accepts named tuples):
#: ``settings`` one record of :data:`RUN_DTYPE`; ``arm`` (11,) and ``sites``
#: (m, 6) the packed plant (:meth:`~musculo.ArmParameters.packed`,
#: :meth:`~musculo.MuscleGeometry.packed`); ``uf`` (m,) the feed-forward
#: tensions, N; ``arm_hat``, ``sites_hat`` the packed arm and sites the
#: controller believes (read only when ``settings.believed``); ``hill``
#: (m, N_PACKED) the packed Hill-type muscle parameters
#: (:func:`musculo.physics.hill.hill_parameters`; read only for HILL muscles).
Inputs = namedtuple("Inputs", ["settings", "arm", "sites", "uf", "arm_hat", "sites_hat", "hill"])

#: What the lane loop reads for n runs side by side: ``settings`` one record of
#: :data:`RUN_DTYPE` whose ``"shared"`` fields (:data:`LANE_FIELDS`) hold for
#: them all, then each ``"lane"`` field with the runs on its last axis (``xd``
#: (2, n), ``rows`` (n,), ...), and the packed arrays of :class:`Inputs` the
#: same way: ``arm`` (11, n), ``sites`` (m, 6, n), ``uf`` (m, n), ``arm_hat``,
#: ``sites_hat``, and ``hill`` (N_PACKED, m, n): the parameters first, the
#: layout of :mod:`musculo.physics._hill`'s lane functions.
Lanes = namedtuple(
    "Lanes",
    [
        "settings",
        *(f for f, how in LANE_FIELDS.items() if how == "lane"),
        "arm",
        "sites",
        "uf",
        "arm_hat",
        "sites_hat",
        "hill",
    ],
)

#: What one run writes, one row per control sample (t = 0 included), SI units:
#: ``theta``, ``dtheta`` (rows, 2) the posture (rad) and joint speeds (rad/s);
#: ``x``, ``dx`` (rows, 2) the end point (m) and its velocity (m/s) for a plant
#: that measures them itself, else (0, 2) (computed from theta afterwards);
#: ``alpha`` (rows, m) the tensions, N (with Hill-type muscles those the muscles
#: produce); ``v`` (rows,) the output-limit factor; ``ctrl``, ``act`` (rows, m)
#: the muscle commands and activations of Hill-type muscles, else (0, m).
Record = namedtuple("Record", ["theta", "dtheta", "x", "dx", "alpha", "v", "ctrl", "act"])


@jit
def empty_record(rows, n_muscles, end_rows, muscle_rows):
    """A :class:`Record` of ``rows`` samples: ``end_rows`` rows of x, dx and ``muscle_rows`` of ctrl, act."""
    m = n_muscles
    return Record(
        np.empty((rows, 2)),
        np.empty((rows, 2)),
        np.empty((end_rows, 2)),
        np.empty((end_rows, 2)),
        np.empty((rows, m)),
        np.empty(rows),
        np.empty((muscle_rows, m)),
        np.empty((muscle_rows, m)),
    )


class Status(IntEnum):
    """How a closed-loop run ended; each member carries its :attr:`reason`.

    The compiled loop returns the member's value; :class:`~musculo.Result`
    stores the member.

    Attributes
    ----------
    FINISHED, NON_FINITE, TOO_FAST, PLANT_FAILED : Status
        Ran to the end; the state became non-finite; a joint speed passed
        ``sim.max_speed`` (rad/s); the plant reported a bad state or control.
    reason : str
        Each member's reason in words ("" for FINISHED).
    """

    FINISHED = 0, ""
    NON_FINITE = 1, "non-finite state"
    TOO_FAST = 2, "joint speed beyond sim.max_speed"
    PLANT_FAILED = 3, "the plant reported a bad state or control (MuJoCo's warning), and would have gone on"

    def __new__(cls, value: int, reason: str):
        member = int.__new__(cls, value)
        member._value_ = value
        member.reason = reason
        return member

    @property
    def diverged(self) -> bool:
        """True unless the run finished."""
        return self is not Status.FINISHED

    @classmethod
    def from_reason(cls, reason: str) -> Status:
        """The member whose :attr:`reason` is ``reason`` (as a results file or a row holds it)."""
        for member in cls:
            if member.reason == reason:
                return member
        raise ParameterError(f"no run status has the reason {reason!r}", field="reason")


#: What each status means, as ``Result.reason`` says it (empty: finished).
STATUS_REASONS = {s: s.reason for s in Status}


class Saturation(IntEnum):
    """How ``alpha_max`` is enforced (SPEC sec. 5); NONE whenever there is no limit.

    Attributes
    ----------
    NONE, SCALE, CLIP : Saturation
        No limit; every tension scaled by v (eq. 10, 18); each tension clipped.
    """

    NONE = 0
    SCALE = 1  # alpha = v alpha_bar (eq. 10, 18)
    CLIP = 2  # element-wise


class MuscleModel(IntEnum):
    """What the muscles are: ideal tension sources (the paper) or Hill-type (SPEC sec. 4b)."""

    IDEAL = 0
    HILL = 1


# plain ints for the compiled code, which reads them as constants
FINISHED, NON_FINITE, TOO_FAST, PLANT_FAILED = (int(s) for s in Status)
SCALE, CLIP = int(Saturation.SCALE), int(Saturation.CLIP)
HILL = int(MuscleModel.HILL)
