"""The sliding paper's comparisons on the flexible-joint robot (issue: sliding observer-controller).

Relay switching against ``k tanh`` at several ``k``; constant against adaptive gains;
``k_o > k_c`` against ``k_o`` close to ``k_c`` (Remark 4.1 of the paper); several lambda and
vartheta (the lambda-modification laws (32) and (37)). Every row is one run of a built-in
scenario with ``--set``-style overrides (:data:`ROWS`), so any row is reproduced by
``adaptctl run SCENARIO --set ...``; docs/sliding.md ("Studies") discusses the results.

The chattering numbers are on a fixed 1 ms grid over ``t >= 1 s``
(:mod:`adaptctl.analysis.chattering`). The relay rows run fixed-step RK4 at the scenario's
RK4 step: with a discontinuous vector field an adaptive step collapses on the switching
surface, and the relay's chattering frequency is then set by the fixed step.

:func:`sliding_study` runs each scenario's rows as one sweep of explicit cases
(:func:`adaptctl.studies.sweep.sweep` with ``cases=``; a row that changes a structural choice,
``method`` or ``observer_mode``, is its own build with its own integrator). Each run records
``y``, ``y_r``, ``u``, ``theta_o.4`` and ``eta`` on the save grid, and the study's columns
are computed from them as the runs come back
(:class:`~adaptctl.analysis.metrics.TrajectoryMetrics`,
the same numbers as the scenarios' ``metrics`` on a recorded run, bit for bit). So the rows
are kept as a sweep keeps them: ``DIR/<scenario>/study.json`` and
``DIR/<scenario>/runs.parquet/``; a second call resumes (the missing runs only) and other
rows in that directory are refused. ``sliding_study.csv`` is written from those rows
whenever the call ends, Ctrl-C included. ``wall_s`` is a run's seconds in the compiled loop.

``sliding_study.csv`` columns (:data:`COLUMNS`)::

    scenario, change, overrides, status, max_abs_e_5_10s, u_min, u_max,
    sign_changes_per_s, total_variation_per_s, high_frequency_power_share,
    theta_o4_ratio, eta_final, wall_s
"""

from __future__ import annotations

import csv
import io as _io
import os
from collections.abc import Callable, Sequence

import numpy as np

from adaptctl.errors import ParameterError

#: (overrides, what changes) of each row, run on every scenario of the study.
ROWS: tuple[tuple[dict[str, str], str], ...] = (
    ({}, "defaults"),
    ({"k_o": "100"}, "k_o = 100"),
    ({"k_o": "10000"}, "k_o = 10000"),
    ({"observer_mode": "relay", "method": "rk4"}, "observer relay (sign), constant gains, RK4"),
    ({"controller_relay": "1", "method": "rk4"}, "controller relay (sign), RK4"),
    ({"method": "rk4"}, "defaults, RK4 (the relay rows' integrator)"),
    ({"k_c": "1"}, "k_c = 1"),
    ({"k_c": "100"}, "k_c = 100"),
    ({"k_c": "1000"}, "k_c = k_o = 1000 (Remark 4.1 violated)"),
    ({"observer_mode": "constant", "controller_adaptive": "0"}, "constant gains (no (32), (37))"),
    ({"lam_o": "1", "lam_c": "1"}, "lambda = 1"),
    ({"lam_o": "0.1", "lam_c": "0.1"}, "lambda = 0.1"),
    ({"vartheta_o": "100", "vartheta_c": "100"}, "vartheta = 100"),
)

SCENARIOS = ("sliding-flexjoint-nominal", "sliding-flexjoint-uncertain")

COLUMNS = ("scenario", "change", "overrides", "status", "max_abs_e_5_10s", "u_min", "u_max",
           "sign_changes_per_s", "total_variation_per_s", "high_frequency_power_share",
           "theta_o4_ratio", "eta_final", "wall_s")


#: The study's columns in ``runs.parquet``, after the sweep's own metrics.
_POST_COLUMNS = ("max_abs_e_5_10s", "u_min", "u_max", "sign_changes_per_s",
                 "total_variation_per_s", "high_frequency_power_share", "theta_o4_ratio",
                 "eta_final", "wall_s")
_RECORD = ("y", "yr", "u", "theta_o.4", "eta")


def _metrics(t, traj) -> dict:
    """The study's numbers of a finished run from its recorded ``traj`` on the save grid
    ``t``: those of the scenarios' ``metrics`` (max |e| on [5, 10] s, the u range and the
    chattering for t > 1 s), the ratio ``theta_o.4(T) / theta_o.4(0)`` and ``eta(T)``."""
    from adaptctl.analysis.chattering import chattering

    u = traj["u"]
    e = traj["y"] - traj["yr"]
    w = (t >= 5.0) & (t <= 10.0)
    late = t > 1.0
    nan = float("nan")
    out = {"max_abs_e_5_10s": float(np.max(np.abs(e[w]))) if w.any() else nan,
           "u_min": float(u[late].min()) if late.any() else nan,
           "u_max": float(u[late].max()) if late.any() else nan}
    ch = (chattering(t, u, grid=1e-3, t0=1.0) if t.size >= 3 and t[-1] > 1.003
          else dict.fromkeys(CHATTER, nan))
    out.update({k: float(ch[k]) for k in CHATTER})
    th4 = traj["theta_o.4"]
    out["theta_o4_ratio"] = float(th4[-1] / th4[0])
    out["eta_final"] = float(traj["eta"][-1])
    return out


CHATTER = ("sign_changes_per_s", "total_variation_per_s", "high_frequency_power_share")


def _study_rows(name: str, table, rows) -> list[dict]:
    """The ``sliding_study.csv`` rows of scenario ``name``'s sweep table, in run order
    (run ``r`` is row ``rows[r]``); a run that stopped early has its status only."""
    cols = {c: table.column(c).to_pylist() for c in table.schema.names}
    out = []
    for i, r in enumerate(cols["run"]):
        over, change = rows[r]
        row = {"scenario": name, "change": change,
               "overrides": " ".join(f"{k}={v}" for k, v in over.items()),
               "status": cols["status"][i], "wall_s": float(cols["wall_s"][i])}
        if row["status"] == "ok":
            row.update({c: float(cols[c][i]) for c in _POST_COLUMNS if c != "wall_s"})
        out.append(row)
    return out


def sliding_study(scenarios: Sequence[str] = SCENARIOS, rows=ROWS, *,
                  out_dir: str | os.PathLike | None = None,
                  progress: Callable[[int, int, dict], None] | None = None,
                  note: Callable[[str], None] | None = None,
                  workers: int | None = None) -> list[dict]:
    """Run every row of ``rows`` on every scenario, each scenario as one sweep of cases.

    Parameters
    ----------
    scenarios : sequence of str
        Of :data:`SCENARIOS`.
    rows : sequence of (overrides, change)
        Default :data:`ROWS`.
    out_dir : path, optional
        Where ``sliding_study.csv`` goes, and each scenario's sweep: ``<scenario>/study.json``
        and ``<scenario>/runs.parquet/``. A scenario's sweep there with the same rows is
        resumed (its missing runs only); one with other rows is refused.
    progress : callable(done, total, row), optional
        Called as each new row is computed (``done`` counts the stored rows too).
    note : callable(str), optional
        Told about the plan (resumed rows).
    workers : int, optional
        Local threads of each sweep.

    Returns
    -------
    list of dict
        The rows of :data:`COLUMNS`, scenario by scenario, in the order of ``rows``.

    Raises
    ------
    ParameterError
        An unknown scenario, or a directory that holds another study.
    KeyboardInterrupt
        On Ctrl-C, after the rows finished so far are written (``sliding_study.csv``
        included).
    """
    unknown = [s for s in scenarios if s not in SCENARIOS]
    if unknown:
        raise ParameterError(f"the sliding study runs on {', '.join(SCENARIOS)}; got "
                             f"{', '.join(unknown)}")
    rows = tuple((dict(over), str(what)) for over, what in rows)
    if out_dir is None:
        return _run(scenarios, rows, None, progress, note, workers)
    from adaptctl import io

    out = io.prepare_output_dir(out_dir)
    with io.DirectoryLock(out, "sliding study"):
        if (out / "sliding_study.csv").exists() and not any(
                (out / s / "runs.parquet").exists() for s in SCENARIOS):
            raise ParameterError(
                f"{out} holds a sliding study written by an earlier adaptctl "
                "(sliding_study.csv without <scenario>/runs.parquet/), which this version "
                "cannot resume", hint=f"use another --out, or delete {out} to run it again")
        return _run(scenarios, rows, out, progress, note, workers)


def _run(scenarios, rows, out, progress, note, workers) -> list[dict]:
    """The sweeps of :func:`sliding_study` and ``sliding_study.csv`` (checked values; the
    directory's lock held)."""
    from adaptctl import io
    from adaptctl.analysis.metrics import TrajectoryMetrics
    from adaptctl.scenarios import get
    from adaptctl.studies.sweep import SweepInterrupted, sweep
    from adaptctl.studies.sweep_store import finished_rows

    total = len(scenarios) * len(rows)
    done: list[dict] = []
    interrupted = False
    for name in scenarios:
        where = out / name if out is not None else None
        started, written = finished_rows(where)
        new = [0]

        def compute(point, t, traj, row, name=name, written=written, new=new):
            m = (_metrics(t, traj) if row["status"] == "ok"
                 else dict.fromkeys(_POST_COLUMNS[:-1], float("nan")))
            m["wall_s"] = row["wall_s"]
            if progress is not None:
                new[0] += 1
                over, change = rows[row["run"]]
                progress(len(done) + written + new[0], total,
                         {"scenario": name, "change": change, "status": row["status"], **m})
            return m

        post = TrajectoryMetrics(
            columns=_POST_COLUMNS, record=_RECORD, compute=compute,
            spec={"study": "sliding", "changes": [what for _, what in rows],
                  "columns": list(COLUMNS)})
        try:
            res = sweep(get(name), cases=[over for over, _ in rows], out_dir=where,
                        resume=started, workers=workers, progress=False, note=note,
                        post=post)
        except SweepInterrupted as exc:
            res, interrupted = exc.result, True
        done += _study_rows(name, res.table, rows)
        if interrupted:
            break
    if out is not None:
        io.atomic_write_text(out / "sliding_study.csv", to_csv(done))
    if interrupted:
        raise KeyboardInterrupt("the study was interrupted; its finished rows are written")
    return done


def to_csv(rows: list[dict]) -> str:
    buf = _io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{r[k]:.6g}" if isinstance(r.get(k), float) else r.get(k, ""))
                    for k in COLUMNS})
    return buf.getvalue()


def plot_sliding_study(rows: list[dict]):
    """Two panels per scenario: chattering (du/dt sign changes per second) and tracking
    (max |e| on [5, 10] s), one dot per change on a log axis (a bar's length means nothing
    on a log axis: it starts at an arbitrary value), the defaults' value as a line, and the
    changes' names in a column of their own (one figure row per change, so they never
    overlap)."""
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.ticker import NullFormatter

    names = sorted({r["scenario"] for r in rows}, key=SCENARIOS.index)
    nmax = max((sum(1 for r in rows if r["scenario"] == n and r["status"] == "ok")
                for n in names), default=1)
    fig, axes = plt.subplots(len(names), 2, figsize=(12, 0.32 * nmax * len(names) + 1.6),
                             squeeze=False, constrained_layout=True)
    for j, name in enumerate(names):
        rs = [r for r in rows if r["scenario"] == name and r["status"] == "ok"]
        y = np.arange(len(rs))
        base = next((r for r in rs if r["change"] == "defaults"), None)
        for i, (key, label) in enumerate((("sign_changes_per_s", "du/dt sign changes per s"),
                                          ("max_abs_e_5_10s", "max |y - y_r| on [5, 10] s [rad]"))):
            ax = axes[j, i]
            vals = np.array([r[key] for r in rs], dtype=float)
            shown = np.where(vals > 0, vals, np.nan)  # a zero has no place on a log axis
            ax.plot(shown, y, "o", color="C0" if i == 0 else "C1")
            if base is not None and base[key] > 0:
                ax.axvline(base[key], color="k", lw=0.8, ls=":", label="defaults")
            ax.set_xscale("log")
            # labels on the decades only: the minor ticks' labels ran together on a narrow span
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_yticks(y, [r["change"] for r in rs] if i == 0 else [""] * len(rs),
                          fontsize=8)
            ax.set_ylim(len(rs) - 0.5, -0.5)
            ax.set_xlabel(label)
            ax.grid(True, which="both", axis="x", alpha=0.3)
            ax.grid(True, axis="y", alpha=0.15)
            ax.set_title(f"{name}: {'chattering' if i == 0 else 'tracking'}", fontsize=10)
    fig.suptitle("sliding observer-controller: what each change does (one dot a run)")
    return fig
