"""Khalil, Lecture 4, Example 2 (slides 36-37; spec A.11): a third-order plant with ``theta xi_1^2``.

Plant::

    xi_1' = xi_2 + theta xi_1^2,   xi_2' = u + xi_3,   xi_3' = -xi_3 + y,   y = xi_1

Input-output form (slide 37, checked symbolically by :func:`adaptctl.symbolic.check_io_form`)::

    y''' = (u + y - y'') + 2 theta (y y' + y'^2 + y y'') + u'

so ``n = 3``, ``m = 1``, ``f0 = u + y - y''``, ``f_1 = 2 (y y' + y'^2 + y y'')``, ``g0 = 1``,
``g_1 = 0``; the dynamic extension is ``z = u``, ``v = u'``, and the zero dynamics
(``zeta = z - y''``) are ``zeta' = -zeta - [y + 2 theta (y y' + y'^2 + y y'')]``.
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

from adaptctl.symbolic import SymbolicIOModel, SymbolicPlant

F0 = "u + y - d2y"
F1 = "2*(y*dy + dy**2 + y*d2y)"


@lru_cache(maxsize=None)
def ex2_model() -> SymbolicIOModel:
    """The controller's model (theta unknown)."""
    return SymbolicIOModel(3, 1, f0=F0, f={"theta": F1}, g0=1.0, g={"theta": 0.0},
                           description="y''' = u + y - y'' + 2 theta (y y' + y'^2 + y y'') + u'")


@lru_cache(maxsize=None)
def ex2_symbolic_plant() -> SymbolicPlant:
    return SymbolicPlant(["xi1", "xi2", "xi3"],
                         {"xi1": "xi2 + theta*xi1**2", "xi2": "u + xi3", "xi3": "-xi3 + xi1"},
                         output="xi1", params={"theta": 1.0},
                         description="Khalil Lecture 4, Example 2 (slide 36)")


@lru_cache(maxsize=None)
def _compiled_plant():
    return ex2_symbolic_plant().plant(3, 1)


def ex2_plant(theta: float, xi0=(1.0, 0.0, 0.0)):
    """The compiled plant with true ``theta`` and initial state ``xi0``."""
    return replace(_compiled_plant(), params={"theta": float(theta)}, x0=tuple(xi0))
