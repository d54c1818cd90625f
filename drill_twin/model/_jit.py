"""numba compilation of the stepping kernel (cached on disk, GIL released).

The kernel is plain Python that numba compiles; `NUMBA_DISABLE_JIT=1` runs the same code uncompiled,
which is how the benchmark measures what the compiler buys.
"""
from numba import njit as _njit

__all__ = ['njit']


def njit(function):
    """Compile `function` in nopython mode, cached, releasing the GIL."""
    return _njit(cache=True, nogil=True)(function)
