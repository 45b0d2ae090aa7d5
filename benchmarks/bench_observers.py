"""Benchmark: the warm run time of each observer of the family, at eps = 1e-2 and 1e-4.

For Example 1 (``khalil-ex1-unknown``, 50 s, eps = 1e-2 and 1e-4) and the flexible joint
(``khalil-flexjoint``, 20 s, eps = 1e-2 and 1e-3), each observer (``--set observer=NAME``) at its scenario's integrator: the median over
``--repeats`` warm runs of the time inside the compiled loop (``res.wall_time``), its steps,
and two ratios measured in the same run: eps = 1e-4 against eps = 1e-2 (the cost should be
flat in eps, as the stiff-aware integrator made it for the standard observer), and the
observer against the standard one at the same eps.

Usage::

    python benchmarks/bench_observers.py [--repeats 5]

Results are also written to ``benchmarks/results/observers.json`` (git-ignored).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
RESULTS = ROOT / "benchmarks" / "results" / "observers.json"

#: (scenario, horizon, the two eps): the flexible joint at 1e-4 is left out, since its
#: alpha_4 / eps^4 = 1e16 reaches double precision's round-off floor (minutes a run)
CASES = (("khalil-ex1-unknown", "50", (1e-2, 1e-4)), ("khalil-flexjoint", "20", (1e-2, 1e-3)))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    from adaptctl.components.observer_family import OBSERVERS
    from adaptctl.scenarios import get

    rows = []
    print(f"{'scenario':20s} {'observer':24s} {'eps':>7s} {'run ms':>9s} {'steps':>8s} "
          f"{'small/big':>9s} {'/standard':>9s}")
    for name, T, EPS in CASES:
        sc = get(name)
        std = {}
        for obs in OBSERVERS:
            times = {}
            for eps in EPS:
                setup, _ = sc.build({"T": T, "eps": str(eps), "observer": obs})
                res = sc.simulate(setup)  # compiles or loads the loop
                walls = []
                for _ in range(args.repeats):
                    res = sc.simulate(setup)
                    walls.append(res.wall_time)
                ms = 1e3 * statistics.median(walls)
                times[eps] = ms
                if obs == "standard":
                    std[eps] = ms
                rows.append({"scenario": name, "observer": obs, "eps": eps, "run_ms": ms,
                             "steps": int(res.stats.get("steps", 0)),
                             "status": res.status})
                flat = f"{times[EPS[1]] / times[EPS[0]]:9.2f}" if eps == EPS[1] else " " * 9
                print(f"{name:20s} {obs:24s} {eps:7.0e} {ms:9.1f} "
                      f"{rows[-1]['steps'] or 0:8d} {flat} {ms / std[eps]:9.2f}"
                      + ("" if res.status == "ok" else f"  ({res.status})"))
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
