"""The scenario file's schema: TOML tables to validated records.

A scenario file (or the nested dict of :meth:`musculo.Scenario.to_dict`) has
the top-level keys :data:`TOP_KEYS`; each table becomes one record.
:data:`TYPES` holds the expected type of every key (a number, a pair of
numbers, a whole number, one of a few strings, ...), and
:func:`check_document` checks a parsed file against it, as the user wrote it
(before ``base =`` is resolved), before any value is used: a wrong type is
refused naming the key as typed (``controller.gamma``,
``muscles.sites[2].origin``), booleans are never numbers. The records then
check ranges. ``base = "NAME"`` is resolved by :mod:`musculo.config.load`.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from ..errors import MusculoError, ScenarioError
from .checks import choices, show
from .controller import ACTIVATIONS, KINDS, SATURATIONS, ControllerConfig
from .hill_params import HillMuscles
from .params import BODIES, WRITABLE_ESTIMATES, ArmParameters, Estimate, Muscle, MuscleGeometry
from .task import SimSettings, Task

__all__ = [
    "MAX_NESTING",
    "PAPER_OFFSETS",
    "SECTIONS",
    "TOP_KEYS",
    "TYPES",
    "Expect",
    "check_document",
    "merge",
    "nesting",
    "scenario_fields",
]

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


def _number(v) -> bool:
    """A real number a float can hold; never a boolean (TOML's ``true`` is not 1.0)."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        return False
    try:
        float(v)
    except OverflowError:  # an integer beyond the range of a float
        return False
    return True


def _numbers(v, n: int) -> bool:
    if isinstance(v, np.ndarray):
        v = v.tolist() if v.ndim == 1 else None
    return isinstance(v, (list, tuple)) and len(v) == n and all(map(_number, v))


@dataclass(frozen=True)
class Expect:
    """The type a key's value must have: ``what`` names it in messages, ``test`` checks it."""

    what: str
    test: Callable[[Any], bool]

    def check(self, field: str, value) -> None:
        """Raise :class:`ScenarioError` naming ``field`` unless ``value`` is of this type."""
        if not self.test(value):
            raise ScenarioError(f"expected {self.what}, got {show(value)}", field=field)


def _choice(options: tuple[str, ...]) -> Expect:
    return Expect(choices(options), lambda v: isinstance(v, str) and v in options)


NUMBER = Expect("a number", _number)
#: ``alpha_max``: a number; inf (or None from Python) means no limit.
OPTIONAL_NUMBER = Expect("a number (inf: no limit)", lambda v: v is None or _number(v))
PAIR = Expect("two numbers", lambda v: _numbers(v, 2))
WHOLE = Expect("a whole number", lambda v: _number(v) and math.isfinite(float(v)) and float(v).is_integer())
STRING = Expect("a string", lambda v: isinstance(v, str))
OFFSETS = Expect("a number or 4 numbers (m)", lambda v: _number(v) or _numbers(v, 4))
ONE_OR_EACH = Expect(
    "a number or one per muscle",
    lambda v: _number(v) or (isinstance(v, list) and bool(v) and all(map(_number, v))),
)
PAIR_OR_EACH = Expect(
    "two numbers or one pair per muscle",
    lambda v: _numbers(v, 2) or (isinstance(v, list) and bool(v) and all(_numbers(p, 2) for p in v)),
)
PAIRS = Expect(
    "one [lo, hi] pair per muscle", lambda v: isinstance(v, list) and all(_numbers(p, 2) for p in v)
)

#: ``estimate.com``: two numbers, or (a MuJoCo model's) two [x, y, z] points.
COM = Expect(
    "two numbers, or two [x, y, z] points (m)",
    lambda v: _numbers(v, 2) or (isinstance(v, list) and len(v) == 2 and all(_numbers(p, 3) for p in v)),
)

ANY = Expect("a value", lambda v: True)
#: Expected types read from a record's annotations, for fields the table below does not name.
_BY_ANNOTATION = {
    "float": NUMBER,
    "float | None": OPTIONAL_NUMBER,
    "int": WHOLE,
    "str": STRING,
    "str | None": STRING,
    "tuple[float, float]": PAIR,
}


def _typed(cls, explicit: dict[str, Expect]) -> dict[str, Expect]:
    """``explicit`` for the fields it names, the annotation's type for the others (in field order)."""
    return {
        f.name: explicit.get(f.name, _BY_ANNOTATION.get(str(f.type), ANY))
        for f in fields(cls)
        if f.metadata.get("file", True)  # a record's bookkeeping is no key of the file
    }


#: The expected type of every key, table by table (``controller`` also stands
#: for each ``[controllers.KIND]`` table; ``muscles.sites`` for each site). A
#: record's field not named here is typed from its annotation.
TYPES: dict[str, dict[str, Expect]] = {
    "": {"name": STRING, "description": STRING, "base": STRING},
    "task": _typed(Task, {"x0": PAIR, "xd": PAIR, "duration": NUMBER, "theta0": PAIR, "theta_d": PAIR}),
    "arm": _typed(
        ArmParameters,
        {
            "length": PAIR,
            "mass": PAIR,
            "com": PAIR,
            "inertia": PAIR,
            "viscosity": PAIR,
            "gravity": NUMBER,
        },
    ),
    "estimate": _typed(
        Estimate,
        {
            "mass": PAIR,
            "com": COM,
            "length": PAIR,
            "muscles": Expect("a table", lambda v: isinstance(v, Mapping)),
            "mass_scale": PAIR,
        },
    ),
    "sim": _typed(
        SimSettings, {"control_period": NUMBER, "substeps": WHOLE, "max_speed": NUMBER, "seed": WHOLE}
    ),
    "controller": _typed(
        ControllerConfig,
        {
            "kind": _choice(KINDS),
            "gamma": NUMBER,
            "kp": PAIR,
            "kv": PAIR,
            "ki": PAIR,
            "delay": NUMBER,
            "alpha_max": OPTIONAL_NUMBER,
            "saturation": _choice(SATURATIONS),
            "activation": _choice(ACTIVATIONS),
            "internal_force": Expect(
                '"auto" or one number per muscle (N)',
                lambda v: v == "auto" or (isinstance(v, list) and len(v) >= 3 and all(map(_number, v))),
            ),
            "camera_period": NUMBER,
            "camera_noise": NUMBER,
            "camera_velocity_noise": NUMBER,
        },
    ),
    "muscles": {key: OFFSETS for key in PAPER_OFFSETS},
    #: keys of ``[muscles]`` beside the geometry: the noise of the tensions (SPEC sec. 11)
    "muscles.extra": {"noise": NUMBER},
    "muscles.hill": {
        "force": ONE_OR_EACH,
        "lengthrange": PAIRS,
        "range": PAIR_OR_EACH,
        "lmin": ONE_OR_EACH,
        "lmax": ONE_OR_EACH,
        "vmax": ONE_OR_EACH,
        "fpmax": ONE_OR_EACH,
        "fvmax": ONE_OR_EACH,
        "timeconst": PAIR_OR_EACH,
    },
    "muscles.sites": {
        "name": STRING,
        "origin_body": _choice(BODIES),
        "origin": PAIR,
        "insertion_body": _choice(BODIES),
        "insertion": PAIR,
    },
}


def _table(value, field: str) -> Mapping:
    if isinstance(value, list) and value and all(isinstance(v, Mapping) for v in value):
        raise ScenarioError(
            f"expected a table, got an array of tables ([[{field}]]); "
            + (
                "write [controller], or [controllers.KIND] tables"
                if field == "controllers"
                else f"write [{field}] once"
            ),
            field=f"[{field}]",
        )
    if not isinstance(value, Mapping):
        raise ScenarioError(f"expected a table, got {show(value)}", field=f"[{field}]")
    return value


def _check_table(data, where: str, types: Mapping[str, Expect], hint: str | None = None) -> None:
    """Every key of the table ``where`` known and of its type; ``hint`` lists what is allowed."""
    for key, value in _table(data, where).items():
        if key not in types:
            allowed = hint or f"allowed in [{where}]: {', '.join(types)}"
            raise ScenarioError(f"unknown key '{where}.{key}'; {allowed}")
        types[key].check(f"{where}.{key}", value)


#: The deepest nesting of tables and arrays a scenario may have: the deepest a
#: scenario needs is 5 (``estimate.muscles.sites[i].origin = [x, y]``); a
#: deeper file is refused before its values are read.
MAX_NESTING = 16


def nesting(data: Any) -> int:
    """How deeply tables and arrays nest in ``data`` (a number or string: 0), counted without recursion."""
    deepest = 0
    todo = [(data, 0)]
    while todo:
        value, depth = todo.pop()
        if isinstance(value, Mapping):
            children = value.values()
        elif isinstance(value, (list, tuple)):
            children = value
        else:
            continue
        deepest = max(deepest, depth + 1)
        if deepest > MAX_NESTING:
            return deepest
        todo.extend((child, depth + 1) for child in children)
    return deepest


def check_document(data: Any) -> None:
    """Check a parsed scenario file's structure and the type of every value, before any is used.

    Keys are named as written: ``controller.gamma`` in a ``[controller]``
    table, ``controllers.proposed.gamma`` in ``[controllers.proposed]``.
    ``base`` may be present (a string); ranges are the records' to check.

    Raises
    ------
    ScenarioError
        For the first unknown key, table that is not a table, or value of the
        wrong type, naming it; for tables and arrays nested more than
        :data:`MAX_NESTING` levels deep (``field`` ``"scenario"``).
    """
    if not isinstance(data, Mapping):
        raise ScenarioError("expected a table at the top level", field="scenario")
    if nesting(data) > MAX_NESTING:
        raise ScenarioError(
            f"arrays or tables nested too deeply (a scenario nests at most {MAX_NESTING} levels)",
            field="scenario",
        )
    for key in data:
        if key not in TOP_KEYS:
            raise ScenarioError(
                f"unknown key '{key}' at the top level; allowed: {', '.join(sorted(TOP_KEYS))}"
            )
    for key, expect in TYPES[""].items():
        if key in data:
            expect.check(key, data[key])
    if "controller" in data and "controllers" in data:
        raise ScenarioError(
            "cannot stand beside [controllers.KIND] tables: rename it [controllers.KIND] for its kind "
            "(e.g. [controllers.proposed]), or keep [controller] alone",
            field="[controller]",
        )
    for key, cls in SECTIONS.items():
        if key in data:
            _check_table(data[key], key, TYPES[key] if key in TYPES else _typed(cls, {}))
    if "controller" in data:
        _check_table(data["controller"], "controller", TYPES["controller"])
    if "controllers" in data:
        table = _table(data["controllers"], "controllers")
        if not table:
            raise ScenarioError("expected tables [controllers.KIND]", field="[controllers]")
        for kind, ctrl in table.items():
            if kind not in KINDS:
                raise ScenarioError(f"unknown key 'controllers.{kind}'; controller kinds: {', '.join(KINDS)}")
            _check_table(ctrl, f"controllers.{kind}", TYPES["controller"])
    if "muscles" in data:
        _check_muscles(data["muscles"], "muscles")
    if "estimate" in data and "muscles" in data["estimate"]:
        _check_muscles(data["estimate"]["muscles"], "estimate.muscles")


def _check_muscles(data, table: str) -> None:
    """A ``[muscles]`` table (or the controller's ``[estimate.muscles]``): sites, or the paper offsets.

    ``[muscles]`` may also hold the ``hill`` table of Hill-type muscles (SPEC sec. 4b).
    """
    muscles = dict(_table(data, table))
    if table == "muscles" and "hill" in muscles:
        _check_table(muscles.pop("hill"), "muscles.hill", TYPES["muscles.hill"])
    if table == "muscles":
        for key, expect in TYPES["muscles.extra"].items():
            if key in muscles:
                expect.check(f"muscles.{key}", muscles.pop(key))
    if "sites" in muscles:
        if set(muscles) - {"sites"}:
            raise ScenarioError(
                f"give either 'sites' or the paper offsets {PAPER_OFFSETS}, not both", field=f"[{table}]"
            )
        sites = muscles["sites"]
        if not isinstance(sites, list):
            raise ScenarioError(f"expected a list of tables, got {show(sites)}", field=f"{table}.sites")
        for i, site in enumerate(sites):
            where = f"{table}.sites[{i}]"
            _check_table(site, where, TYPES["muscles.sites"], f"allowed: {', '.join(_SITE_KEYS)}")
            missing = [k for k in _SITE_KEYS if k not in site and k != "name"]
            if missing:
                raise ScenarioError(f"missing {', '.join(missing)}", field=where)
    else:
        also = "hill, noise, " if table == "muscles" else ""
        hint = f"allowed in [{table}]: {also}sites, or {', '.join(PAPER_OFFSETS)} (m)"
        _check_table(muscles, table, TYPES["muscles"], hint)


def _build(cls, section: str, data: Mapping):
    """The record of one table that :func:`check_document` has passed."""
    values = dict(data)
    if cls is SimSettings:
        for key in ("substeps", "seed"):
            if key in values:
                values[key] = int(values[key])  # a whole number, maybe written 2.0
    if cls is ControllerConfig and "alpha_max" in values and values["alpha_max"] is not None:
        if isinstance(values["alpha_max"], float) and math.isinf(values["alpha_max"]):
            values["alpha_max"] = None  # alpha_max = inf means no limit
    if cls is ControllerConfig and values.get("saturation") == "clip" and values.get("alpha_max") is None:
        raise ScenarioError(
            '"clip" clips nothing without a tension limit: set alpha_max (N), or remove saturation',
            field=f"{section}.saturation",
        )
    try:
        return cls(**values)
    except MusculoError as exc:
        # the record names its own fields ``controller.KEY``; in the file
        # they sit under this section
        if cls is ControllerConfig and exc.field and exc.field.startswith("controller."):
            raise exc.at(section + exc.field[len("controller") :]) from None
        raise


def _sites(sites: list, table: str = "muscles") -> MuscleGeometry:
    out = []
    for i, site in enumerate(sites):
        where = f"{table}.sites[{i}]"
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


def _hill(data: Mapping) -> HillMuscles:
    """The record of a checked ``[muscles.hill]`` table (SPEC sec. 4b)."""
    return _build(HillMuscles, "muscles.hill", data)


def _muscles(data: Mapping, length1: float, table: str = "muscles") -> MuscleGeometry | None:
    """A checked ``[muscles]`` or ``[estimate.muscles]`` table: sites, or paper offsets about ``length1``.

    Its ``hill`` and ``noise`` keys aside; None when nothing but those is given (the paper's geometry).
    """
    data = {k: v for k, v in data.items() if k not in ("hill", *TYPES["muscles.extra"])}
    if not data:
        return None
    if "sites" in data:
        return _sites(data["sites"], table)
    try:
        return MuscleGeometry.paper(length1=length1, **data)
    except MusculoError as exc:
        # the offsets name themselves ``muscles.KEY``; in [estimate.muscles] they are ``estimate.muscles.KEY``
        if table != "muscles" and exc.field and exc.field.startswith("muscles."):
            raise exc.at(table + exc.field[len("muscles") :]) from None
        raise


def _controllers(data: Mapping) -> tuple[ControllerConfig, ...]:
    if "controller" in data:
        return (_build(ControllerConfig, "controller", data["controller"]),)
    if "controllers" not in data:
        return (ControllerConfig(),)
    ctrls = []
    for kind, ctrl in data["controllers"].items():
        if ctrl.get("kind", kind) != kind:
            raise ScenarioError(
                f"must be {show(kind)}, got {show(ctrl['kind'])}", field=f"controllers.{kind}.kind"
            )
        ctrls.append(_build(ControllerConfig, f"controllers.{kind}", {**ctrl, "kind": kind}))
    return tuple(ctrls)


def scenario_fields(data: Mapping[str, Any], *, name: str | None = None) -> dict[str, Any]:
    """The keyword arguments of :class:`musculo.Scenario` for one parsed file (no ``base``).

    Raises
    ------
    MusculoError
        Naming the first key that is unknown, of the wrong type or out of range.
    """
    check_document(data)
    if "base" in data:
        raise ScenarioError("is resolved when a file is loaded (musculo.load_scenario)", field="base")
    tables = {key: data.get(key, {}) for key in SECTIONS}
    believed = None
    if "muscles" in tables["estimate"]:
        tables["estimate"] = dict(tables["estimate"])
        believed = tables["estimate"].pop("muscles")
    sections = {key: _build(cls, key, tables[key]) for key, cls in SECTIONS.items()}
    # what the [estimate] table names is written, even where it equals Table 3
    named = frozenset(k for k in WRITABLE_ESTIMATES if k in tables["estimate"])
    if named:
        sections["estimate"] = replace(sections["estimate"], written=sections["estimate"].written | named)
    if believed is not None:
        # the paper offsets are placed about the link length the controller believes
        est = sections["estimate"]
        length1 = (est.length or sections["arm"].length)[0]
        sections["estimate"] = replace(est, muscles=_muscles(believed, length1, "estimate.muscles"))
    return dict(
        name=name or data.get("name", "custom"),
        description=data.get("description", ""),
        controllers=_controllers(data),
        muscles=_muscles(data["muscles"], sections["arm"].length[0]) if "muscles" in data else None,
        hill=_hill(data["muscles"]["hill"]) if "hill" in data.get("muscles", {}) else None,
        muscle_noise=data.get("muscles", {}).get("noise", 0.0),
        **sections,
    )


def merge(base: dict, over: Mapping) -> dict:
    """``over`` laid on ``base`` table by table.

    A ``muscles`` table replaces the base's whole, unless it holds only a
    ``hill`` table and a ``noise``, which then replace the base's alone.
    """
    out = copy.deepcopy(base)
    for key, value in over.items():
        if key == "muscles" and isinstance(value, Mapping) and value and set(value) <= {"hill", "noise"}:
            out.setdefault("muscles", {})
            if isinstance(out["muscles"], dict):
                for part in value:
                    out["muscles"][part] = copy.deepcopy(value[part])
                continue
        if isinstance(value, Mapping) and isinstance(out.get(key), dict) and key != "muscles":
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out
