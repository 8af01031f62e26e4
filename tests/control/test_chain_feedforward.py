"""The n-joint feed-forward: u_f, the balance within bounds, the stiffest internal force, the stiffness terms.

Each result is checked against something computed another way: a linear
system for u_f, hand-solved optimums, random feasible tensions (vertices of the
balance's polytope from random objectives, and their mixtures), an
independent smooth reformulation of the two-joint problem solved by SLSQP from
many starts, and central differences of an analytic arm's torques.
"""

import importlib.util
import pickle
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import null_space
from scipy.optimize import linprog, minimize

from musculo.control import chain_feedforward as cf
from musculo.control.chain_feedforward import (
    BalanceError,
    balance,
    balance_residual,
    best_internal_force,
    feedforward_tensions,
    stiffness_terms_from_muscles,
)
from musculo.errors import MusculoError, ParameterError, PlantError

# -- helpers ----------------------------------------------------------------------------------------------


def random_problem(rng, n, m, *, tension=100.0, stiffness=10.0):
    """Moment arms of muscles spanning one or two joints, bounds, a feasible load and stiffness terms.

    The load is W u0 of a u0 inside the bounds; Ku[i] = c_i w_i w_i^T plus a
    non-symmetric perturbation; K0 a symmetric matrix of either sign (gravity).
    """
    W = np.zeros((n, m))
    for i in range(m):
        joints = rng.choice(n, size=min(n, 1 + rng.integers(2)), replace=False)
        W[joints, i] = rng.choice([-1.0, 1.0], size=joints.size) * rng.uniform(0.01, 0.05, size=joints.size)
    for j in range(n):  # every joint has an agonist and an antagonist
        W[j, (2 * j) % m] = 0.03
        W[j, (2 * j + 1) % m] = -0.03
    lo = rng.uniform(0.0, 0.1, size=m) * tension
    hi = lo + rng.uniform(0.5, 1.0, size=m) * tension
    u0 = lo + rng.uniform(0.2, 0.8, size=m) * (hi - lo)
    g = W @ u0
    c = rng.uniform(0.5, 2.0, size=m) * stiffness / (tension * 0.03**2)
    Ku = c[:, None, None] * np.einsum("ji,ki->ijk", W, W)
    Ku += rng.normal(size=(m, n, n)) * 0.3 * stiffness / tension
    G = rng.normal(size=(n, n))
    K0 = -0.5 * stiffness * (G + G.T) / np.sqrt(n)
    return W, g, lo, hi, K0, Ku


def feasible_points(rng, W, g, lo, hi, count):
    """Random balanced tensions within the bounds: vertices (LPs with random objectives) and mixtures."""
    vertices = []
    for _ in range(count):
        res = linprog(rng.normal(size=W.shape[1]), A_eq=W, b_eq=g, bounds=list(zip(lo, hi, strict=True)))
        assert res.status == 0
        vertices.append(res.x)
    vertices = np.array(vertices)
    mixes = rng.dirichlet(np.ones(len(vertices)) * 0.3, size=count) @ vertices
    return np.r_[vertices, mixes]


def lam_min(K0, Ku, u):
    K = K0 + np.tensordot(u, Ku, axes=1)
    return float(np.linalg.eigvalsh(0.5 * (K + K.T))[0])


def margin(u, lo, hi):
    """The least margin of u to its bounds over each range, capped at one half (what balance maximises)."""
    span = hi - lo
    return min(0.5, float(np.min(np.r_[(u - lo) / span, (hi - u) / span])))


def assert_feasible(W, g, lo, hi, u):
    assert np.linalg.norm(W @ u - g) <= 1e-6 * max(np.linalg.norm(g), np.abs(W).max() * np.abs(u).max())
    span = np.where(np.isfinite(hi), hi - lo, np.abs(u).max())
    assert np.all(u >= lo - 1e-7 * span) and np.all(u <= hi + 1e-7 * span)


def stiffest(**changes):
    """best_internal_force of one joint and two muscles (the case of hand below), with ``changes``."""
    args = {"W": [[1.0, -1.0]], "g_hat": [2.0], "lo": [0, 0], "hi": [10, 10], "K0": [[-5.0]],
            "Ku": np.full((2, 1, 1), 0.5)}
    args.update(changes)
    return best_internal_force(**args)


def one_line(exc, field):
    text = str(exc.value)
    assert "\n" not in text and exc.value.field == field and text.startswith(f"{field}: ")
    return text


# -- u_f ----------------------------------------------------------------------------------------------------


def test_feedforward_tensions_balance_the_load_and_keep_the_internal_force_s_null_part():
    """u_f is the one u with W u = g_hat and N^T u = N^T k_e (N a basis of null(W)): a linear solve."""
    rng = np.random.default_rng(1)
    for n, m in [(1, 2), (3, 7), (9, 34)]:
        W = rng.normal(size=(n, m)) * 0.03
        g = rng.normal(size=n) * 5.0
        k = rng.uniform(0, 100, size=m)
        u = feedforward_tensions(W, g, k)
        N = null_space(W)
        expected = np.linalg.solve(np.r_[W, N.T], np.r_[g, N.T @ k])
        np.testing.assert_allclose(u, expected, rtol=1e-10, atol=1e-9)
        assert balance_residual(W, u, g) < 1e-10 * np.linalg.norm(g)


def test_with_a_rank_deficient_w_the_residual_is_the_load_s_distance_to_its_range():
    rng = np.random.default_rng(2)
    W = rng.normal(size=(2, 5))
    W = np.r_[W, W[:1] + W[1:]]  # the third joint's row is the sum of the others
    g = np.array([1.0, 2.0, 4.0])  # not 1 + 2
    u = feedforward_tensions(W, g, np.zeros(5))
    lsq = np.linalg.lstsq(W, g, rcond=None)[0]
    assert balance_residual(W, u, g) == pytest.approx(np.linalg.norm(W @ lsq - g), rel=1e-9)
    assert balance_residual(W, u, g) > 0.5


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda: feedforward_tensions(np.ones(3), [1.0], [1.0, 1.0, 1.0]), "W"),
        (lambda: feedforward_tensions(np.ones((2, 3)), [1.0], [1.0, 1.0, 1.0]), "g_hat"),
        (lambda: feedforward_tensions(np.ones((2, 3)), [1.0, 2.0], [1.0, 1.0]), "internal_force"),
        (lambda: feedforward_tensions(np.ones((2, 3)), [1.0, np.nan], [1.0, 1.0, 1.0]), "g_hat"),
        (lambda: balance_residual(np.ones((2, 3)), [1.0], [1.0, 1.0]), "u"),
        (lambda: balance(np.ones((1, 2)), [1.0], [0.0, 0.0], [1.0]), "hi"),
        (lambda: balance(np.ones((1, 2)), [1.0], [0.0, 2.0], [1.0, 1.0]), "hi"),
        (lambda: balance(np.ones((1, 2)), [1.0], [0.0, -np.inf], [1.0, 1.0]), "lo"),
        (lambda: balance(np.ones((1, 2)), [1.0], [0, 0], [1, 1], joint_names=["a", "b"]), "joint_names"),
        (lambda: stiffest(K0=np.eye(2)), "K0"),
        (lambda: stiffest(Ku=np.ones((3, 1, 1))), "Ku"),
        (lambda: stiffest(headroom=0.0), "headroom"),
        (lambda: stiffest(solver="NO-SUCH-SOLVER"), "solver"),
        (lambda: stiffness_terms_from_muscles(np.ones((2, 3)), np.zeros((3, 2, 1)), *[np.ones(3)] * 4,
                                              np.eye(2)), "dW"),
        (lambda: stiffness_terms_from_muscles(np.ones((2, 3)), np.zeros((3, 2, 2)), np.ones(3),
                                              [1.0, 0.0, 1.0], np.ones(3), np.ones(3), np.eye(2)), "A"),
    ],
)
def test_bad_input_gets_one_line_naming_its_field(call, field):
    with pytest.raises(ParameterError) as exc:
        call()
    one_line(exc, field)


# -- the balance --------------------------------------------------------------------------------------------


def test_the_balance_is_feasible_with_at_least_the_margin_of_any_random_feasible_tensions():
    rng = np.random.default_rng(3)
    for n, m in [(2, 6), (4, 12), (7, 20)]:
        W, g, lo, hi, _, _ = random_problem(rng, n, m)
        u = balance(W, g, lo, hi)
        assert_feasible(W, g, lo, hi, u)
        best = max(margin(p, lo, hi) for p in feasible_points(rng, W, g, lo, hi, 40))
        assert margin(u, lo, hi) >= best - 1e-9
        assert margin(u, lo, hi) > 0.1  # the load was made at 20-80 % of every range


def hand_model():
    """Shoulder, elbow, wrist and thumb, each a pair of muscles of 3 cm (the thumb's 1 cm, at most 20 N)."""
    joints = ["shoulder", "elbow", "wrist", "thumb"]
    W = np.zeros((4, 8))
    for j, r in enumerate([0.03, 0.03, 0.03, 0.01]):
        W[j, 2 * j], W[j, 2 * j + 1] = r, -r
    W[2, 6] = 0.01  # the thumb's flexor also crosses the wrist
    lo = np.zeros(8)
    hi = np.array([1000.0, 1000.0, 800.0, 800.0, 300.0, 300.0, 20.0, 20.0])
    return joints, W, lo, hi


def test_a_thumb_whose_muscles_cannot_reach_its_load_is_named_with_its_shortfall():
    """The thumb's flexor gives at most 20 N x 1 cm = 0.2 N m against a load of 0.5 N m: 0.3 N m short."""
    joints, W, lo, hi = hand_model()
    g = np.array([12.0, 5.0, 1.0, 0.5])
    with pytest.raises(BalanceError) as exc:
        balance(W, g, lo, hi, joint_names=joints)
    text = one_line(exc, "g")
    assert "thumb" in text and not any(j in text for j in joints[:3])
    assert exc.value.joints == ("thumb",)
    np.testing.assert_allclose(exc.value.shortfall, [0.0, 0.0, 0.0, 0.3], atol=1e-9)
    again = pickle.loads(pickle.dumps(exc.value.at("controller.internal_force")))
    assert again.joints == ("thumb",) and again.field == "controller.internal_force"
    assert isinstance(again, MusculoError)
    g[3] = 0.15  # within reach: balanced, the thumb's flexor at 15 N plus what its antagonist pulls
    u = balance(W, g, lo, hi, joint_names=joints)
    assert_feasible(W, g, lo, hi, u)
    with pytest.raises(BalanceError) as exc:  # and the optimisation refuses the same way, under g_hat
        best_internal_force(W, [12.0, 5.0, 1.0, -0.5], lo, hi, np.eye(4), np.zeros((8, 4, 4)),
                            joint_names=joints)
    assert exc.value.joints == ("thumb",) and exc.value.field == "g_hat"
    assert exc.value.shortfall[3] == pytest.approx(-0.3, abs=1e-9)


def test_two_joints_out_of_reach_are_both_named_the_larger_shortfall_first():
    joints, W, lo, hi = hand_model()
    with pytest.raises(BalanceError) as exc:
        balance(W, [12.0, 40.0, 1.0, 0.5], lo, hi, joint_names=joints)
    assert exc.value.joints == ("elbow", "thumb")  # 40 - 24 = 16 N m, and 0.3 N m
    np.testing.assert_allclose(exc.value.shortfall, [0.0, 16.0, 0.0, 0.3], atol=1e-8)


def test_a_load_outside_the_range_of_w_names_the_joint_no_muscle_moves():
    W = np.array([[0.03, -0.03, 0.0], [0.0, 0.0, 0.0]])  # nothing crosses the second joint
    with pytest.raises(BalanceError) as exc:
        balance(W, [1.0, 2.0], np.zeros(3), np.full(3, np.inf), joint_names=["elbow", "ring"])
    assert exc.value.joints == ("ring",)


def test_a_muscle_whose_bounds_meet_is_held_at_them():
    rng = np.random.default_rng(5)
    W, g, lo, hi, K0, Ku = random_problem(rng, 3, 9)
    hi[4] = lo[4]
    g = W @ (lo + 0.5 * (hi - lo))
    u = balance(W, g, lo, hi)
    assert u[4] == lo[4]
    assert_feasible(W, g, lo, hi, u)
    best = best_internal_force(W, g, lo, hi, K0, Ku)
    assert best.tensions[4] == lo[4]
    assert_feasible(W, g, lo, hi, best.tensions)
    samples = feasible_points(rng, W, g, lo, hi, 30)
    assert best.lam_min >= max(lam_min(K0, Ku, p) for p in samples) - 1e-6 * np.abs(K0).max()


def test_ideal_tension_sources_without_an_upper_bound_balance_with_positive_tensions():
    rng = np.random.default_rng(4)
    W, g, _, _, _, _ = random_problem(rng, 3, 8)
    u = balance(W, g, np.zeros(8), np.full(8, np.inf))
    assert_feasible(W, g, np.zeros(8), np.full(8, np.inf), u)
    assert u.min() > 0


# -- the stiffest internal force: cases solved by hand ------------------------------------------------------


def test_one_joint_two_muscles_the_optimum_of_hand():
    """u1 - u2 = 2, 0 <= u <= 10, K = -5 + (u1 + u2) / 2: at u = (10, 8), K = 4 N m/rad."""
    W = np.array([[1.0, -1.0]])
    Ku = np.full((2, 1, 1), 0.5)
    best = best_internal_force(W, [2.0], [0, 0], [10, 10], [[-5.0]], Ku, joint_names=["elbow"])
    np.testing.assert_allclose(best.tensions, [10.0, 8.0], atol=1e-6)
    assert best.lam_min == pytest.approx(4.0, rel=1e-7)
    assert best.positive and best.refusal() == "" and best.weak_joints == ("elbow",)
    np.testing.assert_allclose(best.internal_force, best.tensions - np.linalg.pinv(W) @ [2.0], atol=1e-12)
    assert "\n" not in best.summary() and "4 N m/rad" in best.summary()
    half = best_internal_force(W, [2.0], [0, 0], [10, 10], [[-5.0]], Ku, headroom=0.5)
    np.testing.assert_allclose(half.tensions, [5.0, 3.0], atol=1e-6)  # hi' = 5: K = -5 + 4
    assert half.lam_min == pytest.approx(-1.0, rel=1e-6) and not half.positive
    text = half.refusal()
    assert "\n" not in text and "positive definite" in text and "-1 N m/rad" in text and "z[0]" in text


def independent_joints(c1, k1):
    """Two joints, each its own pair of muscles: u0 - u1 = 3 in [0, 10]^2, u2 - u3 = -1 in [0, 4]^2.

    K(u) = diag(-1 + 0.2 (u0 + u1), k1 + c1 (u2 + u3)), N m/rad: each joint is
    stiffest with both its tensions at their most, (10, 7) and (3, 4).
    """
    W = np.array([[1.0, -1.0, 0.0, 0.0], [0.0, 0.0, 1.0, -1.0]])
    Ku = np.zeros((4, 2, 2))
    Ku[:2, 0, 0] = 0.2
    Ku[2:, 1, 1] = c1
    K0 = np.diag([-1.0, k1])
    return best_internal_force(W, [3.0, -1.0], np.zeros(4), [10, 10, 4, 4], K0, Ku, joint_names=["a", "b"])


def test_independent_joints_the_least_stiff_at_its_most_is_the_optimum():
    """Joint a at most -1 + 0.2 x 17 = 2.4 N m/rad, joint b a constant 5: the optimum 2.4, along a alone."""
    best = independent_joints(0.0, 5.0)
    assert best.lam_min == pytest.approx(2.4, rel=1e-7)
    np.testing.assert_allclose(best.tensions[:2], [10.0, 7.0], atol=1e-6)
    assert best.multiplicity == 1 and best.weak_joints == ("a",)
    np.testing.assert_allclose(best.weak_direction, [1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(best.eigenvalues, [2.4, 5.0], rtol=1e-7)


def test_two_joints_stiffest_at_the_same_value_tie_and_are_both_weak():
    """Joint b at most 0.1 + (2.3 / 7) x 7 = 2.4 too: the eigenvalue 2.4 is double, both joints weak."""
    best = independent_joints(2.3 / 7.0, 0.1)
    assert best.lam_min == pytest.approx(2.4, rel=1e-7)
    np.testing.assert_allclose(best.tensions, [10.0, 7.0, 3.0, 4.0], atol=1e-5)
    assert best.multiplicity == 2 and best.weak_joints == ("a", "b")
    assert "(2 tied)" in best.summary()


def test_with_w_square_and_invertible_there_is_no_freedom_and_no_solver():
    W = np.array([[0.03, 0.0], [0.01, -0.02]])
    g = np.array([1.0, -0.5])
    u = np.linalg.solve(W, g)
    best = best_internal_force(W, g, np.zeros(2), np.full(2, 1000.0), np.eye(2), np.zeros((2, 2, 2)))
    assert best.solver == "none"
    np.testing.assert_allclose(best.tensions, u, rtol=1e-12)
    assert best.lam_min == pytest.approx(1.0)


def test_a_stiffness_that_grows_without_bound_asks_for_finite_upper_bounds():
    W = np.array([[1.0, -1.0]])
    with pytest.raises(ParameterError) as exc:
        best_internal_force(W, [2.0], [0, 0], [np.inf, np.inf], [[-5.0]], np.full((2, 1, 1), 0.5))
    assert "finite upper bounds" in one_line(exc, "hi")


# -- the stiffest internal force: random problems -----------------------------------------------------------


@pytest.mark.parametrize("n, m", [(2, 6), (3, 9), (5, 14), (9, 34)])
def test_no_random_feasible_tensions_are_stiffer_than_the_optimum(n, m):
    rng = np.random.default_rng(10 + n)
    for _ in range(3):
        W, g, lo, hi, K0, Ku = random_problem(rng, n, m)
        best = best_internal_force(W, g, lo, hi, K0, Ku)
        u = best.tensions
        assert_feasible(W, g, lo, hi, u)
        assert best.lam_min == pytest.approx(lam_min(K0, Ku, u), rel=1e-12, abs=1e-12)
        samples = feasible_points(rng, W, g, lo, hi, 60)
        assert best.lam_min >= max(lam_min(K0, Ku, p) for p in samples) - 1e-6 * np.abs(K0).max()
        np.testing.assert_allclose(feedforward_tensions(W, g, best.internal_force), u, rtol=1e-9, atol=1e-9)
        S = K0 + np.tensordot(u, Ku, axes=1)
        S = 0.5 * (S + S.T)
        v = best.weak_direction
        assert np.linalg.norm(v) == pytest.approx(1.0)
        np.testing.assert_allclose(S @ v, best.lam_min * v, atol=1e-9 * np.abs(S).max())


def slsqp_optimum(W, g, lo, hi, K0, Ku, starts):
    """The two-joint optimum by another route: max t s.t. a - t >= 0, c - t >= 0, (a - t)(c - t) >= b^2.

    [[a, b], [b, c]] = S(u) and u = u0 + N y over the null-space coordinates
    y, the bounds as linear constraints on y; SLSQP from every start.
    """
    N = null_space(W)
    u0 = np.linalg.lstsq(W, g, rcond=None)[0]
    S0 = 0.5 * (K0 + K0.T) + np.tensordot(u0, 0.5 * (Ku + Ku.transpose(0, 2, 1)), axes=1)
    M = np.einsum("ir,ijk->rjk", N, 0.5 * (Ku + Ku.transpose(0, 2, 1)))

    def S(x):
        return S0 + np.tensordot(x[:-1], M, axes=1)

    def psd(x):
        (a, b), (_, c) = S(x) - x[-1] * np.eye(2)
        return np.array([a, c, a * c - b * b])

    def psd_jac(x):  # exact derivatives: S is affine in y, t enters on the diagonal
        (a, b), (_, c) = S(x) - x[-1] * np.eye(2)
        da, db, dc = M[:, 0, 0], M[:, 0, 1], M[:, 1, 1]
        return np.array(
            [np.append(da, -1.0), np.append(dc, -1.0), np.append(da * c + a * dc - 2 * b * db, -(a + c))]
        )

    r = N.shape[1]
    bounds_jac = np.vstack([np.hstack([N, np.zeros((len(lo), 1))]), np.hstack([-N, np.zeros((len(lo), 1))])])
    objective_jac = np.append(np.zeros(r), -1.0)
    constraints = [
        {"type": "ineq", "fun": psd, "jac": psd_jac},
        {
            "type": "ineq",
            "fun": lambda x: np.concatenate([u0 + N @ x[:-1] - lo, hi - u0 - N @ x[:-1]]),
            "jac": lambda x: bounds_jac,
        },
    ]
    best = -np.inf
    for p in starts:
        y = N.T @ (p - u0)
        x0 = np.r_[y, np.linalg.eigvalsh(S(np.r_[y, 0.0]))[0] - 1.0]
        res = minimize(lambda x: -x[-1], x0, jac=lambda x: objective_jac, method="SLSQP",
                       constraints=constraints, options={"ftol": 1e-12, "maxiter": 500})
        u = u0 + N @ res.x[:-1]
        if np.all(u >= lo - 1e-9 * (hi - lo)) and np.all(u <= hi + 1e-9 * (hi - lo)):
            best = max(best, float(np.linalg.eigvalsh(S(res.x))[0]))
    return best


@pytest.mark.parametrize("m", [3, 4, 6])
def test_two_joints_the_sdp_agrees_with_slsqp_on_a_smooth_reformulation(m):
    rng = np.random.default_rng(20 + m)
    for _ in range(3):
        W, g, lo, hi, K0, Ku = random_problem(rng, 2, m)
        best = best_internal_force(W, g, lo, hi, K0, Ku)
        other = slsqp_optimum(W, g, lo, hi, K0, Ku, feasible_points(rng, W, g, lo, hi, 8))
        assert best.lam_min == pytest.approx(other, rel=1e-4, abs=1e-6)


def test_tensions_of_thousands_of_newtons_give_the_same_optimum_rescaled():
    """Tensions x 1000 (W and Ku / 1000, bounds x 1000): the same stiffness, the tensions x 1000."""
    rng = np.random.default_rng(30)
    W, g, lo, hi, K0, Ku = random_problem(rng, 4, 12)
    small = best_internal_force(W, g, lo, hi, K0, Ku)
    large = best_internal_force(W / 1e3, g, lo * 1e3, hi * 1e3, K0, Ku / 1e3)
    assert large.lam_min == pytest.approx(small.lam_min, rel=1e-6, abs=1e-8 * np.abs(K0).max())
    assert_feasible(W / 1e3, g, lo * 1e3, hi * 1e3, large.tensions)


def test_scs_finds_the_same_optimum_and_its_answer_is_inside_the_bounds():
    cvxpy = pytest.importorskip("cvxpy")
    if "SCS" not in cvxpy.installed_solvers():
        pytest.skip("SCS is not installed")
    rng = np.random.default_rng(31)
    W, g, lo, hi, K0, Ku = random_problem(rng, 3, 8)
    clarabel = best_internal_force(W, g, lo, hi, K0, Ku)
    scs = best_internal_force(W, g, lo, hi, K0, Ku, solver="scs")
    assert scs.solver == "SCS" and clarabel.solver == "CLARABEL"
    assert_feasible(W, g, lo, hi, scs.tensions)
    assert scs.lam_min == pytest.approx(clarabel.lam_min, rel=1e-3)
    assert scs.lam_min <= clarabel.lam_min + 1e-6 * abs(clarabel.lam_min)


def test_when_clarabel_fails_scs_takes_over_and_when_both_fail_the_error_names_them(monkeypatch):
    cvxpy = pytest.importorskip("cvxpy")
    if not {"CLARABEL", "SCS"} <= set(cvxpy.installed_solvers()):
        pytest.skip("needs CLARABEL and SCS")
    solve = cvxpy.Problem.solve
    broken = {"CLARABEL"}

    def failing(self, *args, solver=None, **kwargs):
        if solver in broken:
            raise cvxpy.error.SolverError(f"{solver} broke")
        return solve(self, *args, solver=solver, **kwargs)

    monkeypatch.setattr(cvxpy.Problem, "solve", failing)
    best = stiffest()
    assert best.solver == "SCS" and best.lam_min == pytest.approx(4.0, rel=1e-5)
    broken.add("SCS")
    with pytest.raises(PlantError) as exc:
        stiffest()
    assert "CLARABEL broke" in one_line(exc, "solver") and "SCS broke" in str(exc.value)


def test_a_solver_answer_outside_the_bounds_is_pulled_back_inside_and_says_so(monkeypatch):
    """The solver's y overshot by 30 %: the tensions move back towards the balance until inside the bounds."""
    rng = np.random.default_rng(32)
    W, g, lo, hi, K0, Ku = random_problem(rng, 3, 8)
    exact = best_internal_force(W, g, lo, hi, K0, Ku)
    sdp = cf._sdp

    def overshoot(*args):
        y, status, name = sdp(*args)
        return 1.3 * y, status, name

    monkeypatch.setattr(cf, "_sdp", overshoot)
    pulled = best_internal_force(W, g, lo, hi, K0, Ku)
    assert pulled.status.endswith(", pulled inside the bounds")
    assert_feasible(W, g, lo, hi, pulled.tensions)
    assert np.min(np.r_[pulled.tensions - lo, hi - pulled.tensions]) <= 1e-9 * np.max(hi - lo)  # at a bound
    assert pulled.lam_min <= exact.lam_min + 1e-7 * abs(exact.lam_min)


def test_without_cvxpy_the_error_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "cvxpy", None)  # makes "import cvxpy" raise ImportError
    with pytest.raises(PlantError) as exc:
        stiffest()
    assert 'pip install "musculo[convex]"' in one_line(exc, "solver")


# -- the stiffness terms ------------------------------------------------------------------------------------

#: A two-link arm: link lengths and masses' distances, m; masses, kg.
L1, C1, C2, M1, M2, GRAV = 0.3, 0.15, 0.2, 2.0, 1.5, 9.81


def arm_model(rng, m=6):
    """Muscle lengths l_i(z) = L_i - rho_i . sin(z) - sigma_i sin(z0 + z1), force-length curves, gravity."""
    rho = rng.uniform(-0.04, 0.04, size=(m, 2))
    sigma = rng.uniform(-0.02, 0.02, size=m)
    L = rng.uniform(0.25, 0.35, size=m)
    F0 = rng.uniform(200.0, 800.0, size=m)
    l0 = L + rng.uniform(-0.01, 0.01, size=m)
    w = rng.uniform(0.3, 0.5, size=m)
    kp, ls = rng.uniform(500.0, 3000.0, size=m), L - 0.15

    def lengths(z):
        return L - rho @ np.sin(z) - sigma * np.sin(z[0] + z[1])

    def W(z):  # -dl/dz, (2, m)
        return (rho * np.cos(z)).T + np.outer([1.0, 1.0], sigma * np.cos(z[0] + z[1]))

    def dW(z):  # dW[i, j, k] = d W[j, i] / dz_k
        out = np.zeros((m, 2, 2))
        out[:, 0, 0] = -rho[:, 0] * np.sin(z[0])
        out[:, 1, 1] = -rho[:, 1] * np.sin(z[1])
        out -= (sigma * np.sin(z[0] + z[1]))[:, None, None]
        return out

    def active(l):
        return F0 * (1 - ((l - l0) / w) ** 2), -2 * F0 * (l - l0) / w**2

    def passive(l):
        return kp * (l - ls) ** 2, 2 * kp * (l - ls)

    def gravity(z):  # the torque the muscles must supply, N m
        a, b = np.cos(z[0]), np.cos(z[0] + z[1])
        return GRAV * np.array([(M1 * C1 + M2 * L1) * a + M2 * C2 * b, M2 * C2 * b])

    def gravity_stiffness(z):
        a, b = np.sin(z[0]), np.sin(z[0] + z[1])
        return -GRAV * np.array([[(M1 * C1 + M2 * L1) * a + M2 * C2 * b, M2 * C2 * b], [M2 * C2 * b] * 2])

    return lengths, W, dW, active, passive, gravity, gravity_stiffness


def test_the_stiffness_terms_match_central_differences_of_the_arm_s_torques_with_held_activations():
    rng = np.random.default_rng(40)
    lengths, W, dW, active, passive, gravity, gravity_stiffness = arm_model(rng)
    for _ in range(3):
        z = rng.uniform(-1.0, 1.0, size=2)
        l = lengths(z)
        (A, dA), (P, dP) = active(l), passive(l)
        u = P + rng.uniform(0.1, 0.9, size=l.size) * A
        a = (u - P) / A  # held

        def net_torque(zz, a=a):
            ll = lengths(zz)
            return W(zz) @ (a * active(ll)[0] + passive(ll)[0]) - gravity(zz)

        h = 1e-6
        K_fd = -np.column_stack(
            [(net_torque(z + h * e) - net_torque(z - h * e)) / (2 * h) for e in np.eye(2)]
        )
        K0, Ku = stiffness_terms_from_muscles(W(z), dW(z), dA, A, P, dP, gravity_stiffness(z))
        K = K0 + np.tensordot(u, Ku, axes=1)
        np.testing.assert_allclose(K, K_fd, rtol=1e-6, atol=1e-6 * np.abs(K_fd).max())
        np.testing.assert_allclose(net_torque(z), W(z) @ u - gravity(z), rtol=1e-12, atol=1e-12)


def test_the_gravity_stiffness_of_the_arm_is_its_load_s_derivative():
    """The test's own dg/dz and dW against central differences, so that the check above rests on them."""
    rng = np.random.default_rng(41)
    _, W, dW, _, _, gravity, gravity_stiffness = arm_model(rng)
    z, h = rng.uniform(-1, 1, size=2), 1e-6
    fd_g = np.column_stack([(gravity(z + h * e) - gravity(z - h * e)) / (2 * h) for e in np.eye(2)])
    np.testing.assert_allclose(gravity_stiffness(z), fd_g, rtol=1e-7, atol=1e-9)
    fd_W = np.stack([(W(z + h * e) - W(z - h * e)) / (2 * h) for e in np.eye(2)], axis=-1)  # (2, m, 2)
    np.testing.assert_allclose(dW(z), fd_W.transpose(1, 0, 2), rtol=1e-7, atol=1e-10)


# -- the documentation --------------------------------------------------------------------------------------


def test_every_public_name_has_its_numpydoc_sections():
    path = Path(__file__).resolve().parents[1] / "test_docstrings.py"
    spec = importlib.util.spec_from_file_location("_docstring_rules", path)
    rules = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(rules)
    checked = [getattr(cf, name) for name in cf.__all__ if callable(getattr(cf, name))]
    assert len(checked) == 7
    assert {obj.__name__: rules.missing(obj) for obj in checked} == {obj.__name__: [] for obj in checked}
