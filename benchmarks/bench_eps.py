"""Benchmark: cost and accuracy against eps, Khalil Example 1 (a and c unknown), 50 s.

The targets of item 1 of the issue "Integration for high-gain loops" are checked here, on
Khalil's Example 1 (Khalil, *High-Gain Observers in Nonlinear Feedback Control*,
Lecture 4, slides 33-35; scenario ``khalil-ex1-unknown``, output feedback, 0 <= t <= 50 s)
at eps = 1e-2, 1e-3 and 1e-4, set through the loop parameter ``observer.eps`` of one built
loop (``loop.params(**{"observer.eps": eps})``):

1. t(eps = 1e-4) <= 2 t(eps = 1e-2) (cost flat in 1/eps);
2. max |theta_hat - theta_hat_ref| <= 1e-4 at every eps (a_hat and c_hat);
3. at eps = 1e-2, <= 1.5 ms per warm run with max |theta_hat error| <= 1e-5.

What runs, per eps
------------------
- **adaptctl**: every method of ``adaptctl.sim.tableaus.METHODS`` (read when the script
  starts, so methods added there appear here) through
  ``simulate(loop, 50, method=..., rtol=..., atol=..., params=p, dt_save=...)``, with the
  settings of :data:`SETTINGS` (fixed-step methods at their default step, which follows
  eps; adaptive ones at a few tolerances; a method not listed there gets
  :data:`FALLBACK_ADAPTIVE` or the default step). One warm-up call, then warm runs timed
  with ``time.perf_counter`` around the whole ``simulate`` call; ``res.wall_time`` (time
  inside the compiled driver) is shown as "in-loop".
- **scipy** ``solve_ivp`` LSODA, BDF and Radau at rtol 1e-6 / atol 1e-9 on the
  plain-Python right-hand side :func:`adaptctl.scenarios.khalil_ex1.python_closed_loop`
  (a transcription of slides 26-29 written without any adaptctl component).
- **python-control** ``input_output_response`` on a ``control.nlsys`` (8 states, no
  inputs) wrapping the same plain-Python right-hand side, with ``solve_ivp_method``
  ``"RK45"`` (its default) and ``"LSODA"``, rtol 1e-6 / atol 1e-9. RK45 is explicit: its
  step is bounded by stability, ~eps, so at eps < 1e-2 it runs on [0, 5 s] only and its
  time and evaluation count are extrapolated linearly to 50 s (marked ``*``; its errors
  are then over [0, 5 s]).

Every run that takes more than :data:`SLOW_S` seconds is timed once instead of
``--repeats`` times (marked in the "runs" column). The targets use the median; the
fastest run is printed beside it, as a guide on a machine shared with other work.

Save grids
----------
Timing: every method saves on the same uniform grid, ``dt_save = 1e-2`` by default
(``--dt-save``; 5001 points, as in ``bench_khalil_ex1.py``). Errors: after the timed runs,
one more run of each row saves on a finer grid, every ``h`` on [0, 0.1 s) (``h`` the RK4
default step 0.1 eps / max|root|, so that fixed-step runs take the same steps as on the
timing grid) and every ``dt_save`` after; the errors are maxima over it, the peaking of the
observer (~10 eps long) included. On the timing grid alone the max |u| error at eps = 1e-4
would be missed by a factor of 10 (the peaking lies between two save points). Adaptive
steps hardly depend on the save grid (dense output fills the save points): the script
prints a note when the error run took a different number of evaluations.

Errors from other step sequences
--------------------------------
An adaptive method's error depends on where its steps fall, and on Example 1 a step can
pass over a feature unseen: at eps = 1e-2, t = 0.0360-0.0364 s, phi_a is positive for
0.35 ms while a_hat sits on the projection band's outer edge, and a_hat moves 3.8e-4
inward; a step that spans the pulse with no stage inside it misses the move, and the run is
then off by 3.5e-4 (measured: Rodas5P at 5e-7/1e-7 does this from 4 of 12 initial steps
equally spaced over 0.5-2 ms, ``dev/experiments/README.md``).
Each adaptive row therefore also runs from the initial steps :data:`H0_FACTORS` x the
default (the same problem, other step sequences); the column "worst th" and targets 2 and 3
use the worst theta_hat error over those runs and the timed run's.

The script is a report: it exits 0 whatever the targets say. Results are also written to
``benchmarks/results/eps.json`` (git-ignored).

Usage::

    python benchmarks/bench_eps.py [--quick] [--repeats N] [--eps 1e-2 1e-4]
                                   [--methods dopri5 rodas4 "scipy LSODA"]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import scipy
from scipy.integrate import ode, solve_ivp

import adaptctl
from adaptctl.io import atomic_write_text
from adaptctl.scenarios import get
from adaptctl.scenarios.khalil_ex1 import python_closed_loop
from adaptctl.sim import simulate
from adaptctl.sim.tableaus import METHODS

from adaptctl.sim.simulate import default_step, make_grid

SCENARIO = "khalil-ex1-unknown"
FEEDBACK = "output"
T_FINAL = 50.0
EPS = (1e-2, 1e-3, 1e-4)
DT_SAVE = 1e-2
#: The error grid is fine (every RK4 default step) on [0, PEAK_WINDOW).
PEAK_WINDOW = 0.1
RESULTS = Path(__file__).resolve().parent / "results" / "eps.json"
STATE_LAYOUT = ("plant.y", "plant.ydot", "reference.yr", "reference.yr_d1", "e_hat.1",
                "e_hat.2", "theta_hat.a", "theta_hat.c")

#: adaptctl settings per method name: a list of ``simulate`` keyword sets, one row each.
#: Fixed-step methods run at their default step (``default_step``: 0.1 eps / max|root|).
SETTINGS = {
    "rk4": [{}],
    "dopri5": [dict(rtol=1e-6, atol=1e-8), dict(rtol=1e-7, atol=1e-10),
               dict(rtol=1e-8, atol=1e-10), dict(rtol=1e-8, atol=1e-10, locate_switches=False)],
    "rodas4": [dict(rtol=1e-5, atol=1e-8), dict(rtol=3e-6, atol=1e-6),
               dict(rtol=1e-6, atol=1e-7), dict(rtol=1e-6, atol=1e-7, locate_switches=False),
               dict(rtol=1e-8, atol=1e-10)],
    "rodas5p": [dict(rtol=1e-5, atol=1e-8), dict(rtol=1e-6, atol=1e-8),
                dict(rtol=2e-6, atol=3e-7), dict(rtol=1e-6, atol=2e-7), dict(rtol=5e-7, atol=1e-7), dict(rtol=5e-7, atol=1e-7, locate_switches=False),
                dict(rtol=1e-7, atol=1e-10), dict(rtol=1e-8, atol=1e-10)],
}
#: The rows marked "no-sw" run with ``locate_switches=False``: the steps cross the loop's
#: declared switching functions (saturation levels, projection edges) where the error
#: estimate lets them, as before the switch test existed; every other adaptive row stops
#: on them (``simulate``'s default).
#: For an adaptive method not in :data:`SETTINGS`.
FALLBACK_ADAPTIVE = [dict(rtol=1e-6, atol=1e-9), dict(rtol=1e-8, atol=1e-10)]

PEER_TOL = dict(rtol=1e-6, atol=1e-9)
PEERS = ("scipy LSODA", "scipy BDF", "scipy Radau", "control RK45", "control LSODA")
#: Peers left out by ``--quick``.
SLOW_PEERS = ("scipy BDF", "scipy Radau", "control RK45")
REF_TOL = dict(rtol=1e-12, atol=1e-14)
REF_CHECK_TOL = dict(rtol=1e-11, atol=1e-13)

#: python-control RK45 (explicit, step ~eps) runs this long at eps < 1e-2, extrapolated.
RK45_HORIZON = 5.0

#: Initial steps (times the default, ``default_step``) of the extra error runs of every
#: adaptive row: the targets take the worst theta_hat error over these and the timed run.
H0_FACTORS = (0.5, 0.6, 0.7, 0.8, 0.9, 1.1, 1.25, 1.4, 1.6, 1.8, 2.0)

#: A run longer than this (seconds) is timed once.
SLOW_S = 1.0

TARGET_RATIO = 2.0        # t(1e-4) <= 2 t(1e-2)
TARGET_ERR = 1e-4         # max |theta_hat error| at every eps
TARGET_MS = 1.5           # at eps = 1e-2 ...
TARGET_ERR_FAST = 1e-5    # ... with this accuracy


def error_grid(h: float, dt_save: float) -> np.ndarray:
    """Every ``h`` on [0, PEAK_WINDOW), then the timing grid's points (every ``dt_save``)."""
    n = int(round(PEAK_WINDOW / h))
    coarse = make_grid(T_FINAL, dt_save)
    return np.concatenate([h * np.arange(n), coarse[coarse >= n * h - 1e-12]])


# -- method rows -----------------------------------------------------------------------

def _tol_label(kw):
    lab = f"{kw['rtol']:.0e}/{kw['atol']:.0e}".replace("e-0", "e-")
    return lab + (" no-sw" if kw.get("locate_switches") is False else "")


def adaptctl_rows(names=None):
    """``[(label, method, kwargs)]`` for every method in ``METHODS`` (or those named)."""
    rows = []
    for name, tab in METHODS.items():
        adaptive = bool(getattr(tab, "adaptive", True))
        for kw in SETTINGS.get(name, FALLBACK_ADAPTIVE if adaptive else [{}]):
            label = f"{name} " + (_tol_label(kw) if "rtol" in kw else "default h")
            if names is None or name in names or label in names:
                rows.append((label, name, kw))
    return rows


# -- timing ----------------------------------------------------------------------------

def _timed(fn, repeats):
    """Run ``fn`` up to ``repeats`` times (once if the first run exceeds ``SLOW_S``)."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
        if times[-1] > SLOW_S:
            break
    return out, times


class _Counted:
    """A right-hand side that counts its calls (scipy's ``nfev`` leaves out the calls of
    BDF's and Radau's finite-difference Jacobians; this counts every call)."""

    def __init__(self, f):
        self.f, self.n = f, 0

    def __call__(self, t, x):
        self.n += 1
        return self.f(t, x)


# -- the reference ---------------------------------------------------------------------

def compiled_field(loop, p):
    """``f(t, x) -> dx`` and ``signals(t, x)`` of the generated module's unchecked entry
    point ``_eval_at`` (~1 us a call; the checked ``loop.dynamics`` builds a dict of every
    label per call, too slow for millions of reference evaluations)."""
    mod = loop.compile()
    sig = np.empty(max(int(mod.NSIG), 1))

    def f(t, x):
        return mod._eval_at(float(t), x, p, sig)

    def signals(t, x):
        mod._eval_at(float(t), np.ascontiguousarray(x), p, sig)
        return sig.copy()

    return f, signals


def vode_bdf(f, x0, grid, rtol, atol):
    """VODE (variable-coefficient BDF, order <= 5) saved on ``grid``.

    Returns
    -------
    X : ndarray, shape (N, nx)
    nfev : int
    """
    cf = _Counted(f)
    r = ode(cf).set_integrator("vode", method="bdf", order=5, rtol=rtol, atol=atol,
                               nsteps=10**9)
    r.set_initial_value(x0, grid[0])
    X = np.empty((grid.size, x0.size))
    X[0] = x0
    for k in range(1, grid.size):
        X[k] = r.integrate(grid[k])
        if not r.successful():
            raise RuntimeError(f"reference VODE BDF failed at t = {grid[k]:g}")
    return X, cf.n


def u_on_grid(signals, iu, grid, X):
    return np.array([signals(t, x)[iu] for t, x in zip(grid, X)])


def reference(loop, p, x0, rhs_py, signals, iu, eps, egrid):
    """The converged run on ``egrid``, its resolution, and the two vector fields compared."""
    t0 = time.perf_counter()
    f, _ = compiled_field(loop, p)
    X, nfev = vode_bdf(f, x0, egrid, **REF_TOL)
    ref = dict(X=X, u=u_on_grid(signals, iu, egrid, X), nfev=nfev,
               time=time.perf_counter() - t0)
    Xc, _ = vode_bdf(f, x0, egrid, **REF_CHECK_TOL)
    ref["check_theta"] = float(np.max(np.abs(Xc[:, 6:8] - X[:, 6:8])))
    ref["check_u"] = float(np.max(np.abs(u_on_grid(signals, iu, egrid, Xc) - ref["u"])))
    if eps >= 1e-3:  # an independent method (at eps = 1e-4 it needs 22 M evaluations)
        s = solve_ivp(f, (0.0, T_FINAL), x0, method="LSODA", t_eval=egrid, **REF_TOL)
        if s.success:
            ref["lsoda_theta"] = float(np.max(np.abs(s.y.T[:, 6:8] - X[:, 6:8])))
    ref["rhs_diff"] = float(max(np.max(np.abs(rhs_py(t, x) - f(t, x)))
                                for t, x in zip(egrid[::10], X[::10])))
    return ref


# -- the runs --------------------------------------------------------------------------

def run_adaptctl(loop, p, method, kw, repeats, dt_save, egrid):
    def call(**grid):
        return simulate(loop, T_FINAL, method=method, params=p, **grid, **kw)

    inner = []

    def timed():
        res = call(dt_save=dt_save)
        inner.append(res.wall_time)
        return res

    timed()  # warm-up: the same call (compilation / cache load, first-call costs)
    inner.clear()
    res, times = _timed(timed, repeats)
    if not res.ok:
        return dict(failed=f"{res.status}: {res.message}", times=times)
    st = res.stats
    out = dict(times=times, inner=inner, nfev=st.get("rhs_evaluations", st.get("nfev")),
               rejected=st.get("rejected_steps"))
    res = call(t_eval=egrid)
    if not res.ok:
        return dict(failed=f"error run: {res.status}: {res.message}", times=times)
    st = res.stats
    out.update(a=res.state("theta_hat.a"), c=res.state("theta_hat.c"), u=res.signal("u"),
               nfev_err=st.get("rhs_evaluations", st.get("nfev")))
    if getattr(METHODS[method], "adaptive", True) and "h" not in kw:
        # the same problem from other initial steps: an accuracy that holds only for one
        # step sequence is luck (a step can pass over a feature unseen, see the module
        # docstring), so the targets use the worst of these runs
        h0 = default_step(loop, p)
        out["perturbed"] = []
        for f in H0_FACTORS:
            rp = simulate(loop, T_FINAL, method=method, params=p, t_eval=egrid, h=h0 * f, **kw)
            if not rp.ok:
                out["perturbed"].append(None)
                continue
            out["perturbed"].append((rp.state("theta_hat.a"), rp.state("theta_hat.c")))
    return out


def run_scipy(rhs, x0, method, repeats, grid, egrid):
    def call(g):
        cf = _Counted(rhs)
        sol = solve_ivp(cf, (0.0, T_FINAL), x0, method=method, t_eval=g, **PEER_TOL)
        if not sol.success or sol.y.shape != (8, g.size):
            raise RuntimeError(sol.message)
        return sol, cf.n

    try:
        (sol, nfev), times = _timed(lambda: call(grid), repeats)
        sol_e, nfev_e = call(egrid)
    except RuntimeError as exc:
        return dict(failed=str(exc), times=[])
    return dict(times=times, X=sol_e.y.T, nfev=nfev, nfev_err=nfev_e)


def run_control(rhs, x0, method, repeats, horizon, grid, egrid):
    import control

    cf = _Counted(rhs)
    sys_ = control.nlsys(lambda t, x, u, params: cf(t, x), None, states=8, inputs=0,
                         outputs=8, name="khalil_ex1_unknown")

    def call(g):
        g = g[g <= horizon + 1e-12]
        cf.n = 0
        resp = control.input_output_response(sys_, timepts=g, initial_state=x0,
                                             solve_ivp_method=method,
                                             solve_ivp_kwargs=dict(PEER_TOL))
        X = np.asarray(resp.states).T
        if X.shape != (g.size, 8) or not np.all(np.isfinite(X)):
            raise RuntimeError("unexpected shape / non-finite states")
        return X, cf.n, g[-1]

    try:
        (_, nfev, t_end), times = _timed(lambda: call(grid), repeats)
        X, nfev_e, _ = call(egrid)
    except RuntimeError as exc:
        return dict(failed=str(exc), times=[])
    scale = float(T_FINAL / t_end)
    return dict(times=[t * scale for t in times], X=X, nfev=int(round(nfev * scale)),
                nfev_err=int(round(nfev_e * scale)), extrapolated=scale if scale > 1 else None)


def errors(r, ref, signals, iu, egrid):
    """Max errors against the reference over the error-grid rows the run saved."""
    if "X" in r:
        n = r["X"].shape[0]
        a, c = r["X"][:, 6], r["X"][:, 7]
        u = u_on_grid(signals, iu, egrid[:n], r["X"])
    else:
        a, c, u = r["a"], r["c"], r["u"]
        n = a.size
    out = dict(err_a=float(np.max(np.abs(a - ref["X"][:n, 6]))),
               err_c=float(np.max(np.abs(c - ref["X"][:n, 7]))),
               err_u=float(np.max(np.abs(u - ref["u"][:n]))))
    worst = max(out["err_a"], out["err_c"])
    for pa in r.get("perturbed", ()):
        if pa is None:  # a perturbed run that failed
            worst = math.inf
            continue
        worst = max(worst, float(np.max(np.abs(pa[0] - ref["X"][:, 6]))),
                    float(np.max(np.abs(pa[1] - ref["X"][:, 7]))))
    out["err_theta_worst"] = worst
    return out


# -- report ----------------------------------------------------------------------------

def _fmt_n(n):
    if n is None:
        return "-"
    return f"{n / 1e6:.2f} M" if n >= 1e6 else f"{n / 1e3:.1f} k"


def print_eps_table(eps, rows, ref, egrid):
    print(f"\neps = {eps:g}   (reference: VODE BDF rtol 1e-12/atol 1e-14, {_fmt_n(ref['nfev'])} "
          f"evaluations, {ref['time']:.1f} s; errors on {egrid.size} points, every "
          f"{egrid[1]:.0e} s to {PEAK_WINDOW:g} s)")
    check = (f"  reference resolution: vs VODE BDF 1e-11/1e-13: max|theta_hat| diff "
             f"{ref['check_theta']:.1e}, max|u| diff {ref['check_u']:.1e}")
    if "lsoda_theta" in ref:
        check += f"; vs scipy LSODA 1e-12/1e-14: max|theta_hat| diff {ref['lsoda_theta']:.1e}"
    print(check)
    print(f"  plain-Python vs compiled right-hand side along the reference: max diff "
          f"{ref['rhs_diff']:.1e}")
    hdr = (f"  {'method':<24}{'ms/run':>10}{'min ms':>9}{'runs':>5}{'in-loop ms':>11}{'RHS evals':>11}"
           f"{'|a_hat err|':>12}{'|c_hat err|':>12}{'|u err|':>10}{'worst th':>10}")
    print(hdr)
    print("  " + "-" * (len(hdr) - 2))
    notes = []
    for label, r in rows.items():
        if "failed" in r:
            print(f"  {label:<24}  FAILED: {r['failed']}")
            continue
        inner = f"{1e3 * statistics.median(r['inner']):.2f}" if "inner" in r else "-"
        star = "*" if r.get("extrapolated") else " "
        print(f"  {label:<24}{1e3 * r['median']:>9.2f}{star}{1e3 * min(r['times']):>9.2f}"
              f"{len(r['times']):>5}{inner:>11}"
              f"{_fmt_n(r['nfev']):>11}{r['err_a']:>12.1e}{r['err_c']:>12.1e}{r['err_u']:>10.1e}"
              + (f"{r['err_theta_worst']:>10.1e}" if r.get("perturbed") else f"{'-':>10}"))
        if r.get("nfev_err") is not None and r["nfev_err"] != r["nfev"]:
            notes.append(f"  note: {label}: the error run took {r['nfev_err']} evaluations, the "
                         f"timed run {r['nfev']} ({r['nfev_err'] / r['nfev'] - 1:+.2%}: its "
                         f"steps depend on the save grid)")
    if any(r.get("extrapolated") for r in rows.values()):
        notes.append(f"  * python-control RK45 (explicit) run on [0, {RK45_HORIZON:g} s]; time and "
                     "evaluations extrapolated linearly to 50 s, errors over that horizon")
    for line in notes:
        print(line)


def check_targets(results, eps_list):
    """Per row: the issue's three targets, True / False / None (not measurable here)."""
    out = {}
    labels = list(dict.fromkeys(lab for e in eps_list for lab in results[e]))
    for lab in labels:
        per = {e: results[e].get(lab) for e in eps_list}
        ok = {e: r for e, r in per.items() if r is not None and "failed" not in r}

        def err(r):  # the worst over the initial steps tried (adaptive rows)
            return r.get("err_theta_worst", max(r["err_a"], r["err_c"]))

        t1 = None
        if 1e-2 in ok and 1e-4 in ok:
            t1 = ok[1e-4]["median"] <= TARGET_RATIO * ok[1e-2]["median"]
        elif any(r is not None and "failed" in r for r in per.values()):
            t1 = False
        t2 = all(e in ok and err(ok[e]) <= TARGET_ERR for e in eps_list)
        t3 = None
        if per.get(1e-2) is not None:
            r = per[1e-2]
            t3 = ("failed" not in r and 1e3 * r["median"] <= TARGET_MS
                  and err(r) <= TARGET_ERR_FAST)
        out[lab] = {k: (None if v is None else bool(v)) for k, v in
                    dict(flat_cost=t1, accurate_every_eps=t2, fast_at_1e2=t3).items()}
    return out


def print_ratios_and_targets(results, eps_list, targets):
    base = 1e-2 if 1e-2 in eps_list else eps_list[0]
    labels = list(targets)
    print(f"\nCost against eps: t(eps) / t({base:g})")
    print(f"  {'method':<24}" + "".join(f"{f'eps={e:g}':>11}" for e in eps_list))
    for lab in labels:
        b = results[base].get(lab)
        cells = []
        for e in eps_list:
            r = results[e].get(lab)
            if b is None or r is None or "failed" in r or "failed" in b:
                cells.append(f"{'-':>11}")
            else:
                cells.append(f"{r['median'] / b['median']:>11.2f}")
        print(f"  {lab:<24}" + "".join(cells))

    def word(v):
        return "n/a" if v is None else ("PASS" if v else "FAIL")

    print("\nTargets (issue 8, item 1):")
    print(f"  T1: t(1e-4) <= {TARGET_RATIO:g} t(1e-2)\n"
          f"  T2: max|theta_hat err| <= {TARGET_ERR:g} at every eps run\n"
          f"  T3: at eps = 1e-2, <= {TARGET_MS:g} ms per warm run with max|theta_hat err| <= "
          f"{TARGET_ERR_FAST:g}\n"
          f"  (adaptive rows: the errors are the worst over the timed run's step sequence and "
          f"{len(H0_FACTORS)} others, from initial steps {H0_FACTORS[0]:g}-{H0_FACTORS[-1]:g} x "
          f"the default: column 'worst th')")
    print(f"  {'method':<24}{'T1':>6}{'T2':>6}{'T3':>6}{'all':>6}")
    for lab in labels:
        vals = list(targets[lab].values())
        allv = False if False in vals else (None if None in vals else True)
        print(f"  {lab:<24}" + "".join(f"{word(v):>6}" for v in vals) + f"{word(allv):>6}")
    winners = [lab for lab in labels if all(v is True for v in targets[lab].values())]
    print("  all three targets: " + (", ".join(winners) if winners else "no method"))


# -- main ------------------------------------------------------------------------------

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--quick", action="store_true",
                    help="1 timed run each, and no " + ", ".join(SLOW_PEERS))
    ap.add_argument("--repeats", type=int, default=5,
                    help="warm timed runs per row and eps (median; default 5)")
    ap.add_argument("--eps", type=float, nargs="+", default=list(EPS),
                    help="observer eps values (default 1e-2 1e-3 1e-4)")
    ap.add_argument("--dt-save", type=float, default=DT_SAVE,
                    help=f"save interval of the timed runs (default {DT_SAVE:g} s)")
    ap.add_argument("--methods", nargs="+", default=None,
                    help="adaptctl method names (e.g. dopri5), row labels (e.g. "
                         "'dopri5 1e-8/1e-10') or peers (" + ", ".join(PEERS) + ")")
    args = ap.parse_args(argv)
    repeats = 1 if args.quick else max(1, args.repeats)
    eps_list = sorted(set(args.eps), reverse=True)
    for e in eps_list:
        if not 1e-6 <= e <= 1.0:
            ap.error(f"--eps {e:g}: the scenario allows 1e-6 <= eps <= 1")
    if not 0 < args.dt_save <= T_FINAL / 10:
        ap.error(f"--dt-save {args.dt_save:g}: need 0 < dt_save <= {T_FINAL / 10:g}")
    wanted = set(args.methods) if args.methods else None
    ac_rows = adaptctl_rows(wanted)
    peers = [pn for pn in PEERS if (wanted is None or pn in wanted)
             and not (args.quick and pn in SLOW_PEERS)]
    if wanted:
        known = ({m for _, m, _ in ac_rows} | {lab for lab, _, _ in ac_rows} | set(PEERS))
        if wanted - known:
            ap.error(f"unknown --methods {sorted(wanted - known)}; adaptctl methods: "
                     f"{', '.join(METHODS)}; peers: {', '.join(PEERS)}")
    try:
        import control
        control_version = control.__version__
    except ImportError:
        control_version = None
        if any(pn.startswith("control") for pn in peers):
            print("python-control is not installed (pip install -e .[bench]): its rows are "
                  "skipped")
        peers = [pn for pn in peers if not pn.startswith("control")]

    setup, values = get(SCENARIO).build({}, FEEDBACK)
    loop = setup.loop
    if tuple(loop.state_names) != STATE_LAYOUT:
        raise RuntimeError(f"the loop's state layout changed: {loop.state_names}")
    iu = loop.column("u") - loop.nx
    grid = make_grid(T_FINAL, args.dt_save)
    print(f"Khalil Example 1 ({SCENARIO}, {FEEDBACK} feedback), {T_FINAL:g} s, timed on "
          f"{grid.size} save points (dt_save = {args.dt_save:g}), eps = "
          + ", ".join(f"{e:g}" for e in eps_list))
    print(f"adaptctl {adaptctl.__version__} (methods: {', '.join(METHODS)}), numpy "
          f"{np.__version__}, scipy {scipy.__version__}, control {control_version}; "
          f"os.cpu_count() = {os.cpu_count()}")
    print(f"timing: 1 warm-up, then the median of {repeats} warm run(s) (1 run when a run "
          f"takes > {SLOW_S:g} s); peers at rtol {PEER_TOL['rtol']:g}, atol "
          f"{PEER_TOL['atol']:g}" + ("; --quick: no " + ", ".join(SLOW_PEERS)
                                     if args.quick else ""))

    t_start = time.perf_counter()
    results, refs = {}, {}
    for eps in eps_list:
        p = loop.params(**{"observer.eps": eps})
        egrid = error_grid(default_step(loop, p), args.dt_save)
        rhs, _, x0 = python_closed_loop(dict(values, eps=eps), FEEDBACK)
        if not np.array_equal(x0, loop.initial_state()):
            raise RuntimeError("the initial states of the two implementations differ")
        _, signals = compiled_field(loop, p)
        ref = refs[eps] = reference(loop, p, x0, rhs, signals, iu, eps, egrid)
        rows = {}
        for label, method, kw in ac_rows:
            rows[label] = run_adaptctl(loop, p, method, kw, repeats, args.dt_save, egrid)
        for pn in peers:
            kind, m = pn.split()
            label = f"{pn} {_tol_label(PEER_TOL)}"
            if kind == "scipy":
                rows[label] = run_scipy(rhs, x0, m, repeats, grid, egrid)
            else:
                horizon = RK45_HORIZON if m == "RK45" and eps < 1e-2 else T_FINAL
                rows[label] = run_control(rhs, x0, m, repeats, horizon, grid, egrid)
        for r in rows.values():
            if "failed" not in r:
                r["median"] = statistics.median(r["times"])
                r.update(errors(r, ref, signals, iu, egrid))
        results[eps] = rows
        print_eps_table(eps, rows, ref, egrid)

    targets = check_targets(results, eps_list)
    print_ratios_and_targets(results, eps_list, targets)
    print(f"\ntotal {time.perf_counter() - t_start:.0f} s")

    out = {
        "scenario": SCENARIO, "feedback": FEEDBACK, "t_final": T_FINAL,
        "dt_save": args.dt_save, "peak_window": PEAK_WINDOW, "repeats": repeats,
        "peer_tolerances": PEER_TOL, "reference_tolerances": REF_TOL,
        "reference": {str(e): {k: v for k, v in r.items() if k not in ("X", "u")}
                      for e, r in refs.items()},
        "runs": {str(e): {lab: {k: v for k, v in r.items()
                                if k not in ("X", "a", "c", "u", "perturbed")}
                          for lab, r in rows.items()} for e, rows in results.items()},
        "targets": targets,
        "machine": {"cpu_count": os.cpu_count(), "platform": platform.platform(),
                    "python": platform.python_version()},
        "versions": {"adaptctl": adaptctl.__version__, "numpy": np.__version__,
                     "scipy": scipy.__version__, "control": control_version},
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(RESULTS, json.dumps(out, indent=2, default=str) + "\n")
    print(f"results written to {RESULTS}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
