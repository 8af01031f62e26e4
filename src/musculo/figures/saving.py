"""Writing a figure: the PNG of ``Figure.savefig``, its constrained layout computed once.

:func:`write_png` writes a figure to a PNG file whole or not at all: the
field, stability, atlas and Hill-type figures are written with it.

``savefig`` on a figure with a constrained layout draws it twice: once
without rendering, so that the layout is right, then for real, and each draw
lays the figure out again (two passes over every axes' ticks and labels).
:func:`savefig` lays it out once and then renders it once, which writes the
same PNG, byte for byte, in some four fifths of the time.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib import rcParams
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.layout_engine import ConstrainedLayoutEngine

from ..files import replacing

__all__ = ["savefig", "write_png"]

#: The formats drawn by Agg, whose layout is the one :func:`savefig` computes.
_RASTER = frozenset({"png"})


def savefig(fig: Figure, target: Any, **kwargs) -> None:
    """``fig.savefig(target, **kwargs)``, with a constrained layout computed once for a PNG.

    Any other figure (one drawn by another renderer than Agg, whose text it would be laid out
    with), format or a ``bbox_inches`` goes to ``fig.savefig`` as it is.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure to write; its layout engine and resolution are as they were afterwards.
    target : str, path or file-like
        Where ``savefig`` writes it.
    **kwargs
        ``savefig``'s own keywords; ``format`` (``"png"``) and ``dpi`` are those of the file.
    """
    engine = fig.get_layout_engine()
    fmt = str(kwargs.get("format") or "").lower()
    if (
        not isinstance(engine, ConstrainedLayoutEngine)
        or not isinstance(fig.canvas, FigureCanvasAgg)
        or fmt not in _RASTER
        or kwargs.get("bbox_inches", rcParams["savefig.bbox"]) is not None
        or getattr(fig, "_layout_engine", None) is not engine
    ):
        fig.savefig(target, **kwargs)
        return
    dpi = kwargs.get("dpi", rcParams["savefig.dpi"])
    dpi = fig.dpi if dpi in (None, "figure") else float(dpi)
    shown = fig.dpi
    fig.set_dpi(dpi)  # laid out at the resolution it is written at, as savefig does
    try:
        if fig.axes:
            try:
                engine.execute(fig)
            except ValueError:  # as Figure.draw: a figure too small for its layout keeps it as it is
                pass
    finally:
        fig.set_dpi(shown)
    fig._layout_engine = None  # the positions are set: this draw keeps them
    try:
        fig.savefig(target, **kwargs)
    finally:
        fig._layout_engine = engine


def write_png(fig: Figure, path: str | Path, *, dpi: float | None = 120) -> None:
    """Write ``fig`` to ``path`` as a PNG, whole or not at all (:func:`musculo.files.replacing`).

    The format is PNG whatever the file's name; its folder must exist.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure to write (:func:`savefig`).
    path : str or Path
        The file; an existing one is replaced only once the new one is complete.
    dpi : float or None, default 120
        Resolution, dots per inch; None: ``savefig``'s own default (the figure's).
    """
    with replacing(path) as tmp:
        savefig(fig, tmp, format="png", **({} if dpi is None else {"dpi": dpi}))
