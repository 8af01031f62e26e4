"""The compiled length normalisation of the Hill muscles divides exactly.

:func:`musculo.physics._hill.quotient` is n / d uncompiled; compiled, it is
Markstein's fused multiply-add correction of n * (1 / d), which must give the
correctly rounded quotient bit for bit, so that the Hill tensions keep
MuJoCo's arithmetic.
"""

import numba
import numpy as np

from musculo.physics._hill import quotient


@numba.njit
def _compiled(n, d, inv, out):
    for i in range(n.shape[0]):
        out[i] = quotient(n[i], d[i], inv[i])


def _check(n, d):
    out = np.empty_like(n)
    _compiled(n, d, 1.0 / d, out)
    exact = n / d
    bad = np.flatnonzero(out != exact)
    assert bad.size == 0, f"{bad.size} of {n.size} differ, first n={n[bad[0]]!r} d={d[bad[0]]!r}"


def test_equals_the_division_on_random_operands():
    rng = np.random.default_rng(7)
    size = 2_000_000
    n = rng.normal(0.0, 1.0, size) * np.exp(rng.uniform(-30.0, 30.0, size))
    d = np.exp(rng.uniform(-30.0, 30.0, size))
    _check(n, d)


def test_equals_the_division_at_awkward_divisors():
    """Divisors whose significand is all ones, or one ulp either side of a power of two."""
    rng = np.random.default_rng(8)
    size = 500_000
    powers = np.exp2(rng.integers(-40, 40, size).astype(float))
    d = np.concatenate([np.nextafter(powers, 0.0), np.nextafter(powers, np.inf), powers * 1.5, powers * 3.0])
    n = rng.normal(0.0, 1.0, d.size) * np.exp(rng.uniform(-10.0, 10.0, d.size))
    _check(n, d)


def test_equals_the_division_on_muscle_lengths():
    """The operands the kernel meets: len - lo over L0 for lengths over and beyond the range."""
    rng = np.random.default_rng(9)
    lo, hi = 0.05, 0.35
    L0 = (hi - lo) / (1.05 - 0.75)
    length = rng.uniform(-1.0, 3.0, 1_000_000)
    _check(length - lo, np.full(length.size, L0))


def test_uncompiled_it_is_the_division():
    assert quotient(1.0, 3.0, 0.0) == 1.0 / 3.0
