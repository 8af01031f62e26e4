"""A scenario as a TOML file: the inverse of :func:`musculo.config.load.load_scenario`.

:func:`scenario_toml` writes :meth:`musculo.Scenario.to_dict` as TOML that
``load_scenario`` reads back to an equal scenario: floats are written with
``repr`` (the shortest text that parses to the same double), so no digit is
lost.

>>> from musculo.config.load import scenario_from_dict
>>> from musculo.config.registry import REGISTRY
>>> import tomllib
>>> s = REGISTRY["swing-down"]()
>>> scenario_from_dict(tomllib.loads(scenario_toml(s))) == s
True
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

from ..errors import ScenarioError
from .scenario import Scenario

__all__ = ["scenario_toml", "toml_text"]


def _value(value: Any, where: str) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            raise ScenarioError("NaN cannot be written to a scenario file", field=where)
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # a TOML basic string
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v, f"{where}[{i}]") for i, v in enumerate(value)) + "]"
    raise ScenarioError(f"cannot write a {type(value).__name__} to TOML", field=where)


def _is_table_list(value: Any) -> bool:
    return isinstance(value, (list, tuple)) and bool(value) and all(isinstance(v, Mapping) for v in value)


def _table(data: Mapping[str, Any], prefix: str, lines: list[str]) -> None:
    """Append ``data``'s plain keys, then its sub-tables and arrays of tables, under ``prefix``."""
    for key, value in data.items():
        if not isinstance(value, Mapping) and not _is_table_list(value):
            lines.append(f"{key} = {_value(value, f'{prefix}{key}')}")
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            plain = [v for v in value.values() if not isinstance(v, Mapping) and not _is_table_list(v)]
            if plain or not value:  # a table of tables needs no header of its own
                lines += ["", f"[{name}]"]
            _table(value, f"{name}.", lines)
        elif _is_table_list(value):
            for item in value:
                lines += ["", f"[[{name}]]"]
                _table(item, f"{name}.", lines)


def toml_text(data: Mapping[str, Any]) -> str:
    """Nested plain data (str, bool, int, float, lists, tables) as TOML text."""
    lines: list[str] = []
    _table(data, "", lines)
    return "\n".join(lines).lstrip("\n") + "\n"


def scenario_toml(scenario: Scenario, header: str = "") -> str:
    """The scenario file of ``scenario``: complete, with every value spelled out.

    Parameters
    ----------
    scenario : Scenario
    header : str
        Comment lines put first (each prefixed with ``# ``).
    """
    comments = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    return comments + toml_text(scenario.to_dict())
