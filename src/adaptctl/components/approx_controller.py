"""Approximation-based feedback linearization with the Seshagiri-Khalil robustifying term
(Khalil, *High-Gain Observers in Nonlinear Feedback Control*, Lecture 4, slides 49 and 55-61;
reconstruction in docs/equations.md, A.13).

For the normal form ``x_n' = F(x) + G(x) u`` (``m = 0``) with ``e = x - Y_r``::

    e_s   = sat(e_hat)  component-wise at e_sat_i        (slide 61: saturate outside e'Pe <= c)
    x_hat = e_s + (y_r, ..., y_r^(n-1))
    F_hat = f_0(x_hat) + theta_f' phi_f(x_hat),   G_hat = g_0(x_hat) + theta_g     (slides 49, 55)
    w     = -K e_s + y_r^(n) - F_hat
    s     = e_s' P B
    rho   = 1 + |w| / k_0                                                    [R] (A.13)
    v_1   = -(lambda rho / (1 - lambda/k_0)) sat(rho s / (2 mu))             [R] (slide 57)
    u     = (w + v_1) / G_hat                                                (slides 49, 56)

- Farrell-Polycarpou (slide 49): ``f_0, g_0`` known, ``v_1 = 0`` (``robust = 0``), and no
  saturation (``e_sat = 0``).
- Seshagiri-Khalil: ``f_0 = g_0 = 0``, with ``v_1`` and the saturation.

The constant weight ``theta_g`` is the regressor ``phi_g = 1`` (docs/approximation-control.md).
With the saturation and the robust term, ``V' <= -e'Qe + lambda mu`` (C.25; a test samples
it). ``u`` is limited to ``|u| <= u_max`` when ``u_max > 0`` (default: no limit).

Dynamic extension (``m > 0``; slides 53-54, spec A.2): for ``y^(n) = F(x, z) + G(x, z)
u^(m)`` the controller owns the integrators ``z_1 = u, ..., z_m = u^(m-1)`` (``z_i' =
z_(i+1)``, ``z_m' = v``, started from ``z0``), the law above gives ``v = u^(m)`` (the
limit ``u_max`` then applies to ``v``), the plant receives ``u = z_1``, and ``F_hat``,
``G_hat`` (with ``f_0, g_0``) are evaluated at ``xz_hat = [x_hat, z]`` (n + m entries).

Kernel contracts: ``_saturated_estimate(e_hat, YR, sat, out)`` writes ``[e_s | x_hat]``;
``_approx_control(e_s, YR, phi, th, f0, g0, p, out)`` writes ``[u, F_hat, G_hat, s, v_1,
rho]``, with ``p = [K (n) | PB (n) | lambda, k_0, mu, robust, u_max]``.

Loop declaration: states ``z.1 .. z.m`` (none for ``m = 0``); parameters
``controller.K.<i>``, ``controller.PB.<i>``, ``controller.lam``, ``controller.k0``,
``controller.mu``, ``controller.robust``, ``controller.u_max``, ``controller.e_sat.<i>``
and ``controller.nominal.<name>`` (the known ``f_0, g_0``); reads ``e_hat`` (``e`` in the
explicit state-feedback mode), ``YR``, the regressor ``phi_f`` and the weights
``theta_w``; writes ``e_s``, ``x_hat``, ``u``, ``v`` (``v = u`` for ``m = 0``, ``v =
u^(m)`` otherwise), ``F_hat``, ``G_hat``, ``ePB``, ``v1`` and ``rho``; for ``m > 0`` also
``z`` (the integrators) and ``xz_hat = [x_hat, z]``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from adaptctl._jit import kernel
from adaptctl.components._base import as_tuple, finite_array, kernel_ref
from adaptctl.components.controller import _clip, _integrator_chain  # slide 53's z chain
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import (NONNEGATIVE, POSITIVE, Call, Component, Declaration,
                                   ParamGroup, ParamRange, Signal)

#: entries of the controller's output vector ``ac``
OUTPUTS = ("u", "F_hat", "G_hat", "ePB", "v1", "rho")


@kernel
def _zero(x, p):
    return 0.0


@kernel
def _saturated_estimate(e_hat, YR, sat, out):
    n = e_hat.size
    for i in range(n):
        e = e_hat[i]
        m = sat[i]
        if m > 0.0:
            if e > m:
                e = m
            elif e < -m:
                e = -m
        out[i] = e
        out[n + i] = e + YR[i]


@kernel
def _join(x, z, out):
    # xz = [x, z]: the approximator's point on X x Z (slide 55)
    n = x.size
    for i in range(n):
        out[i] = x[i]
    for i in range(z.size):
        out[n + i] = z[i]


@kernel
def _approx_control(e_s, YR, phi, th, f0, g0, p, out):
    n = e_s.size
    N = phi.size
    Fh = f0
    for i in range(N):
        Fh += th[i] * phi[i]
    Gh = g0 + th[N]
    w = YR[n] - Fh
    s = 0.0
    for i in range(n):
        w -= p[i] * e_s[i]
        s += p[n + i] * e_s[i]
    lam = p[2 * n]
    k0 = p[2 * n + 1]
    mu = p[2 * n + 2]
    rho = 1.0 + abs(w) / k0
    v1 = 0.0
    if p[2 * n + 3] != 0.0 and lam > 0.0:
        v1 = -lam * rho / (1.0 - lam / k0) * _clip(rho * s / (2.0 * mu), 1.0)
    u = (w + v1) / Gh
    umax = p[2 * n + 4]
    if umax > 0.0:
        u = _clip(u, umax)
    out[0] = u
    out[1] = Fh
    out[2] = Gh
    out[3] = s
    out[4] = v1
    out[5] = rho


def robust_control(e_s, YR, phi, theta, f0, g0, K, PB, lam, k0, mu, robust=True, u_max=0.0):
    """Checked ``[u, F_hat, G_hat, s, v_1, rho]`` for one point (the kernel above), shape (6,)."""
    e_s = finite_array(e_s, "e_s")
    n = e_s.size
    phi = finite_array(phi, "phi")
    th = finite_array(theta, "theta", phi.size + 1)
    YR = finite_array(YR, "YR")
    if YR.size < n + 1:
        raise ParameterError(f"YR needs y_r .. y_r^({n}) ({n + 1} entries), got {YR.size}")
    p = np.concatenate([finite_array(K, "K", n), finite_array(PB, "PB", n),
                        [lam, k0, mu, 1.0 if robust else 0.0, u_max]])
    out = np.empty(6)
    _approx_control(e_s, YR, phi, th, float(f0), float(g0), p, out)
    return out


@dataclass(frozen=True)
class ApproximationController(Component):
    """``u = (-K e_s + y_r^(n) - F_hat + v_1) / G_hat`` (module docstring).

    Parameters
    ----------
    K : tuple of float, shape (n,)
        ``A - B K`` Hurwitz.
    PB : tuple of float, shape (n,)
        ``P B`` with ``P (A - B K) + (A - B K)' P = -Q``.
    lam, k0, mu : float
        ``lambda`` (the approximation-error bound), ``k_0`` (``G_hat >= k_0``) and ``mu`` of
        the robust term (slide 57); ``lam = 0`` or ``robust = False`` switch it off.
    robust : bool
    e_sat : tuple of float, shape (n,)
        Saturation levels of ``e_hat`` (0: none).
    f0, g0 : numba dispatchers, optional
        Known parts ``f_0(x, p)``, ``g_0(x, p)`` (Farrell-Polycarpou), evaluated at ``x_hat``
        with ``nominal``; default none (0).
    nominal : mapping str -> float
        The parameters of ``f0`` and ``g0``.
    u_max : float
        Amplitude limit of ``u`` (of ``v = u^(m)`` when ``m > 0``; 0: none).
    m : int
        Number of input integrators of the dynamic extension (slide 53; default 0).
    z0 : tuple of float, shape (m,)
        ``z(0) = (u, ..., u^(m-1))(0)`` (default 0).
    name : str
    """

    K: tuple[float, ...]
    PB: tuple[float, ...]
    lam: float = 0.0
    k0: float = 1.0
    mu: float = 1.0
    robust: bool = True
    e_sat: tuple[float, ...] = ()
    f0: Callable | None = None
    g0: Callable | None = None
    nominal: Mapping[str, float] = field(default_factory=dict)
    u_max: float = 0.0
    m: int = 0
    z0: tuple[float, ...] = ()
    name: str = "controller"

    kind = "controller"

    def __post_init__(self):
        K = finite_array(self.K, "K")
        n = K.size
        object.__setattr__(self, "K", as_tuple(K))
        object.__setattr__(self, "PB", as_tuple(finite_array(self.PB, "PB", n)))
        sat = finite_array(self.e_sat if len(self.e_sat) else np.zeros(n), "e_sat", n)
        if np.any(sat < 0):
            raise ParameterError(f"e_sat must be >= 0 (0: no saturation), got {list(sat)}")
        object.__setattr__(self, "e_sat", as_tuple(sat))
        for what in ("lam", "u_max"):
            v = float(getattr(self, what))
            if not (np.isfinite(v) and v >= 0):
                raise ParameterError(f"{what} must be a finite number >= 0, got {v!r}")
        for what in ("k0", "mu"):
            v = float(getattr(self, what))
            if not (np.isfinite(v) and v > 0):
                raise ParameterError(f"{what} must be a finite number > 0, got {v!r}")
        if self.robust and self.lam >= self.k0:
            raise ParameterError(f"the robust term needs lambda < k0 (slide 55), got lambda = "
                                 f"{self.lam:g}, k0 = {self.k0:g}",
                                 hint="increase N, or raise the lower bound of G_hat")
        for f in (self.f0, self.g0):
            if f is not None:
                kernel_ref(f)
        object.__setattr__(self, "nominal", dict(self.nominal))
        finite_array(list(self.nominal.values()) or [0.0], "nominal parameters")
        m = self.m
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 0:
            raise ParameterError(f"m (input integrators) must be an integer >= 0, got {m!r}")
        object.__setattr__(self, "m", int(m))
        z0 = self.z0 if len(self.z0) else np.zeros(self.m)
        object.__setattr__(self, "z0", as_tuple(finite_array(z0, "z0 = (u, ..., u^(m-1))(0)",
                                                             self.m)) if self.m else ())

    @property
    def states(self) -> tuple[str, ...]:
        """The integrators ``z.1 .. z.m`` (``z_i = u^(i-1)``); empty for ``m = 0``."""
        return tuple(f"z.{i + 1}" for i in range(self.m))

    @property
    def input_signal(self) -> str:
        """The approximator's input: ``x_hat`` (``m = 0``) or ``xz_hat = [x_hat, z]``."""
        return "xz_hat" if self.m else "x_hat"

    @property
    def n(self) -> int:
        return len(self.K)

    @property
    def param_names(self) -> tuple[str, ...]:
        n = self.n
        return (tuple(f"K.{i + 1}" for i in range(n)) + tuple(f"PB.{i + 1}" for i in range(n))
                + ("lam", "k0", "mu", "robust", "u_max"))

    def param_vector(self) -> np.ndarray:
        return np.array(self.K + self.PB + (self.lam, self.k0, self.mu,
                                            1.0 if self.robust else 0.0, self.u_max), float)

    def declare(self, context: Mapping) -> Declaration:
        n, m = self.n, self.m
        nominal = tuple(f"nominal.{k}" for k in self.nominal) or ("nominal.unused",)
        nominal_v = tuple(self.nominal.values()) or (0.0,)
        f0 = self.f0 if self.f0 is not None else _zero
        g0 = self.g0 if self.g0 is not None else _zero
        point = self.input_signal
        # the law's output: u for m = 0, v = u^(m) for m > 0 (then u = z_1)
        out0 = "v" if m else "u"
        names = (out0,) + OUTPUTS[1:]
        signals = [Signal("ex", shape=2 * n,
                          labels=tuple(f"e_s.{i + 1}" for i in range(n))
                          + tuple(f"x_hat.{i + 1}" for i in range(n))),
                   Signal("e_s", shape=n, source=f"ex[0:{n}]",
                          labels=tuple(f"e_s.{i + 1}" for i in range(n))),
                   Signal("x_hat", shape=n, source=f"ex[{n}:{2 * n}]",
                          labels=tuple(f"x_hat.{i + 1}" for i in range(n))),
                   Signal("f0"), Signal("g0"),
                   Signal("ac", shape=len(OUTPUTS), labels=tuple(f"ac.{k}" for k in names)),
                   *(Signal(k, source=f"ac[{i}]", labels=(k,)) for i, k in enumerate(names))]
        calls = [Call(_saturated_estimate, ("e_hat", "YR", "p.sat", "out:ex"))]
        if m:
            signals += [Signal("z", shape=m, source="x"),
                        Signal("u", source="x[0]", labels=("u",)),
                        Signal("xz_hat", shape=n + m)]
            calls.append(Call(_join, ("x_hat", "z", "out:xz_hat")))
        else:
            signals.append(Signal("v", source="ac[0]", labels=("v",)))
        calls += [Call(f0, (point, "p.nominal"), returns="f0"),
                  Call(g0, (point, "p.nominal"), returns="g0"),
                  Call(_approx_control, ("e_s", "YR", "phi_f", "theta_w", "f0", "g0", "p.ctrl",
                                         "out:ac"))]
        if m:
            calls.append(Call(_integrator_chain, ("x", "v", "dx")))
        return Declaration(
            states=self.states, x0=self.z0,
            # k0, mu > 0; lambda, u_max >= 0 (0: no limit); robust a flag; e_sat >= 0
            # (0: no saturation) (slides 53-56)
            params=(ParamGroup("ctrl", self.param_names, tuple(self.param_vector()),
                               ranges={"k0": POSITIVE, "mu": POSITIVE, "lam": NONNEGATIVE,
                                       "u_max": NONNEGATIVE,
                                       "robust": ParamRange(lo=0.0, hi=1.0, integer=True)}),
                    ParamGroup("sat", tuple(f"e_sat.{i + 1}" for i in range(n)), self.e_sat,
                               ranges={f"e_sat.{i + 1}": NONNEGATIVE for i in range(n)}),
                    ParamGroup("nominal", nominal, nominal_v)),
            signals=tuple(signals), calls=tuple(calls),
            state_feedback={"e_hat": "e"})
