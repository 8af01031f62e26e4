"""The one decorator every compiled function of musculo uses.

``cache=True`` stores the machine code next to the sources, so a second process
does not compile again. ``error_model="numpy"`` lets a division by zero give
inf/nan (which the simulator reports as divergence) instead of raising inside
compiled code. ``fastmath`` stays off: results are bit-for-bit those of the
same functions run as plain Python (``NUMBA_DISABLE_JIT=1``), which a test
checks.
"""

from numba import njit

__all__ = ["jit"]


def jit(func=None, **options):
    options.setdefault("cache", True)
    options.setdefault("error_model", "numpy")
    options.setdefault("nogil", True)
    if func is None:
        return lambda f: njit(**options)(f)
    return njit(**options)(func)
