"""The one decorator for compiled kernels.

``error_model="numpy"``: a division by zero yields inf/NaN instead of raising, which the
driver then reports as a non-finite state at that time. The Python error model costs a
branch and an exception path on every division (measured 47 ns vs 15 ns per call of the
certainty-equivalence kernel), and a hot loop must not raise anyway.

``forceinline=True``: every kernel is marked ``alwaysinline`` for LLVM, which inlines it
into the generated glue that calls it when the glue's module is linked and optimised.
Kernels are compiled once (per signature) and cached on disk with their LLVM bitcode, so a
new loop compiles only its glue, a few dozen lines, and links the kernels' cached bitcode:
Example 1's first compile of the glue measured 5.5 s with numba's IR-level
``inline="always"`` (which copies and re-types a kernel's IR at every call site) against
2.2 s with ``forceinline`` (three glue functions each; the warm run unchanged, 1.19 ->
1.20 ms, Rodas5P at 5e-7/1e-7, alternated). Without either, LLVM keeps most kernels as
calls, with every array argument passed as a seven-word struct and its loops over runtime
sizes: one derivative evaluation 105 against 65 ns, a run 25 % slower.

numba's cache index does not record the decorator's options, so an entry compiled
without ``forceinline`` (by an older adaptctl) would be loaded as it is; the kernels'
entries carry :data:`CACHE_EPOCH` in their index key (``_cache.repairing``), and an older
entry is a miss, recompiled once.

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


#: Part of every package kernel's cache key (see above): a change of the options that the
#: index does not record changes this.
CACHE_EPOCH = "forceinline-1"


def _cached(epoch=None, **options):
    decorate = njit(cache=True, **options)

    def kernel(fn):
        # numba chooses the cache directory during decoration, so decide it around this call
        with _cache.numba_cache_dir(fn):
            dispatcher = decorate(fn)
        return _cache.repairing(dispatcher, epoch=epoch)

    return kernel


kernel = _cached(epoch=CACHE_EPOCH, error_model="numpy", forceinline=True)


def driver(**options):
    """The decorator of the driver's compiled functions (``sim/_driver.py``): cached like
    the kernels, ``error_model="numpy"``, not forced inline (they are not kernels)."""
    return _cached(error_model="numpy", **options)


driver_helper = driver
