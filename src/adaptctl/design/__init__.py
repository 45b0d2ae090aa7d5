"""Design helpers: polynomials and gains, Lyapunov equations, parameter sets and constants.

Everything the lecture computes by hand (K, P, Q, the observer gains, Omega_delta, c1, c2)
is computed here from well-kept libraries (numpy, scipy.linalg, scipy.signal).

The approximation-based design (:mod:`adaptctl.design.approximation`, spec A.13) is
imported on first use of its names: it imports the approximators and scipy's interpolation
and sampling modules, which the other designs never need.
"""

import importlib

from adaptctl.design.lyapunov import lyapunov_P, lyapunov_Q
from adaptctl.design.polynomials import (
    chain_matrices,
    check_hurwitz,
    gain_for_polynomial,
    is_hurwitz,
    observer_error_matrix,
    observer_gains,
    observer_poles,
    tracking_matrix,
)
from adaptctl.design.sliding import equivalent_matrix, observer_gamma, theta_gains
from adaptctl.design.sets import Box, Ellipsoid, c1_box, c2_box, c2_ellipsoid, check_gain_nonvanishing

_LAZY = ("ApproximationSetup", "SKDesign", "advised_eps", "approximation_setup",
         "approximator_for", "robust_rho", "robust_term", "seshagiri_khalil_design")


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.approximation"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_LAZY))


__all__ = [
    "ApproximationSetup",
    "SKDesign",
    "advised_eps",
    "approximation_setup",
    "approximator_for",
    "robust_rho",
    "robust_term",
    "seshagiri_khalil_design",
    "Box",
    "Ellipsoid",
    "c1_box",
    "c2_box",
    "c2_ellipsoid",
    "equivalent_matrix",
    "observer_gamma",
    "theta_gains",
    "chain_matrices",
    "check_gain_nonvanishing",
    "check_hurwitz",
    "gain_for_polynomial",
    "is_hurwitz",
    "lyapunov_P",
    "lyapunov_Q",
    "observer_error_matrix",
    "observer_gains",
    "observer_poles",
    "tracking_matrix",
]
