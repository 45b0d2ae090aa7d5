"""Bounded disturbances on the plant (Khalil, Lecture 4, slides 46-47; spec A.9).

    x' = f(t, x, u) + b_d d(t),   d(t) = gain * s(t),   |d(t)| <= |gain| sup|s|

Under output feedback the slides show ``V' <= -e'Qe + k1 eps + k2 d1``: the mean-square
tracking error is ``O(eps + d1)``, and with persistent excitation all variables reach a
ball of radius ``O(sqrt(d1))``. The signal reuses the command kernels of
:mod:`adaptctl.components.reference` (contract ``value(t, p) -> float``), so its bound
lives in the flat parameter array and a study over ``d`` needs one compile.

Loop declaration (:mod:`adaptctl.sim.contract`): parameter groups ``gain``
(``disturbance.gain``), ``signal`` (``disturbance.signal.<name>``) and ``direction``
(``disturbance.direction_i``); writes ``d`` (and the unscaled ``disturbance.raw``) and adds
``b_d d`` into the plant's derivative (``dx:plant``). Both calls are guarded by the gain:
while it is 0 they are skipped and ``d = 0``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from adaptctl._jit import kernel

from adaptctl.components._base import as_tuple, finite_array, finite_number
from adaptctl.components.reference import SineCommand
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import NONNEGATIVE, Call, Component, Declaration, ParamGroup, Signal


@kernel
def _add_disturbance(s, gain, direction, dx):
    d = gain[0] * s
    for i in range(dx.size):
        dx[i] += direction[i] * d
    return d


@dataclass(frozen=True)
class Disturbance(Component):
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

    target : str
        Name of the plant component the disturbance enters.
    name : str
        Instance name in a loop.

    Kernel-side parameter block: ``[gain, signal parameters..., direction...]``.
    """

    signal: object
    direction: tuple[float, ...]
    gain: float = 1.0
    target: str = "plant"
    name: str = "disturbance"

    kind = "disturbance"

    def __post_init__(self):
        finite_number(self.gain, "disturbance gain")
        if not (hasattr(self.signal, "value") and hasattr(self.signal, "param_vector")):
            raise ParameterError(f"disturbance signal must be a command object (SineCommand, "
                                 f"...), got {self.signal!r}")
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

    def declare(self, context: Mapping) -> Declaration:
        sig = self.signal
        names = tuple(getattr(sig, "param_names", ())) or tuple(
            f"p{i}" for i in range(sig.param_vector().size))
        return Declaration(
            # the gain is the bound d1 of |d(t)| (slides 46-47): not negative
            params=(ParamGroup("gain", ("gain",), (float(self.gain),),
                               ranges={"gain": NONNEGATIVE}),
                    ParamGroup("signal", tuple(f"signal.{k}" for k in names),
                               tuple(sig.param_vector())),
                    ParamGroup("direction", tuple(f"direction_{i + 1}"
                                                  for i in range(len(self.direction))),
                               self.direction)),
            signals=(Signal("disturbance_raw", labels=("disturbance.raw",)), Signal("d")),
            calls=(Call(sig.value, ("t", "p.signal"), returns="disturbance_raw", guard="gain"),
                   Call(_add_disturbance, ("disturbance_raw", "p.gain", "p.direction",
                                           f"dx:{self.target}"), returns="d", guard="gain")))

    def __call__(self, t: float) -> np.ndarray:
        """``b_d d(t)``, shape (nx,)."""
        return np.asarray(self.direction) * self.gain * float(self.signal(t))
