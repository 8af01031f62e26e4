"""The surface every result type of musculo has: :class:`ResultProtocol`.

A run (:class:`musculo.Result`), a batch (:class:`musculo.sim.BatchResult`),
an equilibrium, the field's maps, an atlas, a tuning, a stability verdict,
a delay margin and a stability chart all answer the same four calls, so a
script, a notebook or the command line can treat them alike:

* ``summary() -> str``: what it found, in a few lines a person reads;
* ``to_dict() -> dict``: the same, as plain JSON-serialisable values;
* ``save(folder) -> Path``: every file it writes, into ``folder`` (made if
  missing), each written to a temporary name and renamed into place; returns
  ``folder``;
* ``plot(path=None)``: a matplotlib ``Figure`` (no pyplot), also written to
  ``path`` when one is given.

>>> import musculo
>>> from musculo.protocol import ResultProtocol
>>> isinstance(musculo.equilibrium("swing-up"), ResultProtocol)
True
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol, runtime_checkable

__all__ = ["ResultProtocol"]


@runtime_checkable
class ResultProtocol(Protocol):
    """What every result type of musculo answers (see the module docstring)."""

    def summary(self) -> str:
        """A few lines a person reads: what the result found, with units."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """The result as plain JSON-serialisable values."""
        ...

    def save(self, folder: str | Path) -> Path:
        """Write the result's files into ``folder`` (made if missing); returns ``folder``."""
        ...

    def plot(self, path: str | Path | None = None) -> Any:
        """A matplotlib ``Figure`` of the result, written to ``path`` when given."""
        ...
