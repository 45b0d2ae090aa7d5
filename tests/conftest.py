import os

# One BLAS thread per process: the suite runs on 2 pytest-xdist workers on 2 cores, and
# OpenBLAS's default of one thread per core made the approximation designs' least-squares
# fits 10-20 times slower under that load (measured: 22.5 s instead of 1.4 s). Set before
# numpy is imported (matplotlib imports it); subprocesses of the CLI tests inherit it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import matplotlib
from hypothesis import settings

matplotlib.use("Agg")  # figures in tests never need a screen

# No timing assertions in tests: in a fresh checkout the first example of a property test
# compiles its kernel, which takes longer than Hypothesis's 200 ms deadline on a loaded
# machine (.ci/run failed that way on test_projection_never_increases_V).
settings.register_profile("adaptctl", deadline=None)
settings.load_profile("adaptctl")
