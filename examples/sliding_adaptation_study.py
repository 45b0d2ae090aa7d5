"""Where the sliding paper's adaptive gains beat constant ones (issue 25, item 3).

Runs the study of docs/sliding.md, "Where adaptation matters", with the sweep engine
(:func:`adaptctl.studies.sweep.sweep` with explicit ``cases``, one thread): every set-up
twice, with the adaptive gains of (32), (37) and with the gains held at their initial values
(``observer_mode=constant``, ``controller_adaptive=0``), over lambda, vartheta, k_o, the
parameter errors (``uncertainty``) and the initial observer error (``zhat0_3``); then
``k_o`` against ``k_c`` (Remark 4.1) and lambda against chattering that dies out.

Columns: ``e5`` max |y - y_r| over the last 5 s; ``sc`` du/dt sign changes per second after
1 s, ``sc[1,4]`` and ``sc[7,10]`` on those windows, ``tv[...]`` the total variation of u per
second (1 ms grid, :mod:`adaptctl.analysis.chattering`). About 2 minutes on one core::

    python examples/sliding_adaptation_study.py            # all tables, Markdown
    python examples/sliding_adaptation_study.py --quick    # the first table only
"""

from __future__ import annotations

import sys

import numpy as np

from adaptctl.analysis.chattering import chattering
from adaptctl.analysis.metrics import TrajectoryMetrics
from adaptctl.scenarios import get
from adaptctl.studies.sweep import sweep

CONSTANT = {"observer_mode": "constant", "controller_adaptive": "0"}
COLS = ("e5", "sc", "sc_1_4", "sc_7_10", "tv_1_4", "tv_7_10")


def _compute(point, t, traj, row):
    if row["status"] != "ok":
        return dict.fromkeys(COLS, float("nan"))
    u, e = traj["u"], traj["y"] - traj["yr"]
    early = t <= 4.0 + 1e-12
    a = chattering(t[early], u[early], grid=1e-3, t0=1.0)
    b = chattering(t, u, grid=1e-3, t0=7.0)
    return {"e5": float(np.max(np.abs(e[t >= t[-1] - 5.0 - 1e-12]))),
            "sc": chattering(t, u, grid=1e-3, t0=1.0)["sign_changes_per_s"],
            "sc_1_4": a["sign_changes_per_s"], "sc_7_10": b["sign_changes_per_s"],
            "tv_1_4": a["total_variation_per_s"], "tv_7_10": b["total_variation_per_s"]}


POST = TrajectoryMetrics(columns=COLS, record=("y", "yr", "u"), compute=_compute,
                         spec={"study": "sliding-adaptation"})


def run(scenario: str, cases: list[dict]) -> list[dict]:
    """Each case's overrides with its status and :data:`COLS`, in order."""
    tb = sweep(get(scenario), cases=cases, workers=1, progress=False, post=POST).table
    cols = {c: tb.column(c).to_pylist() for c in tb.schema.names}
    out = [None] * len(cases)
    for i, r in enumerate(cols["run"]):
        out[r] = {**cases[r], "status": cols["status"][i], **{c: cols[c][i] for c in COLS}}
    return out


def _g(x) -> str:
    return "-" if x is None or x != x else f"{x:.3g}"


def adaptive_against_constant(scenario: str, quick: bool = False) -> None:
    """The pairs: for each (uncertainty, zhat0_3), the constant-gain run and the adaptive
    variants (lambda, vartheta_o, vartheta_c)."""
    laws = [("0.01", "1", "1"), ("0.01", "1", "100"), ("0.01", "100", "1"),
            ("0.01", "1000", "1"), ("0.01", "1000", "100"), ("0", "100", "100"),
            ("0.1", "100", "100")]
    zs = ("0", "200", "350") if quick else ("0", "200", "250", "300", "350", "400", "1000")
    cases, index = [], []
    for unc in ("0", "0.05", "0.2", "0.4"):
        for z3 in zs:
            base = {"uncertainty": unc, "zhat0_3": z3}
            cases.append({**base, **CONSTANT})
            for lam, vo, vc in laws:
                cases.append({**base, "lam_o": lam, "lam_c": lam, "vartheta_o": vo,
                              "vartheta_c": vc})
            index.append(len(cases))
    rows = run(scenario, cases)
    print(f"\n{scenario}: max |e| over the last 5 s, constant gains, then adaptive "
          "(lambda, vartheta_o, vartheta_c); ratio = adaptive / constant\n")
    print("| uncertainty | zhat0_3 | constant | " + " | ".join(
        f"{lam}, {vo}, {vc}" for lam, vo, vc in laws) + " |")
    print("|---" * (3 + len(laws)) + "|")
    start = 0
    for stop in index:
        c, ads = rows[start], rows[start + 1:stop]
        cells = [f"{_g(a['e5'])} ({_g(a['e5'] / c['e5'])})" for a in ads]
        print(f"| {c['uncertainty']} | {c['zhat0_3']} | {_g(c['e5'])} | "
              + " | ".join(cells) + " |")
        start = stop


def remark_4_1(scenario: str) -> None:
    rows = run(scenario, [{"k_o": ko, "k_c": kc} for ko in ("100", "300", "1000", "3000")
                          for kc in ("1", "10", "100", "1000", "3000")])
    print(f"\n{scenario}: du/dt sign changes per s after 1 s / TV(u) per s on [7, 10] s "
          "(rows k_o, columns k_c)\n")
    print("| k_o \\ k_c | 1 | 10 | 100 | 1000 | 3000 |\n|---|---|---|---|---|---|")
    for i in range(4):
        r = rows[5 * i:5 * i + 5]
        print(f"| {r[0]['k_o']} | " + " | ".join(f"{_g(x['sc'])} / {_g(x['tv_7_10'])}"
                                                  for x in r) + " |")


def dying_out(scenario: str) -> None:
    cases = [{}, {"lam_o": "0.1", "lam_c": "0.1"}, {"lam_o": "0.3", "lam_c": "0.01"},
             {"lam_o": "0.3", "lam_c": "0.01", "T": "20"}, {"lam_o": "0.3", "lam_c": "0.3"},
             {"lam_o": "1", "lam_c": "0.01"}, {"lam_o": "1", "lam_c": "1"},
             {"lam_o": "0.01", "lam_c": "1"}, {"k_o": "100", "lam_o": "1", "lam_c": "1"}]
    rows = run(scenario, cases)
    print(f"\n{scenario}: chattering early against late\n")
    print("| change | e5 | sc [1, 4] | sc [7, 10] | TV [1, 4] | TV [7, 10] |\n"
          "|---|---|---|---|---|---|")
    for c, r in zip(cases, rows):
        what = ", ".join(f"{k} = {v}" for k, v in c.items()) or "defaults"
        print(f"| {what} | {_g(r['e5'])} | {_g(r['sc_1_4'])} | {_g(r['sc_7_10'])} | "
              f"{_g(r['tv_1_4'])} | {_g(r['tv_7_10'])} |")


if __name__ == "__main__":
    quick = "--quick" in sys.argv
    adaptive_against_constant("sliding-flexjoint-nominal", quick)
    if not quick:
        adaptive_against_constant("sliding-flexjoint-uncertain")
        remark_4_1("sliding-flexjoint-nominal")
        remark_4_1("sliding-flexjoint-uncertain")
        dying_out("sliding-flexjoint-uncertain")
        dying_out("sliding-flexjoint-adaptive")
