"""The lecture's theorems as measurements: orders in eps and d, exponential rates, T1, eta.

Khalil, Lecture 4 (adaptive control with high-gain observers) states its results as
orders of magnitude and rates, not numbers:

- slides 22-23 and 29: after a finite time ``T1`` the saturations are inactive, and the
  mean-square tracking error is ``O(eps)``;
- slides 24-25 and 30: under persistent excitation (PE)
  ``||(e, theta~, eta)(t)|| <= k1 exp(-gamma1 (t - t1)) ||(e, theta~, eta)(t1)||``, with the
  scaled observer errors ``eta_i = (e_i - e_hat_i) / eps^(n-i)`` (slide 19), and the
  output-feedback trajectories approach the state-feedback ones as ``eps -> 0``;
- slides 46-47 (Aloliwi and Khalil 1997): with a disturbance bounded by ``d1`` the
  mean-square error is ``O(eps + d1)``, and under PE every variable reaches a ball of
  radius ``O(sqrt(d1))``.

This module turns recorded runs into those quantities, so that
:func:`adaptctl.studies.epsilon_study` can put a measured order beside each statement:

- :func:`last_saturated`: ``T1``, the last save time at which a saturation is active;
- :func:`scaled_observer_error`: ``max_i |eta_i(t)|``;
- :func:`decay_rate`: the exponential rate of a signal, fitted with its confidence;
- :func:`order_fit`: the slope of ``log q`` against ``log eps`` (or ``log d``), fitted only
  over the range of points where ``q`` is monotone, and that range.

Why these fits are written here: the choice of the points to fit (the monotone range, the
envelope and its floor) is the measurement's definition, which no library provides. The
Student quantile is scipy's (``scipy.special.stdtrit``); the regression's slope and
standard error are the three lines of ``scipy.stats.linregress``, written out because
importing ``scipy.stats`` costs more than a whole study of Example 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["DecayRate", "OrderFit", "decay_rate", "last_saturated", "monotone_range",
           "order_fit", "scaled_observer_error", "tail_sup"]


# ---------------------------------------------------------------------------------------
# T1 and eta


def last_saturated(t: np.ndarray, pairs) -> float:
    """``T1``: the last save time at which any saturation is active, 0 if none ever is.

    Parameters
    ----------
    t : ndarray, shape (N,)
        The save grid.
    pairs : iterable of (ndarray, ndarray), each shape (N,)
        ``(unsaturated, saturated)`` signals (``psi, psi^s`` and each ``phi_i, phi_i^s``):
        a saturation is active where they differ (the clip returns its argument unchanged
        inside the level, so equality is exact). NaN samples (after an early stop) count as
        not reached.

    Returns
    -------
    float
        Resolved to the save grid: a saturation active only between two save points is
        not seen.
    """
    active = np.zeros(t.shape, dtype=bool)
    for a, s in pairs:
        a = np.asarray(a, dtype=float)
        s = np.asarray(s, dtype=float)
        active |= np.isfinite(a) & np.isfinite(s) & (a != s)
    return float(t[active].max()) if active.any() else 0.0


def scaled_observer_error(e: np.ndarray, e_hat: np.ndarray, eps: float) -> np.ndarray:
    """``max_i |eta_i(t)|`` with ``eta_i = (e_i - e_hat_i) / eps^(n-i)`` (slide 19).

    Parameters
    ----------
    e, e_hat : ndarray, shape (n, N)
        The true tracking error and the observer's estimate on the save grid.
    eps : float

    Returns
    -------
    ndarray, shape (N,)
    """
    e = np.atleast_2d(np.asarray(e, dtype=float))
    e_hat = np.atleast_2d(np.asarray(e_hat, dtype=float))
    n = e.shape[0]
    scale = float(eps) ** (n - 1 - np.arange(n))
    return np.max(np.abs(e - e_hat) / scale[:, None], axis=0)


# ---------------------------------------------------------------------------------------
# exponential rate


def tail_sup(a: np.ndarray) -> np.ndarray:
    """``sup_{s >= t} |a(s)|`` at every sample: the tightest non-increasing envelope.

    A bound ``|a(t)| <= k exp(-gamma t)`` holds for ``a`` exactly when it holds for this
    envelope, which has none of ``a``'s oscillation (``e`` follows a sinusoidal reference).
    """
    a = np.abs(np.asarray(a, dtype=float))
    return np.maximum.accumulate(a[::-1])[::-1]


@dataclass(frozen=True)
class DecayRate:
    """An exponential rate ``gamma`` fitted to ``log sup_{s >= t} |a(s)|``.

    Attributes
    ----------
    rate : float
        ``gamma`` [1/s]; > 0 decays. NaN when fewer than ``min_points`` points were left.
    ci : float
        Half-width of the 95 % confidence interval of ``rate`` (Student's t on the
        regression's standard error). The envelope's samples are not independent, so read
        it as the fit's precision, not a probability.
    t0, t1 : float
        The fitted time window.
    points : int
        Envelope samples fitted.
    decades : float
        How far the envelope fell over the window (``log10`` of the ratio).
    """

    rate: float
    ci: float
    t0: float
    t1: float
    points: int
    decades: float

    def __str__(self) -> str:
        if not math.isfinite(self.rate):
            return "n/a"
        return (f"{self.rate:.3g} +- {self.ci:.2g} /s over [{self.t0:g}, {self.t1:g}] s "
                f"({self.decades:.1f} decades)")


def decay_rate(t: np.ndarray, a: np.ndarray, t0: float, *, floor: float = 1e-4,
               points: int = 20, min_points: int = 5) -> DecayRate:
    """Fit ``|a(t)| ~ k exp(-gamma t)`` on ``t >= t0`` through its envelope :func:`tail_sup`.

    The envelope is sampled at ``points`` evenly spaced times from ``t0`` to the end, and
    only while it stays above ``floor`` times its value at ``t0``: once the signal reaches
    the integrator's accuracy it stops decaying, and those samples would bias the rate
    toward 0. The last sample (where the envelope is the last value itself) is left out.

    Parameters
    ----------
    t : ndarray, shape (N,)
    a : ndarray, shape (N,)
        NaN samples (after an early stop) end the record.
    t0 : float
        Start of the fit (after the transient, e.g. the study's ``t_skip``).
    floor : float
        Relative floor of the envelope (default four decades).
    points, min_points : int
        Envelope samples taken, and needed for a fit.

    Returns
    -------
    DecayRate
        ``rate >= 0`` up to the fit's noise: the envelope never rises, so a growing signal
        reads as no decay (rate ~0), never as a negative rate; its size is in the
        study's ``ball_*`` columns.
    """
    if min_points < 3:
        raise ValueError(f"min_points must be >= 3 (a slope and its error), got {min_points}")
    t = np.asarray(t, dtype=float)
    a = np.asarray(a, dtype=float)
    reached = np.isfinite(a)
    if not reached.all():
        stop = int(np.argmin(reached))
        t, a = t[:stop], a[:stop]
    keep = t >= t0
    t, a = t[keep], a[keep]
    nan = DecayRate(math.nan, math.nan, float(t0), math.nan, 0, math.nan)
    if t.size < 2:
        return nan
    env = tail_sup(a)
    grid = np.linspace(t[0], t[-1], points + 1)[:-1]
    idx = np.unique(np.searchsorted(t, grid))  # a coarse record: each sample once
    env_s = env[idx]
    if not env_s[0] > 0:
        return nan
    above = env_s > floor * env_s[0]
    last = int(np.argmin(above)) if not above.all() else above.size
    tt, ee = t[idx[:last]], env_s[:last]
    if tt.size < min_points:
        return DecayRate(math.nan, math.nan, float(tt[0]), float(tt[-1]), int(tt.size),
                         float(np.log10(ee[0] / ee[-1])))
    slope, se = _slope_and_error(tt, np.log(ee))
    from scipy.special import stdtrit  # Student's quantile

    half = float(stdtrit(tt.size - 2, 0.975) * se)
    return DecayRate(-slope + 0.0, half, float(tt[0]), float(tt[-1]), int(tt.size),
                     float(np.log10(ee[0] / ee[-1])))


def _slope_and_error(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares slope of ``y`` on ``x`` and its standard error, as
    ``scipy.stats.linregress`` gives them (a test checks it). Written out because importing
    ``scipy.stats`` costs 0.5-1.5 s a process, more than a whole study of Example 1."""
    xm = x - x.mean()
    sxx = float(xm @ xm)
    slope = float(xm @ (y - y.mean())) / sxx
    resid = y - y.mean() - slope * xm
    return slope, math.sqrt(float(resid @ resid) / (x.size - 2) / sxx)


# ---------------------------------------------------------------------------------------
# orders of magnitude


def monotone_range(x: np.ndarray, q: np.ndarray) -> tuple[int, int]:
    """The longest run of consecutive points, in increasing ``x``, where ``q`` increases.

    Parameters
    ----------
    x, q : ndarray, shape (N,)
        ``x`` increasing (``eps`` or ``d``); points where ``q`` is not finite and > 0 break
        the run.

    Returns
    -------
    (i0, i1) : int
        ``x[i0:i1]`` is the range (``i1 - i0 >= 2``), or ``(0, 0)`` when no two consecutive
        points qualify. Between runs of one length, the one at the smallest ``x`` (the
        asymptotic regime of ``eps -> 0``) is taken.
    """
    q = np.asarray(q, dtype=float)
    ok = np.isfinite(q) & (q > 0)
    best, start = (0, 0), None
    for i in range(len(q)):
        if not ok[i]:
            start = None
            continue
        if start is None or not q[i] > q[i - 1]:
            start = i
        if i + 1 - start >= 2 and i + 1 - start > best[1] - best[0]:
            best = (start, i + 1)
    return best


@dataclass(frozen=True)
class OrderFit:
    """The slope of ``log q`` against ``log x`` over the range where ``q`` is monotone.

    Attributes
    ----------
    slope : float
        1 means ``q = O(x)``; NaN when no two consecutive points increase.
    lo, hi : float
        The fitted range of ``x``.
    points, total : int
        Points fitted, and points with a finite ``q > 0``.
    first : float
        The slope between the range's two smallest ``x`` (the asymptotic order, where a
        fit over the range mixes in a plateau at large ``x``).
    """

    slope: float
    lo: float
    hi: float
    points: int
    total: int
    first: float = math.nan

    def __str__(self) -> str:
        if not math.isfinite(self.slope):
            return f"no monotone range ({self.total} points)"
        tail = f"; {self.first:.2f} at the smallest two" if self.points > 2 else ""
        return (f"{self.slope:.2f} over [{self.lo:g}, {self.hi:g}] "
                f"({self.points} of {self.total} points{tail})")


def order_fit(x, q) -> OrderFit:
    """:class:`OrderFit` of ``q`` against ``x`` (any order; sorted here; points with
    ``x <= 0``, such as ``d = 0``, are left out, since ``log x`` needs ``x > 0``)."""
    x = np.asarray(x, dtype=float)
    q = np.asarray(q, dtype=float)
    pos = x > 0
    x, q = x[pos], q[pos]
    if np.unique(x).size != x.size:
        raise ValueError("order_fit needs each x once (a repeated eps or d has no slope)")
    order = np.argsort(x)
    x, q = x[order], q[order]
    total = int(np.sum(np.isfinite(q) & (q > 0)))
    i0, i1 = monotone_range(x, q)
    if i1 - i0 < 2:
        return OrderFit(math.nan, math.nan, math.nan, 0, total)
    lx, lq = np.log(x[i0:i1]), np.log(q[i0:i1])
    slope = float(np.polyfit(lx, lq, 1)[0])
    first = float((lq[1] - lq[0]) / (lx[1] - lx[0]))
    return OrderFit(slope, float(x[i0]), float(x[i1 - 1]), i1 - i0, total, first)
