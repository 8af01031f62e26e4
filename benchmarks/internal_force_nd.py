"""The stiffest internal force in n dimensions: how long ``best_internal_force`` takes, and the balance alone.

Random arms of the sizes a MuJoCo model brings (9 joints and 34 muscles, 7
and 34, 30 and 70): muscles spanning one or two joints with moment arms of 1
to 5 cm, tension bounds of about 100 N, a load made by tensions inside the
bounds, and a stiffness K(u) = K0 + sum_i u_i Ku[i] with a muscle term
c_i w_i w_i^T, a non-symmetric perturbation and a symmetric K0 of either sign.
For each size, a few problems, each solved ``--rounds`` times; printed: the
median wall time of ``best_internal_force`` (CLARABEL) and of ``balance``, the
first call's (importing cvxpy) separately, and the optimum's smallest
eigenvalue with how many eigenvalues tie with it.

Run ``python benchmarks/internal_force_nd.py`` (``--rounds 5`` by default;
``--solver SCS`` for the other solver).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from musculo.control.chain_feedforward import balance, best_internal_force

SIZES = [(7, 34), (9, 34), (30, 70)]
PROBLEMS = 3


def random_problem(rng, n, m, tension=100.0, stiffness=10.0):
    W = np.zeros((n, m))
    for i in range(m):
        joints = rng.choice(n, size=min(n, 1 + rng.integers(2)), replace=False)
        W[joints, i] = rng.choice([-1.0, 1.0], size=joints.size) * rng.uniform(0.01, 0.05, size=joints.size)
    for j in range(n):
        W[j, (2 * j) % m], W[j, (2 * j + 1) % m] = 0.03, -0.03
    lo = rng.uniform(0.0, 0.1, size=m) * tension
    hi = lo + rng.uniform(0.5, 1.0, size=m) * tension
    g = W @ (lo + rng.uniform(0.2, 0.8, size=m) * (hi - lo))
    c = rng.uniform(0.5, 2.0, size=m) * stiffness / (tension * 0.03**2)
    Ku = c[:, None, None] * np.einsum("ji,ki->ijk", W, W)
    Ku += rng.normal(size=(m, n, n)) * 0.3 * stiffness / tension
    G = rng.normal(size=(n, n))
    return W, g, lo, hi, -0.5 * stiffness * (G + G.T) / np.sqrt(n), Ku


def timed(fn):
    start = time.perf_counter()
    out = fn()
    return time.perf_counter() - start, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--solver", default=None)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    first = None
    print(f"best_internal_force, median of {args.rounds} rounds per problem ({PROBLEMS} problems per size):")
    for n, m in SIZES:
        for k in range(PROBLEMS):
            W, g, lo, hi, K0, Ku = random_problem(rng, n, m)
            sdp, bal = [], []
            for _ in range(args.rounds):
                dt, best = timed(lambda: best_internal_force(W, g, lo, hi, K0, Ku, solver=args.solver))  # noqa: B023
                first = dt if first is None else first
                sdp.append(dt)
                bal.append(timed(lambda: balance(W, g, lo, hi))[0])  # noqa: B023
            print(
                f"  n={n:2d} m={m:2d} #{k}: {statistics.median(sdp):7.3f} s (rounds {min(sdp):.3f} - "
                f"{max(sdp):.3f}); balance alone {1e3 * statistics.median(bal):6.1f} ms; "
                f"lam_min {best.lam_min:8.3f} N m/rad x{best.multiplicity} ({best.solver}, {best.status})"
            )
    print(f"the first call, importing cvxpy: {first:.3f} s")


if __name__ == "__main__":
    main()
