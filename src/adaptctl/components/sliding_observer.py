"""Adaptive-gain smooth sliding observer in the coordinates z = T(x) (sliding paper eqs. (17)-(32)).

For an affine model in form (11), ``z_i' = z_(i+1) + L_g L_f^(i-1) h u`` (i < n),
``z_n' = L_f^n h + L_g L_f^(n-1) h u`` (:class:`adaptctl.symbolic.AffineModel`), the observer
is (17), with the sliding surface ``S_o = y - z_hat_1``::

    z_hat' = A_c z_hat + psi_hat_o(z_hat, y, u) - Gamma S_o + |Theta(t)| s(k_o S_o)

with ``s = tanh`` (smooth switching) or ``s = sign`` (the relay, for comparison),
``Gamma = -A_c b - sigma b`` from (18) and ``Theta`` from (23)
(:mod:`adaptctl.design.sliding`). ``psi_hat_o`` is evaluated with the observer's own
(nominal) model parameters at ``x_hat = T^-1(y, z_hat_2, ..., z_hat_n)`` (the measured
``y`` in place of ``z_hat_1``, as in the paper's robot observer (43); a reconstruction) or
at ``T^-1(z_hat)``.

Gains: the lambda-modification (32), ``theta_i' = -lambda_i theta_i - vartheta_i |S_o|``,
starting from ``theta_i(0) = -Theta_i^(23) < 0``; it keeps ``theta_i < 0``. The paper's
constant-gain form (17) injects ``+Theta tanh``, so a negative ``theta_i`` injected as it
stands would destabilise the observer: the sign is resolved by injecting ``|theta_i(t)|``
(docs/sliding.md, "sign convention"). With ``adaptive = 0`` the gains stay at their initial
values (``theta_i' = 0``), the constant-gain observer (17).

Loop declaration (:mod:`adaptctl.sim.contract`): states ``z_hat.1..n``, ``theta_o.1..n``;
parameters ``observer.k_o``, ``observer.adaptive`` (0/1), ``observer.relay`` (0/1),
``observer.Gamma_i``, ``observer.lambda_i``, ``observer.vartheta_i`` and the nominal model
``observer.nom.<name>``; reads the measurement (``y_meas``) and ``u``; writes ``z_hat``,
``theta_o`` (views of its state), ``psi_hat = [L_f^n h, L_g L_f^i h (i < n)]`` at ``x_hat``
(read by the sliding controller), ``S_o`` and ``newton_work`` (the scratch of the
Newton inverse, when ``T`` has no symbolic inverse).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from adaptctl._jit import kernel
from adaptctl.components._base import finite_array, finite_number, kernel_ref
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import (NONNEGATIVE, POSITIVE, Call, Component, Declaration,
                                   ParamGroup, ParamRange, Signal)

#: observer modes: (adaptive, relay)
MODES = {"adaptive": (1.0, 0.0), "constant": (0.0, 0.0), "relay": (0.0, 1.0),
         "adaptive-relay": (1.0, 1.0)}


@kernel
def _switching(s_o, p):
    # the injection's switching term: sign(S_o) (relay) or tanh(k_o S_o); p as below
    if p[2] != 0.0:
        return 1.0 if s_o > 0.0 else (-1.0 if s_o < 0.0 else 0.0)
    return math.tanh(p[0] * s_o)


@kernel
def _gain_law(x, s_o, p, n, dx):
    # (32): theta_i' = -lambda_i theta_i - vartheta_i |S_o| (0 with adaptive = 0), the gains
    # at x[n:2n] and their rates into dx[n:2n]; p as below
    if p[1] != 0.0:
        a = abs(s_o)
        for i in range(n):
            dx[n + i] = -p[3 + n + i] * x[n + i] - p[3 + 2 * n + i] * a
    else:
        for i in range(n):
            dx[n + i] = 0.0


@kernel
def _sliding_observer_rhs(x, y, u, psi, p, dx):
    # x = [z_hat (n), theta (n)]; psi = [Lf^n h, Lg Lf^0 h, ..., Lg Lf^(n-1) h] at x_hat
    # p = [k_o, adaptive, relay, Gamma (n), lambda (n), vartheta (n)]
    n = x.size // 2
    s_o = y - x[0]
    sw = _switching(s_o, p)
    for i in range(n):
        nxt = x[i + 1] if i < n - 1 else psi[0]
        dx[i] = nxt + psi[1 + i] * u - p[3 + i] * s_o + abs(x[n + i]) * sw
    _gain_law(x, s_o, p, n, dx)


@kernel
def _surface(x, y):
    return y - x[0]


@dataclass(frozen=True)
class SlidingObserver(Component):
    """The smooth sliding observer (17) with the lambda-modified gains (32).

    Parameters
    ----------
    psi : numba dispatcher
        ``psi(zh, y, p, work, out)`` of :meth:`adaptctl.symbolic.AffineModel.kernels`.
    nominal : mapping str -> float
        The observer's model parameters (the paper's hat values), in the model's order.
    Gamma : tuple of float, shape (n,)
        From (18).
    theta0 : tuple of float, shape (n,)
        Initial gains ``theta_i(0)``; the paper's ``-Theta^(23)`` (only ``|theta_i|`` is
        injected).
    k_o : float
        Slope of ``tanh(k_o S_o)``.
    lam, vartheta : tuple of float, shape (n,)
        lambda-modification rates (32), ``> 0``.
    mode : {"adaptive", "constant", "relay", "adaptive-relay"}
    z0 : tuple of float, shape (n,)
        ``z_hat(0)`` (zero by default).
    measurement : str
        The measured signal it reads.
    newton : bool
        ``psi`` inverts ``T`` by Newton's iteration and needs the scratch ``newton_work``.
    name : str
    """

    psi: object
    nominal: Mapping[str, float]
    Gamma: tuple[float, ...]
    theta0: tuple[float, ...]
    k_o: float = 1000.0
    lam: tuple[float, ...] = ()
    vartheta: tuple[float, ...] = ()
    mode: str = "adaptive"
    z0: tuple[float, ...] = ()
    measurement: str = "y_meas"
    newton: bool = False
    name: str = "observer"

    kind = "observer"

    def __post_init__(self):
        kernel_ref(self.psi)
        n = len(self.Gamma)
        if n < 1:
            raise ParameterError("Gamma must have n >= 1 entries")
        object.__setattr__(self, "Gamma", tuple(finite_array(self.Gamma, "Gamma", n)))
        object.__setattr__(self, "theta0", tuple(finite_array(self.theta0, "theta0", n)))
        finite_number(self.k_o, "observer k_o", positive=True,
                      hint="k_o >= 100 for the flexible-joint robot (docs/sliding.md)")
        for what in ("lam", "vartheta"):
            v = getattr(self, what)
            v = finite_array(v if len(v) else np.full(n, 0.01 if what == "lam" else 1.0),
                             f"observer {what}", n)
            if np.any(v < 0):
                raise ParameterError(f"observer {what} must be >= 0, got {list(v)}")
            object.__setattr__(self, what, tuple(v))
        if self.mode not in MODES:
            raise ParameterError(f"observer mode {self.mode!r} is not one of {', '.join(MODES)}")
        z0 = finite_array(self.z0 if len(self.z0) else np.zeros(n), "z_hat(0)", n)
        object.__setattr__(self, "z0", tuple(z0))
        object.__setattr__(self, "nominal", {k: float(v) for k, v in dict(self.nominal).items()})

    @property
    def n(self) -> int:
        return len(self.Gamma)

    def param_vector(self) -> np.ndarray:
        a, r = MODES[self.mode]
        return np.array((self.k_o, a, r) + self.Gamma + self.lam + self.vartheta, dtype=float)

    @property
    def param_names(self) -> tuple[str, ...]:
        n = self.n
        return (("k_o", "adaptive", "relay") + tuple(f"Gamma_{i + 1}" for i in range(n))
                + tuple(f"lambda_{i + 1}" for i in range(n))
                + tuple(f"vartheta_{i + 1}" for i in range(n)))

    @property
    def param_ranges(self) -> dict[str, ParamRange]:
        """``k_o > 0``; the lambda-modification rates and ``vartheta_i`` >= 0 (32); the mode
        flags ``adaptive``, ``relay`` 0 or 1."""
        flag = ParamRange(lo=0.0, hi=1.0, integer=True, why="a mode flag")
        out = {"k_o": POSITIVE, "adaptive": flag, "relay": flag}
        out.update({n: NONNEGATIVE for n in self.param_names
                    if n.startswith(("lambda_", "vartheta_"))})
        return out

    def declare(self, context: Mapping) -> Declaration:
        n = self.n
        nom = tuple(f"nom.{k}" for k in self.nominal)
        return Declaration(
            states=tuple(f"z_hat.{i + 1}" for i in range(n))
            + tuple(f"theta_o.{i + 1}" for i in range(n)),
            x0=self.z0 + self.theta0,
            params=(ParamGroup("obs", self.param_names, tuple(self.param_vector()),
                               ranges=self.param_ranges),
                    ParamGroup("model", nom, tuple(self.nominal.values()))),
            signals=(Signal("z_hat", shape=n, source=f"x[0:{n}]"),
                     Signal("theta_o", shape=n, source=f"x[{n}:{2 * n}]"),
                     Signal("psi_hat", shape=n + 1,
                            labels=("psi_hat.Lfn",) + tuple(f"psi_hat.LgLf{i}" for i in range(n))),
                     Signal("S_o"),
                     # Newton's scratch: empty with a symbolic T^-1 (so that nothing
                     # unwritten is recorded)
                     Signal("newton_work", shape=3 * n + n * n if self.newton else 0)),
            calls=(Call(self.psi, ("x", self.measurement, "p.model", "out:newton_work",
                                   "out:psi_hat")),
                   Call(_surface, ("x", self.measurement), returns="S_o"),
                   Call(_sliding_observer_rhs, ("x", self.measurement, "u", "psi_hat", "p.obs",
                                                "dx"))))

    def dynamics(self, x, y: float, u: float) -> np.ndarray:
        """Checked vector field, shape (2n,)."""
        x = finite_array(x, "observer state", 2 * self.n)
        psi = np.empty(self.n + 1)
        work = np.empty(3 * self.n + self.n**2)
        self.psi(x, float(y), np.array(list(self.nominal.values())), work, psi)
        dx = np.empty(2 * self.n)
        _sliding_observer_rhs(x, float(y), float(u), psi, self.param_vector(), dx)
        return dx
