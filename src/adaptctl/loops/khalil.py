"""Khalil's adaptive output-feedback loop assembled from components (Lecture 4, slides 9-21).

    plant --y--> observer (e_hat) --> controller (psi^s, phi^s) --u--> plant
                    ^                     |  ^                  (u = z_1 for m > 0)
    reference --YR--+---------------------+  +-- theta_hat -- law (Proj, phi^s)

The assembly checks what the lecture's design needs (an observer writing ``e_hat`` of the
model's order ``n`` from the measurement, the law's names = the model's unknowns, a
reference with ``y_r^(n)``, a constant ``g0 + theta'g != 0`` on ``Omega_delta`` (a box, or
an ellipsoid itself; a state-dependent gain, slide 7, is checked by the design over the
sets of ``X`` too), a plant with ``output_derivatives`` for state feedback) and hands the components to the generic
:class:`adaptctl.sim.ClosedLoop`, adding a
:class:`~adaptctl.components.monitor.TrackingError` when the plant gives its true output
derivatives, so that the true error ``e.i`` is recorded (and read by the controller in the
explicit state-feedback mode only).

State layout (from the component order)::

    x = [ plant (nx) | reference (nr) | observer e_hat (n) | integrators z (m) | theta_hat (p) ]

Parameters are named ``plant.<name>``, ``reference.cmd.<name>``, ``observer.eps``,
``controller.S``, ``law.gamma.<theta>``, ``disturbance.gain``, ... (``loop.param_names``).

The observer slot takes any component that fills :data:`OBSERVER` (checked by its
declaration, never its class: :mod:`adaptctl.loops.roles`): an extended high-gain observer
with one more state, a clipped one, one of the user's own. The result's views (estimates,
the observer's ``e_hat``) are declared through the roles, so ``trajectory.csv``, the
figures and the sweeps read them whatever the components name their states.

Sampled data (``Ts > 0``; ``docs/sampled_data.md``): the observer becomes its own
discrete-time form where it has one (``observer.discretized(Ts)``: for the high-gain
observer the bilinear discretisation of slide 21,
:class:`~adaptctl.components.DiscreteHighGainObserver`; an observer without one stays
continuous and reads ``y_meas`` between the samples) and the controller is evaluated at the
instants ``t_0 + k Ts`` and held
(:class:`~adaptctl.components.SampledController`); the adaptive law keeps integrating
``Proj(theta_hat, phi^s)`` in continuous time with the held ``phi^s``, so ``theta_hat``
stays in ``Omega_delta`` exactly as in slide 13. The period is the loop parameter
``sampler.Ts``: runs at other periods share one compiled module.

The fully discrete controller (``discrete_law=True``; ``--set discrete_law=1``): the one the
generated C code runs (``docs/codegen.md``). Every state of the controller side is updated
at the samples only: the reference model by its bilinear discretisation
(:class:`~adaptctl.components.DiscreteLinearReference`; a reference with no states is
evaluated at ``t_k``), the observer, the law by one projected Euler step with the held
``phi^s`` (:class:`~adaptctl.components.DiscreteProjectionLaw`), and for ``m > 0`` the
input chain ``z``, exactly over the period, with ``u = z_1(t_k)`` held. At a sample the
order is: reference, law (with the regressor of the previous sample), observer, chain,
controller.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from adaptctl.components.adaptation import ProjectionLaw
from adaptctl.components.controller import CertaintyEquivalenceController
from adaptctl.components.disturbance import Disturbance
from adaptctl.components.monitor import TrackingError
from adaptctl.components.noise import MeasurementNoise
from adaptctl.components.plant import Plant
from adaptctl.components.reference import LinearReferenceModel
from adaptctl.components.sampled import (DiscreteLinearReference, DiscreteProjectionLaw,
                                         SampledController, Sampler, check_period)
from adaptctl.errors import ParameterError
from adaptctl.loops import roles
from adaptctl.loops._pickle import AssemblyPickle
from adaptctl.sim.closed_loop import ClosedLoop
from adaptctl.sim.recording import SETTLING_BAND, Reduction, tracking_reductions

Feedback = Literal["output", "state"]


def observer_role(n: int) -> roles.Role:
    """The observer slot of Khalil's loop for a model of order ``n`` (slide 21)."""
    return roles.Role("observer", "observer", {"e_hat": n}, reads_one_of=("y_meas",),
                      what="the estimate of e = y - y_r and its first n - 1 derivatives, "
                      "from the measurement y_meas (y plus the measurement noise, zero by "
                      "default; an observer with a `measurement` field is given it)")


#: The observer slot, for the docs: :func:`observer_role` with the model's order.
OBSERVER = observer_role(2)


@dataclass(frozen=True)
class KhalilLoop(AssemblyPickle):
    """Khalil's certainty-equivalence adaptive loop with a high-gain observer.

    Parameters
    ----------
    plant : Plant
    reference : LinearReferenceModel, SinusoidReference or MultiSineReference
    observer : Component
        Any component filling the observer role (:func:`observer_role`: kind
        ``"observer"``, writing ``e_hat`` of ``n`` entries from ``y_meas``), e.g. a
        :class:`~adaptctl.components.HighGainObserver`. Used in output feedback; in state
        feedback it still runs (so that its estimate can be compared) but the controller
        does not see it.
    controller : CertaintyEquivalenceController
    adaptation : ProjectionLaw or EllipsoidProjectionLaw
    feedback : {"output", "state"}
    disturbance : Disturbance, optional
        Bounded disturbance added to the plant's vector field.
    noise : MeasurementNoise, optional
        Seeded noise on the measurement the observer reads (``y_meas``); by default a
        zero one, so ``--set noise.std=1e-3`` (or ``noise_std``) works on every scenario
        and a noise-free run is unchanged.
    Ts : float
        Sampling period (s). 0 (default): the continuous-time loop. ``> 0``: the
        sampled-data loop (module docstring), with the period in ``sampler.Ts``.
    discrete_observer : bool
        With ``Ts > 0``: the bilinear discrete-time observer (default), or ``False`` to keep
        the continuous observer and sample only the controller (it reads ``e_hat(t_k)``).
    discrete_law : bool
        With ``Ts > 0``: the fully discrete controller (module docstring), the one
        :mod:`adaptctl.codegen` prints as C. ``False`` (default): the law integrates in
        continuous time with the held ``phi^s``.

    Attributes
    ----------
    engine : adaptctl.sim.ClosedLoop
        The generic loop; every name-based lookup (``param_index``, ``params``,
        ``state_slice``, ``column``, ...) is delegated to it.
    """

    plant: Plant
    reference: object
    observer: object
    controller: CertaintyEquivalenceController
    adaptation: ProjectionLaw
    feedback: Feedback = "output"
    disturbance: Disturbance | None = None
    noise: MeasurementNoise | None = None
    Ts: float = 0.0
    discrete_observer: bool = True
    discrete_law: bool = False
    _cache_engine: ClosedLoop = field(init=False, repr=False, compare=False, default=None)

    #: Signals recorded by default besides every state: the columns of ``trajectory.csv``
    #: and what the scenario figures and summaries read.
    #: (Loops of up to ``ClosedLoop.RECORD_ALL_UP_TO`` columns record everything anyway.)
    RECORD = ("y", "y_meas", "yr", "u", "v", "r", "d", "psi", "psi_s")

    def __post_init__(self):
        from adaptctl.components.convex_projection import EllipsoidProjectionLaw

        for what, obj, cls in (("plant", self.plant, Plant),
                               ("controller", self.controller, CertaintyEquivalenceController),
                               ("adaptation", self.adaptation,
                                (ProjectionLaw, EllipsoidProjectionLaw))):
            if not isinstance(obj, cls):
                names = " or ".join(c.__name__ for c in (cls if isinstance(cls, tuple)
                                                          else (cls,)))
                raise ParameterError(f"{what} must be a {names}, got {type(obj).__name__}")
        if self.disturbance is not None and not isinstance(self.disturbance, Disturbance):
            raise ParameterError(f"disturbance must be a Disturbance, got "
                                 f"{type(self.disturbance).__name__}")
        model = self.controller.model
        n, q = model.n, model.p
        if self.feedback not in ("output", "state"):
            raise ParameterError(f"feedback must be 'output' or 'state', got {self.feedback!r}")
        if self.adaptation.p != q:
            raise ParameterError(f"adaptive law has {self.adaptation.p} parameters, the model "
                                 f"has {q}")
        if tuple(self.adaptation.names) != tuple(model.theta_names):
            raise ParameterError(f"adaptive-law names {self.adaptation.names} differ from the "
                                 f"model's {model.theta_names}")
        if getattr(self.reference, "max_derivative", -1) < n:
            raise ParameterError(f"the reference provides derivatives up to "
                                 f"{getattr(self.reference, 'max_derivative', None)}, the "
                                 f"controller needs y_r^({n})",
                                 hint="use a reference model of order >= n")
        if self.feedback == "state" and self.plant.output_derivatives is None:
            raise ParameterError("state feedback needs a plant with output_derivatives",
                                 hint="use --feedback output, or give the plant that kernel")
        if self.disturbance is not None and len(self.disturbance.direction) != len(self.plant.states):
            raise ParameterError(f"disturbance direction has {len(self.disturbance.direction)} "
                                 f"entries, the plant has {len(self.plant.states)} states")
        if self.noise is not None and not isinstance(self.noise, MeasurementNoise):
            raise ParameterError(f"noise must be a MeasurementNoise, got "
                                 f"{type(self.noise).__name__}")
        if isinstance(self.adaptation, EllipsoidProjectionLaw) and not model.state_dependent_gain:
            from adaptctl.design.gain import gain_range  # over the ellipsoid itself (exact)

            gain_range(model, None, 1.0, (0.0,) * (n + 1), self.adaptation.ellipsoid)
        else:
            model.check_gain(self.adaptation.omega_delta)
        object.__setattr__(self, "Ts", check_period(self.Ts))
        if not isinstance(self.discrete_observer, bool):
            raise ParameterError(f"discrete_observer must be True or False, got "
                                 f"{self.discrete_observer!r}")
        if not isinstance(self.discrete_law, bool):
            raise ParameterError(f"discrete_law must be True or False, got "
                                 f"{self.discrete_law!r}")
        if self.discrete_law and self.Ts == 0:
            raise ParameterError("discrete_law needs a sampled-data loop (Ts > 0)",
                                 hint="set Ts, e.g. --set Ts=1e-3 --set discrete_law=1")
        if self.discrete_law and not self.discrete_observer:
            raise ParameterError("discrete_law needs the discrete-time observer",
                                 hint="leave discrete_observer=True")
        noise = self.noise if self.noise is not None else MeasurementNoise()
        context = {"n": n, "m": model.m}
        observer = roles.measuring(self.observer, "y_meas")
        odecl = roles.check(observer, observer_role(n), context, "KhalilLoop")
        obs_labels = roles.labels(odecl, "e_hat")
        controller, reference, law = self.controller, self.reference, self.adaptation
        sampler = None
        if self.Ts > 0:
            sampler = Sampler(self.Ts)
            controller = SampledController(self.controller, discrete_chain=self.discrete_law)
            if self.discrete_observer and hasattr(observer, "discretized"):
                observer = observer.discretized(self.Ts)
                odecl = roles.check(observer, observer_role(n), context, "KhalilLoop")
                obs_labels = roles.labels(odecl, "e_hat")
            elif self.discrete_law:
                raise ParameterError(f"discrete_law: the observer ({type(observer).__name__}) "
                                     "has no discrete-time form",
                                     hint="use the high-gain observer, or discrete_law=0")
            if self.discrete_law:
                if not isinstance(self.adaptation, ProjectionLaw):
                    raise ParameterError(f"discrete_law: the adaptive law "
                                         f"({type(self.adaptation).__name__}) has no "
                                         "discrete-time form", hint="use the box law")
                law = DiscreteProjectionLaw(self.adaptation)
                if len(getattr(reference, "states", ())):
                    if not isinstance(reference, LinearReferenceModel):
                        raise ParameterError(
                            f"discrete_law: the reference ({type(reference).__name__}) has "
                            "states and no discrete-time form",
                            hint="use a LinearReferenceModel or a reference without states")
                    reference = DiscreteLinearReference(reference)
        comps = [self.plant, reference, noise, observer, controller, law]
        if self.plant.output_derivatives is not None:
            comps.append(TrackingError(n))
        if self.disturbance is not None:
            comps.append(self.disturbance)
        if sampler is not None:
            comps.append(sampler)
        law_labels = roles.labels(self.adaptation.declare(context), "theta_hat")
        views = roles.views(estimates=dict(zip(model.theta_names, law_labels)),
                            observer=obs_labels)
        eng = ClosedLoop(tuple(comps), feedback=self.feedback, context=context,
                         record=self._record(obs_labels), views=views,
                         period=sampler.period if sampler is not None else None)
        object.__setattr__(self, "_cache_engine", eng)

    def _record(self, observer_labels=()) -> tuple[str, ...]:
        n = self.controller.model.n
        rec = list(self.RECORD) + [lab for lab in observer_labels if lab not in self.RECORD]
        if self.plant.output_derivatives is not None:  # the true error e.1 .. e.n
            rec += [f"e.{i + 1}" for i in range(n)]
        if self.disturbance is None:
            rec.remove("d")
        if self.Ts > 0 and self.discrete_observer and hasattr(self.observer, "discretized"):
            rec.append("e1_sample")
        return tuple(rec)

    @property
    def engine(self) -> ClosedLoop:
        return self._cache_engine

    def sampled(self, Ts: float, discrete_observer: bool = True,
                discrete_law: bool = False) -> KhalilLoop:
        """The same loop with the controller (and the observer) sampled at period ``Ts``
        (``Ts = 0``: the continuous-time loop); ``discrete_law``: the fully discrete
        controller (module docstring)."""
        from dataclasses import replace

        return replace(self, Ts=Ts, discrete_observer=discrete_observer,
                       discrete_law=discrete_law)

    # -- the engine's interface -------------------------------------------------------
    def __getattr__(self, name):
        # nx, state_names, param_names, params, param_index, compile, dynamics, ...: only
        # reached for names KhalilLoop lacks; never for private ones (pickle, copy)
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._cache_engine, name)

    def summary_reductions(self, t_final: float, last: float = 10.0,
                           band: float = SETTLING_BAND) -> tuple[Reduction, ...]:
        """The reductions behind ``summary.json`` for a summary-only run (``record="none"``).

        ``rms_e`` and ``max_abs_e`` (``e = y - y_r``) over ``[t_final - last, t_final]``,
        ``max_abs_u`` over the run, ``time_saturated`` (time with ``psi != psi^s``), then
        the tracking metrics of :func:`adaptctl.sim.recording.tracking_reductions`
        (settling time to ``band``, control energy, the peaks of ``e_hat``). Final
        estimates are the run's final state.
        """
        std = tracking_reductions(self, t_final, last, band)
        return std[:3] + (Reduction("time_saturated", "time_ne", "psi", "psi_s"),) + std[3:]

