"""Writing files whole or not at all.

Every file musculo writes goes to a temporary name in the same folder and is
renamed into place (``os.replace``, atomic on POSIX), so a job killed at any
moment leaves either the old file or the new one, never a truncated one that
looks valid.

>>> import tempfile, pathlib
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> write_text(folder / "a.txt", "whole\\n").read_text()
'whole\\n'
>>> sorted(p.name for p in folder.iterdir())  # no temporary left behind
['a.txt']
"""

from __future__ import annotations

import fcntl
import os
import re
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import ResultsFileError

__all__ = [
    "leftovers",
    "leftovers_of",
    "locked",
    "remove_leftovers",
    "replacing",
    "safe_stem",
    "write_bytes",
    "write_text",
]

#: Names :func:`replacing` gives its temporaries: ``.<name>.<8 random>.tmp<suffix>``.
_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}\.tmp(\.[^.]*)?$")


def safe_stem(label: str, default: str = "scenario") -> str:
    """A label (a scenario's name) as one file or folder name that stays where it is put.

    Every run of characters other than ASCII letters, digits, ``-`` and ``_``
    becomes one ``-`` (so ``/``, ``..``, spaces and control characters never
    reach a path), leading and trailing ``-`` are dropped, at most 100
    characters are kept; an empty result is ``default``.

    >>> safe_stem("../../x"), safe_stem("swing-up"), safe_stem("arm 2 / v1.5")
    ('x', 'swing-up', 'arm-2-v1-5')
    """
    stem = re.sub(r"[^A-Za-z0-9_-]+", "-", str(label)).strip("-")[:100].strip("-")
    return stem or default


@contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed to ``path``.

    For writers that take a file name (matplotlib's ``savefig``, pyarrow,
    animation writers): write to the yielded path. On an exception the
    temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp" + path.suffix)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        with open(tmp_path, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp_path, 0o644)
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def leftovers(folder: str | Path) -> list[Path]:
    """Temporaries of :func:`replacing` in ``folder``: what a process killed mid-write leaves.

    They are hidden (their names start with ``.``) and carry ``.tmp`` before the
    suffix, so they never pass for an output; nothing reads them.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if p.is_file() and _TEMPORARY.match(p.name))


def remove_leftovers(folder: str | Path) -> list[Path]:
    """Delete :func:`leftovers` of ``folder`` (call it only where no other process writes); return them."""
    gone = leftovers(folder)
    for p in gone:
        p.unlink(missing_ok=True)
    return gone


def leftovers_of(path: str | Path) -> list[Path]:
    """The temporaries :func:`replacing` made for ``path`` that a killed process left beside it.

    Only those of this one file (``.<name>.<8 random>.tmp<suffix>``); call
    it, and delete them, only while holding :func:`locked` on ``path``, so
    that no other process is writing one of them.
    """
    path = Path(path)
    return [p for p in leftovers(path.parent) if _TEMPORARY.match(p.name).group("name") == path.name]


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; return ``path``."""
    with replacing(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8, line endings as given) to ``path`` atomically; return ``path``."""
    return write_bytes(path, text.encode("utf-8"))


@contextmanager
def locked(path: str | Path, *, field: str = "out") -> Iterator[Path]:
    """Hold an exclusive lock on ``path`` for as long as the block runs.

    The lock is taken on ``path`` + ``".lock"`` (created beside it) with
    ``flock``, so it ends with the process, however it ends. A second process
    asking for the same file is refused at once, naming ``field``. When the
    block ends the lock file is removed, while it is still locked: a process
    that opened it meanwhile finds, once it holds its lock, that the file
    at the path is gone or another one, and locks again the one that is
    there now. So two processes never both believe they hold the lock, and
    no ``.lock`` file is left beside a finished output (a killed process
    leaves one, unlocked, which the next run takes over).

    Raises
    ------
    ResultsFileError
        When another process holds the lock.
    """
    path = Path(path)
    lock = path.with_name(path.name + ".lock")
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise ResultsFileError(
                f"{path} is in use by another process (lock {lock.name}); wait for it to finish", field=field
            ) from None
        except BaseException:
            os.close(fd)
            raise
        if _same_file(fd, lock):
            break
        os.close(fd)  # the holder before us removed the file we opened: lock the one there now
    try:
        yield path
    finally:
        try:
            if _same_file(fd, lock):
                lock.unlink()
        finally:
            os.close(fd)


def _same_file(fd: int, path: Path) -> bool:
    """Whether the open file ``fd`` is still the file at ``path``."""
    try:
        here = os.stat(path)
    except FileNotFoundError:
        return False
    mine = os.fstat(fd)
    return (here.st_dev, here.st_ino) == (mine.st_dev, mine.st_ino)
