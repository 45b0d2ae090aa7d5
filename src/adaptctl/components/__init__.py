"""Closed-loop components: plant, reference, observer, model, controller, adaptive law.

Each component is a small immutable object with named parameters and named states. It
carries module-level numba kernels with a fixed signature (its *contract*, stated in its
module docstring) and a checked Python method that validates input and calls the kernel.
:class:`adaptctl.sim.ClosedLoop` wires components by the signals they declare and compiles one
vector field; :class:`adaptctl.loops.KhalilLoop` assembles Khalil's loop from them.
"""

from adaptctl.components.adaptation import ProjectionLaw
from adaptctl.components.controller import CertaintyEquivalenceController
from adaptctl.components.disturbance import Disturbance
from adaptctl.components.linear import ExternalInput, LinearPlant, StateSpaceReference
from adaptctl.components.model import IOModel
from adaptctl.components.monitor import TrackingError
from adaptctl.components.observer import HighGainObserver
from adaptctl.components.plant import Plant
from adaptctl.components.reference import (
    ConstantCommand,
    LinearReferenceModel,
    MultiSineCommand,
    MultiSineReference,
    SineCommand,
    SquareCommand,
    StepsCommand,
    SinusoidReference,
)
from adaptctl.components.sampled import (DiscreteHighGainObserver, DiscreteLinearReference,
                                        DiscreteProjectionLaw, SampledController, Sampler)

__all__ = [
    "CertaintyEquivalenceController",
    "ConstantCommand",
    "DiscreteHighGainObserver",
    "DiscreteLinearReference",
    "DiscreteProjectionLaw",
    "Disturbance",
    "ExternalInput",
    "HighGainObserver",
    "IOModel",
    "LinearPlant",
    "LinearReferenceModel",
    "MultiSineCommand",
    "MultiSineReference",
    "Plant",
    "ProjectionLaw",
    "SampledController",
    "Sampler",
    "SineCommand",
    "SquareCommand",
    "StepsCommand",
    "SinusoidReference",
    "StateSpaceReference",
    "TrackingError",
]
