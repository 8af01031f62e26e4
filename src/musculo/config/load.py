"""Loading scenarios: a registered name, a TOML file, or nested data with ``base =``."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from .registry import REGISTRY
from .scenario import Scenario
from .schema import merge, scenario_fields

__all__ = ["load_scenario", "scenario_from_dict"]


def _resolve_base(data: Mapping[str, Any]) -> dict[str, Any]:
    """``data`` laid on the registered scenario its ``base`` names (unchanged without one).

    A ``[controller]`` table merges into the base's controller of its kind and
    replaces the base's other controllers.
    """
    data = dict(data)
    if "base" not in data:
        return data
    base_name = data.pop("base")
    if base_name not in REGISTRY:
        raise ScenarioError(
            f"unknown scenario {base_name!r}; registered: {', '.join(REGISTRY)}", field="base"
        )
    base = REGISTRY[base_name]().to_dict()
    if "controller" in data:
        ctrl = data.pop("controller")
        kind = ctrl.get("kind", "proposed") if isinstance(ctrl, Mapping) else None
        given = base["controllers"].get(kind, {})
        data["controllers"] = {kind: merge(given, ctrl)}
        base.pop("controllers")
    return merge(base, data)


def scenario_from_dict(data: Mapping[str, Any], *, name: str | None = None) -> Scenario:
    """Build a validated :class:`Scenario` from nested data (a parsed TOML file).

    ``[controller]`` defines one controller; ``[controllers.KIND]`` tables
    define several. ``base = "NAME"`` starts from a registered scenario, whose
    values the file then overrides.
    """
    if not isinstance(data, Mapping):
        raise ScenarioError("expected a table at the top level", field="scenario")
    return Scenario(**scenario_fields(_resolve_base(data), name=name))


def load_scenario(name_or_path: str | Path | Scenario) -> Scenario:
    """A registered scenario by name, or a scenario read from a TOML file."""
    if isinstance(name_or_path, Scenario):
        return name_or_path
    key = str(name_or_path)
    if key in REGISTRY:
        return REGISTRY[key]()
    path = Path(key)
    if path.suffix.lower() == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError(f"scenario file {key!r} does not exist")
        try:
            with path.open("rb") as fh:
                data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
        return scenario_from_dict(data, name=data.get("name", path.stem))
    raise ScenarioError(
        f"unknown scenario {key!r}: not a registered name ({', '.join(REGISTRY)}) nor a TOML file"
    )
