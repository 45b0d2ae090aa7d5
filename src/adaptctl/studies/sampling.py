"""The sampling study: tracking error of the sampled-data loop against the period ``Ts``, for a few ``eps``.

A sampled-data controller recovers the continuous-time performance as ``Ts -> 0``; the
question is how small ``Ts`` must be against the observer's ``eps``. In the discrete
observer ``Ts`` and ``eps`` enter through ``Ts / eps`` only (Dabroom and Khalil, IEEE TAC
46(11), 2001, keep ``T = alpha eps``; :mod:`adaptctl.components.sampled`), so the study
runs the scenario over ``eps x Ts`` in output feedback (with the scenario's integrator: its
steps stop on every sampling instant) and, for each ``eps``, once in continuous time
(converged, :data:`REFERENCE`), and reports the tracking error over the last ``last``
seconds beside the continuous one, and how far ``y`` strays from the continuous run.

All sampled runs share one compiled module (``observer.eps`` and ``sampler.Ts`` are set in
the parameter array of one built loop), and so do the continuous ones; every run keeps only
``y`` and its reductions (``KhalilLoop.summary_reductions``). Each finished row is
written at once (``sampling.csv`` rewritten atomically), so an interrupted study keeps its
rows; a new call computes every row again (the runs take well under a second each).

``sampling.csv`` columns (:data:`SAMPLING_COLUMNS`)::

    eps, Ts, Ts_over_eps, rms_e, max_abs_e, rms_e_cont, max_abs_e_cont, rms_ratio,
    sup_dev_y, status, wall_s

``rms_e`` and ``max_abs_e`` are over ``[T - last, T]`` (``e = y - y_r``), ``*_cont`` the same
for the continuous-time loop at that ``eps``, ``rms_ratio = rms_e / rms_e_cont``;
``sup_dev_y`` is ``sup |y_sampled - y_continuous|`` over ``[0, T]`` on the save grid, the
transient and the observer's peaking included.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from adaptctl import __version__
from adaptctl.errors import ParameterError
from adaptctl.sim import simulate
from adaptctl.sim.options import SolverOptions

SAMPLING_COLUMNS = ("eps", "Ts", "Ts_over_eps", "rms_e", "max_abs_e", "rms_e_cont",
                    "max_abs_e_cont", "rms_ratio", "sup_dev_y", "status", "wall_s")


@dataclass(frozen=True)
class SamplingStudy:
    """Rows of the study (one dict per ``(eps, Ts)``) and its settings."""

    scenario: str
    rows: tuple[dict, ...]
    settings: dict

    def table(self, key: str, eps: float) -> tuple[np.ndarray, np.ndarray]:
        """``(Ts, key)`` for one ``eps``, sorted by ``Ts``."""
        r = sorted((x for x in self.rows if x["eps"] == eps), key=lambda x: x["Ts"])
        return np.array([x["Ts"] for x in r]), np.array([x[key] for x in r], dtype=float)

    def onset(self, eps: float, factor: float = 2.0) -> float:
        """The smallest ``Ts`` of the grid at which ``rms_e`` exceeds ``factor`` times the
        continuous loop's (NaN if none does): where sampling starts to cost tracking."""
        Ts, ratio = self.table("rms_ratio", eps)
        over = Ts[~(ratio <= factor)]
        return float(over[0]) if over.size else math.nan


def _check_values(name: str, values: Sequence[float]) -> list[float]:
    vals = [float(x) for x in values]
    if not vals:
        raise ParameterError(f"the study needs at least one value of {name}")
    for x in vals:
        if not (math.isfinite(x) and x > 0):
            raise ParameterError(f"{name} = {x:g} is not allowed in the study",
                                 hint=f"{name} must be a finite number > 0")
    if len(set(vals)) != len(vals):
        raise ParameterError(f"the {name} list repeats a value", hint=f"give each {name} once")
    return vals


#: How the continuous-time reference is integrated: converged, so that its own error (RK4 at
#: the pole-rule step is off by up to 0.1 in c_hat during the peaking, issue 8) is not
#: counted as a cost of sampling. Measured on Example 1 (eps = 0.01, 0.002): rtol 1e-9
#: against 1e-11 changes y by at most 7e-8 over 50 s.
REFERENCE = {"method": "dopri5", "rtol": 1e-9, "atol": 1e-12}


def _run(setup, over: dict, T: float, last: float, reference: bool = False):
    loop = setup.loop
    p = loop.params(setup.params, **over)
    opts = SolverOptions(**REFERENCE) if reference else setup.options
    res = simulate(loop, setup.t_final, options=opts, dt_save=setup.dt_save, params=p,
                   record=["y"], reductions=loop.summary_reductions(T, last))
    if res.status == "interrupted":
        raise KeyboardInterrupt(res.message)
    return res


def _row(eps: float, Ts: float, rs, rc, wall: float) -> dict:
    """The sampling.csv row of a sampled run ``rs`` against the continuous run ``rc``."""
    r, c = rs.reductions, rc.reductions
    return {"eps": eps, "Ts": Ts, "Ts_over_eps": Ts / eps,
            "rms_e": r["rms_e"], "max_abs_e": r["max_abs_e"],
            "rms_e_cont": c["rms_e"], "max_abs_e_cont": c["max_abs_e"],
            "rms_ratio": r["rms_e"] / c["rms_e"] if c["rms_e"] > 0 else math.nan,
            "sup_dev_y": _sup_dev(rs, rc),
            "status": rs.status if rc.ok else f"{rs.status}/continuous:{rc.status}",
            "wall_s": wall}


def _sup_dev(rs, rc) -> float:
    n = min(rs.t.size, rc.t.size)
    return float(np.max(np.abs(rs.signal("y")[:n] - rc.signal("y")[:n])))


def _csv(rows) -> str:
    def cell(v):
        return v.replace(",", ";") if isinstance(v, str) else repr(float(v))

    lines = [",".join(SAMPLING_COLUMNS)]
    lines += [",".join(cell(r[k]) for k in SAMPLING_COLUMNS) for r in rows]
    return "\n".join(lines) + "\n"


def sampling_study(scenario, eps_values: Sequence[float], Ts_values: Sequence[float], *,
                   overrides: Mapping[str, object] | None = None, last: float = 10.0,
                   out_dir: str | os.PathLike | None = None,
                   progress: Callable[[int, int, dict], None] | None = None) -> SamplingStudy:
    """Run the scenario over ``eps x Ts`` (sampled, output feedback) and each ``eps`` in
    continuous time.

    Parameters
    ----------
    scenario : Scenario
        With parameters ``eps`` and ``Ts`` (every built-in scenario and scenario file).
    eps_values, Ts_values : sequences of float
        Each value once, all > 0 (``Ts`` at least :data:`adaptctl.scenarios.base.MIN_TS`).
    overrides : mapping, optional
        Other scenario parameters (``--set``); not ``eps`` or ``Ts``.
    last : float
        The error window is the last ``last`` seconds of the horizon (``0 < last <= T``).
    out_dir : path, optional
        Where ``sampling.csv`` and ``sampling.json`` (the settings) go; the directory is
        created and locked for the call.
    progress : callable(done, total, row), optional
        Called after each new row.

    Raises
    ------
    ParameterError
        For bad values.
    KeyboardInterrupt
        On Ctrl-C, after the rows finished so far are written.
    """
    names = set(scenario.param_names)
    for k in ("eps", "Ts"):
        if k not in names:
            raise ParameterError(f"scenario {scenario.name} has no parameter {k} to sweep")
    eps_values = _check_values("eps", eps_values)
    Ts_values = _check_values("Ts", Ts_values)
    overrides = dict(overrides or {})
    for k in ("eps", "Ts"):
        if k in overrides:
            raise ParameterError(f"--set {k}=... conflicts with the swept values; use --{k}")
    base = scenario.resolve(overrides)
    for e in eps_values:  # every point within its limits, before any run
        for ts in Ts_values:
            scenario.resolve({**base, "eps": e, "Ts": ts})
    T = float(base["T"])
    last = float(last)
    if not (math.isfinite(last) and 0 < last <= T):
        raise ParameterError(f"the error window last = {last:g} s must lie in (0, T = {T:g}]",
                             hint="e.g. --last 10")
    loop_names = dict(getattr(scenario, "loop_names", {}) or {})
    k_eps, k_ts = loop_names.get("eps", "observer.eps"), loop_names.get("Ts", "sampler.Ts")
    settings = json.loads(json.dumps({
        "adaptctl": __version__, "scenario": scenario.name, "eps": eps_values,
        "Ts": Ts_values, "T": T, "last": last,
        "parameters": {k: v for k, v in base.items() if k not in ("eps", "Ts")}}))
    # one built loop per mode; every point only sets eps (and Ts) in the parameter array
    cont, _ = scenario.build({**base, "Ts": 0.0})
    samp, _ = scenario.build({**base, "Ts": Ts_values[0]})
    with contextlib.ExitStack() as stack:
        out = None
        if out_dir is not None:
            from adaptctl import io

            out = io.prepare_output_dir(out_dir)
            stack.enter_context(io.DirectoryLock(out, "sampling study"))
            io.atomic_write_text(out / "sampling.json", json.dumps(settings, indent=2) + "\n")
        rows: list[dict] = []
        total = len(eps_values) * len(Ts_values)
        for e in eps_values:
            rc = _run(cont, {k_eps: e}, T, last, reference=True)
            for ts in Ts_values:
                t0 = time.perf_counter()
                rs = _run(samp, {k_eps: e, k_ts: ts}, T, last)
                rows.append(_row(e, ts, rs, rc, time.perf_counter() - t0))
                if out is not None:
                    io.atomic_write_text(out / "sampling.csv", _csv(rows))
                if progress is not None:
                    progress(len(rows), total, rows[-1])
    return SamplingStudy(scenario=scenario.name, rows=tuple(rows), settings=settings)


def plot_sampling_study(study: SamplingStudy):
    """RMS tracking error against ``Ts`` (one line per ``eps``, the continuous level dashed)
    and its ratio to the continuous loop's against ``Ts / eps``."""
    import matplotlib.pyplot as plt

    epss = sorted({r["eps"] for r in study.rows})
    last = study.settings.get("last", 10.0)
    fig, ax = plt.subplots(1, 3, figsize=(17, 4.8), constrained_layout=True)
    for i, e in enumerate(epss):
        color = f"C{i % 10}"
        Ts, rms = study.table("rms_e", e)
        _, cont = study.table("rms_e_cont", e)
        ax[0].loglog(Ts, rms, "o-", color=color, label=f"eps = {e:g}")
        ax[0].axhline(cont[0], color=color, ls="--", lw=0.8)
        ax[0].axvline(e, color=color, ls=":", lw=0.8)
        _, ratio = study.table("rms_ratio", e)
        ax[1].loglog(Ts / e, ratio, "o-", color=color, label=f"eps = {e:g}")
        _, dev = study.table("sup_dev_y", e)
        ax[2].loglog(Ts / e, dev, "o-", color=color, label=f"eps = {e:g}")
    ax[0].set(xlabel="sampling period Ts [s]",
              ylabel=f"rms e over the last {last:g} s",
              title="sampled-data loop (dashed: continuous time; dotted: Ts = eps)")
    ax[0].legend()
    ax[1].axhline(2.0, color="k", ls=":", lw=0.8)
    ax[1].set(xlabel="Ts / eps", ylabel="rms e / rms e (continuous)",
              title="against the ratio Ts / eps (dotted: twice the continuous error)")
    ax[1].legend()
    ax[2].set(xlabel="Ts / eps", ylabel="sup |y_sampled - y_continuous| over [0, T]",
              title="deviation from the continuous loop, transient included")
    ax[2].legend()
    fig.suptitle(f"{study.scenario}: tracking error against the sampling period")
    return fig
