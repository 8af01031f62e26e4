"""The runs of a sweep: grids of overrides and the named studies.

>>> from musculo.sweep.grid import expand_grid
>>> [g["controller.delay"] for g in expand_grid({"controller.delay": [0.0, 0.1]}).overrides]
[0.0, 0.1]

Named studies (:data:`STUDIES`) answer the paper's open questions:

* ``mass-error``: the estimated link masses from 0.5 to 1.5 times the true
  ones, each independently (a heat map of the final error);
* ``delay``: the camera delay T from 0 to 0.6 s (a curve);
* ``delay-mass``: both at once, with one common mass ratio.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config.bounds import STUDY_NAMES
from ..config.checks import MAX_RUNS, run_count
from ..config.load import load_scenario
from ..config.ranges import parse_axis
from ..config.scenario import Scenario
from ..errors import ScenarioError

__all__ = [
    "MAX_RUNS",
    "STUDIES",
    "Grid",
    "delay_mass_study",
    "delay_study",
    "expand_grid",
    "mass_error_study",
    "parse_grid_option",
    "study",
]


def _bound(n: float, what: str, field: str | None = "--grid") -> None:
    """Refuse more than :data:`MAX_RUNS` runs (the one bound every job shares), before they are made."""
    run_count(field, n, what, error=ScenarioError)


@dataclass(frozen=True)
class Grid:
    """The runs of a sweep.

    Attributes
    ----------
    overrides : tuple of dict
        What each run changes, dotted keys as in the TOML file.
    labels : tuple of dict
        Plain numbers describing each run (e.g. ``mass1_ratio``), written
        as columns before the overrides; empty, or one dict per run with the
        same keys.
    axes : tuple of str
        The one or two columns the sweep varies, for plotting.
    name, description : str
        What the sweep is.
    """

    overrides: tuple[Mapping[str, Any], ...]
    labels: tuple[Mapping[str, Any], ...] = ()
    axes: tuple[str, ...] = ()
    name: str = "custom"
    description: str = ""

    def __post_init__(self):
        object.__setattr__(self, "overrides", tuple(self.overrides))
        object.__setattr__(self, "labels", tuple(self.labels))
        object.__setattr__(self, "axes", tuple(self.axes))
        if not self.overrides:
            raise ScenarioError("a sweep needs at least one run", field="grid")
        if self.labels and len(self.labels) != len(self.overrides):
            raise ScenarioError(
                f"{len(self.labels)} labels for {len(self.overrides)} runs; give one per run", field="grid"
            )
        if self.labels and any(set(lab) != set(self.labels[0]) for lab in self.labels):
            raise ScenarioError("every run's labels must have the same keys", field="grid")

    def __len__(self) -> int:
        return len(self.overrides)

    def varying(self) -> list[str]:
        """The columns other than :attr:`axes` whose value changes at fixed values of the axes.

        A plot over the axes draws one curve per combination of them; a heat
        map of two axes has no room for any. Known from the grid alone,
        before anything runs.
        """
        rows = [
            {**(self.labels[i] if self.labels else {}), **{str(k): v for k, v in d.items()}}
            for i, d in enumerate(self.overrides)
        ]
        out = []
        for c in self.columns:
            if c in self.axes:
                continue
            seen: dict[tuple, set] = {}
            for r in rows:
                seen.setdefault(tuple(json.dumps(r.get(a)) for a in self.axes), set()).add(
                    json.dumps(r.get(c))
                )
            if any(len(v) > 1 for v in seen.values()):
                out.append(c)
        return out

    @property
    def columns(self) -> tuple[str, ...]:
        """The descriptive columns: labels, then every override key in first-seen order."""
        keys = list(self.labels[0]) if self.labels else []
        for d in self.overrides:
            keys.extend(str(k) for k in d if str(k) not in keys)
        return tuple(keys)


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def expand_grid(grid: Grid | Mapping[str, Sequence] | Sequence[Mapping[str, Any]]) -> Grid:
    """A :class:`Grid` from a mapping of dotted keys to value lists, or from a list of overrides.

    A mapping gives the cartesian product of its value lists, the first key
    varying slowest: ``{"controller.delay": [0, 0.1], "estimate.mass": [[1.5,
    1.0], [1.7, 0.95]]}`` is four runs. A list of dicts is taken as it is.

    Parameters
    ----------
    grid : Grid, mapping of str to sequence, or sequence of dict
        A :class:`Grid` (returned as it is); a mapping of dotted keys
        (``"controller.delay"``, ...) to the list of values each takes; or
        one dict of dotted keys per run.

    Returns
    -------
    Grid
        The runs, in the order of the product (or of the list), without
        labels. Its ``axes`` are at most two keys: for a mapping the first
        with more than one value, all numbers; for a list the first that
        every override has, with numbers not all equal.

    Raises
    ------
    ScenarioError
        For a mapping: a value that is not a list of values (a string, a
        mapping, a scalar) or an empty list, the message naming
        ``grid['KEY']``; a product of more than :data:`MAX_RUNS` runs (field
        ``--grid``). For a list: a string instead of a list (field ``grid``),
        more than :data:`MAX_RUNS` overrides (field ``grid``), an item that is
        not a dict (the message naming ``grid[i]``), or no overrides at all
        (field ``grid``).
    """
    if isinstance(grid, Grid):
        return grid
    if isinstance(grid, Mapping):
        keys = [str(k) for k in grid]
        values = []
        for key in keys:
            vals = grid[key]
            if isinstance(vals, (str, bytes, Mapping)) or not isinstance(vals, (Sequence, np.ndarray)):
                raise ScenarioError(f"grid[{key!r}]: expected a list of values, got {vals!r}")
            vals = [v.tolist() if isinstance(v, np.ndarray) else v for v in vals]
            if not vals:
                raise ScenarioError(f"grid[{key!r}]: the list of values is empty")
            values.append([v.item() if isinstance(v, np.generic) else v for v in vals])
        size = math.prod(len(v) for v in values)
        _bound(size, " x ".join(str(len(v)) for v in values) + " (the grid's product)")
        overrides = [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*values)]
        axes = tuple(
            k for k, vals in zip(keys, values, strict=True) if len(vals) > 1 and all(map(_is_number, vals))
        )
        return Grid(overrides, axes=axes[:2])
    if isinstance(grid, (str, bytes)):
        raise ScenarioError(f"expected a mapping or a list of overrides, got {grid!r}", field="grid")
    overrides = list(grid)
    _bound(len(overrides), "the list of overrides", "grid")
    for i, d in enumerate(overrides):
        if not isinstance(d, Mapping):
            raise ScenarioError(f"grid[{i}]: expected a dict of dotted keys, got {type(d).__name__}")
    common = [k for k in (overrides[0] if overrides else {}) if all(k in d for d in overrides)]
    axes = tuple(
        k for k in common if all(_is_number(d[k]) for d in overrides) and len({d[k] for d in overrides}) > 1
    )
    return Grid(overrides, axes=axes[:2])


# --------------------------------------------------------------------------
# named studies
# --------------------------------------------------------------------------


def _ratios(lo: float, hi: float, step: float) -> list[float]:
    n = int(round((hi - lo) / step))
    return [round(lo + i * step, 10) for i in range(n + 1)]


def mass_error_study(scenario: Scenario | str = "swing-up", ratios: Sequence[float] | None = None) -> Grid:
    """Estimated link masses m_hat_i = r_i m_i, each ratio r_i from 0.5 to 1.5 (step 0.05).

    r = 1 is a perfect estimate; the paper's Table 3 is r = (1.17, 0.87).
    Columns ``mass1_ratio``, ``mass2_ratio``; a heat map.

    Parameters
    ----------
    scenario : Scenario or str, default "swing-up"
        A scenario, a registered name or a TOML path; its true link masses
        ``arm.mass`` (kg) are scaled.
    ratios : sequence of float, optional
        The ratios r (dimensionless), the same list for both links; default
        0.5 to 1.5 in steps of 0.05 (21 values).

    Returns
    -------
    Grid
        ``len(ratios) ** 2`` runs (r_1 varying slowest), named
        ``"mass-error"``: each overrides ``estimate.mass`` with
        ``[r_1 m_1, r_2 m_2]`` (kg) and is labelled ``mass1_ratio``,
        ``mass2_ratio``, the grid's two axes.

    Raises
    ------
    ScenarioError
        From :func:`~musculo.config.load.load_scenario` for a scenario it
        cannot load; for an empty ``ratios`` (field ``grid``).
    """
    sc = load_scenario(scenario)
    rs = _ratios(0.5, 1.5, 0.05) if ratios is None else [float(r) for r in ratios]
    m1, m2 = sc.arm.mass
    overrides, labels = [], []
    for r1, r2 in itertools.product(rs, rs):
        overrides.append({"estimate.mass": [r1 * m1, r2 * m2]})
        labels.append({"mass1_ratio": r1, "mass2_ratio": r2})
    return Grid(
        overrides,
        labels,
        axes=("mass1_ratio", "mass2_ratio"),
        name="mass-error",
        description="estimated link masses as ratios of the true ones",
    )


def delay_study(scenario: Scenario | str = "swing-up", delays: Sequence[float] | None = None) -> Grid:
    """The camera delay T from 0 to 0.6 s in steps of 25 ms (whole control periods).

    Column ``controller.delay`` (s); a curve.

    Parameters
    ----------
    scenario : Scenario or str, default "swing-up"
        A scenario, a registered name or a TOML path; its
        ``sim.control_period`` (s) sets the rounding of the delays.
    delays : sequence of float, optional
        The delays T in s, each rounded to the nearest whole number of
        control periods; default 0 to 0.6 s in steps of 0.025 s (25 values).

    Returns
    -------
    Grid
        One run per delay, named ``"delay"``: each overrides
        ``controller.delay`` (s), the grid's one axis; no labels.

    Raises
    ------
    ScenarioError
        From :func:`~musculo.config.load.load_scenario` for a scenario it
        cannot load; for an empty ``delays`` (field ``grid``).
    """
    sc = load_scenario(scenario)
    ts = _ratios(0.0, 0.6, 0.025) if delays is None else [float(t) for t in delays]
    period = sc.sim.control_period
    ts = [round(round(t / period) * period, 12) for t in ts]
    return Grid(
        [{"controller.delay": t} for t in ts],
        axes=("controller.delay",),
        name="delay",
        description="measurement delay T of the camera",
    )


def delay_mass_study(
    scenario: Scenario | str = "swing-up",
    delays: Sequence[float] | None = None,
    ratios: Sequence[float] | None = None,
) -> Grid:
    """Delay T (0-0.6 s, step 50 ms) against one common mass ratio r (0.5-1.5, step 0.1).

    m_hat_i = r m_i for both links. Columns ``controller.delay`` and
    ``mass_ratio``; a heat map.

    Parameters
    ----------
    scenario : Scenario or str, default "swing-up"
        A scenario, a registered name or a TOML path; its true link masses
        ``arm.mass`` (kg) are scaled, its control period rounds the delays.
    delays : sequence of float, optional
        The delays T in s, each rounded to whole control periods as in
        :func:`delay_study`; default 0 to 0.6 s in steps of 0.05 s (13 values).
    ratios : sequence of float, optional
        The common ratios r (dimensionless); default 0.5 to 1.5 in steps of
        0.1 (11 values).

    Returns
    -------
    Grid
        ``len(delays) * len(ratios)`` runs (the delay varying slowest), named
        ``"delay-mass"``: each overrides ``controller.delay`` (s) and
        ``estimate.mass`` with ``[r m_1, r m_2]`` (kg), and is labelled
        ``mass_ratio``; axes ``controller.delay`` and ``mass_ratio``.

    Raises
    ------
    ScenarioError
        From :func:`~musculo.config.load.load_scenario` for a scenario it
        cannot load; for an empty ``delays`` or ``ratios`` (field ``grid``).
    """
    sc = load_scenario(scenario)
    ts = delay_study(sc, _ratios(0.0, 0.6, 0.05) if delays is None else delays).overrides
    rs = _ratios(0.5, 1.5, 0.1) if ratios is None else [float(r) for r in ratios]
    m1, m2 = sc.arm.mass
    overrides, labels = [], []
    for d, r in itertools.product(ts, rs):
        overrides.append({**d, "estimate.mass": [r * m1, r * m2]})
        labels.append({"mass_ratio": r})
    return Grid(
        overrides,
        labels,
        axes=("controller.delay", "mass_ratio"),
        name="delay-mass",
        description="measurement delay against a common error of the estimated masses",
    )


#: Named studies: name -> function(scenario) returning the :class:`Grid`.
STUDIES: dict[str, Callable[..., Grid]] = dict(
    zip(STUDY_NAMES, (mass_error_study, delay_study, delay_mass_study), strict=True)
)


def study(name: str, scenario: Scenario) -> Grid:
    """The grid of the named study for ``scenario``.

    Parameters
    ----------
    name : str
        A key of :data:`STUDIES`: ``"mass-error"``, ``"delay"`` or ``"delay-mass"``.
    scenario : Scenario or str
        The scenario the study varies (a registered name or a TOML path also
        works: the study loads it).

    Returns
    -------
    Grid
        The study's grid with its default values (:func:`mass_error_study`,
        :func:`delay_study`, :func:`delay_mass_study`).

    Raises
    ------
    ScenarioError
        (field ``study``) for an unknown ``name``, listing the known ones;
        from :func:`~musculo.config.load.load_scenario` for a scenario it
        cannot load.
    """
    if name not in STUDIES:
        raise ScenarioError(f"unknown {name!r}; known studies: {', '.join(STUDIES)}", field="study")
    return STUDIES[name](scenario)


def parse_grid_option(text: str) -> tuple[str, list]:
    """Parse ``KEY=VALUES`` from the command line into ``(key, [values])``.

    VALUES is in the grammar of :mod:`musculo.config.ranges`: ``A..B+S``
    (from A in steps of S up to B), ``A..B/N`` (N values from A to B, both
    included), or comma-separated JSON values (``0,0.1,0.2`` or
    ``[1.5,1.0],[1.7,0.95]``); a range holds at most :data:`MAX_RUNS` values.

    >>> parse_grid_option("controller.delay=0..0.1+0.05")
    ('controller.delay', [0.0, 0.05, 0.1])

    Parameters
    ----------
    text : str
        ``KEY=VALUES`` as typed after ``--grid``, e.g.
        ``controller.delay=0..0.6+0.05``.

    Returns
    -------
    tuple of (str, list)
        The dotted key and its values: floats for a range, the decoded JSON
        values (numbers, lists, ...) for a comma-separated list.

    Raises
    ------
    ScenarioError
        Naming ``--grid``: a malformed text, a range too large, the old ``START:STOP:STEP``.
    """
    return parse_axis(text, "--grid", limit=MAX_RUNS, items="json", old="step")
