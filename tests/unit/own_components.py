"""Components written outside the package, as a user would: for the roles tests
(tests/unit/test_roles.py) and the command line's --component."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numba import njit

from adaptctl.sim.contract import Call, Component, Declaration, ParamGroup, Signal


@njit(cache=True)
def extended_hgo_rhs(x, y, yr, p, dx):
    # Khalil's extended high-gain observer of the tracking error e = y - y_r: n + 1 states,
    # x = [e_hat_1 .. e_hat_n, sigma_hat], p = [eps, a_1, ..., a_(n+1)],
    # x_i' = x_(i+1) + (a_i / eps^i) (e - x_1), the last without x_(n+2)
    m = x.size
    eps = p[0]
    innov = (y - yr) - x[0]
    scale = 1.0
    for i in range(m):
        scale *= eps
        nxt = x[i + 1] if i < m - 1 else 0.0
        dx[i] = nxt + p[1 + i] / scale * innov


@dataclass(frozen=True)
class ExtendedObserver(Component):
    """An extended high-gain observer: ``e_hat`` (n entries) and the extra state
    ``sigma_hat``, named ``xh.1 .. xh.n`` and ``sigma_hat`` (not the package's ``e_hat.i``),
    from the measurement ``y_meas``."""

    alpha: tuple[float, ...] = (3.0, 3.0, 1.0)  # (s + 1)^3: n + 1 = 3 coefficients
    eps: float = 0.01
    name: str = "observer"

    kind = "observer"

    def declare(self, context: Mapping) -> Declaration:
        n = len(self.alpha) - 1
        return Declaration(
            states=tuple(f"xh.{i + 1}" for i in range(n)) + ("sigma_hat",),
            x0=(0.0,) * (n + 1),
            params=(ParamGroup("", ("eps",) + tuple(f"alpha_{i + 1}" for i in range(n + 1)),
                               (self.eps,) + tuple(self.alpha)),),
            signals=(Signal("e_hat", shape=n, source=f"x[0:{n}]"),
                     Signal("sigma_hat", source=f"x[{n}]")),
            calls=(Call(extended_hgo_rhs, ("x", "y_meas", "yr", "p", "dx")),))

    def fastest_rate(self, block):
        return float(np.max(np.abs(np.roots((1.0,) + tuple(block[1:]))))) / float(block[0])


#: for ``--component observer=tests.unit.own_components:EXTENDED``
EXTENDED = ExtendedObserver()
