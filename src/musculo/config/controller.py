"""A controller as data: its kind, gains, delay and output limit (SPEC sec. 5).

What the controller computes is in :mod:`musculo.control.feedforward`; this record
only holds and checks its settings.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParameterError
from .checks import choices, force, pair, scalar, show, whole_periods
from .hill_params import ACTIVATIONS

__all__ = ["AUTO", "KINDS", "SATURATIONS", "ControllerConfig", "default_saturation"]

#: Controller kinds: the proposed one, feed-forward alone, delayed feedback alone.
KINDS = ("proposed", "feedforward", "feedback")
#: Output-limit policies: scale by v (eq. 10, 18), clip element-wise, none.
SATURATIONS = ("scale", "clip", "none")
_DEFAULT_SATURATION = {"proposed": "scale", "feedforward": "clip", "feedback": "scale"}


def default_saturation(kind: str) -> str:
    """The output-limit policy a controller of ``kind`` takes when none is given (the paper's choice)."""
    return _DEFAULT_SATURATION[kind]


@dataclass(frozen=True)
class ControllerConfig:
    """Gains and limits of one controller.

    Attributes
    ----------
    kind : str
        ``"proposed"`` (feed-forward + delayed PID + v), ``"feedforward"``
        (u_f alone) or ``"feedback"`` (delayed PID alone: no internal force,
        no gravity compensation; the paper's unstable baseline).
    gamma : float
        Internal-force magnitude, k_e = gamma [1, ..., 1] (eq. 14), in N, at
        most :data:`~musculo.config.checks.MAX_FORCE_N`. Ignored (taken as 0)
        by ``"feedback"``.
    kp, kv, ki : (float, float)
        Diagonals of K_p (N/m), K_v (N s/m), K_i (N/(m s)) (eq. 16).
        Ignored by ``"feedforward"``.
    delay : float
        Measurement delay T of the camera, in s (a whole number of control
        periods).
    alpha_max : float or None
        Maximum muscle tension in N, at most
        :data:`~musculo.config.checks.MAX_FORCE_N`; ``None`` means no limit.
    saturation : str or None
        How ``alpha_max`` is enforced: ``"scale"`` (alpha = v alpha_bar,
        eq. 10, 18), ``"clip"`` (element-wise) or ``"none"``. ``None`` picks
        the paper's choice for the kind: scale for the proposed controller,
        clip for feed-forward.
    internal_force : tuple of float, "auto" or None
        The internal force k_e of eq. 14 (N, one number per muscle), in
        place of gamma [1, ..., 1]; or ``"auto"``: the k_e of norm
        gamma sqrt(m) in the null space of W(theta_d), with every u_f
        tension positive, that maximises the smallest eigenvalue of the
        feed-forward's joint stiffness at theta_d
        (:func:`musculo.control.internal_force.auto_internal_force`). ``None`` (the
        default): the paper's gamma [1, ..., 1]. Each number at most
        :data:`~musculo.config.checks.MAX_FORCE_N` in magnitude; refused on a
        ``"feedback"`` controller, which has no feed-forward to add it to.
    activation : str or None
        With Hill-type muscles (``[muscles.hill]``, SPEC sec. 4b), how the
        desired tensions become muscle commands: ``"inverse"`` (through the
        force-length-velocity curves at the current length and velocity) or
        ``"proportional"`` (alpha / F0). ``None``: ``"inverse"``; setting it
        without Hill muscles is an error.
    camera_period : float or None
        Time between two camera frames Tc, in s (SPEC sec. 11): a whole
        number of control periods; the controller acts on the newest frame
        taken at or before t - T and holds it until the next. ``None``: one
        frame per control period (sec. 6).
    camera_noise : float
        Standard deviation of the Gaussian noise on each frame's end point,
        in m (independent in x and y; 0: none). A noisy camera's velocity is
        the difference of its successive frames over Tc, unless
        ``camera_velocity_noise`` is given.
    camera_velocity_noise : float or None
        Standard deviation of the Gaussian noise on each frame's end-point
        velocity, in m/s, for a camera that measures the velocity itself (its
        noise then independent of the position's). ``None``: the velocity
        is the exact one for a noiseless camera, the frames' difference for
        a noisy one.
    """

    kind: str = "proposed"
    gamma: float = 125.0
    kp: tuple[float, float] = (1.7, 1.7)
    kv: tuple[float, float] = (0.8, 0.8)
    ki: tuple[float, float] = (4.0, 4.0)
    delay: float = 0.3
    alpha_max: float | None = None
    saturation: str | None = None
    activation: str | None = None
    internal_force: tuple[float, ...] | str | None = None
    camera_period: float | None = None
    camera_noise: float = 0.0
    camera_velocity_noise: float | None = None

    def __post_init__(self):
        set_ = object.__setattr__
        if self.kind not in KINDS:
            raise ParameterError(f"must be {choices(KINDS)}, got {show(self.kind)}", field="controller.kind")
        set_(self, "gamma", force("controller.gamma", self.gamma, nonnegative=True))
        for key in ("kp", "kv", "ki"):
            set_(self, key, pair(f"controller.{key}", getattr(self, key), nonnegative=True))
        set_(self, "delay", scalar("controller.delay", self.delay, nonnegative=True))
        if self.alpha_max is not None:
            set_(self, "alpha_max", force("controller.alpha_max", self.alpha_max, positive=True))
        sat = self.saturation if self.saturation is not None else _DEFAULT_SATURATION[self.kind]
        if sat not in SATURATIONS:
            raise ParameterError(
                f"must be {choices(SATURATIONS)}, got {show(self.saturation)}", field="controller.saturation"
            )
        set_(self, "saturation", sat)
        if self.internal_force is not None:
            if self.kind == "feedback":
                raise ParameterError(
                    "the feedback controller has no feed-forward to add an internal force to: remove it "
                    "(or use the proposed or feedforward controller)",
                    field="controller.internal_force",
                )
            set_(self, "internal_force", _internal_force(self.internal_force))
        if self.activation is not None and self.activation not in ACTIVATIONS:
            raise ParameterError(
                f"must be {choices(ACTIVATIONS)}, got {show(self.activation)}", field="controller.activation"
            )
        if self.camera_period is not None:
            set_(self, "camera_period", scalar("controller.camera_period", self.camera_period, positive=True))
        set_(self, "camera_noise", scalar("controller.camera_noise", self.camera_noise, nonnegative=True))
        if self.camera_velocity_noise is not None:
            set_(
                self,
                "camera_velocity_noise",
                scalar("controller.camera_velocity_noise", self.camera_velocity_noise, nonnegative=True),
            )

    @property
    def uses_feedback(self) -> bool:
        return self.kind != "feedforward"

    @property
    def uses_feedforward(self) -> bool:
        return self.kind != "feedback"

    @property
    def noisy_camera(self) -> bool:
        """True when the camera's frames carry noise (SPEC sec. 11)."""
        return self.camera_noise > 0.0 or bool(self.camera_velocity_noise)

    @property
    def velocity_from_frames(self) -> bool:
        """True when the camera's velocity is the difference of its noisy frames (SPEC sec. 11)."""
        return self.camera_noise > 0.0 and self.camera_velocity_noise is None

    def frame_samples(self, period: float) -> int:
        """The camera period Tc in control periods of ``period`` s (1 without ``camera_period``)."""
        if self.camera_period is None:
            return 1
        return whole_periods("controller.camera_period", self.camera_period, period, allow_zero=False)

    def delay_samples(self, period: float) -> int:
        """The delay T as a whole number of control periods of ``period`` s (SPEC sec. 6)."""
        return whole_periods("controller.delay", self.delay, period, allow_zero=True)


#: ``internal_force = "auto"``: chosen for the stiffest feed-forward field at theta_d.
AUTO = "auto"


def _internal_force(value):
    """``"auto"``, or k_e as a tuple of at least 3 finite numbers (N)."""
    if isinstance(value, str):
        if value != AUTO:
            raise ParameterError(
                f"expected {AUTO!r} or one number per muscle (N), got {value!r}",
                field="controller.internal_force",
            )
        return value
    if not isinstance(value, (list, tuple)) or len(value) < 3:
        raise ParameterError(
            f"expected {AUTO!r} or one number per muscle (N), got {show(value)}",
            field="controller.internal_force",
        )
    return tuple(force(f"controller.internal_force[{i}]", v) for i, v in enumerate(value))
