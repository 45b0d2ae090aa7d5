"""Chattering measures of a control signal on a fixed sampling grid (docs/sliding.md).

A count of du/dt sign changes depends on how u is sampled (an independent re-implementation
of the sliding paper's robot measured 641 / 594 / 305 / 126 changes per second at 0.1 / 1 /
2 / 5 ms sampling in the noisy scenario), so every measure here resamples ``u`` onto one
fixed grid, 1 ms by default, by linear interpolation of the saved trajectory (save at
``dt_save <= grid`` for the number to mean what it says):

- ``sign_changes_per_s``: sign changes of the forward difference of ``u`` per second;
- ``total_variation_per_s``: ``sum |u_(k+1) - u_k|`` per second;
- ``high_frequency_power_share``: the share of the power of ``u - mean(u)`` above
  ``cutoff_hz`` (periodogram on the grid, :func:`scipy.signal.periodogram`).

:func:`smoothness` gives the same three measures as the approximation scenarios report them
(issue 29; docs/approximation-control.md): the high-frequency share on the *save* grid
(:func:`high_frequency_power_share`, 5 Hz by default), the sign changes of du/dt and the
total variation on the 1 ms grid (:func:`sign_changes_per_s`,
:func:`total_variation_per_s`), each after a transient ``t0``, with the windows and grids
stated in the result.
"""

from __future__ import annotations

import numpy as np

from adaptctl.errors import ParameterError


def _window(t, u, grid: float, t0):
    """``(g, u(g))``: ``u`` linearly interpolated onto ``t0 + grid k`` up to ``t[-1]``, or
    up to the last sample before the first non-finite one (what an early stop leaves)."""
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    if t.ndim != 1 or t.shape != u.shape or t.size < 3:
        raise ParameterError("the measures need t and u of the same length >= 3")
    bad = ~(np.isfinite(t) & np.isfinite(u))
    if bad.any():
        cut = int(np.argmax(bad))
        t, u = t[:cut], u[:cut]
        if t.size < 3:
            raise ParameterError("the measures need 3 finite samples of u before it stops")
    if not (np.isfinite(grid) and grid > 0):
        raise ParameterError(f"grid must be > 0, got {grid}")
    a = t[0] if t0 is None else max(float(t0), t[0])
    k = int(np.floor((t[-1] - a) / grid + 1e-9))
    if k < 2:
        raise ParameterError(f"the window [{a}, {t[-1]}] holds fewer than 3 grid points")
    g = a + grid * np.arange(k + 1)
    return g, np.interp(g, t, u)


def sign_changes_per_s(t, u, *, grid: float = 1e-3, t0: float | None = None) -> float:
    """Sign changes of the forward difference of ``u`` per second on a ``grid``-spaced
    resampling of ``[t0, t_end]`` (zero differences are skipped).

    Parameters
    ----------
    t, u : array_like, shape (M,)
        Times (increasing) and values.
    grid : float
        Resampling step [s] (1 ms by default); ``u`` is interpolated linearly, so a save
        grid coarser than ``grid`` can only under-count.
    t0 : float, optional
        Start of the window (default ``t[0]``).

    Returns
    -------
    float
        Changes per second. A sine of frequency ``f`` gives ``2 f``, a triangle wave too.
    """
    g, ug = _window(t, u, grid, t0)
    s = np.sign(np.diff(ug))
    s = s[s != 0]
    return float(np.count_nonzero(s[1:] != s[:-1]) / (g[-1] - g[0]))


def total_variation_per_s(t, u, *, grid: float = 1e-3, t0: float | None = None) -> float:
    """``sum_k |u(g_(k+1)) - u(g_k)|`` per second on a ``grid``-spaced resampling of
    ``[t0, t_end]``.

    Parameters
    ----------
    t, u : array_like, shape (M,)
    grid : float
        Resampling step [s].
    t0 : float, optional
        Start of the window (default ``t[0]``).

    Returns
    -------
    float
        ``a`` for a ramp of slope ``a``; ``4 A f`` for ``A sin(2 pi f t)`` over whole periods.
    """
    g, ug = _window(t, u, grid, t0)
    return float(np.sum(np.abs(np.diff(ug))) / (g[-1] - g[0]))


def high_frequency_power_share(t, u, *, cutoff_hz: float = 5.0, t0: float | None = None,
                               grid: float | None = None) -> float:
    """The share of the power of ``u - mean(u)`` above ``cutoff_hz``.

    The periodogram (:func:`scipy.signal.periodogram`, boxcar window) of ``u`` on a uniform
    grid from ``t0``: the save grid itself (``grid=None``: the median step of ``t``, onto
    which ``u`` is interpolated, an identity for a uniform save grid).

    Parameters
    ----------
    t, u : array_like, shape (M,)
    cutoff_hz : float
        The cut-off [Hz]; power at frequencies strictly above it counts.
    t0 : float, optional
        Start of the window, after the transient (default ``t[0]``).
    grid : float, optional
        The sampling step [s] (default: the save grid's).

    Returns
    -------
    float in [0, 1]
        0 for a constant ``u``; about 0 for a sine below the cut-off, about 1 above it
        (exactly, for whole periods on the grid).
    """
    from scipy.signal import periodogram

    t = np.asarray(t, dtype=float)
    if grid is None:
        grid = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    g, ug = _window(t, u, grid, t0)
    f, pxx = periodogram(ug - ug.mean(), fs=1.0 / grid)
    total = float(np.sum(pxx))
    return float(np.sum(pxx[f > cutoff_hz]) / total) if total > 0 else 0.0


def smoothness(t, u, *, t0: float, cutoff_hz: float = 5.0, grid: float = 1e-3) -> dict:
    """The smooth-control measures of the approximation scenarios' ``summary.json``.

    Parameters
    ----------
    t, u : array_like, shape (M,)
        The saved times (a uniform save grid) and ``u``.
    t0 : float
        Start of the window: the measures are over ``[t0, t_end]``, after the transient.
    cutoff_hz : float
        Cut-off of the high-frequency share [Hz].
    grid : float
        Grid of the sign changes and the total variation [s] (1 ms).

    Returns
    -------
    dict
        ``u_hf_power_share`` (on the save grid), ``u_sign_changes_per_s`` and
        ``u_total_variation_per_s`` (on ``grid``), and ``u_smoothness``: the window, the
        cut-off, both grids and whether ``u`` was resampled (a save grid other than
        ``grid``: linear interpolation, which cannot add sign changes, so a coarser save
        grid under-counts them).
    """
    t = np.asarray(t, dtype=float)
    save = float(np.median(np.diff(t)))
    return {
        "u_hf_power_share": high_frequency_power_share(t, u, cutoff_hz=cutoff_hz, t0=t0),
        "u_sign_changes_per_s": sign_changes_per_s(t, u, grid=grid, t0=t0),
        "u_total_variation_per_s": total_variation_per_s(t, u, grid=grid, t0=t0),
        "u_smoothness": {"window_s": [max(float(t0), float(t[0])), float(t[-1])],
                         "cutoff_hz": float(cutoff_hz), "hf_grid_s": save,
                         "sign_changes_grid_s": float(grid),
                         "resampled": bool(abs(save - grid) > 1e-9 * grid)},
    }


def chattering(t, u, *, grid: float = 1e-3, t0: float | None = None,
               cutoff_hz: float = 20.0) -> dict:
    """Chattering measures of ``u(t)`` on a ``grid``-spaced sampling of ``[t0, t_end]``.

    Parameters
    ----------
    t, u : array_like, shape (N,)
        Saved times (increasing) and control values.
    grid : float
        Sampling step of the measures [s].
    t0 : float, optional
        Start of the window (default: ``t[0]``).
    cutoff_hz : float
        Frequency above which power counts as chattering [Hz].

    Returns
    -------
    dict with ``grid_s``, ``window_s``, ``sign_changes_per_s``, ``total_variation_per_s``,
    ``high_frequency_power_share``, ``cutoff_hz``.
    """
    from scipy.signal import periodogram

    g, ug = _window(t, u, grid, t0)
    du = np.diff(ug)
    s = np.sign(du)
    s = s[s != 0]
    span = g[-1] - g[0]
    f, pxx = periodogram(ug - ug.mean(), fs=1.0 / grid)
    total = float(np.sum(pxx))
    share = float(np.sum(pxx[f > cutoff_hz]) / total) if total > 0 else 0.0
    return {"grid_s": grid, "window_s": [float(g[0]), float(g[-1])],
            "sign_changes_per_s": float(np.count_nonzero(s[1:] != s[:-1]) / span),
            "total_variation_per_s": float(np.sum(np.abs(du)) / span),
            "high_frequency_power_share": share, "cutoff_hz": cutoff_hz}
