"""The examples in docstrings run and say what they show."""

import doctest
import importlib
import pkgutil

import pytest

import musculo

MODULES = ["musculo"] + [
    f"musculo.{m.name}" for m in pkgutil.iter_modules(musculo.__path__) if m.name != "__main__"
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    failures, _ = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert failures == 0


def test_the_package_example_is_checked():
    assert doctest.DocTestFinder().find(musculo)[0].examples
