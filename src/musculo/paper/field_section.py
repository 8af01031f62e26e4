"""The reproduction's section on the feed-forward field, and the erratum figure.

:func:`field_section` is one entry of :data:`musculo.paper.reproduce.SECTIONS`:
it maps the equilibrium of the paper's feed-forward (gamma 150 N, swing-up
estimate) over the workspace, compares the static offsets with the
simulated feed-forward runs, and draws the erratum figure: muscle 5 as the
paper prints eq. (4) against the corrected site-to-site muscle, at the
swing-up target.

The printed row 5 is no site-to-site line (its insertion turns by
-(theta1 + theta2)), so it is kept here as a formula with its analytic
derivatives, for this figure only (:func:`printed_row5_terms`); the model
itself never uses it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from ..analysis.equilibrium import equilibrium, equilibrium_from_terms, feedforward_tensions
from ..analysis.field import DEFAULT_GRID, field_map
from ..config.load import load_scenario
from ..config.params import ArmParameters, MuscleGeometry
from ..config.registry import PAPER_SCENARIOS
from ..config.scenario import Scenario
from ..control.feedforward import internal_force_feedforward
from ..figures.field import ErratumPanel, plot_erratum, plot_field
from ..physics.dynamics import gravity_torque
from ..physics.kinematics import inverse_kinematics
from ..physics.muscles import moment_arms, muscle_length_hessians
from ..sim.result import Result

__all__ = ["ROW5", "erratum_cases", "field_section", "printed_row5_length", "printed_row5_terms"]

#: Index of muscle 5 (bi-articular, world to link 2) in the paper's arrangement.
ROW5 = 4
#: Grid of the workspace map in the report (cells per axis): that of ``musculo field``,
#: whose numbers the README quotes.
REPORT_GRID = DEFAULT_GRID


def _row5_offsets(muscles: MuscleGeometry) -> tuple[float, float, float, float]:
    m = muscles.muscles[ROW5]
    # the paper's muscle 5: origin (-u1, b1) on the world, insertion (u3, b3) on link 2
    return -m.origin[0], m.origin[1], m.insertion[0], m.insertion[1]


def printed_row5_length(arm: ArmParameters, muscles: MuscleGeometry, theta) -> tuple[np.ndarray, ...]:
    """Muscle 5 as eq. (4) prints it: the vector d(theta), its length and derivatives.

    d = (u1 - L1 C1 + u3 C12 - b3 S12, b1 - L1 S1 - u3 S12 - b3 C12), q = |d|.
    Returns (q in m, dq/dtheta (2,) in m/rad, d2q/dtheta2 (2, 2) in m/rad^2).
    """
    u1, b1, u3, b3 = _row5_offsets(muscles)
    l1 = arm.length[0]
    t1, t2 = float(theta[0]), float(theta[1])
    c1, s1, c12, s12 = math.cos(t1), math.sin(t1), math.cos(t1 + t2), math.sin(t1 + t2)
    d = np.array([u1 - l1 * c1 + u3 * c12 - b3 * s12, b1 - l1 * s1 - u3 * s12 - b3 * c12])
    # dd/dtheta1, dd/dtheta2 and the second derivatives
    e12 = np.array([-u3 * s12 - b3 * c12, -u3 * c12 + b3 * s12])
    d1 = np.array([l1 * s1, -l1 * c1]) + e12
    d2 = e12
    f12 = np.array([-u3 * c12 + b3 * s12, u3 * s12 + b3 * c12])
    d11 = np.array([l1 * c1, l1 * s1]) + f12
    q = float(np.hypot(*d))
    grads = (d1, d2)
    second = ((d11, f12), (f12, f12))
    dq = np.array([d @ g for g in grads]) / q
    hess = np.empty((2, 2))
    for k in range(2):
        for j in range(2):
            hess[k, j] = (grads[k] @ grads[j] + d @ second[k][j]) / q - (d @ grads[k]) * (d @ grads[j]) / q**3
    return q, dq, hess


def printed_row5_terms(arm: ArmParameters, muscles: MuscleGeometry) -> Callable:
    """W(theta) and the length Hessians of the paper's geometry with row 5 as printed.

    The other five muscles are the site-to-site ones of ``muscles``; the
    returned function suits :func:`musculo.analysis.equilibrium.equilibrium_from_terms`.
    """

    def terms(theta):
        W = moment_arms(arm, muscles, theta).copy()
        hess = muscle_length_hessians(arm, muscles, theta).copy()
        _, dq, h5 = printed_row5_length(arm, muscles, theta)
        W[:, ROW5] = -dq
        hess[ROW5] = h5
        return W, hess

    return terms


def corrected_terms(arm: ArmParameters, muscles: MuscleGeometry) -> Callable:
    """W(theta) and the length Hessians of the site-to-site muscles (row 5 corrected)."""
    return lambda theta: (moment_arms(arm, muscles, theta), muscle_length_hessians(arm, muscles, theta))


def erratum_cases(scenario: Scenario | str = "swing-up", kind: str = "feedforward") -> dict[str, dict]:
    """The feed-forward's equilibrium at the scenario's target, with row 5 as printed and corrected.

    In each case the controller computes u_f (eq. 13-15) from the moment
    arms of the geometry it believes, and the arm has that same geometry.
    Returns ``{"printed": ..., "corrected": ...}``, each a dict with
    ``terms``, ``tensions`` (N), ``theta_d``, ``theta_e`` (rad or None),
    ``stiffness`` (N m/rad or None), ``eigs`` (ascending or None), ``stable``.
    """
    sc = load_scenario(scenario)
    ctrl = sc.controller(kind)
    arm, muscles = sc.arm, sc.muscles
    theta_d = inverse_kinematics(arm, sc.task.xd, name="task.xd")
    g_hat = gravity_torque(arm, theta_d, mass=sc.estimate.mass, com=sc.estimate.com)
    cases = {}
    for name, terms in (
        ("printed", printed_row5_terms(arm, muscles)),
        ("corrected", corrected_terms(arm, muscles)),
    ):
        W_d, _ = terms(theta_d)
        uf = internal_force_feedforward(W_d, g_hat, ctrl.gamma)
        alpha, _, _ = feedforward_tensions(sc, ctrl, uf)
        theta_e, K, residual = equilibrium_from_terms(arm, terms, alpha, theta_d)
        eigs = None if K is None else np.linalg.eigvalsh(K)
        cases[name] = dict(
            terms=terms,
            tensions=alpha,
            theta_d=theta_d,
            theta_e=theta_e,
            stiffness=K,
            eigs=eigs,
            stable=bool(eigs is not None and eigs[0] > 0),
            residual_Nm=residual,
        )
    return cases


HALF_WIDTH = math.radians(20.0)


def _torque_grid(arm, terms, alpha, theta_d, half_width=HALF_WIDTH, n=33):
    t1 = theta_d[0] + np.linspace(-half_width, half_width, n)
    t2 = theta_d[1] + np.linspace(-half_width, half_width, n)
    F = np.empty((2, n, n))
    for i, b in enumerate(t2):
        for j, a in enumerate(t1):
            W, _ = terms((a, b))
            F[:, i, j] = W @ alpha - gravity_torque(arm, (a, b))
    return t1, t2, F


def _fmt_eigs(eigs) -> str:
    return "none" if eigs is None else f"{eigs[0]:.2f} and {eigs[1]:.2f} N m/rad"


def field_section(
    out: Path, results: Mapping[tuple[str, str], Result], say: Callable[[str], None]
) -> list[str]:
    """Write ``field-map.png``, ``field-map.csv`` and ``erratum.png``; return the report's lines."""
    sc = load_scenario("swing-up")
    targets = {name: load_scenario(name).task.xd for name in PAPER_SCENARIOS if name != "swing-up-limit"}
    fmap = field_map(sc, "feedforward", grid=REPORT_GRID)
    fmap.write_csv(out / "field-map.csv")
    plot_field(fmap, reach=sc.arm.reach, targets=targets, path=out / "field-map.png")
    n = len(fmap.xd)
    stable = int(fmap.stable.sum())
    above = fmap.xd[:, 1] > 0.0
    halves = [(int(fmap.stable[h].sum()), int(h.sum())) for h in (above, ~above)]
    say(f"figure field-map.png: {stable} of {n} targets stable under the feed-forward alone")

    lines = [
        "## Where the feed-forward alone holds the arm",
        "",
        f"The paper's feed-forward (gamma = {fmap.gamma:g} N, the estimate of Table 3) mapped over "
        f"{n} targets of a {REPORT_GRID} x {REPORT_GRID} grid on the reachable annulus (`field-map.csv`): "
        f"for each target its own u_f, the static equilibrium W(theta_e) u_f = g(theta_e) with the "
        f"true gravity, the end-point offset and the joint stiffness K. The equilibrium is stable at "
        f"{stable} targets ({100 * stable / n:.0f} %), unstable (hatched) at "
        f"{int((fmap.found & ~fmap.stable).sum())}; none is found at {int((~fmap.found).sum())}. "
        f"Above the shoulder's height (x_d,y > 0) it is stable at {halves[0][0]} of the {halves[0][1]} "
        f"targets, below it at {halves[1][0]} of the {halves[1][1]}. These are the numbers of "
        f"`musculo field swing-up` (the same {REPORT_GRID} x {REPORT_GRID} grid), which the README quotes.",
        "",
        "| scenario | static offset (mm) | stiffness eigenvalues (N m/rad) | stable | "
        "final error of the 10 s feed-forward run (mm) |",
        "|---|---|---|---|---|",
    ]
    for name in PAPER_SCENARIOS:
        eq = equilibrium(name, "feedforward")
        run = results.get((name, "feedforward"))
        final = run.metrics()["final_error_m"] if run is not None else None
        offset = f"{eq.error_m * 1e3:.1f}" if eq.found else "none"
        eigs = ", ".join(f"{e:.2f}" for e in eq.stiffness_eigs) if eq.found else "-"
        lines.append(
            f"| {name} | {offset} | {eigs} | {'yes' if eq.stable else 'no'} | "
            f"{'n/a' if final is None else f'{final * 1e3:.1f}'} |"
        )
    lines += ["", "![Offset of the feed-forward equilibrium over the workspace](field-map.png)", ""]

    cases = erratum_cases(sc, "feedforward")
    panels = []
    for name, label in (
        ("printed", "row 5 as printed in eq. (4)"),
        ("corrected", "row 5 corrected (site to site)"),
    ):
        c = cases[name]
        t1, t2, F = _torque_grid(sc.arm, c["terms"], c["tensions"], c["theta_d"])
        panels.append(ErratumPanel(label, t1, t2, F, c["theta_d"], c["theta_e"], c["eigs"]))
    plot_erratum(
        panels,
        path=out / "erratum.png",
        title="swing-up target, feed-forward gamma 150 N: net joint torque W u_f - g near theta_d",
    )
    p, c = cases["printed"], cases["corrected"]
    say(
        f"figure erratum.png: printed row 5 eigenvalues {_fmt_eigs(p['eigs'])}, "
        f"corrected {_fmt_eigs(c['eigs'])}"
    )
    lines += [
        "### The erratum of eq. (4), row 5",
        "",
        "With muscle 5 as the paper prints it (the controller's u_f computed from the same printed "
        "moment arms), the feed-forward's equilibrium at the swing-up target has stiffness eigenvalues "
        f"{_fmt_eigs(p['eigs'])}: "
        + ("a stable point" if p["stable"] else "a saddle, so the arm cannot rest there")
        + f"; with the corrected, site-to-site muscle they are {_fmt_eigs(c['eigs'])}: "
        + ("stable." if c["stable"] else "unstable.")
        + " The paper's swing-up result needs the corrected row.",
        "",
        "![Net joint torque near the swing-up target, printed and corrected row 5](erratum.png)",
        "",
    ]
    return lines
