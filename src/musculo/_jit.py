"""The one decorator every compiled function of musculo uses.

``cache=True`` stores the machine code next to the sources, so a second process
does not compile again. ``error_model="numpy"`` lets a division by zero give
inf/nan (which the simulator reports as divergence) instead of raising inside
compiled code. ``fastmath`` stays off: results are bit-for-bit those of the
same functions run as plain Python (``NUMBA_DISABLE_JIT=1``), which a test
checks.

numba checks a cached function against its own source file only, but the
kernel inlines functions from several modules in several folders: after an
edit of, say, ``physics/muscles.py`` alone, the cached kernel in
``sim/_loop.py`` would still hold the old physics. So on import every cache
of the package (each folder's ``__pycache__``) is dropped whenever any
compiled module's source, in any folder, has changed since it was written
(:func:`_drop_stale_cache`).
"""

from __future__ import annotations

import warnings
from pathlib import Path

from numba import njit
from numba.core.errors import NumbaIRAssumptionWarning

from ._sources import PACKAGE, compiled_digest, package_digest
from .files import write_text

__all__ = ["cache_index", "cached_signatures", "jit"]

_STAMP = "musculo-sources.sha256"


def _drop_stale_cache(package: Path = PACKAGE) -> bool:
    """Delete the package's numba cache if the compiled sources changed; True if it did.

    Failures (a read-only installation) are ignored: numba then caches
    elsewhere or not at all, which is slower but never wrong. This package's
    digest is the one the process reads once (:func:`musculo._sources.package_digest`).
    """
    digest = package_digest() if package == PACKAGE else compiled_digest(package)
    stamp = package / "__pycache__" / _STAMP
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        for pattern in ("*.nbi", "*.nbc"):
            for f in package.rglob(f"__pycache__/{pattern}"):
                f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        write_text(stamp, digest)
    except OSError:
        return False
    return True


_drop_stale_cache()

# numba's own pedantic check of its SSA pass, which flags names its inliner made for
# the MuJoCo loop's nested helpers (the code is right; it asks for a bug report)
warnings.filterwarnings(
    "ignore", message=r"(?s).*variable '.*' is not in scope", category=NumbaIRAssumptionWarning
)


def jit(func=None, **options):
    options.setdefault("cache", True)
    options.setdefault("error_model", "numpy")
    options.setdefault("nogil", True)
    if func is None:
        return lambda f: njit(**options)(f)
    return njit(**options)(func)


# numba names no public way to ask what its cache holds; these two read its layout, and
# answer None / nothing where it is not the one read here (or the function has no cache)


def cache_index(dispatcher) -> Path | None:
    """The numba cache's index file of the compiled function ``dispatcher``, if it exists."""
    try:
        index = Path(dispatcher._cache._cache_file._index_path)
    except Exception:
        return None
    return index if index.is_file() else None


def cached_signatures(dispatcher) -> list[str]:
    """The signatures (as numba prints them) numba's cache holds compiled for ``dispatcher``."""
    try:
        return [str(key[0]) for key in dispatcher._cache._cache_file._load_index()]
    except Exception:
        return []
