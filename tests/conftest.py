"""Fixtures shared by the whole suite."""

import pytest

import musculo
from musculo.config import REGISTRY


@pytest.fixture(scope="session")
def paper_runs():
    """Every registered scenario with each of its controllers, simulated once per session.

    A dict ``{(scenario, kind): Result}``; tests must not modify the results.
    """
    runs = {}
    for name, factory in REGISTRY.items():
        for kind in factory().controller_kinds:
            runs[name, kind] = musculo.simulate(name, kind)
    return runs
