"""Analysis of a design: the whole constant set with a report, zero dynamics, excitation.

These tools evaluate the model's and the controller's own compiled kernels
(:mod:`adaptctl.sim.batch`), so the numbers they report are those of the simulation.
"""

from adaptctl.analysis.design_report import DesignReport, Entry, khalil_design
from adaptctl.analysis.excitation import (
    ExcitationLevel,
    excitation_level,
    reference_bounds,
    regressor_along_reference,
)
from adaptctl.analysis.zero_dynamics import ZeroDynamicsReport, zero_dynamics_bound

__all__ = ["DesignReport", "Entry", "ExcitationLevel", "ZeroDynamicsReport", "excitation_level",
           "khalil_design", "reference_bounds", "regressor_along_reference", "zero_dynamics_bound"]
