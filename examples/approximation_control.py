"""Approximation-based robust adaptive output feedback on your own plant (Khalil, Lecture 4,
slides 53-61, Seshagiri and Khalil 2000; docs/approximation-control.md).

The plant is a Van der Pol oscillator driven through an input gain that depends on the
state. The designer treats both functions as unknown:

    x1' = x2,   x2' = F(x) + G(x) u,   F(x) = -x1 + 0.5 (1 - x1^2) x2,   G(x) = 2 + 0.5 cos x1

The designer knows only the linear part ``-x1`` (the prior) and that ``1 <= G <= 3``. The
script designs the controller for a tensor-product cubic B-spline of 49 weights and
an ultimate bound b = 0.5 on ||e||. It then simulates state feedback and output feedback
(with the advised eps) for y_r = 0.5 sin t, and prints the designed and the measured numbers.

Run: ``python examples/approximation_control.py [--family spline] [--N 49] [--plot]``
(``--plot`` writes ``results/approximation_control.png``).
"""

import argparse
import math

from pathlib import Path

import numpy as np
from numba import njit

from adaptctl.components import SinusoidReference
from adaptctl.components.normal_form_plant import NormalFormPlant
from adaptctl.design import advised_eps, gain_for_polynomial, seshagiri_khalil_design
from adaptctl.loops.approximation import ApproximationLoop
from adaptctl.sim import simulate


@njit(cache=True)
def vdp_F(x, p):  # p = [mu_vdp, g0, g1]
    return -x[0] + p[0] * (1.0 - x[0] * x[0]) * x[1]


@njit(cache=True)
def vdp_G(x, p):
    return p[1] + p[2] * math.cos(x[0])


TRUE = {"mu_vdp": 0.5, "g0": 2.0, "g1": 0.5}


def F_numpy(X):
    return -X[:, 0] + 0.5 * (1 - X[:, 0] ** 2) * X[:, 1]


def G_numpy(X):
    return 2.0 + 0.5 * np.cos(X[:, 0])


def design(family: str, N: int):
    K = gain_for_polynomial([4.0, 4.0])  # A - BK: (s + 2)^2
    return seshagiri_khalil_design(
        F_numpy, G_numpy, family=family, N=N, K=K, yr_bounds=[[-0.5, 0.5], [-0.5, 0.5]],
        e0_box=[(-0.2, 0.2), (-0.2, 0.2)], g_range=(1.0, 3.0), b=0.5,
        F_prior=lambda X: -X[:, 0], g_initial=2.0, g_share=0.5)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--family", default="spline")
    ap.add_argument("--N", type=int, default=49)
    ap.add_argument("--plot", action="store_true")
    args = ap.parse_args()
    d = design(args.family, args.N)
    s = d.setup
    eps = min(1e-3, advised_eps(d)["eps_advised"])
    print(f"{args.family}, N = {s.N}: lambda = {s.lam:.3g} (lambda_f {s.lam_f:.3g}, lambda_g "
          f"{s.lam_g:.3g}), k0 = {s.k0:.3g}, r = {s.r:.3g}; gamma = {d.gamma:.3g}, "
          f"gamma_g = {d.gamma_g:.3g}, mu = {d.mu:.3g}; designed bound b = {d.b}; eps = {eps:.2g}")
    plant = NormalFormPlant(vdp_F, vdp_G, TRUE, x0=(0.1, 0.4))  # e(0) = (0.1, -0.1)
    ref = SinusoidReference(amplitude=0.5)
    runs = {}
    for fb in ("state", "output"):
        loop = ApproximationLoop.seshagiri_khalil(d, plant, ref, eps=eps, feedback=fb)
        res = simulate(loop, 30.0, dt_save=0.01, method="dopri5", rtol=1e-9, atol=1e-11,
                       record=loop.record_columns)
        e = np.hypot(res.signal("e.1"), res.signal("e.2"))
        last = res.t >= 20.0
        print(f"  {fb} feedback: {res.message}; max ||e|| over the last 10 s = "
              f"{e[last].max():.3g} (bound {d.b}); max |F - F_hat| there = "
              f"{np.abs(res.signal('approx_error')[last]).max():.3g}; ||theta_f||(30) = "
              f"{res.signal('weight_norm')[-1]:.3g}; {1e3 * res.wall_time:.0f} ms")
        runs[fb] = res
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(1, 2, figsize=(10, 3.5), constrained_layout=True)
        for fb, res in runs.items():
            ax[0].semilogy(res.t, np.hypot(res.signal("e.1"), res.signal("e.2")) + 1e-16,
                           label=f"{fb} feedback")
            ax[1].plot(res.t, res.signal("approx_error"), label=f"{fb} feedback")
        ax[0].axhline(d.b, color="k", ls="--", label="designed bound b")
        ax[0].set(title="||e||", xlabel="t [s]")
        ax[1].set(title="F(x) - F_hat", xlabel="t [s]")
        ax[0].legend()
        ax[1].legend()
        out = Path("results")
        out.mkdir(exist_ok=True)
        fig.savefig(out / "approximation_control.png", dpi=110)
        print(f"wrote {out / 'approximation_control.png'}")


if __name__ == "__main__":
    main()
