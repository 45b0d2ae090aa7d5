"""Single-link manipulator with a flexible joint (Khalil, Lecture 4, slide 8; spec A.12).

Physical model (link angle ``q1``, motor angle ``q2``)::

    I q1'' + M g L sin q1 + k (q1 - q2) = 0,     J q2'' - k (q1 - q2) = u,     y = q1

Input-output form (``n = 4``, ``m = 0``), checked symbolically by
:func:`adaptctl.symbolic.check_io_form`::

    y'''' = theta_1 (y'^2 sin y - y'' cos y) - theta_2 y'' - theta_3 sin y + theta_4 u
    theta_1 = g L M / I,  theta_2 = k/I + k/J,  theta_3 = g k L M / (I J),  theta_4 = k / (I J)

so ``f0 = 0``, ``f = [y'^2 sin y - y'' cos y, -y'', -sin y, 0]``, ``g0 = 0``, ``g = e_4``.
The high-frequency gain is ``theta_4``; ``Omega`` must keep it away from 0. The four
parameters are over-parametrised (``theta_3 = theta_1 theta_4 I``; spec A.12 writes
``theta_1 theta_4 J``, true only when ``I = J``): this is what the slide means by
"linearity in theta may require redefinition of the physical parameters".
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

from adaptctl.symbolic import SymbolicIOModel, SymbolicPlant

THETA_NAMES = ("theta1", "theta2", "theta3", "theta4")

#: theta as functions of the physical parameters (slide 8)
THETA_OF_PHYSICAL = {"theta1": "g*L*M/I", "theta2": "k/I + k/J", "theta3": "g*k*L*M/(I*J)",
                     "theta4": "k/(I*J)"}


def theta_of(I: float, J: float, M: float, L: float, k: float, g: float = 9.81) -> dict:
    """The four parameters of slide 8 from physical values."""
    return {"theta1": g * L * M / I, "theta2": k / I + k / J, "theta3": g * k * L * M / (I * J),
            "theta4": k / (I * J)}


@lru_cache(maxsize=None)
def flexjoint_model() -> SymbolicIOModel:
    """The controller's model: all four theta unknown."""
    return SymbolicIOModel(
        4, 0, f0="0",
        f={"theta1": "dy**2*sin(y) - d2y*cos(y)", "theta2": "-d2y", "theta3": "-sin(y)",
           "theta4": "0"},
        g0=0.0, g={"theta4": 1.0},
        description="y'''' = th1 (y'^2 sin y - y'' cos y) - th2 y'' - th3 sin y + th4 u")


@lru_cache(maxsize=None)
def flexjoint_symbolic_plant() -> SymbolicPlant:
    return SymbolicPlant(
        ["q1", "dq1", "q2", "dq2"],
        {"q1": "dq1", "dq1": "-(M*g*L*sin(q1) + k*(q1 - q2))/I", "q2": "dq2",
         "dq2": "(k*(q1 - q2) + u)/J"},
        output="q1", params={"I": 1.0, "J": 1.0, "M": 1.0, "L": 1.0, "k": 1.0, "g": 9.81},
        description="single-link flexible-joint manipulator (slide 8)")


@lru_cache(maxsize=None)
def _compiled_plant():
    return flexjoint_symbolic_plant().plant(4, 0)


def flexjoint_plant(I, J, M, L, k, g=9.81, x0=(0.0, 0.0, 0.0, 0.0)):
    """The compiled plant with the given physical values and initial state ``(q1, q1', q2, q2')``."""
    return replace(_compiled_plant(), params={"I": I, "J": J, "M": M, "L": L, "k": k, "g": g},
                   x0=tuple(x0))
