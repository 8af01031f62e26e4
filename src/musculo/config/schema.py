"""The scenario file's schema: TOML tables to validated records.

A scenario file (or the nested dict of :meth:`musculo.Scenario.to_dict`) has
the top-level keys :data:`TOP_KEYS`; each table becomes one record. Every
error names the key as the user wrote it (``controllers.proposed.gamma``,
``muscles.sites[2].origin``). ``base = "NAME"`` is resolved before this
layer, by :mod:`musculo.config.load`.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from ..errors import MusculoError, ScenarioError
from .controller import KINDS, ControllerConfig
from .hill import HillMuscles
from .params import ArmParameters, Estimate, Muscle, MuscleGeometry
from .task import SimSettings, Task

__all__ = ["PAPER_OFFSETS", "SECTIONS", "TOP_KEYS", "merge", "scenario_fields"]

#: Tables holding one record each.
SECTIONS = {
    "task": Task,
    "arm": ArmParameters,
    "estimate": Estimate,
    "sim": SimSettings,
}
#: Keys allowed at the top level of a scenario file.
TOP_KEYS = frozenset({"name", "description", "base", "controller", "controllers", "muscles", *SECTIONS})
#: The paper's muscle offsets (Table 2) a ``[muscles]`` table may give instead of sites.
PAPER_OFFSETS = ("a", "b", "d", "h", "u", "s")
_SITE_KEYS = ("name", "origin_body", "origin", "insertion_body", "insertion")


def _build(cls, section: str, data: Any):
    if not isinstance(data, Mapping):
        raise ScenarioError(f"expected a table, got {type(data).__name__}", field=f"[{section}]")
    allowed = [f.name for f in fields(cls)]
    for key in data:
        if key not in allowed:
            raise ScenarioError(
                f"unknown key '{section}.{key}'; allowed in [{section}]: {', '.join(allowed)}",
                field=None,
            )
    values = dict(data)
    if cls is SimSettings and "substeps" in values and isinstance(values["substeps"], float):
        if not values["substeps"].is_integer():
            raise ScenarioError(
                f"must be a whole number >= 1, got {values['substeps']!r}", field="sim.substeps"
            )
        values["substeps"] = int(values["substeps"])
    if cls is ControllerConfig and "alpha_max" in values and values["alpha_max"] is not None:
        if isinstance(values["alpha_max"], float) and math.isinf(values["alpha_max"]):
            values["alpha_max"] = None  # alpha_max = inf means no limit
    try:
        return cls(**values)
    except MusculoError as exc:
        # the record names its own fields ``controller.KEY``; in the file
        # they sit under this section
        if cls is ControllerConfig and exc.field and exc.field.startswith("controller."):
            raise exc.at(section + exc.field[len("controller") :]) from None
        raise


def _sites(sites: Any) -> MuscleGeometry:
    if not isinstance(sites, list):
        raise ScenarioError("expected a list of tables", field="muscles.sites")
    out = []
    for i, site in enumerate(sites):
        where = f"muscles.sites[{i}]"
        if not isinstance(site, Mapping):
            raise ScenarioError("expected a table", field=where)
        for key in site:
            if key not in _SITE_KEYS:
                raise ScenarioError(f"unknown key '{where}.{key}'; allowed: {', '.join(_SITE_KEYS)}")
        missing = [k for k in _SITE_KEYS if k not in site and k != "name"]
        if missing:
            raise ScenarioError(f"missing {', '.join(missing)}", field=where)
        try:
            out.append(
                Muscle(
                    site.get("name", f"muscle{i + 1}"),
                    site["origin_body"],
                    site["origin"],
                    site["insertion_body"],
                    site["insertion"],
                )
            )
        except MusculoError as exc:
            raise exc.at(f"{where}: {exc.field}" if exc.field else where) from None
    return MuscleGeometry(tuple(out))


def _hill(data: Any) -> HillMuscles:
    if not isinstance(data, Mapping):
        raise ScenarioError("expected a table", field="[muscles.hill]")
    return _build(HillMuscles, "muscles.hill", data)


def _muscles(data: Any, arm: ArmParameters) -> MuscleGeometry | None:
    """The muscle geometry of a ``[muscles]`` table (None: the paper's); its ``hill`` key aside."""
    if not isinstance(data, Mapping):
        raise ScenarioError("expected a table", field="[muscles]")
    data = {k: v for k, v in data.items() if k != "hill"}
    if not data:
        return None
    keys = set(data)
    if "sites" in keys:
        if keys - {"sites"}:
            raise ScenarioError(
                f"give either 'sites' or the paper offsets {PAPER_OFFSETS}, not both", field="[muscles]"
            )
        return _sites(data["sites"])
    for key in keys:
        if key not in PAPER_OFFSETS:
            raise ScenarioError(
                f"unknown key 'muscles.{key}'; allowed in [muscles]: hill, sites, "
                f"or {', '.join(PAPER_OFFSETS)} (m)"
            )
    return MuscleGeometry.paper(length1=arm.length[0], **dict(data))


def _controllers(data: Mapping) -> tuple[ControllerConfig, ...]:
    if "controller" in data:
        return (_build(ControllerConfig, "controller", data["controller"]),)
    if "controllers" not in data:
        return (ControllerConfig(),)
    table = data["controllers"]
    if not isinstance(table, Mapping) or not table:
        raise ScenarioError("expected tables [controllers.KIND]", field="[controllers]")
    ctrls = []
    for kind, ctrl in table.items():
        if kind not in KINDS:
            raise ScenarioError(f"unknown key 'controllers.{kind}'; controller kinds: {', '.join(KINDS)}")
        if not isinstance(ctrl, Mapping):
            raise ScenarioError("expected a table", field=f"[controllers.{kind}]")
        if ctrl.get("kind", kind) != kind:
            raise ScenarioError(f"must be {kind!r}, got {ctrl['kind']!r}", field=f"controllers.{kind}.kind")
        ctrls.append(_build(ControllerConfig, f"controllers.{kind}", {**ctrl, "kind": kind}))
    return tuple(ctrls)


def scenario_fields(data: Mapping[str, Any], *, name: str | None = None) -> dict[str, Any]:
    """The keyword arguments of :class:`musculo.Scenario` for one parsed file (no ``base``).

    Raises
    ------
    MusculoError
        Naming the first key that is unknown, of the wrong type or out of range.
    """
    if not isinstance(data, Mapping):
        raise ScenarioError("expected a table at the top level", field="scenario")
    for key in data:
        if key not in TOP_KEYS:
            raise ScenarioError(
                f"unknown key '{key}' at the top level; allowed: {', '.join(sorted(TOP_KEYS))}"
            )
    if "base" in data:
        raise ScenarioError("is resolved when a file is loaded (musculo.load_scenario)", field="base")
    if "controller" in data and "controllers" in data:
        raise ScenarioError("give either [controller] or [controllers.KIND] tables, not both")
    sections = {key: _build(cls, key, data.get(key, {})) for key, cls in SECTIONS.items()}
    scenario_name = name or data.get("name", "custom")
    description = data.get("description", "")
    if not isinstance(scenario_name, str) or not isinstance(description, str):
        raise ScenarioError("expected strings", field="name, description")
    return dict(
        name=scenario_name,
        description=description,
        controllers=_controllers(data),
        muscles=_muscles(data["muscles"], sections["arm"]) if "muscles" in data else None,
        hill=_hill(data["muscles"]["hill"])
        if isinstance(data.get("muscles"), Mapping) and "hill" in data["muscles"]
        else None,
        **sections,
    )


def merge(base: dict, over: Mapping) -> dict:
    """``over`` laid on ``base`` table by table.

    A ``muscles`` table replaces the base's whole, unless it holds only a
    ``hill`` table, which then replaces the base's ``hill`` alone.
    """
    out = copy.deepcopy(base)
    for key, value in over.items():
        if key == "muscles" and isinstance(value, Mapping) and set(value) == {"hill"}:
            out.setdefault("muscles", {})
            if isinstance(out["muscles"], dict):
                out["muscles"]["hill"] = copy.deepcopy(value["hill"])
                continue
        if isinstance(value, Mapping) and isinstance(out.get(key), dict) and key != "muscles":
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out
