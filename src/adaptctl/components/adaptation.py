"""Gradient adaptive law with parameter projection on a hyperbox (Khalil, Lecture 4, slides 12-13; spec A.5).

    theta_hat' = Proj(theta_hat, phi),  component i:

    gamma_i phi_i                               if a_i <= th_i <= b_i, or th_i > b_i & phi_i <= 0,
                                                or th_i < a_i & phi_i >= 0
    gamma_i [1 + (b_i - th_i)/delta_i] phi_i    if th_i > b_i & phi_i > 0
    gamma_i [1 + (th_i - a_i)/delta_i] phi_i    if th_i < a_i & phi_i < 0

with ``Omega = prod [a_i, b_i]`` and ``Omega_delta = prod [a_i - delta_i, b_i + delta_i]``.
Properties (tested): ``theta_hat(0) in Omega => theta_hat(t) in Omega_delta``;
``theta~' Gamma^-1 (Proj - Gamma phi) <= 0``; the factor is 1 on the edge of Omega and 0
on the edge of Omega_delta (Lipschitz continuity).

Kernel contract: ``rhs(th, phi, p, dth)`` with ``p = [gamma(p), a(p), b(p), delta(p)]``.

Loop declaration (:mod:`adaptctl.sim.contract`): states ``theta_hat.<name>``; parameters
``law.gamma.<name>``, ``law.lo.<name>``, ``law.hi.<name>``, ``law.delta.<name>``; reads
``phi_s``; writes ``theta_hat``, a view of its state. Switching functions (contract item
14), three per parameter: ``th_i - a_i``, ``th_i - b_i`` and, while ``th_i`` is outside
``[a_i, b_i]``, ``phi_i`` (the update's kinks; ``1`` inside).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from adaptctl._jit import kernel

from adaptctl.components._base import as_tuple, finite_array
from adaptctl.design.sets import Box
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import POSITIVE, Call, Component, Declaration, ParamGroup, Signal, Switches


@kernel
def proj_rate(t, ph, g, a, b, d):
    # one entry of Proj(theta_hat, phi) (slide 13): t = theta_hat_i, ph = phi_i
    if t > b and ph > 0.0:
        return g * (1.0 + (b - t) / d) * ph
    if t < a and ph < 0.0:
        return g * (1.0 + (t - a) / d) * ph
    return g * ph


@kernel
def _proj_rhs(th, phi, p, dth):
    q = th.size
    for i in range(q):
        dth[i] = proj_rate(th[i], phi[i], p[i], p[q + i], p[2 * q + i], p[3 * q + i])


@kernel
def _proj_switches(th, phi, p, g):
    # the projection's kinks (contract item 14), three per parameter: th_i = a_i, th_i = b_i,
    # and phi_i = 0 while th_i is outside [a_i, b_i] (1 inside, where the law is gamma phi
    # whatever the sign: no kink there, no located crossing)
    q = th.size
    for i in range(q):
        a = p[q + i]
        b = p[2 * q + i]
        t = th[i]
        g[3 * i] = t - a
        g[3 * i + 1] = t - b
        g[3 * i + 2] = phi[i] if (t > b or t < a) else 1.0


def _per_parameter(value, p: int, what: str, hint: str) -> np.ndarray:
    """One positive number, or ``p`` of them (one per unknown parameter), shape (p,)."""
    try:
        if isinstance(value, (str, bytes)):
            raise TypeError
        v = np.broadcast_to(np.asarray(value, dtype=float), (p,))
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be one number or {p} numbers (one per parameter), "
                             f"got {value!r}") from None
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise ParameterError(f"{what} must be > 0, got {value}", hint=hint)
    return v


@dataclass(frozen=True)
class ProjectionLaw(Component):
    """``theta_hat' = Proj(theta_hat, phi)`` on the box ``omega`` enlarged by ``delta``.

    Parameters
    ----------
    omega : Box
        The known set Omega containing the true parameter.
    delta : float or tuple of float
        Enlargement, > 0.
    gamma : float or tuple of float
        Diagonal of the adaptation gain Gamma, > 0.
    theta0 : tuple of float, shape (p,)
        Initial estimate; must lie in Omega (slide 12).
    """

    omega: Box
    delta: float | tuple[float, ...]
    gamma: float | tuple[float, ...]
    theta0: tuple[float, ...]
    name: str = "law"

    rhs = staticmethod(_proj_rhs)
    kind = "law"

    def __post_init__(self):
        if not isinstance(self.omega, Box):
            raise ParameterError(f"omega must be a Box, got {type(self.omega).__name__}",
                                 hint="e.g. Box((-1.9, 1.1), (1.9, 2.9), ('a', 'c'))")
        p = self.omega.dim
        gamma = _per_parameter(self.gamma, p, "adaptation gain gamma",
                               "the lecture uses gamma = 10")
        delta = _per_parameter(self.delta, p, "projection delta", "the lecture uses delta = 0.1")
        th0 = finite_array(self.theta0, "initial estimate theta_hat(0)", p)
        self.omega.check_contains(th0, "initial estimate theta_hat(0) must lie in Omega")
        object.__setattr__(self, "gamma", as_tuple(gamma))
        object.__setattr__(self, "delta", as_tuple(delta))
        object.__setattr__(self, "theta0", as_tuple(th0))

    @property
    def p(self) -> int:
        return self.omega.dim

    @property
    def names(self) -> tuple[str, ...]:
        return self.omega.names

    @property
    def omega_delta(self) -> Box:
        return self.omega.enlarged(self.delta)

    @property
    def states(self) -> tuple[str, ...]:
        return tuple(f"theta_hat.{n}" for n in self.names)

    @property
    def x0(self) -> tuple[float, ...]:
        return self.theta0

    def param_vector(self) -> np.ndarray:
        return np.array(self.gamma + self.omega.lo + self.omega.hi + self.delta, dtype=float)

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(f"{k}.{n}" for k in ("gamma", "lo", "hi", "delta") for n in self.names)

    def declare(self, context: Mapping) -> Declaration:
        return Declaration(
            states=self.states, x0=self.x0,
            params=(ParamGroup(
                "", self.param_names, tuple(self.param_vector()),
                # Gamma > 0 and delta > 0 (slide 12); Omega a box lo < hi
                ranges={f"{k}.{n}": POSITIVE for k in ("gamma", "delta") for n in self.names},
                ordered=tuple((f"lo.{n}", f"hi.{n}") for n in self.names)),),
            signals=(Signal("theta_hat", shape=self.p, source="x"),),
            calls=(Call(_proj_rhs, ("x", "phi_s", "p", "dx")),),
            switches=Switches(_proj_switches, ("x", "phi_s", "p"), 3 * self.p))

    def dynamics(self, theta_hat: Sequence[float], phi: Sequence[float]) -> np.ndarray:
        """Checked ``Proj(theta_hat, phi)``, shape (p,)."""
        th = finite_array(theta_hat, "theta_hat", self.p)
        ph = finite_array(phi, "phi", self.p)
        out = np.empty(self.p)
        _proj_rhs(th, ph, self.param_vector(), out)
        return out


def projection(theta_hat, phi, omega: Box, delta, gamma) -> np.ndarray:
    """Functional form of :meth:`ProjectionLaw.dynamics` that accepts any ``theta_hat`` in R^p."""
    law = ProjectionLaw(omega, delta, gamma, tuple(np.clip(np.asarray(theta_hat, float),
                                                           omega.lo, omega.hi)))
    th = np.asarray(theta_hat, dtype=float)
    out = np.empty(law.p)
    _proj_rhs(th, finite_array(phi, "phi", law.p), law.param_vector(), out)
    return out

