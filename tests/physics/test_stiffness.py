"""Second derivatives of the muscle lengths and the gravity torque against central differences."""

import numpy as np
import pytest

import musculo
from musculo.physics import gravity_stiffness, gravity_torque, moment_arms, muscle_length_hessians

POSTURES = [(0.7, 1.3), (-1.6, 0.4), (2.4, 2.9), (0.0, 1.5708)]
H = 1e-6


@pytest.fixture(scope="module")
def plant():
    sc = musculo.load_scenario("swing-up")
    return sc.arm, sc.muscles


@pytest.mark.parametrize("theta", POSTURES)
def test_length_hessians_are_the_derivative_of_the_moment_arms(plant, theta):
    arm, muscles = plant
    th = np.array(theta)
    hess = muscle_length_hessians(arm, muscles, th)
    for col in range(2):
        e = np.zeros(2)
        e[col] = H
        dW = (moment_arms(arm, muscles, th + e) - moment_arms(arm, muscles, th - e)) / (2 * H)
        # W = -(dq/dtheta)^T, so dW[k, j]/dtheta_l = -d2q_j/dtheta_k dtheta_l
        np.testing.assert_allclose(-dW.T, hess[:, :, col], atol=1e-8, rtol=0)
    np.testing.assert_array_equal(hess, np.swapaxes(hess, 1, 2))


@pytest.mark.parametrize("theta", POSTURES)
def test_gravity_stiffness_is_the_derivative_of_the_gravity_torque(plant, theta):
    arm, _ = plant
    th = np.array(theta)
    K = gravity_stiffness(arm, th, mass=(1.7, 0.9), com=(0.16, 0.12))
    for col in range(2):
        e = np.zeros(2)
        e[col] = H
        dg = (
            gravity_torque(arm, th + e, mass=(1.7, 0.9), com=(0.16, 0.12))
            - gravity_torque(arm, th - e, mass=(1.7, 0.9), com=(0.16, 0.12))
        ) / (2 * H)
        np.testing.assert_allclose(dg, K[:, col], atol=1e-8, rtol=0)


def test_energy_uses_the_potential_whose_gradient_is_gravity(plant):
    arm, _ = plant
    th = np.array([0.4, 0.9])
    for col in range(2):
        e = np.zeros(2)
        e[col] = H
        dV = (musculo.physics.energy(arm, th + e, (0, 0)) - musculo.physics.energy(arm, th - e, (0, 0))) / (
            2 * H
        )
        assert dV == pytest.approx(gravity_torque(arm, th)[col], abs=1e-8)
