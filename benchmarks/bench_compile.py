"""Benchmark: what a new loop costs before its first run, and what a warm run costs.

For every scenario (and the scenario file ``examples/pendulum.toml``), at its default
settings, in fresh processes:

- **new loop**: the first run of a loop that has never been compiled, with the package's
  own compiled code (the driver, the kernels) already cached: a fresh
  ``ADAPTCTL_CACHE_DIR``. The time of ``loop.compile()`` plus the driver's load, which is
  the compile a user waits for after editing a scenario file's expression or choosing
  ``--set Ts=...``. Target (issue 23): <= 3 s for Example 1 and for the pendulum file.
- **cache load**: the same in a second process with that cache: loading only.
- **warm run**: the median of ``--repeats`` runs through ``Scenario.simulate`` in that
  process, and the time inside the compiled loop (``res.wall_time``).
- **first install** (Example 1 only, ``--install``): everything compiled, the driver and
  the kernels included (``NUMBA_CACHE_DIR`` and ``ADAPTCTL_CACHE_DIR`` fresh): once per
  installation.
- **process**: a whole warm ``adaptctl run khalil-ex1-unknown --out D`` (median of 3).
  Target: <= 0.8 s.

``--baseline PATH`` runs the same probes against another checkout's ``src`` directory
(``git worktree add /tmp/old <commit>``) in the same invocation and prints the ratios
baseline / this tree beside each number, so that before and after are measured on one
machine in one run. The probes adapt to the former engine (its ``compile()`` returned the
generated module and its driver was warmed per family).

Usage::

    python benchmarks/bench_compile.py [--repeats 15] [--install] [--baseline PATH]

Results are also written to ``benchmarks/results/compile.json`` (git-ignored).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "compile.json"

PROBE = r'''
import json, sys, time
t0 = time.perf_counter()
from adaptctl.scenarios import get
sc = get(sys.argv[1])
setup, _ = sc.build()
eng = setup.loop.engine
t1 = time.perf_counter()
comp = eng.compile()
if hasattr(eng, "plan"):  # the pipeline: one cached driver
    from adaptctl.sim.simulate import warm_up
    warm_up()
else:  # the former engine: the driver compiled with the loop, per family
    from adaptctl.sim.simulate import warm_up
    warm_up(comp, eng.nx, len(eng.param_names), setup.method)
t2 = time.perf_counter()
res = sc.simulate(setup)
t3 = time.perf_counter()
walls, ins = [], []
for _ in range(int(sys.argv[2])):
    a = time.perf_counter()
    r = sc.simulate(setup)
    walls.append(time.perf_counter() - a)
    ins.append(r.wall_time)
print(json.dumps({"import_build": t1 - t0, "compile": t2 - t1, "first_run": t3 - t2,
                  "warm": sorted(walls)[len(walls) // 2], "in_loop": sorted(ins)[len(ins) // 2],
                  "status": res.status}))
'''

SCENARIOS = ("khalil-ex1-known-c", "khalil-ex1-unknown", "khalil-ex2", "khalil-flexjoint",
             "sliding-flexjoint-nominal", "sliding-flexjoint-uncertain", "farrell-polycarpou",
             "seshagiri-khalil", str(ROOT / "examples" / "pendulum.toml"))


def _env(src: Path | None, **extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR",)}
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # as on a user's machine: bytecode written
    if src is not None:
        env["PYTHONPATH"] = str(src)
    env.update(extra)
    return env


def _probe(scenario: str, repeats: int, env: dict) -> dict:
    out = subprocess.run([sys.executable, "-c", PROBE, scenario, str(repeats)], env=env,
                         capture_output=True, text=True, cwd=tempfile.gettempdir())
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1] if out.stderr.strip() else "?"}
    return json.loads(out.stdout.strip().splitlines()[-1])


def _process(env: dict, n: int = 3) -> float:
    with tempfile.TemporaryDirectory() as d:
        cmd = [sys.executable, "-m", "adaptctl", "run", "khalil-ex1-unknown", "--out",
               str(Path(d) / "r")]
        subprocess.run(cmd, env=env, capture_output=True, check=False)  # warm the caches
        times = []
        for _ in range(n):
            a = time.perf_counter()
            subprocess.run(cmd, env=env, capture_output=True, check=False)
            times.append(time.perf_counter() - a)
    return statistics.median(times)


def measure(src: Path | None, repeats: int, install: bool) -> dict:
    """Every probe for one source tree (``None``: the installed adaptctl)."""
    with tempfile.TemporaryDirectory() as warm_dir:
        # the package's compiled code cached first (the driver, the kernels): a run
        _probe("khalil-ex1-unknown", 1, _env(src, ADAPTCTL_CACHE_DIR=warm_dir))
        rows = {}
        for sc in SCENARIOS:
            with tempfile.TemporaryDirectory() as cache:
                env = _env(src, ADAPTCTL_CACHE_DIR=cache)
                new = _probe(sc, repeats, env)
                load = _probe(sc, repeats, env)
            rows[Path(sc).name] = {"new": new, "load": load}
            print(f"  {Path(sc).name:<28} new loop {new.get('compile', float('nan')):6.2f} s"
                  f"  load {load.get('compile', float('nan')):5.3f} s"
                  f"  warm {1e3 * load.get('warm', float('nan')):8.2f} ms", flush=True)
        out = {"scenarios": rows}
        if install:
            with tempfile.TemporaryDirectory() as numba_dir, \
                    tempfile.TemporaryDirectory() as cache:
                env = _env(src, ADAPTCTL_CACHE_DIR=cache, NUMBA_CACHE_DIR=numba_dir)
                out["install"] = _probe("khalil-ex1-unknown", 1, env)
            print(f"  first install (Example 1): {out['install'].get('compile'):.1f} s",
                  flush=True)
        out["process"] = _process(_env(src, ADAPTCTL_CACHE_DIR=warm_dir))
        print(f"  warm `adaptctl run khalil-ex1-unknown --out D`: {out['process']:.2f} s",
              flush=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--install", action="store_true",
                    help="also time a first install (everything compiled; tens of seconds)")
    ap.add_argument("--baseline", type=Path, default=None,
                    help="another checkout's src directory, measured in the same run")
    args = ap.parse_args(argv)
    results = {}
    trees = [("this tree", None)] + ([("baseline", args.baseline)] if args.baseline else [])
    for label, src in trees:
        print(f"{label}{'' if src is None else f' ({src})'}:", flush=True)
        results[label] = measure(src, args.repeats, args.install)
    if args.baseline:
        print("\nbaseline / this tree (> 1: this tree is faster):")
        a, b = results["this tree"], results["baseline"]
        for name, row in a["scenarios"].items():
            old = b["scenarios"][name]
            ratios = []
            for what, key in (("new loop", ("new", "compile")), ("load", ("load", "compile")),
                              ("warm", ("load", "warm")), ("in-loop", ("load", "in_loop"))):
                x, y = row[key[0]].get(key[1]), old[key[0]].get(key[1])
                ratios.append(f"{what} {y / x:6.2f}" if x and y else f"{what}    n/a")
            print(f"  {name:<28} " + "  ".join(ratios))
        print(f"  process {b['process'] / a['process']:.2f}")
    ex1, pend = results["this tree"]["scenarios"]["khalil-ex1-unknown"], \
        results["this tree"]["scenarios"]["pendulum.toml"]
    print("\ntargets: new loop <= 3 s (Example 1 "
          f"{ex1['new'].get('compile', float('nan')):.2f} s, pendulum file "
          f"{pend['new'].get('compile', float('nan')):.2f} s); warm process <= 0.8 s "
          f"({results['this tree']['process']:.2f} s)")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
