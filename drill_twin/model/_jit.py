"""numba compilation of the stepping kernels: cached on disk, keyed on the model's sources.

numba's own cache checks only the source file of the cached function (numba issue 1833), while a
kernel also compiles in the functions it calls from other modules and the module constants it
reads (the signal table's column indices, the bit-rock law): edit `signals.py` or
`bit_rock.contact` and a plain ``cache=True`` kernel runs the old code, silently. Here every
kernel's cache entry is stamped with a digest of all the sources of `drill_twin/model/` and of
the kernel's own package (`source_digest`; e.g. `drill_twin/estimation/` for a kernel there):
an edit anywhere in those recompiles the kernels on the next run, and unchanged sources load
them from the cache (`__pycache__` beside each file, or numba's
user-wide or ``NUMBA_CACHE_DIR`` location, as numba picks).

`NUMBA_DISABLE_JIT=1` runs the same code uncompiled, which is how the benchmark measures what the
compiler buys.
"""
from __future__ import annotations

import functools
import hashlib
from pathlib import Path

from numba import njit as _njit
from numba.core.caching import (CompileResultCacheImpl, FunctionCache, InTreeCacheLocator,
                                UserProvidedCacheLocator, UserWideCacheLocator)

__all__ = ['njit', 'source_digest', 'MODEL_SOURCES']

#: the package whose sources key the cache: every module a kernel can reach
MODEL_SOURCES = Path(__file__).resolve().parent


@functools.lru_cache(maxsize=None)
def source_digest(root: Path = MODEL_SOURCES) -> str:
    """Return a digest of every ``.py`` file under `root` (paths and contents)."""
    digest = hashlib.sha256()
    for path in sorted(root.rglob('*.py')):
        digest.update(path.relative_to(root).as_posix().encode() + b'\0')
        digest.update(path.read_bytes() + b'\0')
    return digest.hexdigest()[:20]


class _KeyedOnModel:
    """Locator mixin: numba's stamp of the file, and the digests of the model and its package."""

    def get_source_stamp(self):
        package = Path(self._py_file).resolve().parent
        return (super().get_source_stamp(), source_digest(),
                source_digest(package) if MODEL_SOURCES not in package.parents
                and package != MODEL_SOURCES else '')


class _ProvidedDirLocator(_KeyedOnModel, UserProvidedCacheLocator):
    pass


class _InTreeLocator(_KeyedOnModel, InTreeCacheLocator):
    pass


class _UserWideLocator(_KeyedOnModel, UserWideCacheLocator):
    pass


class _ModelCacheImpl(CompileResultCacheImpl):
    _locator_classes = [_ProvidedDirLocator, _InTreeLocator, _UserWideLocator]


class _ModelCache(FunctionCache):
    _impl_class = _ModelCacheImpl


def njit(function):
    """Compile `function` in nopython mode, releasing the GIL, cached as the module says."""
    dispatcher = _njit(nogil=True)(function)
    if hasattr(dispatcher, 'enable_caching'):   # not under NUMBA_DISABLE_JIT=1
        dispatcher._cache = _ModelCache(dispatcher.py_func)
    return dispatcher
