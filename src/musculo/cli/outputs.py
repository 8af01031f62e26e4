"""What a command writes: its folder locked first, one run's outputs only, and what Ctrl-C keeps.

* :func:`claimed`: the lock of the folder (or file) a command writes, taken
  before it computes or writes anything, so that a second command on the
  same output is refused at once (``--out: ... is in use``, exit 2); the
  folders it made for the lock are removed again when the command fails.
* :func:`outputs`: a command's own files in its folder; those it does not
  write this time are removed before it writes, so that a folder never holds
  the outputs of two runs (``run --plot`` then ``run``: no old
  ``trajectory.png`` beside the new data).
* :func:`keeps`: what an interruption (Ctrl-C) leaves, said in one line.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from ..files import locked, remove_leftovers

#: What an interruption leaves when the command has written nothing yet.
NOTHING_WRITTEN = "nothing was written"


def keeps(args: argparse.Namespace, what: str) -> None:
    """Say ``what`` an interruption from now on leaves (the line after ``interrupted:``)."""
    args.kept_ = what


def _missing_parents(path: Path) -> list[Path]:
    """The folders above ``path`` that do not exist yet, outermost first."""
    missing = []
    for parent in path.absolute().parents:
        if parent.exists():
            break
        missing.append(parent)
    return missing[::-1]


@contextmanager
def claimed(path: str | Path, *, folder: bool) -> Iterator[Path]:
    """Hold the lock of ``path`` (a folder with ``folder``) while the block runs.

    The lock is :func:`musculo.files.locked`'s ``PATH.lock`` beside it; the
    folders above ``path`` are made for it, and removed again (with ``path``
    itself, if the block made it and left it empty) when the block fails.
    Under the lock, a folder's temporaries left by a killed command
    (:func:`musculo.files.leftovers`) are removed.

    Raises
    ------
    ResultsFileError
        Field ``out``: another process holds the lock.
    """
    path = Path(path)
    made = _missing_parents(path) + ([] if path.exists() else [path.absolute()])
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with locked(path, field="out"):
            if folder:
                remove_leftovers(path)
            yield path
    except BaseException:
        for folder_made in reversed(made):
            try:
                folder_made.rmdir()
            except FileNotFoundError:  # never made: the block failed before it
                continue
            except OSError:  # not empty, or not a folder: kept, and the folders around it
                break
        raise


def outputs(folder: Path, owned: Iterable[str], written: Iterable[str]) -> None:
    """Remove the files of ``owned`` that this run does not write (``written``) from ``folder``.

    Call it under :func:`claimed`, before the first file is written: a run
    stopped half-way then leaves fewer files, never another run's.
    """
    for name in sorted(set(owned) - set(written)):
        (folder / name).unlink(missing_ok=True)
