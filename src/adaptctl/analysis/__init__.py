"""Analysis of a design: the whole constant set with a report, zero dynamics, excitation.

These tools evaluate the model's and the controller's own compiled kernels
(:mod:`adaptctl.components.evaluate`), so the numbers they report are those of the simulation.

The names below are imported from their modules on first use: a run whose design is
cached on disk (:mod:`adaptctl.analysis.design_cache`) never needs the design code or the
scipy modules it imports.
"""

from __future__ import annotations

import importlib

_WHERE = {
    "DesignReport": "design_report", "Entry": "design_report", "khalil_design": "design_report",
    "ExcitationLevel": "excitation", "excitation_level": "excitation",
    "reference_bounds": "excitation", "regressor_along_reference": "excitation",
    "TrajectoryMetrics": "metrics",
    "ZeroDynamicsReport": "zero_dynamics", "zero_dynamics_bound": "zero_dynamics",
}


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_WHERE))


__all__ = ["DesignReport", "Entry", "ExcitationLevel", "TrajectoryMetrics", "ZeroDynamicsReport",
           "excitation_level",
           "khalil_design", "reference_bounds", "regressor_along_reference", "zero_dynamics_bound"]
