"""Every public function and class has numpydoc sections, so that the API reference says what each takes.

The public API is ``musculo.__all__``, the ``__all__`` of each subpackage and
the public functions of the figures' modules. A function has ``Parameters``
(when it takes any), ``Returns`` (unless it returns None) and ``Raises`` (when
its body raises); a class has ``Parameters`` or ``Attributes``.
"""

import ast
import functools
import importlib
import inspect
import pkgutil
import re
import textwrap

import pytest

PACKAGES = [
    "musculo",
    "musculo.config",
    "musculo.control",
    "musculo.run",
    "musculo.sim",
    "musculo.mujoco",
    "musculo.sweep",
    "musculo.analysis",
    "musculo.analysis.stability",
]


@functools.cache
def public() -> dict:
    """Every public function and class, by its defining module and name, each once."""
    seen = {}
    for name in PACKAGES:
        module = importlib.import_module(name)
        for attr in module.__all__:
            obj = getattr(module, attr)
            if inspect.isfunction(obj) or inspect.isclass(obj):
                seen.setdefault(f"{obj.__module__}.{obj.__qualname__}", obj)
    figures = importlib.import_module("musculo.figures")
    for info in pkgutil.iter_modules(figures.__path__):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"musculo.figures.{info.name}")
        for attr, obj in vars(module).items():
            if not attr.startswith("_") and inspect.isfunction(obj) and obj.__module__ == module.__name__:
                seen.setdefault(f"{obj.__module__}.{obj.__qualname__}", obj)
    return seen


def sections(doc: str) -> set[str]:
    """The numpydoc section titles of ``doc``: a line followed by a line of dashes as long."""
    lines = inspect.cleandoc(doc or "").splitlines()
    return {
        a.strip()
        for a, b in zip(lines, lines[1:], strict=False)
        if a.strip() and re.fullmatch(r"-{3,}", b.strip()) and len(b.strip()) == len(a.strip())
    }


def raises(fn) -> bool:
    """Whether the body of ``fn`` itself has a ``raise`` of an exception."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    return any(isinstance(n, ast.Raise) and n.exc is not None for n in ast.walk(tree.body[0]))


def missing(obj) -> list[str]:
    have = sections(obj.__doc__)
    if inspect.isclass(obj):
        return [] if have & {"Parameters", "Attributes"} else ["Parameters or Attributes"]
    signature = inspect.signature(obj)
    out = []
    if [p for p in signature.parameters if p not in ("self", "cls")] and "Parameters" not in have:
        out.append("Parameters")
    if signature.return_annotation not in (None, "None") and not have & {"Returns", "Yields"}:
        out.append("Returns")
    if raises(obj) and "Raises" not in have:
        out.append("Raises")
    return out


def test_the_section_reader_reads_numpydoc():
    doc = """Summary.

    Parameters
    ----------
    x : float
        In m.

    Returns
    -------
    float
    """
    assert sections(doc) == {"Parameters", "Returns"}
    assert sections("Summary.\n\nParameters\n---\n") == set()  # the dashes must be as long


@pytest.mark.parametrize("name", sorted(public()))
def test_every_public_name_has_its_numpydoc_sections(name):
    assert missing(public()[name]) == [], name


def test_the_public_api_is_what_the_reference_documents():
    names = public()
    assert len(names) > 100
    assert "musculo.run.plant.Plant" in names and "musculo.run.simulation.simulate" in names
    assert "musculo.figures.plots.plot_results" in names
