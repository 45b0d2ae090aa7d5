"""Plain ODEs ``x' = f(t, x, p)`` through the same compiled driver as closed loops.

Used to test the integrators on problems with known solutions, and for any vector field a
user writes directly as a kernel ``rhs(t, x, p, dx)`` (module-level ``@njit``). The ODE is
a closed loop of one component, :class:`VectorField`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from adaptctl.sim.closed_loop import ClosedLoop
from adaptctl.sim.contract import Call, Component, Declaration, ParamGroup
from adaptctl.sim.result import SimulationResult
from adaptctl.sim.simulate import simulate


@dataclass(frozen=True)
class VectorField(Component):
    """``x' = rhs(t, x, p)`` as a component with states ``x0 .. x{n-1}`` and parameters ``p0 ..``."""

    rhs: object
    x0: tuple[float, ...]
    p: tuple[float, ...] = (0.0,)
    name: str = "ode"

    kind = "system"

    def declare(self, context: Mapping) -> Declaration:
        n = len(self.x0)
        return Declaration(
            states=tuple(f"x{i}" for i in range(n)), x0=self.x0,
            params=(ParamGroup("", tuple(f"p{i}" for i in range(len(self.p))), self.p),),
            calls=(Call(self.rhs, ("t", "x", "p", "dx")),))


def solve_ode(rhs, x0, params=(0.0,), *, t_eval, method="rk4", h=1e-3, rtol=1e-6, atol=1e-9,
              bounds=np.inf) -> SimulationResult:
    """Integrate ``x' = rhs(t, x, p)`` from ``x0`` and save on ``t_eval``.

    Parameters
    ----------
    rhs : numba dispatcher
        Module-level kernel ``rhs(t, x, p, dx)``.
    x0 : array_like, shape (nx,)
    params : array_like, shape (np,)
    t_eval : ndarray, shape (N,)
    method, h, rtol, atol, bounds
        As in :func:`adaptctl.sim.simulate`.
    """
    x0 = tuple(float(v) for v in np.atleast_1d(np.asarray(x0, dtype=float)))
    p = tuple(float(v) for v in np.atleast_1d(np.asarray(params, dtype=float)))
    loop = ClosedLoop((VectorField(rhs, x0, p),))
    return simulate(loop, t_eval=t_eval, method=method, h=h, rtol=rtol, atol=atol,
                    bounds=bounds)
