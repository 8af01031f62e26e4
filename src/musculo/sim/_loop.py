"""The closed loop of every plant and muscle model: sampled controller, camera delay, plant (SPEC sec. 6).

At each control sample t_k = k Ts the plant is measured, the controller
(:func:`musculo.sim._control_law.controller_sample`) sees the state measured
at t_k - T (before t = 0 the arm rests at x0), computes the tensions and
holds them for one period, during which the plant advances.

:func:`closed_loop` is the one loop. A plant is a bundle (a named tuple)
whose first field is its ``kind``. The built-in plant (:data:`BuiltinPlant`,
kind :data:`BUILTIN_KIND`) is musculo's own arm integrated by classical RK4
with ``substeps`` steps per period, and its steps are the loop's own
(:func:`measure`, :func:`command_muscles`, :func:`ideal_period`,
:func:`hill_period`). Another plant supplies four steps, functions of its
bundle whose implementation numba chooses, when it compiles the loop, by the
bundle's type (an ``overload`` registered with :func:`implements`):

* :func:`observe`: the geometry at the measured posture (muscle lengths q,
  moment arms W and, with feedback, the end point and its Jacobian);
* :func:`activations`: the muscles' activation state (Hill-type muscles);
* :func:`muscle_sample`: the commands that give the controller's tensions
  (Hill-type muscles, SPEC sec. 4b), the records of the sample, and what the
  plant's first integration stage needs;
* :func:`advance`: the plant over one control period with the output held.

The MuJoCo plant registers its steps in :mod:`musculo.mujoco._plant_steps`; this
layer does not import it. (The built-in steps are not overloads: numba
compiles an inlined overload once on its own before inlining it, which for
the RK4 physics trebled the loop's compile time.)

The muscle model is a compile-time choice too: :func:`closed_loop` takes a
muscles bundle (:data:`IDEAL_MUSCLES`, :data:`HILL_MUSCLES`, see
:func:`muscles_of`) and numba compiles the loop once per plant and muscles
bundle type, each body (:func:`run_loop`) with its own muscles' and plant's
steps only: a run of ideal muscles does not compile the Hill-type muscles'
physics, nor a MuJoCo run the built-in plant's RK4.

For the built-in plant the geometry of each sample serves the camera and the
first RK4 stage of that period; with Hill-type muscles the loop turns the
desired tensions into muscle commands at the sample and integrates
[theta, dtheta, act] instead (:func:`musculo.physics._hill.hill_sample`,
:func:`~musculo.physics._hill.hill_step`); the ideal muscles' path is the
paper's.

:func:`lane_loop` is the same loop for many runs of the built-in plant side
by side (the batch's lanes), each with the bits :func:`closed_loop` gives it;
its muscle steps (:func:`lane_geometry`, :func:`lane_muscles`,
:func:`lane_tension`, :func:`lane_advance`) are chosen by the type of the same
muscles bundle, so each muscle model compiles only its own.
"""

from __future__ import annotations

import inspect
import math
from collections import namedtuple

import numpy as np
from numba.core import types
from numba.core.extending import overload

from .._jit import jit
from ..physics._dynamics import (
    N_RK4_WORK,
    geometry,
    geometry_lanes,
    geometry_lengths_lanes,
    rk4_step_at,
    rk4_step_lanes,
)
from ..physics._hill import (
    N_LANE_WORK,
    N_WORK,
    W_ACT,
    W_CMD,
    hill_sample,
    hill_sample_lanes,
    hill_state,
    hill_state_lanes,
    hill_step,
    hill_step_lanes,
)
from ..physics._kinematics import end_point_at, end_point_of, jacobian_at, jacobian_of, moving_end_point
from ._control_law import controller_lanes, controller_sample, controller_state, lane_controller_state
from .metrics import metrics_frame, path_row, tension_row
from .record import FINISHED, HILL, NON_FINITE, PLANT_FAILED, TOO_FAST

__all__ = [
    "BUILTIN",
    "BUILTIN_KIND",
    "BuiltinPlant",
    "HILL_MUSCLES",
    "HillMuscles",
    "IDEAL_MUSCLES",
    "IdealMuscles",
    "LaneOut",
    "LaneRecord",
    "N_SUMS",
    "SUM_ROWS",
    "activations",
    "advance",
    "closed_loop",
    "command_muscles",
    "hill_period",
    "ideal_period",
    "implements",
    "is_plant",
    "lane_advance",
    "lane_geometry",
    "lane_loop",
    "lane_muscles",
    "lane_scratch",
    "lane_tension",
    "measure",
    "muscle_sample",
    "muscles_of",
    "observe",
    "plant_advance",
    "plant_observe",
    "rk4_period",
]

#: The ``kind`` of the built-in plant's bundle. Every plant bundle's first field
#: is its ``kind``: with BUILTIN_KIND the loop takes its own steps (musculo's arm of
#: the run's :class:`~musculo.sim.record.Inputs`, integrated by RK4), with any
#: other the plant's (:func:`implements`).
BUILTIN_KIND = 0
#: The built-in plant: it carries nothing of its own but its ``kind``.
BuiltinPlant = namedtuple("BuiltinPlant", ["kind"])
#: The built-in plant's bundle, for calls from Python.
BUILTIN = BuiltinPlant(BUILTIN_KIND)

#: The muscles of a run, or of a block of lanes: a bundle whose type chooses,
#: when numba compiles the loop, the body of :func:`closed_loop` (:func:`run_loop`)
#: and the lane loop's muscle steps (:func:`lane_geometry`, :func:`lane_muscles`,
#: :func:`lane_tension`, :func:`lane_advance`), registered with
#: :func:`implements` as a plant's steps are: a run or a batch of ideal muscles
#: does not compile the Hill-type muscles' code, nor the other way round.
IdealMuscles = namedtuple("IdealMuscles", ["kind"])
HillMuscles = namedtuple("HillMuscles", ["kind"])
#: The bundles, for calls from Python.
IDEAL_MUSCLES = IdealMuscles(0)
HILL_MUSCLES = HillMuscles(1)


def muscles_of(settings):
    """The muscles bundle of a run's settings (a :data:`~musculo.sim.record.RUN_DTYPE` record)."""
    return HILL_MUSCLES if int(settings["muscle_model"]) == HILL else IDEAL_MUSCLES


def is_plant(typ, cls) -> bool:
    """Whether the numba type ``typ`` is that of a plant bundle of named-tuple class ``cls``."""
    return isinstance(typ, types.BaseNamedTuple) and typ.instance_class is cls


# --------------------------------------------------------------------------
# the plant's steps: stubs that numba resolves by the plant bundle's type
# --------------------------------------------------------------------------

# the steps' implementations by (step, plant class), for the uncompiled code
# (NUMBA_DISABLE_JIT=1), where the stubs themselves are called
_UNCOMPILED: dict = {}


def implements(step, cls, inline: str = "always"):
    """Register the decorated function as ``step`` of the plant bundles of named-tuple class ``cls``.

    Compiled, numba inlines it wherever ``step`` is called on such a bundle
    (an ``overload`` chosen by the bundle's type; ``inline="never"``: a call,
    for steps called from many places whose inlining would cost more to
    compile than it saves); uncompiled, the stub calls it. A plant package
    defines its bundle class and registers its four steps with this.
    """

    def register(impl):
        _UNCOMPILED[step.__name__, cls] = impl

        def typer(*args):
            return impl if is_plant(args[0], cls) else None

        typer.__signature__ = inspect.signature(impl)
        overload(step, inline=inline)(typer)
        return impl

    return register


def observe(plant, s, arm, sites, state, k, q, W, xm, Jm, x_rec, dx_rec):
    """Measure the plant at sample ``k``; returns the trigonometry of the posture.

    Writes the muscle lengths ``q`` (m) and moment arms ``W`` (m) at the
    posture of ``state`` [th1, th2, dth1, dth2] and, with feedback (settings
    ``s``), the end point ``xm`` (m) and its Jacobian ``Jm`` (m/rad). A plant
    that measures the end point itself also writes rows ``k`` of the records
    ``x_rec`` (m) and ``dx_rec`` (m/s). ``arm`` and ``sites`` are the run's
    packed arm and sites.
    """
    return _UNCOMPILED["observe", type(plant)](plant, s, arm, sites, state, k, q, W, xm, Jm, x_rec, dx_rec)


def activations(plant, work):
    """The (m,) activations of the muscles, which the plant integrates (Hill-type muscles)."""
    return _UNCOMPILED["activations", type(plant)](plant, work)


def muscle_sample(plant, s, hill, k, desired, q, W, state, u, act, alpha_rec, ctrl_rec, act_rec, work):
    """Hill-type muscles at sample ``k``: commands into ``u``, the sample's records; returns infeasible count.

    ``desired`` (m,) are the controller's tensions (N), ``hill`` the packed
    Hill parameters. Writes rows ``k`` of ``ctrl_rec``, ``act_rec`` and the
    produced tensions ``alpha_rec``; on the first sample each activation
    ``act`` starts at its command.
    """
    return _UNCOMPILED["muscle_sample", type(plant)](
        plant, s, hill, k, desired, q, W, state, u, act, alpha_rec, ctrl_rec, act_rec, work
    )


def advance(plant, s, arm, sites, hill, alpha, state, q, W, trig, work):
    """The plant over one control period with the output held; returns False if the plant failed.

    ``alpha`` (m,) are the tensions (N), or with Hill-type muscles the
    commands are in ``work`` (parameters ``hill``); ``state`` is updated to
    the next sample's [th1, th2, dth1, dth2]. ``q``, ``W`` and ``trig`` hold
    the geometry of :func:`observe` at the sample.
    """
    return _UNCOMPILED["advance", type(plant)](plant, s, arm, sites, hill, alpha, state, q, W, trig, work)


# --------------------------------------------------------------------------
# the built-in plant
# --------------------------------------------------------------------------


@jit(inline="always")
def measure(s, arm, sites, state, q, W, xm, Jm):
    """musculo's own geometry at the posture of ``state``: q, W and, with feedback, the end point and J.

    The built-in plant's :func:`observe`, and that of any plant whose
    geometry is musculo's arm (the exported MuJoCo arm). Returns the
    trigonometry of the posture, which the first RK4 stage reuses.
    """
    # trigonometry and muscles at the sample: what the camera sees now, and
    # the first RK4 stage of this period
    trig = geometry(arm, sites, state[0], state[1], q, W)
    if s.feedback:
        c1, s1, _, _, c12, s12 = trig
        end_point_at(arm, c1, s1, c12, s12, xm)
        jacobian_at(arm, c1, s1, c12, s12, Jm)
    return trig


@jit(inline="always")
def command_muscles(s, hill, k, desired, q, W, state, u, act, alpha_rec, ctrl_rec, act_rec, work):
    """Hill-type muscles with musculo's own curves at q, W (see :func:`muscle_sample`)."""
    return hill_sample(
        hill,
        s.activation,
        k == 0,
        desired,
        q,
        W,
        state[2],
        state[3],
        u,
        act,
        alpha_rec,
        ctrl_rec,
        act_rec,
        k,
        work,
    )


# The built-in plant's steps are the loop's own (:func:`measure`,
# :func:`command_muscles`, :func:`rk4_period`): the loop's body of the built-in
# plant calls them, not the stubs (:func:`_loop_body`), and so do
# :func:`plant_observe` and :func:`plant_advance` where ``plant.kind`` is
# BUILTIN_KIND. Those two still name the stubs for every bundle, so the
# built-in bundle registers these, which it never reaches: numba compiles an
# inlined step once apart before it inlines it, and the built-in steps'
# physics compiled twice more would treble the loop's compile time.


@implements(observe, BuiltinPlant)
def _observe_builtin(plant, s, arm, sites, state, k, q, W, xm, Jm, x_rec, dx_rec):
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


@implements(activations, BuiltinPlant)
def _activations_builtin(plant, work):
    return work[:, W_ACT]


@implements(muscle_sample, BuiltinPlant)
def _muscle_sample_builtin(
    plant, s, hill, k, desired, q, W, state, u, act, alpha_rec, ctrl_rec, act_rec, work
):
    return 0


@implements(advance, BuiltinPlant)
def _advance_builtin(plant, s, arm, sites, hill, alpha, state, q, W, trig, work):
    return True


@jit(inline="always")
def rk4_period(s, arm, sites, hill, alpha, state, q, W, trig, work):
    """The built-in plant over one control period: ``substeps`` RK4 steps with the output held.

    Ideal muscles integrate [theta, dtheta] with the tensions ``alpha`` (N)
    (:func:`ideal_period`); Hill-type muscles [theta, dtheta, act] with the
    commands in ``work`` (:func:`hill_period`), by the settings' muscle model.
    ``q``, ``W`` and ``trig`` hold the geometry at the sample (the first
    stage's).
    """
    if s.muscle_model == HILL:
        hill_period(s, arm, sites, hill, state, q, W, trig, work)
    else:
        ideal_period(s, arm, sites, alpha, state, q, W, trig)


@jit(inline="always")
def ideal_period(s, arm, sites, alpha, state, q, W, trig):
    """:func:`rk4_period` of ideal muscles: [theta, dtheta] under the tensions ``alpha`` (N)."""
    substeps = s.substeps
    dt = s.period / substeps
    for i in range(substeps):
        if i > 0:
            trig = geometry(arm, sites, state[0], state[1], q, W)
        rk4_step_at(arm, sites, alpha, state, dt, q, W, trig)


@jit(inline="always")
def hill_period(s, arm, sites, hill, state, q, W, trig, work):
    """:func:`rk4_period` of Hill-type muscles: [theta, dtheta, act] under the commands in ``work``."""
    substeps = s.substeps
    dt = s.period / substeps
    for i in range(substeps):
        if i > 0:
            trig = geometry(arm, sites, state[0], state[1], q, W)
            hill_state(hill, q, W, state[2], state[3], work)
        hill_step(arm, sites, hill, state, dt, q, W, trig, work)


# --------------------------------------------------------------------------
# any plant's steps: the loop's own for the built-in plant, else the plant's
# --------------------------------------------------------------------------


@jit(inline="always")
def plant_observe(plant, s, arm, sites, state, k, q, W, xm, Jm, x_rec, dx_rec):
    """:func:`observe` for any plant bundle: :func:`measure` for the built-in one."""
    if plant.kind == BUILTIN_KIND:
        return measure(s, arm, sites, state, q, W, xm, Jm)
    return observe(plant, s, arm, sites, state, k, q, W, xm, Jm, x_rec, dx_rec)


@jit(inline="always")
def plant_advance(plant, s, arm, sites, hill, alpha, state, q, W, trig, work):
    """:func:`advance` for any plant bundle: :func:`rk4_period` for the built-in one (never fails)."""
    if plant.kind == BUILTIN_KIND:
        rk4_period(s, arm, sites, hill, alpha, state, q, W, trig, work)
        return True
    return advance(plant, s, arm, sites, hill, alpha, state, q, W, trig, work)


# --------------------------------------------------------------------------
# the loop
# --------------------------------------------------------------------------


@jit
def closed_loop(inputs, record, plant, muscles):
    """Run the sampled, delayed closed loop of ``inputs`` on ``plant``; fill ``record`` in place.

    Parameters
    ----------
    inputs : :class:`musculo.sim.record.Inputs` of the run.
    record : :class:`musculo.sim.record.Record`, (rows, ...) arrays to fill.
    plant : a plant bundle: :data:`BuiltinPlant`, or one a plant package
        defines together with its steps (:mod:`musculo.mujoco._plant_steps`).
    muscles : :data:`IDEAL_MUSCLES` or :data:`HILL_MUSCLES`, that of the
        run's muscle model (:func:`muscles_of`): numba compiles the loop once
        per plant and muscles bundle type, each with its own muscles' code.

    Returns
    -------
    status : a :class:`musculo.sim.record.Status` value.
    rows : number of valid rows in the record.
    clips : number of (sample, muscle) tensions set to 0 by the pull-only rule.
    infeasible : number of (sample, muscle) desired tensions outside what the
        Hill-type muscle could produce there (0 for ideal muscles).
    """
    m = inputs.uf.shape[0]
    work = np.zeros((m, N_WORK))
    scratch = Scratch(
        np.empty(4),
        np.empty(m),
        np.empty((2, m)),
        np.empty(2),
        np.empty((2, 2)),
        work,
        work[:, W_CMD],
        activations(plant, work),
        controller_state(inputs.settings, m),
    )
    return run_loop(muscles, inputs, record, plant, scratch)


#: The loop's working arrays, allocated once per run by :func:`closed_loop`:
#: ``state`` (4,) [th1, th2, dth1, dth2]; ``q`` (m,), ``W`` (2, m), ``xm`` (2,),
#: ``Jm`` (2, 2) the geometry at the sample; ``work`` (m, N_WORK) the Hill-type
#: muscles' scratch, ``u`` (m,) their commands (a column of ``work``) and ``act`` (m,)
#: their activations (:func:`activations`); ``controller`` a
#: :class:`~musculo.sim._control_law.ControllerState`.
Scratch = namedtuple("Scratch", ["state", "q", "W", "xm", "Jm", "work", "u", "act", "controller"])


def run_loop(muscles, inputs, record, plant, scratch):
    """The body of :func:`closed_loop`, over arrays it allocated (``scratch``), for its ``muscles``.

    One body per muscles bundle type and per plant, built-in or another
    (:func:`_loop_body`): a call, compiled without reference counting like
    the per-sample helpers. It allocates nothing, and every step and the
    controller sample are inlined into it, so opening a bundle or passing an
    array costs nothing per sample.
    """
    body = _BODIES[type(muscles) is HillMuscles, type(plant) is BuiltinPlant]
    return body(muscles, inputs, record, plant, scratch)


def _loop_body(hill_model: bool, builtin: bool):
    """The body of :func:`run_loop`: Hill-type muscles (``hill_model``) or ideal ones, built-in plant or not.

    ``hill_model`` and ``builtin`` are constants of the function numba
    compiles: it drops the branches of the other muscle model and plant
    before it inlines the steps, so their code is neither inlined, typed nor
    compiled. On the built-in plant the steps are the loop's own
    (:func:`measure`, :func:`command_muscles`, :func:`ideal_period`,
    :func:`hill_period`), on another the plant's (:func:`observe`,
    :func:`muscle_sample`, :func:`advance`).
    """

    def body(muscles, inputs, record, plant, scratch):
        s, arm, sites, uf, arm_hat, sites_hat, hill = inputs
        theta, dtheta, x_rec, dx_rec, alpha, v, ctrl_rec, act_rec = record
        state, q, W, xm, Jm, work, u, act, c = scratch
        rows = theta.shape[0]
        m = uf.shape[0]
        state[0] = s.theta0[0]
        state[1] = s.theta0[1]
        state[2] = 0.0
        state[3] = 0.0
        max_speed = s.max_speed
        clips = 0
        a = c.tension
        infeasible = 0
        for k in range(rows):
            theta[k, 0] = state[0]
            theta[k, 1] = state[1]
            dtheta[k, 0] = state[2]
            dtheta[k, 1] = state[3]
            if builtin:
                trig = measure(s, arm, sites, state, q, W, xm, Jm)
            else:
                trig = observe(plant, s, arm, sites, state, k, q, W, xm, Jm, x_rec, dx_rec)
            vk, nc = controller_sample(inputs, c, k, xm, Jm, W, state)
            clips += nc
            v[k] = vk
            if not hill_model:
                for j in range(m):
                    alpha[k, j] = a[j]
            elif builtin:
                # Hill-type muscles (SPEC sec. 4b): commands, activations, scratch
                infeasible += command_muscles(
                    s, hill, k, a, q, W, state, u, act, alpha, ctrl_rec, act_rec, work
                )
            else:
                infeasible += muscle_sample(
                    plant, s, hill, k, a, q, W, state, u, act, alpha, ctrl_rec, act_rec, work
                )
            if k == rows - 1:
                break
            if not builtin:
                if not advance(plant, s, arm, sites, hill, a, state, q, W, trig, work):
                    return PLANT_FAILED, k + 1, clips, infeasible
            elif hill_model:
                hill_period(s, arm, sites, hill, state, q, W, trig, work)
            else:
                ideal_period(s, arm, sites, a, state, q, W, trig)
            if not (
                math.isfinite(state[0])
                and math.isfinite(state[1])
                and math.isfinite(state[2])
                and math.isfinite(state[3])
            ):
                return NON_FINITE, k + 1, clips, infeasible
            if abs(state[2]) > max_speed or abs(state[3]) > max_speed:
                return TOO_FAST, k + 1, clips, infeasible
        return FINISHED, rows, clips, infeasible

    return body


#: The loop's bodies by (Hill-type muscles, built-in plant).
_BODIES = {(hill, builtin): _loop_body(hill, builtin) for hill in (False, True) for builtin in (False, True)}


def _run_loop_typer(muscles, inputs, record, plant, scratch):
    if not (is_plant(muscles, IdealMuscles) or is_plant(muscles, HillMuscles)):
        return None
    return _BODIES[is_plant(muscles, HillMuscles), is_plant(plant, BuiltinPlant)]


# the body is a call (it runs once per run), compiled as musculo's own functions are
# (musculo._jit), and without reference counting
overload(run_loop, jit_options={"error_model": "numpy", "nogil": True, "_nrt": False})(_run_loop_typer)


# --------------------------------------------------------------------------
# the same loop for n runs side by side (the batch's lanes)
# --------------------------------------------------------------------------

#: Where :func:`lane_loop` writes its runs' rows: ``theta``, ``dtheta`` (T, 2),
#: the end point ``x`` and its velocity ``dx`` (T, 2) (those of
#: :func:`~musculo.physics._kinematics.end_point_rows`), ``alpha`` (T, m), ``v``
#: (T,), ``ctrl`` and ``act`` (T, m) (Hill-type muscles) as in a
#: :class:`~musculo.sim.record.Record`, run l's rows from ``offset[l]`` on. An
#: array of no rows is not written.
LaneRecord = namedtuple("LaneRecord", ["theta", "dtheta", "x", "dx", "alpha", "v", "ctrl", "act", "offset"])
#: What :func:`lane_loop` returns per run (n,): ``status``, ``used`` (rows),
#: ``clips`` and ``infeasible`` (the counts :func:`closed_loop` returns).
LaneOut = namedtuple("LaneOut", ["status", "used", "clips", "infeasible"])
#: The lane loop's working arrays (runs on the last axis): ``state`` (4, n),
#: ``trig`` (6, n), ``W`` (2, m, n), ``xm`` (2, n), ``Jm`` (4, n), ``work``
#: (N_RK4_WORK, n), ``live`` (n,), ``limit`` (n,) the rows each run records,
#: ``recent`` (RECENT, 9 + m, n) the last samples' rows (theta, dtheta, x, dx,
#: v, alpha; with Hill-type muscles 9 + 3 m: then ctrl and act), ``controller`` a
#: :class:`~musculo.sim._control_law.LaneControllerState`, ``sums`` (N_SUMS, n)
#: each run's running metrics (rows of :data:`SUM_ROWS`, see
#: :func:`musculo.sim.metrics.path_row`), ``frame`` (5, n) what they need
#: (:func:`musculo.sim.metrics.metrics_frame`: nx, ny, e0, band, first row of
#: the last second); for Hill-type muscles (else of no muscles) ``q`` (m, n)
#: the lengths, ``muscles`` (N_LANE_WORK, m, n) their scratch
#: (:func:`~musculo.physics._hill.hill_sample_lanes`), ``produced`` (m, n) the
#: tensions they produce, ``flags`` (m, n) which are infeasible at the sample
#: and ``bad`` (n,) how many.
LaneScratch = namedtuple(
    "LaneScratch",
    [
        "state",
        "trig",
        "W",
        "xm",
        "Jm",
        "work",
        "live",
        "limit",
        "recent",
        "controller",
        "sums",
        "frame",
        "q",
        "muscles",
        "produced",
        "flags",
        "bad",
    ],
)
#: The running metrics of each lane, in the rows of ``LaneScratch.sums``.
SUM_ROWS = ("total", "peak", "saturated", "far", "best", "error", "speed")
N_SUMS = len(SUM_ROWS)
#: Samples the lane loop keeps, run by run, before it copies them to each run's
#: rows: writing every sample straight to the runs' own records touches a page
#: per run and array at each sample (the address translation's cache misses
#: cost more than the RK4 stage), these few pages stay in that cache.
RECENT = 32


def lane_geometry(muscles, arm, sites, th1, th2, trig, q, W, w):
    """The geometry of lanes 0..w-1 at (th1, th2): ``trig``, ``W`` and, if the muscles need them, ``q``."""
    return _UNCOMPILED["lane_geometry", type(muscles)](muscles, arm, sites, th1, th2, trig, q, W, w)


def lane_muscles(muscles, lanes, c, k, q, W, state, scratch, row, w):
    """The muscles of lanes 0..w-1 at sample ``k``, after the controllers (``c``, their state).

    Hill-type muscles write the tensions they produce (N) to
    ``scratch.produced``, their commands and activations to ``row`` and
    their infeasible counts to ``scratch.bad``; ideal muscles do nothing.
    """
    return _UNCOMPILED["lane_muscles", type(muscles)](muscles, lanes, c, k, q, W, state, scratch, row, w)


def lane_tension(muscles, desired, produced):
    """The (m, w) tensions the muscles pull with (N): the controllers' ``desired`` or those ``produced``."""
    return _UNCOMPILED["lane_tension", type(muscles)](muscles, desired, produced)


def lane_advance(muscles, lanes, c, state, dt, q, W, trig, scratch, w):
    """Lanes 0..w-1 over one control period: ``substeps`` RK4 steps of length ``dt`` (s), output held."""
    return _UNCOMPILED["lane_advance", type(muscles)](muscles, lanes, c, state, dt, q, W, trig, scratch, w)


@implements(lane_geometry, IdealMuscles)
def _lane_geometry_ideal(muscles, arm, sites, th1, th2, trig, q, W, w):
    geometry_lanes(arm, sites, th1, th2, trig, W, w)


@implements(lane_geometry, HillMuscles)
def _lane_geometry_hill(muscles, arm, sites, th1, th2, trig, q, W, w):
    geometry_lengths_lanes(arm, sites, th1, th2, trig, q, W, w)


@implements(lane_muscles, IdealMuscles)
def _lane_muscles_ideal(muscles, lanes, c, k, q, W, state, scratch, row, w):
    pass


@implements(lane_tension, IdealMuscles)
def _lane_tension_ideal(muscles, desired, produced):
    return desired


@implements(lane_tension, HillMuscles)
def _lane_tension_hill(muscles, desired, produced):
    return produced


@implements(lane_muscles, HillMuscles)
def _lane_muscles_hill(muscles, lanes, c, k, q, W, state, scratch, row, w):
    work, produced = scratch.muscles, scratch.produced
    hill_sample_lanes(
        lanes.hill, lanes.settings.activation, k == 0, c.tension, q, W, state[2], state[3],
        work, produced, scratch.flags, scratch.bad,
    )  # fmt: skip
    m = produced.shape[0]
    for j in range(m):
        for l in range(w):
            row[9 + m + j, l] = work[W_CMD, j, l]
            row[9 + 2 * m + j, l] = work[W_ACT, j, l]


@implements(lane_advance, IdealMuscles)
def _lane_advance_ideal(muscles, lanes, c, state, dt, q, W, trig, scratch, w):
    for i in range(lanes.settings.substeps):
        if i > 0:
            geometry_lanes(lanes.arm, lanes.sites, state[0], state[1], trig, W, w)
        rk4_step_lanes(lanes.arm, lanes.sites, c.tension, state, dt, W, trig, scratch.work, w)


@implements(lane_advance, HillMuscles)
def _lane_advance_hill(muscles, lanes, c, state, dt, q, W, trig, scratch, w):
    arm, sites, hill, work = lanes.arm, lanes.sites, lanes.hill, scratch.muscles
    for i in range(lanes.settings.substeps):
        if i > 0:
            geometry_lengths_lanes(arm, sites, state[0], state[1], trig, q, W, w)
            hill_state_lanes(hill, q, W, state[2], state[3], work)
        hill_step_lanes(arm, sites, hill, state, dt, q, W, trig, work, scratch.work)


@jit
def lane_scratch(s, delays, n_muscles, n):
    """The :class:`LaneScratch` of ``n`` runs of ``n_muscles`` muscles and shared settings ``s``.

    ``delays`` (n,) are the runs' camera delays in samples (a field of their lanes).
    """
    m = n_muscles
    mh = m if s.muscle_model == HILL else 0
    return LaneScratch(
        np.empty((4, n)),
        np.empty((6, n)),
        np.empty((2, m, n)),
        np.empty((2, n)),
        np.empty((4, n)),
        np.empty((N_RK4_WORK, n)),
        np.empty(n, dtype=np.bool_),
        np.empty(n, dtype=np.int64),
        np.empty((RECENT, 9 + m + 2 * mh, n)),
        lane_controller_state(s, delays, m, n),
        np.empty((N_SUMS, n)),
        np.empty((5, n)),
        np.empty((mh, n)),
        np.zeros((N_LANE_WORK, mh, n)),
        np.empty((mh, n)),
        np.empty((mh, n), dtype=np.int64),
        np.zeros(n, dtype=np.int64),
    )


@jit(_nrt=False)
def _keep_rows(recent, first, last, limit, record, n):
    """Copy samples ``first``..``last`` of ``recent`` to each run's rows, those below its ``limit``."""
    theta, dtheta, x, dx, alpha, v, ctrl, act, offset = record
    m = alpha.shape[1]
    angles = theta.shape[0] > 0
    ends = x.shape[0] > 0
    speeds = dx.shape[0] > 0
    tensions = v.shape[0] > 0
    commands = ctrl.shape[0] > 0
    for l in range(n):
        for k in range(first, min(last + 1, limit[l])):
            row = recent[k - first]
            o = offset[l] + k
            if angles:
                theta[o, 0] = row[0, l]
                theta[o, 1] = row[1, l]
                dtheta[o, 0] = row[2, l]
                dtheta[o, 1] = row[3, l]
            if ends:
                x[o, 0] = row[4, l]
                x[o, 1] = row[5, l]
            if speeds:
                dx[o, 0] = row[6, l]
                dx[o, 1] = row[7, l]
            if tensions:
                v[o] = row[8, l]
                for j in range(m):
                    alpha[o, j] = row[9 + j, l]
            if commands:
                for j in range(m):
                    ctrl[o, j] = row[9 + m + j, l]
                    act[o, j] = row[9 + 2 * m + j, l]


@jit(inline="always")
def _add_rows(k, row, tension, v, xd, live, sums, frame, w):
    """Sample k's end point and velocity (in ``row``), ``tension`` (m, w) and ``v`` into the metrics."""
    total, peak, saturated, far, best, error, speed = (
        sums[0], sums[1], sums[2], sums[3], sums[4], sums[5], sums[6]
    )  # fmt: skip
    for j in range(tension.shape[0]):
        for l in range(w):
            t, p = tension_row(tension[j, l], total[l], peak[l])
            total[l] = t if live[l] else total[l]
            peak[l] = p if live[l] else peak[l]
    for l in range(w):
        f, b, e, sp = path_row(
            k, frame[4, l], row[4, l], row[5, l], row[6, l], row[7, l], xd[0, l], xd[1, l],
            frame[0, l], frame[1, l], frame[3, l], far[l], best[l], error[l], speed[l],
        )  # fmt: skip
        on = live[l]
        saturated[l] += 1.0 if on and v[l] < 1.0 else 0.0
        far[l] = f if on else far[l]
        best[l] = b if on else best[l]
        error[l] = e if on else error[l]
        speed[l] = sp if on else speed[l]


@jit(_nrt=False)
def lane_loop(lanes, record, out, scratch, n, muscles):
    """:func:`closed_loop` of runs 0..n-1 side by side on the built-in plant.

    ``lanes`` is a :class:`~musculo.sim.record.Lanes` of runs that share the
    ``"shared"`` fields of :data:`~musculo.sim.record.LANE_FIELDS`; each run
    l writes its rows into ``record`` (a :class:`LaneRecord`) and its status,
    rows and counts into ``out`` (a :class:`LaneOut`), the numbers
    :func:`closed_loop` gives it alone, to the bit. A run that ends (its
    last sample, or a divergence) stops writing; its lane goes on from its
    rest posture, unread, until every run of the block has ended.

    The lanes computed are those of ``scratch`` (its width, ``n`` or more):
    lanes past ``n`` are padding (copies of a run, never read), so that every
    loop over lanes runs whole vectors.

    The steps are those of :func:`run_loop` for :data:`BuiltinPlant`, each
    over all lanes (:func:`~musculo.physics._dynamics.geometry_lanes`,
    :func:`~musculo.sim._control_law.controller_lanes`,
    :func:`~musculo.physics._dynamics.rk4_step_lanes`; for Hill-type muscles
    :func:`~musculo.physics._hill.hill_sample_lanes`,
    :func:`~musculo.physics._hill.hill_step_lanes`), the muscles' steps
    chosen by the type of ``muscles`` (:data:`IDEAL_MUSCLES` or
    :data:`HILL_MUSCLES`, which must match the runs' muscle model).
    """
    s = lanes.settings
    arm = lanes.arm
    theta0 = lanes.theta0
    state, trig, W, xm, Jm, _, live, limit, recent, c, sums, frame, q, hill_work, produced, _, bad = scratch
    m = lanes.uf.shape[0]
    w = state.shape[1]
    rows = 0
    for l in range(w):
        state[0, l] = theta0[0, l]
        state[1, l] = theta0[1, l]
        state[2, l] = 0.0
        state[3, l] = 0.0
        live[l] = l < n
        limit[l] = 0
        if l < n:
            limit[l] = lanes.rows[l]
            out.clips[l] = 0
            out.infeasible[l] = 0
            rows = max(rows, lanes.rows[l])
        frame[0, l], frame[1, l], frame[2, l], frame[3, l], first = metrics_frame(
            lanes.x0[:, l], lanes.xd[:, l], lanes.rows[l], s.period
        )
        frame[4, l] = first
        sums[0, l] = 0.0
        sums[1, l] = -math.inf
        sums[2, l] = 0.0
        sums[3, l] = -1.0
        sums[4, l] = 0.0
        sums[5, l] = 0.0
        sums[6, l] = 0.0
    running = n
    dt = s.period / s.substeps
    for k in range(rows):
        slot = k % RECENT
        row = recent[slot]
        for i in range(4):
            for l in range(w):
                row[i, l] = state[i, l]
        lane_geometry(muscles, arm, lanes.sites, state[0], state[1], trig, q, W, w)
        for l in range(w):
            c1, s1, c12, s12 = trig[0, l], trig[1, l], trig[4, l], trig[5, l]
            row[4, l], row[5, l], row[6, l], row[7, l] = moving_end_point(
                arm[:, l], c1, s1, c12, s12, state[2, l], state[3, l]
            )
        if s.feedback:
            for l in range(w):
                c1, s1, c12, s12 = trig[0, l], trig[1, l], trig[4, l], trig[5, l]
                xm[0, l], xm[1, l] = end_point_of(arm[:, l], c1, s1, c12, s12)
                Jm[0, l], Jm[1, l], Jm[2, l], Jm[3, l] = jacobian_of(arm[:, l], c1, s1, c12, s12)
        controller_lanes(lanes, c, k, xm, Jm, W, state, w)
        lane_muscles(muscles, lanes, c, k, q, W, state, scratch, row, w)
        tension = lane_tension(muscles, c.tension, produced)
        for l in range(w):
            row[8, l] = c.v[l]
        for j in range(m):
            for l in range(w):
                row[9 + j, l] = tension[j, l]
        _add_rows(k, row, tension, c.v, lanes.xd, live, sums, frame, w)
        for l in range(n):
            if live[l]:
                out.clips[l] += c.clips[l]
                out.infeasible[l] += bad[l]
                if k == lanes.rows[l] - 1:
                    out.status[l] = FINISHED
                    out.used[l] = k + 1
                    live[l] = False
                    running -= 1
        if running == 0 or slot == RECENT - 1:
            _keep_rows(recent, k - slot, k, limit, record, n)
        if running == 0:
            break
        lane_advance(muscles, lanes, c, state, dt, q, W, trig, scratch, w)
        for l in range(w):
            if live[l]:
                th1, th2, w1, w2 = state[0, l], state[1, l], state[2, l], state[3, l]
                if not (
                    math.isfinite(th1) and math.isfinite(th2) and math.isfinite(w1) and math.isfinite(w2)
                ):
                    out.status[l] = NON_FINITE
                elif abs(w1) > lanes.max_speed[l] or abs(w2) > lanes.max_speed[l]:
                    out.status[l] = TOO_FAST
                else:
                    continue
                out.used[l] = k + 1
                limit[l] = k + 1
                live[l] = False
                running -= 1
            if not live[l]:
                # an ended run's lane goes on, unread, from its rest posture
                state[0, l] = theta0[0, l]
                state[1, l] = theta0[1, l]
                state[2, l] = 0.0
                state[3, l] = 0.0
                for j in range(hill_work.shape[1]):
                    hill_work[W_ACT, j, l] = 0.0
