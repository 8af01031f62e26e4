"""Where a field of torques vanishes: damped Newton's method and a descent of its potential, written once.

The solver reads its problem through a few steps, functions of a problem
value (the same way the closed loop reads a plant, :mod:`musculo.sim._loop`):

* :func:`residual` ``(p, y) -> r``: the residual at the point ``y`` (n,);
* :func:`linearise` ``(p, y)``: the problem takes and keeps its derivative
  at ``y`` (called at the start and wherever a step is accepted);
* :func:`direction` ``(p, r, d) -> bool``: the Newton direction into ``d``
  from the kept derivative (the trial points are ``y + step d``); False
  where the derivative is singular;
* :func:`merit` ``(p, r)``: the size of a residual that every accepted step
  decreases;
* :func:`step_size` ``(p, d)``: the size of a step, which is cut to
  ``max_step``;
* :func:`converged`, :func:`stalled` ``(p, r, size) -> bool``: a point that
  is a solution, and one that is accepted when no step decreases the merit;
* :func:`within` ``(p, y, wide) -> bool``: the reachable points (``wide``:
  the wider region a descent may wander in before it stops).

A field F(theta) = -dV/dtheta with a symmetric stiffness K = -dF/dtheta
(2 x 2) adds two more, for :func:`descend`: :func:`stiffness_terms` ``(p)
-> (k11, k12, k22)``, the kept K, and :func:`potential` ``(p, y) -> V``.
:func:`solve` is Newton's method from a start, else the descent from it,
polished by Newton's method.

The steps are plain functions that call the problem's methods of the same
name: a problem written in Python (:class:`FieldProblem`, any object with
``torque``, ``stiffness`` and ``potential``) runs the solver as Python. A
compiled problem is a named tuple whose steps its module registers with
:func:`musculo.sim._loop.implements`; compiled code that calls
:func:`solve` on it compiles the solver for it (the solver's functions are
``register_jitable``), once.

The rules the fields share (:func:`field_direction`,
:func:`field_converged`, :func:`field_stalled`, :func:`field_within`) sit
here too, so that a compiled field and a Python one take the same steps
to the last bit; they differ only in how they measure a 2-vector (the
compiled one sqrt(a^2 + b^2), the Python one ``np.hypot``).
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable

from .._jit import jit

__all__ = [
    "ACCEPT",
    "DESCENT",
    "FOUND",
    "MAX_DESCENT",
    "MAX_ITER",
    "MAX_STEP",
    "NEWTON",
    "NON_FINITE",
    "NO_CONVERGENCE",
    "OUTSIDE",
    "SINGULAR",
    "TOLERANCE",
    "FieldProblem",
    "descend",
    "min_eig",
    "newton",
    "solve",
]

#: Newton's method stops when |F| (N m) is at most this.
TOLERANCE = 1e-12
#: ... or accepts a point whose |F| stalled below this (rounding of the torque sum).
ACCEPT = 1e-10
#: Iterations of Newton's method before it gives up.
MAX_ITER = 60
#: Halvings of a Newton step before Newton's method gives up.
HALVINGS = 40
#: Longest step, rad: keeps the iterate from jumping across the workspace.
MAX_STEP = 0.5
#: Steps of the potential's descent before it gives up.
MAX_DESCENT = 400
#: Halvings of a descent step (Armijo) before the descent stops.
DESCENT_HALVINGS = 50
#: How far beyond the reachable postures (rad) a descent may go before it stops.
WIDEN = 0.5
#: How the point was found: Newton's method from the start, or descending V from it.
NEWTON, DESCENT = 0, 1
#: How a solve ended.
FOUND, NO_CONVERGENCE, SINGULAR, NON_FINITE, OUTSIDE = range(5)
#: The problem's steps (the functions below of these names), for a compiled problem to register.
STEPS = (
    "residual",
    "linearise",
    "direction",
    "merit",
    "step_size",
    "converged",
    "stalled",
    "within",
    "stiffness_terms",
    "potential",
)


# --------------------------------------------------------------------------
# the problem's steps
# --------------------------------------------------------------------------


def residual(p, y):
    """The residual (n,) at the point ``y`` (n,)."""
    return p.residual(y)


def linearise(p, y):
    """Take and keep the derivative at ``y``, for :func:`direction` and :func:`stiffness_terms`."""
    p.linearise(y)


def direction(p, r, d):
    """The Newton direction for the residual ``r`` into ``d`` (trials ``y + step d``); False if singular."""
    return p.direction(r, d)


def merit(p, r):
    """The size of the residual ``r`` that each accepted step decreases."""
    return p.merit(r)


def step_size(p, d):
    """The size of the step ``d``, cut to ``max_step``."""
    return p.step_size(d)


def converged(p, r, size):
    """``r``, of merit ``size``, is a solution."""
    return p.converged(r, size)


def stalled(p, r, size):
    """``r`` is accepted as a solution where no step decreases its merit ``size``."""
    return p.stalled(r, size)


def within(p, y, wide):
    """``y`` is a reachable point (``wide``: in the wider region a descent may pass through)."""
    return p.within(y, wide)


def stiffness_terms(p):
    """The kept stiffness K = -dF/dtheta of a field, (k11, k12, k22)."""
    return p.stiffness_terms()


def potential(p, y):
    """The potential V at ``y`` of a field (F = -dV/dtheta)."""
    return p.potential(y)


# --------------------------------------------------------------------------
# the rules of the fields
# --------------------------------------------------------------------------


@jit
def min_eig(k11, k12, k22):
    """Smaller eigenvalue of the symmetric 2x2 [[k11, k12], [k12, k22]]."""
    mean = 0.5 * (k11 + k22)
    half = 0.5 * (k11 - k22)
    return mean - math.sqrt(half * half + k12 * k12)


@register_jitable
def field_direction(k11, k12, k22, r, d, check):
    """K^-1 F into ``d`` for the symmetric K = [[k11, k12], [k12, k22]] (F = -K dtheta to first order).

    With ``check``, False (``d`` left as it is) where K is singular.
    """
    det = k11 * k22 - k12 * k12
    if check and (det == 0.0 or not math.isfinite(det)):
        return False
    d[0] = (k22 * r[0] - k12 * r[1]) / det
    d[1] = (k11 * r[1] - k12 * r[0]) / det
    return True


@register_jitable
def field_converged(size):
    return size <= TOLERANCE


@register_jitable
def field_stalled(size):
    return size <= ACCEPT


@register_jitable
def field_within(bounds, y):
    """``y`` (2,) strictly inside ``bounds`` (2, 2), (lo, hi) per joint in rad."""
    return bounds[0, 0] < y[0] < bounds[0, 1] and bounds[1, 0] < y[1] < bounds[1, 1]


# --------------------------------------------------------------------------
# the solver
# --------------------------------------------------------------------------


@register_jitable
def _tested(p, r, size):
    """What the test of a point says: NON_FINITE, FOUND (converged), or NO_CONVERGENCE (go on)."""
    if not math.isfinite(size):
        return NON_FINITE
    if converged(p, r, size):
        return FOUND
    return NO_CONVERGENCE


@register_jitable
def _cut(p, d, max_step):
    """Shorten the step ``d`` in place to :func:`step_size` ``max_step``."""
    length = step_size(p, d)
    if length > max_step:
        d *= max_step / length


@register_jitable
def newton(p, y, max_iter, halvings, max_step):
    """Solve residual(y) = 0 from ``y`` by damped Newton; returns (status, y, r, iterations, checks).

    The direction (:func:`direction`) is cut to ``max_step`` in
    :func:`step_size` and halved, at most ``halvings`` times, until the
    merit decreases. A point whose merit no step decreases is a solution if
    :func:`stalled` says so. A solution outside :func:`within` is OUTSIDE.
    ``iterations`` counts the steps tried, ``checks`` the tests of a point
    (one more where a test ended the search). The problem keeps its
    derivative at the returned point.
    """
    r = residual(p, y)
    linearise(p, y)
    size = merit(p, r)
    d = np.empty(y.shape[0])
    status = NO_CONVERGENCE
    it = 0
    checks = 0
    while it < max_iter:
        checks += 1
        ended = _tested(p, r, size)
        if ended != NO_CONVERGENCE:
            status = ended
            break
        if not direction(p, r, d):
            status = SINGULAR
            break
        _cut(p, d, max_step)
        step = 1.0
        accepted = False
        for _ in range(halvings):
            trial = y + step * d
            tr = residual(p, trial)
            tsize = merit(p, tr)
            if tsize < size:
                y, r, size = trial, tr, tsize
                linearise(p, y)
                accepted = True
                break
            step *= 0.5
        it += 1
        if not accepted:
            if stalled(p, r, size):
                status = FOUND
            break
    if status == FOUND and not within(p, y, False):
        status = OUTSIDE
    return status, y, r, it, checks


@register_jitable
def descend(p, y):
    """Find a minimum of a field's potential V from ``y``: where the viscous arm can come to rest.

    Newton's step on the gradient, with K shifted by mu I where it is not
    positive definite (so the step always goes downhill), and halved until V
    decreases by a fraction of its slope (Armijo). Near a minimum K is
    positive definite and the steps are Newton's. Returns (status, y, F,
    iterations) as :func:`newton`; the problem keeps K at the returned point.
    """
    status = NO_CONVERGENCE
    it = 0
    r = residual(p, y)
    linearise(p, y)
    size = merit(p, r)
    d = np.empty(2)
    while it < MAX_DESCENT:
        ended = _tested(p, r, size)
        if ended != NO_CONVERGENCE:
            status = ended
            break
        k11, k12, k22 = stiffness_terms(p)
        lam = min_eig(k11, k12, k22)
        scale = abs(k11) + abs(k22) + 1e-12
        mu = 0.0 if lam > 1e-8 * scale else 1e-3 * scale - lam
        field_direction(k11 + mu, k12, k22 + mu, r, d, False)
        _cut(p, d, MAX_STEP)
        slope = d[0] * r[0] + d[1] * r[1]  # -dV along the step, > 0
        v0 = potential(p, y)
        step = 1.0
        accepted = False
        for _ in range(DESCENT_HALVINGS):
            trial = y + step * d
            if potential(p, trial) < v0 - 1e-4 * step * slope:
                y = trial
                accepted = True
                break
            step *= 0.5
        it += 1
        r = residual(p, y)
        linearise(p, y)
        size = merit(p, r)
        if not accepted:
            # V is flat to rounding here: an equilibrium if F is small (or after the polish)
            status = FOUND if stalled(p, r, size) else NO_CONVERGENCE
            break
        if not within(p, y, True):
            break  # fell out of the reachable postures
    if not within(p, y, False):
        status = OUTSIDE
    return status, y, r, it


@register_jitable
def solve(p, y):
    """The rest of a field near ``y``: Newton's method, else the descent of V; (status, method, y, F, its).

    Newton's method on F = 0 finds the equilibrium nearest the start,
    stable or not. Where it fails (the field near the start has no zero) or
    ends beyond the reachable postures, the potential is descended from the
    start to the minimum the arm can settle in; where the descent ends on a
    plateau, Newton's method polishes the point. ``its`` counts the steps of
    all three. The problem keeps K at the returned point.
    """
    first, y1, r1, tried, _ = newton(p, y, MAX_ITER, HALVINGS, MAX_STEP)
    if first == FOUND:
        return first, NEWTON, y1, r1, tried
    status, y2, r2, it = descend(p, y)
    it += tried
    if status == NO_CONVERGENCE:
        status, y2, r2, polish, _ = newton(p, y2, MAX_ITER, HALVINGS, MAX_STEP)
        it += polish
    if status != FOUND and first == OUTSIDE:
        status = OUTSIDE  # the one equilibrium seen lies beyond the reachable postures
    return status, DESCENT, y2, r2, it


# --------------------------------------------------------------------------
# a field given as Python functions
# --------------------------------------------------------------------------


class FieldProblem:
    """A field given as functions of the posture, as a problem of :func:`solve` (run as Python).

    Parameters
    ----------
    field : object
        With ``torque(theta)`` (F, (2,) N m), ``stiffness(theta)`` (K =
        -dF/dtheta, (2, 2) N m/rad, symmetric) and ``potential(theta)`` (V
        with F = -dV/dtheta, J); ``theta`` a (2,) array in rad.
    bounds : ((lo1, hi1), (lo2, hi2))
        The reachable postures, rad.

    After a solve, ``K`` is the stiffness the field gave at the last point.
    """

    def __init__(self, field, bounds):
        self.field = field
        self.bounds = np.array(bounds, dtype=float)
        self.wide = self.bounds + np.array([-WIDEN, WIDEN])
        self.K = None

    def residual(self, y):
        return self.field.torque(y)

    def linearise(self, y):
        self.K = self.field.stiffness(y)

    def stiffness_terms(self):
        return self.K[0, 0], self.K[0, 1], self.K[1, 1]

    def direction(self, r, d):
        return field_direction(*self.stiffness_terms(), r, d, True)

    def merit(self, r):
        return float(np.hypot(*r))

    step_size = merit

    def converged(self, r, size):
        return field_converged(size)

    def stalled(self, r, size):
        return field_stalled(size)

    def within(self, y, wide):
        return field_within(self.wide if wide else self.bounds, y)

    def potential(self, y):
        return self.field.potential(y)
