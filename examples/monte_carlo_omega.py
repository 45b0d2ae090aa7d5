"""Example 1's Monte Carlo over Omega from Python: which true (a, c) converge slowly?

Khalil, *High-Gain Observers in Nonlinear Feedback Control*, Lecture 4, Example 1
(slides 26-35): the plant y'' = a y + c u with a and c unknown, known only to lie in
Omega = [-1.9, 1.9] x [1.1, 2.9]. The adaptive law's estimates converge under persistent
excitation, but how fast depends on the true (a, c). This script draws them uniformly from
Omega, runs the output-feedback design for each draw (one compiled loop: a draw changes
only two entries of its parameter array), and prints the draws whose estimate of c takes
longest to stay within 0.1 of its true value. Then it writes the HTML report of the study.

The same study from the command line::

    adaptctl sweep khalil-ex1-unknown --random a=uniform(-1.9,1.9) \\
        --random c=uniform(1.1,2.9) -n 200 --set dt_save=0.01 --out results/omega
    adaptctl report results/omega

Run: ``python examples/monte_carlo_omega.py [N]`` (default 200 draws, about 2 s on 2
cores once the kernel is compiled). It writes ``results/omega/`` (``study.json``,
``runs.parquet/``, ``report.html``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from adaptctl.report.html import write_report
from adaptctl.studies.sweep import sweep


def main(n: int = 200) -> None:
    out = Path("results") / "omega"
    res = sweep("khalil-ex1-unknown",
                random={"a": "uniform(-1.9,1.9)", "c": "uniform(1.1,2.9)"}, n=n, seed=1,
                overrides={"dt_save": "0.01"}, out_dir=out, resume=True, progress=False)
    a, c = res.column("a"), res.column("c")
    tc = res.column("theta_converge_time.c")
    print(f"{res.table.num_rows} runs, {res.failures} not ok, "
          f"{res.new_runs} new in {res.wall_time:.1f} s ({res.backend})")
    print(f"time for c_hat to stay within 0.1 of c: median {np.median(tc):.1f} s, "
          f"max {np.max(tc):.1f} s (T = 50 s means not converged)")
    print("slowest draws (a, c, convergence time of c_hat):")
    for i in np.argsort(-tc)[:5]:
        print(f"  a = {a[i]:+.3f}  c = {c[i]:.3f}  {tc[i]:5.1f} s")
    slow = tc > np.median(tc)
    print(f"mean c of the slower half {c[slow].mean():.2f}, of the faster half "
          f"{c[~slow].mean():.2f}")
    print(f"wrote {write_report(out)}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
