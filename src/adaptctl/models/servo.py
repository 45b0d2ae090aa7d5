"""The servo ``G(s) = c / (s (s + a))`` of Khalil, Lecture 4, Example 1 (slides 26-27; spec A.10).

Plant (physical):  y'' = -a y' + c u,  states (y, y').

Input-output form (slide 27): ``n = 2``, ``m = 0``, ``theta = [a, c]``,
``f0 = 0``, ``f = [-y', 0]``, ``g0 = 0``, ``g = [0, 1]``, so ``g0 + theta'g = c``.
With ``c`` known (slide 31) only ``theta = [a]`` is unknown: ``f = [-y']``,
``g0 = c``, ``g = [0]``.
"""

from __future__ import annotations

from adaptctl._jit import kernel

from adaptctl.components.model import IOModel
from adaptctl.components.plant import Plant


@kernel
def _servo_rhs(t, x, u, p, dx):
    # p = [a, c]
    dx[0] = x[1]
    dx[1] = -p[0] * x[1] + p[1] * u


@kernel
def _servo_output(t, x, p):
    return x[0]


@kernel
def _servo_derivatives(t, x, z, p, out):
    out[0] = x[0]
    out[1] = x[1]


@kernel
def _f0_zero(X, z, p):
    return 0.0


@kernel
def _f_servo_ac(X, z, p, out):
    out[0] = -X[1]
    out[1] = 0.0


@kernel
def _f_servo_a(X, z, p, out):
    out[0] = -X[1]


def servo_plant(a: float, c: float, y0: float = 0.0, ydot0: float = 0.0) -> Plant:
    """The plant ``y'' = -a y' + c u`` with initial state ``(y0, ydot0)``."""
    return Plant(states=("y", "ydot"), params={"a": a, "c": c}, rhs=_servo_rhs,
                 output=_servo_output, output_derivatives=_servo_derivatives,
                 x0=(y0, ydot0), description="G(s) = c/(s(s+a))")


def servo_model(c_known: float | None = None) -> IOModel:
    """Input-output description of the servo for the adaptive controller.

    Parameters
    ----------
    c_known : float, optional
        If given, ``c`` is known (slide 31) and only ``a`` is estimated.
    """
    if c_known is None:
        return IOModel(n=2, m=0, theta_names=("a", "c"), f0=_f0_zero, f=_f_servo_ac,
                       g0=0.0, g=(0.0, 1.0), description="y'' = -a y' + c u, a and c unknown")
    return IOModel(n=2, m=0, theta_names=("a",), f0=_f0_zero, f=_f_servo_a, g0=float(c_known),
                   g=(0.0,), description=f"y'' = -a y' + c u, c = {c_known:g} known")
