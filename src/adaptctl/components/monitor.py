"""Monitors: signals computed for recording and for the explicit state-feedback mode.

:class:`TrackingError` forms the true tracking error ``e = Y - Y_R[:n]``, i.e. ``e_i =
y^(i-1) - y_r^(i-1)`` (Khalil, Lecture 4, slide 9), from the plant's privileged output
derivatives ``Y``. The loop marks ``e`` privileged too: in output feedback only monitors and
the recorder may read it; in the explicit state-feedback mode the controller reads it
instead of the observer's ``e_hat`` (slides 9-20).

Loop declaration: reads ``Y`` and ``YR``; writes ``e`` (labels ``e.1 .. e.n``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from adaptctl._jit import inline_kernel
from adaptctl.sim.contract import Call, Component, Declaration, Signal


@inline_kernel  # small: a call would cost more than its body
def _difference(Y, YR, e):
    for i in range(e.size):
        e[i] = Y[i] - YR[i]


@dataclass(frozen=True)
class TrackingError(Component):
    """``e = (y, ..., y^(n-1)) - (y_r, ..., y_r^(n-1))`` from the plant's true derivatives.

    Parameters
    ----------
    n : int
        Number of entries (the model order).
    name : str
    """

    n: int
    name: str = "tracking_error"

    kind = "monitor"

    def declare(self, context: Mapping) -> Declaration:
        return Declaration(
            signals=(Signal("e", shape=self.n, labels=tuple(f"e.{i + 1}" for i in range(self.n))),),
            calls=(Call(_difference, ("Y", "YR", "out:e")),))


@inline_kernel
def _approximation_errors(F, G, Fh, Gh, th, out):
    out[0] = F - Fh
    out[1] = G - Gh
    acc = 0.0
    for i in range(th.size - 1):
        acc += th[i] * th[i]
    out[2] = acc ** 0.5


@dataclass(frozen=True)
class ApproximationMonitor(Component):
    """What approximation-based control is judged by, along the trajectory.

    - ``approx_error = F(x) - F_hat``: the plant's true ``F`` at the true state minus the
      controller's estimate as used (at ``x_hat``, so in output feedback it also holds
      the observer's error).
    - ``g_error = G(x) - G_hat``.
    - ``weight_norm = ||theta_f||``: the F weights only.

    Reads the plant's privileged ``F_true`` and ``G_true``, the controller's ``F_hat`` and
    ``G_hat``, and the law's ``theta_w``. As a monitor it runs only where the trajectory
    is recorded, so the ``O(N)`` norm costs nothing per step.
    """

    name: str = "approx_monitor"

    kind = "monitor"

    def declare(self, context: Mapping) -> Declaration:
        return Declaration(
            signals=(Signal("am", shape=3, labels=("am.approx_error", "am.g_error",
                                                   "am.weight_norm")),
                     Signal("approx_error", source="am[0]", labels=("approx_error",)),
                     Signal("g_error", source="am[1]", labels=("g_error",)),
                     Signal("weight_norm", source="am[2]", labels=("weight_norm",))),
            calls=(Call(_approximation_errors,
                        ("F_true", "G_true", "F_hat", "G_hat", "theta_w", "out:am")),))
