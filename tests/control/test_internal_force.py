"""The internal force's "auto": a refusal names a gamma that works."""

import math

import numpy as np
import pytest

from musculo.control.internal_force import auto_internal_force
from musculo.errors import GeometryError, ParameterError


def test_the_gamma_a_refusal_names_is_enough_at_its_own_margin():
    """The margin every tension keeps grows with gamma: the named gamma accounts for it.

    Random six-muscle moment arms and gravity torques where gamma = 1 N is too
    small; the refusal names the least gamma, and 'auto' at exactly that gamma
    finds an internal force (rho / sqrt(n) alone failed again by a hair).
    """
    rng = np.random.default_rng(0)
    named = 0
    for _ in range(40):
        W = rng.normal(size=(2, 6)) * 0.03
        g = rng.normal(size=2) * 3.0
        terms = (5.0 * np.eye(2), np.zeros((6, 2, 2)))
        try:
            auto_internal_force(W, g, 1.0, terms)
            continue
        except GeometryError:
            continue  # no positive internal force at any gamma: nothing to name
        except ParameterError as exc:
            text = str(exc)
        if "controller.gamma >= " not in text:
            continue
        least = float(text.split("controller.gamma >= ")[1].split(" N")[0])
        chosen = auto_internal_force(W, g, least, terms)
        assert chosen.how == "auto" and np.isfinite(chosen.k_e).all()
        named += 1
        below = least * (1.0 - 1e-2)  # and a gamma clearly under the named one is still refused
        with pytest.raises(ParameterError, match="controller.gamma >="):
            auto_internal_force(W, g, below, terms)
    assert named >= 20


def test_the_named_gamma_passes_the_refusals_own_test_after_rounding():
    """The least norm grows with gamma's margin: the gamma named is the rounded fixed point, checked.

    A least norm of sqrt(n) (90 + gamma / 10) has its fixed point at gamma = 100; a least-norm
    point that is not found (None) names no gamma rather than the last one tried.
    """
    from musculo.control.internal_force import _least_gamma

    n = 6
    tried = []

    def least_point(gamma):
        tried.append(gamma)
        return np.full(n, 90.0 + 0.1 * gamma)  # norm sqrt(n) (90 + gamma / 10)

    named = _least_gamma(n, 60.0 * math.sqrt(n), least_point)
    steps = list(tried)
    assert named is not None and 100.0 <= named <= 100.1
    assert np.linalg.norm(least_point(named)) <= named * math.sqrt(n) * (1 + 1e-9)
    assert f"{named:g}" == f"{named:.4g}"  # four digits, as the message gives it
    # raised every time it fell short, and the last value tried is the one named
    assert steps[-1] == named and all(b > a for a, b in zip(steps, steps[1:], strict=False))
    assert _least_gamma(n, 60.0 * math.sqrt(n), lambda gamma: None) is None
