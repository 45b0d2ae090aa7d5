"""Plain ODEs ``x' = f(t, x, p)`` through the same compiled driver as closed loops.

Used to test the integrators on problems with known solutions, and for any vector field a
user writes directly as a kernel ``rhs(t, x, p, dx)`` (module-level ``@njit``).
"""

from __future__ import annotations

import numpy as np

from adaptctl.components._base import kernel_ref
from adaptctl.sim import codegen
from adaptctl.sim.result import SimulationResult
from adaptctl.sim.simulate import run_compiled

_GLUE = """NSIG = 1


@njit(cache=True, error_model='numpy')
def _eval(t, x, p, dx, sig):
    user_rhs(t, x, p, dx)
    sig[0] = t
"""


def compile_ode(rhs):
    """Generated module for the kernel ``rhs(t, x, p, dx)``."""
    key, src = codegen.build_source({"user_rhs": kernel_ref(rhs)}, _GLUE)
    return codegen.load(key, src)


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
    x0 = np.asarray(x0, dtype=float)
    p = np.atleast_1d(np.asarray(params, dtype=float))
    return run_compiled(compile_ode(rhs), x0, p, t_eval=t_eval, method=method, h=h, rtol=rtol,
                        atol=atol, bounds=bounds, signal_names=("t",))
