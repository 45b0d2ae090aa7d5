"""Parameter boxes and the invariant-set constants of Khalil, Lecture 4.

References
----------
[K] slide 12 (hyperbox Omega and Omega_delta), slide 3 (``g0 + theta'g != 0`` on the
    enlarged set), slide 14 (``c1 = max_{E0} e'Pe``, ``c2 = max 1/2 theta~' Gamma^-1 theta~``),
    slide 29 (Example 1: ``c1 <= 7.4 alpha``, ``c2 <= 10/gamma``).
[PP] J.-B. Pomet and L. Praly, "Adaptive nonlinear regulation: estimation from the
    Lyapunov equation", IEEE TAC 37(6), 1992: the smooth projection on a convex set
    ``{P(theta) <= 0}``, here the ellipsoid ``P = (theta - c)'E(theta - c) - 1`` of
    :class:`Ellipsoid`, enlarged to ``Omega_delta = {P <= delta}``.

Over an ellipsoid the quantities linear in ``theta`` have closed forms: with ``E = L L'``,
``max {v'theta : (theta - c)'E(theta - c) <= r} = v'c + sqrt(r v'E^-1 v)`` (attained at
``theta = c + sqrt(r) E^-1 v / sqrt(v'E^-1 v)``), and ``c2`` over ``theta`` in
``{<= r0}`` and ``theta_hat`` in ``{<= r1}`` is
``(sqrt(r0) + sqrt(r1))^2 lambda_max(L^-1 Gamma^-1 L^-T) / 2`` (:func:`c2_ellipsoid`).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from adaptctl.errors import DesignError


@dataclass(frozen=True)
class Box:
    """A hyperbox ``{theta : lo_i <= theta_i <= hi_i}``.

    Parameters
    ----------
    lo, hi : tuple of float, shape (p,)
        Lower and upper bounds, ``lo_i < hi_i``.
    names : tuple of str, shape (p,), optional
        Component names (e.g. ``("a", "c")``), used in messages.
    """

    lo: tuple[float, ...]
    hi: tuple[float, ...]
    names: tuple[str, ...] = ()

    def __post_init__(self):
        lo = tuple(float(v) for v in np.atleast_1d(self.lo))
        hi = tuple(float(v) for v in np.atleast_1d(self.hi))
        names = tuple(self.names) or tuple(f"theta{i + 1}" for i in range(len(lo)))
        if len(lo) != len(hi) or len(names) != len(lo):
            raise DesignError(f"box: lo, hi and names must have one entry per parameter, "
                              f"got {len(lo)}, {len(hi)}, {len(names)}")
        for n, a, b in zip(names, lo, hi):
            if not (np.isfinite(a) and np.isfinite(b)) or not a < b:
                raise DesignError(f"box: parameter {n!r} needs finite bounds lo < hi, "
                                  f"got [{a}, {b}]")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "names", names)

    @property
    def dim(self) -> int:
        return len(self.lo)

    def enlarged(self, delta: float | Sequence[float]) -> "Box":
        """``Omega_delta = {lo_i - delta_i <= theta_i <= hi_i + delta_i}`` (slide 12)."""
        d = np.broadcast_to(np.asarray(delta, dtype=float), (self.dim,))
        if np.any(~np.isfinite(d)) or np.any(d <= 0):
            raise DesignError(f"delta must be > 0, got {delta}",
                              hint="the lecture uses delta = 0.1")
        return Box(tuple(np.subtract(self.lo, d)), tuple(np.add(self.hi, d)), self.names)

    def contains(self, theta: Sequence[float], tol: float = 0.0) -> bool:
        t = np.asarray(theta, dtype=float)
        return bool(np.all(t >= np.subtract(self.lo, tol)) and np.all(t <= np.add(self.hi, tol)))

    def check_contains(self, theta: Sequence[float], what: str) -> None:
        """Raise :class:`DesignError` naming the first component of ``theta`` outside the box."""
        t = np.asarray(theta, dtype=float)
        for n, v, a, b in zip(self.names, t, self.lo, self.hi):
            if not a <= v <= b:
                raise DesignError(
                    f"{what}: {n} = {v:g} is outside [{a:g}, {b:g}]",
                    hint=f"choose {n} in [{a:g}, {b:g}] or widen the set",
                )

    def corners(self) -> np.ndarray:
        """All ``2^p`` vertices, shape (2^p, p)."""
        return np.array(list(itertools.product(*zip(self.lo, self.hi))), dtype=float)

    def __str__(self) -> str:
        return " x ".join(f"[{a:g}, {b:g}]" for a, b in zip(self.lo, self.hi))


@dataclass(frozen=True)
class Ellipsoid:
    """An ellipsoid ``{theta : (theta - c)' E (theta - c) <= level}`` ([PP]; module docstring).

    Parameters
    ----------
    center : tuple of float, shape (p,)
    E : tuple of tuples, shape (p, p)
        Symmetric positive definite.
    names : tuple of str, shape (p,)
    level : float
        1 for ``Omega``; ``1 + delta`` for ``Omega_delta = {P <= delta}``.
    """

    center: tuple[float, ...]
    E: tuple[tuple[float, ...], ...]
    names: tuple[str, ...] = ()
    level: float = 1.0

    def __post_init__(self):
        c = np.atleast_1d(np.asarray(self.center, dtype=float))
        p = c.size
        E = np.asarray(self.E, dtype=float)
        names = tuple(self.names) or tuple(f"theta{i + 1}" for i in range(p))
        if c.ndim != 1 or not np.all(np.isfinite(c)) or len(names) != p:
            raise DesignError(f"ellipsoid: the center must be {len(names)} finite numbers, "
                              f"got {c.tolist()}")
        if E.shape != (p, p) or not np.all(np.isfinite(E)):
            raise DesignError(f"ellipsoid: E must be a finite {p} x {p} matrix, got shape "
                              f"{E.shape}")
        scale = max(float(np.max(np.abs(E))), np.finfo(float).tiny)
        if np.max(np.abs(E - E.T)) > 1e-12 * scale:
            raise DesignError(f"ellipsoid: E must be symmetric; max |E - E'| = "
                              f"{np.max(np.abs(E - E.T)):.3g}")
        if np.linalg.eigvalsh(E).min() <= 0:
            raise DesignError(f"ellipsoid: E must be positive definite; its smallest "
                              f"eigenvalue is {np.linalg.eigvalsh(E).min():.3g}",
                              hint="E = diag(1/r_i^2) for semi-axes r_i")
        if not (np.isfinite(self.level) and self.level > 0):
            raise DesignError(f"ellipsoid: the level must be > 0, got {self.level}")
        object.__setattr__(self, "center", tuple(float(v) for v in c))
        object.__setattr__(self, "E", tuple(tuple(float(v) for v in row) for row in E))
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "level", float(self.level))

    @property
    def dim(self) -> int:
        return len(self.center)

    def _E(self) -> np.ndarray:
        return np.asarray(self.E, dtype=float)

    def enlarged(self, delta: float) -> "Ellipsoid":
        """``Omega_delta = {P <= delta}``: the level ``1 + delta`` for ``Omega`` ([PP])."""
        d = np.asarray(delta, dtype=float)
        if d.ndim != 0 or not np.isfinite(d) or d <= 0:
            raise DesignError(f"delta must be one number > 0 for an ellipsoid, got {delta}",
                              hint="Omega_delta = {(theta - c)'E(theta - c) <= 1 + delta}")
        return Ellipsoid(self.center, self.E, self.names, self.level + float(d))

    def value(self, theta) -> float:
        """``(theta - c)' E (theta - c)``."""
        d = np.asarray(theta, dtype=float) - np.asarray(self.center)
        return float(d @ self._E() @ d)

    def contains(self, theta, tol: float = 0.0) -> bool:
        return self.value(theta) <= self.level * (1.0 + tol)

    def check_contains(self, theta, what: str) -> None:
        """Raise :class:`DesignError` when ``theta`` lies outside."""
        v = self.value(theta)
        if not v <= self.level:
            pt = ", ".join(f"{n} = {x:g}" for n, x in zip(self.names, np.ravel(theta)))
            raise DesignError(f"{what}: ({pt}) gives (theta - c)'E(theta - c) = {v:.4g} > "
                              f"{self.level:g}", hint="move the center or widen the ellipsoid")

    def extremes(self, V, offset=0.0) -> tuple[np.ndarray, ...]:
        """``(low, high, argmin, argmax)`` of ``offset + v'theta`` over the ellipsoid for
        each row ``v`` of ``V``, shape (N, p): ``offset + v'c -+ sqrt(r v'E^-1 v)`` at
        ``c -+ sqrt(r) E^-1 v / sqrt(v'E^-1 v)`` (exact; ``c`` where ``v = 0``)."""
        V = np.atleast_2d(np.asarray(V, dtype=float))
        c = np.asarray(self.center)
        W = np.linalg.solve(self._E(), V.T).T           # E^-1 v, row by row
        r = np.sqrt(self.level * np.maximum(np.einsum("ij,ij->i", V, W), 0.0))
        mid = offset + V @ c
        nz = np.where(r > 0, r, 1.0)[:, None]
        step = self.level * W / nz                      # sqrt(r) E^-1 v / sqrt(v'E^-1 v)
        return mid - r, mid + r, c - step, c + step

    def support(self, v) -> tuple[float, float]:
        """Exact ``(min, max)`` of ``v'theta`` over the ellipsoid (:meth:`extremes`)."""
        lo, hi, _, _ = self.extremes(v)
        return float(lo[0]), float(hi[0])

    def argmin(self, v) -> np.ndarray:
        """The point of the ellipsoid where ``v'theta`` is smallest (:meth:`extremes`)."""
        return self.extremes(v)[2][0]

    def from_cube(self, U) -> np.ndarray:
        """Points of the ellipsoid from points ``u`` of the cube ``[-1, 1]^p``, shape (N, p):
        ``theta = c + sqrt(level) L^-T u / max(1, |u|)``, ``E = L L'``. Continuous and onto,
        so a maximum over the cube of ``f(theta(u))`` is the maximum over the ellipsoid."""
        U = np.atleast_2d(np.asarray(U, dtype=float))
        scale = np.maximum(1.0, np.sqrt(np.einsum("ij,ij->i", U, U)))[:, None]
        return self._c + (U / scale) @ self._map

    @cached_property
    def _map(self) -> np.ndarray:
        # sqrt(level) L^-1 (right-multiplied: rows u' -> (sqrt(level) L^-T u)')
        return np.sqrt(self.level) * np.linalg.inv(np.linalg.cholesky(self._E()))

    @cached_property
    def _c(self) -> np.ndarray:
        return np.asarray(self.center, dtype=float)

    def bounding_box(self) -> Box:
        """The smallest box that holds the ellipsoid: ``|theta_i - c_i| <= sqrt(r (E^-1)_ii)``."""
        r = np.sqrt(self.level * np.diag(np.linalg.inv(self._E())))
        c = np.asarray(self.center)
        return Box(tuple(c - r), tuple(c + r), self.names)

    def __str__(self) -> str:
        c = ", ".join(f"{n}={x:g}" for n, x in zip(self.names, self.center))
        E = "; ".join(" ".join(f"{x:g}" for x in row) for row in self.E)
        return f"{{(theta - c)'E(theta - c) <= {self.level:g}}}, c = ({c}), E = [{E}]"


def c2_ellipsoid(omega: Ellipsoid, delta: float, gamma) -> float:
    """``c2`` of slide 14 over ``theta`` in ``omega`` and ``theta_hat`` in ``omega`` enlarged
    by ``delta`` (exact): ``(sqrt(r0) + sqrt(r1))^2 lambda_max(L^-1 Gamma^-1 L^-T) / 2``."""
    g = np.broadcast_to(np.asarray(gamma, dtype=float), (omega.dim,))
    Li = np.linalg.inv(np.linalg.cholesky(omega._E()))
    lam = float(np.linalg.eigvalsh(Li @ np.diag(1.0 / g) @ Li.T).max())
    r0, r1 = omega.level, omega.enlarged(delta).level
    return 0.5 * (np.sqrt(r0) + np.sqrt(r1)) ** 2 * lam


def omega_delta(omega: Box, delta: float | Sequence[float]) -> Box:
    """``Omega_delta`` of slide 12; same as ``omega.enlarged(delta)``."""
    return omega.enlarged(delta)


def c1_box(P: np.ndarray, half_widths: Sequence[float]) -> float:
    """``c1 = max e'Pe`` over the box ``E0 = {|e_i| <= w_i}`` (slide 14).

    ``e'Pe`` is convex, so its maximum over a box is attained at a vertex; all ``2^n``
    vertices are evaluated (exact).
    """
    w = np.asarray(half_widths, dtype=float)
    P = np.asarray(P, dtype=float)
    V = np.array(list(itertools.product(*[(-x, x) for x in w])))
    return float(np.max(np.einsum("ki,ij,kj->k", V, P, V)))


def c2_box(omega: Box, delta: float | Sequence[float], gamma: Sequence[float]) -> float:
    """``c2 = max_{theta in Omega, theta_hat in Omega_delta} 1/2 (theta_hat-theta)' Gamma^-1 (theta_hat-theta)``.

    With ``Gamma = diag(gamma)`` the objective separates by component, and the largest
    ``|theta_hat_i - theta_i|`` is ``(hi_i - lo_i) + delta_i`` (exact).
    """
    g = np.broadcast_to(np.asarray(gamma, dtype=float), (omega.dim,))
    d = np.broadcast_to(np.asarray(delta, dtype=float), (omega.dim,))
    width = np.subtract(omega.hi, omega.lo) + d
    return float(0.5 * np.sum(width**2 / g))


def check_gain_nonvanishing(g0: float, g: Sequence[float], box: Box) -> float:
    """Check ``g0 + theta'g != 0`` on ``box`` (assumption of slide 3) and return its minimum modulus.

    ``g0 + theta'g`` is affine in ``theta``, so over a box its range is spanned by the
    vertices: it vanishes somewhere iff the vertex values change sign or one is 0.

    Raises
    ------
    DesignError
        Naming the vertex where the high-frequency gain is smallest in modulus.
    """
    g = np.asarray(g, dtype=float)
    C = box.corners()
    vals = g0 + C @ g
    if vals.min() <= 0.0 <= vals.max():
        def corner(k):
            return "(" + ", ".join(f"{n}={v:g}" for n, v in zip(box.names, C[k])) + ")"
        lo, hi = int(np.argmin(vals)), int(np.argmax(vals))
        raise DesignError(
            f"g0 + theta'g vanishes on Omega_delta = {box}: it is {vals[lo]:g} at the corner "
            f"{corner(lo)} and {vals[hi]:g} at the corner {corner(hi)}",
            hint="shrink Omega or delta so that the high-frequency gain keeps one sign",
        )
    return float(np.abs(vals).min())
