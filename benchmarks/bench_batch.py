"""Batch throughput: 1000 Example 1 runs with (a, c) drawn uniformly from Omega.

Khalil, Lecture 4, Example 1 (slides 33-35), a and c unknown, output feedback, 50 s,
dopri5 (rtol 1e-6, atol 1e-9), the summary reductions of ``summary.json`` on a 10 ms grid
and no trajectory kept. Measured in one run, side by side:

- ``simulate_batch`` on all cores (threads over the nogil driver), and on one;
- a Python loop over ``simulate(..., record="none")`` (the same compiled loop);
- python-control (``control.input_output_response`` on the plain-Python right-hand side of
  ``adaptctl.scenarios.khalil_ex1.python_closed_loop``, RK45, rtol 1e-6), a few runs,
  extrapolated to 1000.

Target (issue: integration for high-gain loops): 1000 runs in <= 2 s on 2 cores.
Run: ``python3 benchmarks/bench_batch.py [--runs N]``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from adaptctl.scenarios import get
from adaptctl.scenarios.khalil_ex1 import python_closed_loop
from adaptctl.sim import simulate
from adaptctl.sim.batch import simulate_batch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--peer-runs", type=int, default=3)
    args = ap.parse_args()
    sc = get("khalil-ex1-unknown")
    setup, values = sc.build({})
    loop = setup.loop
    rng = np.random.default_rng(0)
    R = args.runs
    a, c = rng.uniform(-1.9, 1.9, R), rng.uniform(1.1, 2.9, R)
    P = np.array([loop.params(**{"plant.a": ai, "plant.c": ci}) for ai, ci in zip(a, c)])
    reds = loop.summary_reductions(50.0)
    simulate_batch(loop, 50.0, params=P[:4], reductions=reds)  # compile / load once
    rows = []
    for w in (os.cpu_count() or 1, 1):
        t0 = time.perf_counter()
        b = simulate_batch(loop, 50.0, params=P, reductions=reds, workers=w)
        rows.append((f"simulate_batch, {w} worker(s)", time.perf_counter() - t0,
                     int(b.ok.sum())))
    t0 = time.perf_counter()
    ok = 0
    for i in range(R):
        r = simulate(loop, 50.0, dt_save=1e-2, method="dopri5", params=P[i], record="none",
                     reductions=reds)
        ok += r.ok
    rows.append(("Python loop over simulate", time.perf_counter() - t0, ok))
    try:
        import control

        t_pc = []
        for i in range(args.peer_runs):
            v = dict(values, a=float(a[i]), c=float(c[i]))
            rhs, _, x0 = python_closed_loop(v, "output")
            sys_ = control.nlsys(lambda t, x, u, params: rhs(t, x), None, states=8, inputs=0,
                                 outputs=8)
            t0 = time.perf_counter()
            control.input_output_response(sys_, np.linspace(0, 50, 5001), 0, x0,
                                          solve_ivp_method="RK45",
                                          solve_ivp_kwargs={"rtol": 1e-6, "atol": 1e-9})
            t_pc.append(time.perf_counter() - t0)
        rows.append((f"python-control RK45 ({args.peer_runs} runs, extrapolated)",
                     float(np.median(t_pc)) * R, args.peer_runs))
    except ImportError:
        rows.append(("python-control (not installed)", float("nan"), 0))
    base = rows[0][1]
    print(f"Example 1, {R} runs, (a, c) ~ U(Omega), 50 s, dopri5 rtol 1e-6, "
          f"os.cpu_count() = {os.cpu_count()}")
    print(f"{'method':<52} {'seconds':>9} {'runs/s':>9} {'ok':>6} {'x batch':>8}")
    for name, sec, ok in rows:
        print(f"{name:<52} {sec:9.3f} {R / sec:9.1f} {ok:6d} {sec / base:8.1f}")
    print(f"target 1000 runs <= 2 s on 2 cores: "
          f"{'HOLDS' if rows[0][1] * 1000 / R <= 2.0 else 'FAILS'} ({rows[0][1] * 1000 / R:.2f} s)")


if __name__ == "__main__":
    main()
