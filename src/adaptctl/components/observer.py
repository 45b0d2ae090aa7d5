"""High-gain observer of the tracking error (Khalil, Lecture 4, slide 21; spec A.8).

    e_hat_i' = e_hat_{i+1} + (alpha_i / eps^i) (e_1 - e_hat_1),   1 <= i <= n-1
    e_hat_n' = (alpha_n / eps^n) (e_1 - e_hat_1)

with ``s^n + alpha_1 s^{n-1} + ... + alpha_n`` Hurwitz. It uses only ``e_1 = y - y_r``.
The error poles are ``roots(alpha) / eps`` (:func:`adaptctl.design.observer_poles`).

Kernel contract: ``rhs(xh, e1, p, dx)`` with ``p = [eps, alpha_1, ..., alpha_n]``.

Loop declaration (:mod:`adaptctl.sim.contract`): states ``e_hat.1 .. e_hat.n``; parameters
``observer.eps``, ``observer.alpha_1 ..``; reads the measured ``y`` (or the signal named by
``measurement``, e.g. ``y_meas`` behind :class:`~adaptctl.components.noise.MeasurementNoise`)
and the reference ``yr``
(so ``e_1 = y - y_r``); writes ``e_hat``, a view of its state. Its time scale (the default
fixed step) is ``max|roots(alpha)| / eps``, read from the parameter array.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from adaptctl._jit import kernel

from adaptctl.components._base import as_tuple, finite_array, finite_number
from adaptctl.design.polynomials import fastest_pole, observer_gains
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import Call, Component, Declaration, ParamGroup, ParamRange, Signal


@kernel
def _hgo_rhs(xh, e1, p, dx):
    hgo_rhs_at(xh, e1, p[0], p, dx)


@kernel
def hgo_rhs_at(xh, e1, eps, p, dx):
    # slide 21 with the given eps and the gains alpha_i = p[i] (p[0] is not read)
    n = xh.size
    innov = e1 - xh[0]
    scale = 1.0
    for i in range(n):
        scale *= eps
        nxt = xh[i + 1] if i < n - 1 else 0.0
        dx[i] = nxt + p[1 + i] / scale * innov


@kernel
def _hgo_tracking_rhs(xh, y, yr, p, dx):
    _hgo_rhs(xh, y - yr, p, dx)


def observer_ranges(n: int) -> dict[str, ParamRange]:
    """The declared ranges of a high-gain observer's ``eps`` and ``alpha_1 .. alpha_n``."""
    out = {"eps": ParamRange(lo=1e-12, why="the gains alpha_i/eps^i overflow below 1e-12")}
    out.update({f"alpha_{i + 1}": ParamRange(lo=0.0, lo_open=True, why="s^n + alpha_1 "
                "s^(n-1) + ... + alpha_n must be Hurwitz") for i in range(n)})
    return out


@dataclass(frozen=True)
class HighGainObserver(Component):
    """High-gain observer with gains ``alpha`` and small parameter ``eps``.

    Parameters
    ----------
    alpha : tuple of float, shape (n,)
        Hurwitz coefficients ``alpha_1..alpha_n``.
    eps : float
        ``epsilon > 0``.
    x0 : tuple of float, shape (n,)
        Initial estimate ``e_hat(0)`` (zero by default).
    name : str
        Instance name in a loop.
    measurement : str
        The measured signal it reads (``"y"``; ``"y_meas"`` behind measurement noise).
    """

    alpha: tuple[float, ...]
    eps: float
    x0: tuple[float, ...] = ()
    name: str = "observer"
    measurement: str = "y"

    rhs = staticmethod(_hgo_rhs)
    kind = "observer"

    def __post_init__(self):
        finite_number(self.eps, "observer epsilon", positive=True,
                      hint="the lecture uses eps = 0.01; smaller eps means faster observer "
                      "poles (roots(alpha)/eps) and a smaller integration step")
        if self.eps < 1e-12:
            raise ParameterError(f"observer epsilon = {self.eps:g} is below 1e-12: the gains "
                                 "alpha_i/eps^i overflow double precision",
                                 hint="use eps >= 1e-7")
        finite_array(self.alpha, "observer gains alpha")
        object.__setattr__(self, "alpha", as_tuple(observer_gains(self.alpha)))
        x0 = finite_array(self.x0 if len(self.x0) else np.zeros(self.n),
                          "observer initial state", self.n)
        object.__setattr__(self, "x0", tuple(x0))

    @property
    def n(self) -> int:
        return len(self.alpha)

    @property
    def states(self) -> tuple[str, ...]:
        return tuple(f"e_hat.{i + 1}" for i in range(self.n))

    @property
    def fastest_pole(self) -> float:
        """``max|roots(alpha)| / eps`` in rad/s; sets the default step."""
        return fastest_pole(self.alpha, self.eps)

    def param_vector(self) -> np.ndarray:
        return np.array((self.eps,) + self.alpha, dtype=float)

    @property
    def param_names(self) -> tuple[str, ...]:
        return ("eps",) + tuple(f"alpha_{i + 1}" for i in range(self.n))

    @property
    def param_ranges(self) -> dict[str, ParamRange]:
        """``eps >= 1e-12`` (below, the gains ``alpha_i / eps^i`` overflow; the constructor's
        floor) and ``alpha_i > 0`` (a Hurwitz polynomial has positive coefficients, slide 21)."""
        return observer_ranges(self.n)

    def discretized(self, Ts: float):
        """This observer's discrete-time form for a sampled-data loop: the bilinear
        discretisation of slide 21 (:class:`~adaptctl.components.DiscreteHighGainObserver`;
        an assembly calls it when it samples the observer, ``docs/sampled_data.md``)."""
        from adaptctl.components.sampled import DiscreteHighGainObserver

        return DiscreteHighGainObserver.from_continuous(self)

    def declare(self, context: Mapping) -> Declaration:
        return Declaration(
            states=self.states, x0=self.x0,
            params=(ParamGroup("", self.param_names, tuple(self.param_vector()),
                               ranges=self.param_ranges),),
            signals=(Signal("e_hat", shape=self.n, source="x"),),
            calls=(Call(_hgo_tracking_rhs, ("x", self.measurement, "yr", "p", "dx")),))

    def fastest_rate(self, block: np.ndarray) -> float:
        return fastest_pole(tuple(block[1:]), float(block[0]))

    def dynamics(self, xh, e1: float) -> np.ndarray:
        """Checked observer vector field, shape (n,)."""
        xh = finite_array(xh, "observer state", self.n)
        dx = np.empty(self.n)
        _hgo_rhs(xh, float(e1), self.param_vector(), dx)
        return dx
