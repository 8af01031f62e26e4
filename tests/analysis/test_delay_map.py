"""The delay map's spectrum: closed-form cases, and every fast method against the dense eigenvalues."""

import math

import numpy as np
import pytest

from musculo.analysis.delay_map import DENSE_LIMIT, DelayMap
from musculo.analysis.stability import _analyse
from musculo.sim.prepare import resolve

#: Dense eigenproblems of the delay maps: on one BLAS thread (tests/conftest.py, one_blas_thread).
pytestmark = pytest.mark.usefixtures("one_blas_thread")


def scalar(a: float) -> DelayMap:
    """x_{k+1} = x_k - a x_{k-D}: the delayed integrator."""
    return DelayMap(np.array([[1.0]]), np.array([[-a]]), np.zeros((1, 0)), np.zeros((0, 1)), 1.0)


def critical(D: int) -> float:
    """x_{k+1} = x_k - a x_{k-D} is stable iff 0 < a < 2 sin(pi / (2 (2 D + 1)))."""
    return 2.0 * math.sin(math.pi / (2 * (2 * D + 1)))


@pytest.mark.parametrize("D", [0, 1, 2, 5, 10, 30, 100])
def test_delayed_integrator_boundary(D):
    a = critical(D)
    for factor, unstable in ((0.999, False), (1.001, True)):
        m = scalar(factor * a)
        dense = int(np.sum(np.abs(m.eigenvalues(D)) > 1.0))
        assert (dense > 0) is unstable
        assert m.count_outside(D) == (dense, True)
        assert m.unstable_counts(D)[D] == dense
        assert (m.dominant(D).unstable > 0) is unstable
    # on the boundary a root sits on the unit circle, at e^{i pi / (2 D + 1)}
    lam = np.exp(1j * math.pi / (2 * D + 1))
    assert abs(lam ** (D + 1) - lam**D + a) < 1e-12


def test_a_loop_gain_above_one_at_every_frequency_adds_a_root_per_sample():
    """a > 2: |l| = a / (2 sin(w / 2)) > 1 on the whole circle, no crossing, and every root of
    lambda^{D+1} - lambda^D + a lies outside: D + 1 of them."""
    m = scalar(2.5)
    assert m.crossings() == ()
    counts = m.unstable_counts(12)
    for D in range(13):
        assert counts[D] == D + 1 == int(np.sum(np.abs(m.eigenvalues(D)) > 1.0)) == m.count_outside(D)[0]


def test_delayed_integrator_margin_over_every_delay():
    """The count at every delay at once: stable exactly while a < 2 sin(pi / (2 (2 D + 1)))."""
    a = 0.01
    counts = scalar(a).unstable_counts(400)
    expected = np.array([0 if a < critical(D) else 1 for D in range(401)])
    np.testing.assert_array_equal(counts == 0, expected == 0)
    assert counts[0] == 0 and counts[-1] > 0


@pytest.fixture(scope="module")
def arm_maps():
    """The linear maps of the paper's swing-up and swing-down (proposed controller), and one with v active."""
    out = {}
    for name in ("swing-up", "swing-down", "swing-up-limit"):
        a = _analyse(*resolve(name, "proposed"))
        out[name] = a.maps[""]
    return out


def test_characteristic_matrix_is_singular_at_the_eigenvalues(arm_maps):
    m = arm_maps["swing-down"]
    for D in (0, 3, 12):
        ev = m.eigenvalues(D)
        assert len(ev) == m.size(D)
        for lam in ev[:10]:
            s = np.linalg.svd(m.characteristic(lam, D), compute_uv=False)
            assert s[-1] < 1e-9 * s[0]


@pytest.mark.parametrize("name", ["swing-up", "swing-down", "swing-up-limit"])
def test_fast_methods_against_dense_for_small_delays(arm_maps, name):
    """D = 0 ... 30 (dense), 45 and 60 (Arnoldi and Newton: N > DENSE_LIMIT): radius and counts."""
    m = arm_maps[name]
    counts = m.unstable_counts(60)
    for D in [*range(0, 31), 45, 60]:
        ev = m.eigenvalues(D)
        rho = abs(ev[0])
        outside = int(np.sum(np.abs(ev) > 1.0))
        assert counts[D] == outside
        assert m.count_outside(D) == (outside, True)
        # counts on circles between the dominant moduli
        mods = np.unique(np.round(np.abs(ev[:8]), 9))[::-1]
        for hi, lo in zip(mods[:-1], mods[1:], strict=True):
            r = 0.5 * (hi + lo)
            assert m.count_outside(D, r)[0] == int(np.sum(np.abs(ev) > r))
        if m.size(D) > DENSE_LIMIT:
            for guesses in (None, ev[:8] * (1 + 1e-6)):
                sp = m.dominant(D, guesses=guesses)
                assert sp.method in ("arnoldi", "newton") and sp.certified
                assert sp.radius == pytest.approx(rho, rel=1e-12, abs=0)
                np.testing.assert_allclose(np.abs(sp.eigenvalues[:4]), np.abs(ev[:4]), rtol=1e-10)
                assert sp.bound >= rho


def test_every_delay_count_against_the_direct_count(arm_maps):
    """The crossing frequencies give the count at every delay: checked across the swing-down's margin."""
    m = arm_maps["swing-down"]
    counts = m.unstable_counts(900)
    margin = int(np.nonzero(counts)[0][0]) - 1
    assert 500 < margin < 700
    for D in (300, margin - 1, margin, margin + 1, margin + 2, 800, 900):
        assert m.count_outside(D) == (counts[D], True), D
    for D in (margin, margin + 1):
        assert (m.dominant(D).radius < 1.0) == (D <= margin)


def test_an_uncertified_spectrum_is_solved_densely_only_while_the_matrix_is_small(monkeypatch):
    """x_{k+1} = -0.95 x_k + 0.01 x_{k-D}: its dominant eigenvalues lie near -1, far from Arnoldi's shift,
    so the certificate fails. At D = 400 the dense solve decides; at D = 4000 (N = 4001) the map is not
    made dense (a matrix growing as N^2): refused, and the verdict names the delay."""
    from musculo.analysis import delay_map
    from musculo.analysis.stability.margin import spectra
    from musculo.errors import ParameterError

    m = DelayMap(np.array([[-0.95]]), np.array([[0.01]]), np.zeros((1, 0)), np.zeros((0, 1)), 1.0)
    small = m.dominant(400)
    assert small.method == "dense" and small.radius == pytest.approx(abs(m.eigenvalues(400)[0]), rel=1e-12)
    assert m.size(4000) > delay_map.DENSE_FALLBACK_LIMIT

    def no_dense(self, D, k):
        raise AssertionError(f"dense solve of {self.size(D)} numbers")

    monkeypatch.setattr(DelayMap, "_dense_spectrum", no_dense)
    with pytest.raises(delay_map.SpectrumError, match="4,001 numbers"):
        m.dominant(4000)
    with pytest.raises(ParameterError) as info:
        spectra({"": m}, 4000, 1e-3)
    assert info.value.field == "controller.delay" and info.value.problem.startswith("4 s: ")
