"""Counter-based Gaussian draws: the noise of a run as a pure function of (seed, sample, draw).

Runs are executed in parallel threads (a numba ``prange``), one per thread or
many per thread, on either plant; a stateful generator would make a run's
noise depend on where and in which order it ran. Here the j-th standard
normal deviate of sample k of a run of seed s is a function of (s, k, j)
alone (SPEC sec. 11):

* draws come in pairs p = j // 2: the 64-bit key of (s, k, p) is hashed by
  three rounds of the splitmix64 finaliser (Stafford's "mix13" constants,
  as in Java's SplittableRandom), one round per counter, each counter added
  to the previous round's output; two further rounds give two independent
  64-bit words;
* their top 53 bits are two uniforms, u1 in (0, 1] and u2 in [0, 1), and the
  Box-Muller transform gives the pair r cos(2 pi u2), r sin(2 pi u2),
  r = sqrt(-2 ln u1): draw 2p is the cosine, 2p + 1 the sine.

The arithmetic is on unsigned 64-bit integers, wrapping, so the compiled
code and the uncompiled one (``NUMBA_DISABLE_JIT=1``, numpy scalars) give
the same bits; numpy warns about the wrapping it is asked to do, which is
silenced for this module alone.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .._jit import jit

__all__ = ["normal", "normal_pair", "uniform_pair"]

_U = np.uint64
_GOLDEN = _U(0x9E3779B97F4A7C15)  # the splitmix64 increment, 2^64 / phi
_M1 = _U(0xBF58476D1CE4E5B9)
_M2 = _U(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = _U(30), _U(27), _U(31), _U(11)
_TWO_M53 = 1.0 / 9007199254740992.0  # 2^-53
_TWO_PI = 2.0 * math.pi

# uncompiled, numpy warns on every wrapping product: the wrapping is the point
warnings.filterwarnings(
    "ignore", message="overflow encountered in scalar", category=RuntimeWarning, module=__name__
)


@jit(inline="always")
def _mix(z):
    """The splitmix64 finaliser of the 64-bit word ``z`` (a bijection)."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@jit(inline="always")
def uniform_pair(seed, k, p):
    """Two independent uniforms (u1 in (0, 1], u2 in [0, 1)) of pair ``p`` of sample ``k`` of ``seed``.

    ``seed`` is a uint64, ``k`` and ``p`` whole numbers >= 0.
    """
    x = _mix(_U(seed) + _GOLDEN)
    x = _mix(x + _U(k) + _GOLDEN)
    x = _mix(x + _U(p) + _GOLDEN)
    a = _mix(x + _GOLDEN)
    b = _mix(a + _GOLDEN)
    return (float(a >> _S11) + 1.0) * _TWO_M53, float(b >> _S11) * _TWO_M53


@jit(inline="always")
def normal_pair(seed, k, p):
    """Standard normal draws 2p and 2p + 1 of sample ``k`` of ``seed`` (Box-Muller)."""
    u1, u2 = uniform_pair(seed, k, p)
    r = math.sqrt(-2.0 * math.log(u1))
    angle = _TWO_PI * u2
    return r * math.cos(angle), r * math.sin(angle)


@jit(inline="always")
def normal(seed, k, j):
    """Standard normal draw ``j`` of sample ``k`` of ``seed``: one of :func:`normal_pair` (k, j // 2)."""
    c, s = normal_pair(seed, k, j // 2)
    return c if j % 2 == 0 else s
