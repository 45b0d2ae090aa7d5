"""The integrator's settings as one value, with one set of defaults.

:class:`SolverOptions` carries what chooses and steers the integration (the method, its
tolerances, the step, the switch test, the step budget) from the command line and the
scenario files down to the driver: a scenario's :class:`~adaptctl.scenarios.base.Setup`
holds one, :func:`~adaptctl.sim.simulate` and :func:`~adaptctl.sim.simulate_batch` take one
(or its fields as keywords, which replace the value's), and a sweep over ``rtol`` or
``method`` builds one per group. The defaults live here only.

Examples
--------
>>> opts = SolverOptions(method="rodas5p", rtol=5e-7, atol=1e-7)
>>> simulate(loop, 50.0, options=opts)                       # doctest: +SKIP
>>> simulate(loop, 50.0, options=opts, method="dopri5")      # one field replaced  # doctest: +SKIP
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from adaptctl.errors import ParameterError

#: The method a run uses when none is given: stiff-aware, its cost flat in eps
#: (docs/integration.md).
DEFAULT_METHOD = "rodas4"


def _number(name: str, v, allow_none=False, integer=False) -> float | int | None:
    """``v`` as a finite number > 0 (an ``int`` with ``integer``), or a message naming it."""
    if v is None and allow_none:
        return None
    ok = isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)
    if ok:
        try:
            ok = math.isfinite(v) and v > 0 and (not integer or float(v).is_integer())
        except OverflowError:  # an int too large for a float
            ok = False
    if not ok:
        raise ParameterError(f"{name} must be a finite number > 0"
                             + (" (an integer)" if integer else "") + f", got {v!r}")
    return int(v) if integer else float(v)


@dataclass(frozen=True)
class SolverOptions:
    """How a run is integrated.

    Parameters
    ----------
    method : {"rodas4", "rodas5p", "dopri5", "rk4"}
        The integration method (``adaptctl.sim.tableaus.METHODS``; docs/integration.md).
    rtol, atol : float
        Tolerances of the adaptive methods (> 0).
    h : float, optional
        RK4's step, or the adaptive methods' first step; ``None``: ``0.1 /`` the loop's
        fastest declared rate (:func:`adaptctl.sim.default_step`).
    max_step : float, optional
        Largest step of the adaptive methods (``None``: unlimited).
    locate_switches : bool
        Adaptive steps stop on the loop's declared switching functions (contract item 14).
    max_steps : int
        Step budget of a run; spent, the run stops with status ``"max_steps"``.

    Every field is checked when the value is made: a bad one is a
    :class:`~adaptctl.errors.ParameterError` naming it.
    """

    method: str = DEFAULT_METHOD
    rtol: float = 1e-6
    atol: float = 1e-9
    h: float | None = None
    max_step: float | None = None
    locate_switches: bool = True
    max_steps: int = 10**9

    def __post_init__(self):
        from adaptctl.sim.tableaus import METHODS

        if not isinstance(self.method, str) or self.method not in METHODS:
            raise ParameterError(f"unknown method {self.method!r}",
                                 hint="choose one of: " + ", ".join(METHODS))
        object.__setattr__(self, "rtol", _number("rtol", self.rtol))
        object.__setattr__(self, "atol", _number("atol", self.atol))
        object.__setattr__(self, "h", _number("step h", self.h, allow_none=True))
        object.__setattr__(self, "max_step", _number("max_step", self.max_step,
                                                     allow_none=True))
        object.__setattr__(self, "max_steps", _number("max_steps", self.max_steps,
                                                      integer=True))
        if not isinstance(self.locate_switches, (bool, np.bool_)):
            raise ParameterError(f"locate_switches must be True or False, got "
                                 f"{self.locate_switches!r}")
        object.__setattr__(self, "locate_switches", bool(self.locate_switches))

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The fields, in order."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def of(cls, options: SolverOptions | None = None, **given) -> SolverOptions:
        """``options`` (default: the defaults) with every field given (not ``None``)
        replaced: what :func:`~adaptctl.sim.simulate` makes of its keywords."""
        base = cls() if options is None else options
        if not isinstance(base, cls):
            raise ParameterError(f"options must be a SolverOptions, got {type(base).__name__}")
        unknown = set(given) - set(cls.names())
        if unknown:
            raise ParameterError(f"no solver option {sorted(unknown)[0]!r}",
                                 hint="options: " + ", ".join(cls.names()))
        change = {k: v for k, v in given.items() if v is not None}
        return replace(base, **change) if change else base

    @property
    def adaptive(self) -> bool:
        from adaptctl.sim.tableaus import METHODS

        return bool(METHODS[self.method].adaptive)
