"""The sliding observer with the fault parameter: Marino and Tomei's filtered transformation.

The sliding paper's class (5) (its eqs. (5)-(10); a reconstruction, docs/sliding.md,
"The adaptive observer with the fault parameter") is

    zeta' = A_c zeta + psi_o(zeta, y, u) + Psi(y, u) pi,   y = c' zeta,

with ``zeta = T(x)``, ``A_c`` the upper shift, ``c = e_1`` and ``pi`` a constant (or
piecewise-constant) fault parameter. Marino and Tomei ("Global adaptive observers for
nonlinear systems via filtered transformations", IEEE TAC 37(8), 1992; *Nonlinear Control
Design*, 1995, ch. 5) move ``pi`` into the output equation's direction with the filtered
transformation (6)-(10)::

    z = zeta - M(t) pi,   M = [0; N],   N' = A_N N + B_N Psi(y, u),   N(0) = 0,
    A_N = [-b_bar | (I_(n-2); 0)],   B_N = [-b_bar  I_(n-1)],   b = [1, b_bar] = [1, b_2..b_n],

equivalently ``M' = (I - b c')(A_c M + Psi)``, which gives (7)::

    z' = A_c z + psi_o(zeta, y, u) + b beta' pi,   beta' = c' (A_c M + Psi) = N_1 + Psi_1,
    y = c' z   (the first row of M is 0, so z_1 = zeta_1 = y).

``s^(n-1) + b_2 s^(n-2) + .. + b_n`` is the Hurwitz polynomial of the sliding observer's
gain (18) (``(s + 1)^(n-1)`` by default), so ``A_N`` is Hurwitz and ``M`` stays bounded
for bounded ``u``. The observer is the smooth sliding observer (17)/(32) of
:mod:`adaptctl.components.sliding_observer` written for ``z``, with the term ``b beta' pi_hat``
and the Marino-Tomei law with the lecture's projection on ``[pi_lo, pi_hi]`` (Khalil,
Lecture 4, slide 13; layer ``delta``)::

    zf_hat' = A_c zf_hat + psi_hat_o(z_hat, y, u) - Gamma S_o + |Theta(t)| tanh(k_o S_o)
              + b beta pi_hat,
    pi_hat' = Proj(pi_hat, gamma_pi beta S_o),        S_o = y - zf_hat_1,

and ``z_hat = zf_hat + M pi_hat``, the estimate of ``zeta = T(x)`` that ``psi_hat_o`` is
evaluated at and that the controller reads. The law follows from ``c'(sI - A_c - Gamma
c')^(-1) b = 1/(s + sigma)`` (the paper's identity (20): strictly positive real), so that
``V = z~' P z~ + pi~^2 / gamma_pi`` with ``P b = c`` cancels the ``pi~`` terms. In sliding
(``S_o ~ 0``) the law sees only the smooth ``tanh``'s residual ``S_o ~ z~_2 / (theta_1 k_o)``,
so ``gamma_pi`` must be large (docs/sliding.md measures it).

The actuator fault ``u -> (1 + pi) u`` (:class:`~adaptctl.components.fault.ActuatorFault`)
gives ``Psi(y, u) = [L_g L_f^(i-1) h]_(i=1..n) u``: the observer reads it from its own
``psi_hat`` (the nominal model's ``L_g L_f^i h``), which is output injection only when those
are constants (checked by :class:`~adaptctl.loops.sliding.SlidingLoop`).

With ``gamma_pi = 0`` and ``pi_hat(0) = 0`` the estimate ``z_hat`` equals ``zf_hat``
exactly and every added term is an exact 0: the loop computes what the observer without
the fault parameter computes, bit for bit under a fixed-step method (the added states
``N`` enter an adaptive method's error norm, so its steps differ).

Loop declaration (:mod:`adaptctl.sim.contract`): states ``zf_hat.1..n``, ``theta_o.1..n``,
``N.1..n-1``, ``pi_hat``; parameters those of the sliding observer, ``observer.b_2..b_n``
and ``observer.gamma_pi``, ``observer.pi_lo``, ``observer.pi_hi``, ``observer.delta_pi``;
reads the measurement and ``u``; writes ``z_hat``, ``psi_hat``, ``S_o``, ``beta``,
``phi_pi = beta S_o``, ``theta_o``, ``pi_hat`` and ``newton_work``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from adaptctl._jit import kernel
from adaptctl.components._base import finite_array, finite_number
from adaptctl.components.adaptation import _proj_switches, proj_rate
from adaptctl.components.sliding_observer import (SlidingObserver, _gain_law, _surface,
                                                   _switching)
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import (NONNEGATIVE, POSITIVE, Call, Declaration, ParamGroup,
                                   Signal, Switches)


@kernel
def _zeta_hat(x, out):
    # z_hat = zf_hat + M pi_hat, M = [0; N]; x = [zf (n), theta (n), N (n-1), pi_hat]
    n = out.size
    pi = x[3 * n - 1]
    out[0] = x[0]
    for i in range(1, n):
        out[i] = x[i] + x[2 * n - 1 + i] * pi


@kernel
def _fault_regressor(x, y, u, psi, out):
    # beta = N_1 + Psi_1 with Psi = [Lg Lf^i h] u, and the law's input beta S_o
    n = (x.size + 1) // 3
    beta = x[2 * n] + psi[1] * u if n > 1 else psi[1] * u
    out[0] = beta
    out[1] = beta * (y - x[0])


@kernel
def _fault_observer_rhs(x, y, u, psi, reg, p, pb, pp, dx):
    # x = [zf (n), theta (n), N (n-1), pi_hat]; psi = [Lf^n h, Lg Lf^0 h, ..] at z_hat;
    # reg = [beta, beta S_o]; p = [k_o, adaptive, relay, Gamma, lambda, vartheta] (as the
    # sliding observer); pb = [b_2 .. b_n]; pp = [gamma_pi, pi_lo, pi_hi, delta_pi]
    n = (x.size + 1) // 3
    s_o = y - x[0]
    sw = _switching(s_o, p)
    beta = reg[0]
    pi = x[3 * n - 1]
    bp = beta * pi
    for i in range(n):
        nxt = x[i + 1] if i < n - 1 else psi[0]
        bi = 1.0 if i == 0 else pb[i - 1]
        dx[i] = nxt + psi[1 + i] * u - p[3 + i] * s_o + abs(x[n + i]) * sw + bi * bp
    _gain_law(x, s_o, p, n, dx)
    # N' = A_N N + B_N Psi = -b_bar beta + shift(N) + Psi_(2..n)
    for j in range(n - 1):
        nxt = x[2 * n + j + 1] if j < n - 2 else 0.0
        dx[2 * n + j] = -pb[j] * beta + nxt + psi[2 + j] * u
    dx[3 * n - 1] = proj_rate(pi, reg[1], pp[0], pp[1], pp[2], pp[3])


@dataclass(frozen=True)
class FaultSlidingObserver(SlidingObserver):
    """The sliding observer (17)/(32) with the fault estimate ``pi_hat`` (module docstring).

    Parameters
    ----------
    psi, nominal, Gamma, theta0, k_o, lam, vartheta, mode, z0, measurement, newton, name
        As :class:`~adaptctl.components.sliding_observer.SlidingObserver`.
    b : tuple of float, shape (n,)
        ``[1, b_2, ..., b_n]``: the polynomial of (18), which the filter's ``A_N`` shares.
    gamma_pi : float
        Adaptation gain, >= 0 (0: ``pi_hat`` stays at ``pi0``).
    pi_box : tuple of float, shape (2,)
        ``[pi_lo, pi_hi]``, the set the user knows ``pi`` to lie in; ``pi_hat`` stays in
        ``[pi_lo - delta_pi, pi_hi + delta_pi]`` (slide 13's projection).
    delta_pi : float
        The projection's layer, > 0.
    pi0 : float
        ``pi_hat(0)``, inside the box.
    """

    b: tuple[float, ...] = ()
    gamma_pi: float = 0.0
    pi_box: tuple[float, float] = (-0.5, 0.5)
    delta_pi: float = 0.05
    pi0: float = 0.0

    def __post_init__(self):
        super().__post_init__()
        n = self.n
        if n < 2:
            raise ParameterError("the fault observer needs n >= 2 (the filter N has n - 1 rows)")
        from adaptctl.design.sliding import default_b, observer_gamma

        b = finite_array(self.b if len(self.b) else default_b(n), "observer b", n)
        if b[0] != 1.0:
            raise ParameterError(f"b must start with 1 (b = [1, b_2, ..., b_n]), got {b[0]:g}")
        # A_N shares (18)'s polynomial, and the law's cancellation (P b = c) needs the very
        # b of Gamma = -A_c b - sigma b: check both (sigma = -Gamma_n / b_n)
        sigma = -self.Gamma[-1] / b[-1] if b[-1] != 0 else float("nan")
        try:
            want = observer_gamma(b, sigma)
        except Exception as exc:  # noqa: BLE001 - a DesignError or a bad sigma: say which
            raise ParameterError(f"the fault observer's b = {list(b)} does not fit: {exc}",
                                 hint="give the b of (18), e.g. (s + 1)^(n-1)") from None
        if np.max(np.abs(want - np.asarray(self.Gamma))) > 1e-9 * max(1.0, np.max(np.abs(want))):
            raise ParameterError(f"Gamma = {list(self.Gamma)} is not -A_c b - sigma b for "
                                 f"b = {list(b)}: the law's cancellation (P b = c) needs "
                                 "the b of (18)", hint="build Gamma with observer_gamma(b, sigma)")
        object.__setattr__(self, "b", tuple(float(v) for v in b))
        g = finite_number(self.gamma_pi, "the fault adaptation gain gamma_pi")
        if g < 0:
            raise ParameterError(f"gamma_pi must be >= 0, got {g:g}")
        lo, hi = finite_array(self.pi_box, "the fault box [pi_lo, pi_hi]", 2)
        if not lo < hi:
            raise ParameterError(f"the fault box [{lo:g}, {hi:g}] is empty",
                                 hint="give pi_lo < pi_hi, e.g. [-0.5, 0.5]")
        object.__setattr__(self, "pi_box", (float(lo), float(hi)))
        finite_number(self.delta_pi, "the projection layer delta_pi", positive=True)
        p0 = finite_number(self.pi0, "pi_hat(0)")
        if not lo <= p0 <= hi:
            raise ParameterError(f"pi_hat(0) = {p0:g} lies outside the fault box "
                                 f"[{lo:g}, {hi:g}]")

    def fault_vector(self) -> np.ndarray:
        """``[b_2 .. b_n]``."""
        return np.array(self.b[1:], dtype=float)

    def proj_vector(self) -> np.ndarray:
        """``[gamma_pi, pi_lo, pi_hi, delta_pi]`` (the projection law's layout)."""
        return np.array([self.gamma_pi, *self.pi_box, self.delta_pi], dtype=float)

    def declare(self, context: Mapping) -> Declaration:
        n = self.n
        base = super().declare(context)
        nom = tuple(f"nom.{k}" for k in self.nominal)
        pr = ("gamma_pi", "pi_lo", "pi_hi", "delta_pi")
        return Declaration(
            states=tuple(f"zf_hat.{i + 1}" for i in range(n))
            + tuple(f"theta_o.{i + 1}" for i in range(n))
            + tuple(f"N.{i + 1}" for i in range(n - 1)) + ("pi_hat",),
            x0=self.z0 + self.theta0 + (0.0,) * (n - 1) + (float(self.pi0),),
            params=(ParamGroup("obs", self.param_names, tuple(self.param_vector()),
                               ranges=self.param_ranges),
                    ParamGroup("model", nom, tuple(self.nominal.values())),
                    ParamGroup("filter", tuple(f"b_{i + 2}" for i in range(n - 1)),
                               tuple(self.fault_vector())),
                    ParamGroup("proj", pr, tuple(self.proj_vector()),
                               ranges={"gamma_pi": NONNEGATIVE, "delta_pi": POSITIVE},
                               ordered=(("pi_lo", "pi_hi"),))),
            signals=(Signal("z_hat", shape=n),
                     Signal("zf_hat", shape=n, source=f"x[0:{n}]"),
                     Signal("theta_o", shape=n, source=f"x[{n}:{2 * n}]"),
                     Signal("N", shape=n - 1, source=f"x[{2 * n}:{3 * n - 1}]"),
                     Signal("pi_hat", shape=1, source=f"x[{3 * n - 1}:{3 * n}]",
                            labels=("pi_hat",)),
                     Signal("psi_hat", shape=n + 1,
                            labels=("psi_hat.Lfn",) + tuple(f"psi_hat.LgLf{i}" for i in range(n))),
                     Signal("fault_reg", shape=2, labels=("fault_reg.beta",
                                                           "fault_reg.phi_pi")),
                     Signal("beta", source="fault_reg[0]"),
                     Signal("phi_pi", shape=1, source="fault_reg[1:2]", labels=("phi_pi",)),
                     Signal("S_o"),
                     *[s for s in base.signals if s.name == "newton_work"]),
            calls=(Call(_zeta_hat, ("x", "out:z_hat")),
                   Call(self.psi, ("z_hat", self.measurement, "p.model", "out:newton_work",
                                   "out:psi_hat")),
                   Call(_surface, ("x", self.measurement), returns="S_o"),
                   Call(_fault_regressor, ("x", self.measurement, "u", "psi_hat",
                                           "out:fault_reg")),
                   Call(_fault_observer_rhs, ("x", self.measurement, "u", "psi_hat",
                                              "fault_reg", "p.obs", "p.filter", "p.proj",
                                              "dx"))),
            switches=Switches(_proj_switches, ("pi_hat", "phi_pi", "p.proj"), 3))

    def dynamics(self, x, y: float, u: float) -> np.ndarray:
        """Checked vector field, shape (3n,)."""
        n = self.n
        x = finite_array(x, "observer state", 3 * n)
        zh = np.empty(n)
        _zeta_hat(x, zh)
        psi = np.empty(n + 1)
        work = np.empty(3 * n + n * n)
        self.psi(zh, float(y), np.array(list(self.nominal.values())), work, psi)
        reg = np.empty(2)
        _fault_regressor(x, float(y), float(u), psi, reg)
        dx = np.empty(3 * n)
        _fault_observer_rhs(x, float(y), float(u), psi, reg, self.param_vector(),
                            self.fault_vector(), self.proj_vector(), dx)
        return dx
