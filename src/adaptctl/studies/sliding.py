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

``sliding_study.csv`` columns (:data:`COLUMNS`)::

    scenario, change, overrides, status, max_abs_e_5_10s, u_min, u_max,
    sign_changes_per_s, total_variation_per_s, high_frequency_power_share,
    theta_o4_ratio, eta_final, wall_s
"""

from __future__ import annotations

import csv
import io as _io
import time
from collections.abc import Callable, Sequence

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


def run_row(name: str, overrides: dict, change: str) -> dict:
    """One run of scenario ``name`` with ``overrides``, as a row of :data:`COLUMNS`."""
    from adaptctl.scenarios import get

    sc = get(name)
    t0 = time.perf_counter()
    res, setup, values = sc.run(dict(overrides))
    if res.status == "interrupted":
        raise KeyboardInterrupt(res.message)
    row = {"scenario": name, "change": change,
           "overrides": " ".join(f"{k}={v}" for k, v in overrides.items()),
           "status": res.status, "wall_s": time.perf_counter() - t0}
    if res.status == "ok":
        m = sc.metrics(res, setup, values)
        ch = m["chattering_after_1s"]
        th4 = res.signal("theta_o.4")
        row.update(max_abs_e_5_10s=m["max_error_5_10s"], u_min=m["u_range_after_1s"][0],
                   u_max=m["u_range_after_1s"][1], sign_changes_per_s=ch["sign_changes_per_s"],
                   total_variation_per_s=ch["total_variation_per_s"],
                   high_frequency_power_share=ch["high_frequency_power_share"],
                   theta_o4_ratio=float(th4[-1] / th4[0]), eta_final=float(res.signal("eta")[-1]))
    return row


def sliding_study(scenarios: Sequence[str] = SCENARIOS, rows=ROWS, *,
                  progress: Callable[[int, int, dict], None] | None = None,
                  write: Callable[[list[dict]], None] | None = None) -> list[dict]:
    """Run every row of ``rows`` on every scenario; ``write(rows_so_far)`` after each row
    (so an interrupted study keeps what it finished), ``progress(k, total, row)``."""
    unknown = [s for s in scenarios if s not in SCENARIOS]
    if unknown:
        raise ParameterError(f"the sliding study runs on {', '.join(SCENARIOS)}; got "
                             f"{', '.join(unknown)}")
    out: list[dict] = []
    total = len(scenarios) * len(rows)
    for name in scenarios:
        for over, what in rows:
            out.append(run_row(name, over, what))
            if write is not None:
                write(out)
            if progress is not None:
                progress(len(out), total, out[-1])
    return out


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
