"""The paper's controller as a real-time component: :class:`Controller`, one sample per call.

A lab that runs the controller on hardware calls it from its own loop, every
control period, with the newest measurement its camera delivered::

    ctl = musculo.Controller("swing-up", "proposed")
    while running:
        out = ctl.step(t, theta, dtheta)        # the measurement, already late
        send(out.tension)                       # N, one per muscle

Each call is one sample of the one compiled control law
(:mod:`musculo.sim._control_law`), the same arithmetic as a simulated run's,
with no simulation inside and no delay of its own (:mod:`musculo.sim._realtime`).
"""

from __future__ import annotations

import numpy as np

from ..config.controller import ControllerConfig
from ..config.scenario import Scenario
from ..errors import GeometryError, ParameterError, PlantError
from ._realtime import (
    BAD_INPUT,
    JOINT,
    MUSCLES,
    OK,
    SLOTS,
    TASK,
    TASK_POSTURE,
    TOO_SOON,
    UNREACHABLE,
    controller_step,
    controller_step_hill,
)
from .prepare import prepare, resolve

__all__ = ["MAX_TIME_S", "Controller", "ControllerOutput"]

#: The largest |t| (s) a step takes: about 32 years of running. There a float64
#: still resolves 0.12 us, far below half a control period, so the periods
#: since the previous step are counted exactly; past about 9e15 s a whole
#: millisecond is lost in the rounding.
MAX_TIME_S = 1e9


def _plain(name: str, value, count: int):
    """``value`` as ``count`` Python floats (a number for 1), or a ParameterError naming ``name``.

    Text (``"0.1"``) and booleans are refused: float() would take them. Another
    shape or type returns None (the caller's message says what was expected).
    """
    if count > 1 and isinstance(value, (str, bytes)):
        return None  # not two of anything
    items = [value] if count == 1 else value
    try:
        items = list(items)
    except TypeError:
        return None
    if len(items) != count:
        return None
    for v in items:
        if isinstance(v, (str, bytes, bool, np.bool_)) or (
            isinstance(v, np.ndarray) and v.dtype.kind in "bUSO"
        ):
            raise ParameterError(f"expected numbers, got {value!r} (text and booleans are not)", field=name)
    try:
        return [float(v) for v in items]
    except (TypeError, ValueError):
        return None


def _time(t) -> float:
    """The step's time ``t`` (s) as a float, refused naming ``t`` beyond :data:`MAX_TIME_S`."""
    got = _plain("t", t, 1)
    if got is None:
        raise ParameterError(f"expected a time in s, got {t!r}", field="t")
    if abs(got[0]) > MAX_TIME_S:  # NaN is the kernel's to refuse, with the measurement
        raise ParameterError(
            f"t = {got[0]!r} s is beyond the largest time a step takes, {MAX_TIME_S:g} s (about 32 years); "
            "count time from the start of the run",
            field="t",
        )
    return got[0]


def _shape_error(t, *named) -> ParameterError:
    """The error for a time that is not a number or a measurement that is not two numbers each."""
    shown = ", ".join(f"{name} = {value!r}" for name, value in named if value is not None)
    fields = ", ".join(["t", *(name for name, value in named if value is not None)])
    return ParameterError(f"expected a time and two numbers each, got t = {t!r}, {shown}", field=fields)


class ControllerOutput:
    """What one :meth:`Controller.step` returns; the same object, overwritten by the next step.

    Attributes
    ----------
    tension : (m,) ndarray
        The tensions to apply, N (with Hill-type muscles: the desired ones).
    v : float
        The output-limit factor (eq. 10, 18), 1 when the limit did not act.
    pull_only : (m,) ndarray of bool
        The muscles whose tension the pull-only rule (eq. 12) set to 0.
    clipped : (m,) ndarray of bool
        The muscles clipped at alpha_max (saturation ``"clip"``).
    command : (m,) ndarray or None
        With Hill-type muscles and their lengths given, the commands in
        [0, 1] that produce the tensions (SPEC sec. 4b), else None.
    infeasible : (m,) ndarray of bool or None
        With ``command``: the muscles whose desired tension lies outside
        what they can produce at that length and velocity.

    Copy what you keep (``out.tension.copy()``): the arrays are the
    Controller's own and the next step overwrites them.
    """

    __slots__ = ("_scalars", "clipped", "command", "infeasible", "pull_only", "tension")

    def __init__(self, tension, scalars, pull_only, clipped, command, infeasible):
        self.tension = tension
        self._scalars = scalars
        self.pull_only = pull_only
        self.clipped = clipped
        self.command = command
        self.infeasible = infeasible

    @property
    def v(self) -> float:
        return float(self._scalars[0])

    def __repr__(self) -> str:
        return f"ControllerOutput(tension={self.tension.tolist()}, v={self.v})"


def _check_plant(plant) -> None:
    """Refuse a plant whose geometry is not the scenario's (a user's MuJoCo model), naming ``plant``."""
    kind = plant if isinstance(plant, str) else getattr(plant, "kind", None)
    if kind not in ("builtin", "mujoco"):
        raise PlantError(f"expected a Plant, 'builtin' or 'mujoco', got {plant!r}", field="plant")
    if getattr(plant, "own_geometry", False):
        raise PlantError(
            f"the real-time controller measures with the scenario's arm; the model {plant.model!r} has its "
            "own geometry, which it does not compute: step it in simulate() instead",
            field="plant",
        )


class Controller:
    """The controller of a scenario, stepped one sample at a time by the caller (SPEC sec. 5).

    Parameters
    ----------
    scenario : Scenario or str
        A scenario, a registered name or a TOML path.
    controller : str or ControllerConfig, optional
        The kind (``"proposed"``, ``"feedforward"``, ``"feedback"``) or a
        :class:`ControllerConfig`; default the scenario's first controller.
    plant : Plant or {"builtin", "mujoco"}
        The plant it controls (:class:`musculo.Plant`): the built-in arm or
        the scenario's arm in MuJoCo, which share the scenario's geometry. A
        user's MuJoCo model is refused: its moment arms and end point come
        from MuJoCo at each posture, which this controller does not compute.

    Raises
    ------
    PlantError
        For a plant it cannot control (a user's model), naming ``plant``.
    ScenarioError, ParameterError, GeometryError
        For a scenario or controller that cannot run, as :func:`musculo.simulate`.

    What the controller takes from the scenario: the target x_d, u_f from its
    estimate (eq. 13-15), the gains, the limit and its saturation, the
    kinematics it believes (SPEC sec. 5), the control period Ts (the
    integral's step) and, with Hill-type muscles, their parameters and the
    activation mapping. The arm it measures with is the scenario's ``arm``
    and ``muscles`` (a :meth:`step` turns a posture into an end point with
    them, as the simulated camera does).

    What it leaves to the world: the camera's delay ``controller.delay``,
    its frame period and noise, the muscles' noise (SPEC sec. 6, 11). The
    Controller applies no delay: it acts on the measurement it is given,
    which is as late as the lab's camera (or a simulation's delay line) made
    it. A loop that reproduces a simulated run therefore hands it, at sample
    k, the measurement of sample k - D (before t = T, the rest posture).

    Time: the Controller is a sampled controller of period Ts. Each step's
    ``t`` is rounded to whole periods since the previous step; the integral
    takes the left sum over them, the error of a step held until the next
    (one period in a loop that keeps time; more if samples were missed). A
    step less than half a period after the previous one is refused.

    Examples
    --------
    >>> import musculo
    >>> ctl = musculo.Controller("swing-up", "proposed")
    >>> out = ctl.step(0.0, ctl.theta0, [0.0, 0.0])  # the arm resting at x0
    >>> bool(out.tension.min() > 0), out.v
    (True, 1.0)
    >>> ctl.steps, ctl.t
    (1, 0.0)
    """

    def __init__(
        self, scenario: Scenario | str, controller: str | ControllerConfig | None = None, *, plant="builtin"
    ):
        _check_plant(plant)
        sc, ctrl = resolve(scenario, controller)
        run = prepare(sc, ctrl)
        self.scenario = sc
        self.controller = ctrl
        self.period = float(run.settings["period"])
        self.theta0 = np.array(run.settings["theta0"], dtype=np.float64)
        m = run.n_muscles
        self.muscle_names = sc.muscles.names
        self._hill = run.is_hill
        settings = np.zeros(1, dtype=run.settings.dtype)
        settings[0] = run.settings
        arrays = {
            "settings": settings,
            "arm": run.arm,
            "sites": np.ascontiguousarray(run.sites),
            "uf": run.uf.copy(),
            "arm_hat": run.arm_hat,
            "sites_hat": np.ascontiguousarray(run.sites_hat),
            "hill": np.ascontiguousarray(run.hill),
            "z": np.zeros(2),
            "clock": np.zeros(4),
            "jhat": np.zeros((m, 2)),
            "tension": np.zeros(m),
            "scalars": np.ones(1),
            "pull_only": np.zeros(m, dtype=np.bool_),
            "clipped": np.zeros(m, dtype=np.bool_),
            "command": np.zeros(m),
            "infeasible": np.zeros(m, dtype=np.bool_),
            "q": np.zeros(m),
            "W": np.zeros((2, m)),
            "J": np.zeros((2, 2)),
            "xm": np.zeros(2),
            "Jm": np.zeros((2, 2)),
        }
        for name, a in arrays.items():
            if not a.flags.c_contiguous:  # pragma: no cover - every array above is made contiguous
                raise AssertionError(name)
        self._arrays = arrays  # owns every array the table points to
        table = np.zeros(MUSCLES + 1, dtype=np.int64)
        for i, name in enumerate(SLOTS):
            table[i] = arrays[name].ctypes.data
        table[MUSCLES] = m
        self._table = table
        self._address = int(table.ctypes.data)
        self._lengths = np.zeros(m)
        self._velocities = np.zeros(m)
        self._out = ControllerOutput(
            arrays["tension"],
            arrays["scalars"],
            arrays["pull_only"],
            arrays["clipped"],
            arrays["command"] if self._hill else None,
            arrays["infeasible"] if self._hill else None,
        )

    # -- state ------------------------------------------------------------------

    @property
    def n_muscles(self) -> int:
        return int(self._table[MUSCLES])

    @property
    def u_f(self) -> np.ndarray:
        """The feed-forward tensions (eq. 13-15), N (a copy)."""
        return self._arrays["uf"].copy()

    @property
    def integral(self) -> np.ndarray:
        """The error integral z (m s) the next step will use (a copy)."""
        return self._arrays["z"].copy()

    @property
    def steps(self) -> int:
        """Steps taken since the Controller was made or :meth:`reset`."""
        return int(self._arrays["clock"][3])

    @property
    def t(self) -> float | None:
        """The time of the last step, s (None before the first)."""
        return float(self._arrays["clock"][0]) if self.steps else None

    def reset(self) -> None:
        """Forget the integral and the clock: the next step is a first step."""
        self._arrays["z"][:] = 0.0
        self._arrays["clock"][:] = 0.0

    # -- steps ------------------------------------------------------------------

    def step(self, t: float, theta, dtheta, lengths=None, velocities=None) -> ControllerOutput:
        """One sample at time ``t`` (s) from the measured posture ``theta`` (rad), speeds ``dtheta`` (rad/s).

        The measurement is the newest the camera delivered, as late as it is:
        the Controller adds no delay. With Hill-type muscles, ``lengths`` (m)
        and ``velocities`` (m/s, positive when lengthening) of the muscles
        now (proprioception, not delayed) give the commands as well.

        Returns
        -------
        ControllerOutput
            The Controller's own output object, overwritten by the next step.

        Raises
        ------
        ParameterError
            For a measurement or time that is not finite or is given as text
            or a boolean (naming the argument), ``|t|`` beyond
            :data:`MAX_TIME_S`, ``t`` less than half a control period after
            the previous step, or muscle lengths of the wrong shape; nothing
            is changed then.
        """
        # plain floats: another type (an int, a float32) would compile the step again
        t = _time(t)
        angles, speeds = _plain("theta", theta, 2), _plain("dtheta", dtheta, 2)
        if angles is None or speeds is None:
            raise _shape_error(t, ("theta", theta), ("dtheta", dtheta))
        (th1, th2), (w1, w2) = angles, speeds
        if lengths is None:
            code = controller_step(self._address, t, th1, th2, w1, w2, 0.0, 0.0, JOINT)
        else:
            code = self._step_hill(t, th1, th2, w1, w2, 0.0, 0.0, JOINT, lengths, velocities)
        if code != OK:
            self._refuse(code, t, "theta, dtheta")
        return self._out

    def step_task(self, t: float, x, dx, theta=None, lengths=None, velocities=None) -> ControllerOutput:
        """One sample from a camera that reports the end point ``x`` (m) and its velocity ``dx`` (m/s).

        J_hat = W+ J^T needs a posture. A camera that reports it too gives
        ``theta`` (rad), and J_hat is taken there as :meth:`step` takes it.
        Without it, the posture is the inverse kinematics of ``x`` on the arm
        the controller believes (``estimate.length``, else the scenario's),
        elbow on the branch theta2 in (0, pi) as everywhere in musculo, with
        the muscle sites it believes; an ``x`` that arm cannot reach raises
        :class:`~musculo.GeometryError`. Otherwise as :meth:`step`.
        """
        t = _time(t)
        point, speed = _plain("x", x, 2), _plain("dx", dx, 2)
        angles = [0.0, 0.0] if theta is None else _plain("theta", theta, 2)
        if point is None or speed is None or angles is None:
            raise _shape_error(t, ("x", x), ("dx", dx), ("theta", theta))
        (a, b), (c, d), (e, f) = point, speed, angles
        mode = TASK if theta is None else TASK_POSTURE
        if lengths is None:
            code = controller_step(self._address, t, a, b, c, d, e, f, mode)
        else:
            code = self._step_hill(t, a, b, c, d, e, f, mode, lengths, velocities)
        if code != OK:
            self._refuse(code, t, "x, dx" if theta is None else "x, dx, theta")
        return self._out

    def _step_hill(self, t, a, b, c, d, e, f, mode, lengths, velocities):
        if not self._hill:
            raise ParameterError("only with Hill-type muscles ([muscles.hill])", field="lengths")
        m = self.n_muscles
        q = np.asarray(lengths, dtype=np.float64)
        dq = np.asarray(velocities, dtype=np.float64)
        if q.shape != (m,) or dq.shape != (m,) or not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
            raise ParameterError(
                f"expected {m} finite muscle lengths and {m} velocities, got shapes {q.shape} and {dq.shape}",
                field="lengths, velocities",
            )
        return controller_step_hill(self._address, t, a, b, c, d, e, f, mode, q, dq)

    def _refuse(self, code: int, t, what: str) -> None:
        if code == BAD_INPUT:
            raise ParameterError(f"the time and the measurement must be finite (t = {t!r})", field=what)
        if code == TOO_SOON:
            last = float(self._arrays["clock"][0])
            raise ParameterError(
                f"t = {t!r} s is less than half a control period ({self.period:g} s) after the "
                f"previous step (t = {last!r} s); build the Controller with the loop's period",
                field="t",
            )
        if code == UNREACHABLE:
            reach = (
                abs(np.subtract(*self.scenario.controller_arm.length)),
                sum(self.scenario.controller_arm.length),
            )
            raise GeometryError(
                f"the believed arm reaches only {reach[0]:.6g} m < |x| < {reach[1]:.6g} m", field="x"
            )
        raise AssertionError(f"unknown code {code}")  # pragma: no cover

    def __repr__(self) -> str:
        return (
            f"Controller({self.scenario.name!r}, {self.controller.kind!r}, period={self.period:g} s, "
            f"steps={self.steps})"
        )
