"""Shared helpers for components: kernel references and parameter checks."""

from __future__ import annotations

import importlib
from collections.abc import Sequence

import numpy as np

from adaptctl.errors import ParameterError


def kernel_ref(fn) -> tuple[str, str]:
    """``(module, name)`` of a module-level numba kernel, checked to be importable.

    The closed loop's generated module imports kernels by these names, so a kernel must
    be a module-level ``@njit`` function (not a closure, lambda or method).
    """
    py = getattr(fn, "py_func", None)
    if py is None:
        raise ParameterError(f"{fn!r} is not a numba-compiled function",
                             hint="decorate the kernel with @numba.njit(cache=True)")
    mod, name = py.__module__, py.__name__
    try:
        found = getattr(importlib.import_module(mod), name)
    except (ImportError, AttributeError):
        found = None
    if found is not fn:
        raise ParameterError(f"kernel {mod}.{name} is not importable by that name",
                             hint="define kernels at module level in an importable module")
    return mod, name


def finite_array(values, name: str, size: int | None = None) -> np.ndarray:
    a = np.atleast_1d(np.asarray(values, dtype=float))
    if a.ndim != 1:
        raise ParameterError(f"{name} must be a 1-D list of numbers, got shape {a.shape}")
    if size is not None and a.size != size:
        raise ParameterError(f"{name} must have {size} entries, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} must be finite, got {list(a)}")
    return a


def as_tuple(values: Sequence[float]) -> tuple[float, ...]:
    return tuple(float(v) for v in np.atleast_1d(values))
