"""Benchmark: the generated C controller, per sample, against the compiled simulator.

For every scenario in the code generator's scope, at its defaults with ``Ts = 1e-3``:

- **C step**: ns per ``PREFIX_step`` call, double and float, compiled with ``cc -O2`` and
  timed in C (``clock_gettime``) over the measurements of a simulated run, replayed
  ``--repeats`` times (median of 5 timings). Target: Example 1 at <= 200 ns on x86-64.
- **simulator sample**: ns per sampling instant of the same controller inside adaptctl's
  compiled loop: the glue's ``UPDATE`` mode (every continuous call at ``t_k``, then the
  sample calls), called in a compiled loop. It includes the plant side's signals, which the
  board does not compute; it is the peer the C code replaces.
- **ratio**: simulator / C.
- **Cortex-M4 size**: ``.text``, ``.data``, ``.bss`` of the float build from
  ``arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -Os``
  (``arm-none-eabi-size``; code and constants count as text). Target: <= 4 KiB for
  Example 1. Skipped when the cross-compiler is missing.

Usage::

    python benchmarks/bench_codegen.py [--repeats 20]

Results are also written to ``benchmarks/results/codegen.json`` (git-ignored).
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
RESULTS = ROOT / "benchmarks" / "results" / "codegen.json"

SCENARIOS = ("khalil-ex1-unknown", "khalil-ex1-known-c", "khalil-ex2", "khalil-flexjoint",
             "examples/pendulum.toml", "sliding-flexjoint-nominal")
M4 = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-Os")

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "ctrl.h"

int main(int argc, char **argv)
{
    int n = 0, cap = 1 << 20, reps = atoi(argv[1]);
    double *t = malloc(cap * sizeof *t), *y = malloc(cap * sizeof *y), sink = 0.0;
    while (n < cap && scanf("%lf %lf", &t[n], &y[n]) == 2) n++;
    for (int trial = 0; trial < 5; trial++) {
        struct timespec a, b;
        clock_gettime(CLOCK_MONOTONIC, &a);
        for (int r = 0; r < reps; r++) {
            ctrl_state s;
            ctrl_init(&s, &ctrl_default_params);
            for (int k = 0; k < n; k++) sink += ctrl_step(&s, &ctrl_default_params, t[k], y[k]);
        }
        clock_gettime(CLOCK_MONOTONIC, &b);
        double ns = ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / ((double)n * reps);
        printf("%.3f\n", ns);
    }
    fprintf(stderr, "%g\n", sink);
    return 0;
}
"""


def _sim_ns(setup, n=200_000) -> float:
    eng = setup.loop.engine
    cl = eng.compile()
    p = setup.params if setup.params is not None else eng.param_vector()
    x = np.asarray(eng.plan.x0, dtype=float).copy()
    dx = np.zeros_like(x)
    sig = np.zeros(max(eng.plan.nsig, 1))
    g = np.zeros(eng.plan.nsw + 1)
    glue_loop(cl.glue, 10, 1e-3, x, p, dx, sig, g)
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        glue_loop(cl.glue, n, 1e-3, x, p, dx, sig, g)
        times.append((time.perf_counter() - t0) / n * 1e9)
    return statistics.median(times)


def _make_glue_loop():
    from adaptctl.sim._driver import UPDATE, _glue

    @njit
    def loop(glue, n, Ts, x, p, dx, sig, g):
        t = 0.0
        for _ in range(n):
            _glue(glue, UPDATE, t, x, p, dx, sig, g)
            t += Ts
        return x[0]

    return loop


glue_loop = None


def _c_ns(folder: Path, inp: str, reps: int) -> float:
    (folder / "bench.c").write_text(HARNESS)
    exe = folder / "bench"
    subprocess.run(["cc", "-std=c99", "-O2", "-o", str(exe), str(folder / "bench.c"),
                    str(folder / "ctrl.c"), "-lm"], check=True, capture_output=True)
    out = subprocess.run([str(exe), str(reps)], input=inp, capture_output=True, text=True,
                         check=True).stdout.split()
    return statistics.median(float(v) for v in out)


def _m4(folder: Path):
    if shutil.which("arm-none-eabi-gcc") is None:
        return None
    obj = folder / "ctrl_m4.o"
    subprocess.run(["arm-none-eabi-gcc", "-std=c99", *M4, "-c", "-o", str(obj),
                    str(folder / "ctrl.c")], check=True, capture_output=True)
    cols = subprocess.run(["arm-none-eabi-size", str(obj)], capture_output=True, text=True,
                          check=True).stdout.splitlines()[1].split()
    return {"text": int(cols[0]), "data": int(cols[1]), "bss": int(cols[2])}


def main() -> int:
    global glue_loop
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    from adaptctl import codegen
    from adaptctl.sim import simulate

    glue_loop = _make_glue_loop()
    rows = []
    print(f"{'scenario':24s} {'real':6s} {'C ns/step':>10s} {'sim ns/sample':>14s} "
          f"{'sim/C':>7s}  Cortex-M4 float .text/.data/.bss")
    for name in SCENARIOS:
        target = str(ROOT / name) if name.endswith(".toml") else name
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            gd = codegen.generate(target, tmp / "double", {"Ts": "1e-3"})
            gf = codegen.generate(target, tmp / "float", {"Ts": "1e-3"}, real="float")
            setup = gd.setup
            meas = gd.source.partition.measurement
            T = min(setup.t_final, 20.0)
            res = simulate(setup.loop.engine, T, options=setup.options, dt_save=1e-3,
                           params=setup.params, record=(meas,))
            inp = "".join(f"{float(t)!r} {float(y)!r}\n"
                          for t, y in zip(res.t, res.signal(meas)))
            sim = _sim_ns(setup)
            size = _m4(tmp / "float")
            for real, folder in (("double", tmp / "double"), ("float", tmp / "float")):
                c = _c_ns(folder, inp, args.repeats)
                row = {"scenario": name, "real": real, "c_ns_per_step": c,
                       "sim_ns_per_sample": sim, "ratio": sim / c, "m4_float_size": size}
                rows.append(row)
                sz = (f"{size['text']}/{size['data']}/{size['bss']} B" if size and real ==
                      "float" else "" if size else "(no arm-none-eabi-gcc)")
                print(f"{name:24s} {real:6s} {c:10.1f} {sim:14.1f} {sim / c:7.2f}  {sz}")
    ex1 = [r for r in rows if r["scenario"] == "khalil-ex1-unknown"]
    ok_ns = all(r["c_ns_per_step"] <= 200 for r in ex1)
    size = ex1[0]["m4_float_size"]
    print(f"targets: Example 1 <= 200 ns/step: {'met' if ok_ns else 'NOT met'}; "
          + (f"Cortex-M4 float .text {size['text']} B <= 4096: "
             f"{'met' if size['text'] <= 4096 else 'NOT met'}" if size else
             "Cortex-M4: not measured (no cross-compiler)"))
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
