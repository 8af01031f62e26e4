"""Hill-type muscles (SPEC sec. 4b): MuJoCo's curves and dynamics, RK4 order, bad input."""

import numpy as np
import pytest

import musculo
from musculo.config.hill_params import HillMuscles
from musculo.physics._hill import HI, LO, R0, R1, VMAX
from musculo.physics.hill import (
    activation_rate,
    default_length_range,
    hill_parameters,
    muscle_command,
    muscle_curves,
)

mujoco = pytest.importorskip("mujoco")


def _params(**kw):
    sc = musculo.load_scenario("swing-up")
    return hill_parameters(HillMuscles(**kw), sc.arm, sc.muscles)


@pytest.mark.parametrize(
    "kw", [{}, {"force": [100.0, 200.0, 300.0, 400.0, 500.0, 600.0], "lmin": 0.3, "lmax": 1.9, "fvmax": 1.6}]
)
def test_tension_and_activation_rate_equal_mujoco_on_every_branch(kw):
    p = _params(**kw)
    rng = np.random.default_rng(1)
    m = p.shape[0]
    n = 4000
    L0 = (p[:, HI] - p[:, LO]) / (p[:, R1] - p[:, R0])
    # normalised lengths below lmin, on the four FL quadrants, beyond the FP knee and lmax;
    # velocities over all four FV branches
    Ln = rng.uniform(0.2, 2.2, (n, m))
    Vn = rng.uniform(-1.6, 1.0, (n, m))
    length = p[:, LO] + (Ln - p[:, R0]) * L0
    vel = Vn * L0 * p[:, VMAX]
    ctrl = rng.uniform(-0.2, 1.2, (n, m))
    act = rng.uniform(-0.1, 1.1, (n, m))
    worst = 0.0
    branches = set()
    for i in range(n):
        active, passive = muscle_curves(p, length[i], vel[i])
        rate = activation_rate(p, ctrl[i], act[i])
        for j in range(m):
            prm = np.array([p[j, 3], p[j, 4], p[j, 0], 200.0, *p[j, 5:10]])
            lr = p[j, 1:3].copy()
            gain = mujoco.mju_muscleGain(length[i, j], vel[i, j], lr, 0.0, prm)
            bias = mujoco.mju_muscleBias(length[i, j], lr, 0.0, prm)
            dyn = mujoco.mju_muscleDynamics(ctrl[i, j], act[i, j], np.array([p[j, 10], p[j, 11], 0.0]))
            tension = active[j] * act[i, j] + passive[j]
            worst = max(worst, abs(tension + (gain * act[i, j] + bias)), abs(rate[j] - dyn))
            lmin, lmax = p[j, 5], p[j, 6]
            y = p[j, 9] - 1
            knots = [lmin, 0.5 * (lmin + 1), 1, 0.5 * (1 + lmax), lmax]
            branches.add(("L", int(np.searchsorted(knots, Ln[i, j]))))
            branches.add(("V", int(np.searchsorted([-1, 0, y], Vn[i, j]))))
            branches.add(("act", ctrl[i, j] > act[i, j]))
    assert worst < 1e-12
    assert len([b for b in branches if b[0] == "L"]) == 6
    assert len([b for b in branches if b[0] == "V"]) == 4
    assert len([b for b in branches if b[0] == "act"]) == 2


def test_default_length_range_is_the_grid_extremes():
    sc = musculo.load_scenario("swing-up")
    lr = default_length_range(sc.arm, sc.muscles)
    th = np.linspace(0, np.pi, 181)
    lengths = np.array(
        [musculo.physics.muscle_lengths(sc.arm, sc.muscles, (a, b)) for a in th[::20] for b in th]
    )
    assert np.all(lengths.min(axis=0) >= lr[:, 0] - 1e-15)
    assert np.all(lengths.max(axis=0) <= lr[:, 1] + 1e-15)
    assert np.all(lr[:, 0] < lr[:, 1])


def test_inverse_command_reproduces_a_feasible_tension():
    p = _params()
    rng = np.random.default_rng(3)
    length = p[:, LO] + 0.6 * (p[:, HI] - p[:, LO])
    vel = rng.uniform(-0.05, 0.05, p.shape[0])
    active, passive = muscle_curves(p, length, vel)
    desired = passive + rng.uniform(0.1, 0.9, p.shape[0]) * active
    u = muscle_command(p, desired, length, vel, "inverse")
    np.testing.assert_allclose(active * u + passive, desired, rtol=0, atol=1e-9)
    assert np.all(muscle_command(p, passive - 1.0, length, vel) == 0.0)
    assert np.all(muscle_command(p, passive + active + 1.0, length, vel) == 1.0)
    np.testing.assert_array_equal(muscle_command(p, desired, length, vel, "proportional"), desired / 500.0)
