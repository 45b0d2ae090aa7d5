"""Monitors: signals computed for recording and for the explicit state-feedback mode.

:class:`TrackingError` forms the true tracking error ``e = Y - Y_R[:n]``, i.e. ``e_i =
y^(i-1) - y_r^(i-1)`` (Khalil, Lecture 4, slide 9), from the plant's privileged output
derivatives ``Y``. The loop marks ``e`` privileged too: in output feedback only monitors and
the recorder may read it; in the explicit state-feedback mode the controller reads it
instead of the observer's ``e_hat`` (slides 9-20).

Loop declaration: reads ``Y`` and ``YR``; writes ``e`` (labels ``e.1 .. e.n``).

:class:`SlidingMargin` records the sliding paper's condition (21) as a margin.

:class:`ApproximationMonitor` records ``F - F_hat``, ``G - G_hat`` and ``||theta_f||``. With
a :class:`~adaptctl.components.NormalFormPlant` it reads the plant's ``F_true`` and
``G_true``. A general :class:`~adaptctl.components.Plant` (the dynamic extension, ``m > 0``;
Khalil, Lecture 4, slides 53-54) has no such signals: its input-output form ``y^(n) =
F(x, z) + G(x, z) u^(m)`` is then given to the monitor as kernels ``F(xz, p)``, ``G(xz, p)``
with the true parameters, evaluated at the true ``xz = [Y, z]`` (the plant's output
derivatives and the controller's integrators). Those parameters duplicate the plant's:
the monitor cannot check that they agree, and a wrong copy only corrupts the recorded
``approx_error``, never the loop.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from adaptctl._jit import kernel
from adaptctl.components._base import finite_array, kernel_ref
from adaptctl.components.approx_controller import _join  # xz = [Y, z], slide 53
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import Call, Component, Declaration, ParamGroup, Signal, check_name


@kernel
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


@kernel
def _sliding_margin(Y, zh, th):
    # (21): |theta_1(t)| - |z_2 - z_hat_2|, the true z = T(x) against the observer's
    return abs(th[0]) - abs(Y[1] - zh[1])


@dataclass(frozen=True)
class SlidingMargin(Component):
    """The sliding paper's condition (21), ``theta_1 > |z~_2|``, as a recorded margin.

    ``sliding_margin = |theta_1(t)| - |z_2(t) - z_hat_2(t)|`` with the true ``z = T(x)``
    (the plant's privileged ``Y``) and the observer's ``z_hat`` and gains ``theta_o`` (the
    injected gain is ``|theta_1|``, docs/sliding.md). Positive: the relay form of (21)
    holds and the observer can slide on ``S_o = 0``. Loop declaration: reads ``Y``,
    ``z_hat``, ``theta_o``; writes ``sliding_margin``.
    """

    name: str = "sliding_margin"

    kind = "monitor"

    def declare(self, context: Mapping) -> Declaration:
        return Declaration(
            signals=(Signal("sliding_margin"),),
            calls=(Call(_sliding_margin, ("Y", "z_hat", "theta_o"), returns="sliding_margin"),))


@kernel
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

    With ``F`` and ``G`` given (a plant that does not write ``F_true``, ``G_true``: the
    dynamic extension), the monitor writes them itself: ``xz_true = [Y, z]`` (``Y`` alone
    for ``m = 0``), ``F_true = F(xz_true, p)``, ``G_true = G(xz_true, p)``, with ``p`` the
    true parameters ``params`` (a copy of the plant's, module docstring).

    Parameters
    ----------
    F, G : numba dispatchers, optional
        ``F(xz, p) -> float``, ``G(xz, p) -> float``, ``xz`` shape (n + m,); both or none.
    params : mapping str -> float
        Their true parameters, in kernel order (parameters ``approx_monitor.<name>``).
    name : str
    """

    F: Callable | None = None
    G: Callable | None = None
    params: Mapping[str, float] = field(default_factory=dict)
    name: str = "approx_monitor"

    kind = "monitor"

    def __post_init__(self):
        if (self.F is None) != (self.G is None):
            raise ParameterError("give both F and G of the input-output form, or neither")
        if self.F is not None:
            kernel_ref(self.F)
            kernel_ref(self.G)
        if not isinstance(self.params, Mapping):
            raise ParameterError("monitor params must be a mapping name -> value")
        for k in self.params:
            check_name(k, "monitor parameter")
        object.__setattr__(self, "params", dict(self.params))
        finite_array(list(self.params.values()) or [0.0], "monitor parameters")

    @property
    def has_truth(self) -> bool:
        """Whether the monitor computes ``F_true``, ``G_true`` itself."""
        return self.F is not None

    def declare(self, context: Mapping) -> Declaration:
        signals = [Signal("am", shape=3, labels=("am.approx_error", "am.g_error",
                                                 "am.weight_norm")),
                   Signal("approx_error", source="am[0]", labels=("approx_error",)),
                   Signal("g_error", source="am[1]", labels=("g_error",)),
                   Signal("weight_norm", source="am[2]", labels=("weight_norm",))]
        calls = []
        params = ()
        if self.has_truth:
            n, m = int(context["n"]), int(context.get("m", 0))
            names = tuple(self.params) or ("unused",)
            values = tuple(self.params.values()) or (0.0,)
            params = (ParamGroup("", names, values),)
            signals += [Signal("xz_true", shape=n + m), Signal("F_true"), Signal("G_true")]
            calls += [Call(_join, ("Y", "z" if m else "empty", "out:xz_true")),
                      Call(self.F, ("xz_true", "p"), returns="F_true"),
                      Call(self.G, ("xz_true", "p"), returns="G_true")]
        calls.append(Call(_approximation_errors,
                          ("F_true", "G_true", "F_hat", "G_hat", "theta_w", "out:am")))
        return Declaration(params=params, signals=tuple(signals), calls=tuple(calls))
