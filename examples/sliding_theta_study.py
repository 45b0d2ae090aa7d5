"""The sliding paper's claim that the first rho observer errors shrink as theta grows.

After (22)-(31) the paper concludes that all transformed errors are bounded and that the
first ``rho`` of them are "arbitrarily small for large theta" (``Theta`` from
``(s + theta)^(n-1)`` with ``theta_1 = 1``, eq. (23); docs/sliding.md). This study runs
the Fig. 1 set-up (``sliding-flexjoint-nominal``) over ``theta`` with the sweep engine and
reports ``max |z_i - z_hat_i|`` over ``[5, T]`` for every ``i`` (the true ``z = T(x)``
against the observer's), as a Markdown table.

    python examples/sliding_theta_study.py            # theta = 10, 20, 50, 100, 200
    python examples/sliding_theta_study.py --T 6 --theta 20,50
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from adaptctl.analysis.metrics import TrajectoryMetrics
from adaptctl.studies.sweep import sweep

N = 4  # the robot's order; rho = 2
T0 = 5.0  # the errors are measured after the reaching phase and the transient


def _compute(point, t, traj, row):
    late = t >= T0
    out = {}
    for i in range(1, N + 1):
        err = np.abs(traj[f"Y.d{i - 1}"] - traj[f"z_hat.{i}"])[late]
        out[f"max_err_z{i}"] = float(err.max()) if err.size and np.isfinite(err).all() \
            else math.nan
    return out


POST = TrajectoryMetrics(
    columns=tuple(f"max_err_z{i}" for i in range(1, N + 1)),
    record=tuple(f"Y.d{i}" for i in range(N)) + tuple(f"z_hat.{i}" for i in range(1, N + 1)),
    compute=_compute, spec={"theta_study": {"t0": T0}})


def study(thetas, T: float = 10.0) -> list[dict]:
    """One row per theta: the observer errors' maxima over ``[5, T]`` and the run's status."""
    res = sweep("sliding-flexjoint-nominal", grid={"theta": list(thetas)},
                overrides={"T": str(T)}, post=POST, progress=False)
    cols = {c: res.table.column(c).to_pylist() for c in res.table.schema.names}
    return [{"theta": cols["theta"][k], "status": cols["status"][k],
             **{f"z{i}": cols[f"max_err_z{i}"][k] for i in range(1, N + 1)}}
            for k in range(res.table.num_rows)]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--theta", default="10,20,50,100,200")
    ap.add_argument("--T", type=float, default=10.0)
    a = ap.parse_args(argv)
    rows = study([float(x) for x in a.theta.split(",")], a.T)
    print(f"| theta | max abs z~_1 | max abs z~_2 | max abs z~_3 | max abs z~_4 | status |\n"
          f"|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['theta']:g} | {r['z1']:.3g} | {r['z2']:.3g} | {r['z3']:.3g} | "
              f"{r['z4']:.3g} | {r['status']} |")


if __name__ == "__main__":
    main()
