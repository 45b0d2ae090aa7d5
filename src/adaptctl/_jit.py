"""The one decorator for compiled kernels.

``error_model="numpy"``: a division by zero yields inf/NaN instead of raising, which the
driver then reports as a non-finite state at that time. The Python error model costs a
branch and an exception path on every division (measured 47 ns vs 15 ns per call of the
certainty-equivalence kernel), and a hot loop must not raise anyway.

``inline="always"``: numba inlines a kernel's IR into the generated glue that calls it
(``_deriv`` and ``_signals``, or ``_eval`` for the calls writing only ``dx``: two call
sites per kernel; ``_eval`` calls ``_signals`` rather than inlining a third copy, which
made the first compile of Example 1's loop 16-22 s instead of 13-15 s). numba compiles
every dispatcher into its own library and links the libraries after optimising each, so
without it LLVM mostly keeps a kernel as a call, with every array argument passed as a
seven-word struct and its loops over runtime sizes. Measured on Example 1 (a, c unknown,
alternating the two): one derivative evaluation 105 -> 65 ns, dopri5 at rtol 1e-8 4.95 ->
3.30 ms per 50 s run, Rodas4 at rtol 1e-6 6.56 -> 4.74 ms, and the first compile of the
loop unchanged (16.3-17.6 s both ways, three alternations). Kernels that only the design
tools call from Python compile as usual.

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


kernel = _cached(error_model="numpy", inline="always")
