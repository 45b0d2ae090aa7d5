"""Sliding controller on the observer's estimates (sliding paper eqs. (33)-(37), (44)).

Surface (33), with ``xi_rho = 1`` and ``s^(rho-1) + xi_(rho-1) s^(rho-2) + ... + xi_1``
Hurwitz::

    S_c = sum_(i=1..rho) xi_i (z_hat_i - y_r^(i-1))

Control (34), built from the observer's nominal model (``psi_hat``), which for the
flexible-joint robot (``rho = 2``) is (44)::

    u = [y_r^(rho) - a - sum_(i<rho) xi_i (z_hat_(i+1) - y_r^(i)) - phi S_c
         + eta(t) s(k_c S_c)] / L_g L_f^(rho-1) h(x_hat)

with ``a = z_hat_(rho+1)`` for ``rho < n`` and ``a = L_f^n h(x_hat)`` for ``rho = n``;
``s = tanh`` or ``sign`` (relay); then ``|u| <= u_max`` (``u_max = 0``: no limit). The
gain follows the lambda-modification (37), ``eta' = -lambda_c eta - vartheta_c |S_c|``,
from ``eta(0) < 0`` (the paper's ``-50``), so ``+eta tanh`` is stabilising; ``adaptive =
0`` holds ``eta`` constant.

Output feedback: it reads only ``z_hat`` and ``psi_hat`` (the observer's) and the reference
``YR``. Loop declaration: state ``eta``; parameters ``controller.phi``, ``controller.k_c``,
``controller.u_max``, ``controller.lambda_c``, ``controller.vartheta_c``,
``controller.adaptive``, ``controller.relay``, ``controller.xi_i``; writes ``u``, ``S_c`` and
``u_unlimited``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from adaptctl._jit import kernel
from adaptctl.components._base import finite_array, finite_number
from adaptctl.design.polynomials import check_hurwitz
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import (NONNEGATIVE, POSITIVE, Call, Component, Declaration,
                                   ParamGroup, ParamRange, Signal)


@kernel
def _sliding_control(x, zh, YR, psi, p, out):
    # p = [rho, phi, k_c, u_max, lambda_c, vartheta_c, adaptive, relay, xi_1..xi_(rho-1)]
    rho = int(p[0])
    n = zh.size
    s_c = zh[rho - 1] - YR[rho - 1]
    num = YR[rho]
    for i in range(rho - 1):
        s_c += p[8 + i] * (zh[i] - YR[i])
        num -= p[8 + i] * (zh[i + 1] - YR[i + 1])
    num -= zh[rho] if rho < n else psi[0]
    if p[7] != 0.0:
        sw = 1.0 if s_c > 0.0 else (-1.0 if s_c < 0.0 else 0.0)
    else:
        sw = math.tanh(p[2] * s_c)
    num += -p[1] * s_c + x[0] * sw
    u = num / psi[rho]
    out[2] = u
    if p[3] > 0.0:
        if u > p[3]:
            u = p[3]
        elif u < -p[3]:
            u = -p[3]
    out[0] = u
    out[1] = s_c


@kernel
def _eta_rhs(x, s_c, p, dx):
    if p[6] != 0.0:
        dx[0] = -p[4] * x[0] - p[5] * abs(s_c)
    else:
        dx[0] = 0.0


@dataclass(frozen=True)
class SlidingController(Component):
    """Sliding controller (33)-(37) with an amplitude limit.

    Parameters
    ----------
    rho : int
        Relative degree (``1 <= rho <= n``).
    xi : tuple of float, shape (rho - 1,)
        ``xi_1..xi_(rho-1)`` of (33) (``xi_rho = 1``).
    phi, k_c : float
        Linear gain and tanh slope.
    eta0 : float
        ``eta(0)`` (< 0).
    lambda_c, vartheta_c : float
        Rates of (37).
    u_max : float
        ``|u| <= u_max``; 0 for no limit.
    adaptive, relay : bool
    name : str
    """

    rho: int
    xi: tuple[float, ...] = ()
    phi: float = 10.0
    k_c: float = 10.0
    eta0: float = -50.0
    lambda_c: float = 0.01
    vartheta_c: float = 1.0
    u_max: float = 0.0
    adaptive: bool = True
    relay: bool = False
    name: str = "controller"

    kind = "controller"

    def __post_init__(self):
        if not (isinstance(self.rho, (int, np.integer)) and self.rho >= 1):
            raise ParameterError(f"relative degree rho must be an integer >= 1, got {self.rho!r}")
        xi = finite_array(self.xi, "surface coefficients xi", self.rho - 1) if self.rho > 1 \
            else np.zeros(0)
        if self.rho > 1:
            check_hurwitz(xi[::-1], "sliding surface s^(rho-1) + xi_(rho-1) s^(rho-2) + ... + xi_1")
        object.__setattr__(self, "xi", tuple(float(v) for v in xi))
        for what in ("phi", "k_c"):
            finite_number(getattr(self, what), f"controller {what}", positive=True)
        for what in ("lambda_c", "vartheta_c", "u_max"):
            if finite_number(getattr(self, what), f"controller {what}") < 0:
                raise ParameterError(f"controller {what} must be >= 0, got {getattr(self, what)}")
        finite_number(self.eta0, "eta(0)")

    def param_vector(self) -> np.ndarray:
        return np.array((float(self.rho), self.phi, self.k_c, self.u_max, self.lambda_c,
                         self.vartheta_c, float(self.adaptive), float(self.relay)) + self.xi)

    @property
    def param_names(self) -> tuple[str, ...]:
        return (("rho", "phi", "k_c", "u_max", "lambda_c", "vartheta_c", "adaptive", "relay")
                + tuple(f"xi_{i + 1}" for i in range(self.rho - 1)))

    @property
    def param_ranges(self) -> dict[str, ParamRange]:
        """``phi``, ``k_c`` > 0; ``lambda_c``, ``vartheta_c``, ``u_max`` >= 0 (0: no limit);
        the flags 0 or 1; ``rho`` is fixed by the loop's layout."""
        flag = ParamRange(lo=0.0, hi=1.0, integer=True, why="a mode flag")
        rho = float(self.rho)
        return {"rho": ParamRange(lo=rho, hi=rho, why="the surface's order is fixed when "
                                  "the loop is built"),
                "phi": POSITIVE, "k_c": POSITIVE, "lambda_c": NONNEGATIVE,
                "vartheta_c": NONNEGATIVE, "u_max": NONNEGATIVE, "adaptive": flag,
                "relay": flag}

    def declare(self, context: Mapping) -> Declaration:
        n = int(context.get("n", self.rho))
        if self.rho > n:
            raise ParameterError(f"relative degree {self.rho} exceeds the model order {n}")
        return Declaration(
            states=("eta",), x0=(self.eta0,),
            params=(ParamGroup("", self.param_names, tuple(self.param_vector()),
                               ranges=self.param_ranges),),
            signals=(Signal("ctrl", shape=3, labels=("u", "S_c", "u_unlimited")),
                     Signal("u", source="ctrl[0]"), Signal("S_c", source="ctrl[1]"),
                     Signal("u_unlimited", source="ctrl[2]")),
            calls=(Call(_sliding_control, ("x", "z_hat", "YR", "psi_hat", "p", "out:ctrl")),
                   Call(_eta_rhs, ("x", "S_c", "p", "dx"))))
