"""The chain loop's local stability against the compiled loop itself, simulated from near its equilibrium.

The arm is the three-link planar one with muscles of short fibres (steep
force-length curves, so "auto" finds a stiff feed-forward) and activations
kept in [0.05, 0.95], stepped at 0.5 ms (four RK4 steps a 2 ms sample: at
1 ms the wrist's muscles' force-velocity damping, active at 5 %, is beyond
RK4's stability, an eigenvalue 1.41 per sample that the analysis reports),
its muscles' activation dynamics smoothed (``tausmooth``)
so that the loop is differentiable at rest; with MuJoCo's default switch the
simulation lies between the two one-sided verdicts. Every verdict is checked
on a run of the compiled loop started 1e-4 rad off: its rate of decay or
growth per sample (fitted to the log of the distance to the equilibrium),
its oscillation's frequency (zero crossings), where it settles with wrong
masses.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from musculo.config.chain import ChainController, ChainEstimate, ChainScenario, ChainTask  # noqa: E402
from musculo.config.task import SimSettings  # noqa: E402
from musculo.errors import ParameterError  # noqa: E402
from musculo.mujoco.chain_model import ChainModel  # noqa: E402
from musculo.mujoco.chain_run import prepare_chain  # noqa: E402
from musculo.mujoco.chain_stability import chain_stability  # noqa: E402

from .chain_models import REACH_PLANAR3, three_link_planar_xml  # noqa: E402

TS = 0.002
OFF = 1e-4


def _stiff(folder, extra: str = "") -> ChainModel:
    xml = three_link_planar_xml().replace(
        "<muscle ", f'<muscle range="0.5 1.6" lmin="0.1" lmax="1.9" {extra}'
    )
    path = folder / "stiff.xml"
    path.write_text(xml)
    return ChainModel.load(str(path))


@pytest.fixture(scope="module")
def stiff(tmp_path_factory):
    """The three-link arm with muscles of short fibres (normalised lengths 0.5-1.6 over their range)."""
    return _stiff(tmp_path_factory.mktemp("switch"))


@pytest.fixture(scope="module")
def smooth(tmp_path_factory):
    """The same with activation dynamics smooth at rest (activation and deactivation blended)."""
    return _stiff(tmp_path_factory.mktemp("smooth"), 'tausmooth="0.2" ')


def _scenario(
    chain,
    *,
    kp,
    kv,
    ki,
    delay,
    duration,
    mass_scale=1.0,
    kind="proposed",
    feedback="task",
    substeps=4,
    off=OFF,
):
    zd = np.array([REACH_PLANAR3[j] for j in chain.joints])
    return ChainScenario(
        task=ChainTask(duration=duration, theta0=tuple(zd + off), theta_d=tuple(zd)),
        controller=ChainController(
            kind=kind,
            kp=(kp,),
            kv=(kv,),
            ki=(ki,),
            delay=delay,
            feedback=feedback,
            activation_range=(0.05, 0.95),  # no muscle at a bound: the loop is smooth there
        ),
        estimate=ChainEstimate(mass_scale=mass_scale),
        sim=SimSettings(control_period=TS, substeps=substeps),
    )


def _run(chain, scenario):
    return prepare_chain(chain, scenario, say=False).run()


def _crossings(signal) -> np.ndarray:
    """The (interpolated) samples where ``signal`` changes sign."""
    s = np.asarray(signal)
    k = np.nonzero(np.sign(s[1:]) != np.sign(s[:-1]))[0]
    return k + s[k] / (s[k] - s[k + 1])


def _fitted_factor(dev, window: int) -> float:
    """exp of the slope of log RMS(|dev|) over sliding windows of ``window`` samples (one period)."""
    e = np.linalg.norm(dev, axis=1)
    starts = np.arange(0, len(e) - window, max(1, window // 4))
    rms = [math.sqrt(np.mean(e[i : i + window] ** 2)) for i in starts]
    return math.exp(np.polyfit(starts, np.log(rms), 1)[0])


@pytest.mark.parametrize(
    "feedback, kp, kv, duration, delay",
    [("task", 200.0, 10.0, 5.0, 0.02), ("joint", 20.0, 1.0, 2.0, 0.02), ("task", 200.0, 10.0, 5.0, 0.0)],
)
def test_a_stable_loop_decays_at_the_rate_its_spectral_radius_says(smooth, feedback, kp, kv, duration, delay):
    stiff = smooth
    scenario = _scenario(stiff, kp=kp, kv=kv, ki=0.0, delay=delay, duration=duration, feedback=feedback)
    st = chain_stability(stiff, scenario)
    assert st.found and st.stable and st.radius < 0.999, st.summary()
    assert st.drift < 1e-12
    # MuJoCo's state (2 nv + na = 16) and D delayed outputs, each of the rank of the feedback's map:
    # the planar end point moves in 2 directions, the joints in 3
    assert st.dimension == 16 + st.delay_samples * (2 if feedback == "task" else 3)
    np.testing.assert_allclose(st.z_eq, st.design.zd, atol=1e-9)  # exact masses: at the target
    run = _run(stiff, scenario)
    assert not run.diverged
    dev = run.z - st.z_eq
    tail = dev[int(0.6 * len(dev)) :]  # the dominant mode, weakly excited, is alone there
    assert 1e-10 < np.linalg.norm(tail[-1]) / np.linalg.norm(dev[0]) < 1e-4  # decayed; above rounding
    fitted = _fitted_factor(tail, 50)
    assert math.log(fitted) == pytest.approx(math.log(st.radius), rel=0.04), (fitted, st.radius)


def _growth(chain, st, run):
    """The simulated run's frequency (Hz) and factor per sample, over its second half.

    Both from the joints' speeds (differences per sample): the slow real modes (|lambda|
    near 1, not oscillating) drop out of them.
    """
    dev = run.z - st.z_eq
    speed = np.diff(dev[len(dev) // 2 :], axis=0)
    joint = chain.joints.index(st.modes[0].joints[0])
    cross = _crossings(speed[:, joint])
    period = 2 * np.mean(np.diff(cross))  # samples
    return 1 / (period * TS), _fitted_factor(speed, int(round(period))), np.abs(dev).max()


def test_an_unstable_loop_grows_at_its_rate_and_oscillates_at_its_frequency(smooth):
    scenario = _scenario(smooth, kp=600.0, kv=20.0, ki=0.0, delay=0.04, duration=1.6)
    st = chain_stability(smooth, scenario)
    assert st.found and not st.stable and st.radius > 1.003, st.summary()
    assert not st.switching and not st.sides
    mode = st.modes[0]
    assert mode.factor == pytest.approx(st.radius) and mode.frequency_hz > 1.0
    frequency, factor, largest = _growth(smooth, st, _run(smooth, scenario))
    assert largest < 0.02  # still small: the linear regime
    assert frequency == pytest.approx(mode.frequency_hz, rel=0.01)
    assert math.log(factor) == pytest.approx(math.log(st.radius), rel=0.05), (factor, st.radius)


def test_with_muscles_switching_at_rest_the_run_lies_between_the_one_sided_verdicts(stiff):
    """MuJoCo's default activation dynamics: fast activation, slow deactivation, a kink at rest."""
    scenario = _scenario(stiff, kp=600.0, kv=20.0, ki=0.0, delay=0.04, duration=1.6)
    st = chain_stability(stiff, scenario)
    assert len(st.switching) == stiff.m and set(st.sides) == {"activating", "deactivating"}
    fast, slow = st.sides["activating"], st.sides["deactivating"]
    assert fast.frequency_hz > st.modes[0].frequency_hz > slow.frequency_hz
    assert fast.factor < st.radius < slow.factor
    frequency, factor, _ = _growth(stiff, st, _run(stiff, scenario))
    assert slow.frequency_hz < frequency < fast.frequency_hz
    assert fast.factor < factor < slow.factor
    assert "switch at rest" in st.summary()


def test_the_explicit_step_s_instability_is_found_and_grows_as_said(smooth):
    """At 1 ms RK4 steps the wrist's force-velocity damping is too stiff: 1.41 per sample, not oscillating."""
    scenario = _scenario(
        smooth, kp=0.0, kv=0.0, ki=0.0, delay=0.0, duration=0.1, kind="feedforward", substeps=2, off=1e-12
    )
    st = chain_stability(smooth, scenario)
    mode = st.modes[0]
    assert mode.factor > 1.3 and mode.frequency_hz == 0.0 and mode.joints[0] == "wrist"
    run = _run(smooth, scenario)
    e = np.abs(run.z[:, smooth.joints.index("wrist")] - st.z_eq[-1])
    assert 1e-11 < e[-1] < 1e-6  # grown from 1e-12, still linear
    assert e[-1] / e[-6] == pytest.approx(mode.factor**5, rel=0.02)


def test_with_wrong_masses_the_loop_settles_where_the_equilibrium_is(smooth):
    """20 % heavy estimates: the integral makes up the difference; the run ends at (z*, alpha*).

    The planar arm is redundant for its end point (3 joints, 2 directions): the torque balance
    pins the posture along the third.
    """
    stiff = smooth
    scenario = _scenario(stiff, kp=200.0, kv=10.0, ki=2000.0, delay=0.02, duration=10.0, mass_scale=1.2)
    st = chain_stability(stiff, scenario)
    assert st.found and st.stable, st.summary()
    assert np.linalg.norm(st.x_eq - st.design.xd) < 1e-9  # the integral holds the end point at the target
    assert np.abs(st.z_eq - st.design.zd).max() > 1e-3  # ... in another posture than the designed one
    assert np.linalg.norm(st.integral_eq) > 0
    run = _run(stiff, scenario)
    assert not run.diverged
    np.testing.assert_allclose(run.z[-1], st.z_eq, atol=1e-5)
    np.testing.assert_allclose(run.tension[-1], st.tension_eq, atol=1e-3 * np.abs(st.tension_eq).max())


def test_arnoldi_finds_the_largest_eigenvalues_dense_finds(stiff):
    for delay, ki in ((0.04, 0.0), (0.006, 500.0)):
        scenario = _scenario(stiff, kp=400.0, kv=20.0, ki=ki, delay=delay, duration=1.0, mass_scale=1.1)
        dense = chain_stability(stiff, scenario, method="dense")
        sparse = chain_stability(stiff, scenario, method="arnoldi")
        assert dense.method == "dense" and sparse.method == "arnoldi"
        assert dense.dimension == sparse.dimension and len(dense.eigenvalues) == dense.dimension
        k = 6
        np.testing.assert_allclose(np.abs(sparse.eigenvalues[:k]), np.abs(dense.eigenvalues[:k]), rtol=1e-9)
        assert sparse.radius == pytest.approx(dense.radius, rel=1e-10)


def test_the_feedforward_alone_is_analysed_without_a_delay_line(smooth):
    """No measurement: the state is MuJoCo's alone; with heavy estimates it rests where the run ends."""
    from musculo.mujoco.chain_field import chain_field

    scenario = _scenario(
        smooth, kp=0.0, kv=0.0, ki=0.0, delay=0.0, duration=10.0, mass_scale=1.05, kind="feedforward"
    )
    st = chain_stability(smooth, scenario)
    model = prepare_chain(smooth, scenario, say=False).model
    assert st.feedback == "none" and st.dimension == 2 * model.nv + model.na
    assert st.found and st.stable and np.abs(st.z_eq - st.design.zd).max() > 1e-2
    np.testing.assert_allclose(st.z_eq, chain_field(smooth, scenario).z_rest, atol=1e-8)
    run = _run(smooth, scenario)
    np.testing.assert_allclose(run.z[-1], st.z_eq, atol=1e-5)


def test_bad_arguments_are_refused_naming_them_and_no_equilibrium_is_said(smooth, tmp_path):
    scenario = _scenario(smooth, kp=200.0, kv=10.0, ki=0.0, delay=0.02, duration=1.0)
    with pytest.raises(ParameterError, match=r"^modes: expected a whole number from 1 to 50"):
        chain_stability(smooth, scenario, modes=0)
    with pytest.raises(ParameterError, match=r"^method: expected \"auto\", \"dense\" or \"arnoldi\""):
        chain_stability(smooth, scenario, method="qr")
    # 20 % heavy estimates and activations kept in [0.05, 0.95]: the feed-forward alone rests nowhere near
    heavy = _scenario(
        smooth, kp=0.0, kv=0.0, ki=0.0, delay=0.0, duration=1.0, mass_scale=1.2, kind="feedforward"
    )
    st = chain_stability(smooth, heavy)
    assert not st.found and not st.stable and st.radius is None and st.eigenvalues.size == 0
    assert "no equilibrium" in st.reason and "no equilibrium" in st.summary()
    assert json.loads((st.save(tmp_path) / "stability.json").read_text())["found"] is False


def test_the_verdict_is_saved_as_json_and_drawn(stiff, tmp_path):
    scenario = _scenario(stiff, kp=700.0, kv=20.0, ki=0.0, delay=0.04, duration=1.0)
    st = chain_stability(stiff, scenario)
    assert st.save(tmp_path / "s") == tmp_path / "s"
    saved = json.loads((tmp_path / "s" / "stability.json").read_text())
    assert saved["spectral_radius"] == pytest.approx(st.radius) and saved["stable"] is False
    assert saved["modes"][0]["frequency_hz"] == pytest.approx(st.modes[0].frequency_hz)
    assert "NOT stable" in st.summary() and st.modes[0].joints[0] in st.summary()
    fig = st.plot(tmp_path / "s.png")
    assert (tmp_path / "s.png").stat().st_size > 0 and len(fig.axes) == 2


def test_musculo_stability_on_a_chain_model_prints_the_verdict_and_writes_it(smooth, tmp_path, capsys):
    from musculo.cli import main

    scenario = tmp_path / "reach.toml"
    scenario.write_text(
        "[task]\nduration = 1.0\n[task.theta_d]\nshoulder = 0.4\nelbow = 0.9\nwrist = -0.3\n"
        '[controller]\nkind = "proposed"\nkp = 600.0\nkv = 20.0\nki = 0.0\ndelay = 0.04\n'
        "activation_range = [0.05, 0.95]\n[sim]\ncontrol_period = 0.002\nsubsteps = 4\n"
    )
    out = tmp_path / "out"
    args = ["stability", str(scenario), "--plant", "mujoco", "--model", smooth.path, "-o", str(out)]
    assert main([*args, "--plot"]) == 0
    said = capsys.readouterr().out
    saved = json.loads((out / "stability.json").read_text())
    assert (
        saved["stable"] is False
        and "NOT stable: spectral radius" in said
        and (out / "stability.png").exists()
    )
    expected = chain_stability(smooth, ChainScenario.load(str(scenario)))
    assert saved["spectral_radius"] == pytest.approx(expected.radius, rel=1e-9)
    assert main([*args, "--delay-margin"]) != 0
    assert "--delay-margin: for planar arms; not for a chain" in capsys.readouterr().err
