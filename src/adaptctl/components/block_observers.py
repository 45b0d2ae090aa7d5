"""High-gain observers made of second-order blocks: low-power, peaking-free low-power, cascade.

Gains grow only as ``ell = 1/eps`` and ``ell^2``, whatever ``n``, instead of up to
``1/eps^n`` (the lecture's observer, Khalil, Lecture 4, slide 21). Each estimates ``e = y -
y_r`` and its first ``n - 1`` derivatives from ``e_1 = y_meas - y_r`` with ``n - 1`` blocks
``xi_i = (xi_i1, xi_i2)``, ``2n - 2`` states, and fills the Khalil loop's observer slot.
``docs/observers.md`` gives the equations, the sources and the measurements.

:class:`LowPowerObserver` (D. Astolfi and L. Marconi, "A high-gain nonlinear observer with
limited gain power", *IEEE TAC* 60(11), 2015)::

    xi_i1' = xi_i2      + ell   k1_i (w_i - xi_i1)
    xi_i2' = xi_(i+1),2 + ell^2 k2_i (w_i - xi_i1)      (xi_n,2 := 0: no model)
    w_1 = e_1,  w_i = xi_(i-1),2  (i = 2 .. n-1)
    e_hat = (xi_11, xi_21, .., xi_(n-1),1, xi_(n-1),2)

Each block estimates ``(e_i, e_(i+1))``; the next block's estimate of ``e_(i+2)`` feeds it
(the matrix ``N`` of the source). The gains ``k1, k2`` are computed so that the error poles
are ``ell`` times the standard observer's and its first ``n - 2`` again
(:func:`adaptctl.design.observer_family.low_power_gains`).

With ``peaking_free=True`` (D. Astolfi, L. Marconi, L. Praly and A. R. Teel, "Low-power
peaking-free high-gain observers", *Automatica* 98, 2018) the blocks' couplings are
saturated at the bounds ``M_i`` of the true ``e_i`` on the design's set ``E1``
(:func:`~adaptctl.design.observer_family.estimate_levels`): ``w_i = sat_(M_i)(xi_(i-1),2)``
and ``xi_(i+1),2`` enters block ``i`` as ``sat_(M_(i+2))(xi_(i+1),2)``; inside the levels
the observer is the low-power one.

:class:`CascadeObserver` (H. K. Khalil, "Cascade high-gain observers in output feedback
control", *Automatica* 80, 2017): ``n - 1`` second-order high-gain observers in cascade,
each driven by the saturated derivative estimate of the one before::

    z_i1' = z_i2 + (a_1 / eps)   (w_i - z_i1)
    z_i2' =        (a_2 / eps^2) (w_i - z_i1)
    w_1 = e_1,  w_i = sat_(M_i)(z_(i-1),2);   e_hat = (z_11, z_12, z_22, .., z_(n-1),2)

with ``(a_1, a_2)`` the standard observer's first two coefficients (``s^2 + a_1 s + a_2``
Hurwitz whenever the whole polynomial is). Without the coupling, its error poles are
``roots(s^2 + a_1 s + a_2) / eps`` repeated ``n - 1`` times.

None of the sources gives a discrete-time form: with ``Ts > 0`` they are refused, saying so.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from adaptctl._jit import kernel
from adaptctl.components._base import as_tuple, finite_array, finite_number
from adaptctl.components.chain_observers import no_discrete_form
from adaptctl.design.observer_family import low_power_error_matrix
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import POSITIVE, Call, Component, Declaration, ParamGroup, ParamRange, Signal


@kernel
def _sat(v, m):
    if v > m:
        return m
    if v < -m:
        return -m
    return v


@kernel
def _block_rhs(x, y, yr, p, dx):
    # x = [xi_11, xi_12, xi_21, xi_22, ..]; p = [eps, coupling, saturate, k1(m), k2(m), M(m+1)]
    # with m = n - 1 blocks; M = (M_2 .. M_n), the levels of e_2 .. e_n
    m = x.size // 2
    ell = 1.0 / p[0]
    couple = p[1] != 0.0
    sat = p[2] != 0.0
    for i in range(m):
        if i == 0:
            w = y - yr
        else:
            w = x[2 * i - 1]
            if sat:
                w = _sat(w, p[3 + 2 * m + i - 1])
        inn = w - x[2 * i]
        nxt = 0.0
        if couple and i < m - 1:
            nxt = x[2 * i + 3]
            if sat:
                nxt = _sat(nxt, p[3 + 2 * m + i + 1])
        dx[2 * i] = x[2 * i + 1] + ell * p[3 + i] * inn
        dx[2 * i + 1] = nxt + ell * ell * p[3 + m + i] * inn


@kernel
def _block_estimates(x, e_hat):
    # e_hat = (xi_11, xi_21, .., xi_(n-1),1, xi_(n-1),2)
    m = x.size // 2
    for i in range(m):
        e_hat[i] = x[2 * i]
    e_hat[m] = x[2 * m - 1]


@kernel
def _cascade_estimates(x, e_hat):
    # e_hat = (z_11, z_12, z_22, .., z_(n-1),2)
    m = x.size // 2
    e_hat[0] = x[0]
    for i in range(m):
        e_hat[i + 1] = x[2 * i + 1]


@dataclass(frozen=True)
class _BlockObserver(Component):
    """What the block observers share: ``n - 1`` blocks, gains ``k1, k2``, levels ``M``."""

    k1: tuple[float, ...]
    k2: tuple[float, ...]
    eps: float
    levels: tuple[float, ...] = ()
    x0: tuple[float, ...] = ()
    name: str = "observer"
    measurement: str = "y"

    kind = "observer"
    coupling = True
    saturated = False
    what = "block observer"

    def __post_init__(self):
        m = len(self.k1)
        if m < 1 or len(self.k2) != m:
            raise ParameterError(f"the {self.what} needs n - 1 >= 1 gains k1 and as many k2, "
                                 f"got {len(self.k1)} and {len(self.k2)}")
        for name, v in (("k1", self.k1), ("k2", self.k2)):
            arr = finite_array(v, f"{self.what} gains {name}", m)
            if np.any(arr <= 0):
                raise ParameterError(f"the {self.what} gains {name} must be > 0, got {v}")
            object.__setattr__(self, name, as_tuple(arr))
        finite_number(self.eps, f"{self.what} epsilon", positive=True)
        if self.eps < 1e-12:
            raise ParameterError(f"{self.what} epsilon = {self.eps:g} is below 1e-12")
        if self.saturated:
            lv = finite_array(self.levels, "saturation levels M_2 .. M_n", m)
            if np.any(lv <= 0):
                raise ParameterError(f"saturation levels must be > 0, got {tuple(lv)}")
            object.__setattr__(self, "levels", as_tuple(lv))
        elif len(self.levels):
            raise ParameterError(f"the {self.what} takes no saturation levels")
        x0 = finite_array(self.x0 if len(self.x0) else np.zeros(2 * m), f"{self.what} initial "
                          "state", 2 * m)
        object.__setattr__(self, "x0", tuple(x0))

    @property
    def n(self) -> int:
        return len(self.k1) + 1

    def discretized(self, Ts):
        raise no_discrete_form(self.what, self.source)

    def param_names(self) -> tuple[str, ...]:
        m = len(self.k1)
        names = (("eps", "coupling", "saturate") + tuple(f"k1_{i + 1}" for i in range(m))
                 + tuple(f"k2_{i + 1}" for i in range(m)))
        if self.saturated:
            names += tuple(f"M_{i + 2}" for i in range(m))
        return names

    def param_vector(self) -> tuple[float, ...]:
        return ((float(self.eps), 1.0 if self.coupling else 0.0,
                 1.0 if self.saturated else 0.0) + self.k1 + self.k2
                + (tuple(self.levels) if self.saturated else ()))

    def declare(self, context: Mapping) -> Declaration:
        m = len(self.k1)
        n = m + 1
        names = self.param_names()
        vals = self.param_vector()
        if not self.saturated:  # the kernel's layout has the levels' slots: unused zeros
            names += tuple(f"unused_{i + 1}" for i in range(m))
            vals += (0.0,) * m
        ranges = {"eps": ParamRange(lo=1e-12, why="the gains 1/eps^2 overflow below 1e-12")}
        ranges.update({k: POSITIVE for k in names if k.startswith(("k1_", "k2_", "M_"))})
        states = tuple(f"xi_{i + 1}.{j + 1}" for i in range(m) for j in range(2))
        est = _block_estimates if self.coupling else _cascade_estimates
        return Declaration(
            states=states, x0=self.x0,
            params=(ParamGroup("", names, vals, ranges=ranges),),
            signals=(Signal("e_hat", shape=n, labels=tuple(f"e_hat.{i + 1}" for i in range(n))),),
            calls=(Call(_block_rhs, ("x", self.measurement, "yr", "p", "dx")),
                   Call(est, ("x", "out:e_hat"))))

    def fastest_rate(self, block) -> float:
        m = len(self.k1)
        k1, k2 = block[3:3 + m], block[3 + m:3 + 2 * m]
        return float(np.max(np.abs(np.linalg.eigvals(
            low_power_error_matrix(k1, k2, 1.0 / float(block[0]), self.coupling)))))


@dataclass(frozen=True)
class LowPowerObserver(_BlockObserver):
    """Low-power high-gain observer (module docstring); ``peaking_free=True`` saturates
    its couplings at ``levels`` (``M_2 .. M_n``).

    Parameters
    ----------
    k1, k2 : tuple of float, shape (n-1,)
    eps : float
        ``ell = 1/eps``.
    levels : tuple of float, shape (n-1,)
        ``M_2 .. M_n`` (peaking-free only).
    peaking_free : bool
    x0 : tuple of float, shape (2n-2,)
    name, measurement : str
    """

    peaking_free: bool = False

    @property
    def saturated(self) -> bool:
        return bool(self.peaking_free)

    @property
    def what(self) -> str:
        return ("low-power peaking-free high-gain observer" if self.peaking_free
                else "low-power high-gain observer")

    @property
    def source(self) -> str:
        return ("Astolfi, Marconi, Praly and Teel (2018)" if self.peaking_free
                else "Astolfi and Marconi (2015)")


@dataclass(frozen=True)
class CascadeObserver(_BlockObserver):
    """Cascade high-gain observer (module docstring): ``k1 = (a_1, ..)``, ``k2 = (a_2, ..)``
    and the levels ``M_2 .. M_n`` of the saturations between the stages."""

    coupling = False
    saturated = True
    what = "cascade high-gain observer"
    source = "Khalil (2017)"


__all__ = ["CascadeObserver", "LowPowerObserver"]
