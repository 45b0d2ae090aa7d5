"""The one decorator for compiled kernels.

``error_model="numpy"``: a division by zero yields inf/NaN instead of raising, which the
driver then reports as a non-finite state at that time. The Python error model costs a
branch and an exception path on every division (measured 47 ns vs 15 ns per call of the
certainty-equivalence kernel), and a hot loop must not raise anyway.

Kernels avoid the builtins ``min``/``max`` on integers (measured ~35 ns per call in
numba 0.68) and write explicit comparisons instead.

Every kernel is cached on disk (``cache=True``), and two things are added around numba's
decorator (see :mod:`adaptctl._cache`):

- where the cache lives: numba's in-tree ``__pycache__`` when it is writable (unchanged);
  for a read-only install, the checked private ``numba/`` directory of adaptctl's cache
  instead of numba's "cannot cache function ...: no locator available" failure. The
  in-tree default is kept rather than always moving the cache: it costs nothing extra, it
  keeps the caches that existing installs already have, and it does not recompile every
  package kernel for each fresh ``ADAPTCTL_CACHE_DIR`` (the tests use one per test).
- a damaged cache entry is deleted and recompiled once, with a note, instead of failing
  every later run.
"""

from numba import njit

from adaptctl import _cache


def _cached(**options):
    decorate = njit(cache=True, **options)

    def kernel(fn):
        # numba chooses the cache directory during decoration, so decide it around this call
        with _cache.numba_cache_dir(fn):
            dispatcher = decorate(fn)
        return _cache.repairing(dispatcher)

    return kernel


kernel = _cached(error_model="numpy")
inline_kernel = _cached(error_model="numpy", inline="always")
