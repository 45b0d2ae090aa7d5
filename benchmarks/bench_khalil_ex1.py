"""Benchmark: Khalil Lecture 4, Example 1 (a and c unknown), output feedback, 50 s.

What is compared
----------------
All methods integrate the *same* closed loop -- scenario ``khalil-ex1-unknown`` with its
default parameters (plant ``c/(s(s+a))`` with a = -1, c = 2, high-gain observer with
eps = 0.01, certainty-equivalence controller with saturation, projection adaptation law)
-- over 0 <= t <= 50 s, saved on the common grid ``linspace(0, 50, 5001)`` (dt = 0.01):

1. **adaptctl** (compiled closed loop, ``adaptctl.sim.simulate``), with fixed-step RK4
   (the scenario's default, step 0.1 eps / max|observer root| = 1e-3) and with the
   adaptive Dormand-Prince 5(4) pair (rtol = 1e-8, atol = 1e-10). One warm-up call
   first (numba compilation / disk-cache load), then warm runs, each timed with
   ``time.perf_counter`` around the whole ``simulate(...)`` call; ``res.wall_time`` (the
   time spent inside the compiled loop) is reported as well.
2. **scipy** ``solve_ivp(method="LSODA", rtol=1e-6, atol=1e-9)`` on a plain-Python
   right-hand side.
3. **python-control** ``input_output_response`` on a ``control.nlsys`` (8 states,
   0 inputs) whose update function calls the same plain-Python right-hand side, with
   ``solve_ivp_method="RK45"``, rtol = 1e-6, atol = 1e-9.
4. **Reference**: ``solve_ivp(method="DOP853", rtol=1e-10, atol=1e-12)`` on the
   plain-Python right-hand side; computed once (its time is printed, not used in ratios).
   A second DOP853 run at rtol = 1e-12, atol = 1e-14 is printed as a self-check of the
   reference: the saturations and the projection make the right-hand side non-smooth
   during the initial peaking, so the reference is itself only resolved to ~1e-6 in
   theta_hat there.

The plain-Python right-hand side is
:func:`adaptctl.scenarios.khalil_ex1.python_closed_loop`, a transcription of slides 26-29
written without any adaptctl component: an independent implementation of the same
equations, with the same state layout ``[y, y', y_r, y_r', e_hat_1, e_hat_2, a_hat,
c_hat]``. The errors against the reference therefore measure both integration error and
any disagreement between the two implementations.

Reported per method: median time per 50 s run, max |y - y_ref| and
max |theta_hat - theta_hat_ref| over the grid (state columns 6, 7), and the speed ratios
python-control / method and LSODA / method. Two targets are checked for each adaptctl
configuration:

- "adaptctl >= 50x faster than python-control at equal or better accuracy"
  (both error measures <= python-control's, and time ratio >= 50);
- "adaptctl warm run < 10 ms" (median ``simulate`` call time).

The script is a report: it exits 0 whether or not the targets hold. Results are also
written to ``benchmarks/results/khalil_ex1.json``.

Usage::

    python benchmarks/bench_khalil_ex1.py [--repeats N] [--peer-repeats M] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import control
import numpy as np
import scipy
from scipy.integrate import solve_ivp

import adaptctl
from adaptctl.scenarios import get
from adaptctl.scenarios.khalil_ex1 import python_closed_loop
from adaptctl.sim import simulate

SCENARIO = "khalil-ex1-unknown"
FEEDBACK = "output"
T_FINAL = 50.0
GRID = np.linspace(0.0, T_FINAL, 5001)  # common save grid, dt = 0.01
SPEEDUP_TARGET = 50.0
WARM_TARGET_MS = 10.0
RESULTS = Path(__file__).resolve().parent / "results" / "khalil_ex1.json"

ADAPTCTL_CONFIGS = {
    "adaptctl rk4": dict(method="rk4"),
    "adaptctl dopri5": dict(method="dopri5", rtol=1e-8, atol=1e-10),
    # the scenario's default since the integration issue
    "adaptctl rodas4": dict(method="rodas4", rtol=1e-6, atol=1e-9),
    # fewer steps, less robust over Omega (docs/integration.md, "Rodas5P")
    "adaptctl rodas5p": dict(method="rodas5p", rtol=1e-6, atol=1e-9),
}


def _timed(fn, repeats):
    """Call ``fn()`` ``repeats`` times; return (last result, list of seconds per call)."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, times


def _check_ivp(sol, what):
    if not sol.success or sol.y.shape != (8, GRID.size):
        raise RuntimeError(f"{what} failed: {sol.message}")
    return sol.y.T  # (N, 8)


def bench_adaptctl(loop, repeats):
    rows = {}
    for name, kw in ADAPTCTL_CONFIGS.items():
        simulate(loop, t_eval=GRID, **kw)  # warm-up: compilation / cache load
        inner = []

        def run():
            res = simulate(loop, t_eval=GRID, **kw)
            inner.append(res.wall_time)
            return res

        res, times = _timed(run, repeats)
        if not res.ok or res.t.size != GRID.size:
            raise RuntimeError(f"{name}: {res.message}")
        X = res.states
        assert np.array_equal(res.signal("y"), X[:, 0])
        assert np.array_equal(res.state("theta_hat.a"), X[:, 6])
        rows[name] = dict(times=times, inner=inner, X=X, u=res.signal("u"),
                          detail={**res.stats})
    return rows


def bench_lsoda(rhs, x0, repeats):
    sol, times = _timed(lambda: solve_ivp(rhs, (0.0, T_FINAL), x0, method="LSODA",
                                          rtol=1e-6, atol=1e-9, t_eval=GRID), repeats)
    return dict(times=times, X=_check_ivp(sol, "LSODA"),
                detail={"nfev": int(sol.nfev), "njev": int(sol.njev)})


def bench_python_control(rhs, x0, repeats):
    sys = control.nlsys(lambda t, x, u, params: rhs(t, x), None, states=8, inputs=0,
                        outputs=8, name="khalil_ex1_unknown")

    def run():
        return control.input_output_response(
            sys, timepts=GRID, initial_state=x0, solve_ivp_method="RK45",
            solve_ivp_kwargs=dict(rtol=1e-6, atol=1e-9))

    resp, times = _timed(run, repeats)
    X = np.asarray(resp.states).T
    if X.shape != (GRID.size, 8) or not np.all(np.isfinite(X)):
        raise RuntimeError("python-control response has an unexpected shape / non-finite values")
    return dict(times=times, X=X, detail={})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--repeats", type=int, default=5,
                    help="warm adaptctl runs per configuration (default 5)")
    ap.add_argument("--peer-repeats", type=int, default=3,
                    help="timed runs of LSODA and python-control (default 3)")
    ap.add_argument("--quick", action="store_true",
                    help="a single timed run of each peer (overrides --peer-repeats)")
    args = ap.parse_args(argv)
    repeats = max(1, args.repeats)
    peer_repeats = 1 if args.quick else max(1, args.peer_repeats)

    setup, values = get(SCENARIO).build({}, FEEDBACK)
    rhs, u_of, x0 = python_closed_loop(values, FEEDBACK)
    if not np.allclose(x0, setup.loop.initial_state()):
        raise RuntimeError("initial states of the two implementations differ")

    print(f"Khalil Example 1 ({SCENARIO}, {FEEDBACK} feedback), {T_FINAL:g} s, "
          f"{GRID.size} save points (dt = {GRID[1] - GRID[0]:g})")
    print(f"adaptctl {adaptctl.__version__}  scipy {scipy.__version__}  control {control.__version__}  numpy {np.__version__}")
    print(f"repeats: adaptctl {repeats} warm runs (after 1 warm-up), peers {peer_repeats}\n")

    t0 = time.perf_counter()
    ref = solve_ivp(rhs, (0.0, T_FINAL), x0, method="DOP853", rtol=1e-10, atol=1e-12, t_eval=GRID)
    ref_time = time.perf_counter() - t0
    Xref = _check_ivp(ref, "reference DOP853")
    # how far the reference itself is from converged: the same solver, 100x tighter
    tight = solve_ivp(rhs, (0.0, T_FINAL), x0, method="DOP853", rtol=1e-12, atol=1e-14,
                      t_eval=GRID)
    Xtight = _check_ivp(tight, "tight reference DOP853")
    ref_err_y = float(np.max(np.abs(Xref[:, 0] - Xtight[:, 0])))
    ref_err_theta = float(np.max(np.abs(Xref[:, 6:8] - Xtight[:, 6:8])))

    rows = bench_adaptctl(setup.loop, repeats)
    rows["scipy LSODA"] = bench_lsoda(rhs, x0, peer_repeats)
    rows["python-control RK45"] = bench_python_control(rhs, x0, peer_repeats)

    u_ref = np.array([u_of(t, x) for t, x in zip(GRID, Xref)])
    for r in rows.values():
        r["median"] = statistics.median(r["times"])
        r["err_y"] = float(np.max(np.abs(r["X"][:, 0] - Xref[:, 0])))
        r["err_theta"] = float(np.max(np.abs(r["X"][:, 6:8] - Xref[:, 6:8])))
        u = r.get("u")
        if u is None:
            u = np.array([u_of(t, x) for t, x in zip(GRID, r["X"])])
        r["err_u"] = float(np.max(np.abs(u - u_ref)))
    t_pc = rows["python-control RK45"]["median"]
    t_ls = rows["scipy LSODA"]["median"]

    hdr = (f"{'method':<22}{'median ms':>11}{'in-loop ms':>12}{'max|y-yref|':>13}"
           f"{'max|th-thref|':>15}{'pc/this':>9}{'lsoda/this':>12}")
    print(hdr)
    print("-" * len(hdr))
    for name, r in rows.items():
        inner = f"{1e3 * statistics.median(r['inner']):.3f}" if "inner" in r else "-"
        print(f"{name:<22}{1e3 * r['median']:>11.3f}{inner:>12}{r['err_y']:>13.2e}"
              f"{r['err_theta']:>15.2e}{t_pc / r['median']:>9.1f}{t_ls / r['median']:>12.1f}")
    print(f"{'reference DOP853':<22}{1e3 * ref_time:>11.3f}{'-':>12}{'0':>13}{'0':>15}"
          f"{'-':>9}{'-':>12}   (1 run, rtol 1e-10, atol 1e-12, nfev {ref.nfev})")
    print(f"reference self-check (vs DOP853 at rtol 1e-12, atol 1e-14): max|y| diff "
          f"{ref_err_y:.2e}, max|theta_hat| diff {ref_err_theta:.2e}; errors near or below "
          f"these are at the reference's resolution")

    pc = rows["python-control RK45"]
    targets = {}
    print("\nTargets:")
    for name in ADAPTCTL_CONFIGS:
        r = rows[name]
        ratio = t_pc / r["median"]
        accurate = r["err_y"] <= pc["err_y"] and r["err_theta"] <= pc["err_theta"]
        speed_ok = bool(accurate and ratio >= SPEEDUP_TARGET)
        warm_ok = bool(1e3 * r["median"] < WARM_TARGET_MS)
        targets[name] = {"speedup_vs_python_control": ratio, "accuracy_at_least_python_control":
                         bool(accurate), "speedup_target_holds": speed_ok,
                         "warm_run_ms": 1e3 * r["median"], "warm_target_holds": warm_ok}
        print(f"  [{name}] adaptctl >= {SPEEDUP_TARGET:g}x faster than python-control at equal "
              f"or better accuracy: {'HOLDS' if speed_ok else 'FAILS'} "
              f"({ratio:.1f}x; accuracy {'equal or better' if accurate else 'WORSE'})")
        print(f"  [{name}] adaptctl warm run < {WARM_TARGET_MS:g} ms: "
              f"{'HOLDS' if warm_ok else 'FAILS'} ({1e3 * r['median']:.3f} ms)")
    for key, label in (("speedup_target_holds", "speed-up target"),
                       ("warm_target_holds", "warm-run target")):
        ok = [n for n in ADAPTCTL_CONFIGS if targets[n][key]]
        print(f"  {label}: " + (f"holds for {', '.join(ok)}" if ok else "holds for no configuration"))

    ncpu = os.cpu_count()
    out = {
        "scenario": SCENARIO, "feedback": FEEDBACK, "t_final": T_FINAL, "n_save": int(GRID.size),
        "parameters": {k: v for k, v in values.items()},
        "repeats": {"adaptctl": repeats, "peers": peer_repeats},
        "reference": {"method": "DOP853", "rtol": 1e-10, "atol": 1e-12,
                      "time_s": ref_time, "nfev": int(ref.nfev),
                      "self_check_vs_rtol_1e-12": {"max_abs_diff_y": ref_err_y,
                                                   "max_abs_diff_theta_hat": ref_err_theta}},
        "methods": {name: {"median_s": r["median"], "times_s": r["times"],
                           **({"in_loop_median_s": statistics.median(r["inner"]),
                               "in_loop_times_s": r["inner"]} if "inner" in r else {}),
                           "max_abs_err_y": r["err_y"], "max_abs_err_theta_hat": r["err_theta"],
                           "max_abs_err_u": r["err_u"],
                           "python_control_over_this": t_pc / r["median"],
                           "lsoda_over_this": t_ls / r["median"], "detail": r["detail"]}
                    for name, r in rows.items()},
        "targets": targets,
        "machine": {"cpu_count": ncpu, "platform": platform.platform(),
                    "processor": platform.processor(), "python": platform.python_version()},
        "versions": {"numpy": np.__version__, "scipy": scipy.__version__,
                     "control": control.__version__, "adaptctl": adaptctl.__version__},
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=2, default=str) + "\n")
    print(f"\nresults written to {RESULTS}")
    print(f"os.cpu_count() = {ncpu}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
