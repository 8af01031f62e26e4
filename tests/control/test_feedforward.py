"""The feed-forward's check of a push: the tolerance and the verdict, as numpy's reductions give them."""

import math
import random

import numpy as np
import pytest

from musculo.control.feedforward import _pushing


def numpys(uf: np.ndarray) -> tuple[bool, float]:
    tol = 1e-9 * max(1.0, float(np.abs(uf).max()))
    return bool(np.any(uf < -tol)), tol


def test_the_push_check_gives_numpys_verdict_and_tolerance_to_the_bit():
    rng = random.Random(5)
    specials = (0.0, -0.0, 1e-12, -1e-12, 1e-300, math.inf, -math.inf, math.nan, 5e8, -5e8)
    cases = [np.array([200.0, 100.0, -2.1e-7, 50.0]), np.array([200.0, -1.9e-7, 50.0])]  # either side of tol
    for _ in range(2000):
        n = rng.randint(1, 9)
        draw = [rng.uniform(-1, 1) * 10 ** rng.uniform(-12, 3) for _ in range(n)]
        cases.append(np.array([rng.choice(specials) if rng.random() < 0.15 else x for x in draw]))
    verdicts = set()
    for uf in cases:
        mine, theirs = _pushing(uf), numpys(uf)
        assert mine[0] == theirs[0] and mine[1].hex() == theirs[1].hex(), uf
        verdicts.add(mine[0])
    assert verdicts == {True, False}
    assert _pushing(cases[0])[0] and not _pushing(cases[1])[0]
    with pytest.raises(ValueError):  # as numpy: no tensions, no largest
        _pushing(np.array([]))
