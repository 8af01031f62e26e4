"""Set-ups that cannot mean anything are refused, or warned about loudly, once per run and cheaply."""

import dataclasses
import os
import warnings

import numpy as np
import pytest
from scipy.optimize import linprog

import musculo
from musculo import MuscleGeometry, SetupWarning
from musculo.control.feedforward import holding_tension, positive_internal_force
from musculo.physics.dynamics import gravity_torque
from musculo.physics.kinematics import inverse_kinematics
from musculo.physics.muscles import moment_arms
from musculo.sim.batch import prepare_runs
from musculo.sim.prepare import prepare, resolve
from musculo.sim.record import check_run_size, run_bytes

PAPER = MuscleGeometry.paper().muscles
SHORT = {"task.duration": 0.5}


def with_muscles(indices):
    base = musculo.load_scenario("swing-up").with_overrides(SHORT)
    return dataclasses.replace(base, muscles=MuscleGeometry(tuple(PAPER[i] for i in indices)))


def at_target(scenario):
    th = inverse_kinematics(scenario.arm, scenario.task.xd)
    return moment_arms(scenario.arm, scenario.muscles, th), gravity_torque(scenario.arm, th)


def test_three_same_side_muscles_cannot_hold_an_internal_force():
    """Two shoulder muscles and one elbow flexor: u_f has a negative tension (the issue's -15.9 N)."""
    sc = with_muscles((0, 1, 2))
    with pytest.raises(musculo.GeometryError) as info:
        musculo.simulate(sc)
    err = info.value
    assert err.field == "muscles"
    assert "'elbow_flexor'" in err.problem and "-15.9" in err.problem
    assert "cannot hold an internal force at all" in err.problem
    assert not positive_internal_force(at_target(sc)[0])


def test_too_small_gamma_is_refused_saying_how_large_it_must_be():
    base = musculo.load_scenario("swing-up").with_overrides(SHORT)
    with pytest.raises(musculo.ParameterError) as info:
        musculo.simulate(base.with_overrides({"controller.gamma": 5.0}))
    err = info.value
    assert err.field == "controller.gamma"
    assert "'shoulder_extensor'" in err.problem and "a gamma above" in err.problem
    # the gamma it names is the threshold: just above it every u_f tension is positive
    need = float(err.problem.split("a gamma above ")[1].split(" N")[0])
    musculo.simulate(base.with_overrides({"controller.gamma": need * 1.01}))
    with pytest.raises(musculo.ParameterError):
        musculo.simulate(base.with_overrides({"controller.gamma": need * 0.99}))
    # feedback alone has no u_f to check
    musculo.simulate(base.with_overrides({"controller.gamma": 0.0}, "feedback"), "feedback")


def test_the_paper_arrangement_holds_an_internal_force():
    W, _ = at_target(musculo.load_scenario("swing-up"))
    assert positive_internal_force(W)
    # a null-space vector of all-positive entries, found independently by least squares
    _, _, vt = np.linalg.svd(W)
    null = vt[2:].T
    k = null @ np.linalg.lstsq(null, np.ones(6), rcond=None)[0]
    assert np.all(k > 0) and np.allclose(W @ k, 0.0, atol=1e-12)


@pytest.mark.parametrize("name", ["swing-up", "swing-down"])
def test_holding_tension_is_the_linear_programme(name):
    """The zonogon formula equals min max alpha over alpha >= 0, W alpha = g (scipy's LP)."""
    sc = musculo.load_scenario(name)
    for W, g in (at_target(sc), at_target(with_muscles((0, 1, 2, 3)))):
        n = W.shape[1]
        lp = linprog(
            np.r_[np.zeros(n), 1.0],
            A_ub=np.hstack([np.eye(n), -np.ones((n, 1))]),
            b_ub=np.zeros(n),
            A_eq=np.hstack([W, np.zeros((2, 1))]),
            b_eq=g,
            bounds=[(0, None)] * (n + 1),
        )
        assert lp.status == 0
        assert holding_tension(W, g) == pytest.approx(lp.fun, rel=1e-7)
    assert holding_tension(W, np.zeros(2)) == 0.0


def test_alpha_max_below_the_holding_tension_warns_and_still_runs():
    base = musculo.load_scenario("swing-up").with_overrides(SHORT)
    W, g = at_target(base)
    need = holding_tension(W, g)
    assert 20.0 < need < 130.0  # the paper's limit is well above it
    with pytest.warns(SetupWarning) as record:
        result = musculo.simulate(base.with_overrides({"controller.alpha_max": 5.0}))
    assert len(result.t) == 501
    (warning,) = record
    assert warning.message.field == "controller.alpha_max"
    assert "5 N" in str(warning.message) and f"{need:.4g} N" in str(warning.message)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SetupWarning)
        musculo.simulate(base.with_overrides({"controller.alpha_max": need * 1.01}))
        musculo.simulate(musculo.load_scenario("swing-up-limit").with_overrides(SHORT))


def test_a_delay_as_long_as_the_run_is_refused():
    base = musculo.load_scenario("swing-up")
    for delay in (10.0, 20.0):
        with pytest.raises(musculo.ParameterError, match=r"^controller\.delay: .* as long as the run"):
            musculo.simulate(base.with_overrides({"controller.delay": delay}))
    # a file may hold controllers its run does not use: only the run's is checked
    short = base.with_overrides({"task.duration": 0.2, "controller.delay": 0.1})
    assert len(musculo.simulate(short, "proposed").t) == 201
    with pytest.raises(musculo.ParameterError, match="controller.delay"):
        musculo.simulate(short, "feedback")  # its delay is still 0.3 s
    musculo.simulate(short, "feedforward")  # no feedback, no delay that matters


def test_a_run_too_large_is_refused_before_it_allocates():
    sc = musculo.load_scenario("swing-up").with_overrides({"task.duration": 1e7})
    with pytest.raises(musculo.ParameterError) as info:
        prepare(*resolve(sc, "proposed"))
    assert info.value.field == "task.duration"
    assert "GiB" in info.value.problem and "MUSCULO_MAX_RUN_BYTES" in info.value.problem
    need = float(info.value.problem.split("need ")[1].split(" GiB")[0])
    assert need == pytest.approx(run_bytes(10**10 + 1, 6, 300) / 2**30, rel=1e-2)
    # the delay line counts too
    with pytest.raises(musculo.ParameterError, match="controller.delay"):
        check_run_size(1000, 6, 10**9)
    assert check_run_size(10001, 6, 300) == run_bytes(10001, 6, 300) < 3e6
    # a sweep refuses it before anything runs, naming the run
    with pytest.raises(musculo.ScenarioError, match=r"overrides\[1\]\.task\.duration"):
        prepare_runs("swing-up", [{}, {"task.duration": 1e7}])


@pytest.mark.parametrize("text", ["abc", "-4.66e-09", "-5", "0", "1.5", "nan", "inf"])
def test_a_memory_limit_that_is_no_number_of_bytes_is_refused_when_a_run_is_sized(monkeypatch, text):
    import subprocess
    import sys
    from pathlib import Path

    if text == "abc":  # a fresh process imports every command: no module may read the limit at import
        src = Path(__file__).resolve().parents[2] / "src"
        env = {**os.environ, "PYTHONPATH": str(src), "MUSCULO_MAX_RUN_BYTES": text}
        command = [sys.executable, "-m", "musculo", "--help"]
        done = subprocess.run(command, env=env, capture_output=True, text=True)
        assert done.returncode == 0 and "usage" in done.stdout and done.stderr == ""
    monkeypatch.setenv("MUSCULO_MAX_RUN_BYTES", text)
    sc = musculo.load_scenario("swing-up").with_overrides({"task.duration": 0.5})
    with pytest.raises(musculo.MusculoError) as info:
        prepare(*resolve(sc, "proposed"))
    assert info.value.field == "MUSCULO_MAX_RUN_BYTES" and "positive whole number of bytes" in str(info.value)


def test_a_memory_limit_given_in_bytes_is_the_limit(monkeypatch):
    sc = musculo.load_scenario("swing-up").with_overrides({"task.duration": 0.5})
    need = run_bytes(501, 6, 300)
    monkeypatch.setenv("MUSCULO_MAX_RUN_BYTES", f"{need}")
    prepare(*resolve(sc, "proposed"))
    monkeypatch.setenv("MUSCULO_MAX_RUN_BYTES", f"{need - 1:.0f}.0")
    with pytest.raises(musculo.ParameterError, match="task.duration"):
        prepare(*resolve(sc, "proposed"))
