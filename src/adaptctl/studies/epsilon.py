"""The epsilon / disturbance study: tracking error against the observer's epsilon and a disturbance bound.

Khalil, Lecture 4: under output feedback the mean-square tracking error is ``O(eps)``
(slide 22), ``O(eps + d1)`` with a bounded disturbance ``|d| <= d1`` (slides 46-47; spec
A.8-A.9), and output-feedback trajectories approach the state-feedback ones as
``eps -> 0`` (slide 25). For Example 1 at ``eps = 0.01`` they are not yet close
(``sup |y_of - y_sf| ~ 0.12``; recovery is visible only for ``eps <~ 1e-3``).

:func:`epsilon_study` is a thin layer over the sweep engine (:func:`adaptctl.studies.sweep.sweep`):

- the output-feedback runs are a sweep over the grid ``d x eps`` (``d`` rising, ``eps``
  falling and varying fastest, whatever order they were given in; ``d`` only when the
  scenario has it), run by the sweep's backends (the batch runner's
  threads, a process pool or Dask), one compiled loop for every point (``eps`` and ``d``
  are entries of the parameter array, ``Scenario.loop_names``);
- for each ``d`` one state-feedback run is the reference, simulated in the main process
  when the first row of that ``d`` comes back (a few runs; again on resume, bit for bit;
  none when a resumed study has nothing left to run);
- each output-feedback run records ``y`` and ``y_r`` on the save grid, and the study's
  columns are computed from them and the reference as the runs come back
  (:class:`~adaptctl.analysis.metrics.TrajectoryMetrics`).

So the study keeps its rows exactly as a sweep does: ``DIR/study.json`` (the definition,
with ``t_skip``) and ``DIR/runs.parquet/`` (atomic part files; a SIGKILL loses at most the
batch in flight), and a second call with the same settings resumes it (only the missing
points are run; a changed definition is refused with the list of differences).
``DIR/study.csv`` is rewritten (atomically) from those rows whenever the call ends, Ctrl-C
included, so it always holds every finished point.

``study.csv`` columns (a contract, see :data:`STUDY_COLUMNS`)::

    eps, d, mse, rms, max_abs_e, msd_sf, sup_dev_y, sup_dev_y_after, status, wall_s,
    mse_all, T1, eta_after, rate_e, rate_e_ci, rate_theta, rate_theta_ci, ball_e, ball_theta

``mse`` and ``rms`` are ``mean(e^2)`` and its root over the save points in ``[t_skip, T]``;
``max_abs_e`` is ``max |e|`` there; ``msd_sf`` is ``mean((y_of - y_sf)^2)`` over
``[t_skip, T]``, ``sup_dev_y`` is ``sup |y_of - y_sf|`` over ``[0, T]`` and
``sup_dev_y_after`` over ``[t_skip, T]`` (against the state-feedback run with the same
``d``); ``status`` is the run's (``ok``, or why it stopped), with ``/sf:<status>`` appended
when the reference stopped early; ``wall_s`` the run's seconds in the compiled loop. The
same numbers are columns of ``runs.parquet`` beside the sweep's own metrics.

The last nine columns measure the lecture's theorems (:mod:`adaptctl.analysis.orders`
defines each): ``mse_all`` is ``mean(e^2)`` over the whole run; ``T1`` the last save time
at which a saturation (``psi`` or a ``phi_i``) is active (slide 29); ``eta_after`` is
``sup |eta|`` over ``[t_skip, T]``, ``eta_i = (e_i - e_hat_i) / eps^(n-i)`` (slide 19);
``rate_e`` and ``rate_theta`` are the exponential rates [1/s] of ``max_i |e_i|`` and
``max_k |theta_hat_k - theta_k|`` fitted from ``t_skip`` on, ``*_ci`` the half-widths of
their 95 % intervals (slide 30); ``ball_e`` and ``ball_theta`` the sups of the same two over
the last quarter of ``[t_skip, T]`` (the ball of slide 47). A column the loop cannot give
(no saturation, no observer, no adapted theta) is NaN. The state-feedback reference of
each ``d`` gets the same measurements (``EpsilonStudy.settings["state_feedback"]``; its
``T1`` is 0, slide 16), and :meth:`EpsilonStudy.order` fits an order in ``eps`` only over
the range where the quantity is monotone, and says which.

What to expect: ``mean(e^2) <= V(0)/T_w + k eps + k' d`` over a window ``T_w``, so the
``eps``-dependence shows once the window excludes the transient; under persistent
excitation and ``d = 0`` the error tends to 0 for every small ``eps``, and the
``eps``-dependence is in the gap to state feedback (``sup_dev_y``, ``msd_sf``), which
shrinks about linearly in ``eps``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from adaptctl.errors import ParameterError
from adaptctl.sim import simulate

STUDY_COLUMNS = ("eps", "d", "mse", "rms", "max_abs_e", "msd_sf", "sup_dev_y",
                 "sup_dev_y_after", "status", "wall_s", "mse_all", "T1", "eta_after",
                 "rate_e", "rate_e_ci", "rate_theta", "rate_theta_ci", "ball_e",
                 "ball_theta")
#: The columns that measure the lecture's theorems (:mod:`adaptctl.analysis.orders`),
#: after the first ten (which keep their places).
THEOREM_COLUMNS = STUDY_COLUMNS[10:]
_HEADER = ",".join(STUDY_COLUMNS)
_FEEDBACK = ("output", "state")


@dataclass(frozen=True)
class EpsilonStudy:
    """Rows of the study (one dict per ``(eps, d)``) and its settings."""

    scenario: str
    rows: tuple[dict, ...]
    settings: dict

    def table(self, key: str, d: float) -> tuple[np.ndarray, np.ndarray]:
        """``(eps, key)`` for one disturbance bound, sorted by ``eps``."""
        r = sorted((x for x in self.rows if x["d"] == d), key=lambda x: x["eps"])
        return np.array([x["eps"] for x in r]), np.array([x[key] for x in r], dtype=float)

    def slope(self, d: float = 0.0, key: str = "mse") -> float:
        """Least-squares slope of ``log key`` against ``log eps`` over every point (1 means
        ``O(eps)``); :meth:`order` fits only where ``key`` is monotone."""
        e, v = self.table(key, d)
        ok = (e > 0) & (v > 0) & np.isfinite(v)
        if ok.sum() < 2:
            return math.nan
        return float(np.polyfit(np.log(e[ok]), np.log(v[ok]), 1)[0])

    def order(self, key: str = "sup_dev_y_after", d: float = 0.0):
        """The order of ``key`` in ``eps`` at one ``d``, fitted only over the range of
        ``eps`` where ``key`` increases with ``eps`` (:func:`adaptctl.analysis.orders.order_fit`;
        the range is in the result)."""
        from adaptctl.analysis.orders import order_fit

        return order_fit(*self.table(key, d))

    def d_order(self, key: str = "ball_e", eps: float | None = None):
        """The order of ``key`` in ``d`` at one ``eps`` (default the smallest), over the
        ``d > 0`` where ``key`` increases with ``d``."""
        from adaptctl.analysis.orders import order_fit

        eps = min(r["eps"] for r in self.rows) if eps is None else eps
        r = sorted((x for x in self.rows if x["eps"] == eps), key=lambda x: x["d"])
        return order_fit([x["d"] for x in r], [x[key] for x in r])


def _check_values(name: str, values: Sequence[float], positive: bool) -> list[float]:
    vals = [float(x) for x in values]
    if not vals:
        raise ParameterError(f"the study needs at least one value of {name}")
    for x in vals:
        if not math.isfinite(x) or (positive and x <= 0) or (not positive and x < 0):
            raise ParameterError(f"{name} = {x:g} is not allowed in the study",
                                 hint=f"{name} must be {'> 0' if positive else '>= 0'}")
    if len(set(vals)) != len(vals):
        twice = sorted({x for x in vals if vals.count(x) > 1})
        raise ParameterError(f"the {name} list repeats " + ", ".join(f"{x:g}" for x in twice),
                             hint=f"give each {name} once")
    return vals


# ---------------------------------------------------------------------------------------
# one point


def _point_values(scenario, base_values: Mapping, eps: float, d: float) -> dict:
    values = {**base_values, "eps": eps}
    if "d" in scenario.param_names:
        values["d"] = d
    return values


def _run_point(scenario, base_values: Mapping, eps: float, d: float, feedback: str,
               built: dict | None = None, record=None):
    """Simulate the study's point ``(eps, d)`` under ``feedback``; the one place a point is run.

    When the scenario maps ``eps`` (and ``d``) to loop parameters (``Scenario.loop_names``)
    and ``built`` is given, the loop is built once per feedback mode (kept in ``built``) and
    each point only sets ``observer.eps`` / ``disturbance.gain`` in the parameter array: no
    rebuild, no recompile, the same numbers as a rebuilt run (tested).

    Parameters
    ----------
    scenario : Scenario
    base_values : mapping
        The resolved parameters of the study (``eps`` and ``d`` are replaced).
    eps, d : float
    feedback : {"output", "state"}
    built : dict, optional
        The study's cache of built set-ups, by feedback mode.
    record : sequence of str, optional
        Labels to record (default: the set-up's), with a built set-up only.

    Returns
    -------
    SimulationResult
        Finished, or stopped early (its status says why).

    Raises
    ------
    KeyboardInterrupt
        If the run was interrupted: its partial numbers must never become a row.
    """
    names = dict(getattr(scenario, "loop_names", {}) or {})
    has_d = "d" in scenario.param_names
    if built is not None and "eps" in names and (not has_d or "d" in names):
        if feedback not in built:
            built[feedback] = scenario.build(dict(base_values), feedback)[0]
        setup = built[feedback]
        over = {names["eps"]: eps}
        if has_d:
            over[names["d"]] = d
        p = setup.loop.params(setup.params, **over)
        kw = {"record": list(record)} if record is not None else {}
        res = simulate(setup.loop, setup.t_final, options=setup.options,
                       dt_save=setup.dt_save, params=p, **kw)
    else:
        res, _, _ = scenario.run(_point_values(scenario, base_values, eps, d), feedback=feedback)
    if res.status == "interrupted":
        raise KeyboardInterrupt(res.message)
    return res


# ---------------------------------------------------------------------------------------
# the study


#: The study's columns in ``runs.parquet`` (after the sweep's own metrics).
_POST_COLUMNS = ("mse", "rms", "max_abs_e", "msd_sf", "sup_dev_y", "sup_dev_y_after",
                 "wall_s") + THEOREM_COLUMNS


@dataclass(frozen=True)
class _Roles:
    """The labels a run records for the theorem columns, read from the output-feedback
    loop (any of them may be missing: the column is then NaN)."""

    sat: tuple[tuple[str, str], ...]  # (unsaturated, saturated): psi, psi_s; phi.k, phi_s.k
    e: tuple[str, ...]  # e.1..e.n, the true tracking error (a monitor's, privileged)
    e_hat: tuple[str, ...]  # e_hat.1..e_hat.n
    theta: tuple[tuple[str, float], ...]  # (theta_hat.k, true value)

    @classmethod
    def of(cls, setup) -> _Roles:
        labels = set(setup.loop.labels)
        names = list(setup.theta_true)
        sat = [(a, b) for a, b in [("psi", "psi_s")] + [(f"phi.{k}", f"phi_s.{k}")
                                                         for k in names]
               if a in labels and b in labels]
        e = [f"e.{i}" for i in range(1, 100) if f"e.{i}" in labels]
        e_hat = [f"e_hat.{i}" for i in range(1, len(e) + 1) if f"e_hat.{i}" in labels]
        if len(e_hat) != len(e):
            e_hat = []
        theta = [(f"theta_hat.{k}", float(v)) for k, v in setup.theta_true.items()
                 if f"theta_hat.{k}" in labels]
        return cls(tuple(sat), tuple(e), tuple(e_hat), tuple(theta))

    @property
    def record(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(["y", "yr", *(x for p in self.sat for x in p), *self.e,
                                    *self.e_hat, *(k for k, _ in self.theta)]))

    def to_json(self) -> dict:
        return {"saturations": [list(p) for p in self.sat], "e": list(self.e),
                "e_hat": list(self.e_hat), "theta": [k for k, _ in self.theta]}


def _metrics(t, y, yr, y_sf, t_skip: float) -> dict:
    """The study's numbers of one output-feedback run (``y``, ``yr``) against ``y_sf``.

    Only the save points the run reached count (its trajectory is NaN after an early stop).
    """
    reached = np.isfinite(y) & np.isfinite(yr)
    after = reached & (t >= t_skip)
    err = (y - yr)[after]
    n = min(y.size, y_sf.size)
    both = reached[:n] & np.isfinite(y_sf[:n])
    dev = np.abs(y[:n] - y_sf[:n])
    late = both & (t[:n] >= t_skip)
    nan = math.nan
    every = (y - yr)[reached]
    return {"mse": float(np.mean(err**2)) if err.size else nan,
            "rms": float(np.sqrt(np.mean(err**2))) if err.size else nan,
            "max_abs_e": float(np.max(np.abs(err))) if err.size else nan,
            "msd_sf": float(np.mean(dev[late] ** 2)) if np.any(late) else nan,
            "sup_dev_y": float(dev[both].max()) if np.any(both) else nan,
            "sup_dev_y_after": float(dev[late].max()) if np.any(late) else nan,
            "mse_all": float(np.mean(every**2)) if every.size else nan}


def _theorem_metrics(t, traj, roles: _Roles, eps: float, t_skip: float, T: float) -> dict:
    """``T1``, ``eta_after``, the rates and the final balls of one run
    (:mod:`adaptctl.analysis.orders`; the module docstring defines each)."""
    from adaptctl.analysis import orders

    nan = math.nan
    out = dict.fromkeys(THEOREM_COLUMNS[1:], nan)
    reached = np.isfinite(traj["y"])
    out["T1"] = (orders.last_saturated(t, [(traj[a], traj[b]) for a, b in roles.sat])
                 if roles.sat else nan)
    after = reached & (t >= t_skip)
    last = reached & (t >= T - (T - t_skip) / 4)
    if roles.e:
        e = np.max([np.abs(traj[k]) for k in roles.e], axis=0)
        r = orders.decay_rate(t, e, t_skip)
        out["rate_e"], out["rate_e_ci"] = r.rate, r.ci
        out["ball_e"] = float(e[last].max()) if last.any() else nan
        if roles.e_hat and after.any():
            eta = orders.scaled_observer_error([traj[k] for k in roles.e],
                                               [traj[k] for k in roles.e_hat], eps)
            out["eta_after"] = float(eta[after].max())
    if roles.theta:
        th = np.max([np.abs(traj[k] - v) for k, v in roles.theta], axis=0)
        r = orders.decay_rate(t, th, t_skip)
        out["rate_theta"], out["rate_theta_ci"] = r.rate, r.ci
        out["ball_theta"] = float(th[last].max()) if last.any() else nan
    return out


#: The theorem columns also measured on the state-feedback reference (slide 16: its
#: saturations are never active, so its ``T1`` is 0).
SF_COLUMNS = ("T1", "rate_e", "rate_e_ci", "rate_theta", "rate_theta_ci", "ball_e",
              "ball_theta")


def _reference(scenario, base, d_values, t_grid, built: dict, t_skip: float) -> dict:
    """The state-feedback run of each ``d``: ``d -> (y on t_grid, status, metrics)``, the
    metrics those of :data:`SF_COLUMNS` (one loop built, kept in ``built``)."""
    from adaptctl.analysis.design_cache import reporting_to

    refs = {}
    if "state" not in built:
        with reporting_to(None):
            built["state"] = scenario.build(dict(base), "state")[0]
        built["state_roles"] = _Roles.of(built["state"])
    roles = built["state_roles"]
    roles = _Roles(roles.sat, roles.e, (), roles.theta)  # no observer under state feedback
    for d in d_values:
        sf = _run_point(scenario, base, base["eps"], d, "state", built, record=roles.record)
        y = np.full(t_grid.size, np.nan)
        n = min(sf.t.size, t_grid.size)
        n -= n > 0 and sf.t[n - 1] != t_grid[n - 1]  # a last state between save times
        y[:n] = sf.signal("y")[:n]
        traj = {k: sf.signal(k) for k in roles.record}
        m = _theorem_metrics(sf.t, traj, roles, float(base["eps"]), t_skip, float(base["T"]))
        refs[float(d)] = (y, sf.status, {k: m[k] for k in SF_COLUMNS})
    return refs


def _study_rows(table, has_d: bool) -> list[dict]:
    """The ``study.csv`` rows (as dicts) of a sweep table, in run order."""
    cols = {c: table.column(c).to_pylist() for c in table.schema.names}
    rows = []
    for i in range(table.num_rows):
        row = {"eps": float(cols["eps"][i]), "d": float(cols["d"][i]) if has_d else 0.0}
        for c in STUDY_COLUMNS[2:]:
            if c == "status":
                row[c] = cols["status"][i]
            else:
                v = cols[c][i]
                row[c] = math.nan if v is None else float(v)
        rows.append(row)
    return rows


def _cell(v) -> str:
    # repr round-trips a float exactly, so a row read back equals the one computed
    return repr(float(v)) if not isinstance(v, str) else v.replace(",", ";")


def _write_csv(path: Path, rows: Sequence[Mapping]) -> None:
    from adaptctl import io

    io.atomic_write_text(path, "\n".join(
        [_HEADER] + [",".join(_cell(r[k]) for k in STUDY_COLUMNS) for r in rows]) + "\n")


def epsilon_study(scenario, eps_values: Sequence[float], d_values: Sequence[float] = (0.0,), *,
                  overrides: Mapping[str, object] | None = None, t_skip: float | None = None,
                  out_dir: str | os.PathLike | None = None,
                  progress: Callable[[int, int, dict], None] | bool | None = None,
                  note: Callable[[str], None] | None = None, workers: int | None = None,
                  dask=None) -> EpsilonStudy:
    """Run the scenario over ``eps x d`` (output feedback) against each ``d`` in state feedback.

    Parameters
    ----------
    scenario : Scenario
        Must have parameters ``eps`` and, if any ``d != 0``, ``d``.
    eps_values, d_values : sequences of float
        Each value once.
    overrides : mapping, optional
        Other scenario parameters (``--set``).
    t_skip : float, optional
        Start of the window for the error statistics (default: 20 % of the horizon, the
        transient of the estimates and of the peaking).
    out_dir : path, optional
        Where ``study.json``, ``runs.parquet/`` and ``study.csv`` go (created and locked for
        the call). A study there with the same settings is resumed (its missing points
        only); one with other settings, or one written by an adaptctl older than the sweep
        engine (``study.csv`` alone), is refused. A stored definition without any rows (a
        first call stopped before its first batch) is replaced.
    progress : callable(done, total, row) or bool, optional
        Called as each new row is computed (``done`` counts the rows of earlier calls too;
        the row is written with its batch, at most ``flush_s`` = 5 s later); ``True``: the
        sweep's progress bar on stderr.
    note : callable(str), optional
        Told about the plan (resumed rows).
    workers : int, optional
        Local threads (default: the number of cores).
    dask : str or distributed.Client, optional
        Run the output-feedback points on this Dask cluster.

    Raises
    ------
    ParameterError
        For bad values or a directory that holds another study.
    KeyboardInterrupt
        On Ctrl-C, after the rows finished so far are written (``study.csv`` included).
    """

    names = set(scenario.param_names)
    if "eps" not in names:
        raise ParameterError(f"scenario {scenario.name} has no parameter eps to sweep")
    eps_values = _check_values("eps", eps_values, positive=True)
    d_values = _check_values("d", d_values, positive=False)
    has_d = "d" in names
    if any(d != 0 for d in d_values) and not has_d:
        raise ParameterError(f"scenario {scenario.name} has no disturbance parameter d",
                             hint="sweep eps only (--d 0)")
    if not has_d:
        d_values = [0.0]
    # one canonical order (d rising, eps falling), so that the same points given in
    # another order are the same study and resume
    eps_values = sorted(eps_values, reverse=True)
    d_values = sorted(d_values)
    overrides = dict(overrides or {})
    for k in ("eps", "d"):
        if k in overrides:
            raise ParameterError(f"--set {k}=... conflicts with the swept values; use --{k}")
    base = scenario.resolve(overrides)
    for e in eps_values:  # every point's values within their limits, before any run
        for d in d_values:
            scenario.resolve(_point_values(scenario, base, e, d))
    T = float(base["T"])
    if not (math.isfinite(T) and T > 0):
        raise ParameterError(f"horizon T must be a finite number > 0, got {T:g}", hint="e.g. --set T=20")
    t_skip = 0.2 * T if t_skip is None else float(t_skip)
    if not (math.isfinite(t_skip) and 0 <= t_skip < T):
        raise ParameterError(f"t_skip = {t_skip:g} must lie in [0, T = {T:g})")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise ParameterError(f"--workers {workers!r}: need a whole number >= 1")
    if out_dir is None:
        return _run(scenario, base, eps_values, d_values, has_d, T, t_skip, overrides, None,
                    progress, note, workers, dask)
    from adaptctl import io

    out = io.prepare_output_dir(out_dir)
    with io.DirectoryLock(out, "study"):  # the checks, the sweep and study.csv: one writer
        meta = out / "study.json"
        parts = out / "runs.parquet"
        if (out / "study.csv").exists() and not parts.exists():
            raise ParameterError(
                f"{out} holds a study written by an earlier adaptctl (study.csv without "
                "runs.parquet/), which this version cannot resume",
                hint=f"use another --out, or delete {out} to run the study again")
        if meta.exists() and not parts.exists() and not _is_sweep(meta):
            raise ParameterError(f"{meta} is not the definition of a study of this version",
                                 hint=f"use another --out, or delete {out}")
        return _run(scenario, base, eps_values, d_values, has_d, T, t_skip, overrides, out,
                    progress, note, workers, dask)


def _run(scenario, base, eps_values, d_values, has_d, T, t_skip, overrides, out, progress,
         note, workers, dask) -> EpsilonStudy:
    """The study's sweep, its state-feedback references and ``study.csv`` (see
    :func:`epsilon_study`, which checked the values and holds the directory's lock)."""
    from adaptctl.studies.sweep import SweepInterrupted, TrajectoryMetrics, sweep

    from adaptctl.analysis.design_cache import reporting_to

    sf_built: dict = {}
    refs: dict = {}
    total = len(eps_values) * len(d_values)
    with reporting_to(None):  # the labels the theorem columns read, from the loop itself
        of_setup = scenario.build(dict(base), "output")[0]
    roles = _Roles.of(of_setup)
    from adaptctl.studies.sweep_store import finished_rows

    started, written = finished_rows(out)  # rows of earlier calls, counted in the progress
    new_rows: list[dict] = []

    def compute(point, t, traj, row):
        d = float(point.get("d", 0.0))
        if d not in refs:  # on the first row of this d: a complete resumed study runs none
            refs.update(_reference(scenario, base, [d], t, sf_built, t_skip))
        y_sf, sf_status, _ = refs[d]
        m = _metrics(t, traj["y"], traj["yr"], y_sf, t_skip)
        m.update(_theorem_metrics(t, traj, roles, float(point["eps"]), t_skip, T))
        m["wall_s"] = row["wall_s"]
        status = row["status"] if sf_status == "ok" else f"{row['status']}/sf:{sf_status}"
        if callable(progress):
            new_rows.append(row)
            progress(written + len(new_rows), total,
                     {"eps": float(point["eps"]), "d": d, **m, "status": status})
        return {**m, "status": status}

    post = TrajectoryMetrics(
        columns=_POST_COLUMNS, record=roles.record, compute=compute,
        spec={"study": "epsilon", "t_skip": t_skip, "reference": "state feedback per d",
              "columns": list(STUDY_COLUMNS), "theorem_labels": roles.to_json()})
    grid = ([("d", list(d_values))] if has_d else []) + [("eps", list(eps_values))]
    interrupted = None
    try:
        # resume once rows exist; before that a stored definition (a first call stopped
        # before its first batch) is simply replaced, as a sweep does
        res = sweep(scenario, grid=dict(grid), feedback="output", overrides=overrides,
                    out_dir=out, resume=started, workers=workers, dask=dask,
                    progress=progress is True, note=note, post=post)
    except SweepInterrupted as exc:
        res, interrupted = exc.result, exc
    rows = _study_rows(res.table, has_d)
    if out is not None:
        _write_csv(out / "study.csv", rows)
    if interrupted is not None:
        raise KeyboardInterrupt("the study was interrupted; its finished rows are written")
    sf = {d: refs[float(d)][2] for d in d_values if float(d) in refs}
    key = {"scenario": scenario.name, "sweep": res.definition.to_json(), "t_skip": t_skip}
    stored = _read_references(out, key)
    missing = [d for d in d_values if d not in sf and d not in stored]
    if missing and rows:  # a resumed study whose references were never written
        refs.update(_reference(scenario, base, missing, np.zeros(1), sf_built, t_skip))
        sf.update((d, refs[float(d)][2]) for d in missing)
    sf = {d: sf[d] if d in sf else stored[d] for d in d_values if d in sf or d in stored}
    if out is not None and sf and any(d not in stored for d in sf):
        _write_references(out, key, sf)
    settings = {"scenario": scenario.name, "eps": eps_values, "d": d_values, "T": T,
                "t_skip": t_skip, "feedback": list(_FEEDBACK), "sweep": res.definition.to_json(),
                "state_feedback": sf, "dt_save": of_setup.dt_save}
    return EpsilonStudy(scenario=scenario.name, rows=tuple(rows), settings=settings)


_REFERENCES = "state_feedback.json"


def _read_references(out: Path | None, key: dict) -> dict:
    """The state-feedback measurements an earlier call wrote for this very study, by ``d``
    (none when the file is absent, damaged or of other settings: they are run again)."""
    from adaptctl import io
    from adaptctl.errors import AdaptctlError

    if out is None or not (out / _REFERENCES).is_file():
        return {}
    try:
        doc = io.read_json(out / _REFERENCES)
        if doc.get("key") != json.loads(json.dumps(key)):
            return {}
        return {float(d): {k: math.nan if m[k] is None else float(m[k]) for k in SF_COLUMNS}
                for d, m in doc["d"].items()}
    except (AdaptctlError, AttributeError, KeyError, TypeError, ValueError):
        return {}


def _write_references(out: Path, key: dict, sf: dict) -> None:
    from adaptctl import io

    doc = {"key": key, "d": {repr(float(d)): {k: None if not math.isfinite(v) else v
                                              for k, v in m.items()}
                             for d, m in sf.items()}}
    io.atomic_write_text(out / _REFERENCES, json.dumps(doc, indent=1) + "\n")


def _is_sweep(meta: Path) -> bool:
    from adaptctl import io

    try:
        spec = io.read_json(meta)
    except (OSError, ParameterError):
        return True  # the sweep reports a damaged (or special) file itself
    return not isinstance(spec, dict) or "format" in spec or "grids" in spec


def plot_epsilon_study(study: EpsilonStudy):
    """Four panels: the mean-square error against eps (one line per d) and against d; the
    output- against state-feedback gap and the scaled observer error eta after ``t_skip``
    against eps; ``T1`` against eps. Each legend gives the slope fitted where the quantity
    is monotone (:meth:`EpsilonStudy.order`) and that range."""
    import matplotlib.pyplot as plt

    ts = study.settings["t_skip"]
    ds = sorted({r["d"] for r in study.rows})
    fig, ax = plt.subplots(2, 2, figsize=(12, 8.5), constrained_layout=True)
    for i, d in enumerate(ds):
        c = f"C{i % 10}"
        e, v = study.table("mse", d)
        ax[0, 0].loglog(e, v, "o-", color=c, label=f"d = {d:g}, over [{ts:g}, T]: "
                        f"slope {_short(study.order('mse', d))}")
        e, v = study.table("mse_all", d)
        ax[0, 0].loglog(e, v, "s:", color=c, label=f"d = {d:g}, over [0, T]: "
                        f"slope {_short(study.order('mse_all', d))}")
        e, g = study.table("sup_dev_y_after", d)
        ax[1, 0].loglog(e, g, "o-", color=c, label=f"sup|y_of - y_sf|, d = {d:g}: "
                        f"{_short(study.order('sup_dev_y_after', d))}")
        e, g = study.table("eta_after", d)
        ax[1, 0].loglog(e, g, "^--", color=c, label=f"sup|eta|, d = {d:g}: "
                        f"{_short(study.order('eta_after', d))}")
        e, g = study.table("T1", d)
        ax[1, 1].loglog(e, np.where(g > 0, g, np.nan), "o-", color=c,
                        label=f"d = {d:g}: {_short(study.order('T1', d))}")
    ax[0, 0].set(xlabel="eps", ylabel="mean e^2",
                 title="mean-square tracking error (slides 22, 29: O(eps))")
    ax[0, 0].legend(fontsize=7)
    epss = sorted({r["eps"] for r in study.rows})
    if len(ds) > 1:
        for e in epss:
            r = sorted((x for x in study.rows if x["eps"] == e), key=lambda x: x["d"])
            ax[0, 1].plot([x["d"] for x in r], [x["mse"] for x in r], "o-",
                          label=f"eps = {e:g}")
        ax[0, 1].legend(fontsize=7)
    else:
        ax[0, 1].text(0.5, 0.5, f"one disturbance bound (d = {ds[0]:g}):\n"
                      "give --d 0,0.05,0.1 to see the O(eps + d) of slide 47",
                      ha="center", va="center", transform=ax[0, 1].transAxes)
    ax[0, 1].set(xlabel="disturbance bound d", ylabel=f"mean e^2 over [{ts:g}, T]",
                 yscale="log", title="vs the disturbance bound (slide 47: O(eps + d))")
    ax[1, 0].set(xlabel="eps", ylabel=f"sup over [{ts:g}, T]",
                 title="output vs state feedback (slide 25) and eta (slides 23-24): O(eps)")
    ax[1, 0].legend(fontsize=7)
    ax[1, 1].set(xlabel="eps", ylabel="T1 [s]",
                 title="T1, the last time a saturation is active (slide 29)")
    ax[1, 1].legend(fontsize=7)
    fig.suptitle(f"{study.scenario}: epsilon / disturbance study (slopes fitted where "
                 "monotone)")
    return fig


def _short(fit) -> str:
    if not math.isfinite(fit.slope):
        return "not monotone"
    return f"{fit.slope:.2f} on [{fit.lo:g}, {fit.hi:g}]"
