"""The controller's model: Khalil's input-output form (Lecture 4, slide 2; spec A.1).

    y^(n) = f0(.) + theta' f(.) + (g0 + theta' g) u^(m),   m < n

with known smooth ``f0``, ``f`` (one entry per unknown parameter) of
``X = (y, ..., y^(n-1))`` and ``z = (u, ..., u^(m-1))``, known ``g0``, ``g``, and the
unknown ``theta`` in a known set ``Omega``. The gain ``g0 + theta'g`` is either constant
(``g0``, ``g`` numbers, slide 2) or, as slide 7 allows, a function of the state,
``g0(X, z) + theta'g(X, z)`` (the kernel ``gain``; ``m = 0`` only, since the change of
variables of slide 6 divides by a constant gain).

Kernel contract (module-level ``@njit``; ``p`` is the model's block of known constants):

1. ``f0(X, z, p) -> float``
2. ``f(X, z, p, out)``: write ``out[i] = f_i(X, z)``, shape (p_theta,).
3. optional, for a state-dependent gain: ``gain(X, z, p, out)``: write
   ``out[0] = g0(X, z)`` and ``out[1 + i] = g_i(X, z)``, shape (1 + p_theta,).

For ``m > 0`` the closed loop adds the ``m`` input integrators of the dynamic extension
(slide 5; spec A.2): ``z_i = u^(i-1)``, ``z_i' = z_(i+1)``, ``z_m' = v``, and the
controller's input is ``v = u^(m)``. ``z`` is the controller's own state, so it is known
in output feedback too.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from adaptctl.components._base import KernelPickle, as_tuple, finite_array, kernel_ref
from adaptctl.design.sets import Box, check_gain_nonvanishing
from adaptctl.errors import ParameterError


@dataclass(frozen=True)
class IOModel(KernelPickle):
    """A plant description in Khalil's input-output form.

    Parameters
    ----------
    n, m : int
        Order and number of input derivatives, ``0 <= m < n``.
    theta_names : tuple of str, shape (p,)
        Names of the unknown parameters (used for ``theta_hat.<name>`` columns).
    f0, f : numba dispatchers
        Kernels, see the module docstring.
    g0 : float
    g : tuple of float, shape (p,)
        The constant gain ``g0 + theta'g``; ignored (stored as NaN, so that no code reads
        them by mistake) when ``gain`` is given.
    params : mapping str -> float
        Known constants passed to the kernels.
    description : str
    gain : numba dispatcher, optional
        ``gain(X, z, p, out)``, the state-dependent ``[g0(X, z), g(X, z)]`` (slide 7).
    """

    n: int
    m: int
    theta_names: tuple[str, ...]
    f0: Callable
    f: Callable
    g0: float
    g: tuple[float, ...]
    params: Mapping[str, float] = None
    description: str = ""
    gain: Callable | None = None

    def __post_init__(self):
        if not (isinstance(self.n, int) and self.n >= 1):
            raise ParameterError(f"model order n must be an integer >= 1, got {self.n}")
        if not (isinstance(self.m, int) and 0 <= self.m < self.n):
            raise ParameterError(f"model needs 0 <= m < n, got m={self.m}, n={self.n}")
        object.__setattr__(self, "theta_names", tuple(self.theta_names))
        object.__setattr__(self, "params", dict(self.params or {}))
        if self.gain is not None:
            if self.m > 0:
                raise ParameterError("a state-dependent gain g0(X, z), g(X, z) needs m = 0",
                                     hint="the change of variables of slide 6 divides by a "
                                          "constant g0 + theta'g")
            kernel_ref(self.gain)
            object.__setattr__(self, "g0", float("nan"))
            object.__setattr__(self, "g", (float("nan"),) * self.p)
        else:
            object.__setattr__(self, "g", as_tuple(finite_array(self.g, "g", self.p)))
            if not np.isfinite(self.g0):
                raise ParameterError(f"g0 must be finite, got {self.g0}")
        kernel_ref(self.f0)
        kernel_ref(self.f)

    @property
    def p(self) -> int:
        return len(self.theta_names)

    def param_vector(self) -> np.ndarray:
        v = np.array(list(self.params.values()), dtype=float)
        return v if v.size else np.zeros(1)  # never an empty slice: numba types stay uniform

    @property
    def state_dependent_gain(self) -> bool:
        """True when ``g0``, ``g`` are functions of ``(X, z)`` (slide 7), not constants."""
        return self.gain is not None

    def check_gain(self, box: Box) -> float | None:
        """Assumption ``g0 + theta'g != 0`` on ``box`` (slide 3); returns its minimum modulus.

        For a state-dependent gain the condition involves the compact sets of ``X`` too,
        which the model does not know: it is checked by the design
        (:func:`adaptctl.design.gain.gain_range`), and this returns ``None``.
        """
        if self.gain is not None:
            return None
        return check_gain_nonvanishing(self.g0, self.g, box)

    def gain_values(self, X, z=()) -> tuple[float, np.ndarray]:
        """Checked ``(g0(X, z), g(X, z))``, shape () and (p,); the constants if not
        state-dependent."""
        if self.gain is None:
            return float(self.g0), np.asarray(self.g, dtype=float)
        X = finite_array(X, "X = (y, ..., y^(n-1))", self.n)
        z = np.asarray(z, dtype=float).ravel()
        out = np.empty(1 + self.p)
        self.gain(X, z, self.param_vector(), out)
        return float(out[0]), out[1:].copy()

    def evaluate(self, X, z=()) -> tuple[float, np.ndarray]:
        """Checked ``(f0(X, z), f(X, z))``; ``X`` shape (n,), ``z = (u, ..., u^(m-1))`` shape (m,)."""
        X = finite_array(X, "X = (y, ..., y^(n-1))", self.n)
        z = np.asarray(z, dtype=float).ravel()
        if z.shape != (self.m,):
            raise ParameterError(f"z = (u, ..., u^(m-1)) must have {self.m} entries, got {z.size}")
        out = np.empty(self.p)
        pv = self.param_vector()
        f0 = float(self.f0(X, z, pv))
        self.f(X, z, pv, out)
        return f0, out
