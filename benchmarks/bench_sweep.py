"""Sweep throughput: the Example 1 Monte Carlo over Omega as one command, local and on Dask.

Khalil, *High-Gain Observers in Nonlinear Feedback Control*, Lecture 4, Example 1
(slides 33-35), a and c unknown, output feedback, eps = 0.01, 50 s, the scenario's
accurate default integrator (Rodas4, rtol 1e-6, atol 1e-9), ``(a, c)`` drawn uniformly from
``Omega = [-1.9, 1.9] x [1.1, 2.9]``, metrics on a 10 ms grid (``--set dt_save=0.01``, as in
``bench_batch.py``; the scenario's own 1 ms grid is timed too). Measured in one run:

- ``adaptctl sweep khalil-ex1-unknown --random a=uniform(-1.9,1.9) --random
  c=uniform(1.1,2.9) -n 1000 --out DIR`` as a whole process (interpreter start, imports,
  design, kernel load from the cache, 1000 runs, Parquet parts), on the local default (the
  batch runner's threads), and with ``--set method=dopri5`` (``bench_batch.py``'s method);
- the same 1000 runs from Python on the two local engines, threads (the batch runner) and
  a process pool of pickled loops, to justify the default;
- the same command with ``--dask ADDRESS`` on a 2-worker ``LocalCluster`` (loopback, one
  thread per worker; its start-up is shown separately), and the ratio to the local time;
- optionally (``--big``) 10,000 runs as a whole process;
- a Python loop over ``simulate(record="none")`` on the same loop, every run, each checked
  against its row of the sweep (``--no-check`` skips it);
- a Python loop of ``Scenario.run`` (rebuild, record, summarize), a few runs extrapolated.

Targets (issue 12, item 6): 1000 runs <= 6 s as a whole process, 10,000 <= 20 s, Dask on
2 workers <= 1.5x local. Run: ``python3 benchmarks/bench_sweep.py [--runs N] [--big]
[--no-dask]``. The kernels must be in the cache (any earlier run compiles them).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SC = "khalil-ex1-unknown"
OMEGA = ["--random", "a=uniform(-1.9,1.9)", "--random", "c=uniform(1.1,2.9)"]


def _cli(n: int, out: Path, extra=()) -> float:
    """Wall seconds of ``adaptctl sweep ... -n n`` as a fresh process."""
    cmd = [sys.executable, "-m", "adaptctl", "sweep", SC, *OMEGA, "-n", str(n), "--out",
           str(out), "--quiet", *extra]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode not in (0, 1):
        raise SystemExit(f"sweep failed ({p.returncode}): {p.stderr[-2000:]}")
    return wall


def _one_by_one(res) -> tuple[float, float]:
    """Every run of ``res`` again, one ``simulate`` call each; (seconds, max rel. diff)."""
    from adaptctl.scenarios import get
    from adaptctl.sim import simulate

    setup, _ = get(SC).build({"dt_save": "0.01"})
    loop = setup.loop
    reds = loop.summary_reductions(setup.t_final, 10.0)
    a, c = res.column("a"), res.column("c")
    cols = {"rms_e": "rms_error_last_10s", "max_abs_e": "max_error_last_10s",
            "max_abs_u": "max_abs_u", "time_saturated": "time_saturated"}
    worst = 0.0
    t0 = time.perf_counter()
    for r in range(len(a)):
        p = loop.params(**{"plant.a": a[r], "plant.c": c[r]})
        one = simulate(loop, setup.t_final, dt_save=setup.dt_save, method=setup.method,
                       rtol=setup.rtol, atol=setup.atol, params=p, record="none",
                       reductions=reds)
        got = [one.reductions[k] for k in cols] + list(one.final_state[-2:])
        want = [res.column(v)[r] for v in cols.values()] + [res.column("theta_hat.a")[r],
                                                              res.column("theta_hat.c")[r]]
        for g, w in zip(got, want):
            worst = max(worst, abs(g - w) / max(abs(w), 1e-300))
    return time.perf_counter() - t0, worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--big", action="store_true", help="also 10,000 runs")
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--peer-runs", type=int, default=5)
    ap.add_argument("--no-check", action="store_true",
                    help="skip the one-by-one loop that checks every row")
    args = ap.parse_args()
    from adaptctl.studies.sweep import sweep

    n = args.runs
    grid10 = ["--set", "dt_save=0.01"]
    from adaptctl.scenarios import get

    base, _ = get(SC).build({})
    print(f"{SC}: (a, c) ~ U(Omega), T = 50 s, {base.method} rtol {base.rtol:g} atol "
          f"{base.atol:g} (the scenario's default); {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        # kernels compiled or loaded into the cache once, for both method families timed
        _cli(4, tmp / "warm", grid10)
        _cli(4, tmp / "warm5", grid10 + ["--set", "method=dopri5"])
        local = _cli(n, tmp / "local", grid10)
        print(f"  adaptctl sweep -n {n}, 10 ms grid, whole process:  {local:7.2f} s  "
              f"({n / local:6.0f} runs/s; target <= 6 s for 1000: "
              f"{'met' if local * 1000 / n <= 6 else 'NOT met'})")
        dop = _cli(n, tmp / "dopri5", [*grid10, "--set", "method=dopri5"])
        print(f"  adaptctl sweep -n {n}, 10 ms grid, dopri5, whole:   {dop:7.2f} s  "
              f"({n / dop:6.0f} runs/s; bench_batch.py's method)")
        local1 = _cli(n, tmp / "local1ms")
        print(f"  adaptctl sweep -n {n}, 1 ms grid (default), whole:  {local1:7.2f} s  "
              f"({n / local1:6.0f} runs/s)")
        kw = dict(random={"a": "uniform(-1.9,1.9)", "c": "uniform(1.1,2.9)"}, n=n,
                  overrides={"dt_save": "0.01"}, progress=False)
        t0 = time.perf_counter()
        rt = sweep(SC, **kw)
        thr = time.perf_counter() - t0
        t0 = time.perf_counter()
        rp = sweep(SC, backend="processes", **kw)
        proc = time.perf_counter() - t0
        same = rt.table.equals(rp.table)
        print(f"  in Python, threads (batch runner, default):        {thr:7.2f} s")
        print(f"  in Python, process pool (spawn, pickled loops):    {proc:7.2f} s  "
              f"(x{proc / thr:.2f} of threads; tables identical: {same})")
        if not args.no_check:
            loop_s, worst = _one_by_one(rt)
            print(f"  Python loop over simulate(record='none'), {n} runs: {loop_s:7.2f} s  "
                  f"(each run against its sweep row: max relative difference {worst:.1e})")
        if args.big:
            big = _cli(10_000, tmp / "big", grid10)
            print(f"  adaptctl sweep -n 10000, whole process:          {big:7.2f} s  "
                  f"(target <= 20 s: {'met' if big <= 20 else 'NOT met'})")
        if not args.no_dask:
            from distributed import LocalCluster

            t0 = time.perf_counter()
            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                              host="127.0.0.1", dashboard_address=None) as cl:
                up = time.perf_counter() - t0
                _cli(4, tmp / "dwarm", [*grid10, "--dask", cl.scheduler_address])
                dsk = _cli(n, tmp / "dask", [*grid10, "--dask", cl.scheduler_address])
            import pyarrow.parquet as pq

            same = (pq.read_table(tmp / "dask" / "runs.parquet").sort_by("run")
                    .equals(pq.read_table(tmp / "local" / "runs.parquet").sort_by("run")))
            print(f"  --dask, 2-worker LocalCluster, whole process:     {dsk:7.2f} s  "
                  f"(x{dsk / local:.2f} of local; target <= 1.5x: "
                  f"{'met' if dsk <= 1.5 * local else 'NOT met'}; cluster start {up:.1f} s, "
                  f"not counted; tables identical: {same})")
    from adaptctl.scenarios import get, summarize

    sc = get(SC)
    t0 = time.perf_counter()
    for i in range(args.peer_runs):
        res, setup, values = sc.run({"a": -1.0 + 0.1 * i, "dt_save": 0.01})
        summarize(res, setup, values)
    per = (time.perf_counter() - t0) / args.peer_runs
    print(f"  Python loop of Scenario.run ({args.peer_runs} runs, extrapolated to {n}): "
          f"{per * n:7.2f} s")


if __name__ == "__main__":
    main()
