"""Kinematics and muscle geometry against independent references.

References: central finite differences, the paper's closed-form eq. (4) with
the row-5 erratum, and algebraic identities of the pseudo-inverse.
"""

import math

import numpy as np
import pytest

import musculo
from musculo import ArmParameters, GeometryError, Muscle, MuscleGeometry, ParameterError
from musculo.physics import (
    end_point,
    force_to_tension,
    inverse_kinematics,
    jacobian,
    moment_arm_pinv,
    moment_arms,
    muscle_lengths,
    null_space_projector,
    site_positions,
)

ARM = ArmParameters()
MUSCLES = MuscleGeometry.paper()
RNG = np.random.default_rng(20261212)
POSTURES = [np.array([RNG.uniform(-math.pi, math.pi), RNG.uniform(0.05, math.pi - 0.05)]) for _ in range(50)]


def eq4_lengths(theta, L1=0.315, a=0.12, b=0.02, d=0.02, h=0.05, u=0.05, s=0.01):
    """The paper's eq. (4) typed in by hand, with muscle 5's erratum (+L1 C1)."""
    c1, s1 = math.cos(theta[0]), math.sin(theta[0])
    c2, s2 = math.cos(theta[1]), math.sin(theta[1])
    c12, s12 = math.cos(theta.sum()), math.sin(theta.sum())
    return np.array(
        [
            math.hypot(h + a * c1 - s * s1, d - a * s1 - s * c1),
            math.hypot(h - a * c1 - s * s1, d - a * s1 + s * c1),
            math.hypot(h + a * c2 - s * s2, d - a * s2 - s * c2),
            math.hypot(h - a * c2 - s * s2, d - a * s2 + s * c2),
            math.hypot(u + L1 * c1 + u * c12 - b * s12, b - L1 * s1 - u * s12 - b * c12),
            math.hypot(u - L1 * c1 + u * c12 + b * s12, b - L1 * s1 + u * s12 - b * c12),
        ]
    )


@pytest.mark.parametrize("theta", POSTURES[:20])
def test_muscle_lengths_match_paper_eq4_with_erratum(theta):
    np.testing.assert_allclose(muscle_lengths(ARM, MUSCLES, theta), eq4_lengths(theta), atol=1e-14)


def test_printed_row5_differs_from_a_site_on_link2():
    """The erratum matters: the printed sign (-L1 C1) gives another length."""
    theta = np.array([0.7, 1.1])
    c1, s1 = math.cos(0.7), math.sin(0.7)
    c12, s12 = math.cos(1.8), math.sin(1.8)
    printed = math.hypot(
        0.05 - 0.315 * c1 + 0.05 * c12 - 0.02 * s12, 0.02 - 0.315 * s1 - 0.05 * s12 - 0.02 * c12
    )
    assert abs(muscle_lengths(ARM, MUSCLES, theta)[4] - printed) > 1e-2


def central_difference(f, theta, h=1e-6):
    cols = []
    for i in range(2):
        e = np.zeros(2)
        e[i] = h
        cols.append((f(theta + e) - f(theta - e)) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("theta", POSTURES)
def test_moment_arms_equal_minus_finite_difference_of_lengths(theta):
    dq = central_difference(lambda th: muscle_lengths(ARM, MUSCLES, th), theta)  # (6, 2)
    W = moment_arms(ARM, MUSCLES, theta)
    assert np.max(np.abs(W + dq.T)) < 1e-8


def test_moment_arms_of_an_arbitrary_site_arrangement():
    """Geometry is data: three muscles at made-up sites obey the same identity."""
    muscles = MuscleGeometry(
        (
            Muscle("a", "world", (0.03, -0.04), "link2", (0.05, 0.02)),
            Muscle("b", "link1", (0.1, 0.03), "link2", (0.08, -0.015)),
            Muscle("c", "world", (-0.02, 0.05), "link1", (0.2, 0.01)),
        )
    )
    for theta in POSTURES[:10]:
        dq = central_difference(lambda th: muscle_lengths(ARM, muscles, th), theta)
        assert np.max(np.abs(moment_arms(ARM, muscles, theta) + dq.T)) < 1e-8


@pytest.mark.parametrize("theta", POSTURES[:20])
def test_jacobian_is_derivative_of_end_point(theta):
    J = central_difference(lambda th: end_point(ARM, th), theta)
    np.testing.assert_allclose(jacobian(ARM, theta), J, atol=1e-8)


@pytest.mark.parametrize("theta", POSTURES[:20])
def test_pseudo_inverse_identities(theta):
    W = moment_arms(ARM, MUSCLES, theta)
    P = null_space_projector(ARM, MUSCLES, theta)
    Wp = moment_arm_pinv(ARM, MUSCLES, theta)
    np.testing.assert_allclose(W @ P, 0.0, atol=1e-12)
    np.testing.assert_allclose(W @ Wp, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(Wp, np.linalg.pinv(W), atol=1e-9)
    Jhat = force_to_tension(ARM, MUSCLES, theta)
    np.testing.assert_allclose(W @ Jhat, jacobian(ARM, theta).T, atol=1e-12)


def test_forward_of_inverse_kinematics_over_the_workspace():
    inner, outer = ARM.reach
    count = 0
    for r in np.linspace(inner + 1e-3, outer - 1e-3, 25):
        for phi in np.linspace(-math.pi, math.pi, 37):
            x = r * np.array([math.cos(phi), math.sin(phi)])
            theta = inverse_kinematics(ARM, x)
            assert 0 < theta[1] < math.pi
            np.testing.assert_allclose(end_point(ARM, theta), x, atol=1e-12)
            count += 1
    assert count == 25 * 37


@pytest.mark.parametrize("x", [(0.6, 0.0), (0.0, -0.549), (0.05, 0.0), (0.0, 0.0), (0.549, 0.0)])
def test_unreachable_or_singular_target_raises(x):
    with pytest.raises(GeometryError, match=r"target|reaches only"):
        inverse_kinematics(ARM, x, name="target")


@pytest.mark.parametrize("bad", [(0.1,), (0.1, float("nan")), "xy", (0.1, 0.2, 0.3)])
def test_bad_target_names_field(bad):
    with pytest.raises(ParameterError, match="task.xd"):
        inverse_kinematics(ARM, bad, name="task.xd")


@pytest.mark.parametrize("bad", [(0.1,), (np.nan, 0.2), [[0.1, 0.2]]])
def test_bad_posture_names_theta(bad):
    with pytest.raises(ParameterError, match="theta"):
        moment_arms(ARM, MUSCLES, bad)


def test_singular_moment_arms_are_reported():
    """Two muscles spanning the same joint in the same line cannot produce both torques."""
    muscles = MuscleGeometry(
        (
            Muscle("a", "world", (0.0, 0.05), "link1", (0.1, 0.0)),
            Muscle("b", "world", (0.0, -0.05), "link1", (0.1, 0.0)),
            Muscle("c", "world", (0.0, 0.08), "link1", (0.2, 0.0)),
        )
    )
    with pytest.raises(GeometryError, match="singular"):
        moment_arm_pinv(ARM, muscles, (0.3, 0.4))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(mass=(1.0, -1.0)), "arm.mass"),
        (dict(length=(0.3,)), "arm.length"),
        (dict(inertia=(0.01, float("inf"))), "arm.inertia"),
        (dict(viscosity=(-0.1, 1.0)), "arm.viscosity"),
        (dict(gravity="down"), "arm.gravity"),
    ],
)
def test_arm_parameters_validate(kwargs, field):
    with pytest.raises(ParameterError, match=field):
        ArmParameters(**kwargs)


def test_muscle_validation():
    with pytest.raises(ParameterError, match="origin_body"):
        Muscle("m", "link3", (0, 0), "link1", (0.1, 0))
    with pytest.raises(ParameterError, match="same body"):
        Muscle("m", "link1", (0, 0), "link1", (0.1, 0))
    with pytest.raises(ParameterError, match="at least 3"):
        MuscleGeometry(MuscleGeometry.paper().muscles[:2])


def test_quoted_numbers_are_refused_everywhere():
    """A quoted number is a typo in a file or a bug in a caller, never a value."""
    with pytest.raises(ParameterError, match="controller.gamma"):
        musculo.ControllerConfig(gamma="125")
    with pytest.raises(ParameterError, match="origin"):
        Muscle("m", "world", ("0.1", 0.0), "link1", (0.1, 0.0))
    with pytest.raises(ParameterError, match="muscles.a"):
        MuscleGeometry.paper(a="0.12")
    with pytest.raises(ParameterError, match="arm.length"):
        ArmParameters(length=(0.3, "0.2"))


def test_site_positions_span_the_muscles_and_stay_on_their_bodies():
    theta = np.array(POSTURES[:10])
    sites = site_positions(ARM, MUSCLES, theta)  # (10, 6, 4)
    for k, th in enumerate(theta):
        lengths = np.hypot(*(sites[k, :, :2] - sites[k, :, 2:]).T)
        np.testing.assert_allclose(lengths, muscle_lengths(ARM, MUSCLES, th), atol=1e-14)
        elbow = ARM.length[0] * np.array([math.cos(th[0]), math.sin(th[0])])
        tip = end_point(ARM, th)
        # muscle 3 inserts on link 2 at (a3, s3): its distance to elbow and tip is fixed
        ins = sites[k, 2, 2:]
        assert np.hypot(*(ins - elbow)) == pytest.approx(math.hypot(0.12, 0.01), abs=1e-14)
        assert np.hypot(*(ins - tip)) == pytest.approx(math.hypot(0.234 - 0.12, 0.01), abs=1e-14)
    np.testing.assert_allclose(sites[:, 0, :2], np.broadcast_to((-0.05, 0.02), (10, 2)))  # world site
    np.testing.assert_allclose(site_positions(ARM, MUSCLES, theta[3]), sites[3])
    with pytest.raises(ParameterError, match="theta"):
        site_positions(ARM, MUSCLES, np.zeros((3, 3)))
