"""A run of a chain scenario on a chain model: validate, prepare, run, assemble (SPEC sec. 13).

:func:`prepare_chain` checks the scenario against the model and computes,
once, what the controller holds: the start and target postures (by inverse
kinematics inside the joint ranges when the target is an end point), the
balance at the target with the believed masses, the feed-forward u_f
(``internal_force = "auto"``: the internal force maximising the smallest
eigenvalue of the feed-forward's stiffness, muscles' own force-length
stiffness included), the held activations and the tensions' bounds.
:meth:`PreparedChain.run` runs the compiled loop
(:mod:`musculo.mujoco._chain_loop`) on a fresh ``MjData``;
:func:`simulate_chain` does both and returns a
:class:`~musculo.mujoco.chain_result.ChainResult`.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config.chain import ChainScenario
from ..control.chain_feedforward import BalanceError, best_internal_force, feedforward_tensions
from ..errors import ParameterError, PlantError, SetupNote, SetupWarning
from ..sim.record import Status, max_run_bytes
from ._chain_loop import (
    HELD,
    INVERSE,
    JOINT,
    NONE,
    TASK,
    ChainBundle,
    ChainControl,
    ChainRecord,
    chain_addresses,
    chain_loop,
)
from .chain_geometry import ChainGeometry
from .chain_model import ChainModel
from .chain_result import ChainResult
from .mjcf import require_mujoco

__all__ = [
    "ChainDesign",
    "PreparedChain",
    "believed_model",
    "design",
    "design_key",
    "prepare_chain",
    "simulate_chain",
]


def believed_model(chain: ChainModel, mass_scale, com=None):
    """A copy of ``chain.model`` with each body's mass and inertia scaled by what the controller believes.

    Parameters
    ----------
    chain : ChainModel
    mass_scale : float or dict
        One factor for every body, or body name -> factor (others 1).
    com : dict, optional
        Body name -> believed centre of mass in the body's frame, m.

    Returns
    -------
    mujoco.MjModel

    Raises
    ------
    ParameterError
        A body the model does not have, named.
    """
    mujoco = require_mujoco()
    model = copy.deepcopy(chain.model)
    if isinstance(mass_scale, dict):
        for name, factor in mass_scale.items():
            b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            if b < 0:
                raise ParameterError(f"no body {name!r} in the model", field=f"estimate.mass_scale.{name}")
            model.body_mass[b] *= factor
            model.body_inertia[b] *= factor
    elif mass_scale != 1.0:
        model.body_mass[1:] *= mass_scale
        model.body_inertia[1:] *= mass_scale
    for name, point in (com or {}).items():
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if b < 0:
            raise ParameterError(f"no body {name!r} in the model", field=f"estimate.com.{name}")
        model.body_ipos[b] = point
    return model


def held_at_start(chain: ChainModel, scenario: ChainScenario) -> tuple[ChainModel, ChainScenario]:
    """Held joints that ``[task.theta0]`` names are held at that start angle, not the model's default.

    Parameters
    ----------
    chain : ChainModel
    scenario : ChainScenario

    Returns
    -------
    (ChainModel, ChainScenario)
        The chain read again with those angles (itself when none is named),
        and the scenario without them in ``theta0``.
    """
    start = scenario.task.theta0
    if not isinstance(start, dict) or not set(start) & set(chain.held):
        return chain, scenario
    angles = {j: (start[j] if j in start else a) for j, a in chain.held.items()}
    held = ChainModel.load(chain.path, chain.end_site, hold=angles)
    rest = {j: a for j, a in start.items() if j not in chain.held}
    task = dataclasses.replace(scenario.task, theta0=rest or None)
    return held, dataclasses.replace(scenario, task=task)


def postures(G: ChainGeometry, task) -> tuple[np.ndarray, np.ndarray]:
    """The start and target postures (n,) of ``task`` on ``G``'s chain, rad, checked against the ranges.

    Parameters
    ----------
    G : ChainGeometry
    task : ChainTask

    Returns
    -------
    (z0, zd)

    Raises
    ------
    ParameterError, PlantError
        A joint unknown or outside its range, a target no posture reaches.
    """
    z0 = G.check_posture(_posture(G, task.theta0, G.default(), "task.theta0"), name="task.theta0")
    if task.theta_d is not None:
        zd = G.check_posture(_posture(G, task.theta_d, z0, "task.theta_d"), name="task.theta_d")
    else:
        zd = G.check_posture(G.inverse_kinematics(task.xd, z0, name="task.xd"), name="task.xd")
    return z0, zd


def _posture(G: ChainGeometry, value, base, name: str) -> np.ndarray:
    z = np.array(base, dtype=float)
    if value is None:
        return z
    if isinstance(value, dict):
        index = {j: k for k, j in enumerate(G.chain.joints)}
        for joint, angle in value.items():
            if joint not in index:
                why = (
                    "it is held"
                    if joint in G.chain.held
                    else "it is coupled to another"
                    if joint in G.chain.coupled
                    else "the model has no such joint"
                )
                raise ParameterError(
                    f"{joint!r} is not one of the independent joints ({', '.join(G.chain.joints)}): {why}",
                    field=f"{name}.{joint}",
                )
            z[index[joint]] = angle
        return z
    if len(value) != G.n:
        raise ParameterError(
            f"expected {G.n} angles ({', '.join(G.chain.joints)}), got {len(value)}", field=name
        )
    return np.array(value, dtype=float)


def _per_axis(name: str, gains, d: int, axes) -> np.ndarray:
    if len(gains) == 1:
        return np.full(d, gains[0])
    if len(gains) != d:
        raise ParameterError(f"expected 1 or {d} gains ({', '.join(axes)}), got {len(gains)}", field=name)
    return np.array(gains, dtype=float)


@dataclass(frozen=True)
class ChainDesign:
    """The feed-forward at the target, as the controller designs it with the masses it believes.

    Attributes
    ----------
    z0, zd : (n,) start and target postures, rad.
    x0, xd : (3,) the end point there, m.
    uf : (m,) the feed-forward's tensions, N.
    activations : (m,) the activations that give u_f at the target's lengths (muscles; 0 for sources).
    lower, upper : (m,) the tensions an activation in [0, 1] gives at the target, N.
    g_hat : (n,) the believed generalised force to balance, N m.
    lam_min : float or None
        Smallest eigenvalue of the symmetric part of the stiffness at u_f (held activations), N m/rad.
    lam_min_sources : float or None
        The same with every muscle a pure tension source (the ``inverse``
        mapping: no force-length stiffness of its own), N m/rad.
    weak_joints : tuple of str
        The joints of its eigenvector.
    optimum : str
        How u_f was chosen, one line.
    """

    z0: np.ndarray
    zd: np.ndarray
    x0: np.ndarray
    xd: np.ndarray
    uf: np.ndarray
    activations: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    g_hat: np.ndarray
    lam_min: float | None
    lam_min_sources: float | None
    weak_joints: tuple
    optimum: str


def design(chain: ChainModel, scenario: ChainScenario) -> ChainDesign:
    """The postures and the feed-forward of ``scenario`` on ``chain`` (validated; nothing runs).

    Parameters
    ----------
    chain : ChainModel
    scenario : ChainScenario

    Returns
    -------
    ChainDesign

    Raises
    ------
    ParameterError, PlantError
        A posture outside the ranges, a target out of reach, an internal
        force of the wrong size, a balance no tensions within their bounds
        give (the joints named), or "auto" with no positive stiffness.
    """
    chain, scenario = held_at_start(chain, scenario)
    G = ChainGeometry(chain)
    task, ctrl = scenario.task, scenario.controller
    z0, zd = postures(G, task)
    touching = G.contacts(zd)
    if touching:
        raise PlantError(
            f"contacts act at the target posture ({', '.join(touching[:4])}"
            f"{', ...' if len(touching) > 4 else ''}): the balance there would leave out their forces; "
            "exclude the pairs in the model (<contact><exclude>) or choose another target",
            field="task",
        )
    true = G.statics(zd)
    believed = ChainGeometry(
        chain, believed_model(chain, scenario.estimate.mass_scale, scenario.estimate.com)
    )
    b = believed.statics(zd)
    muscle = G.muscle
    finite_active = np.where(muscle, b.active, 0.0)
    act_lo, act_hi = G.activation_range()  # the model's control range
    lower = np.where(muscle, b.passive + act_lo * finite_active, 0.0)
    upper = np.where(muscle, b.passive + act_hi * finite_active, b.active)
    lo_a, hi_a = ctrl.activation_range  # the scenario's, inside the model's
    lo_a, hi_a = np.maximum(lo_a, act_lo), np.minimum(hi_a, act_hi)
    lo = np.where(muscle, b.passive + lo_a * finite_active, 0.0)
    hi = np.where(muscle, b.passive + hi_a * finite_active, upper)
    K0, Ku = believed.stiffness_terms(zd)
    force = ctrl.internal_force
    if force == "auto":
        try:
            best = best_internal_force(
                b.W, b.g, lo, hi, K0, Ku, joint_names=chain.joints, muscle_names=chain.muscles
            )
        except BalanceError as exc:
            raise _unbalanced(chain, exc) from None
        if not best.positive:
            raise PlantError(best.refusal(), field="controller.internal_force")
        uf = np.asarray(best.tensions, dtype=float)
        optimum = best.summary()
    else:
        ke = np.zeros(chain.m) if force == "zero" else np.asarray(force, dtype=float)
        if ke.shape != (chain.m,):
            raise ParameterError(
                f"expected {chain.m} tensions (one per muscle: {', '.join(chain.muscles[:4])}, ...), "
                f"got {ke.size}",
                field="controller.internal_force",
            )
        uf = feedforward_tensions(b.W, b.g, ke)
        optimum = f"internal force {force if isinstance(force, str) else 'given'}"
        _say_outside(chain, uf, lower, upper)
    S = K0 + np.tensordot(uf, Ku, axes=1)
    S = (S + S.T) / 2
    lam, vec = np.linalg.eigh(S)
    weak = vec[:, 0]
    weak_joints = tuple(chain.joints[k] for k in np.argsort(-np.abs(weak)) if abs(weak[k]) >= 0.3)
    K0s, Kus = believed.stiffness_terms(zd, own=False)
    Ss = K0s + np.tensordot(uf, Kus, axes=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        acts = np.where(muscle & (true.active > 0), (uf - true.passive) / true.active, 0.0)
    return ChainDesign(
        z0=z0,
        zd=zd,
        x0=G.end_point(z0),
        xd=true.x if task.xd is None else np.array(task.xd, dtype=float),
        uf=uf,
        activations=acts,
        lower=lower,
        upper=upper,
        g_hat=b.g,
        lam_min=float(lam[0]),
        lam_min_sources=float(np.linalg.eigvalsh((Ss + Ss.T) / 2)[0]),
        weak_joints=weak_joints,
        optimum=optimum,
    )


def _unbalanced(chain: ChainModel, exc: BalanceError) -> PlantError:
    """The balance's refusal, with the remedy for joints off the chain (hold them)."""
    off = [j for j in exc.joints if j not in chain.chain]
    hint = f"; hold {', '.join(off)} (--hold {','.join(off)}, or --hold off-chain)" if off else ""
    return PlantError(f"{exc.problem}{hint}", field="task")


def _say_outside(chain: ChainModel, uf, lower, upper) -> None:
    """Warn, once, of the tensions of u_f no control gives at the target (they will be clipped)."""
    outside = [i for i in range(chain.m) if not lower[i] - 1e-9 <= uf[i] <= upper[i] + 1e-9]
    if not outside:
        return
    names = [chain.muscles[i] for i in outside]
    shown = ", ".join(names[:6]) + (", ..." if len(names) > 6 else "")
    if all(not chain.is_muscle[i] for i in outside):
        what = "a negative tension (a tension source only pulls)"
    else:
        what = "a tension no activation in [0, 1] gives at the target"
    warnings.warn(
        SetupWarning(
            f"u_f asks {len(outside)} of {chain.m} muscles for {what} ({shown}): they will be clipped; "
            'internal_force = "auto" chooses one within the bounds',
            field="controller.internal_force",
        ),
        stacklevel=4,
    )


@dataclass(frozen=True, eq=False)
class PreparedChain:
    """A chain run packed for the compiled loop: its model (timestep Ts / substeps), design and controller.

    Attributes
    ----------
    chain : ChainModel
    scenario : ChainScenario
    design : ChainDesign
    model : mujoco.MjModel
        The model with the run's timestep.
    control : ChainControl
        The loop's controller bundle.
    samples : int
        Control periods K (the record has K + 1 rows).
    """

    chain: ChainModel
    scenario: ChainScenario
    design: ChainDesign
    model: Any
    control: Any
    samples: int

    def __reduce__(self):
        # the run's model is its chain's with the run's timestep: rebuilt where it is unpickled, so the
        # runs of one chain sent together (a sweep's chunk on a dask worker) carry its model once
        state = (self.chain, self.scenario, self.design, self.control, self.samples)
        return (_unpickled, (*state, float(self.model.opt.timestep)))

    def run(self) -> ChainResult:
        """Run the loop on a fresh ``MjData`` at the start, at rest; the result."""
        mujoco = require_mujoco()
        m = self.model
        data = mujoco.MjData(m)
        G = ChainGeometry(self.chain, m)
        data.qpos[:] = G.qpos(self.design.z0)
        data.qvel[:] = 0.0
        # before t = 0 the arm rests at the start, its muscles at the feed-forward's activations
        lo, hi = G.activation_range()
        for a in range(m.nu):
            if m.actuator_actadr[a] >= 0:
                data.act[m.actuator_actadr[a]] = min(max(self.design.activations[a], lo[a]), hi[a])
        mujoco.mj_forward(m, data)
        bundle = _bundle(mujoco, self.chain, G, m, data)
        c = self.control
        K, n, mm = self.samples, self.chain.n, self.chain.m
        d = c.yd.shape[0]
        L = c.delay + 1
        rec = ChainRecord(
            np.full((K + 1, n), np.nan),
            np.full((K + 1, 3), np.nan),
            np.full((K + 1, mm), np.nan),
            np.full((K + 1, mm), np.nan),
            np.full(K + 1, np.nan),
            np.zeros(K + 1, dtype=np.int64),
            np.zeros((L, d)),
            np.zeros((L, d)),
            np.zeros((L, mm, d)),
        )
        status, done, clips = chain_loop(bundle, c, rec)
        return ChainResult.assemble(self, rec, Status(int(status)), int(done), int(clips))


def _unpickled(chain, scenario, design, control, samples, timestep) -> PreparedChain:
    """A :class:`PreparedChain` from what it pickles as (see ``PreparedChain.__reduce__``)."""
    model = copy.deepcopy(chain.model)
    model.opt.timestep = timestep
    return PreparedChain(chain, scenario, design, model, control, samples)


def _bundle(mujoco, chain, G: ChainGeometry, m, data) -> ChainBundle:
    c = G.couplings
    return ChainBundle(
        m._address,
        data._address,
        chain_addresses(mujoco),
        data.qpos,
        data.qvel,
        data.ctrl,
        data.site_xpos,
        data.actuator_moment,
        data.moment_rownnz,
        data.moment_rowadr,
        data.moment_colind,
        data.actuator_length,
        data.warning.number,
        int(G.site),
        G.qadr,
        G.dadr,
        np.array([x[0] for x in c], dtype=np.int64),
        np.array([x[1] for x in c], dtype=np.int64),
        np.array([x[2] for x in c], dtype=float),
        np.array([x[3] for x in c], dtype=np.int64),
        np.array([x[4] for x in c], dtype=float),
        np.array([x[5] for x in c], dtype=float).reshape(len(c), 5),
        np.array(chain.is_muscle, dtype=np.bool_),
        np.ascontiguousarray(m.actuator_lengthrange),
        np.ascontiguousarray(m.actuator_gainprm),
        np.ascontiguousarray(m.actuator_biasprm),
        np.ascontiguousarray(m.actuator_acc0),
        G.ctrl_per_newton(),
        np.array(
            [
                int(mujoco.mjtWarning.mjWARN_BADQACC),
                int(mujoco.mjtWarning.mjWARN_BADQVEL),
                int(mujoco.mjtWarning.mjWARN_BADQPOS),
                int(mujoco.mjtWarning.mjWARN_BADCTRL),
            ],
            dtype=np.int64,
        ),
        np.zeros((3, m.nv)),
        np.zeros((m.nv, chain.n)),
        int(m.opt.integrator) != int(mujoco.mjtIntegrator.mjINT_RK4),
    )


def design_key(scenario: ChainScenario) -> str:
    """What :func:`design` reads of ``scenario``, as text: two scenarios with one key have one design.

    The task, the estimate, and the controller's internal force and
    activation range; not its kind, gains or delay, nor the simulation's
    settings.
    """
    data = scenario.to_dict()
    ctrl = data["controller"]
    used = [data["task"], data["estimate"], ctrl.get("internal_force"), ctrl.get("activation_range")]
    return json.dumps(used, sort_keys=True)


def prepare_chain(
    chain: ChainModel, scenario: ChainScenario, *, say: bool = True, designs: dict | None = None
) -> PreparedChain:
    """Validate ``scenario`` on ``chain`` and pack the run (see the module's docstring).

    Parameters
    ----------
    chain : ChainModel
    scenario : ChainScenario
    say : bool
        Say the model's notes and the design, once, as SetupNotes.
    designs : dict, optional
        Designs already made on ``chain``, by :func:`design_key`: one found
        there is taken (a sweep over gains or delays designs each target and
        estimate once: with "auto" a design is a semidefinite programme), one
        made is added.

    Returns
    -------
    PreparedChain

    Raises
    ------
    ParameterError, PlantError
        As :func:`design`; a delay that is not a whole number of control
        periods; a record larger than ``MUSCULO_MAX_RUN_BYTES``.
    """
    chain, scenario = held_at_start(chain, scenario)
    sim, ctrl = scenario.sim, scenario.controller
    Ts = sim.control_period
    K = int(round(scenario.task.duration / Ts))
    D = int(round(ctrl.delay / Ts))
    if not math.isclose(D * Ts, ctrl.delay, rel_tol=1e-9, abs_tol=1e-12):
        raise ParameterError(
            f"{ctrl.delay} s is not a whole number of control periods ({Ts} s)", field="controller.delay"
        )
    n, m = chain.n, chain.m
    bytes_ = (K + 1) * (n + 3 + 2 * m + 2) * 8 + (D + 1) * (m + 2) * 3 * 8
    if bytes_ > max_run_bytes():
        raise ParameterError(
            f"the run would record {bytes_ / 2**20:.0f} MiB, more than MUSCULO_MAX_RUN_BYTES allows",
            field="task.duration",
        )
    if designs is None:
        d = design(chain, scenario)
    else:
        key = design_key(scenario)
        d = designs.get(key)
        if d is None:
            d = designs[key] = design(chain, scenario)
    feedback = NONE if not ctrl.uses_feedback else (TASK if ctrl.feedback == "task" else JOINT)
    axes = ("x", "y", "z") if feedback != JOINT else chain.joints
    dim = 3 if feedback != JOINT else n
    control = ChainControl(
        feedback,
        HELD if ctrl.activation == "held" else INVERSE,
        D,
        Ts,
        int(sim.substeps),
        float(sim.max_speed),
        np.array(d.xd if feedback != JOINT else d.zd, dtype=float),
        _per_axis("controller.kp", ctrl.kp, dim, axes),
        _per_axis("controller.kv", ctrl.kv, dim, axes),
        _per_axis("controller.ki", ctrl.ki, dim, axes),
        np.array(d.uf, dtype=float),
        np.array(d.activations, dtype=float),
        np.where(np.array(chain.is_muscle), d.upper, np.where(np.isfinite(d.upper), d.upper, np.inf)),
        *ChainGeometry(chain).activation_range(),
    )
    model = copy.deepcopy(chain.model)
    model.opt.timestep = Ts / sim.substeps
    if say:
        for note in chain.notes:
            warnings.warn(SetupNote(note, field="model"), stacklevel=2)
        if scenario.task.theta_d is None:
            posture = ", ".join(f"{j} {v:.4f}" for j, v in zip(chain.joints, d.zd, strict=True))
            warnings.warn(
                SetupNote(
                    f"the target posture, inside the joint ranges and closest to the start: {posture} rad",
                    field="task.xd",
                ),
                stacklevel=2,
            )
        if ctrl.internal_force == "auto":
            said = d.optimum
        else:
            weak = f" along {', '.join(d.weak_joints)}" if d.weak_joints else ""
            said = f"{d.optimum}; stiffness's smallest eigenvalue {d.lam_min:.4g} N m/rad{weak}"
        if ctrl.activation == "inverse":
            said += (
                "; with the inverse activations the muscles are tension sources: "
                f"{d.lam_min_sources:.4g} N m/rad"
            )
        warnings.warn(SetupNote(said, field="controller.internal_force"), stacklevel=2)
    return PreparedChain(chain, scenario, d, model, control, K)


def simulate_chain(chain: ChainModel, scenario: ChainScenario) -> ChainResult:
    """Run ``scenario`` on ``chain``: :func:`prepare_chain`, then the loop.

    Parameters
    ----------
    chain : ChainModel
    scenario : ChainScenario

    Returns
    -------
    ChainResult
        A run that diverges says so (its ``status``), it does not raise.

    Raises
    ------
    ParameterError, PlantError
        As :func:`prepare_chain`.
    """
    return prepare_chain(chain, scenario).run()
