"""The high-gain observer family by name: ``--set observer=NAME`` on every Khalil scenario.

:data:`OBSERVERS` names each observer with its source; :func:`make_observer` builds one
from the scenario's standard observer (its ``alpha``, ``eps``, initial estimate and
measurement) and the design (``P``, ``c4``: the set ``E1`` whose bounds the saturated ones
use). Every gain and level is computed (:mod:`adaptctl.design.observer_family`).
``docs/observers.md`` has the equations and the measurements.
"""

from __future__ import annotations

from collections.abc import Mapping

from adaptctl.components.block_observers import CascadeObserver, LowPowerObserver
from adaptctl.components.chain_observers import (ExtendedHighGainObserver,
                                                 SaturatedHighGainObserver,
                                                 SwitchedGainObserver)
from adaptctl.components.observer import HighGainObserver
from adaptctl.design import observer_family as design
from adaptctl.errors import ParameterError

#: name -> (what it is, its source)
OBSERVERS = {
    "standard": ("the lecture's high-gain observer (slide 21)",
                 "Khalil, High-Gain Observers in Nonlinear Feedback Control, Lecture 4"),
    "extended": ("extended high-gain observer: one more state, the estimate sigma_hat of e^(n)",
                 "Freidovich and Khalil, IEEE TAC 53(10), 2008"),
    "extended-rejection": ("the extended observer with the nominal model, sigma_hat "
                           "(the lumped uncertainty) subtracted in the control",
                           "Freidovich and Khalil, IEEE TAC 53(10), 2008"),
    "saturated": ("estimates saturated at the bounds M_i of e_i on E1",
                  "Khalil and Praly, Int. J. Robust Nonlinear Control 24(6), 2014"),
    "switched": ("gain switched from 1/eps to 1/eps_ss = 1/(2 eps) after the transient",
                 "Ahrens and Khalil, Automatica 45(4), 2009"),
    "low-power": ("2n-2 states in second-order blocks, gains up to 1/eps^2",
                  "Astolfi and Marconi, IEEE TAC 60(11), 2015"),
    "low-power-peaking-free": ("the low-power observer with its couplings saturated at M_i",
                               "Astolfi, Marconi, Praly and Teel, Automatica 98, 2018"),
    "cascade": ("n-1 second-order high-gain observers in cascade, saturated between stages",
                "Khalil, Automatica 80, 2017"),
}

#: ``observer_ss / eps`` of the switched-gain observer's default steady-state gain
SWITCHED_EPS_FACTOR = 2.0


def _levels(design_values: Mapping, n: int, name: str) -> tuple[float, ...]:
    P, c4 = design_values.get("P"), design_values.get("c4")
    if P is None or c4 is None:
        raise ParameterError(f"observer={name} saturates at the bounds of e on the design's "
                             "set E1 = {e'Pe <= c4}, which this scenario's design does not give")
    lv = design.estimate_levels(P, float(c4))
    if len(lv) != n:
        raise ParameterError(f"the design's P is {len(lv)}x{len(lv)}, the observer has n = {n}")
    return lv


def make_observer(name: str, base: HighGainObserver, design_values: Mapping | None = None):
    """The observer ``name`` (:data:`OBSERVERS`) in place of the standard ``base``.

    Raises
    ------
    ParameterError
        For an unknown name, or a design that lacks what the observer needs.
    """
    if name not in OBSERVERS:
        raise ParameterError(f"observer={name!r} is not one of: " + ", ".join(OBSERVERS))
    if not isinstance(base, HighGainObserver):
        raise ParameterError(f"observer={name} replaces the standard high-gain observer, and "
                             f"this loop has a {type(base).__name__}")
    if name == "standard":
        return base
    a, eps, x0, n = base.alpha, base.eps, base.x0, base.n
    kw = {"name": base.name, "measurement": base.measurement}
    dv = dict(design_values or {})
    if name == "extended":
        return ExtendedHighGainObserver(design.extended_alpha(a), eps, tuple(x0) + (0.0,), **kw)
    if name == "extended-rejection":
        model = dv.get("model")
        if model is None:
            raise ParameterError("observer=extended-rejection needs the controller's model")
        if model.state_dependent_gain:
            raise ParameterError("observer=extended-rejection needs a constant gain "
                                 "g0 + theta'g (its model of y^(n) holds numbers)",
                                 hint="use another observer, or give g0 and g as numbers")
        return ExtendedHighGainObserver(design.extended_alpha(a), eps, tuple(x0) + (0.0,),
                                        model_gains=(model.g0,) + tuple(model.g), **kw)
    if name == "saturated":
        return SaturatedHighGainObserver(a, eps, _levels(dv, n, name), x0, **kw)
    if name == "switched":
        return SwitchedGainObserver(a, eps, SWITCHED_EPS_FACTOR * eps,
                                    design.switch_time(a, eps), x0, **kw)
    if n < 2:
        raise ParameterError(f"observer={name} needs n >= 2 (this model has n = {n})")
    xi0 = tuple(v for i in range(n - 1) for v in (x0[i], x0[i + 1]))
    if name in ("low-power", "low-power-peaking-free"):
        k1, k2 = design.low_power_gains(a)
        pf = name == "low-power-peaking-free"
        return LowPowerObserver(k1, k2, eps, _levels(dv, n, name)[1:] if pf else (), xi0,
                                peaking_free=pf, **kw)
    # cascade: each stage s^2 + alpha_1 s + alpha_2
    return CascadeObserver((a[0],) * (n - 1), (a[1],) * (n - 1), eps,
                           _levels(dv, n, name)[1:], xi0, **kw)


__all__ = ["OBSERVERS", "SWITCHED_EPS_FACTOR", "make_observer"]
