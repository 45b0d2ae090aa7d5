"""Shared helpers for components: kernel references and parameter checks."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from adaptctl.errors import ParameterError
from adaptctl.sim.kernels import KernelPickle, kernel_ref

__all__ = ["KernelPickle", "as_tuple", "finite_array", "kernel_ref"]


def finite_array(values, name: str, size: int | None = None) -> np.ndarray:
    """``values`` as a finite 1-D float array (of ``size`` entries), or a ParameterError."""
    if isinstance(values, (str, bytes)) or _has_text(values):
        raise ParameterError(f"{name} has a malformed entry (not a number): {values!r}")
    try:
        a = np.atleast_1d(np.asarray(values, dtype=float))
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a list of numbers, got {values!r}") from None
    if a.ndim != 1:
        raise ParameterError(f"{name} must be a 1-D list of numbers, got shape {a.shape}")
    if size is not None and a.size != size:
        raise ParameterError(f"{name} must have {size} entries, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} must be finite, got {list(a)}")
    return a


def _has_text(values) -> bool:
    try:
        return any(isinstance(v, (str, bytes)) for v in values)
    except TypeError:
        return False


def finite_number(value, name: str, *, positive: bool = False, hint: str | None = None) -> float:
    """``value`` as a finite float (``> 0`` if ``positive``), or a ParameterError."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    v = float(value) if ok else float("nan")
    if not (ok and np.isfinite(v) and (v > 0 or not positive)):
        raise ParameterError(f"{name} must be a finite number{' > 0' if positive else ''}, "
                             f"got {value!r}", hint=hint)
    return v


def as_tuple(values: Sequence[float]) -> tuple[float, ...]:
    return tuple(float(v) for v in np.atleast_1d(values))
