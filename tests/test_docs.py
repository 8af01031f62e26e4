"""The examples in docstrings, in the README and in the pages of docs/ run and say what they show."""

import doctest
import importlib
import pkgutil
import re
from pathlib import Path

import pytest

import musculo

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: the README and every page of the manual (docs/SPEC.md is the specification, not a page of examples)
PAGES = [
    README,
    *sorted(p for p in (ROOT / "docs").rglob("*.md") if p.name != "SPEC.md" and "_build" not in p.parts),
]


def _modules_with_examples():
    names = ["musculo"] + [
        m.name for m in pkgutil.walk_packages(musculo.__path__, "musculo.") if not m.name.endswith("__main__")
    ]
    finder = doctest.DocTestFinder()
    found = []
    for name in names:
        module = importlib.import_module(name)
        if any(t.examples for t in finder.find(module) if t.filename == getattr(module, "__file__", None)):
            found.append(name)
    return found


MODULES = _modules_with_examples()


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    failures, tried = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert tried > 0 and failures == 0


def test_the_package_and_its_layers_carry_examples():
    assert {"musculo", "musculo.figures.plots", "musculo.sweep.grid"} <= set(MODULES)


def python_blocks(page: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", page.read_text(encoding="utf-8"), flags=re.S)


def test_the_readme_and_the_pages_carry_python_examples():
    with_blocks = {p.relative_to(ROOT).as_posix() for p in PAGES if python_blocks(p)}
    assert {
        "README.md",
        "docs/getting-started.md",
        "docs/tutorials/lab-and-learning.md",
        "docs/analyses/field.md",
        "docs/analyses/stability.md",
        "docs/analyses/sweeps.md",
    } <= with_blocks


@pytest.mark.parametrize(
    "page", [p for p in PAGES if python_blocks(p)], ids=lambda p: p.relative_to(ROOT).as_posix()
)
def test_python_blocks_run(page, tmp_path, monkeypatch):
    """A page's ```python blocks run as they stand, in order, in one namespace, in a fresh folder."""
    blocks = python_blocks(page)
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(page), "exec"), namespace)
