"""The linear map of a sampled loop with a delay of D whole samples and an integrator, and its spectrum.

The loop (SPEC sec. 10), with x_k in R^n the state's deviation at sample k
and z_k in R^r the integral's:

    x_{k+1} = A x_k + K x_{k-D} + L z_k
    z_{k+1} = z_k + c P x_{k-D}

acts on X_k = (x_k, x_{k-1}, ..., x_{k-D}, z_k), of dimension
N = n (D + 1) + r (:meth:`DelayMap.matrix`). An eigenvector with ratio
lambda between samples, x_k = lambda^k w, z_k = lambda^{k-D} y, gives

    T(lambda) [w; y] = 0,   T(lambda) = [[lambda^{D+1} I - lambda^D A - K, -L],
                                          [-c P,                (lambda - 1) I]],

a polynomial matrix of size p = n + r whose determinant has degree N and
leading coefficient 1: det T(lambda) = det(lambda I - M), root for root
(the n x n Schur complement of sec. 10 of the SPEC, which multiplies the
first block row by (lambda - 1), carries n - r extra roots at lambda = 1).

Three ways to read the spectrum, each used where it is fastest:

* :meth:`DelayMap.eigenvalues`: the dense matrix, for small N and as the
  reference every other method is tested against;
* :meth:`DelayMap.count_outside`: the number of eigenvalues outside the
  circle |lambda| = r, by the argument principle: the winding of
  det T~(lambda), T~ = diag(lambda^{-(D+1)} I, lambda^{-1} I) T, which tends
  to 1 as lambda grows, on the circle (from 0 to pi; the other half is its
  complex conjugate), with the circle sampled finely where the
  determinant changes fast relative to its size;
* :meth:`DelayMap.dominant`: the eigenvalues of largest modulus, by
  shift-invert Arnoldi (ARPACK) about a point just outside lambda = 1,
  where the slow modes of a set-point loop lie, each solve of
  (M - sigma I) x = b taking O(N) operations through the structure of M
  (D block shifts and one p x p solve); the spectral radius so found is
  then certified by :meth:`count_outside` on a circle 1 % (in log rho)
  beyond it. A dense eigen-solve of the N-dimensional map costs O(N^3)
  (10 s at D = 300 on the benchmark's machine), this about 5 ms
  (benchmarks/README.md, "Local stability"). Arnoldi on M itself converges
  slowly: half of the eigenvalues of a long delay lie within a few per cent
  of the dominant modulus. Where guesses are at hand (a chart's previous
  delay), Newton's method on det T(lambda) replaces Arnoldi, certified alike;
* :meth:`DelayMap.crossings` and :meth:`DelayMap.unstable_counts`: the
  number of unstable eigenvalues for every delay at once. An eigenvalue
  lies on the unit circle at lambda = e^{i w} only where an eigenvalue l(w)
  of (I - e^{-iw} F)^{-1} G (F, G below) has modulus 1, and there
  (D + 1) w = arg l(w) mod 2 pi. The frequencies w_e in (0, pi) where
  some |l| crosses 1 do not depend on D; at each, eigenvalues cross the
  circle (a conjugate pair) at the delays tau = D + 1 = (arg l(w_e) + 2 pi k) / w_e,
  outwards where |l| falls through 1 as w grows and inwards where it
  rises (the argument-principle count split into arcs where |l| > 1; an
  |l| above 1 at every frequency, an arc with no end, adds one eigenvalue
  outside per sample of delay). So the count at D = 0 (a dense
  p-dimensional problem) and the crossings give the count at every D (the
  delay margin and whether stability returns), checked against
  :meth:`count_outside` in the tests.

F = [[A, 0], [c P, I]] and G = [[K, L], [0, 0]] are the parts of T~:
T~(lambda) = I - lambda^{-1} F - lambda^{-(D+1)} G.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import jit

__all__ = ["Crossing", "DelayMap", "Spectrum", "SpectrumError"]

#: Largest map solved densely by :meth:`DelayMap.dominant` (N x N).
DENSE_LIMIT = 160
#: Largest map :meth:`DelayMap.dominant` solves densely when the fast methods' certificate fails
#: (an N x N matrix: 72 MB and some seconds at this size; the cost grows as N^2 in memory, N^3 in time).
DENSE_FALLBACK_LIMIT = 3000
#: Eigenvalues the shift-invert Arnoldi iteration asks for.
ARNOLDI_K = 8
#: Relative change of det T~ between neighbouring samples above which the circle is sampled finer.
SPLIT = 0.25
#: Halvings of one sampling interval before a root is taken to lie on the circle.
MAX_DEPTH = 48
#: Initial samples of the half circle per delay sample (8 per turn of lambda^-(D+1)), before refinement.
SAMPLES_PER_DELAY = 4
#: Newton iterations polishing an eigenvalue of T(lambda).
NEWTON_ITER = 30
#: An eigenvalue is accepted when T(lambda)'s smallest singular value is at most this times its largest.
ROOT_TOL = 1e-9


# --------------------------------------------------------------------------
# compiled: the argument principle and the structured solve
# --------------------------------------------------------------------------


@jit
def _det(T):
    """Determinant of a small complex matrix by Gaussian elimination with partial pivoting (overwrites T)."""
    p = T.shape[0]
    det = 1.0 + 0.0j
    for col in range(p):
        piv = col
        best = abs(T[col, col])
        for r in range(col + 1, p):
            a = abs(T[r, col])
            if a > best:
                best = a
                piv = r
        if best == 0.0:
            return 0.0j
        if piv != col:
            for c in range(p):
                tmp = T[col, c]
                T[col, c] = T[piv, c]
                T[piv, c] = tmp
            det = -det
        d = T[col, col]
        det *= d
        for r in range(col + 1, p):
            f = T[r, col] / d
            if f != 0.0:
                for c in range(col + 1, p):
                    T[r, c] -= f * T[col, c]
    return det


@jit
def _tilde_det(F, G, delay, radius, w, T):
    """det T~(lambda) at lambda = radius e^{i w}: det(I - lambda^{-1} F - lambda^{-(D+1)} G)."""
    p = F.shape[0]
    inv = (1.0 / radius) * complex(math.cos(w), -math.sin(w))
    mu = radius ** (-(delay + 1.0)) * complex(math.cos((delay + 1.0) * w), -math.sin((delay + 1.0) * w))
    for i in range(p):
        for j in range(p):
            T[i, j] = -inv * F[i, j] - mu * G[i, j]
        T[i, i] += 1.0
    return _det(T)


@jit
def _winding(F, G, delay, radius, samples, split, max_depth):
    """Roots of det T outside |lambda| = radius: (count, resolved, evaluations).

    The phase of det T~ is followed from w = 0 to pi over ``samples``
    equal intervals, each halved (depth first, left to right) while the
    determinant changes by more than ``split`` times its smaller end value;
    the winding over the whole circle is twice that (conjugate symmetry),
    and equals minus the number of roots outside. ``resolved`` is False when
    an interval needed more than ``max_depth`` halvings (a root within
    about pi 2^-max_depth / samples of the circle) or the phase did not add
    up to a whole number of half turns.
    """
    p = F.shape[0]
    T = np.empty((p, p), dtype=np.complex128)
    total = 0.0
    evaluations = 1
    resolved = True
    wa = 0.0
    ga = _tilde_det(F, G, delay, radius, wa, T)
    step = math.pi / samples
    stack_w = np.empty(max_depth + 2)
    stack_g = np.empty(max_depth + 2, dtype=np.complex128)
    stack_d = np.empty(max_depth + 2, dtype=np.int64)
    for j in range(1, samples + 1):
        wb = math.pi if j == samples else j * step
        top = 0
        stack_w[0] = wb
        stack_g[0] = _tilde_det(F, G, delay, radius, wb, T)
        stack_d[0] = 0
        evaluations += 1
        while top >= 0:
            w2 = stack_w[top]
            g2 = stack_g[top]
            depth = stack_d[top]
            small = min(abs(ga), abs(g2))
            if abs(g2 - ga) > split * small:
                if depth < max_depth:
                    wm = 0.5 * (wa + w2)
                    top += 1
                    stack_w[top] = wm
                    stack_g[top] = _tilde_det(F, G, delay, radius, wm, T)
                    stack_d[top] = depth + 1
                    evaluations += 1
                    continue
                resolved = False
            if ga == 0.0 or g2 == 0.0:
                resolved = False
            else:
                ratio = g2 / ga
                total += math.atan2(ratio.imag, ratio.real)
            wa = w2
            ga = g2
            top -= 1
    turns = total / math.pi  # half turns over [0, pi]: whole turns over the circle
    count = -int(round(turns))
    if abs(turns + count) > 1e-6:
        resolved = False
    return count, resolved, evaluations


@jit
def _shift_solve(K, L, P, c, sigma, n, r, delay, lu_rhs_op, b, out):
    """x = (M - sigma I)^{-1} b for the delay map, given the p x p inverse ``lu_rhs_op`` of the Schur block.

    Blocks of X: x_0 (current), x_1 ... x_D (older), y (integral).
    x_j = (x_{j-1} - b_j) / sigma for j >= 1, y = (b_y - c P x_D) / (1 - sigma),
    and x_0 from the n x n system S x_0 = b_0 + K c_D - L (b_y + c P c_D) / (1 - sigma),
    S = A - sigma I + sigma^{-D} (K - c L P / (1 - sigma)), whose inverse is ``lu_rhs_op``.
    """
    inv = 1.0 / sigma
    # c_D by the recursion c_j = (c_{j-1} + b_j) / sigma
    cD = np.zeros(n)
    for j in range(1, delay + 1):
        for i in range(n):
            cD[i] = (cD[i] + b[j * n + i]) * inv
    by = b[n * (delay + 1) :]
    rhs = np.empty(n)
    Pc = np.zeros(r)
    for a in range(r):
        acc = 0.0
        for i in range(n):
            acc += P[a, i] * cD[i]
        Pc[a] = by[a] + c * acc
    one = 1.0 - sigma
    for i in range(n):
        acc = b[i]
        for j in range(n):
            acc += K[i, j] * cD[j]
        for a in range(r):
            acc -= L[i, a] * Pc[a] / one
        rhs[i] = acc
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += lu_rhs_op[i, j] * rhs[j]
        out[i] = acc
    for j in range(1, delay + 1):
        for i in range(n):
            out[j * n + i] = (out[(j - 1) * n + i] - b[j * n + i]) * inv
    for a in range(r):
        acc = 0.0
        for i in range(n):
            acc += P[a, i] * out[delay * n + i]
        out[n * (delay + 1) + a] = (by[a] - c * acc) / one


@jit
def _apply(A, K, L, P, c, n, r, delay, x, out):
    """out = M x for the delay map."""
    xd = x[delay * n : delay * n + n]
    z = x[n * (delay + 1) :]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += A[i, j] * x[j] + K[i, j] * xd[j]
        for a in range(r):
            acc += L[i, a] * z[a]
        out[i] = acc
    for k in range(n, n * (delay + 1)):
        out[k] = x[k - n]
    for a in range(r):
        acc = z[a]
        for i in range(n):
            acc += c * P[a, i] * xd[i]
        out[n * (delay + 1) + a] = acc


# --------------------------------------------------------------------------
# the map
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Spectrum:
    """The eigenvalues of largest modulus of a delay map at one delay.

    Attributes
    ----------
    eigenvalues : (k,) complex array
        The largest in modulus first (a conjugate pair with its positive
        imaginary part first).
    radius : float
        The spectral radius: the modulus of the first eigenvalue.
    bound : float
        No eigenvalue has a modulus above this (certified by
        :meth:`DelayMap.count_outside`); equal to ``radius`` when every
        eigenvalue was computed.
    unstable : int
        Eigenvalues outside the unit circle.
    method : str
        ``"dense"``, ``"arnoldi"`` (shift-invert about lambda = 1) or ``"newton"`` (polished guesses);
        the last two certified by :meth:`DelayMap.count_outside`.
    certified : bool
        The count beyond ``bound`` was zero and resolved (always True for dense).
    """

    eigenvalues: np.ndarray
    radius: float
    bound: float
    unstable: int
    method: str
    certified: bool


class SpectrumError(ArithmeticError):
    """The dominant eigenvalues of a map too large to solve densely could not be certified."""


@dataclass(frozen=True)
class Crossing:
    """Where eigenvalues cross the unit circle as the delay grows: a frequency with |l| = 1.

    Attributes
    ----------
    omega : float
        The crossing's angle on the unit circle, rad per sample, in (0, pi).
    phase : float
        arg l there, in [0, 2 pi): crossings at D + 1 = (phase + 2 pi k) / omega.
    direction : int
        +1 (a conjugate pair leaves the unit disk) or -1 (it enters).
    """

    omega: float
    phase: float
    direction: int

    def delays(self, upto: int) -> np.ndarray:
        """The delays D (real, > 0, <= ``upto``) at which this crossing happens."""
        k_max = math.floor(((upto + 1) * self.omega - self.phase) / (2 * math.pi))
        taus = (self.phase + 2 * math.pi * np.arange(0, max(k_max, -1) + 1)) / self.omega
        d = taus - 1.0
        return d[(d > 0) & (d <= upto)]


def _safe_trace(T: np.ndarray, dT: np.ndarray) -> complex:
    try:
        return complex(np.trace(np.linalg.solve(T, dT)))
    except np.linalg.LinAlgError:
        return 0.0j


def _order(ev: np.ndarray) -> np.ndarray:
    """Eigenvalues by decreasing modulus, a conjugate pair's positive imaginary part first."""
    key = np.lexsort((-ev.imag, -np.round(np.abs(ev), 12)))
    return ev[key]


@dataclass(frozen=True, eq=False)
class DelayMap:
    """x_{k+1} = A x_k + K x_{k-D} + L z_k, z_{k+1} = z_k + c P x_{k-D}: see the module docstring.

    Attributes
    ----------
    A, K : (n, n) arrays
    L : (n, r) array
    P : (r, n) array
    c : float
        The integral's gain per sample (the control period Ts, s).
    """

    A: np.ndarray
    K: np.ndarray
    L: np.ndarray
    P: np.ndarray
    c: float = 1.0

    def __post_init__(self):
        set_ = object.__setattr__
        A = np.ascontiguousarray(self.A, dtype=np.float64)
        n = A.shape[0]
        set_(self, "A", A)
        set_(self, "K", np.ascontiguousarray(self.K, dtype=np.float64).reshape(n, n))
        set_(self, "L", np.ascontiguousarray(self.L, dtype=np.float64).reshape(n, -1))
        r = self.L.shape[1]
        set_(self, "P", np.ascontiguousarray(self.P, dtype=np.float64).reshape(r, n))
        set_(self, "c", float(self.c))
        p = n + r
        F = np.zeros((p, p))
        F[:n, :n] = A
        F[n:, :n] = self.c * self.P
        F[n:, n:] = np.eye(r)
        G = np.zeros((p, p))
        G[:n, :n] = self.K
        G[:n, n:] = self.L
        set_(self, "_F", F)
        set_(self, "_G", G)

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def r(self) -> int:
        return self.L.shape[1]

    def size(self, delay: int) -> int:
        """N = n (D + 1) + r."""
        return self.n * (delay + 1) + self.r

    # -- dense ----------------------------------------------------------------

    def matrix(self, delay: int) -> np.ndarray:
        """The N x N map over X = (x_k, ..., x_{k-D}, z_k)."""
        n, r, D = self.n, self.r, int(delay)
        N = self.size(D)
        M = np.zeros((N, N))
        M[:n, :n] = self.A
        M[:n, n * D : n * D + n] += self.K
        M[:n, n * (D + 1) :] = self.L
        for j in range(D):
            M[n * (j + 1) : n * (j + 2), n * j : n * (j + 1)] = np.eye(n)
        M[n * (D + 1) :, n * D : n * D + n] += self.c * self.P
        M[n * (D + 1) :, n * (D + 1) :] += np.eye(r)
        return M

    def eigenvalues(self, delay: int) -> np.ndarray:
        """Every eigenvalue of the map (dense), largest modulus first."""
        return _order(np.linalg.eigvals(self.matrix(delay)))

    def characteristic(self, lam: complex, delay: int) -> np.ndarray:
        """T(lambda), (p, p) complex: singular exactly at the map's eigenvalues."""
        return self.characteristics([lam], delay)[0]

    # -- counting -------------------------------------------------------------

    def count_outside(self, delay: int, radius: float = 1.0) -> tuple[int, bool]:
        """(eigenvalues with |lambda| > radius, resolved) by the argument principle.

        ``resolved`` is False when an eigenvalue lies on the circle to
        within the sampling's resolution (about 1e-14 of a turn).
        """
        D = int(delay)
        samples = SAMPLES_PER_DELAY * (D + 1) + 64
        count, resolved, _ = _winding(self._F, self._G, float(D), float(radius), samples, SPLIT, MAX_DEPTH)
        return int(count), bool(resolved)

    # -- the dominant eigenvalues ---------------------------------------------

    def dominant(self, delay: int, k: int = ARNOLDI_K, guesses=None) -> Spectrum:
        """The eigenvalues of largest modulus at ``delay`` samples (see the module docstring).

        Dense for maps of at most :data:`DENSE_LIMIT` dimensions. Otherwise
        the candidates are ``guesses`` (e.g. the eigenvalues at a nearby
        delay) polished by Newton's method on det T(lambda), or else those of
        shift-invert Arnoldi about sigma = 1 + 1e-3 with the structured
        solve; either way the largest modulus rho is certified by
        :meth:`count_outside` (no eigenvalue beyond rho exp(0.01 |ln rho|)).
        If the certificate fails for the guesses, Arnoldi is tried; if it
        fails for Arnoldi (an eigenvalue far from lambda = 1 dominates), the
        dense solve decides, for maps of at most :data:`DENSE_FALLBACK_LIMIT`
        dimensions.

        Raises
        ------
        SpectrumError
            When the certificate fails for a larger map (before its dense
            matrix is allocated).
        """
        D = int(delay)
        N = self.size(D)
        if N <= DENSE_LIMIT:
            return self._dense_spectrum(D, k)
        attempts = []
        if guesses is not None and len(guesses):
            attempts.append(("newton", lambda: self._polish(guesses, D)))
        attempts.append(("arnoldi", lambda: self._arnoldi(D, k)))
        for method, candidates in attempts:
            try:
                ev = candidates()
            except (np.linalg.LinAlgError, ArithmeticError, RuntimeError):
                continue
            if not len(ev) or not np.all(np.isfinite(ev)):
                continue
            rho = float(abs(ev[0]))
            if rho == 0.0 or not self.is_root(ev[0], D):
                continue
            log_rho = math.log(rho)
            bound = math.exp(log_rho + 0.01 * abs(log_rho) + 1e-13)
            beyond, resolved = self.count_outside(D, bound)
            if beyond == 0 and resolved:
                if bound < 1.0:
                    unstable, ok = 0, True
                else:
                    unstable, ok = self.count_outside(D, 1.0)
                if ok and (unstable > 0) == (rho > 1.0):
                    return Spectrum(ev[:k], rho, bound, int(unstable), method, True)
        if N > DENSE_FALLBACK_LIMIT:
            raise SpectrumError(
                f"the fast methods find no certified dominant eigenvalues of the map of {N:,} numbers at "
                f"D = {D:,}, and a dense solve of more than {DENSE_FALLBACK_LIMIT:,} is not attempted"
            )
        return self._dense_spectrum(D, k)

    def _dense_spectrum(self, D: int, k: int) -> Spectrum:
        ev = self.eigenvalues(D)
        rho = float(abs(ev[0]))
        return Spectrum(ev[: min(k, len(ev))], rho, rho, int(np.sum(np.abs(ev) > 1.0)), "dense", True)

    def characteristics(self, lams: np.ndarray, delay: int) -> np.ndarray:
        """T(lambda) for each of ``lams``: (len(lams), p, p) complex."""
        n, r, D = self.n, self.r, int(delay)
        lam = np.asarray(lams, dtype=complex).ravel()
        T = np.zeros((len(lam), n + r, n + r), dtype=complex)
        T[:, :n, :n] = (lam ** (D + 1))[:, None, None] * np.eye(n) - (lam**D)[:, None, None] * self.A - self.K
        T[:, :n, n:] = -self.L
        T[:, n:, :n] = -self.c * self.P
        T[:, n:, n:] = (lam - 1.0)[:, None, None] * np.eye(r)
        return T

    def is_root(self, lam, delay: int, tol: float = ROOT_TOL):
        """T(lambda) is singular to ``tol`` (smallest singular value over largest); one bool per lambda."""
        sv = np.linalg.svd(self.characteristics(np.atleast_1d(lam), delay), compute_uv=False)
        ok = sv[:, -1] <= tol * sv[:, 0]
        return bool(ok[0]) if np.ndim(lam) == 0 else ok

    def _polish(self, guesses, D: int) -> np.ndarray:
        """Newton's method on det T(lambda) from every guess at once; the distinct roots, conjugates added.

        The step is 1 / tr(T^{-1} dT/dlambda); a guess whose iterate is not
        a root after :data:`NEWTON_ITER` steps (:meth:`is_root`) is dropped.
        """
        n, r = self.n, self.r
        lam = np.asarray(guesses, dtype=complex).ravel().copy()
        eye = np.eye(n)
        live = np.ones(len(lam), dtype=bool)
        for _ in range(NEWTON_ITER):
            x = lam[live]
            if not len(x):
                break
            T = self.characteristics(x, D)
            dT = np.zeros_like(T)
            dT[:, :n, :n] = ((D + 1) * x**D)[:, None, None] * eye
            if D:
                dT[:, :n, :n] -= (D * x ** (D - 1))[:, None, None] * self.A
            dT[:, n:, n:] = np.eye(r)
            with np.errstate(all="ignore"):
                try:
                    trace = np.trace(np.linalg.solve(T, dT), axis1=1, axis2=2)
                except np.linalg.LinAlgError:  # T exactly singular at some guess: that one is a root
                    trace = np.array([_safe_trace(t, d) for t, d in zip(T, dT, strict=True)])
                step = np.where(np.isfinite(trace) & (trace != 0), 1.0 / trace, 0.0)
            lam[live] = x - step
            # converged, or thrown far (it will not come back to a root near its guess)
            done = (
                ~np.isfinite(lam[live])
                | (np.abs(step) <= 1e-14 * np.abs(x))
                | (np.abs(step) > 0.05 * np.abs(x))
            )
            idx = np.nonzero(live)[0]
            live[idx[done]] = False
        lam = lam[np.isfinite(lam)]
        if not len(lam):
            return lam
        lam = lam[self.is_root(lam, D)]
        roots: list[complex] = []
        for z in lam:
            z = complex(z)
            if not any(abs(z - q) <= 1e-9 * abs(z) for q in roots):
                roots.append(z)
                if abs(z.imag) > 1e-12 * abs(z):
                    roots.append(z.conjugate())
        return _order(np.array(roots, dtype=complex))

    # -- every delay at once -------------------------------------------------

    def loop_eigenvalues(self, omega: np.ndarray) -> np.ndarray:
        """The eigenvalues l(w) of (I - e^{-iw} F)^{-1} G on the unit circle: (len(omega), k), by modulus.

        Only the k = rank G that can be nonzero: with G = U S V^T (its
        nonzero singular values), those of S V^T Q^{-1} U. Q = I - e^{-iw} F
        is formed as (1 - e^{-iw}) I + e^{-iw} (I - F), so that the
        integrator's block (1 - e^{-iw}) keeps its digits as w -> 0.
        """
        U, S, Vt = self._low_rank()
        w = np.asarray(omega, dtype=np.float64)
        p = self._F.shape[0]
        if U.shape[1] == 0:
            return np.zeros((len(w), 0), dtype=complex)
        e = np.exp(-1j * w)
        one = 2.0 * np.sin(0.5 * w) * (np.sin(0.5 * w) + 1j * np.cos(0.5 * w))  # 1 - e^{-iw}
        Q = one[:, None, None] * np.eye(p)[None] + e[:, None, None] * (np.eye(p) - self._F)[None]
        X = np.linalg.solve(Q, np.broadcast_to(U, (len(w), *U.shape)))
        H = (S[:, None] * Vt)[None] @ X
        ev = np.linalg.eigvals(H)
        order = np.argsort(-np.abs(ev), axis=1)
        return np.take_along_axis(ev, order, axis=1)

    def _low_rank(self):
        cached = getattr(self, "_svd", None)
        if cached is not None:
            return cached
        U, S, Vt = np.linalg.svd(self._G)
        keep = S > 1e-10 * max(float(S[0]) if S.size else 0.0, 1e-300)
        out = (U[:, keep], S[keep], Vt[keep])
        object.__setattr__(self, "_svd", out)
        return out

    def crossings(self) -> tuple[Crossing, ...]:
        """The frequencies in (0, pi) where an eigenvalue l of the loop has modulus 1 (module docstring).

        Sampled on a grid dense near w = 0 (the integrator) and near the
        angles of the eigenvalues of A (the plant's lightly damped modes),
        refined where a modulus near 1 changes fast; each change in the
        number of moduli above 1 is then bisected to rounding.
        """
        return self._crossings()[0]

    def _crossings(self) -> tuple[tuple[Crossing, ...], int]:
        """:meth:`crossings`, and how many moduli |l| exceed 1 at every frequency (cached)."""
        cached = getattr(self, "_crossed", None)
        if cached is not None:
            return cached
        U, _, _ = self._low_rank()
        if U.shape[1] == 0:
            object.__setattr__(self, "_crossed", ((), 0))
            return (), 0
        grid = [np.geomspace(1e-9, 1e-2, 240), np.linspace(1e-2, math.pi, 1600)]
        for lam in np.linalg.eigvals(self.A):
            theta, gap = abs(float(np.angle(lam))), max(abs(1.0 - abs(lam)), 1e-9)
            grid.append(
                theta + gap * np.concatenate([-np.geomspace(64, 1e-2, 40), np.geomspace(1e-2, 64, 40)])
            )
        w = np.unique(np.concatenate(grid))
        w = w[(w > 0.0) & (w < math.pi)]
        w = np.append(w, math.pi)
        for _ in range(12):
            mod = np.abs(self.loop_eigenvalues(w))
            near = (mod > 0.8) & (mod < 1.25)
            fast = np.abs(np.diff(np.log(np.maximum(mod, 1e-300)), axis=0)) > 0.01
            split = np.any(fast & (near[1:] | near[:-1]), axis=1)
            if not split.any():
                break
            w = np.sort(np.concatenate([w, 0.5 * (w[:-1][split] + w[1:][split])]))
        mod = np.abs(self.loop_eigenvalues(w))
        above = np.sum(mod > 1.0, axis=1)
        everywhere = int(above.min())  # moduli above 1 at every frequency: one more root outside per sample
        out = []
        for j in np.nonzero(np.diff(above))[0]:
            lo, hi = w[j], w[j + 1]
            n_lo = above[j]
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                n_mid = int(np.sum(np.abs(self.loop_eigenvalues([mid])[0]) > 1.0))
                if n_mid == n_lo:
                    lo = mid
                else:
                    hi = mid
                if hi - lo <= 4e-16 * hi:
                    break
            at = 0.5 * (lo + hi)
            ev = self.loop_eigenvalues([at])[0]
            crossing = ev[np.argmin(np.abs(np.log(np.abs(ev))))]
            # |l| falls through 1 as w grows: the pair leaves the unit disk as the delay grows
            direction = 1 if above[j + 1] < above[j] else -1
            for _ in range(abs(int(above[j + 1]) - int(above[j]))):
                out.append(Crossing(float(at), float(np.angle(crossing) % (2 * math.pi)), direction))
        object.__setattr__(self, "_crossed", (tuple(out), everywhere))
        return tuple(out), everywhere

    def unstable_counts(self, upto: int) -> np.ndarray:
        """Eigenvalues outside the unit circle at every delay D = 0 ... ``upto`` (int array of upto + 1).

        The count at D = 0 (dense, p-dimensional) plus two per crossing
        (:meth:`crossings`) passed on the way, outwards or inwards, plus one
        per sample of delay for each eigenvalue l whose modulus exceeds 1 at
        every frequency (its arc is the whole circle, with no crossing).
        """
        upto = int(upto)
        crossings, everywhere = self._crossings()
        at_zero = int(np.sum(np.abs(np.linalg.eigvals(self.matrix(0))) > 1.0))
        counts = at_zero + everywhere * np.arange(upto + 1, dtype=np.int64)
        for c in crossings:
            for d in c.delays(upto):
                counts[int(math.ceil(d)) :] += 2 * c.direction
        return counts

    def _arnoldi(self, D: int, k: int) -> np.ndarray:
        from scipy.sparse.linalg import LinearOperator, eigs

        n, r, N = self.n, self.r, self.size(D)
        sigma = 1.0 + 1e-3
        S = self.A - sigma * np.eye(n) + sigma ** (-D) * (self.K - self.c * self.L @ self.P / (1.0 - sigma))
        S_inv = np.linalg.inv(S)
        A, K, L, P, c = self.A, self.K, self.L, self.P, self.c

        def solve(b):
            out = np.empty(N)
            _shift_solve(
                K, L, P, c, sigma, n, r, D, S_inv, np.ascontiguousarray(b.ravel(), dtype=np.float64), out
            )
            return out

        def apply(x):
            out = np.empty(N)
            _apply(A, K, L, P, c, n, r, D, np.ascontiguousarray(x.ravel(), dtype=np.float64), out)
            return out

        op = LinearOperator((N, N), matvec=apply, dtype=np.float64)
        inv = LinearOperator((N, N), matvec=solve, dtype=np.float64)
        v0 = np.ones(N) / math.sqrt(N)
        vals = eigs(op, k=min(k, N - 2), sigma=sigma, OPinv=inv, which="LM", v0=v0, return_eigenvectors=False)
        return _order(np.asarray(vals))
