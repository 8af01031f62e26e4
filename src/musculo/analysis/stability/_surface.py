"""What every result of the stability analysis offers besides its numbers: plain data, files, figures.

One place for the three things each result type does alike: its values as
plain JSON data (:func:`plain`), its file written atomically into a folder
(:func:`save_text`), and its figure drawn by :mod:`musculo.figures.stability`
(:func:`draw`: the one import of the figures layer, made when a figure is asked
for).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...files import write_text

__all__ = ["draw", "plain", "save_text", "seconds"]


def plain(v):
    """``v`` as JSON data: arrays as lists, complex numbers as [re, im], a float not finite as None."""
    if isinstance(v, np.ndarray):
        if np.iscomplexobj(v):
            return [[float(c.real), float(c.imag)] for c in v.ravel()]
        return v.tolist()
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    if isinstance(v, complex):
        return [v.real, v.imag]
    if isinstance(v, tuple):
        return [plain(x) for x in v]
    if isinstance(v, dict):
        return {k: plain(x) for k, x in v.items()}
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def save_text(folder: str | Path, name: str, text: str) -> Path:
    """Write ``text`` to ``folder / name`` atomically (the folder created); return the folder."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / name, text)
    return out


def draw(name: str, value, path: str | Path | None):
    """The figure of ``value`` by :mod:`musculo.figures.stability`'s function ``name``, saved at ``path``."""
    from ...figures import stability as figures

    return getattr(figures, name)(value, path=path)


def seconds(samples: int, period: float) -> float:
    """``samples`` control periods of ``period`` s, in s to 12 digits: 565 x 0.001 s is 0.565 s."""
    return float(f"{samples * period:.12g}")
