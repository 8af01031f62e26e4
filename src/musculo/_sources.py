"""The digest of musculo's compiled sources, read without loading numba.

numba checks a cached function against its own source file only; musculo's
kernels inline functions from several modules, so its caches are judged
against every compiled module at once (:func:`compiled_digest`): the
package's numba cache is dropped when the digest changes
(:mod:`musculo._jit`), and what a first run knows to be compiled is
remembered with it (:mod:`musculo.cli.first_run`).
"""

from __future__ import annotations

import functools
import hashlib
import re
from pathlib import Path

__all__ = ["PACKAGE", "compiled_digest", "package_digest"]

#: The package's folder.
PACKAGE = Path(__file__).parent
# a module whose code numba compiles imports the decorator from this module
_JIT_IMPORT = re.compile(rb"^from \.+_jit import jit", re.MULTILINE)


def compiled_digest(package: Path = PACKAGE) -> str:
    """The SHA-256 (hex) of every module of ``package`` whose code numba compiles, with its path."""
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        text = path.read_bytes()
        if _JIT_IMPORT.search(text) or path == package / "_jit.py":
            digest.update(path.relative_to(package).as_posix().encode() + b"\0" + text)
    return digest.hexdigest()


@functools.cache
def package_digest() -> str:
    """:func:`compiled_digest` of this package, read once per process.

    The modules this process compiled or loaded are those it imported: reading
    the package again for every run (a few dozen milliseconds) would say nothing newer.
    """
    return compiled_digest(PACKAGE)
