"""Certainty-equivalence adaptive controller with saturation (Khalil, Lecture 4, slides 10-11, 15-16; spec A.4, A.6).

    psi  = (-K e + y_r^(n) - f0(e + Y_r, z) - theta_hat' f(e + Y_r, z)) / (g0 + theta_hat' g)
    phi  = 2 e'Pb [f(e + Y_r, z) + g psi]               (psi unsaturated inside phi)
    psi^s = S sat(psi / S),   phi^s_i = S_i sat(phi_i / S_i)

The control is ``v = psi^s`` and the adaptive law is driven by ``phi^s``. In output
feedback ``e`` is the observer's ``e_hat`` (slide 21); in state feedback it is the true
tracking error. An infinite level means "no saturation". For ``m > 0`` the controller
owns the ``m`` integrators ``z = (u, ..., u^(m-1))`` of the dynamic extension (slide 5),
started from ``z0``; the plant receives ``u = z_1`` and ``v = u^(m)`` drives the chain.

Kernel contract: ``control(e, YR, th, f0v, fv, p, out)`` with
``p = [K(n), 2Pb(n), g0, g(q), S, S_i(q)]`` and
``out = [psi, psi^s, phi(q), phi^s(q)]``, shape (2 + 2q,).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from adaptctl._jit import inline_kernel, kernel

from adaptctl.components._base import as_tuple, finite_array
from adaptctl.components.model import IOModel
from adaptctl.design.polynomials import chain_matrices
from adaptctl.errors import ParameterError


@inline_kernel
def _clip(x, level):
    # level * sat(x / level), written so that level = inf means "no saturation".
    if x > level:
        return level
    if x < -level:
        return -level
    return x


@kernel
def _ce_control(e, YR, th, f0v, fv, p, out):
    n = e.size
    q = th.size
    num = YR[n] - f0v
    pbe = 0.0
    for i in range(n):
        num -= p[i] * e[i]
        pbe += p[n + i] * e[i]
    den = p[2 * n]
    for j in range(q):
        num -= th[j] * fv[j]
        den += th[j] * p[2 * n + 1 + j]
    psi = num / den
    out[0] = psi
    out[1] = _clip(psi, p[2 * n + 1 + q])
    for j in range(q):
        ph = pbe * (fv[j] + p[2 * n + 1 + j] * psi)
        out[2 + j] = ph
        out[2 + q + j] = _clip(ph, p[2 * n + 2 + q + j])


@dataclass(frozen=True)
class CertaintyEquivalenceController:
    """``psi`` and ``phi`` of slides 10-11 for an :class:`IOModel`, with saturation levels.

    Parameters
    ----------
    model : IOModel
    K : tuple of float, shape (n,)
        Gain with ``A - bK`` Hurwitz.
    P : ndarray, shape (n, n)
        Solution of ``P A_m + A_m' P = -Q``.
    S : float
        Saturation level of ``psi`` (``inf``: none).
    S_phi : tuple of float, shape (p,)
        Saturation levels of ``phi_i``.
    z0 : tuple of float, shape (m,)
        Initial state of the input integrators ``z(0) = (u, ..., u^(m-1))(0)`` (default 0).
    """

    model: IOModel
    K: tuple[float, ...]
    P: tuple[tuple[float, ...], ...]
    S: float = float("inf")
    S_phi: tuple[float, ...] = ()
    z0: tuple[float, ...] = ()

    control = staticmethod(_ce_control)

    def __post_init__(self):
        n, q = self.model.n, self.model.p
        object.__setattr__(self, "K", as_tuple(finite_array(self.K, "K", n)))
        P = np.asarray(self.P, dtype=float)
        if P.shape != (n, n) or not np.all(np.isfinite(P)):
            raise ParameterError(f"P must be a finite {n}x{n} matrix, got shape {P.shape}")
        object.__setattr__(self, "P", tuple(map(tuple, P)))
        S_phi = self.S_phi if len(self.S_phi) else (float("inf"),) * q
        S_phi = np.broadcast_to(np.asarray(S_phi, dtype=float), (q,))
        for name, lev in [("S", self.S)] + [(f"S_{i + 1}", s) for i, s in enumerate(S_phi)]:
            if not lev > 0:
                raise ParameterError(f"saturation level {name} must be > 0, got {lev}")
        object.__setattr__(self, "S_phi", as_tuple(S_phi))
        m = self.model.m
        z0 = self.z0 if len(self.z0) else np.zeros(m)
        object.__setattr__(self, "z0", as_tuple(finite_array(z0, "z0 = (u, ..., u^(m-1))(0)", m)))

    @property
    def states(self) -> tuple[str, ...]:
        """Names of the input-integrator states, ``z.1 .. z.m`` (``z_i = u^(i-1)``)."""
        return tuple(f"z.{i + 1}" for i in range(self.model.m))

    @property
    def Pb2(self) -> np.ndarray:
        """``2 P b`` (so that ``2 e'Pb = Pb2 . e``), shape (n,)."""
        _, b, _ = chain_matrices(self.model.n)
        return 2.0 * np.asarray(self.P) @ b

    def param_vector(self) -> np.ndarray:
        m = self.model
        return np.concatenate([self.K, self.Pb2, [m.g0], m.g, [self.S], self.S_phi])

    def evaluate(self, e, YR, theta_hat, z=()) -> dict[str, np.ndarray | float]:
        """Checked ``psi, psi^s, phi, phi^s`` at ``(e, Y_R, theta_hat, z)``; ``z`` shape (m,)."""
        m = self.model
        e = finite_array(e, "e", m.n)
        YR = finite_array(YR, "Y_R", m.n + 1)
        th = finite_array(theta_hat, "theta_hat", m.p)
        f0v, fv = m.evaluate(e + YR[: m.n], z)
        out = np.empty(2 + 2 * m.p)
        _ce_control(e, YR, th, f0v, fv, self.param_vector(), out)
        return {"psi": out[0], "psi_s": out[1], "phi": out[2:2 + m.p], "phi_s": out[2 + m.p:]}
