"""The scenario file's reference, read from :mod:`musculo.config.schema` when the site is built.

The directive ``scenario-schema`` writes one table per TOML table of
:data:`musculo.config.schema.TYPES`: every key, the type the loader
expects (``Expect.what``, the words of its error messages), the default of
the record it fills, and the record's own description of the field (its
numpydoc ``Attributes`` or ``Parameters``). Nothing here is typed by hand
but the one-line descriptions of keys that fill no record field, so the
page cannot drift from the loader: a key added to the schema appears, a
key without a description fails the build.
"""

from __future__ import annotations

import dataclasses
import inspect

from docutils import nodes
from docutils.statemachine import StringList
from numpydoc.docscrape import ClassDoc, FunctionDoc
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles

# keys that fill no field of a record: what they are, said once here
_PLAIN = {
    ("", "name"): "A label for the run: one line of printable text (default outputs use a safe form of it).",
    ("", "description"): "Any text describing the scenario.",
    ("", "base"): "A registered scenario (``musculo scenarios``) the file starts from; it changes only what "
    "it names.",
    ("muscles.extra", "noise"): "Signal-dependent noise of the tensions, dimensionless (0 to 1): each "
    "tension alpha_i gets Gaussian noise of standard deviation ``noise * |alpha_i|`` per sample "
    "(SPEC sec. 11).",
    ("muscles.sites", "name"): "The muscle's name (default ``muscleN``).",
    ("muscles.sites", "origin_body"): "The body the origin site is fixed to.",
    ("muscles.sites", "origin"): "The origin site in that body's frame (x along the link, origin at the "
    "body's proximal joint), m.",
    ("muscles.sites", "insertion_body"): "The body the insertion site is fixed to.",
    ("muscles.sites", "insertion"): "The insertion site in that body's frame, m.",
}

#: how each table of ``TYPES`` is written in a file
_HEADINGS = {
    "": "Top level",
    "muscles": "[muscles]: the paper's offsets",
    "muscles.extra": "[muscles]: beside the geometry",
    "muscles.sites": "[[muscles.sites]]",
}


def _records():
    from musculo.config import schema
    from musculo.config.controller import ControllerConfig
    from musculo.config.hill_params import HillMuscles
    from musculo.config.params import Muscle, MuscleGeometry

    records = dict(schema.SECTIONS)
    records.update(controller=ControllerConfig, **{"muscles.hill": HillMuscles, "muscles.sites": Muscle})
    return records, MuscleGeometry.paper


def _described(doc, section: str) -> dict[str, str]:
    """``name -> description`` from a numpydoc section (``a, b : float`` gives both names)."""
    out = {}
    for item in doc[section]:
        for name in item.name.split(","):
            out[name.strip()] = " ".join(" ".join(item.desc).split())
    return out


def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def _default(value) -> str:
    if value is None:
        return "omitted"
    if isinstance(value, tuple):
        value = list(value)
    return f"``{value!r}``".replace("'", '"')


def schema_tables() -> list[str]:
    """The reference as reStructuredText lines."""
    from musculo.config import schema

    records, paper = _records()
    offsets = _described(FunctionDoc(paper), "Parameters")
    paper_defaults = {
        k: p.default for k, p in inspect.signature(paper).parameters.items() if k in schema.PAPER_OFFSETS
    }
    lines = []
    for table, keys in schema.TYPES.items():
        cls = records.get(table)
        about, defaults = {}, {}
        if cls is not None:
            doc = ClassDoc(cls, config={"show_class_members": False})
            about = _described(doc, "Attributes")
            defaults = {
                f.name: f.default for f in dataclasses.fields(cls) if f.default is not dataclasses.MISSING
            }
        if table == "muscles":
            about = offsets
            defaults = paper_defaults
        heading = _HEADINGS.get(table, f"[{table}]")
        lines += [heading, "~" * len(heading), ""]
        if table == "controller":
            lines += ["The same keys make each ``[controllers.KIND]`` table.", ""]
        lines += [".. list-table::", "   :header-rows: 1", "   :widths: 14 22 14 50", ""]
        lines += ["   * - key", "     - expected", "     - default", "     - meaning"]
        for key, expect in keys.items():
            meaning = _PLAIN.get((table, key)) or about.get(key)
            if not meaning:
                raise ValueError(f"musculo_schema: '{table}.{key}' has no description in its record")
            if key in defaults:
                default = _default(defaults[key])
            else:
                default = "required" if table == "muscles.sites" and key != "name" else ""
            lines += [
                f"   * - ``{key}``",
                f"     - {_cell(expect.what)}",
                f"     - {_cell(default)}",
                f"     - {_cell(meaning)}",
            ]
        lines.append("")
    lines += [
        "Also in the schema",
        "~~~~~~~~~~~~~~~~~~",
        "",
        f"- Top-level keys (``TOP_KEYS``): {', '.join(f'``{k}``' for k in sorted(schema.TOP_KEYS))}.",
        "- Tables that hold one record each (``SECTIONS``): "
        + ", ".join(f"``[{k}]`` (:class:`~{v.__module__}.{v.__name__}`)" for k, v in schema.SECTIONS.items())
        + ".",
        "- The paper's offsets a ``[muscles]`` table may give instead of sites (``PAPER_OFFSETS``): "
        + ", ".join(f"``{k}``" for k in schema.PAPER_OFFSETS)
        + ".",
        "",
    ]
    return lines


class ScenarioSchema(SphinxDirective):
    """``.. scenario-schema::``: the tables of :data:`musculo.config.schema.TYPES`."""

    has_content = False

    def run(self):
        import musculo.config.schema as schema

        self.env.note_dependency(schema.__file__)
        container = nodes.section()
        container.document = self.state.document
        text = StringList(schema_tables(), source="musculo.config.schema")
        nested_parse_with_titles(self.state, text, container)
        return container.children


def setup(app):
    app.add_directive("scenario-schema", ScenarioSchema)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
