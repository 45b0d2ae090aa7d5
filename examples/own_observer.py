"""Your own observer in one small module: a high-gain observer whose estimates are clipped.

Khalil (Lecture 4, slides 15-16 and 21) protects the plant from the observer's peaking by
saturating the control; a complementary, common practice is to saturate the *estimates*
themselves outside the compact set where the trajectories live. This module adds that
observer to adaptctl without touching the package: it declares its states, parameters and
signals (``adaptctl.sim.contract``), brings two kernels, and the closed loop wires it by
the signal names ``y``, ``yr`` (read) and ``e_hat`` (written).

Run: ``python examples/own_observer.py`` (writes ``results/own_observer.png`` below the current
directory and prints max |u| during the peaking with and without clipping).
"""

from collections.abc import Mapping
from dataclasses import dataclass

from pathlib import Path

import numpy as np
from numba import njit

from adaptctl.components import TrackingError
from adaptctl.scenarios import get
from adaptctl.sim import Call, ClosedLoop, Component, Declaration, ParamGroup, Signal, simulate


@njit(cache=True)
def clipped_hgo_rhs(x, y, yr, p, dx):
    # p = [eps, alpha_1, ..., alpha_n, M_1, ..., M_n]; slide 21's observer on e = y - y_r
    n = x.size
    innov = (y - yr) - x[0]
    scale = 1.0
    for i in range(n):
        scale *= p[0]
        dx[i] = (x[i + 1] if i < n - 1 else 0.0) + p[1 + i] / scale * innov


@njit(cache=True)
def clip_estimates(x, p, e_hat):
    n = x.size
    for i in range(n):
        m = p[1 + n + i]
        e_hat[i] = max(-m, min(m, x[i]))


@dataclass(frozen=True)
class ClippedHighGainObserver(Component):
    """High-gain observer (slide 21) whose output ``e_hat`` is clipped to ``|e_hat_i| <= M_i``."""

    alpha: tuple[float, ...]
    eps: float
    M: tuple[float, ...]
    name: str = "observer"

    kind = "observer"  # so the loop refuses it reading anything but measurements

    def declare(self, context: Mapping) -> Declaration:
        n = len(self.alpha)
        names = (("eps",) + tuple(f"alpha_{i + 1}" for i in range(n))
                 + tuple(f"M_{i + 1}" for i in range(n)))
        return Declaration(
            states=tuple(f"xhat.{i + 1}" for i in range(n)), x0=(0.0,) * n,
            params=(ParamGroup("", names, (self.eps,) + tuple(self.alpha) + tuple(self.M)),),
            signals=(Signal("e_hat", shape=n, labels=tuple(f"e_hat.{i + 1}" for i in range(n))),),
            calls=(Call(clipped_hgo_rhs, ("x", "y", "yr", "p", "dx")),
                   Call(clip_estimates, ("x", "p", "out:e_hat"))))

    def fastest_rate(self, block) -> float:  # the default RK4 step follows eps
        n = len(self.alpha)
        return float(np.max(np.abs(np.roots((1.0,) + tuple(block[1:1 + n]))))) / float(block[0])


def loops(M=(2.0, 6.0)):
    """Example 1 (a, c unknown) with the package's observer, and with the clipped one."""
    setup, _ = get("khalil-ex1-unknown").build({})
    k = setup.loop
    obs = ClippedHighGainObserver(k.observer.alpha, k.observer.eps, M)
    clipped = ClosedLoop((k.plant, k.reference, obs, k.controller, k.adaptation, TrackingError(2)),
                         context={"n": 2, "m": 0})
    return setup.loop, clipped


if __name__ == "__main__":
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plain, clipped = loops()
    print("loop parameters of the new observer:",
          [n for n in clipped.param_names if n.startswith("observer.")])
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5), constrained_layout=True)
    for loop, label in ((plain, "high-gain observer"), (clipped, "clipped estimates")):
        res = simulate(loop, 20.0, dt_save=1e-3, method="dopri5")
        early = res.t <= 0.3
        print(f"{label}: {res.message}; max |u| on [0, 0.3] s = "
              f"{np.max(np.abs(res.signal('u')[early])):.3g}, max |e_hat_2| = "
              f"{np.max(np.abs(res.signal('e_hat.2')[early])):.3g}, c_hat(20) = "
              f"{res.estimates['c'][-1]:.4f}")
        ax[0].plot(res.t[early], res.signal("u")[early], label=label)
        ax[1].plot(res.t, res.estimates["c"], label=label)
    ax[0].set(title="u during the peaking (slide 35 (a))", xlabel="t [s]")
    ax[1].set(title="estimate of c", xlabel="t [s]")
    ax[0].legend()
    out = Path("results")
    out.mkdir(exist_ok=True)
    fig.savefig(out / "own_observer.png", dpi=100)
    print(f"wrote {out / 'own_observer.png'}")
