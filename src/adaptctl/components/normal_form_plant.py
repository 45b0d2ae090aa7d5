"""A plant in normal form with its nonlinearities as kernels: ``x_i' = x_(i+1)``,
``x_n' = F(x) + G(x) u``, ``y = x_1`` (Khalil, Lecture 4, slides 49 and 53, with ``m = 0``).

The plant of approximation-based control. It writes its true ``F`` and ``G`` as privileged
signals (``F_true``, ``G_true``). No controller, observer or law may read them. A monitor
compares them with the controller's estimates: that difference is the ``approx_error``
column.

Kernel contract (module-level ``@njit``): ``F(x, p) -> float`` and ``G(x, p) -> float``,
``x`` shape (n,), ``p`` the plant's parameter block in :attr:`NormalFormPlant.param_names`
order.

Loop declaration: states ``plant.x1 .. plant.xn`` (or the given names); parameters
``plant.<name>``; reads ``u``; writes the measured ``y`` (a view of ``x_1``) and the
privileged ``Y = x`` (labels ``Y.d0 ..``: the state *is* ``(y, ..., y^(n-1))``), ``F_true``
and ``G_true``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from adaptctl._jit import kernel
from adaptctl.components._base import finite_array, kernel_ref
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import Call, Component, Declaration, ParamGroup, Signal, check_name


@kernel
def _chain_rhs(x, F, G, u, dx):
    n = x.size
    for i in range(n - 1):
        dx[i] = x[i + 1]
    dx[n - 1] = F + G * u


@dataclass(frozen=True)
class NormalFormPlant(Component):
    """``x_i' = x_(i+1)``, ``x_n' = F(x) + G(x) u``, ``y = x_1``.

    Parameters
    ----------
    F, G : numba dispatchers
        ``F(x, p)`` and ``G(x, p)``, see the module docstring.
    params : mapping str -> float
        The true parameter values, in kernel order.
    states : tuple of str, shape (n,)
        State names (default ``x1 .. xn`` for the given ``n``).
    n : int
        Order (used when ``states`` is empty).
    x0 : tuple of float, shape (n,)
        Initial state (default 0).
    description : str
    name : str
    """

    F: Callable
    G: Callable
    params: Mapping[str, float]
    states: tuple[str, ...] = ()
    n: int = 2
    x0: tuple[float, ...] = ()
    description: str = ""
    name: str = "plant"
    _pvec: np.ndarray = field(init=False, repr=False, compare=False)

    kind = "plant"

    def __post_init__(self):
        states = tuple(self.states) or tuple(f"x{i + 1}" for i in range(int(self.n)))
        if len(states) < 1:
            raise ParameterError("a normal-form plant needs n >= 1 states")
        for s in states:
            check_name(s, "plant state")
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "n", len(states))
        if not isinstance(self.params, Mapping):
            raise ParameterError("plant params must be a mapping name -> value")
        for k in self.params:
            check_name(k, "plant parameter")
        object.__setattr__(self, "params", dict(self.params))
        pv = finite_array(list(self.params.values()), "plant parameters")
        object.__setattr__(self, "_pvec", pv)
        x0 = finite_array(self.x0 if len(self.x0) else np.zeros(self.n), "plant initial state",
                          self.n)
        object.__setattr__(self, "x0", tuple(float(v) for v in x0))
        kernel_ref(self.F)
        kernel_ref(self.G)

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(self.params)

    def param_vector(self) -> np.ndarray:
        return self._pvec.copy()

    def declare(self, context: Mapping) -> Declaration:
        n = self.n
        return Declaration(
            states=tuple(f"{self.name}.{s}" for s in self.states), x0=self.x0,
            params=(ParamGroup("", self.param_names, tuple(self._pvec)),),
            signals=(Signal("y", source="x[0]", measured=True, labels=("y",)),
                     Signal("Y", shape=n, source="x", labels=tuple(f"Y.d{i}" for i in range(n))),
                     Signal("F_true"), Signal("G_true")),
            calls=(Call(self.F, ("x", "p"), returns="F_true"),
                   Call(self.G, ("x", "p"), returns="G_true"),
                   Call(_chain_rhs, ("x", "F_true", "G_true", "u", "dx"))))

    def dynamics(self, x, u: float) -> np.ndarray:
        """Checked vector field, shape (n,)."""
        x = finite_array(x, "plant state", self.n)
        dx = np.empty(self.n)
        _chain_rhs(x, float(self.F(x, self._pvec)), float(self.G(x, self._pvec)), float(u), dx)
        return dx
