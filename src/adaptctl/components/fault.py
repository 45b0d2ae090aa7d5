"""An actuator fault: the plant receives ``(1 + pi(t)) u`` instead of ``u``.

The fault parameter ``pi`` of the sliding paper's class (1)/(5) (Marino and Tomei, "Global
adaptive observers for nonlinear systems via filtered transformations", IEEE TAC 37(8),
1992): a loss of actuator effectiveness, ``u -> (1 + pi) u`` with ``pi = -0.2`` for a 20 %
loss. In the coordinates ``z = T(x)`` of an affine model it adds
``Psi(u) pi = [L_g L_f^(i-1) h]_(i=1..n) u pi`` to ``z'``, which is in output-injection form
(a function of the measured ``y`` and ``u`` only) exactly when every ``L_g L_f^i h`` is a
constant, as for the flexible-joint robot (``1/J_m, -B_m/J_m, (B_m^2 - K_m)/J_m``):
:class:`~adaptctl.components.fault_observer.FaultSlidingObserver` checks it.

``pi(t)`` is a piecewise-constant schedule (:class:`~adaptctl.components.reference.StepsCommand`:
``"5:-0.2"`` is 0 before 5 s and -0.2 after), its jumps declared as switching functions
(contract item 14), so an adaptive step stops on the fault's onset.

Loop declaration (:mod:`adaptctl.sim.contract`): parameters ``fault.time_j`` and
``fault.level_j``; reads ``u``; writes ``pi_true`` (the fault, for the record and the
detection metrics) and ``u_applied`` (what the plant receives: build the plant with
``input="u_applied"``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from adaptctl._jit import kernel
from adaptctl.components.reference import StepsCommand
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import Call, Component, Declaration, ParamGroup, Signal, Switches


@kernel
def _apply_fault(u, pi):
    return (1.0 + pi) * u


@dataclass(frozen=True)
class ActuatorFault(Component):
    """``u_applied = (1 + pi(t)) u`` with ``pi(t)`` a schedule of steps.

    Parameters
    ----------
    schedule : StepsCommand
        ``pi(t)``: 0 before the first time, then each level from its time on. Each level
        must be > -1 (``pi = -1`` is a dead actuator: nothing is left to estimate).
    name : str
    """

    schedule: StepsCommand
    name: str = "fault"

    kind = "disturbance"

    def __post_init__(self):
        if not isinstance(self.schedule, StepsCommand):
            raise ParameterError(f"the fault schedule must be a StepsCommand, got "
                                 f"{type(self.schedule).__name__}",
                                 hint='e.g. StepsCommand.from_text("5:-0.2")')
        bad = [lv for lv in self.schedule.levels if not lv > -1.0]
        if bad:
            raise ParameterError(f"a fault level of {bad[0]:g} leaves (1 + pi) u <= 0: the "
                                 "actuator would be dead or reversed",
                                 hint="give levels > -1 (-0.2 is a 20 % loss of effectiveness)")

    @classmethod
    def from_text(cls, text: str, name: str = "fault") -> ActuatorFault:
        """From ``"t1:pi1,t2:pi2,.."`` (parsed number by number, never evaluated)."""
        return cls(StepsCommand.from_text(text), name=name)

    @property
    def onset(self) -> float:
        """The first time the fault is not 0 (``inf`` if never)."""
        for t, lv in zip(self.schedule.times, self.schedule.levels):
            if lv != 0.0:
                return float(t)
        return float("inf")

    def pi(self, t: float) -> float:
        """``pi(t)``."""
        return self.schedule(t)

    def declare(self, context: Mapping) -> Declaration:
        sch = self.schedule
        return Declaration(
            params=(ParamGroup("schedule", sch.param_names, tuple(sch.param_vector())),),
            signals=(Signal("pi_true"), Signal("u_applied")),
            calls=(Call(sch.value, ("t", "p.schedule"), returns="pi_true"),
                   Call(_apply_fault, ("u", "pi_true"), returns="u_applied")),
            switches=Switches(sch.switches, ("t", "p.schedule"), sch.n_switches))

    def param_vector(self) -> np.ndarray:
        return self.schedule.param_vector()
