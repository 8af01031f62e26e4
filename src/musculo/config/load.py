"""Loading scenarios: a registered name, a TOML file, or nested data with ``base =``."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import MusculoError, ScenarioError
from .registry import REGISTRY
from .scenario import Scenario
from .schema import MAX_NESTING, check_document, merge, nesting, scenario_fields

__all__ = ["load_scenario", "scenario_from_dict"]


def _resolve_base(data: Mapping[str, Any]) -> tuple[dict[str, Any], str | None]:
    """``data`` laid on the registered scenario its ``base`` names (unchanged without one).

    The file changes only what it names. A ``[controller]`` table merges into
    the base's controller of its ``kind`` (without one, the base's first
    controller's kind), key by key; that controller becomes the first, the
    file's default, and the base's other controllers stay as they are, in
    their order. ``[controllers.KIND]`` tables merge the same way, each into
    the base's controller of that kind (a kind the base lacks is added after
    the base's), and the base's first stays the default. Also returns the
    kind of the ``[controller]`` table's controller (``None`` without one),
    whose table the result holds as ``controllers.KIND``: errors found there
    are reported as ``controller.KEY``, the name the user wrote.
    """
    check_document(data)
    task = data.get("task", {})
    for point, angles in (("x0", "theta0"), ("xd", "theta_d")):
        if point in task and angles in task:
            raise ScenarioError(
                f"give the end point task.{point} or the posture task.{angles}, not both",
                field=f"task.{angles}",
            )
    data = dict(data)
    if "base" not in data:
        return data, None
    base_name = data.pop("base")
    if base_name not in REGISTRY:
        raise ScenarioError(
            f"unknown scenario {base_name!r}; registered: {', '.join(REGISTRY)}", field="base"
        )
    base = REGISTRY[base_name]().to_dict()
    for point, angles in (("x0", "theta0"), ("xd", "theta_d")):
        if point in task or angles in task:  # the file's start or target replaces the base's, either form
            base["task"].pop(angles if point in task else point, None)
    if "controller" not in data:
        return merge(base, data), None
    ctrl = data.pop("controller")
    controllers = base.pop("controllers")
    kind = ctrl.get("kind", next(iter(controllers)))
    merged = merge(controllers.get(kind, {}), ctrl)
    data["controllers"] = {kind: merged, **{k: c for k, c in controllers.items() if k != kind}}
    return merge(base, data), kind


def scenario_from_dict(data: Mapping[str, Any], *, name: str | None = None) -> Scenario:
    """Build a validated :class:`Scenario` from nested data (a parsed TOML file).

    ``[controller]`` defines one controller; ``[controllers.KIND]`` tables
    define several. ``base = "NAME"`` starts from a registered scenario, whose
    values the file then overrides. Every value's type is checked against
    :data:`musculo.config.schema.TYPES` before it is used.

    Parameters
    ----------
    data : mapping
        The nested tables and values of a scenario file (``arm``, ``task``,
        ``controller`` or ``controllers``, ``base``, ...), keyed as in TOML.
    name : str, optional
        The scenario's name; default the data's ``name`` (after ``base`` is
        resolved), else ``"custom"``.

    Returns
    -------
    Scenario
        The validated scenario.

    Raises
    ------
    ScenarioError
        For data that is not a table, an unknown key, a table that is not a
        table or a value of the wrong type, naming it; for both ``task.x0``
        and ``task.theta0`` (or ``task.xd`` and ``task.theta_d``), naming the
        angles; for a ``base`` that is not a registered scenario (field
        ``base``).
    ParameterError, GeometryError
        From the checks of the records (a value out of range, a target out
        of reach, ...), naming the field; a key of a ``[controller]`` table
        is named ``controller.KEY``, as the file wrote it.
    """
    resolved, kind = _resolve_base(data)
    try:
        return Scenario(**scenario_fields(resolved, name=name))
    except MusculoError as exc:
        inner = f"controllers.{kind}."
        if kind is not None and exc.field and exc.field.startswith(inner):
            raise exc.at("controller." + exc.field[len(inner) :]) from None
        raise


def load_scenario(name_or_path: str | Path | Scenario) -> Scenario:
    """A registered scenario by name, or a scenario read from a TOML file (UTF-8).

    Parameters
    ----------
    name_or_path : str, Path or Scenario
        A registered name, or the path of a TOML file (UTF-8, a leading
        byte-order mark ignored); a Scenario is returned as it is.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        An unknown name; a path that does not exist, is a folder or is not a
        regular file (``/dev/null``, a pipe); a file that is not UTF-8 or not
        TOML, or nests arrays or tables more than
        :data:`~musculo.config.schema.MAX_NESTING` levels deep (the message
        names the file); any invalid key or value, naming it.
    """
    if isinstance(name_or_path, Scenario):
        return name_or_path
    key = str(name_or_path)
    if key in REGISTRY:
        return REGISTRY[key]()
    path = Path(key)
    if path.suffix.lower() == ".toml" or path.exists():
        if path.is_dir():
            raise ScenarioError(f"scenario {key!r} is a folder, not a TOML file")
        if not path.exists():
            raise ScenarioError(f"scenario file {key!r} does not exist")
        if not path.is_file():
            raise ScenarioError(
                f"scenario {key!r} is not a regular file (a device, a pipe or a socket); give a TOML file"
            )
        try:
            text = path.read_bytes().decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ScenarioError(
                f"{path}: not a UTF-8 text file (byte {exc.start}: {exc.reason}); TOML files are UTF-8"
            ) from None
        text = text.removeprefix("\ufeff")  # a byte-order mark some editors write: not part of the TOML
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            reason = " ".join(str(exc).split())
            raise ScenarioError(f"{path}: not valid TOML: {reason}") from None
        except RecursionError:
            data = None  # tomllib recurses into nested arrays
        if data is None or nesting(data) > MAX_NESTING:
            raise ScenarioError(
                f"{path}: arrays or tables nested too deeply (a scenario nests at most {MAX_NESTING} levels)"
            )
        check_document(data)
        return scenario_from_dict(data, name=data.get("name", path.stem))
    raise ScenarioError(
        f"unknown scenario {key!r}: not a registered name ({', '.join(REGISTRY)}) nor a TOML file"
    )
