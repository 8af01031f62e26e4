"""MuJoCo as a plant of the one closed loop: its steps, compiled, calling MuJoCo's C library.

:func:`musculo.sim._loop.closed_loop` runs any plant whose bundle has the
four steps of :mod:`musculo.sim._loop`; this module defines the bundle of a
MuJoCo model (:data:`MujocoPlant`) and registers its steps. Each sample then
costs what MuJoCo costs: the loop writes ``ctrl``, calls ``mj_step`` for the
substeps and reads ``qpos``, ``qvel`` (and, for a user's model, the tendon
lengths, their Jacobian and the end-point site) straight from ``mjData``'s
memory, without a Python object in between. The compiled code calls
MuJoCo's C functions through their addresses (:func:`functions`), passed as
numbers, so the loop's machine code is cached like the rest of musculo's.

Two kinds of model (:attr:`MujocoPlant.own_geometry`):

* the scenario's own arm exported to MJCF: the controller's geometry (end
  point, J, moment arms W, Hill curves) is musculo's own at the posture
  MuJoCo measured, exactly as for the built-in plant;
* a user's model: all of it from MuJoCo (``mj_kinematics``, ``mj_comPos``,
  ``mj_tendon``, ``mj_jacSite``; ``mju_muscleGain`` and ``mju_muscleBias``
  for Hill-type muscles).

A run fails (status NON_FINITE) when its state becomes non-finite or when
MuJoCo reports a bad control, position, velocity or acceleration during a
period: MuJoCo would otherwise zero the control or reset the state and go
on.
"""

from __future__ import annotations

import ctypes
from collections import namedtuple
from pathlib import Path

import llvmlite.ir as llvm_ir
from numba.core import types as nb_types
from numba.core.extending import intrinsic, overload

from .._jit import jit
from ..physics._hill import W_CMD, sampled
from ..sim._loop import activations, advance, command_muscles, implements, measure, muscle_sample, observe
from ..sim.record import HILL

__all__ = ["FUNCTIONS", "MUJOCO_KIND", "MujocoPlant", "addresses", "functions", "mj_step_n"]

#: MuJoCo's C functions the loop calls, in the order of :func:`functions`.
FUNCTIONS = (
    "mj_step",
    "mj_kinematics",
    "mj_comPos",
    "mj_tendon",
    "mj_jacSite",
    "mju_muscleGain",
    "mju_muscleBias",
)
STEP, KINEMATICS, COM_POS, TENDON, JAC_SITE, MUSCLE_GAIN, MUSCLE_BIAS = range(len(FUNCTIONS))
#: The ``kind`` of a MuJoCo plant bundle (the built-in plant's is
#: :data:`musculo.sim._loop.BUILTIN_KIND`).
MUJOCO_KIND = 1

#: What the loop reads and writes of one MuJoCo model and its data (one run):
#:
#: * ``kind``: :data:`MUJOCO_KIND`, so the loop takes this bundle's steps;
#: * ``model``, ``data``: addresses of the ``mjModel`` and ``mjData``; ``fn`` the
#:   addresses of :data:`FUNCTIONS`;
#: * ``qpos``, ``qvel`` (2,), ``ctrl`` (nu,), ``act`` (na,): views of mjData's arrays;
#: * ``warnings`` (mjNWARNING,) int32: each warning's count, a view of mjData;
#:   ``watch`` the indices of the warnings that fail a run;
#: * ``ctrl_per_newton`` (m,): ctrl = alpha * ctrl_per_newton for motor actuators;
#: * ``own_geometry``: the geometry from MuJoCo (a user's model) or from musculo
#:   (the exported arm);
#: * ``tendons`` (m,) the tendon of each actuator, ``site`` the end-point site;
#:   ``ten_length`` (ntendon,), ``ten_J`` (nJten,) and the model's sparse layout
#:   ``rownnz``, ``rowadr``, ``colind``; ``site_xpos`` (nsite, 3); ``jacp`` (3, nv)
#:   scratch for the site Jacobian;
#: * ``lengthrange`` (nu, 2), ``gainprm``, ``biasprm`` (nu, 10), ``acc0`` (nu,): the
#:   actuators' muscle parameters, for MuJoCo's own curves;
#: * ``origin`` (3,), ``basis`` (2, 3): a user model's task frame, the end point
#:   being basis (site_xpos - origin) and its Jacobian basis jacp (the plane of
#:   motion, the shoulder joint as origin).
MujocoPlant = namedtuple(
    "MujocoPlant",
    [
        "kind",
        "model",
        "data",
        "fn",
        "qpos",
        "qvel",
        "ctrl",
        "act",
        "warnings",
        "watch",
        "ctrl_per_newton",
        "own_geometry",
        "tendons",
        "site",
        "ten_length",
        "ten_J",
        "rownnz",
        "rowadr",
        "colind",
        "site_xpos",
        "jacp",
        "lengthrange",
        "gainprm",
        "biasprm",
        "acc0",
        "origin",
        "basis",
    ],
)

_LIBRARY = None
_ADDRESSES: dict[tuple[str, ...], tuple[int, ...]] = {}


def addresses(mujoco, names) -> tuple[int, ...]:
    """The addresses of the C functions ``names`` in the MuJoCo library the ``mujoco`` module uses (kept)."""
    global _LIBRARY
    names = tuple(names)
    if names in _ADDRESSES:
        return _ADDRESSES[names]
    if _LIBRARY is None:
        folder = Path(mujoco.__file__).parent
        libs = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib"))
        libs += sorted(folder.glob("mujoco.dll"))
        if not libs:
            raise ImportError(f"the MuJoCo library is not in {folder}")
        _LIBRARY = ctypes.CDLL(str(libs[0]))
    _ADDRESSES[names] = tuple(ctypes.cast(getattr(_LIBRARY, f), ctypes.c_void_p).value for f in names)
    return _ADDRESSES[names]


def functions(mujoco) -> tuple[int, ...]:
    """The addresses of :data:`FUNCTIONS` in the MuJoCo library the ``mujoco`` module uses."""
    return addresses(mujoco, FUNCTIONS)


# --------------------------------------------------------------------------
# calls into MuJoCo's C library by address
# --------------------------------------------------------------------------

_VOID_P = llvm_ir.IntType(8).as_pointer()
_F64 = llvm_ir.DoubleType()
_F64_P = _F64.as_pointer()


def _pointer(builder, value, to):
    return builder.inttoptr(value, to)


@intrinsic
def _intrinsic_model_data(typingctx, fn, model, data):
    """``fn(model, data)`` for a ``void f(const mjModel*, mjData*)`` at address ``fn``."""
    sig = nb_types.void(nb_types.int64, nb_types.int64, nb_types.int64)

    def codegen(context, builder, signature, args):
        fnty = llvm_ir.FunctionType(llvm_ir.VoidType(), [_VOID_P, _VOID_P])
        f = _pointer(builder, args[0], fnty.as_pointer())
        builder.call(f, [_pointer(builder, args[1], _VOID_P), _pointer(builder, args[2], _VOID_P)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _intrinsic_jac_site(typingctx, fn, model, data, jacp, site):
    """``mj_jacSite(model, data, jacp, NULL, site)`` at address ``fn``; ``jacp`` an address."""
    sig = nb_types.void(nb_types.int64, nb_types.int64, nb_types.int64, nb_types.int64, nb_types.int64)

    def codegen(context, builder, signature, args):
        i32 = llvm_ir.IntType(32)
        fnty = llvm_ir.FunctionType(llvm_ir.VoidType(), [_VOID_P, _VOID_P, _F64_P, _F64_P, i32])
        f = _pointer(builder, args[0], fnty.as_pointer())
        builder.call(
            f,
            [
                _pointer(builder, args[1], _VOID_P),
                _pointer(builder, args[2], _VOID_P),
                _pointer(builder, args[3], _F64_P),
                llvm_ir.Constant(_F64_P, None),
                builder.trunc(args[4], i32),
            ],
        )
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _intrinsic_gain(typingctx, fn, length, vel, lengthrange, acc0, prm):
    """``mju_muscleGain(length, vel, lengthrange, acc0, prm)`` at address ``fn``; arrays by address."""
    f64, i64 = nb_types.float64, nb_types.int64
    sig = f64(i64, f64, f64, i64, f64, i64)

    def codegen(context, builder, signature, args):
        fnty = llvm_ir.FunctionType(_F64, [_F64, _F64, _F64_P, _F64, _F64_P])
        f = _pointer(builder, args[0], fnty.as_pointer())
        return builder.call(
            f,
            [
                args[1],
                args[2],
                _pointer(builder, args[3], _F64_P),
                args[4],
                _pointer(builder, args[5], _F64_P),
            ],
        )

    return sig, codegen


@intrinsic
def _intrinsic_bias(typingctx, fn, length, lengthrange, acc0, prm):
    """``mju_muscleBias(length, lengthrange, acc0, prm)`` at address ``fn``; arrays by address."""
    f64, i64 = nb_types.float64, nb_types.int64
    sig = f64(i64, f64, i64, f64, i64)

    def codegen(context, builder, signature, args):
        fnty = llvm_ir.FunctionType(_F64, [_F64, _F64_P, _F64, _F64_P])
        f = _pointer(builder, args[0], fnty.as_pointer())
        return builder.call(
            f, [args[1], _pointer(builder, args[2], _F64_P), args[3], _pointer(builder, args[4], _F64_P)]
        )

    return sig, codegen


# Uncompiled (``NUMBA_DISABLE_JIT=1``) the same C functions are called through
# ctypes, at the same addresses with the same arguments: the uncompiled loop
# computes what the compiled one does, to the bit. Compiled, each is the
# intrinsic above (an ``overload``), a direct call with no Python in between.

_C_FUNCTIONS: dict[tuple, object] = {}
_VOID = ctypes.c_void_p
_DOUBLE = ctypes.c_double


def _c_function(address, restype, *argtypes):
    """The C function at ``address`` with that prototype, as a ctypes callable (kept per address)."""
    key = (int(address), restype, argtypes)
    f = _C_FUNCTIONS.get(key)
    if f is None:
        f = _C_FUNCTIONS[key] = ctypes.CFUNCTYPE(restype, *argtypes)(int(address))
    return f


def _call_model_data(fn, model, data):
    """``fn(model, data)`` for a ``void f(const mjModel*, mjData*)`` at address ``fn``."""
    _c_function(fn, None, _VOID, _VOID)(int(model), int(data))


def _call_jac_site(fn, model, data, jacp, site):
    """``mj_jacSite(model, data, jacp, NULL, site)`` at address ``fn``; ``jacp`` an address."""
    _c_function(fn, None, _VOID, _VOID, _VOID, _VOID, ctypes.c_int)(
        int(model), int(data), int(jacp), None, int(site)
    )


def _call_gain(fn, length, vel, lengthrange, acc0, prm):
    """``mju_muscleGain(length, vel, lengthrange, acc0, prm)`` at address ``fn``; arrays by address."""
    f = _c_function(fn, _DOUBLE, _DOUBLE, _DOUBLE, _VOID, _DOUBLE, _VOID)
    return f(float(length), float(vel), int(lengthrange), float(acc0), int(prm))


def _call_bias(fn, length, lengthrange, acc0, prm):
    """``mju_muscleBias(length, lengthrange, acc0, prm)`` at address ``fn``; arrays by address."""
    f = _c_function(fn, _DOUBLE, _DOUBLE, _VOID, _DOUBLE, _VOID)
    return f(float(length), int(lengthrange), float(acc0), int(prm))


@overload(_call_model_data)
def _call_model_data_compiled(fn, model, data):
    return lambda fn, model, data: _intrinsic_model_data(fn, model, data)


@overload(_call_jac_site)
def _call_jac_site_compiled(fn, model, data, jacp, site):
    return lambda fn, model, data, jacp, site: _intrinsic_jac_site(fn, model, data, jacp, site)


@overload(_call_gain)
def _call_gain_compiled(fn, length, vel, lengthrange, acc0, prm):
    return lambda fn, length, vel, lengthrange, acc0, prm: _intrinsic_gain(
        fn, length, vel, lengthrange, acc0, prm
    )


@overload(_call_bias)
def _call_bias_compiled(fn, length, lengthrange, acc0, prm):
    return lambda fn, length, lengthrange, acc0, prm: _intrinsic_bias(fn, length, lengthrange, acc0, prm)


@jit(nogil=True)
def mj_step_n(fn_step, model, data, n):
    """``n`` calls of ``mj_step`` (at address ``fn_step``) on the model and data at those addresses.

    For the benchmarks: the engine's own cost, looped in compiled code.
    """
    for _ in range(n):
        _call_model_data(fn_step, model, data)


@jit(inline="always")
def _row(a, i):
    """The address of row ``i`` of the C-contiguous 2-D array ``a``."""
    return a.ctypes.data + i * a.strides[0]


@jit(inline="always")
def _warned(plant):
    """The number of warnings MuJoCo has given that fail a run."""
    n = 0
    for w in plant.watch:
        n += plant.warnings[w]
    return n


# --------------------------------------------------------------------------
# the plant's steps
# --------------------------------------------------------------------------


@implements(observe, MujocoPlant)
def _observe_mujoco(plant, s, arm, sites, state, k, q, W, xm, Jm, x_rec, dx_rec):
    if not plant.own_geometry:
        # the exported arm: musculo's geometry at the posture MuJoCo measured
        return measure(s, arm, sites, state, q, W, xm, Jm)
    fn = plant.fn
    model = plant.model
    data = plant.data
    _call_model_data(fn[KINEMATICS], model, data)
    _call_model_data(fn[COM_POS], model, data)
    _call_model_data(fn[TENDON], model, data)
    jacp = plant.jacp
    _call_jac_site(fn[JAC_SITE], model, data, jacp.ctypes.data, plant.site)
    # W = -ten_J^T for the actuated tendons, from the sparse rows
    ten_J = plant.ten_J
    for j in range(q.shape[0]):
        t = plant.tendons[j]
        q[j] = plant.ten_length[t]
        W[0, j] = 0.0
        W[1, j] = 0.0
        start = plant.rowadr[t]
        for i in range(start, start + plant.rownnz[t]):
            W[plant.colind[i], j] = -ten_J[i]
    # the end point and its Jacobian in the task frame: projected onto the plane of motion
    o = plant.origin
    E = plant.basis
    px = plant.site_xpos[plant.site, 0] - o[0]
    py = plant.site_xpos[plant.site, 1] - o[1]
    pz = plant.site_xpos[plant.site, 2] - o[2]
    for r in range(2):
        xm[r] = E[r, 0] * px + E[r, 1] * py + E[r, 2] * pz
        for c in range(2):
            Jm[r, c] = E[r, 0] * jacp[0, c] + E[r, 1] * jacp[1, c] + E[r, 2] * jacp[2, c]
    x_rec[k, 0] = xm[0]
    x_rec[k, 1] = xm[1]
    dx_rec[k, 0] = Jm[0, 0] * state[2] + Jm[0, 1] * state[3]
    dx_rec[k, 1] = Jm[1, 0] * state[2] + Jm[1, 1] * state[3]
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


@implements(activations, MujocoPlant)
def _activations_mujoco(plant, work):
    return plant.act


@implements(muscle_sample, MujocoPlant)
def _muscle_sample_mujoco(
    plant, s, hill, k, desired, q, W, state, u, act, alpha_rec, ctrl_rec, act_rec, work
):
    if not plant.own_geometry:
        return command_muscles(s, hill, k, desired, q, W, state, u, act, alpha_rec, ctrl_rec, act_rec, work)
    # a user's muscles: MuJoCo's own curves at the tendon's length and velocity
    fn = plant.fn
    bad = 0
    for j in range(q.shape[0]):
        vel = -(W[0, j] * state[2] + W[1, j] * state[3])
        lr = _row(plant.lengthrange, j)
        acc0 = plant.acc0[j]
        active = -_call_gain(fn[MUSCLE_GAIN], q[j], vel, lr, acc0, _row(plant.gainprm, j))
        passive = -_call_bias(fn[MUSCLE_BIAS], q[j], lr, acc0, _row(plant.biasprm, j))
        bad += sampled(
            hill,
            s.activation,
            k == 0,
            j,
            desired[j],
            active,
            passive,
            u,
            act,
            alpha_rec,
            ctrl_rec,
            act_rec,
            k,
        )[2]
    return bad


@implements(advance, MujocoPlant)
def _advance_mujoco(plant, s, arm, sites, hill, alpha, state, q, W, trig, work):
    ctrl = plant.ctrl
    if s.muscle_model == HILL:
        for j in range(alpha.shape[0]):
            ctrl[j] = work[j, W_CMD]
    else:
        for j in range(alpha.shape[0]):
            ctrl[j] = alpha[j] * plant.ctrl_per_newton[j]
    warned = _warned(plant)
    for _ in range(s.substeps):
        _call_model_data(plant.fn[STEP], plant.model, plant.data)
    state[0] = plant.qpos[0]
    state[1] = plant.qpos[1]
    state[2] = plant.qvel[0]
    state[3] = plant.qvel[1]
    return _warned(plant) == warned
