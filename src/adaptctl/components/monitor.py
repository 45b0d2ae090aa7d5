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
