"""The sampling study: tracking error of the sampled-data loop against the period ``Ts``, for a few ``eps``.

A sampled-data controller recovers the continuous-time performance as ``Ts -> 0``; the
question is how small ``Ts`` must be against the observer's ``eps``. In the discrete
observer ``Ts`` and ``eps`` enter through ``Ts / eps`` only (Dabroom and Khalil, IEEE TAC
46(11), 2001, keep ``T = alpha eps``; :mod:`adaptctl.components.sampled`), so the study
runs the scenario over ``eps x Ts`` in output feedback (with the scenario's integrator: its
steps stop on every sampling instant) and, for each ``eps``, once in continuous time
(converged, :data:`REFERENCE`), and reports the tracking error over the last ``last``
seconds beside the continuous one, and how far ``y`` strays from the continuous run.

:func:`sampling_study` is a thin layer over the sweep engine (:func:`adaptctl.studies.sweep.sweep`):

- the sampled runs are a sweep over the grid ``eps x Ts`` in the order given (``Ts``
  varying fastest) with the error window ``window = last``, so ``rms_e`` and ``max_abs_e``
  are the sweep's ``rms_error_last_<last>s`` and ``max_error_last_<last>s``, computed in
  the compiled loop (``KhalilLoop.summary_reductions``); ``eps`` is an entry of the
  parameter array, and each ``Ts`` one build of the same compiled module;
- for each ``eps`` one continuous-time run (:data:`REFERENCE`) is simulated in the main
  process when the first row of that ``eps`` comes back (again on resume, bit for bit; none
  when a resumed study has nothing left to run);
- each sampled run records ``y`` on the save grid, and the study's other columns are
  computed from it and the reference as the runs come back
  (:class:`~adaptctl.analysis.metrics.TrajectoryMetrics`).

So the study keeps its rows as a sweep does: ``DIR/study.json`` (the definition, with the
window) and ``DIR/runs.parquet/`` (atomic part files), and a second call with the same
settings resumes it (only the missing runs are done; a changed definition is refused with
the list of differences). ``sampling.csv`` and ``sampling.json`` are written from those
rows whenever the call ends, Ctrl-C included.

``sampling.csv`` columns (:data:`SAMPLING_COLUMNS`)::

    eps, Ts, Ts_over_eps, rms_e, max_abs_e, rms_e_cont, max_abs_e_cont, rms_ratio,
    sup_dev_y, status, wall_s

``rms_e`` and ``max_abs_e`` are over ``[T - last, T]`` (``e = y - y_r``), ``*_cont`` the same
for the continuous-time loop at that ``eps``, ``rms_ratio = rms_e / rms_e_cont``;
``sup_dev_y`` is ``sup |y_sampled - y_continuous|`` over ``[0, T]`` on the save grid, the
transient and the observer's peaking included (over the save points both runs reached when
one stopped early); ``wall_s`` the sampled run's seconds in the compiled loop. The same
numbers are columns of ``runs.parquet`` beside the sweep's own metrics.
"""

from __future__ import annotations

import json
import math
import os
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


#: The study's columns in ``runs.parquet``, after the sweep's own metrics (whose
#: ``rms_error_last_<last>s`` and ``max_error_last_<last>s`` are ``rms_e`` and ``max_abs_e``).
_POST_COLUMNS = ("rms_e_cont", "max_abs_e_cont", "rms_ratio", "sup_dev_y", "wall_s")


def _reference(setup, k_eps: str, eps: float, T: float, last: float, t_grid) -> dict:
    """The continuous-time run at ``eps`` (:data:`REFERENCE`): its ``rms_e``, ``max_abs_e``
    (reductions over the last ``last`` s), ``y`` on ``t_grid`` (NaN where it did not get)
    and its status."""
    loop = setup.loop
    p = loop.params(setup.params, **{k_eps: eps})
    res = simulate(loop, setup.t_final, options=SolverOptions(**REFERENCE),
                   dt_save=setup.dt_save, params=p, record=["y"],
                   reductions=loop.summary_reductions(T, last))
    if res.status == "interrupted":
        raise KeyboardInterrupt(res.message)
    y = np.full(t_grid.size, np.nan)
    n = min(res.t.size, t_grid.size)
    n -= n > 0 and res.t[n - 1] != t_grid[n - 1]  # a last state between save times
    y[:n] = res.signal("y")[:n]
    return {"rms_e": float(res.reductions["rms_e"]),
            "max_abs_e": float(res.reductions["max_abs_e"]), "y": y, "status": res.status}


def _post(y, ref: dict) -> dict:
    """The study's columns of a sampled run with ``rms_e`` and trajectory ``y`` against the
    continuous run ``ref`` (only the save points both reached count in ``sup_dev_y``)."""
    both = np.isfinite(y) & np.isfinite(ref["y"])
    return {"rms_e_cont": ref["rms_e"], "max_abs_e_cont": ref["max_abs_e"],
            "sup_dev_y": float(np.max(np.abs(y[both] - ref["y"][both]))) if both.any()
            else math.nan}


def _csv(rows) -> str:
    def cell(v):
        return v.replace(",", ";") if isinstance(v, str) else repr(float(v))

    lines = [",".join(SAMPLING_COLUMNS)]
    lines += [",".join(cell(r[k]) for k in SAMPLING_COLUMNS) for r in rows]
    return "\n".join(lines) + "\n"


def _rows(table, last: float) -> list[dict]:
    """The ``sampling.csv`` rows (dicts) of the sweep's table, in run order."""
    from adaptctl.studies.sweep_store import red_column

    cols = {c: table.column(c).to_pylist() for c in table.schema.names}
    k_rms, k_max = red_column("rms_e", last), red_column("max_abs_e", last)

    def num(v):
        return math.nan if v is None else float(v)

    rows = []
    for i in range(table.num_rows):
        e, ts = float(cols["eps"][i]), float(cols["Ts"][i])
        rms, cont = num(cols[k_rms][i]), num(cols["rms_e_cont"][i])
        rows.append({"eps": e, "Ts": ts, "Ts_over_eps": ts / e, "rms_e": rms,
                     "max_abs_e": num(cols[k_max][i]), "rms_e_cont": cont,
                     "max_abs_e_cont": num(cols["max_abs_e_cont"][i]),
                     "rms_ratio": num(cols["rms_ratio"][i]),
                     "sup_dev_y": num(cols["sup_dev_y"][i]), "status": cols["status"][i],
                     "wall_s": num(cols["wall_s"][i])})
    return rows


def sampling_study(scenario, eps_values: Sequence[float], Ts_values: Sequence[float], *,
                   overrides: Mapping[str, object] | None = None, last: float = 10.0,
                   out_dir: str | os.PathLike | None = None,
                   progress: Callable[[int, int, dict], None] | None = None,
                   note: Callable[[str], None] | None = None,
                   workers: int | None = None) -> SamplingStudy:
    """Run the scenario over ``eps x Ts`` (sampled, output feedback) and each ``eps`` in
    continuous time.

    Parameters
    ----------
    scenario : Scenario
        With parameters ``eps`` and ``Ts`` (every built-in scenario and scenario file).
    eps_values, Ts_values : sequences of float
        Each value once, all > 0 (``Ts`` at least :data:`adaptctl.scenarios.base.MIN_TS`);
        the rows follow their order (``eps`` outer, ``Ts`` inner), and the same values in
        another order are another study.
    overrides : mapping, optional
        Other scenario parameters (``--set``); not ``eps`` or ``Ts``.
    last : float
        The error window is the last ``last`` seconds of the horizon (``0 < last <= T``).
    out_dir : path, optional
        Where ``sampling.json`` (the settings), ``study.json`` (the sweep's definition),
        ``runs.parquet/`` and ``sampling.csv`` go; the directory is created and locked for
        the call. A study there with the same settings is resumed (its missing runs only);
        one with other settings, or one written before the sweep engine (``sampling.csv``
        without ``runs.parquet/``), is refused.
    progress : callable(done, total, row), optional
        Called after each new row (``done`` counts the rows of earlier calls too).
    note : callable(str), optional
        Told about the plan (resumed rows).
    workers : int, optional
        Local threads of the sweep (default: the number of cores).

    Raises
    ------
    ParameterError
        For bad values, or a directory that holds another study.
    KeyboardInterrupt
        On Ctrl-C, after the rows finished so far are written (``sampling.csv`` included).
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
    settings = json.loads(json.dumps({
        "adaptctl": __version__, "scenario": scenario.name, "eps": eps_values,
        "Ts": Ts_values, "T": T, "last": last,
        "parameters": {k: v for k, v in base.items() if k not in ("eps", "Ts")}}))
    args = (scenario, base, eps_values, Ts_values, T, last, overrides, settings, progress,
            note, workers)
    if out_dir is None:
        return _run(*args, None)
    from adaptctl import io

    out = io.prepare_output_dir(out_dir)
    with io.DirectoryLock(out, "sampling study"):
        if (out / "sampling.csv").exists() and not (out / "runs.parquet").exists():
            raise ParameterError(
                f"{out} holds a sampling study written by an earlier adaptctl (sampling.csv "
                "without runs.parquet/), which this version cannot resume",
                hint=f"use another --out, or delete {out} to run the study again")
        return _run(*args, out)


def _run(scenario, base, eps_values, Ts_values, T, last, overrides, settings, progress, note,
         workers, out) -> SamplingStudy:
    """The study's sweep, its continuous references and ``sampling.csv`` (see
    :func:`sampling_study`, which checked the values and holds the directory's lock)."""
    from adaptctl import io
    from adaptctl.analysis.design_cache import reporting_to
    from adaptctl.analysis.metrics import TrajectoryMetrics
    from adaptctl.studies.sweep import SweepInterrupted, sweep
    from adaptctl.studies.sweep_store import finished_rows, red_column

    loop_names = dict(getattr(scenario, "loop_names", {}) or {})
    k_eps = loop_names.get("eps", "observer.eps")
    k_rms = red_column("rms_e", last)
    cont: list = []  # the continuous-time loop, built on the first reference
    refs: dict = {}
    total = len(eps_values) * len(Ts_values)
    started, written = finished_rows(out)
    new = [0]

    def compute(point, t, traj, row):
        e = float(point["eps"])
        if e not in refs:  # on the first row of this eps: a complete study runs none
            if not cont:
                with reporting_to(None):
                    cont.append(scenario.build({**base, "Ts": 0.0})[0])
            refs[e] = _reference(cont[0], k_eps, e, T, last, t)
        ref = refs[e]
        m = _post(traj["y"], ref)
        rms = row[k_rms]
        m["rms_ratio"] = rms / ref["rms_e"] if ref["rms_e"] > 0 else math.nan
        m["wall_s"] = row["wall_s"]
        m["status"] = (row["status"] if ref["status"] == "ok"
                       else f"{row['status']}/continuous:{ref['status']}")
        if progress is not None:
            new[0] += 1
            ts = float(point["Ts"])
            progress(written + new[0], total, {
                "eps": e, "Ts": ts, "Ts_over_eps": ts / e, "rms_e": rms,
                "max_abs_e": row[red_column("max_abs_e", last)], **m})
        return m

    post = TrajectoryMetrics(
        columns=_POST_COLUMNS, record=("y",), compute=compute,
        spec={"study": "sampling", "reference": dict(REFERENCE),
              "columns": list(SAMPLING_COLUMNS)})
    interrupted = None
    try:
        res = sweep(scenario, grid={"eps": list(eps_values), "Ts": list(Ts_values)},
                    feedback="output", overrides=overrides, out_dir=out, resume=started,
                    workers=workers, progress=False, note=note, post=post, window=last)
    except SweepInterrupted as exc:
        res, interrupted = exc.result, exc
    rows = _rows(res.table, last)
    if out is not None:  # after the sweep accepted the directory: a refused call writes none
        io.atomic_write_text(out / "sampling.json", json.dumps(settings, indent=2) + "\n")
        io.atomic_write_text(out / "sampling.csv", _csv(rows))
    if interrupted is not None:
        raise KeyboardInterrupt("the study was interrupted; its finished rows are written")
    return SamplingStudy(scenario=scenario.name, rows=tuple(rows),
                         settings={**settings, "sweep": res.definition.to_json()})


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
