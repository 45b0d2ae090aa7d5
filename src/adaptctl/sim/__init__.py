"""The engine: components wired by signal name, code generation and the compiled simulator.

Nothing here knows what a component computes: :mod:`adaptctl.sim.contract` states what a
component declares, :class:`ClosedLoop` wires the declarations, :func:`simulate` runs them.
"""

from adaptctl.sim.batch import BatchResult, simulate_batch
from adaptctl.sim.closed_loop import ClosedLoop
from adaptctl.sim.contract import (Call, Component, Declaration, ParamGroup, ParamRange, Signal,
                                   Switches, TimeEvents)
from adaptctl.sim.options import SolverOptions
from adaptctl.sim.recording import Reduction
from adaptctl.sim.result import SimulationResult
from adaptctl.sim.simulate import default_step, make_grid, simulate
from adaptctl.sim.tableaus import DOPRI5, RK4, ButcherTableau

__all__ = ["DOPRI5", "RK4", "BatchResult", "ButcherTableau", "Call", "ClosedLoop", "Component", "Declaration",
           "ParamGroup", "ParamRange", "Reduction", "Signal", "Switches", "TimeEvents", "SimulationResult", "default_step", "make_grid",
           "SolverOptions", "simulate", "simulate_batch"]
