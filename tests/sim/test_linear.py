"""The loop's maps (musculo.sim.loop_maps) are the kernel's: from its start they are the run, bit for bit."""

import numpy as np
import pytest

import musculo
from musculo.sim.loop_maps import BuiltinLoop
from musculo.sim.prepare import prepare, resolve


def _loop(name, kind="proposed", **over):
    sc = musculo.load_scenario(name).with_overrides({"task.duration": 0.6, "controller.delay": 0.05, **over})
    sc, c = resolve(sc, kind)
    return sc, c, BuiltinLoop(prepare(sc, c))


@pytest.mark.parametrize(
    "name, kind, over",
    [
        ("swing-up", "proposed", {}),
        ("swing-up-limit", "proposed", {"sim.substeps": 2}),
        ("swing-down", "proposed", {"estimate.length": [0.32, 0.23]}),
        ("swing-up-limit", "feedforward", {}),
        ("swing-down", "proposed", {"muscles.hill": {}}),
        ("swing-down", "proposed", {"muscles.hill": {}, "controller.activation": "proportional"}),
    ],
)
def test_iterating_the_maps_from_the_kernels_start_is_the_run(name, kind, over):
    """History of D + 1 samples at rest at x0 (what the camera shows before t = T), z = 0: simulate() exactly.

    This pins the maps' indices to the kernel's: the controller at sample k
    sees sample k - D and z_k, the integral then adds sample k - D's error,
    and one period of the plant follows, substeps and Hill activations included.
    """
    sc, c, loop = _loop(name, kind, **over)
    run = loop.run
    rest = loop.rest_state(run.settings["theta0"], np.zeros(loop.n_input))
    if loop.is_hill:  # the kernel's first sample sets each activation to its command
        u, _, _ = loop.control(rest, np.zeros(2), rest)
        rest = loop.rest_state(run.settings["theta0"], u[0])
    history = np.tile(rest, (loop.delay_samples + 1, 1))
    states, _ = loop.iterate(history, np.zeros(2), run.rows)
    result = musculo.simulate(sc, c)
    np.testing.assert_array_equal(states[:, :2], result.theta)
    np.testing.assert_array_equal(states[:, 2:4], result.dtheta)
    if loop.is_hill:
        np.testing.assert_array_equal(states[:, 4:], result.act)


def test_control_output_is_the_recorded_output():
    """The control map at the kernel's states gives the tensions the run recorded (same law, same view)."""
    sc, c, loop = _loop("swing-up-limit")
    result = musculo.simulate(sc, c)
    D = loop.delay_samples
    k = np.arange(D, D + 200)
    states = np.hstack([result.theta, result.dtheta])
    # the integral the kernel held at each sample: the left sum of the delayed errors
    err = result.x - np.asarray(sc.task.xd)
    z = np.vstack([np.zeros(2), np.cumsum(np.vstack([np.repeat(err[:1], D, axis=0), err[:-D]]), axis=0)[:-1]])
    z *= loop.period
    out, _, info = loop.control(states[k - D], z[k], states[k])
    np.testing.assert_allclose(out, result.alpha[k], rtol=0, atol=1e-10)
    np.testing.assert_allclose(info[:, 0], result.v[k], rtol=0, atol=1e-12)


def test_iterate_checks_the_history_shape():
    _, _, loop = _loop("swing-up")
    with pytest.raises(musculo.ParameterError, match="^history: must be"):
        loop.iterate(np.zeros((3, 4)), np.zeros(2), 10)
