"""Benchmark: approximation-based control, time per 50-s run against the number of weights N
(issue 11, item 6: the cost must be linear in N).

What is compared
----------------
For each family (poly, spline, rbf, mlp, fuzzy, wavelet) and N ~ 16, 100, 1000 (the
family's size closest to N), the ``farrell-polycarpou`` scenario in state feedback:

1. **adaptctl, fixed work**: RK4 at h = 1e-3 over 50 s (50 000 steps, 200 000 vector-field
   evaluations whatever the gains), summary-only recording (``record="none"``): the cost
   per evaluation, which must grow linearly in N. One warm-up call, then the median of
   ``--repeats`` timed calls.
2. **adaptctl, default**: the scenario's own integrator (dopri5 at its tolerances), with
   the trajectory recorded as ``adaptctl run`` does; its step count depends on the gains.
3. **peer**: scipy ``solve_ivp(RK45)`` on a plain-numpy transcription of the same loop (the
   approximator's checked numpy ``basis`` per evaluation), spline at N = 100 and 1000, over
   2 s and extrapolated to 50 s (marked ``~``).

The table prints ms per run, us per evaluation, the ratio t(N) / t(N_small) beside
N / N_small, and the marginal cost per weight between successive sizes: the cost is linear
in N when that does not grow (it falls where a fixed part, the plant, the observer and the
driver, or a compact-support kernel whose active set does not grow with N, dominates).

Run: ``python benchmarks/bench_approx.py [--repeats 3] [--families spline,rbf]``.
"""

import argparse
import statistics
import time

import numpy as np
from scipy.integrate import solve_ivp

from adaptctl.approx import FAMILIES
from adaptctl.models import pendulum as pm
from adaptctl.scenarios import get
from adaptctl.sim import simulate

T = 50.0
SIZES = (16, 100, 1000)  # 16: the smallest bicubic spline on 2 inputs


def _timed(fn, repeats):
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), r


def _peer(setup, t_end):
    """Plain numpy/scipy transcription of the Farrell-Polycarpou loop (state feedback)."""
    eng = setup.loop.engine
    ctrl, law = eng.component("controller"), eng.component("law")
    a = eng.component("approximator").approximator
    K, PB = np.array(ctrl.K), np.array(ctrl.PB)
    lo, hi = np.array(law.lo), np.array(law.hi)
    N = law.N
    dl = np.r_[np.full(N, law.delta_f), law.delta_g]
    gam = np.r_[np.full(N, law.gamma), law.gamma_g]
    g0 = pm.NOMINAL["G"]

    def rhs(t, z):
        x, th = z[:2], z[2:]
        Yr = np.array([np.sin(t), np.cos(t), -np.sin(t)])
        e = x - Yr[:2]
        phi = a.basis(np.clip(x, a.domain.lo_array, a.domain.hi_array))
        Fh = float(pm.F_nominal(x[None, :])[0]) + phi @ th[:N]
        u = (-K @ e + Yr[2] - Fh) / (g0 + th[N])
        s = PB @ e
        tau = 2 * gam * s * np.r_[phi, u]
        f = tau.copy()
        up, dn = (th > hi) & (tau > 0), (th < lo) & (tau < 0)
        f[up] *= 1 + (hi[up] - th[up]) / dl[up]
        f[dn] *= 1 + (th[dn] - lo[dn]) / dl[dn]
        F = float(pm.F_numpy(x[None, :])[0])
        return np.r_[x[1], F + pm.TRUE["G"] * u, f]

    z0 = np.r_[eng.component("plant").x0, law.theta0]
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0, t_end), z0, method="RK45", rtol=1e-7, atol=1e-9)
    return (time.perf_counter() - t0) * T / t_end, sol.nfev


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--families", default=",".join(FAMILIES))
    args = ap.parse_args()
    sc = get("farrell-polycarpou")
    print(f"farrell-polycarpou, state feedback, {T:g} s; RK4 h = 1e-3 (200 000 evaluations), "
          f"record='none'; default = the scenario's dopri5 with its recording")
    print(f"{'family':8s} {'N':>5s} {'rk4 ms':>9s} {'us/eval':>8s} {'t/t_small':>9s} "
          f"{'N/N_small':>9s} {'default ms':>10s} {'steps':>7s} {'design s':>8s}")
    for fam in args.families.split(","):
        rows = []
        for n in SIZES:
            t0 = time.perf_counter()
            try:
                setup, _ = sc.build({"approximator": fam, "N": n, "T": T}, "state")
            except Exception as exc:  # a family whose smallest size cannot meet lambda < k0
                print(f"{fam:8s} {n:5d}  design refused: {exc}")
                continue
            t_design = time.perf_counter() - t0
            loop = setup.loop
            red = loop.summary_reductions(T)
            t_rk4, _ = _timed(lambda: simulate(loop, T, dt_save=0.1, method="rk4", h=1e-3,
                                               record="none", reductions=red), args.repeats)
            t_def, r = _timed(lambda: sc.simulate(setup), args.repeats)
            rows.append((loop.N, t_rk4, t_def, r.stats["steps"], t_design))
        if not rows:
            continue
        N0, t0r = rows[0][0], rows[0][1]
        for N, t_rk4, t_def, steps, t_design in rows:
            print(f"{fam:8s} {N:5d} {1e3 * t_rk4:9.1f} {1e6 * t_rk4 / 2e5:8.2f} "
                  f"{t_rk4 / t0r:9.2f} {N / N0:9.1f} {1e3 * t_def:10.1f} {steps:7d} "
                  f"{t_design:8.2f}")
        if len(rows) >= 2:  # linear in N: the marginal cost per weight does not grow
            marg = [(r2[1] - r1[1]) / (r2[0] - r1[0]) for r1, r2 in zip(rows, rows[1:])]
            print(f"{'':8s} marginal cost per weight per 50-s run: "
                  + ", ".join(f"N {r1[0]}->{r2[0]}: {1e3 * m:.2f} ms"
                              for (r1, r2), m in zip(zip(rows, rows[1:]), marg)))
    for n in (100, 1000):
        setup, _ = sc.build({"approximator": "spline", "N": n, "T": T}, "state")
        t_peer, nfev = _peer(setup, 2.0)
        t_ad, _ = _timed(lambda: simulate(setup.loop, T, dt_save=0.1, method="dopri5",
                                          rtol=1e-7, atol=1e-9, record="none"), args.repeats)
        print(f"peer scipy RK45 + numpy, spline N = {setup.loop.N}: ~{t_peer:.1f} s per 50-s "
              f"run ({nfev} evaluations in 2 s, extrapolated); adaptctl dopri5 same "
              f"tolerances {1e3 * t_ad:.1f} ms: ratio {t_peer / t_ad:.0f}x")


if __name__ == "__main__":
    main()
