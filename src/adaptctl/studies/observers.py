"""The observer study: estimation error, peaking and tracking against eps and the noise level.

A smaller ``eps`` brings the output-feedback loop closer to state feedback but amplifies
measurement noise: the ``i``-th derivative estimate's steady-state error behaves about as
``a eps + b delta / eps^(i-1)`` for a noise of size ``delta`` (Khalil, *High-Gain Observers
in Nonlinear Feedback Control*, Lecture 4, slides 22-25; Ahrens and Khalil, Automatica
45(4), 2009), so each noise level has a best ``eps``, about ``((i-1) b delta / a)^(1/i)``,
which moves as ``delta^(1/n)`` for the highest one. The study measures this for each
observer of the family (:mod:`adaptctl.components.observer_family`).

:func:`observer_study` is a sweep (:func:`adaptctl.studies.sweep.sweep`) over the grid
``observer x eps x noise`` (the noise level is the measurement noise's standard deviation,
``noise.std``; ``eps`` and the noise are entries of the parameter array, each observer one
compiled loop), so it resumes, writes ``runs.parquet/`` and runs on Dask as a sweep does.
Each run records ``e_hat``, the true ``e`` (privileged: the monitor's), ``y``, ``y_r`` and
``u`` on the save grid, and the study computes per run (after the transient ``t >=
t_skip``, the peaks before it):

- ``est_rms_<i>``: the rms of ``e_hat_i - e_i``, the steady-state error of each estimate;
- ``peak_<i>``: the largest ``|e_hat_i|`` during the transient;
- ``rms_e``: the rms tracking error ``y - y_r``;
- ``u_hf_share``: the share of ``u``'s power above ``hf_hz`` (5 Hz) after the transient
  (the mean removed; the save grid must resolve it: ``dt_save <= 1 / (4 hf_hz)``).

Per observer and derivative, :func:`fit_tradeoff` fits ``a eps + b delta / eps^(i-1)`` to
every run at once, all noise levels together (non-negative least squares,
``scipy.optimize.nnls``, in relative terms), and reports for each noise level the model's
best ``eps`` (:func:`best_eps`; ``inf`` without noise: the error then only falls with
``eps``), the grid's measured best ``eps``, and the fit's largest relative residual. Per
observer (the lowest noise level) it fits the slope of ``log peak_i`` against
``log(1/eps)``.

Files in ``DIR``: ``observer_study.csv`` (one row a run), ``observer_fit.csv`` (one row an
observer, noise and derivative), ``observer_peaks.csv`` (the peaking slopes),
``observer_study.json`` (the settings), with ``--plot`` ``observer_tradeoff.png`` and
``observer_peaking.png``; and the sweep's ``study.json`` and ``runs.parquet/``.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from adaptctl import __version__
from adaptctl.errors import ParameterError

#: The high-frequency cutoff of ``u_hf_share`` [Hz].
HF_HZ = 5.0


def hf_share(u: np.ndarray, dt: float, hf_hz: float = HF_HZ) -> float:
    """The share of ``u``'s power (mean removed) above ``hf_hz``, from its FFT."""
    u = np.asarray(u, dtype=float)
    u = u[np.isfinite(u)]
    if u.size < 8:
        return math.nan
    U = np.fft.rfft(u - u.mean())
    f = np.fft.rfftfreq(u.size, dt)
    p = np.abs(U) ** 2
    tot = p[1:].sum()
    return float(p[f > hf_hz].sum() / tot) if tot > 0 else 0.0


def fit_tradeoff(eps: Sequence[float], err: Sequence[float], delta: Sequence[float] | float,
                 i: int) -> dict:
    """Fit ``err ~ a eps + b delta / eps^(i-1)`` over every point, every noise level at once.

    ``delta`` is each point's noise level (one number: the same for all). Each point is
    weighted by ``1/err`` (relative residuals: the errors span decades); ``a, b >= 0``
    (``scipy.optimize.nnls``). Returns ``a``, ``b`` and ``max_rel_residual``; the model's
    best eps at a noise level is :func:`best_eps`.
    """
    from scipy.optimize import nnls

    e = np.asarray(eps, dtype=float)
    y = np.asarray(err, dtype=float)
    d = np.broadcast_to(np.asarray(delta, dtype=float), e.shape)
    ok = np.isfinite(y) & (y > 0)
    if ok.sum() < 2:
        return {"a": math.nan, "b": math.nan, "max_rel_residual": math.nan}
    e, y, d = e[ok], y[ok], d[ok]
    A = np.column_stack([e, d / e ** (i - 1)]) / y[:, None]
    coef, _ = nnls(A, np.ones_like(y))
    return {"a": float(coef[0]), "b": float(coef[1]),
            "max_rel_residual": float(np.abs(A @ coef - 1.0).max())}


def best_eps(a: float, b: float, delta: float, i: int) -> float:
    """The minimiser of ``a eps + b delta / eps^(i-1)``: ``((i-1) b delta / a)^(1/i)``
    (``inf`` without a noise term or for ``i = 1``, ``0`` without the ``a`` term)."""
    if not (b > 0 and delta > 0 and i > 1):
        return math.inf
    if not a > 0:
        return 0.0
    return ((i - 1) * b * delta / a) ** (1.0 / i)


def peak_slope(eps: Sequence[float], peak: Sequence[float]) -> float:
    """The least-squares slope of ``log peak`` against ``log(1/eps)``."""
    e = np.asarray(eps, dtype=float)
    p = np.asarray(peak, dtype=float)
    ok = np.isfinite(p) & (p > 0)
    if ok.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(1.0 / e[ok]), np.log(p[ok]), 1)[0])


@dataclass(frozen=True)
class ObserverStudy:
    """The study's rows, fits and settings."""

    scenario: str
    n: int
    rows: tuple[dict, ...]
    fits: tuple[dict, ...]
    peaks: tuple[dict, ...]
    settings: dict

    def curve(self, observer: str, noise: float, key: str):
        r = sorted((x for x in self.rows if x["observer"] == observer and x["noise"] == noise),
                   key=lambda x: x["eps"])
        return np.array([x["eps"] for x in r]), np.array([x[key] for x in r], dtype=float)


def _columns(n: int) -> tuple[str, ...]:
    return (("observer", "eps", "noise") + tuple(f"est_rms_{i}" for i in range(1, n + 1))
            + tuple(f"peak_{i}" for i in range(1, n + 1))
            + ("rms_e", "u_hf_share", "status", "wall_s"))


def observer_study(scenario, observers: Sequence[str], eps_values: Sequence[float],
                   noise_values: Sequence[float], *, t_skip: float | None = None,
                   overrides: Mapping[str, object] | None = None,
                   out_dir: str | os.PathLike | None = None, progress=None, note=None,
                   workers: int | None = None, dask=None) -> ObserverStudy:
    """Run the study (module docstring); see :func:`adaptctl.studies.sweep.sweep` for
    ``out_dir`` (resumed with the same settings), ``workers`` and ``dask``.

    Parameters
    ----------
    scenario : Scenario or str
        A Khalil scenario (or file): its plant must give its output derivatives (the true
        ``e`` the estimates are compared with).
    observers : sequence of str
        Names of :data:`adaptctl.components.observer_family.OBSERVERS`.
    eps_values, noise_values : sequence of float
        ``eps > 0``; noise standard deviations ``>= 0``.
    t_skip : float, optional
        The transient's end [s] (default: half the horizon).
    progress : callable(k, total, row), optional
        Called as each row comes back.
    """
    from adaptctl import io
    from adaptctl.components.observer_family import OBSERVERS
    from adaptctl.scenarios import get

    sc = get(scenario) if isinstance(scenario, (str, os.PathLike)) else scenario
    obs = [str(o) for o in observers]
    bad = [o for o in obs if o not in OBSERVERS]
    if not obs or bad:
        raise ParameterError(f"--observer {bad[0] if bad else '(none)'!r} is not one of: "
                             + ", ".join(OBSERVERS))
    eps = [float(e) for e in eps_values]
    noise = [float(v) for v in noise_values]
    if not eps or any(not (0 < e < math.inf) for e in eps):
        raise ParameterError("--eps needs finite values > 0", hint="e.g. --eps 0.02,0.01,0.005")
    if not noise or any(not (v >= 0) or not math.isfinite(v) for v in noise):
        raise ParameterError("--noise needs finite values >= 0", hint="e.g. --noise 0,1e-4,1e-3")
    for what, vals in (("--observer", obs), ("--eps", eps), ("--noise", noise)):
        if len(set(vals)) != len(vals):
            raise ParameterError(f"{what} repeats a value: {vals}", hint="give each value once")
    if "observer" not in sc.param_names:
        raise ParameterError(f"scenario {sc.name} has no observer slot of the family",
                             hint="the study takes the Khalil scenarios and files")
    over = dict(overrides or {})
    base = sc.resolve(over)
    setup, _ = sc.build(over)
    loop = setup.loop
    n = loop.controller.model.n
    if loop.plant.output_derivatives is None:
        raise ParameterError(f"scenario {sc.name}: the plant gives no output derivatives, so "
                             "the estimates cannot be compared with the true e")
    T = float(setup.t_final)
    ts = T / 2 if t_skip is None else float(t_skip)
    if not 0 < ts < T:
        raise ParameterError(f"--t-skip {ts:g} must lie in (0, T = {T:g})")
    dt = float(setup.dt_save)
    if dt > 1.0 / (4 * HF_HZ):
        raise ParameterError(f"dt_save = {dt:g} s cannot resolve u above {HF_HZ:g} Hz",
                             hint=f"--set dt_save={1 / (8 * HF_HZ):g} or smaller")
    settings = json.loads(json.dumps({
        "adaptctl": __version__, "scenario": sc.name, "observers": obs, "eps": eps,
        "noise": noise, "t_skip": ts, "T": T, "hf_hz": HF_HZ,
        "parameters": {k: v for k, v in base.items() if k not in ("eps", "observer")}}))
    if out_dir is None:
        return _run(sc, n, obs, eps, noise, ts, over, settings, progress, note, workers, dask,
                    None)
    out = io.prepare_output_dir(out_dir)
    with io.DirectoryLock(out, "observer study"):
        return _run(sc, n, obs, eps, noise, ts, over, settings, progress, note, workers, dask,
                    out)


def _run(sc, n, obs, eps, noise, ts, over, settings, progress, note, workers, dask, out):
    from adaptctl import io
    from adaptctl.analysis.metrics import TrajectoryMetrics
    from adaptctl.studies.sweep import SweepInterrupted, sweep
    from adaptctl.studies.sweep_store import finished_rows

    est = tuple(f"e_hat.{i}" for i in range(1, n + 1))
    true = tuple(f"e.{i}" for i in range(1, n + 1))
    cols = _columns(n)
    post_cols = tuple(c for c in cols if c not in ("observer", "eps", "noise", "status"))
    total = len(obs) * len(eps) * len(noise)
    started, written = finished_rows(out)
    new = [0]

    def compute(point, t, traj, row):
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a run that stopped early: NaN
            return _metrics(point, t, traj, row)

    def _metrics(point, t, traj, row):
        after = t >= ts
        m = {}
        for i in range(n):
            d = traj[est[i]] - traj[true[i]]
            m[f"est_rms_{i + 1}"] = float(np.sqrt(np.nanmean(d[after] ** 2)))
            m[f"peak_{i + 1}"] = float(np.nanmax(np.abs(traj[est[i]][~after])))
        e = traj["y"] - traj["yr"]
        m["rms_e"] = float(np.sqrt(np.nanmean(e[after] ** 2)))
        m["u_hf_share"] = hf_share(traj["u"][after], float(t[1] - t[0]))
        m["wall_s"] = float(row["wall_s"])
        if progress is not None:
            new[0] += 1
            progress(written + new[0], total, {**point, **m, "status": row["status"]})
        return m

    post = TrajectoryMetrics(columns=post_cols, record=est + true + ("y", "yr", "u"),
                             compute=compute, spec={"study": "observers", "t_skip": ts,
                                                    "hf_hz": HF_HZ})
    interrupted = None
    try:
        res = sweep(sc, grid={"observer": obs, "eps": eps, "noise_std": noise},
                    feedback="output", overrides=over, out_dir=out, resume=started,
                    workers=workers, dask=dask, progress=False, note=note, post=post)
    except SweepInterrupted as exc:
        res, interrupted = exc.result, exc
    tab = res.table
    raw = {c: tab.column(c).to_pylist() for c in tab.schema.names}
    rows = []
    for k in range(tab.num_rows):
        r = {"observer": raw["observer"][k], "eps": float(raw["eps"][k]),
             "noise": float(raw["noise_std"][k])}
        for c in post_cols:
            v = raw[c][k]
            r[c] = math.nan if v is None else float(v)
        r["status"] = raw["status"][k]
        rows.append(r)
    fits, peaks = _fits(rows, n)
    if out is not None:
        io.atomic_write_text(out / "observer_study.json", json.dumps(settings, indent=2) + "\n")
        io.atomic_write_text(out / "observer_study.csv", _csv(rows, cols))
        io.atomic_write_text(out / "observer_fit.csv", _csv(fits, FIT_COLUMNS))
        io.atomic_write_text(out / "observer_peaks.csv", _csv(peaks, PEAK_COLUMNS))
    if interrupted is not None:
        raise KeyboardInterrupt("the study was interrupted; its finished rows are written")
    return ObserverStudy(sc.name, n, tuple(rows), tuple(fits), tuple(peaks), settings)


FIT_COLUMNS = ("observer", "noise", "derivative", "a", "b", "best_eps", "grid_best_eps",
               "max_rel_residual", "noise_exponent")
PEAK_COLUMNS = ("observer", "derivative", "slope", "eps_min", "eps_max")


def _fits(rows, n):
    """The trade-off fit per observer and derivative (all noise levels at once), with the
    model's best eps and the grid's measured best eps per noise level; the peaking slopes."""
    fits, peaks = [], []
    for o in dict.fromkeys(r["observer"] for r in rows):
        mine = [r for r in rows if r["observer"] == o]
        noises = sorted({r["noise"] for r in mine})
        for i in range(1, n + 1):
            key = f"est_rms_{i}"
            f = fit_tradeoff([r["eps"] for r in mine], [r[key] for r in mine],
                             [r["noise"] for r in mine], i)
            expo = noise_exponent(mine, key, noises)
            for d in noises:
                sel = [r for r in mine if r["noise"] == d and r[key] == r[key]]
                grid_best = min(sel, key=lambda r: r[key])["eps"] if sel else math.nan
                fits.append({"observer": o, "noise": d, "derivative": i, "a": f["a"],
                             "b": f["b"], "best_eps": best_eps(f["a"], f["b"], d, i),
                             "grid_best_eps": grid_best,
                             "max_rel_residual": f["max_rel_residual"],
                             "noise_exponent": expo})
        quiet = sorted((r for r in mine if r["noise"] == noises[0]), key=lambda r: r["eps"])
        for i in range(1, n + 1):
            peaks.append({"observer": o, "derivative": i,
                          "slope": peak_slope([r["eps"] for r in quiet],
                                              [r[f"peak_{i}"] for r in quiet]),
                          "eps_min": quiet[0]["eps"], "eps_max": quiet[-1]["eps"]})
    return fits, peaks


def noise_exponent(rows, key: str, noises) -> float:
    """The measured ``q`` in ``error ~ delta / eps^q`` where noise dominates: the slope of
    ``log error`` against ``log(1/eps)`` over the runs at the highest noise level whose
    error is at least 10 times the noise-free run's at the same ``eps`` (NaN with fewer than
    two such runs, or without a noise-free level).

    The model ``b delta / eps^(i-1)`` bounds the error for a noise bounded by ``delta``; for
    random noise held at a rate far above the observer's bandwidth ``1/eps``, the rms
    passed grows with the square root of the bandwidth too, so ``q = i - 1/2`` is expected
    (docs/observers.md).
    """
    if len(noises) < 2 or noises[0] != 0.0:
        return math.nan
    quiet = {r["eps"]: r[key] for r in rows if r["noise"] == 0.0}
    loud = [(r["eps"], r[key]) for r in rows if r["noise"] == noises[-1]
            and r[key] == r[key] and quiet.get(r["eps"], math.nan) == quiet.get(r["eps"])
            and r[key] >= 10 * quiet[r["eps"]] and r["status"] == "ok"]
    if len(loud) < 2:
        return math.nan
    e, y = np.array(loud).T
    return float(np.polyfit(np.log(1.0 / e), np.log(y), 1)[0])


def _csv(rows, cols) -> str:
    def fmt(v):
        if isinstance(v, float):
            return "nan" if v != v else repr(v)
        return str(v)

    return "\n".join([",".join(cols)] + [",".join(fmt(r[c]) for c in cols) for r in rows]) + "\n"


def plot_observer_study(study: ObserverStudy):
    """The trade-off (the highest estimate's error against eps, one line per noise level,
    one panel per observer) and the peaking (each estimate's peak against 1/eps, log-log,
    noise 0, with the fitted slopes)."""
    import matplotlib.pyplot as plt

    obs = list(dict.fromkeys(r["observer"] for r in study.rows))
    noises = sorted({r["noise"] for r in study.rows})
    n = study.n
    k = len(obs)
    nc = min(4, k)
    nr = -(-k // nc)

    def panels():
        fig, ax = plt.subplots(nr, nc, figsize=(4.3 * nc, 3.6 * nr), squeeze=False,
                               constrained_layout=True)
        for j in range(k, nr * nc):
            ax.flat[j].set_visible(False)
        return fig, ax.flat

    fig1, ax = panels()
    for j, o in enumerate(obs):
        a = ax[j]
        for c, d in enumerate(noises):
            e, y = study.curve(o, d, f"est_rms_{n}")
            a.loglog(e, y, "o-", color=f"C{c}", label=f"noise {d:g}")
            fit = next((f for f in study.fits if f["observer"] == o and f["noise"] == d
                        and f["derivative"] == n), None)
            if fit and 0 < fit["best_eps"] < math.inf:
                a.axvline(fit["best_eps"], color=f"C{c}", ls=":", lw=0.8)
        a.set(title=o, xlabel="eps", ylabel=f"rms(e_hat_{n} - e_{n}) after the transient")
        a.legend(fontsize=7)
    fig1.suptitle(f"{study.scenario}: the noise-against-eps trade-off (dotted: fitted best eps)")
    fig2, ax2 = panels()
    for j, o in enumerate(obs):
        a = ax2[j]
        for i in range(1, n + 1):
            e, y = study.curve(o, noises[0], f"peak_{i}")
            sl = next(p["slope"] for p in study.peaks if p["observer"] == o
                      and p["derivative"] == i)
            a.loglog(1 / e, y, "o-", color=f"C{i - 1}", label=f"e_hat_{i}: slope {sl:.2f}")
        a.set(title=o, xlabel="1/eps", ylabel="peak |e_hat_i| in the transient")
        a.legend(fontsize=7)
    fig2.suptitle(f"{study.scenario}: peaking of each estimate (noise {noises[0]:g})")
    return fig1, fig2


__all__ = ["FIT_COLUMNS", "HF_HZ", "ObserverStudy", "PEAK_COLUMNS", "best_eps", "fit_tradeoff",
           "hf_share", "noise_exponent",
           "observer_study", "peak_slope", "plot_observer_study"]
