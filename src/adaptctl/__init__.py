"""adaptctl: adaptive output-feedback control of nonlinear systems.

Design, simulate and study the adaptive controllers of H. K. Khalil's lecture
*High-Gain Observers in Nonlinear Feedback Control*, Lecture 4 (adaptive control), and
their successors. See the README for the set-up commands and ``docs/`` for the theory:
``docs/equations.md`` writes out the lecture's equations as reconstructed here, and the
docstrings cite its sections as "spec A.n" and its checks as "C.n".
"""

__version__ = "0.1.0"

from adaptctl.errors import AdaptctlError, DesignError, ParameterError, SimulationError  # noqa: E402

__all__ = ["AdaptctlError", "DesignError", "ParameterError", "SimulationError", "__version__"]
