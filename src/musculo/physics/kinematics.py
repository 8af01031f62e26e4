"""Kinematics of the two-link arm: pure functions of the posture theta (SPEC sec. 1-2).

The compiled core, on the packed array of :class:`~musculo.ArmParameters`,
is :mod:`musculo.physics._kinematics`; the closed-loop kernel calls it
directly. The functions here take the dataclasses, check their input and
call the same compiled code: there is one copy of the physics.

Frames (SPEC sec. 1): world frame at the shoulder, x horizontal, y up;
theta1 from +x, theta2 relative to link 1, counter-clockwise positive.
"""

from __future__ import annotations

import math

import numpy as np

from ..config.checks import pair
from ..config.params import ArmParameters
from ..errors import ParameterError
from ._kinematics import end_point_at, end_point_rows, inverse_kinematics_at, jacobian_at

__all__ = ["end_point", "end_point_record", "inverse_kinematics", "jacobian"]


def _theta(theta, name: str = "theta") -> np.ndarray:
    return np.array(pair(name, theta))


def _trig(th):
    return math.cos(th[0]), math.sin(th[0]), math.cos(th[0] + th[1]), math.sin(th[0] + th[1])


def end_point(arm: ArmParameters, theta) -> np.ndarray:
    """End-point position x(theta) in m (eq. 1)."""
    out = np.empty(2)
    end_point_at(arm.packed(), *_trig(_theta(theta)), out)
    return out


def jacobian(arm: ArmParameters, theta) -> np.ndarray:
    """End-point Jacobian J(theta), 2x2, in m/rad (eq. 2)."""
    out = np.empty((2, 2))
    jacobian_at(arm.packed(), *_trig(_theta(theta)), out)
    return out


def inverse_kinematics(arm: ArmParameters, x, *, name: str = "x") -> np.ndarray:
    """Joint angles reaching end-point ``x`` (m), on the branch theta2 in (0, pi).

    Raises
    ------
    GeometryError
        If ``x`` lies outside the open annulus |L1 - L2| < |x| < L1 + L2: on
        its border the arm is singular, beyond it out of reach. ``name`` is
        the field reported in the message.
    """
    x1, x2 = arm.check_reach(x, name=name)
    return np.array(inverse_kinematics_at(arm.packed(), x1, x2))


def end_point_record(arm: ArmParameters, theta, dtheta) -> tuple[np.ndarray, np.ndarray]:
    """End-point positions x (m) and velocities dx (m/s) of a recorded (n, 2) trajectory."""
    th = np.ascontiguousarray(theta, dtype=np.float64)
    w = np.ascontiguousarray(dtheta, dtype=np.float64)
    if th.ndim != 2 or th.shape[1] != 2 or w.shape != th.shape:
        raise ParameterError(
            f"expected two (n, 2) arrays, got {th.shape} and {w.shape}", field="theta, dtheta"
        )
    x = np.empty_like(th)
    dx = np.empty_like(th)
    end_point_rows(arm.packed(), th, w, x, dx)
    return x, dx
