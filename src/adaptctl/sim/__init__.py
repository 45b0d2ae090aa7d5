"""Closed-loop assembly, code generation and the compiled simulator."""

from adaptctl.sim.closed_loop import ClosedLoop
from adaptctl.sim.result import SimulationResult
from adaptctl.sim.simulate import default_step, make_grid, simulate
from adaptctl.sim.tableaus import DOPRI5, RK4, ButcherTableau

__all__ = ["DOPRI5", "RK4", "ButcherTableau", "ClosedLoop", "SimulationResult",
           "default_step", "make_grid", "simulate"]
