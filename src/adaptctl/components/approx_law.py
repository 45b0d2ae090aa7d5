"""The weights' adaptive law with projection (Khalil, Lecture 4, slides 52 and 57; the
operator of slides 12-13, spec A.5; the corrected law of A.13 in docs/equations.md)::

    theta_f' = Proj(2 gamma   (e'PB) phi_f)
    theta_g' = Proj(2 gamma_g (e'PB) v)          (psi = [phi_f; phi_g v], phi_g = 1)

with ``v = u^(m)`` the controller's output (slide 55), ``v = u`` for ``m = 0``.

Each weight has its own interval ``[lo_i, hi_i]``. The operator is component by component
(A.5), with margins ``delta_f`` (the F weights) and ``delta_g`` (the G weight). It keeps
``theta_hat(t)`` in ``Omega_delta`` when ``theta_hat(0)`` is in ``Omega``, so ``G_hat >=
lo_g - delta_g = k_0`` on the whole trajectory (slide 55). The slide prints
``theta_hat' = gamma psi``, which omits the factor ``2 e'PB`` that the Lyapunov derivative
of slide 57 needs [X].

Robust modifications beside projection (``robust``; docs/approximation-control.md, "Robust
adaptive laws"). With ``tau_i = 2 gamma_i s psi_i`` (``s = e'PB``, ``gamma_i`` gamma or
gamma_g) the projection acts on::

    projection:  tau_i                                                (slides 13, 57)
    sigma:       tau_i - gamma_i sigma (theta_i - c_i)                (Ioannou and Sun 1996, 8.5.2)
    emod:        tau_i - gamma_i nu 2|s| (theta_i - c_i)              (Narendra and Annaswamy 1987;
                                                                       Ioannou and Sun 8.5.3)
    deadzone:    2 gamma_i D(s) psi_i,  D(s) = s - s0 sat(s / s0)     (Ioannou and Sun 8.5.4,
                                                                       continuous form)

with ``c = (lo + hi)/2`` the centre of the box Theta (the prior's weights for
Seshagiri-Khalil). Farrell and Polycarpou (2006), ch. 5 ("robust parameter estimation")
give the same three for approximators. The modifications bound the weights without
persistent excitation against a residual ``delta`` (the approximation error): the leakage
terms make ``V' < 0`` for large ``theta~``, the dead zone stops adaptation where the error
is of the order of the residual. Each is combined with the projection, which keeps
``G_hat >= k_0`` (the control law's division), so the modification changes the motion
only inside ``Omega_delta``. ``robust = projection`` computes exactly what it computed
before (bit for bit).

Cost per evaluation: ``O(N)``, no allocation.

Kernel contract: ``_approx_law(th, phi, v, s, p, dth)`` with ``p = [gamma, gamma_g,
delta_f, delta_g, lo (N+1), hi (N+1), mode, sigma, nu, s0]`` (mode 0 projection, 1 sigma,
2 emod, 3 deadzone).

Loop declaration: states ``w.1 .. w.N`` (the F weights) and ``theta_hat.g``; parameters
``law.gamma``, ``law.gamma_g``, ``law.delta_f``, ``law.delta_g``, ``law.lo.<i>``,
``law.hi.<i>`` (``i = 1 .. N`` then ``g``), ``law.mode``, ``law.sigma``, ``law.nu``,
``law.s0``; reads ``phi_f``, ``v`` and ``ePB``; writes ``theta_w`` (a view of all ``N + 1``
weights).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from adaptctl._jit import kernel
from adaptctl.components._base import finite_array
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import (NONNEGATIVE, POSITIVE, Call, Component, Declaration, ParamGroup,
                                   ParamRange, Signal)


#: the modes of ``robust`` and their codes in the parameter ``law.mode``
ROBUST_MODES = {"projection": 0, "sigma": 1, "emod": 2, "deadzone": 3}


@kernel
def _approx_law(th, phi, u, s, p, dth):
    N = phi.size
    q = N + 1
    r = 4 + 2 * q
    mode = p[r]
    if mode == 3.0:  # dead zone, continuous: D(s) = s - s0 sat(s / s0)
        s0 = p[r + 3]
        if s > s0:
            s = s - s0
        elif s < -s0:
            s = s + s0
        else:
            s = 0.0
    for i in range(q):
        if i < N:
            g = p[0]
            d = p[2]
            tau = 2.0 * g * s * phi[i]
        else:
            g = p[1]
            d = p[3]
            tau = 2.0 * g * s * u
        a = p[4 + i]
        b = p[4 + q + i]
        t = th[i]
        if mode == 1.0:  # sigma-modification towards the box's centre
            tau -= g * p[r + 1] * (t - 0.5 * (a + b))
        elif mode == 2.0:  # e-modification
            tau -= g * p[r + 2] * 2.0 * abs(s) * (t - 0.5 * (a + b))
        if t > b and tau > 0.0:
            dth[i] = (1.0 + (b - t) / d) * tau
        elif t < a and tau < 0.0:
            dth[i] = (1.0 + (t - a) / d) * tau
        else:
            dth[i] = tau


@dataclass(frozen=True)
class ApproximationLaw(Component):
    """Projection law of the ``N`` approximator weights and the constant ``G`` weight.

    Parameters
    ----------
    theta0 : tuple of float, shape (N + 1,)
        ``theta_hat(0) = [theta_f(0); theta_g(0)]``, inside ``[lo, hi]``.
    lo, hi : tuple of float, shape (N + 1,)
        The box ``Theta`` (``lo < hi``).
    gamma, gamma_g : float
        Adaptation gains (> 0).
    delta_f, delta_g : float
        Projection margins (> 0).
    name : str
    robust : {"projection", "sigma", "emod", "deadzone"}
        The modification combined with the projection (module docstring).
    sigma : float, >= 0
        The sigma-modification's leakage [1] (``robust="sigma"``).
    nu : float, >= 0
        The e-modification's gain, in the units of the regressor ``psi``
        (``robust="emod"``).
    s0 : float, >= 0
        The dead zone's half-width in ``s = e'PB`` (``robust="deadzone"``).
    """

    theta0: tuple[float, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    gamma: float
    gamma_g: float
    delta_f: float
    delta_g: float
    name: str = "law"
    robust: str = "projection"
    sigma: float = 0.0
    nu: float = 0.0
    s0: float = 0.0

    kind = "law"

    def __post_init__(self):
        th0 = finite_array(self.theta0, "theta_hat(0)")
        q = th0.size
        if q < 2:
            raise ParameterError("the law needs at least one F weight and the G weight")
        lo = finite_array(self.lo, "Theta lower bounds", q)
        hi = finite_array(self.hi, "Theta upper bounds", q)
        if np.any(lo >= hi):
            i = int(np.argmax(lo >= hi))
            raise ParameterError(f"Theta is empty at weight {i + 1}: lo = {lo[i]:g} >= hi = {hi[i]:g}")
        if np.any(th0 < lo) or np.any(th0 > hi):
            i = int(np.argmax((th0 < lo) | (th0 > hi)))
            raise ParameterError(f"theta_hat(0) must lie in Theta (slide 13): weight {i + 1} is "
                                 f"{th0[i]:g}, outside [{lo[i]:g}, {hi[i]:g}]")
        for what in ("gamma", "gamma_g", "delta_f", "delta_g"):
            v = float(getattr(self, what))
            if not (np.isfinite(v) and v > 0):
                raise ParameterError(f"{what} must be a finite number > 0, got {v!r}")
            object.__setattr__(self, what, v)
        if self.robust not in ROBUST_MODES:
            raise ParameterError(f"robust must be one of {', '.join(ROBUST_MODES)}, got "
                                 f"{self.robust!r}")
        for what in ("sigma", "nu", "s0"):
            v = float(getattr(self, what))
            if not (np.isfinite(v) and v >= 0):
                raise ParameterError(f"{what} must be a finite number >= 0, got {v!r}")
            object.__setattr__(self, what, v)
        for what, v in (("theta0", th0), ("lo", lo), ("hi", hi)):
            object.__setattr__(self, what, tuple(float(x) for x in v))

    @property
    def N(self) -> int:
        return len(self.theta0) - 1

    @property
    def states(self) -> tuple[str, ...]:
        return tuple(f"w.{i + 1}" for i in range(self.N)) + ("theta_hat.g",)

    @property
    def param_names(self) -> tuple[str, ...]:
        idx = [str(i + 1) for i in range(self.N)] + ["g"]
        return (("gamma", "gamma_g", "delta_f", "delta_g") + tuple(f"lo.{i}" for i in idx)
                + tuple(f"hi.{i}" for i in idx) + ("mode", "sigma", "nu", "s0"))

    def param_vector(self) -> np.ndarray:
        return np.array((self.gamma, self.gamma_g, self.delta_f, self.delta_g)
                        + self.lo + self.hi
                        + (float(ROBUST_MODES[self.robust]), self.sigma, self.nu, self.s0),
                        dtype=float)

    def declare(self, context: Mapping) -> Declaration:
        idx = [str(i + 1) for i in range(self.N)] + ["g"]
        return Declaration(
            states=self.states, x0=self.theta0,
            # gains and margins > 0; Theta a box lo < hi (slide 13)
            params=(ParamGroup("", self.param_names, tuple(self.param_vector()),
                               ranges={**{k: POSITIVE for k in ("gamma", "gamma_g", "delta_f",
                                                                "delta_g")},
                                       "mode": ParamRange(lo=0.0, hi=3.0, integer=True),
                                       **{k: NONNEGATIVE for k in ("sigma", "nu", "s0")}},
                               ordered=tuple((f"lo.{i}", f"hi.{i}") for i in idx)),),
            signals=(Signal("theta_w", shape=self.N + 1, source="x"),),
            calls=(Call(_approx_law, ("x", "phi_f", "v", "ePB", "p", "dx")),))

    def dynamics(self, theta, phi, u: float, s: float) -> np.ndarray:
        """Checked ``theta_hat'``, shape (N + 1,); ``u`` is the G weight's regressor ``v``
        (``u`` itself for ``m = 0``)."""
        th = finite_array(theta, "theta_hat", self.N + 1)
        ph = finite_array(phi, "phi", self.N)
        out = np.empty(self.N + 1)
        _approx_law(th, ph, float(u), float(s), self.param_vector(), out)
        return out
