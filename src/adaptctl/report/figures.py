"""The report's figures: matplotlib (Agg) drawn to PNG and embedded as base64.

Each function returns a :class:`matplotlib.figure.Figure`; :func:`png_base64` turns one into
the text of a ``data:image/png;base64,...`` URL and closes it, so a report holds no file
but its own page. Failed runs are drawn apart (red crosses) where they have a value.
"""

from __future__ import annotations

import base64
import io as _io
import math

import numpy as np


def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def png_base64(fig, dpi: int = 80) -> str:
    """The figure as base64 PNG text (the figure is closed)."""
    buf = _io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=dpi)
    finally:
        pyplot().close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _grid(n: int, ncols: int = 4):
    ncols = max(1, min(ncols, n))
    return int(math.ceil(n / ncols)), ncols


def histograms(values: dict, ok: np.ndarray):
    """One histogram per metric over the ``ok`` runs.

    Parameters
    ----------
    values : dict name -> ndarray, shape (R,)
    ok : ndarray of bool, shape (R,)
        The runs whose status is ``ok``.
    """
    plt = pyplot()
    names = list(values)
    nr, nc = _grid(len(names))
    fig, axes = plt.subplots(nr, nc, figsize=(3.2 * nc, 2.4 * nr), squeeze=False)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.08, top=0.92, hspace=0.6, wspace=0.3)
    for ax, name in zip(axes.flat, names):
        v = np.asarray(values[name], dtype=float)[ok]
        v = v[np.isfinite(v)]
        if v.size:
            ax.hist(v, bins=min(30, max(5, int(np.sqrt(v.size)) + 1)), color="#3572b0",
                    edgecolor="white", linewidth=0.4)
        else:
            ax.text(0.5, 0.5, "no finite value", ha="center", va="center",
                    transform=ax.transAxes)
        ax.set_title(name, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.locator_params(axis="x", nbins=4)
    for ax in list(axes.flat)[len(names):]:
        ax.set_visible(False)
    return fig


def scatter(param: str, x: np.ndarray, values: dict, ok: np.ndarray):
    """Each metric against the swept parameter ``param`` (failed runs as red crosses)."""
    plt = pyplot()
    names = list(values)
    nr, nc = _grid(len(names))
    fig, axes = plt.subplots(nr, nc, figsize=(3.2 * nc, 2.4 * nr), squeeze=False)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.08, top=0.92, hspace=0.6, wspace=0.3)
    x = np.asarray(x)
    numeric = x.dtype.kind in "fiu"
    if not numeric:  # a string-valued parameter: one category per value
        cats = sorted(set(x.tolist()))
        x = np.array([cats.index(v) for v in x.tolist()], dtype=float)
    for ax, name in zip(axes.flat, names):
        v = np.asarray(values[name], dtype=float)
        ax.plot(x[ok], v[ok], ".", ms=4, color="#3572b0", label="ok")
        bad = ~ok & np.isfinite(v)
        if bad.any():
            ax.plot(x[bad], v[bad], "x", ms=5, color="#c0392b", label="not ok")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel(param, fontsize=8)
        ax.tick_params(labelsize=7)
        if numeric:
            ax.locator_params(axis="x", nbins=5)
        else:
            ax.set_xticks(range(len(cats)), cats)
    for ax in list(axes.flat)[len(names):]:
        ax.set_visible(False)
    return fig


def plane(px: str, x: np.ndarray, py: str, y: np.ndarray, values: dict, ok: np.ndarray):
    """Each metric in ``values`` as the colour of its run at ``(x, y)``, the plane of two
    swept parameters (where in Omega the runs converge slowly); runs not ok as red crosses.

    Parameters
    ----------
    px, py : str
        The two parameters' names.
    x, y : ndarray, shape (R,)
    values : dict name -> ndarray, shape (R,)
    ok : ndarray of bool, shape (R,)
    """
    plt = pyplot()
    names = list(values)
    nr, nc = _grid(len(names), 3)
    fig, axes = plt.subplots(nr, nc, figsize=(4.2 * nc, 3.4 * nr), squeeze=False)
    fig.subplots_adjust(left=0.07, right=0.97, bottom=0.1, top=0.9, hspace=0.55, wspace=0.35)
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    for ax, name in zip(axes.flat, names):
        v = np.asarray(values[name], dtype=float)
        good = ok & np.isfinite(v)
        if good.any():
            sc = ax.scatter(x[good], y[good], c=v[good], s=14, cmap="viridis")
            fig.colorbar(sc, ax=ax, shrink=0.85).ax.tick_params(labelsize=7)
        bad = ~ok
        if bad.any():
            ax.plot(x[bad], y[bad], "x", ms=5, color="#c0392b", label="not ok")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel(px, fontsize=8)
        ax.set_ylabel(py, fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(names):]:
        ax.set_visible(False)
    return fig


def trajectory(cols: list[str], data: np.ndarray, title: str):
    """A run's ``trajectory.csv`` columns: ``y`` and ``y_r``, ``e``, ``u``, the estimates.

    Parameters
    ----------
    cols : list of str
        Column names, ``t`` first.
    data : ndarray, shape (N, len(cols))
    """
    plt = pyplot()
    col = {c: data[:, i] for i, c in enumerate(cols)}
    t = col.get("t", np.arange(data.shape[0], dtype=float))
    est = [c for c in cols if c.startswith("theta_hat.")]
    hats = [c for c in cols if c.startswith(("e_hat.", "z_hat."))]
    panels = [p for p in ("track", "e", "u", "est", "hat")
              if (p == "track" and "y" in col) or (p == "e" and "y" in col and "yr" in col)
              or (p == "u" and "u" in col) or (p == "est" and est) or (p == "hat" and hats)]
    if not panels:
        panels = ["other"]
    nr, nc = _grid(len(panels), 2)
    fig, axes = plt.subplots(nr, nc, figsize=(5.2 * nc, 2.3 * nr), squeeze=False)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.08, top=0.92, hspace=0.6, wspace=0.3)
    for ax, p in zip(axes.flat, panels):
        if p == "track":
            ax.plot(t, col["y"], label="y")
            if "yr" in col:
                ax.plot(t, col["yr"], "--", label="y_r")
            ax.set_title("output and reference", fontsize=9)
        elif p == "e":
            ax.plot(t, col["y"] - col["yr"], color="#c0392b")
            ax.set_title("e = y - y_r", fontsize=9)
        elif p == "u":
            ax.plot(t, col["u"], color="#27ae60")
            ax.set_title("u", fontsize=9)
        elif p == "est":
            for c in est:
                ax.plot(t, col[c], label=c)
            ax.set_title("estimates", fontsize=9)
        elif p == "hat":
            for c in hats:
                ax.plot(t, col[c], label=c)
            ax.set_title("observer estimates (peaking)", fontsize=9)
        else:
            for c in cols[1:6]:
                ax.plot(t, col[c], label=c)
            ax.set_title("columns", fontsize=9)
        if len(ax.get_lines()) > 1:
            ax.legend(fontsize=7)
        ax.set_xlabel("t [s]", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    fig.suptitle(title, fontsize=10)
    return fig
