"""The loop's cosine and sine against exact values (mpmath at 200 bits).

The claim of :mod:`musculo.physics._trig`: every result is within 1 ulp of
the exact value (so it is the correctly rounded double or its neighbour),
on the whole range the polynomial reduces and beyond it, with NaN for
non-finite input; the vector loop over many arguments gives the bits of the
scalar function; the plain-Python code gives the bits of the compiled code.
"""

import math

import mpmath
import numpy as np
import pytest

from musculo.physics._trig import TRIG_RANGE, beyond_range, sincos, sincos_near, sincos_rows

mpmath.mp.prec = 160
RNG = np.random.default_rng(20260518)


def both(x):
    """cos and sin of every element, by the vectorised loop (:func:`sincos_rows`)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    c, s = np.empty_like(x), np.empty_like(x)
    sincos_rows(x, c, s)
    return c, s


def ulps(x: float, got: float, exact_fn) -> float:
    """|got - f(x)| in units of the last place of the exact f(x) (normal or subnormal)."""
    exact = exact_fn(mpmath.mpf(x))
    if exact == 0:
        return 0.0 if got == 0 else math.inf
    exponent = max(int(mpmath.floor(mpmath.log(abs(exact), 2))), -1022)
    return float(abs(mpmath.mpf(got) - exact) / mpmath.mpf(2) ** (exponent - 52))


def worst(xs) -> tuple[float, float]:
    c, s = both(xs)
    return (
        max(ulps(float(x), float(v), mpmath.cos) for x, v in zip(xs, c, strict=True)),
        max(ulps(float(x), float(v), mpmath.sin) for x, v in zip(xs, s, strict=True)),
    )


def test_within_one_ulp_on_a_random_sample():
    xs = np.concatenate(
        [
            RNG.uniform(-2 * math.pi, 2 * math.pi, 1000),  # the angles of a run
            RNG.uniform(-60.0, 60.0, 200),
            np.exp(RNG.uniform(math.log(1e-9), math.log(TRIG_RANGE), 300)) * RNG.choice([-1.0, 1.0], 300),
        ]
    )
    wc, ws = worst(xs)
    assert wc < 1.0 and ws < 1.0, (wc, ws)


def test_within_one_ulp_next_to_multiples_of_half_pi():
    """Where x - k pi/2 cancels most: the doubles nearest to k pi/2 across the whole range.

    All 166,886 k (500,000 arguments) were checked once the same way (at most
    0.5 ulp); the test takes every 331st k and the first ones.
    """
    top = int(TRIG_RANGE / (math.pi / 2))
    ks = sorted(set(range(1, 40)) | set(range(1, top + 1, 331)) | {top})
    xs = []
    for k in ks:
        d = float(k * (mpmath.pi / 2))
        xs += [d, math.nextafter(d, 0.0), math.nextafter(d, math.inf)]
    xs = np.array(xs)
    assert np.all(np.abs(xs) <= TRIG_RANGE)
    wc, ws = worst(np.concatenate([xs, -xs]))
    assert wc < 1.0 and ws < 1.0, (wc, ws)


def test_edges_of_the_range_and_beyond():
    edge = [TRIG_RANGE, math.nextafter(TRIG_RANGE, math.inf), 3e5, 1e10, 1e22, 1e300, 1.7976931348623157e308]
    xs = np.array(edge + [-v for v in edge])
    wc, ws = worst(xs)
    assert wc < 1.0 and ws < 1.0, (wc, ws)
    assert not beyond_range(TRIG_RANGE) and beyond_range(math.nextafter(TRIG_RANGE, math.inf))


def test_tiny_zero_and_non_finite():
    tiny = np.array([5e-324, 1e-310, 2.2250738585072014e-308, 1e-200, 1e-20, 1.4901161193847656e-08])
    c, s = both(np.concatenate([tiny, -tiny]))
    np.testing.assert_array_equal(s, np.concatenate([tiny, -tiny]))  # sin x = x below 2^-26
    np.testing.assert_array_equal(c[[0, 1, 2, 3, 4, 6, 7, 8, 9, 10]], 1.0)
    assert c[5] == c[11] == 1.0 - 2.0**-53  # cos 2^-26 = 1 - 2^-53 - 2^-107 / 24 ...
    c, s = both(np.array([0.0, -0.0]))
    assert list(c) == [1.0, 1.0] and list(s) == [0.0, 0.0]
    assert math.copysign(1.0, s[0]) == 1.0 and math.copysign(1.0, s[1]) == -1.0
    c, s = both(np.array([math.inf, -math.inf, math.nan]))
    assert np.isnan(c).all() and np.isnan(s).all()
    assert not beyond_range(math.inf) and not beyond_range(math.nan)


def test_vector_loop_and_plain_python_give_the_scalar_bits():
    xs = np.concatenate(
        [
            RNG.uniform(-10.0, 10.0, 1000),
            RNG.uniform(-TRIG_RANGE, TRIG_RANGE, 200),
            [1e6, -3e7, math.inf, math.nan, -0.0, TRIG_RANGE],
        ]
    )
    c, s = both(xs)
    scalar = np.array([sincos(float(x)) for x in xs])
    np.testing.assert_array_equal(scalar[:, 0], c)
    np.testing.assert_array_equal(scalar[:, 1], s)
    # the uncompiled code (NUMBA_DISABLE_JIT=1) is this Python function
    for i in range(0, 1200, 3):
        assert sincos_near.py_func(float(xs[i])) == (c[i], s[i])


@pytest.mark.parametrize("x", [0.3, 1.0, 2.0, 3.0, -2.5, 100.0])
def test_identity_cos2_plus_sin2(x):
    c, s = both(np.array([x]))
    assert abs(c[0] * c[0] + s[0] * s[0] - 1.0) <= 4e-16
