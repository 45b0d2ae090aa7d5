"""The one decorator for compiled kernels.

``error_model="numpy"``: a division by zero yields inf/NaN instead of raising, which the
driver then reports as a non-finite state at that time. The Python error model costs a
branch and an exception path on every division (measured 47 ns vs 15 ns per call of the
certainty-equivalence kernel), and a hot loop must not raise anyway.

Kernels avoid the builtins ``min``/``max`` on integers (measured ~35 ns per call in
numba 0.68) and write explicit comparisons instead.
"""

from numba import njit

kernel = njit(cache=True, error_model="numpy")
inline_kernel = njit(cache=True, error_model="numpy", inline="always")
