"""Benchmark: saturation-level maxima, ``max |f(e, w)|`` over ``{e'Pe <= c} x box``.

What is compared
----------------
The claim in :mod:`adaptctl.design.maxima`'s docstring: scipy's global optimisers are a
poor fit for these maxima (they take boxes; the ellipsoid enters only as a generic
nonlinear constraint), compared with :func:`adaptctl.design.maxima.maximize_abs` (dense
sampling, half on the boundary ``e'Pe = c``, then SLSQP refinement from the best samples
with a cross-check). All methods solve the same problems, in the same run, one output
column at a time:

1. **adaptctl** ``maximize_abs`` with its default settings (200 000 samples, 16 SLSQP
   starts, seed 0), called on the single column (``lambda E, W: fun(E, W)[:, j]``) so
   that every method solves exactly the same one-objective problem; median of
   ``--repeats`` timed calls. The one call on all columns (how the design report uses it)
   is timed as well and shown as an extra row.
2. **scipy** ``differential_evolution`` over the bounding box of the ellipsoid
   (``|e_i| <= sqrt(c (P^-1)_ii)``) times the box, ellipsoid as
   ``NonlinearConstraint(c - e'Pe >= 0)``, minimising ``-|f|``; ``seed=0``,
   ``maxiter=1000``, ``tol=1e-10``, ``polish=True``, other settings default.
3. **scipy** ``shgo`` with the same bounds, the ellipsoid as
   ``{'type': 'ineq', 'fun': c - e'Pe}``, ``sampling_method='sobol'``, ``n=256``,
   ``options={'maxtime': 30}``. ``maxtime`` is only checked between shgo's stages, so
   each shgo run is done in a forked child process that is killed after
   ``--shgo-timeout`` seconds (default 60); the time is measured inside the child. On a
   time-out the Python stack of the child at the time-out is recorded (where it was stuck).

The scipy objectives are scalar: ``fun`` is called with one row (N = 1) and one column
is taken.

Problems (references)
---------------------
- **Example 1** (spec A.10): ``P = [[1.7, 0.5], [0.5, 1]]``, ``c = 4.8``,
  ``w = (y_r', y_r'', a_hat, c_hat)`` in ``[-1.5, 1.5]^2 x [-2, 2] x [1, 3]``, columns
  ``psi, phi_1, phi_2``. References: the spec's 12.0571, 16.4735, 52.5404 (6 digits, so
  errors below ~5e-5 are at the references' resolution).
- **Example 2** (spec A.11): the library's own controller
  (``_saturation_fun`` of the design report, ``K = (2, 4, 3)``, ``P`` from
  ``P A_m + A_m'P = -I``), ``c = 2.4``, ``w = (z, y_r, y_r', y_r'', y_r''', theta_hat)``
  with ``|z| <= 33``, ``|y_r^(k)| <= 0.1``, ``theta_hat in [-0.1, 2.1]``, columns
  ``psi, phi``. References: ``maximize_abs`` with ``n_samples = 2_000_000`` (computed once
  here; not an independent reference for adaptctl, but one for scipy), cross-checked
  against ``get("khalil-ex2").design_report()``.

Reported per (problem, column, method): the value, ``|value - reference|``, the wall time,
the speed ratio scipy time / adaptctl time (same column), the number of evaluations of
the objective and whether the returned point is feasible (``e'Pe <= c (1 + 1e-9)``; the
box is checked too). The script is a report: it exits 0 whatever the outcome. Results are
also written to ``benchmarks/results/saturation_design.json``.

Usage::

    python3 benchmarks/bench_saturation_design.py [--repeats N] [--shgo-timeout S]
                                                  [--de-maxiter-ex2 M]
"""

from __future__ import annotations

import argparse
import faulthandler
import json
import multiprocessing as mp
import os
import platform
import re
import statistics
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import scipy
import scipy.optimize as so

import adaptctl
from adaptctl.analysis.design_report import _saturation_fun
from adaptctl.components import CertaintyEquivalenceController
from adaptctl.design.maxima import maximize_abs
from adaptctl.models.khalil_ex2 import ex2_model
from adaptctl.scenarios import get

RESULTS = Path(__file__).resolve().parent / "results" / "saturation_design.json"
FEAS_RTOL = 1e-9   # feasible: e'Pe <= c (1 + FEAS_RTOL)
BOX_TOL = 1e-12    # and lo - BOX_TOL <= w <= hi + BOX_TOL
DE_SETTINGS = {"seed": 0, "maxiter": 1000, "tol": 1e-10, "polish": True}
SHGO_SETTINGS = {"n": 256, "sampling_method": "sobol", "options": {"maxtime": 30}}


# --------------------------------------------------------------------------- problems

def example1() -> dict:
    """Spec A.10: K = [1, 1.4], alpha = 0.5, c = 4.8."""
    K0, K1, alpha = 1.0, 1.4, 0.5

    def fun(E, W):
        e1, e2 = E[:, 0], E[:, 1]
        yr1, yr2, a_hat, c_hat = W[:, 0], W[:, 1], W[:, 2], W[:, 3]
        psi = (-(K0 * e1 + K1 * e2) + yr2 + a_hat * (e2 + yr1)) / c_hat
        phi1 = -2.0 * alpha * (e1 + 2.0 * e2) * (e2 + yr1)
        phi2 = 2.0 * alpha * (e1 + 2.0 * e2) * psi
        return np.column_stack([psi, phi1, phi2])

    return {
        "name": "Example 1 (A.10)", "fun": fun,
        "P": np.array([[1.7, 0.5], [0.5, 1.0]]), "c": 4.8,
        "lo": np.array([-1.5, -1.5, -2.0, 1.0]), "hi": np.array([1.5, 1.5, 2.0, 3.0]),
        "columns": ["psi", "phi_1", "phi_2"],
        "reference": [12.0571, 16.4735, 52.5404],
        "reference_source": "spec A.10, 6 significant digits",
    }


def example2(ref_samples: int) -> dict:
    """Spec A.11 with the library's controller; reference from a 2M-sample maximize_abs."""
    P = np.array([[39 / 20, 7 / 5, 1 / 4], [7 / 5, 99 / 40, 19 / 40], [1 / 4, 19 / 40, 13 / 40]])
    model = ex2_model().io_model
    ctrl = CertaintyEquivalenceController(model, K=(2, 4, 3), P=P)
    fun = _saturation_fun(ctrl, model.n, model.m, model.p)
    c = 2.4
    lo = np.array([-33.0, -0.1, -0.1, -0.1, -0.1, -0.1])
    hi = np.array([33.0, 0.1, 0.1, 0.1, 0.1, 2.1])
    fun(np.zeros((2, 3)), np.zeros((2, 6)))  # compile / load the numba kernel, untimed
    t0 = time.perf_counter()
    ref = maximize_abs(fun, P, c, lo, hi, n_samples=ref_samples)
    t_ref = time.perf_counter() - t0
    rep = get("khalil-ex2").design_report()
    return {
        "name": "Example 2 (A.11)", "fun": fun, "P": P, "c": c, "lo": lo, "hi": hi,
        "columns": ["psi", "phi"],
        "reference": [r.value for r in ref],
        "reference_source": (f"maximize_abs(n_samples={ref_samples}) computed here "
                             f"({t_ref:.2f} s; n_agree {[r.n_agree for r in ref]}); "
                             f"design_report S = {rep['S']:.10g}, S_1 = {rep['S_1']:.10g}"),
        "design_report": {"S": float(rep["S"]), "S_1": float(rep["S_1"])},
    }


# --------------------------------------------------------------------------- helpers

def _scalar_objective(prob, col):
    fun, n = prob["fun"], prob["P"].shape[0]
    counter = [0]

    def obj(x):
        counter[0] += 1
        return -abs(float(fun(x[None, :n], x[None, n:])[0, col]))

    return obj, counter


def _bounds(prob):
    P, c = prob["P"], prob["c"]
    e_half = np.sqrt(c * np.diag(np.linalg.inv(P)))
    return [(-b, b) for b in e_half] + list(zip(prob["lo"], prob["hi"]))


def _feasibility(prob, x) -> dict:
    n = prob["P"].shape[0]
    x = np.asarray(x, dtype=float)
    e, w = x[:n], x[n:]
    q = float(e @ prob["P"] @ e)
    box_viol = float(max(0.0, np.max(prob["lo"] - w), np.max(w - prob["hi"]))) if w.size else 0.0
    return {"ePe_over_c": q / prob["c"],
            "feasible": bool(q <= prob["c"] * (1 + FEAS_RTOL)),
            "box_violation": box_viol, "in_box": bool(box_viol <= BOX_TOL)}


def run_adaptctl(prob, col, repeats):
    fj = (lambda E, W: prob["fun"](E, W)[:, col])
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = maximize_abs(fj, prob["P"], prob["c"], prob["lo"], prob["hi"])[0]
        times.append(time.perf_counter() - t0)
    row = {"value": r.value, "time_s": statistics.median(times), "times_s": times,
           "nfev": None, "note": f"{r.n_agree}/{r.n_starts} starts agree",
           "x": [*map(float, r.e), *map(float, r.w)]}
    row.update(_feasibility(prob, row["x"]))
    return row


def run_adaptctl_all(prob, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = maximize_abs(prob["fun"], prob["P"], prob["c"], prob["lo"], prob["hi"])
        times.append(time.perf_counter() - t0)
    return {"values": [r.value for r in res], "time_s": statistics.median(times),
            "times_s": times}


def run_de(prob, col, maxiter):
    n = prob["P"].shape[0]
    P, c = prob["P"], prob["c"]
    obj, counter = _scalar_objective(prob, col)
    nlc = so.NonlinearConstraint(lambda x: c - x[:n] @ P @ x[:n], 0.0, np.inf)
    settings = dict(DE_SETTINGS, maxiter=maxiter)
    with warnings.catch_warnings():  # trust-constr polish: "delta_grad == 0.0" notices
        warnings.simplefilter("ignore", UserWarning)
        t0 = time.perf_counter()
        res = so.differential_evolution(obj, _bounds(prob), constraints=nlc, **settings)
        dt = time.perf_counter() - t0
    row = {"value": -float(res.fun), "time_s": dt, "nfev": counter[0],
           "note": f"nit {res.nit}; {res.message}", "x": [float(v) for v in res.x],
           "settings": settings}
    row.update(_feasibility(prob, res.x))
    return row


def _shgo_child(prob, col, conn, trace_path, timeout):
    with open(trace_path, "w") as fh:
        faulthandler.dump_traceback_later(max(timeout - 2.0, 1.0), exit=False, file=fh)
        n = prob["P"].shape[0]
        P, c = prob["P"], prob["c"]
        obj, counter = _scalar_objective(prob, col)
        con = {"type": "ineq", "fun": lambda x: c - x[:n] @ P @ x[:n]}
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t0 = time.perf_counter()
                res = so.shgo(obj, _bounds(prob), constraints=con, **SHGO_SETTINGS)
                dt = time.perf_counter() - t0
            out = {"ok": True, "value": -float(res.fun), "time_s": dt, "nfev": counter[0],
                   "note": f"{res.message}", "x": [float(v) for v in res.x]}
        except Exception as exc:  # noqa: BLE001 -- report any failure, don't crash
            out = {"ok": False, "value": None, "time_s": time.perf_counter() - t0,
                   "nfev": counter[0], "note": f"failed: {type(exc).__name__}: {exc}",
                   "x": None}
        faulthandler.cancel_dump_traceback_later()
    conn.send(out)
    conn.close()


def run_shgo(prob, col, timeout):
    """shgo in a forked child, killed after ``timeout`` s (qhull cannot be interrupted)."""
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    with tempfile.NamedTemporaryFile("r", suffix=".trace", delete=False) as tf:
        trace_path = tf.name
    t0 = time.perf_counter()
    p = ctx.Process(target=_shgo_child, args=(prob, col, child, trace_path, timeout))
    p.start()
    child.close()
    out = None
    if parent.poll(timeout):
        try:
            out = parent.recv()
        except EOFError:
            out = None
    elapsed = time.perf_counter() - t0
    if out is None:
        stuck = ""
        try:
            frames = [ln.strip() for ln in Path(trace_path).read_text().splitlines()
                      if ln.strip().startswith("File")]
            if frames:
                stuck = frames[0]  # most recent call first
        except OSError:
            pass
        if p.is_alive():
            p.kill()
        m = re.match(r'File "(?:.*/)?([^/"]+)", line (\d+) in (\S+)', stuck)
        where = f"{m.group(1)}:{m.group(2)} {m.group(3)}" if m else stuck
        note = f"timed out (> {timeout:g} s), killed" + (f"; stuck in {where}" if where else "")
        out = {"ok": False, "value": None, "time_s": None, "nfev": None, "note": note,
               "x": None, "stuck_in": where, "elapsed_s": elapsed,
               "timeout_s": timeout}
    p.join(5)
    try:
        os.unlink(trace_path)
    except OSError:
        pass
    out["settings"] = SHGO_SETTINGS
    if out.get("x") is not None:
        out.update(_feasibility(prob, out["x"]))
    return out


# --------------------------------------------------------------------------- main

def _fmt(v, spec):
    return "-" if v is None else format(v, spec)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3, help="timed adaptctl calls (median)")
    ap.add_argument("--shgo-timeout", type=float, default=60.0, help="seconds per shgo run")
    ap.add_argument("--de-maxiter-ex2", type=int, default=DE_SETTINGS["maxiter"],
                    help="differential_evolution maxiter on Example 2")
    ap.add_argument("--ref-samples", type=int, default=2_000_000,
                    help="samples of the Example 2 reference maximize_abs")
    args = ap.parse_args()

    t_start = time.perf_counter()
    machine = {"cpu_count": os.cpu_count(), "platform": platform.platform(),
               "processor": platform.processor(), "python": platform.python_version(),
               "numpy": np.__version__, "scipy": scipy.__version__,
               "adaptctl": getattr(adaptctl, "__version__", "?")}
    print(f"machine: os.cpu_count() = {machine['cpu_count']}, {machine['platform']}, "
          f"python {machine['python']}, numpy {machine['numpy']}, scipy {machine['scipy']}")

    problems = [(example1(), DE_SETTINGS["maxiter"]), (example2(args.ref_samples),
                                                       args.de_maxiter_ex2)]
    rows, extra = [], {}
    for prob, de_maxiter in problems:
        print(f"\n{prob['name']}: reference {prob['reference_source']}", flush=True)
        allc = run_adaptctl_all(prob, args.repeats)
        extra[prob["name"]] = {"adaptctl_all_columns": allc}
        for j, col in enumerate(prob["columns"]):
            ref = prob["reference"][j]
            a = run_adaptctl(prob, j, args.repeats)
            d = run_de(prob, j, de_maxiter)
            s = run_shgo(prob, j, args.shgo_timeout)
            for method, r in (("adaptctl maximize_abs", a),
                              (f"scipy differential_evolution (maxiter {de_maxiter})", d),
                              ("scipy shgo (sobol, n 256)", s)):
                r = dict(r, problem=prob["name"], column=col, method=method, reference=ref)
                r["abs_error"] = None if r["value"] is None else abs(r["value"] - ref)
                r["diff_vs_adaptctl"] = (None if r["value"] is None or method.startswith(
                    "adaptctl") else abs(r["value"] - a["value"]))
                r["ratio_vs_adaptctl"] = (None if r["time_s"] is None or method.startswith(
                    "adaptctl") else r["time_s"] / a["time_s"])
                rows.append(r)
                print(f"  {col:6s} {method:45s} value {_fmt(r['value'], '.7g'):>11s}  "
                      f"err {_fmt(r['abs_error'], '.2e'):>9s}  "
                      f"t {_fmt(r['time_s'], '.3f'):>7s} s  {r['note']}", flush=True)
        print(f"  (all columns in one maximize_abs call: {allc['time_s']:.3f} s)")

    # table
    hdr = ("problem", "column", "method", "value", "|error|", "|diff adaptctl|", "time s",
           "scipy/adaptctl", "nfev", "feasible")
    table = []
    for r in rows:
        feas = "-" if r.get("feasible") is None else (
            ("yes" if r["feasible"] else f"NO (e'Pe/c - 1 = {r['ePe_over_c'] - 1:.1e})")
            + ("" if r.get("in_box", True) else " box NO"))
        table.append((r["problem"], r["column"], r["method"], _fmt(r["value"], ".7g"),
                      _fmt(r["abs_error"], ".1e"), _fmt(r["diff_vs_adaptctl"], ".1e"),
                      _fmt(r["time_s"], ".3f") if r["time_s"] is not None else
                      (f"timeout > {r['timeout_s']:g}" if "timeout_s" in r else "failed"),
                      _fmt(r["ratio_vs_adaptctl"], ".1f"),
                      _fmt(r["nfev"], "d"), feas))
    for name, e in extra.items():
        table.append((name, "all", "adaptctl maximize_abs, one call", "", "", "",
                      f"{e['adaptctl_all_columns']['time_s']:.3f}", "", "", ""))
    w = [max(len(str(x)) for x in col) for col in zip(hdr, *table)]

    def line(cells):
        return "| " + " | ".join(str(c).ljust(k) for c, k in zip(cells, w)) + " |"

    print(f"\nResults (os.cpu_count() = {machine['cpu_count']}; adaptctl time = median of "
          f"{args.repeats} calls, scipy = 1 call; feasible: e'Pe <= c(1 + {FEAS_RTOL:g}))\n")
    print(line(hdr))
    print("|" + "|".join("-" * (k + 2) for k in w) + "|")
    for t in table:
        print(line(t))
    for r in rows:
        if r.get("stuck_in"):
            print(f"note: {r['problem']} {r['column']} {r['method']}: {r['note']}")
    total = time.perf_counter() - t_start
    print(f"\ntotal wall time {total:.1f} s")

    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    out = {"machine": machine, "args": vars(args), "de_settings": DE_SETTINGS,
           "shgo_settings": SHGO_SETTINGS, "feasibility_rtol": FEAS_RTOL,
           "problems": [{k: (v.tolist() if isinstance(v, np.ndarray) else v)
                         for k, v in p.items() if k != "fun"} for p, _ in problems],
           "rows": rows, "adaptctl_all_columns": extra, "total_wall_s": total}
    RESULTS.write_text(json.dumps(out, indent=2, default=float))
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
