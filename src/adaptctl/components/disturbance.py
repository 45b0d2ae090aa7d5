"""Bounded disturbances on the plant (Khalil, Lecture 4, slides 46-47; spec A.9).

    x' = f(t, x, u) + b_d d(t),   d(t) = gain * s(t),   |d(t)| <= |gain| sup|s|

Under output feedback the slides show ``V' <= -e'Qe + k1 eps + k2 d1``: the mean-square
tracking error is ``O(eps + d1)``, and with persistent excitation all variables reach a
ball of radius ``O(sqrt(d1))``. The signal reuses the command kernels of
:mod:`adaptctl.components.reference` (contract ``value(t, p) -> float``), so its bound
lives in the flat parameter array and a study over ``d`` needs one compile.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adaptctl.components._base import as_tuple, finite_array
from adaptctl.components.reference import SineCommand
from adaptctl.errors import ParameterError


@dataclass(frozen=True)
class Disturbance:
    """``b_d d(t)`` added to the plant's vector field.

    Parameters
    ----------
    signal : SineCommand or ConstantCommand
        ``s(t)``; anything with a ``value(t, p)`` kernel and ``param_vector()``.
    direction : tuple of float, shape (nx,)
        ``b_d``, one entry per plant state.
    gain : float
        ``d = gain * s(t)``. The compiled loop skips the signal when the gain is 0, so a
        disturbance-free run costs nothing, and a sweep over the gain needs one compile.

    Kernel-side parameter block: ``[gain, signal parameters...]``.
    """

    signal: object
    direction: tuple[float, ...]
    gain: float = 1.0

    def __post_init__(self):
        d = finite_array(self.direction, "disturbance direction b_d")
        if d.size == 0:
            raise ParameterError("disturbance direction b_d is empty")
        object.__setattr__(self, "direction", as_tuple(d))
        if not np.isfinite(self.gain):
            raise ParameterError(f"disturbance gain must be finite, got {self.gain}")

    @classmethod
    def sine(cls, bound: float, frequency: float, direction) -> "Disturbance":
        """``d(t) = bound sin(frequency t)``, so ``|d| <= |bound|``."""
        if not np.isfinite(bound):
            raise ParameterError(f"disturbance bound must be finite, got {bound}")
        return cls(SineCommand(1.0, frequency), tuple(direction), gain=float(bound))

    def param_vector(self) -> np.ndarray:
        return np.concatenate([[float(self.gain)], self.signal.param_vector()])

    def __call__(self, t: float) -> np.ndarray:
        """``b_d d(t)``, shape (nx,)."""
        return np.asarray(self.direction) * self.gain * float(self.signal(t))
