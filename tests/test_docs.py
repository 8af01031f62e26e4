"""The examples in docstrings and in the README run and say what they show."""

import doctest
import importlib
import pkgutil
import re
from pathlib import Path

import pytest

import musculo

README = Path(__file__).resolve().parents[1] / "README.md"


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


def readme_python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def test_readme_python_blocks_run(tmp_path, monkeypatch):
    """The README's ```python blocks run as they stand, in order, in one namespace, in a fresh folder."""
    blocks = readme_python_blocks()
    assert blocks
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(README), "exec"), namespace)
