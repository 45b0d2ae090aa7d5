"""The approximation-based adaptive loop: Farrell-Polycarpou and Seshagiri-Khalil
(Khalil, *High-Gain Observers in Nonlinear Feedback Control*, Lecture 4, slides 48-61;
docs/approximation-control.md)::

    plant --y--> noise --y_meas--> HGO (e_hat) --> controller: e_s = sat(e_hat), x_hat --+
      ^                                               |                                 |
      |                            approximator phi_f(x_hat) <-------------------------+
      +---------------- u <-- controller (F_hat = theta_f' phi_f, G_hat, v_1) <-- law theta_w

The plant is a :class:`~adaptctl.components.NormalFormPlant` (``m = 0``). It writes the
true ``F``, ``G`` and ``Y = x``, all privileged. With the dynamic extension (``m > 0``,
slides 53-54: ``y^(n) = F(x, z) + G(x, z) u^(m)``, the controller's ``m`` integrators
``z``, its output ``v = u^(m)``, the approximator on ``xz_hat = [x_hat, z]``) the plant is a
general :class:`~adaptctl.components.Plant` with ``output_derivatives``, and the monitor is
given the true ``F``, ``G`` of the input-output form (an
:class:`~adaptctl.components.monitor.ApproximationMonitor` with ``F``, ``G``,
``params``). The observer is Khalil's high-gain observer (slide 61), and the controller
reads its ``e_hat``. In the explicit state-feedback mode the controller reads the true
error ``e`` instead (Farrell-Polycarpou's setting, and the reference the output-feedback
runs recover as eps -> 0). The monitor records
``approx_error``, ``g_error`` and ``weight_norm``.

State layout::

    [ plant x | reference | observer e_hat (n) | z.1 .. z.m | weights w.1 .. w.N | theta_hat.g ]

Recording: every state and the loop's ``RECORD`` list, unless the run asks for fewer. The
scenarios record ``RECORD`` and ``theta_hat.g`` only, since a thousand weight columns help
nobody and ``weight_norm`` summarizes them. ``record="none"`` with
:meth:`summary_reductions` keeps memory independent of N and of the horizon.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from adaptctl.components.approx_controller import ApproximationController
from adaptctl.components.approx_law import ApproximationLaw
from adaptctl.components.approximator import ApproximatorComponent
from adaptctl.components.monitor import ApproximationMonitor, TrackingError
from adaptctl.components.noise import MeasurementNoise
from adaptctl.components.normal_form_plant import NormalFormPlant
from adaptctl.components.observer import HighGainObserver
from adaptctl.components.plant import Plant
from adaptctl.errors import ParameterError
from adaptctl.loops import roles
from adaptctl.loops._pickle import AssemblyPickle
from adaptctl.loops.khalil import observer_role
from adaptctl.sim.closed_loop import ClosedLoop
from adaptctl.sim.recording import SETTLING_BAND, Reduction, tracking_reductions


@dataclass(frozen=True)
class ApproximationLoop(AssemblyPickle):
    """The approximation-based adaptive loop (module docstring).

    Parameters
    ----------
    plant : NormalFormPlant or Plant
        A :class:`Plant` (needed for ``m > 0``) must have ``output_derivatives`` and comes
        with a ``monitor`` that knows the true ``F`` and ``G``.
    reference : a reference component giving ``YR`` up to ``y_r^(n)``
    observer : Component
        Any component filling Khalil's observer role (``e_hat`` of n entries from
        ``y_meas``; :func:`adaptctl.loops.khalil.observer_role`), e.g. a
        :class:`HighGainObserver`. Runs in both modes; the controller reads it in output
        feedback only.
    approximator : ApproximatorComponent
        On ``x_hat`` (input dimension n), or on ``xz_hat`` (n + m) when ``m > 0``.
    controller : ApproximationController
        Its ``m`` is the loop's.
    law : ApproximationLaw
        With ``N`` equal to the approximator's size.
    feedback : {"output", "state"}
    noise : MeasurementNoise, optional
    monitor : ApproximationMonitor, optional
        Default: one reading the plant's ``F_true``, ``G_true`` (NormalFormPlant only).
    """

    plant: NormalFormPlant | Plant
    reference: object
    observer: object
    approximator: ApproximatorComponent
    controller: ApproximationController
    law: ApproximationLaw
    feedback: Literal["output", "state"] = "output"
    noise: MeasurementNoise | None = None
    monitor: ApproximationMonitor | None = None
    #: sampling period (0: continuous time; > 0: the observer, approximator, controller and
    #: law made fully discrete by forward Euler at the samples, adaptctl.sim.euler)
    Ts: float = 0.0
    _eng: ClosedLoop = field(init=False, repr=False, compare=False, default=None)

    RECORD = ("y", "y_meas", "yr", "u", "F_hat", "G_hat", "v1", "ePB", "approx_error",
              "g_error", "weight_norm", "F_true")

    def __post_init__(self):
        for what, obj, cls in (("plant", self.plant, (NormalFormPlant, Plant)),
                               ("approximator", self.approximator, ApproximatorComponent),
                               ("controller", self.controller, ApproximationController),
                               ("law", self.law, ApproximationLaw)):
            if not isinstance(obj, cls):
                names = " or ".join(c.__name__ for c in (cls if isinstance(cls, tuple)
                                                         else (cls,)))
                raise ParameterError(f"{what} must be a {names}, got {type(obj).__name__}")
        monitor = self.monitor if self.monitor is not None else ApproximationMonitor()
        if not isinstance(monitor, ApproximationMonitor):
            raise ParameterError(f"monitor must be an ApproximationMonitor, got "
                                 f"{type(monitor).__name__}")
        m = self.controller.m
        if isinstance(self.plant, NormalFormPlant):
            n = self.plant.n
            if m > 0:
                raise ParameterError(
                    f"the controller has m = {m} input integrators, but a NormalFormPlant "
                    "is x_n' = F(x) + G(x) u (m = 0)",
                    hint="give a Plant with output_derivatives and an ApproximationMonitor "
                         "with the input-output form's F, G (docs/approximation-control.md)")
            if monitor.has_truth:
                raise ParameterError("a NormalFormPlant writes F_true, G_true itself: give "
                                     "the monitor no F, G")
        else:
            n = self.controller.n
            if self.plant.output_derivatives is None:
                raise ParameterError("the approximation loop needs the plant's "
                                     "output_derivatives (y, ..., y^(n-1)) for e and the "
                                     "monitor", hint="give Plant(..., output_derivatives=...)")
            if not monitor.has_truth:
                raise ParameterError(
                    "with a general Plant the monitor needs the input-output form's true F "
                    "and G", hint="pass monitor=ApproximationMonitor(F=..., G=..., "
                                  "params=...)")
        if self.feedback not in ("output", "state"):
            raise ParameterError(f"feedback must be 'output' or 'state', got {self.feedback!r}")
        if self.controller.n != n:
            raise ParameterError(f"the plant has order {n}; the controller has "
                                 f"{self.controller.n}")
        dim = self.approximator.approximator.dim
        if dim != n + m:
            what = "the n states x_hat" if m == 0 else "[x_hat, z] (n + m entries)"
            raise ParameterError(f"the approximator takes {dim} inputs; F depends on {what}, "
                                 f"n + m = {n + m}")
        if self.approximator.input != self.controller.input_signal:
            raise ParameterError(f"the approximator reads {self.approximator.input!r}; with "
                                 f"m = {m} it must read {self.controller.input_signal!r}")
        if self.law.N != self.approximator.size:
            raise ParameterError(f"the law has {self.law.N} F weights, the approximator "
                                 f"{self.approximator.size}")
        if getattr(self.reference, "max_derivative", -1) < n:
            raise ParameterError(f"the controller needs y_r^({n}) from the reference")
        if self.noise is not None and not isinstance(self.noise, MeasurementNoise):
            raise ParameterError(f"noise must be a MeasurementNoise, got {type(self.noise).__name__}")
        from dataclasses import replace

        noise = self.noise if self.noise is not None else MeasurementNoise()
        # the observer slot by its role (loops/roles.py), as in Khalil's loop
        observer = roles.measuring(self.observer, "y_meas")
        roles.check(observer, observer_role(n), {"n": n, "m": m}, "ApproximationLoop")
        comps = (self.plant, self.reference, noise, observer, self.approximator,
                 self.controller, self.law, TrackingError(n), monitor)
        from adaptctl.components.sampled import Sampler, check_period

        Ts = check_period(self.Ts)
        object.__setattr__(self, "Ts", Ts)
        context, period = {"n": n, "m": m}, None
        if Ts > 0:
            from adaptctl.sim.euler import euler_sampled

            sampler = Sampler(Ts)
            side = (observer.name, self.approximator.name, self.controller.name, self.law.name)
            comps = euler_sampled(comps, side, context) + (sampler,)
            period = sampler.period
        eng = ClosedLoop(comps, feedback=self.feedback, context=context,
                         record=self._record, period=period)
        object.__setattr__(self, "_eng", eng)

    @property
    def _record(self) -> tuple[str, ...]:
        # v = u^(m) is a trajectory.csv column when z states exist (adaptctl.io)
        return self.RECORD + (("v",) if self.controller.m else ())

    @classmethod
    def seshagiri_khalil(cls, design, plant: NormalFormPlant | Plant, reference, *,
                         eps: float, alpha=None, feedback: str = "output",
                         noise: MeasurementNoise | None = None,
                         monitor: ApproximationMonitor | None = None,
                         z0=(), law_options: dict | None = None) -> ApproximationLoop:
        """The loop of a :func:`~adaptctl.design.seshagiri_khalil_design` (slides 53-61).

        Parameters
        ----------
        design : SKDesign
            With ``z_box`` (``design.m > 0``) the loop has the dynamic extension.
        plant : NormalFormPlant or Plant
            Of the design's order n (a Plant, with ``monitor``, when ``m > 0``).
        reference : reference component (``y_r`` up to ``y_r^(n)``)
        eps : float
            The high-gain observer's epsilon.
        alpha : sequence of float, shape (n,), optional
            Observer polynomial (default ``(s + 1)^n``).
        feedback : {"output", "state"}
        noise : MeasurementNoise, optional
        monitor : ApproximationMonitor, optional
            With the true F, G of the input-output form (needed with a Plant).
        z0 : tuple of float, shape (m,)
            The integrators' initial state (default 0).
        law_options : dict, optional
            The robust modification of the law: ``robust``, ``sigma``, ``nu``, ``s0`` of
            :class:`~adaptctl.components.approx_law.ApproximationLaw` (default: the
            projection alone, as slide 57; the design's certificate is for that law).
        """
        from math import comb

        s = design.setup
        n = len(design.K)
        alpha = tuple(alpha) if alpha is not None else tuple(float(comb(n, i))
                                                             for i in range(1, n + 1))
        law = ApproximationLaw(tuple(s.theta_prior) + (s.g_initial,),
                               tuple(s.theta_lo) + (s.g_lo,), tuple(s.theta_hi) + (s.g_hi,),
                               gamma=design.gamma, gamma_g=design.gamma_g,
                               delta_f=s.delta_f, delta_g=s.delta_g,
                               **(law_options or {}))
        ctrl = ApproximationController(tuple(design.K), tuple(design.PB), lam=s.lam, k0=s.k0,
                                       mu=design.mu, robust=True, e_sat=tuple(design.e_sat),
                                       m=design.m, z0=tuple(z0))
        return cls(plant, reference, HighGainObserver(alpha, eps),
                   ApproximatorComponent(s.approximator, input=ctrl.input_signal), ctrl, law,
                   feedback=feedback, noise=noise, monitor=monitor)

    @property
    def engine(self) -> ClosedLoop:
        return self._eng

    @property
    def N(self) -> int:
        return self.law.N

    def sampled(self, Ts: float, discrete_law: bool = True) -> ApproximationLoop:
        """The same loop with its controller side made fully discrete by forward Euler at
        period ``Ts`` (:mod:`adaptctl.sim.euler`); always fully discrete."""
        from dataclasses import replace

        return replace(self, Ts=Ts)

    @property
    def record_columns(self) -> tuple[str, ...]:
        """What the scenarios record: the RECORD signals, the states but the F weights."""
        n = self.controller.n
        keep = tuple(s for s in self._eng.state_names if not s.startswith("w."))
        return keep + self._record + tuple(f"e.{i + 1}" for i in range(n))

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._eng, name)

    def summary_reductions(self, t_final: float, last: float = 10.0,
                           band: float = SETTLING_BAND) -> tuple[Reduction, ...]:
        """``rms_e``, ``max_abs_e`` over the last ``last`` s, ``max_abs_u`` and
        ``max_abs_approx_error`` (last ``last`` s) for a summary-only run, then the
        tracking metrics of :func:`adaptctl.sim.recording.tracking_reductions`."""
        t0 = float(t_final) - float(last)
        std = tracking_reductions(self, t_final, last, band)
        return std[:3] + (Reduction("max_abs_approx_error", "max_abs", "approx_error",
                                    t0=t0),) + std[3:]
