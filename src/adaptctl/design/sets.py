"""Parameter boxes and the invariant-set constants of Khalil, Lecture 4.

References
----------
[K] slide 12 (hyperbox Omega and Omega_delta), slide 3 (``g0 + theta'g != 0`` on the
    enlarged set), slide 14 (``c1 = max_{E0} e'Pe``, ``c2 = max 1/2 theta~' Gamma^-1 theta~``),
    slide 29 (Example 1: ``c1 <= 7.4 alpha``, ``c2 <= 10/gamma``).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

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
