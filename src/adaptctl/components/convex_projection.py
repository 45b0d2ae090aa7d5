"""Parameter projection on an ellipsoid: the smooth projection of Pomet and Praly (Khalil, Lecture 4, slides 12-13).

The lecture projects on a box (:mod:`adaptctl.components.adaptation`) and cites the smooth
projection for a general convex set ``Omega = {theta: P(theta) <= 0}``, ``P`` convex and
smooth (J.-B. Pomet and L. Praly, "Adaptive nonlinear regulation: estimation from the
Lyapunov equation", *IEEE TAC* 37(6), 1992). Here ``Omega`` is the ellipsoid

    P(theta) = (theta - c)' E (theta - c) - 1,     E symmetric positive definite,

enlarged to ``Omega_delta = {P <= delta}``, and the law is

    theta_hat' = Proj(theta_hat, phi)
               = Gamma phi                                              if P <= 0 or grad P' Gamma phi <= 0
               = Gamma phi - (P / delta) Gamma grad P grad P' Gamma phi / (grad P' Gamma grad P)   otherwise,

``grad P = 2 E (theta_hat - c)``. Properties (tested by Hypothesis,
``tests/property/test_convex_projection.py``):

- on the edge of ``Omega_delta`` (``P = delta``) the component of ``Proj`` along
  ``grad P`` vanishes whenever it points out: ``theta_hat(0)`` in ``Omega`` keeps
  ``theta_hat(t)`` in ``Omega_delta``;
- ``theta~' Gamma^-1 (Proj - Gamma phi) <= 0`` for ``theta`` in ``Omega`` (by convexity,
  ``theta~' grad P(theta_hat) >= P(theta_hat) - P(theta) > 0`` where the correction acts),
  so the Lyapunov argument of slide 13 is kept;
- ``Proj`` is continuous: the factor ``P / delta`` is 0 on the edge of ``Omega``.

Kernel contract: ``rhs(th, phi, p, dth)`` with ``p = [gamma(q), c(q), E(q*q) row-major,
delta]``.

The ellipsoid law is a component with the box law's state and signal names
(``theta_hat.<name>``, ``phi_s`` read), so it fills the Khalil loop's ``adaptation`` slot
(``Scenario.build(..., adaptation=EllipsoidProjectionLaw(...))``), and a scenario file
declares it with ``[design] Omega = {type = "ellipsoid", ...}``. The loop checks the sign
condition on a constant ``g0 + theta'g`` over the ellipsoid ``Omega_delta`` itself
(:attr:`ellipsoid`; closed form). A file's design (:func:`adaptctl.analysis.khalil_design`
with an :class:`~adaptctl.design.sets.Ellipsoid`) computes ``c2`` and the saturation
levels over the ellipsoid; a built-in scenario given this law from Python keeps the
levels of its own box, valid for an ellipsoid inside it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from adaptctl._jit import kernel
from adaptctl.components._base import as_tuple, finite_array
from adaptctl.design.sets import Box, Ellipsoid
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import POSITIVE, Call, Component, Declaration, ParamGroup, Signal


@kernel
def _ellipsoid_proj_rhs(th, phi, p, dth):
    q = th.size
    d = p[2 * q + q * q]
    # P(theta_hat) and grad P = 2 E (theta_hat - c)
    P = -1.0
    gpg = 0.0  # grad P' Gamma grad P
    gpf = 0.0  # grad P' Gamma phi
    for i in range(q):
        gi = 0.0
        for j in range(q):
            gi += 2.0 * p[2 * q + i * q + j] * (th[j] - p[q + j])
        P += 0.5 * gi * (th[i] - p[q + i])
        dth[i] = gi  # grad P, for the moment
        gpg += gi * p[i] * gi
        gpf += gi * p[i] * phi[i]
    if P > 0.0 and gpf > 0.0 and gpg > 0.0:
        f = P / d * gpf / gpg
        for i in range(q):
            dth[i] = p[i] * phi[i] - f * p[i] * dth[i]
    else:
        for i in range(q):
            dth[i] = p[i] * phi[i]


@dataclass(frozen=True)
class EllipsoidProjectionLaw(Component):
    """``theta_hat' = Proj(theta_hat, phi)`` on the ellipsoid ``(theta - c)' E (theta - c)
    <= 1`` enlarged by ``delta`` (module docstring).

    Parameters
    ----------
    center : tuple of float, shape (q,)
    E : array_like, shape (q, q)
        Symmetric positive definite.
    delta : float
        ``Omega_delta = {P <= delta}``, > 0.
    gamma : float or tuple of float
        Diagonal of Gamma, > 0.
    theta0 : tuple of float, shape (q,)
        Initial estimate, in Omega.
    names : tuple of str
        The parameters' names (``theta_hat.<name>``).
    """

    center: tuple[float, ...]
    E: tuple[tuple[float, ...], ...]
    delta: float
    gamma: float | tuple[float, ...]
    theta0: tuple[float, ...]
    names: tuple[str, ...]
    name: str = "law"

    kind = "law"
    rhs = staticmethod(_ellipsoid_proj_rhs)

    def __post_init__(self):
        q = len(self.names)
        c = finite_array(self.center, "ellipsoid center", q)
        E = np.asarray(self.E, dtype=float)
        if E.shape != (q, q) or not np.all(np.isfinite(E)) or not np.allclose(E, E.T):
            raise ParameterError(f"E must be a finite symmetric {q}x{q} matrix")
        if np.linalg.eigvalsh(E).min() <= 0:
            raise ParameterError("E must be positive definite (an ellipsoid)",
                                 hint="e.g. E = diag(1/r_i^2) for semi-axes r_i")
        if not self.delta > 0:
            raise ParameterError(f"delta must be > 0, got {self.delta}")
        g = np.broadcast_to(np.asarray(self.gamma, dtype=float), (q,))
        if not np.all(np.isfinite(g)) or np.any(g <= 0):
            raise ParameterError(f"gamma must be > 0, got {self.gamma}")
        th0 = finite_array(self.theta0, "initial estimate theta_hat(0)", q)
        if self.P(th0) > 0:
            raise ParameterError("the initial estimate theta_hat(0) must lie in Omega",
                                 hint="(theta0 - c)' E (theta0 - c) <= 1")
        object.__setattr__(self, "center", as_tuple(c))
        object.__setattr__(self, "E", tuple(map(tuple, E)))
        object.__setattr__(self, "gamma", as_tuple(g))
        object.__setattr__(self, "theta0", as_tuple(th0))
        object.__setattr__(self, "names", tuple(self.names))

    @property
    def p(self) -> int:
        return len(self.names)

    def P(self, theta) -> float:
        """``(theta - c)' E (theta - c) - 1``."""
        d = np.asarray(theta, dtype=float) - np.asarray(self.center)
        return float(d @ np.asarray(self.E) @ d - 1.0)

    def param_vector(self) -> np.ndarray:
        return np.concatenate([self.gamma, self.center, np.ravel(self.E), [self.delta]])

    @property
    def param_names(self) -> tuple[str, ...]:
        q = self.p
        return (tuple(f"gamma.{n}" for n in self.names) + tuple(f"center.{n}" for n in self.names)
                + tuple(f"E_{i + 1}{j + 1}" for i in range(q) for j in range(q)) + ("delta",))

    def bounding_box(self, level: float | None = None) -> Box:
        """The smallest box holding ``{P <= level}`` (default ``Omega_delta``:
        ``|theta_i - c_i| <= sqrt((1 + level) (E^-1)_ii)``), for the design computed over
        boxes."""
        lv = self.delta if level is None else float(level)
        r = np.sqrt((1.0 + lv) * np.diag(np.linalg.inv(np.asarray(self.E))))
        c = np.asarray(self.center)
        return Box(tuple(c - r), tuple(c + r), self.names)

    @property
    def ellipsoid(self) -> Ellipsoid:
        """``Omega_delta`` itself, ``{(theta - c)'E(theta - c) <= 1 + delta}``."""
        return Ellipsoid(self.center, self.E, self.names, 1.0 + self.delta)

    @property
    def omega(self) -> Box:
        """The box that holds Omega (what a design over boxes uses)."""
        return self.bounding_box(0.0)

    @property
    def omega_delta(self) -> Box:
        """The box that holds ``Omega_delta``."""
        return self.bounding_box()

    def declare(self, context: Mapping) -> Declaration:
        ranges = {f"gamma.{n}": POSITIVE for n in self.names}
        ranges["delta"] = POSITIVE
        return Declaration(
            states=tuple(f"theta_hat.{n}" for n in self.names), x0=self.theta0,
            params=(ParamGroup("", self.param_names, tuple(self.param_vector()),
                               ranges=ranges),),
            signals=(Signal("theta_hat", shape=self.p, source="x"),),
            calls=(Call(_ellipsoid_proj_rhs, ("x", "phi_s", "p", "dx")),))

    def dynamics(self, theta_hat: Sequence[float], phi: Sequence[float]) -> np.ndarray:
        """Checked ``Proj(theta_hat, phi)``, shape (q,)."""
        th = finite_array(theta_hat, "theta_hat", self.p)
        ph = finite_array(phi, "phi", self.p)
        out = np.empty(self.p)
        _ellipsoid_proj_rhs(th, ph, self.param_vector(), out)
        return out


__all__ = ["EllipsoidProjectionLaw"]
