"""Plants: the true system, seen by the controller only through its measured output.

Kernel contract (all module-level ``@njit``; ``x``, ``p``, ``dx``, ``out`` are float64
1-D arrays; ``p`` is the plant's parameter block in :attr:`Plant.param_names` order):

1. ``rhs(t, x, u, p, dx)``: write ``dx = f(t, x, u)``; shape (nx,).
2. ``output(t, x, p) -> float``: the measured output ``y``.
3. ``output_derivatives(t, x, z, p, out)`` (optional): write ``out[i] = y^(i)``,
   ``i = 0..n-1``, where ``z = (u, u', ..., u^(m-1))`` (shape (m,), empty when ``m = 0``)
   are the input integrators of the dynamic extension. Used only by the explicit
   state-feedback mode and to record the true tracking error. The augmented system has
   relative degree ``n``, so ``y^(n-1)`` never needs ``u^(m)``.

Loop declaration (:mod:`adaptctl.sim.contract`): states ``plant.<state>``; parameters
``plant.<name>``; reads ``u`` (or the signal named by ``input``) and, with
``output_derivatives`` and ``m > 0``, ``z`` (the controller's integrators); writes the
measured ``y`` and, with ``output_derivatives``, the privileged ``Y = (y, ..., y^(n-1))``
(labels ``Y.d0 ..``; ``n`` from the loop's context), which only the explicit
state-feedback mode and the recorded true error may use.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from adaptctl.components._base import finite_array, kernel_ref
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import Call, Component, Declaration, ParamGroup, Signal, check_name


@dataclass(frozen=True)
class Plant(Component):
    """A plant ``x' = f(t, x, u)``, ``y = h(t, x)`` given by numba kernels.

    Parameters
    ----------
    states : tuple of str, shape (nx,)
        State names.
    params : mapping str -> float
        Named parameters, in kernel order.
    rhs, output : numba dispatchers
        Kernels, see the module docstring.
    output_derivatives : numba dispatcher, optional
        Kernel giving ``y, y', ..., y^(n-1)``; needed for state feedback.
    x0 : array_like, shape (nx,)
        Initial state.
    description : str
    name : str
        Instance name in a loop (prefixes state and parameter names).
    input : str
        The signal the plant takes as its input (default ``u``; ``u_applied`` behind an
        :class:`~adaptctl.components.fault.ActuatorFault`).
    """

    states: tuple[str, ...]
    params: Mapping[str, float]
    rhs: Callable
    output: Callable
    output_derivatives: Callable | None = None
    x0: tuple[float, ...] = ()
    description: str = ""
    name: str = "plant"
    input: str = "u"
    _pvec: np.ndarray = field(init=False, repr=False, compare=False)

    kind = "plant"

    def __post_init__(self):
        if isinstance(self.states, str) or not all(isinstance(s, str) for s in self.states):
            raise ParameterError(f"plant states must be a sequence of names, got {self.states!r}")
        object.__setattr__(self, "states", tuple(self.states))
        for s in self.states:
            check_name(s, "plant state")
        if not isinstance(self.params, Mapping):
            raise ParameterError(f"plant params must be a mapping name -> value, got "
                                 f"{type(self.params).__name__}")
        object.__setattr__(self, "params", dict(self.params))
        for n, v in self.params.items():
            check_name(n, "plant parameter")
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                    or not np.isfinite(v):
                raise ParameterError(f"plant parameter {n} must be a finite number, got {v!r}")
        x0 = finite_array(self.x0 if len(self.x0) else np.zeros(len(self.states)),
                          "plant initial state", len(self.states))
        object.__setattr__(self, "x0", tuple(x0))
        object.__setattr__(self, "_pvec", np.array(list(self.params.values()), dtype=float))
        kernel_ref(self.rhs)
        kernel_ref(self.output)
        if self.output_derivatives is not None:
            kernel_ref(self.output_derivatives)

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(self.params)

    def declare(self, context: Mapping) -> Declaration:
        sigs = [Signal("y", measured=True)]
        calls = [Call(self.output, ("t", "x", "p"), returns="y"),
                 Call(self.rhs, ("t", "x", self.input, "p", "dx"))]
        n = context.get("n")
        if self.output_derivatives is not None and n:
            sigs.append(Signal("Y", shape=int(n), labels=tuple(f"Y.d{i}" for i in range(n))))
            z = "z" if context.get("m", 0) else "empty"  # u, ..., u^(m-1): none for m = 0
            calls.append(Call(self.output_derivatives, ("t", "x", z, "p", "out:Y")))
        return Declaration(
            states=tuple(f"{self.name}.{s}" for s in self.states), x0=self.x0,
            params=(ParamGroup("", self.param_names, tuple(self._pvec)),),
            signals=tuple(sigs), calls=tuple(calls))

    def param_vector(self) -> np.ndarray:
        return self._pvec.copy()

    def dynamics(self, t: float, x, u: float) -> np.ndarray:
        """Checked ``f(t, x, u)``, shape (nx,)."""
        x = finite_array(x, "plant state", len(self.states))
        dx = np.empty_like(x)
        self.rhs(float(t), x, float(u), self._pvec, dx)
        return dx

    def measure(self, t: float, x) -> float:
        """Checked ``y = h(t, x)``."""
        x = finite_array(x, "plant state", len(self.states))
        return float(self.output(float(t), x, self._pvec))
