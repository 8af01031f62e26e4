"""Cosine and sine in plain arithmetic, so that a loop over many runs compiles to vector code.

The compiled loop needs cos and sin of the joint angles four times per RK4
stage. A call to the C library's ``sin`` cannot be vectorised, so
:func:`sincos` computes both from one range reduction and two polynomials,
with no branch and no table; every operation is an IEEE addition or
multiplication, so the uncompiled code (``NUMBA_DISABLE_JIT=1``) computes the
same bits, and a loop over runs computes, lane by lane, what one run does.

* Range reduction (Cody-Waite): k = round(x 2/pi) and
  r = x - k pi/2 with pi/2 in four parts, the first three of 33 bits so that
  k P_i is exact for |k| < 2^20, the differences carried exactly
  (two-sum) as r = hi + lo, in as few dependent steps as that allows (the
  loop's RK4 stages wait on every sine). Valid for |x| <= :data:`TRIG_RANGE`; beyond it
  (a run far diverged) :func:`sincos` calls the C library, which reduces any
  finite argument correctly. Non-finite x gives NaN.
* Kernels on [-pi/4, pi/4]: the minimax polynomials of fdlibm
  (``__kernel_sin``, ``__kernel_cos`` as in FreeBSD's msun, with the tail
  ``lo``), then the quadrant k mod 4 picks and signs them.

The error is below 1 ulp of the exact value (so the result is the correctly
rounded one or its neighbour); tests/physics/test_trig.py checks that
against mpmath on a large sample, at the arguments nearest to multiples of
pi/2 and at the edges.

The kernels' coefficients are those of fdlibm:
Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
Developed at SunPro, a Sun Microsystems, Inc. business.
Permission to use, copy, modify, and distribute this software is freely
granted, provided that this notice is preserved.
"""

from __future__ import annotations

import math

from .._jit import jit

__all__ = ["TRIG_RANGE", "angles", "beyond_range", "posture_trig", "sincos", "sincos_near", "sincos_rows"]

#: Largest |x| (rad) :func:`sincos_near` reduces: 2^18, so |k| <= 166,886 < 2^20.
TRIG_RANGE = 262144.0

_TWO_OVER_PI = float.fromhex("0x1.45f306dc9c883p-1")
# pi/2 = P1 + P2 + P3 + P4 (+ 7e-49); P1..P3 have 33 significant bits
_P1 = float.fromhex("0x1.921fb54400000p+0")
_P2 = float.fromhex("0x1.0b4611a600000p-34")
_P3 = float.fromhex("0x1.3198a2e000000p-69")
_P4 = float.fromhex("0x1.b839a252049c1p-104")
# 1.5 2^52: adding and subtracting it rounds to the nearest whole number (|v| < 2^51)
_ROUND = 6755399441055744.0

_S1 = float.fromhex("-0x1.5555555555549p-3")
_S2 = float.fromhex("0x1.111111110f8a6p-7")
_S3 = float.fromhex("-0x1.a01a019c161d5p-13")
_S4 = float.fromhex("0x1.71de357b1fe7dp-19")
_S5 = float.fromhex("-0x1.ae5e68a2b9cebp-26")
_S6 = float.fromhex("0x1.5d93a5acfd57cp-33")
_C1 = float.fromhex("0x1.555555555554cp-5")
_C2 = float.fromhex("-0x1.6c16c16c15177p-10")
_C3 = float.fromhex("0x1.a01a019cb1590p-16")
_C4 = float.fromhex("-0x1.27e4f809c52adp-22")
_C5 = float.fromhex("0x1.1ee9ebdb4b1c4p-29")
_C6 = float.fromhex("-0x1.8fae9be8838d4p-37")


@jit(inline="always")
def _two_sum(a, b):
    """a + b = s + e exactly (Knuth's two-sum; no condition on the magnitudes)."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


@jit(inline="always")
def sincos_near(x):
    """(cos x, sin x) for |x| <= :data:`TRIG_RANGE`; NaN for non-finite x.

    For finite |x| beyond the range the numbers are meaningless (but no
    operation traps): a loop over runs computes this for every lane and
    replaces those lanes afterwards (:func:`beyond_range`); :func:`sincos`
    does both for one argument.
    """
    k = (x * _TWO_OVER_PI + _ROUND) - _ROUND
    # r = x - k pi/2 = (x - k P1) - c with c = k (P2 + P3 + P4) = c_hi + c_lo: x - k P1 is
    # exact (Sterbenz), k P2 and k P3 are exact and P2 > P3 (fast two-sum); the
    # difference is carried exactly, the last part's rounding is far below an ulp of r.
    # (c is computed beside x - k P1, so hi comes after four operations.)
    a = k * _P2
    b = k * _P3
    c_hi = a + b
    c_lo = ((a - c_hi) + b) + k * _P4
    hi, e = _two_sum(x - k * _P1, -c_hi)
    lo = e - c_lo
    # the kernels on [-pi/4, pi/4] (fdlibm __kernel_sin with tail, __kernel_cos)
    z = hi * hi
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * hi
    sin_r = hi - ((z * (0.5 * lo - v * r) - lo) - v * _S1)
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    cos_r = w + (((1.0 - w) - hz) + (z * r - hi * lo))
    # the quadrant k mod 4 as q = k - 4 round(k / 4) in {-2, -1, 0, 1, 2} (-2 and 2 alike),
    # in floating point so that a NaN stays a NaN, compiled or not
    q = k - 4.0 * ((0.25 * k + _ROUND) - _ROUND)
    odd = abs(q) == 1.0
    half = abs(q) == 2.0
    sn = cos_r if odd else sin_r
    cs = sin_r if odd else cos_r
    sn = -sn if half | (q == -1.0) else sn
    cs = -cs if half | (q == 1.0) else cs
    # sin(-0) = -0 (the two-sums above round -0 + 0 to +0)
    sn = sn if x != 0.0 else x
    return cs, sn


@jit(inline="always")
def angles(c1, s1, c2, s2):
    """(c1, s1, c2, s2, c12, s12): a posture's trigonometry, theta1 + theta2 by angle addition."""
    return c1, s1, c2, s2, c1 * c2 - s1 * s2, s1 * c2 + c1 * s2


@jit(inline="always")
def beyond_range(x):
    """True for a finite x that :func:`sincos_near` cannot reduce (|x| > :data:`TRIG_RANGE`)."""
    a = abs(x)
    return a > TRIG_RANGE and a < math.inf


@jit(inline="always")
def sincos(x):
    """(cos x, sin x), each within 1 ulp of the exact value, for any x (NaN if x is not finite)."""
    if beyond_range(x):
        return math.cos(x), math.sin(x)
    return sincos_near(x)


@jit(_nrt=False)
def posture_trig(th1, th2):
    """(c1, s1, c2, s2, c12, s12) of the posture (th1, th2): :func:`angles` of :func:`sincos` of each.

    A call, not inlined: the closed loop takes a posture's trigonometry in
    several places, and each inlined copy of the polynomials would add to its
    compile time (LLVM inlines the compiled call; the arithmetic is the same).
    """
    c1, s1 = sincos(th1)
    c2, s2 = sincos(th2)
    return angles(c1, s1, c2, s2)


@jit
def sincos_rows(x, c, s):
    """``c[i], s[i] = sincos(x[i])`` for 1-D arrays, in the shape that compiles to vector code.

    One pass of :func:`sincos_near` over all of ``x`` (vectorised), then the
    arguments beyond the range, if any, again one by one: the same bits as
    :func:`sincos`, element by element.
    """
    big = False
    for i in range(x.shape[0]):
        c[i], s[i] = sincos_near(x[i])
        big |= beyond_range(x[i])
    if big:
        for i in range(x.shape[0]):
            if beyond_range(x[i]):
                c[i], s[i] = sincos(x[i])
