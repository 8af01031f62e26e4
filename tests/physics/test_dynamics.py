"""Dynamics against independent references: energy, Lagrange's equations, convergence order."""

import dataclasses
import math

import numpy as np
import pytest

import musculo
from musculo import ArmParameters, MuscleGeometry
from musculo.physics._dynamics import rk4_step
from musculo.physics.dynamics import (
    coriolis,
    energy,
    forward_dynamics,
    gravity_torque,
    inertia_matrix,
)

ARM = ArmParameters()
MUSCLES = MuscleGeometry.paper()
RNG = np.random.default_rng(7)
STATES = [(RNG.uniform(-3, 3, 2), RNG.uniform(-4, 4, 2)) for _ in range(20)]


def kinetic_energy_from_links(arm, theta, dtheta):
    """Kinetic energy summed link by link from centre-of-mass velocities (no H)."""
    (l1, _), (m1, m2), (lg1, lg2), (i1, i2) = arm.length, arm.mass, arm.com, arm.inertia
    w1, w2 = dtheta
    a1, a12 = theta[0], theta.sum()
    v1 = lg1 * w1 * np.array([-math.sin(a1), math.cos(a1)])
    v2 = l1 * w1 * np.array([-math.sin(a1), math.cos(a1)]) + lg2 * (w1 + w2) * np.array(
        [-math.sin(a12), math.cos(a12)]
    )
    return 0.5 * (m1 * v1 @ v1 + i1 * w1**2 + m2 * v2 @ v2 + i2 * (w1 + w2) ** 2)


@pytest.mark.parametrize("theta, dtheta", STATES)
def test_inertia_matrix_gives_the_kinetic_energy_of_the_links(theta, dtheta):
    H = inertia_matrix(ARM, theta)
    np.testing.assert_allclose(H, H.T)
    assert np.all(np.linalg.eigvalsh(H) > 0)
    assert 0.5 * dtheta @ H @ dtheta == pytest.approx(
        kinetic_energy_from_links(ARM, theta, dtheta), rel=1e-12
    )


@pytest.mark.parametrize("theta, dtheta", STATES[:10])
def test_coriolis_follows_from_lagrange(theta, dtheta):
    """c = (dH/dt) w - 1/2 d/dtheta (w^T H w), derivatives by central differences."""
    h = 1e-6
    dH = sum(
        (inertia_matrix(ARM, theta + h * e) - inertia_matrix(ARM, theta - h * e)) / (2 * h) * (dtheta @ e)
        for e in np.eye(2)
    )
    grad = np.array(
        [
            (
                dtheta @ inertia_matrix(ARM, theta + h * e) @ dtheta
                - dtheta @ inertia_matrix(ARM, theta - h * e) @ dtheta
            )
            / (2 * h)
            for e in np.eye(2)
        ]
    )
    expected = dH @ dtheta - 0.5 * grad
    np.testing.assert_allclose(coriolis(ARM, theta, dtheta), expected, atol=1e-7)


@pytest.mark.parametrize("theta, _", STATES)
def test_gravity_torque_is_gradient_of_potential(theta, _):
    h = 1e-6
    zero = np.zeros(2)
    grad = [
        (energy(ARM, theta + h * e, zero) - energy(ARM, theta - h * e, zero)) / (2 * h) for e in np.eye(2)
    ]
    np.testing.assert_allclose(gravity_torque(ARM, theta), grad, atol=1e-8)


def test_forward_dynamics_solves_the_equation_of_motion():
    theta, dtheta = np.array([0.4, 1.2]), np.array([0.5, -1.0])
    alpha = np.array([10.0, 20.0, 5.0, 40.0, 0.0, 15.0])
    acc = forward_dynamics(ARM, MUSCLES, theta, dtheta, alpha)
    lhs = inertia_matrix(ARM, theta) @ acc + coriolis(ARM, theta, dtheta) + np.array(ARM.viscosity) * dtheta
    lhs += gravity_torque(ARM, theta)
    np.testing.assert_allclose(lhs, musculo.physics.moment_arms(ARM, MUSCLES, theta) @ alpha, atol=1e-10)


def integrate(arm, state, alpha, dt, steps):
    state = np.array(state, dtype=float)
    q, W = np.empty(6), np.empty((2, 6))
    packed, sites = arm.packed(), MUSCLES.packed()
    out = [state.copy()]
    for _ in range(steps):
        rk4_step(packed, sites, alpha, state, dt, q, W)
        out.append(state.copy())
    return np.array(out)


def energy_drift(arm, dt, duration=2.0):
    traj = integrate(arm, [0.3, 0.9, 2.0, -3.0], np.zeros(6), dt, round(duration / dt))
    e = np.array([energy(arm, s[:2], s[2:]) for s in traj])
    return np.max(np.abs(e - e[0])) / np.max(np.abs(e)), traj


def test_energy_is_conserved_without_viscosity_and_gravity():
    """B = 0, g = 0, alpha = 0: relative energy drift < 1e-8 over 2 s at 1 ms."""
    drift, traj = energy_drift(dataclasses.replace(ARM, viscosity=(0.0, 0.0), gravity=0.0), 1e-3)
    assert drift < 1e-8
    assert np.ptp(traj[:, 0]) > 1.0  # the arm really moved


def test_energy_drift_under_gravity_is_fourth_order():
    """With gravity the free arm whirls at up to ~47 rad/s; the drift of the
    conserved energy then shrinks ~16 times per halving of dt (RK4), to
    about 2e-8 at 0.5 ms."""
    arm = dataclasses.replace(ARM, viscosity=(0.0, 0.0), gravity=9.81)
    d1, _ = energy_drift(arm, 1e-3)
    d2, _ = energy_drift(arm, 5e-4)
    assert 10.0 < d1 / d2 < 20.0
    assert d2 < 1e-7


def test_energy_only_decreases_with_viscosity():
    arm = dataclasses.replace(ARM, gravity=9.81)
    traj = integrate(arm, [0.3, 0.9, 2.0, -3.0], np.zeros(6), 1e-3, 2000)
    e = np.array([energy(arm, s[:2], s[2:]) for s in traj])
    assert np.all(np.diff(e) < 1e-12)
    assert e[-1] < e[0] - 0.5  # and it really dissipated (J)


def test_rk4_is_fourth_order_with_the_control_held():
    """Halving the substep shrinks the end-point error about 16 times.

    The feed-forward controller holds a constant alpha, so the closed loop is a
    smooth ODE; control period 10 ms, 1 s, reference with 64 substeps.
    """
    base = musculo.load_scenario("swing-up").with_overrides(
        {"sim.control_period": 0.01, "task.duration": 1.0}, controller="feedforward"
    )

    def run(n):
        return musculo.simulate(base.with_overrides({"sim.substeps": n}, "feedforward"), "feedforward").x

    ref = run(64)
    errors = [np.max(np.abs(run(n) - ref)) for n in (1, 2, 4)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert errors[0] > 1e-8  # well above round-off, so the ratio means something
    for r in ratios:
        assert 13.0 < r < 19.0, (errors, ratios)
