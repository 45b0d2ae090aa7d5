"""High-gain observers of the chain form beyond slide 21: extended, saturated, switched gain.

Each estimates ``e = y - y_r`` and its first ``n - 1`` derivatives from ``e_1 = y_meas -
y_r`` (the measurement after the noise), as the lecture's observer (Khalil, *High-Gain
Observers in Nonlinear Feedback Control*, Lecture 4, slide 21) does, and fills the Khalil
loop's observer slot (``e_hat``, ``n`` entries). ``docs/observers.md`` gives the equations,
the sources and the measurements.

:class:`ExtendedHighGainObserver`
    One more state, the estimate of the lumped uncertainty ``sigma``: with ``e_(n+1) :=
    sigma`` the standard observer of order ``n + 1`` (L. B. Freidovich and H. K. Khalil,
    "Performance recovery of feedback-linearization-based designs", *IEEE TAC* 53(10),
    2008)::

        e_hat_i'   = e_hat_(i+1) + (alpha_i / eps^i) (e_1 - e_hat_1),   i = 1 .. n
        sigma_hat' = (alpha_(n+1) / eps^(n+1)) (e_1 - e_hat_1)            (e_hat_(n+1) = sigma_hat)

    Without a model in the observer, ``sigma_hat`` estimates ``e^(n)`` itself. Error poles:
    ``roots(alpha)/eps``, ``alpha`` of degree ``n + 1``
    (:func:`adaptctl.design.observer_family.extended_alpha`).

:class:`SaturatedHighGainObserver`
    The standard observer, whose estimates reach the controller saturated outside the
    compact set where the true error lives (H. K. Khalil and L. Praly, "High-gain observers
    in nonlinear feedback control", *Int. J. Robust Nonlinear Control* 24(6), 2014, the
    saturated estimates as the alternative to a globally bounded control):
    ``e_hat_i = M_i sat(x_i / M_i)``, ``M_i = max over E1 of |e_i|``
    (:func:`~adaptctl.design.observer_family.estimate_levels`). The observer's own state
    ``x`` is unsaturated; its error dynamics are the standard ones.

:class:`SwitchedGainObserver`
    The standard observer with a large gain during the transient and a smaller one in
    steady state, against measurement noise (J. H. Ahrens and H. K. Khalil, "High-gain
    observers in the presence of measurement noise: a switched-gain approach",
    *Automatica* 45(4), 2009): ``eps(t) = eps`` for ``t < t_switch`` and ``eps_ss`` after.
    Its parameters are ``observer.eps``, ``observer.eps_ss_ratio = eps_ss / eps`` and
    ``observer.t_switch_per_eps = t_switch / eps``, so that a sweep over ``eps`` keeps both
    in step. The switch is time-based here, at :func:`~adaptctl.design.observer_family.switch_time`
    (the slowest error mode shrunk by 1e6); ``eps_ss`` defaults to ``2 eps``
    (:data:`adaptctl.components.observer_family.SWITCHED_EPS_FACTOR`; 10 destabilises
    Example 2). The switch time is declared as
    a switching function, so adaptive steps stop on it.

None of the three sources gives a discrete-time form: with ``Ts > 0`` they are refused,
saying so.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from adaptctl._jit import kernel
from adaptctl.components._base import as_tuple, finite_array, finite_number
from adaptctl.components.observer import (_hgo_rhs, _hgo_tracking_rhs, hgo_rhs_at,
                                          observer_ranges)
from adaptctl.design.polynomials import check_hurwitz, fastest_pole
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import (POSITIVE, Call, Component, Declaration, ParamGroup, Signal,
                                   Switches)


def no_discrete_form(what: str, source: str) -> ParameterError:
    """The refusal of ``Ts > 0`` for an observer whose source gives no discrete form."""
    return ParameterError(f"the {what} has no discrete-time form: {source} gives none, and "
                          "adaptctl does not invent one",
                          hint="use Ts = 0 with this observer, or observer=standard for the "
                          "sampled-data loop (the bilinear discretisation of slide 21)")


def _checked(alpha, eps, x0, n_states, what):
    finite_number(eps, f"{what} epsilon", positive=True)
    if eps < 1e-12:
        raise ParameterError(f"{what} epsilon = {eps:g} is below 1e-12: the gains overflow")
    a = as_tuple(check_hurwitz(finite_array(alpha, f"{what} gains alpha"), f"{what} polynomial"))
    x0 = tuple(finite_array(x0 if len(x0) else np.zeros(n_states), f"{what} initial state",
                            n_states))
    return a, x0


@dataclass(frozen=True)
class ExtendedHighGainObserver(Component):
    """Extended high-gain observer (module docstring).

    Parameters
    ----------
    alpha : tuple of float, shape (n+1,)
        Hurwitz coefficients of degree ``n + 1``.
    eps : float
    x0 : tuple of float, shape (n+1,)
        Initial ``(e_hat, sigma_hat)`` (zeros by default).
    name, measurement : str
    """

    alpha: tuple[float, ...]
    eps: float
    x0: tuple[float, ...] = ()
    name: str = "observer"
    measurement: str = "y"
    #: ``(g0, g)`` of the controller's model: with them the observer carries the nominal
    #: model (it reads the controller's ``f0``, ``f`` at ``X_hat``, ``theta_hat``, ``v`` and
    #: ``Y_R``) and ``sigma_hat`` estimates the lumped uncertainty, for rejection
    model_gains: tuple[float, ...] = ()

    kind = "observer"

    def __post_init__(self):
        a, x0 = _checked(self.alpha, self.eps, self.x0, len(self.alpha), "extended observer")
        if len(self.model_gains):
            object.__setattr__(self, "model_gains",
                               as_tuple(finite_array(self.model_gains, "model gains (g0, g)")))
        if len(a) < 2:
            raise ParameterError("the extended observer needs alpha of degree n + 1 >= 2")
        object.__setattr__(self, "alpha", a)
        object.__setattr__(self, "x0", x0)

    @property
    def n(self) -> int:
        return len(self.alpha) - 1

    def discretized(self, Ts):
        raise no_discrete_form("extended high-gain observer", "Freidovich and Khalil (2008)")

    def declare(self, context: Mapping) -> Declaration:
        n = self.n
        names = ("eps",) + tuple(f"alpha_{i + 1}" for i in range(n + 1))
        vals = (float(self.eps),) + self.alpha
        call = Call(_hgo_tracking_rhs, ("x", self.measurement, "yr", "p", "dx"))
        if len(self.model_gains):
            names += ("g0",) + tuple(f"g_{j + 1}" for j in range(len(self.model_gains) - 1))
            vals += self.model_gains
            call = Call(_eso_model_rhs, ("x", self.measurement, "yr", "YR", "theta_hat", "f0",
                                         "f", "v", "p", "dx"))
        return Declaration(
            states=tuple(f"e_hat.{i + 1}" for i in range(n)) + ("sigma_hat",), x0=self.x0,
            params=(ParamGroup("", names, vals, ranges=observer_ranges(n + 1)),),
            signals=(Signal("e_hat", shape=n, source=f"x[0:{n}]"),
                     Signal("sigma_hat", source=f"x[{n}]")),
            calls=(call,))

    def fastest_rate(self, block) -> float:
        return fastest_pole(tuple(block[1:self.n + 2]), float(block[0]))



@kernel
def _eso_model_rhs(x, y, yr, YR, th, f0v, fv, v, p, dx):
    # the extended observer with the nominal model in it (Freidovich and Khalil 2008):
    # e_hat_n' = sigma_hat + phi_hat + (alpha_n / eps^n) innov, phi_hat = f0 + th'f +
    # (g0 + th'g) v - y_r^(n) at X_hat = e_hat + Y_R; p = [eps, alpha(n+1), g0, g(q)]
    n = x.size - 1
    q = th.size
    eps = p[0]
    innov = (y - yr) - x[0]
    gain = p[n + 2]
    phi = f0v - YR[n]
    for j in range(q):
        phi += th[j] * fv[j]
        gain += th[j] * p[n + 3 + j]
    phi += gain * v
    scale = 1.0
    for i in range(n + 1):
        scale *= eps
        nxt = x[i + 1] if i < n else 0.0
        if i == n - 1:
            nxt += phi
        dx[i] = nxt + p[1 + i] / scale * innov


@kernel
def _saturate_estimates(x, p, e_hat):
    # e_hat_i = M_i sat(x_i / M_i); p = [eps, alpha(n), M(n)]
    n = e_hat.size
    for i in range(n):
        m = p[1 + n + i]
        v = x[i]
        e_hat[i] = m if v > m else (-m if v < -m else v)


@kernel
def _saturated_rhs(x, y, yr, p, dx):
    n = x.size
    _hgo_rhs(x, y - yr, p[: n + 1], dx)


@dataclass(frozen=True)
class SaturatedHighGainObserver(Component):
    """The standard observer with saturated estimates (module docstring).

    Parameters
    ----------
    alpha : tuple of float, shape (n,)
    eps : float
    levels : tuple of float, shape (n,)
        ``M_i > 0``: the estimates are saturated at ``+-M_i``.
    x0 : tuple of float, shape (n,)
    name, measurement : str
    """

    alpha: tuple[float, ...]
    eps: float
    levels: tuple[float, ...]
    x0: tuple[float, ...] = ()
    name: str = "observer"
    measurement: str = "y"

    kind = "observer"

    def __post_init__(self):
        a, x0 = _checked(self.alpha, self.eps, self.x0, len(self.alpha), "saturated observer")
        lv = finite_array(self.levels, "saturation levels M", len(a))
        if np.any(lv <= 0):
            raise ParameterError(f"saturation levels M must be > 0, got {tuple(lv)}")
        object.__setattr__(self, "alpha", a)
        object.__setattr__(self, "x0", x0)
        object.__setattr__(self, "levels", as_tuple(lv))

    @property
    def n(self) -> int:
        return len(self.alpha)

    def discretized(self, Ts):
        raise no_discrete_form("saturated high-gain observer", "Khalil and Praly (2014)")

    def declare(self, context: Mapping) -> Declaration:
        n = self.n
        names = (("eps",) + tuple(f"alpha_{i + 1}" for i in range(n))
                 + tuple(f"M_{i + 1}" for i in range(n)))
        ranges = dict(observer_ranges(n))
        ranges.update({f"M_{i + 1}": POSITIVE for i in range(n)})
        return Declaration(
            states=tuple(f"x_hat.{i + 1}" for i in range(n)), x0=self.x0,
            params=(ParamGroup("", names, (float(self.eps),) + self.alpha + self.levels,
                               ranges=ranges),),
            signals=(Signal("e_hat", shape=n, labels=tuple(f"e_hat.{i + 1}" for i in range(n))),),
            calls=(Call(_saturated_rhs, ("x", self.measurement, "yr", "p", "dx")),
                   Call(_saturate_estimates, ("x", "p", "out:e_hat"))))

    def fastest_rate(self, block) -> float:
        n = self.n
        return fastest_pole(tuple(block[1:n + 1]), float(block[0]))


@kernel
def _switched_rhs(t, x, y, yr, p, dx):
    # p = [eps, alpha(n), ss_ratio, switch_per_eps]: eps before t_switch = switch_per_eps *
    # eps, eps_ss = ss_ratio * eps from it on (ratios: a sweep over eps moves both)
    n = x.size
    hgo_rhs_at(x, y - yr, p[0] if t < p[n + 2] * p[0] else p[n + 1] * p[0], p, dx)


@kernel
def _switch_at(t, p, g):
    n = p.size - 3
    g[0] = t - p[n + 2] * p[0]


@dataclass(frozen=True)
class SwitchedGainObserver(Component):
    """The standard observer with a switched gain (module docstring).

    Parameters
    ----------
    alpha : tuple of float, shape (n,)
    eps : float
        During the transient.
    eps_ss : float
        From ``t_switch`` on (``> eps``: a lower gain).
    t_switch : float
        The switch time (s, > 0).
    x0 : tuple of float, shape (n,)
    name, measurement : str
    """

    alpha: tuple[float, ...]
    eps: float
    eps_ss: float
    t_switch: float
    x0: tuple[float, ...] = ()
    name: str = "observer"
    measurement: str = "y"

    kind = "observer"

    def __post_init__(self):
        a, x0 = _checked(self.alpha, self.eps, self.x0, len(self.alpha), "switched observer")
        finite_number(self.eps_ss, "steady-state epsilon eps_ss", positive=True)
        finite_number(self.t_switch, "switch time t_switch", positive=True)
        object.__setattr__(self, "alpha", a)
        object.__setattr__(self, "x0", x0)

    @property
    def n(self) -> int:
        return len(self.alpha)

    def discretized(self, Ts):
        raise no_discrete_form("switched-gain high-gain observer", "Ahrens and Khalil (2009)")

    def declare(self, context: Mapping) -> Declaration:
        n = self.n
        # eps_ss and t_switch as ratios to eps: a sweep over observer.eps keeps them in step
        names = (("eps",) + tuple(f"alpha_{i + 1}" for i in range(n))
                 + ("eps_ss_ratio", "t_switch_per_eps"))
        ranges = dict(observer_ranges(n))
        ranges.update({"eps_ss_ratio": POSITIVE, "t_switch_per_eps": POSITIVE})
        vals = (float(self.eps),) + self.alpha + (float(self.eps_ss) / self.eps,
                                                  float(self.t_switch) / self.eps)
        return Declaration(
            states=tuple(f"e_hat.{i + 1}" for i in range(n)), x0=self.x0,
            params=(ParamGroup("", names, vals, ranges=ranges),),
            signals=(Signal("e_hat", shape=n, source="x"),),
            calls=(Call(_switched_rhs, ("t", "x", self.measurement, "yr", "p", "dx")),),
            switches=Switches(_switch_at, ("t", "p"), 1))

    def fastest_rate(self, block) -> float:
        n = self.n
        return fastest_pole(tuple(block[1:n + 1]), float(block[0] * min(1.0, block[n + 1])))


__all__ = ["ExtendedHighGainObserver", "SaturatedHighGainObserver", "SwitchedGainObserver",
           "no_discrete_form"]
