"""Linear blocks in state-space form: a plant, a reference model and an external input.

A strictly proper linear system ``x' = A x + B w``, ``y = C x`` (``w`` its input: the
plant's ``u`` or the reference's command ``r``). The derivatives of its output along a
known input history follow from ``y^(i) = C w_i`` with

    w_0 = x,   w_{i+1} = A w_i + B w^(i)                                   (1)

(differentiate ``y = C x`` ``i`` times and substitute ``x' = A x + B w``). Every term with
``C A^k B``, ``k < rho - 1``, vanishes, ``rho`` the relative degree, so ``y^(i)`` needs the
input derivatives ``w^(j)``, ``j <= i - rho``, only.

- :class:`LinearPlant`: the plant of Khalil's Lecture 4 with (1) as its true output
  derivatives ``Y = (y, ..., y^(n-1))`` for the explicit state-feedback mode; ``w^(j)`` are
  the dynamic extension's integrators ``z = (u, ..., u^(m-1))`` (Lecture 4, slide 9:
  ``n = rho + m``, so ``y^(n-1)`` never needs ``u^(m)``).
- :class:`StateSpaceReference`: a reference model ``G_m(s)`` with zeros; (1) with
  ``w^(j) = 0`` for ``j >= 1`` is exact up to ``i = rho``, so it provides
  ``Y_R = (y_r, ..., y_r^(rho))`` (Lecture 4, slide 3: the controller needs ``y_r^(n)``,
  so ``rho >= n``).
- :class:`ExternalInput`: signals set from parameters, the engine's documented way to feed
  a signal from outside (a python-control input, :mod:`adaptctl.interop.control`): write
  ``p[loop.param_index("input.y")]`` before each evaluation.

Parameters are the realisation's entries ``A_i_j``, ``B_i``, ``C_i`` (1-based), so a sweep
changes them without recompiling. The kernels need ``2 nx`` floats of scratch for (1);
they get it as a buffered signal ``<name>_work`` of the loop (kernels never allocate).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from adaptctl._jit import kernel
from adaptctl.components._base import as_tuple, finite_array
from adaptctl.components.plant import Plant
from adaptctl.components.reference import _Reference
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import Call, Component, Declaration, ParamGroup, Signal, check_name


# -- kernels: p = [A (nx*nx, row-major), B (nx), C (nx)] -----------------------------------

@kernel
def _ss_rhs(t, x, u, p, dx):
    k = x.size
    for i in range(k):
        acc = p[k * k + i] * u
        for j in range(k):
            acc += p[i * k + j] * x[j]
        dx[i] = acc


@kernel
def _ss_output(t, x, p):
    k = x.size
    acc = 0.0
    for j in range(k):
        acc += p[k * k + k + j] * x[j]
    return acc


@kernel
def _ss_output_derivatives(x, w, w0, p, work, out):
    # out[i] = y^(i) = C A^i x + ... by (1): the input's i-th derivative is w[i] (missing: 0)
    # plus w0 for i = 0; work = [w_i | A w_i] (2 nx)
    k = x.size
    for j in range(k):
        work[j] = x[j]
    for i in range(out.size):
        acc = 0.0
        for j in range(k):
            acc += p[k * k + k + j] * work[j]
        out[i] = acc
        wi = (w[i] if i < w.size else 0.0) + (w0 if i == 0 else 0.0)
        for r in range(k):
            s = p[k * k + r] * wi
            for j in range(k):
                s += p[r * k + j] * work[j]
            work[k + r] = s
        for j in range(k):
            work[j] = work[k + j]


@kernel
def _ss_derivatives(t, x, w, p, work, out):
    # w = (w, w', ...) the known input derivatives
    _ss_output_derivatives(x, w, 0.0, p, work, out)


@kernel
def _ss_reference_signals(t, x, r, p, work, out):
    # Y_R by (1) with w = (r, 0, 0, ...): exact up to y_r^(rho)
    _ss_output_derivatives(x, work[:0], r, p, work, out)


@kernel
def _ss_reference_rhs(t, x, r, p, dx):
    _ss_rhs(t, x, r, p, dx)


@kernel
def _input_value(p):
    return p[0]


# -- realisations ---------------------------------------------------------------------------

def _abc(A, B, C, what: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    A = np.atleast_2d(np.asarray(A, dtype=float))
    k = A.shape[0]
    if A.shape != (k, k) or k == 0:
        raise ParameterError(f"{what}: A must be a square, non-empty matrix, got shape {A.shape}")
    B = finite_array(np.asarray(B, dtype=float).ravel(), f"{what} B", k)
    C = finite_array(np.asarray(C, dtype=float).ravel(), f"{what} C", k)
    if not np.all(np.isfinite(A)):
        raise ParameterError(f"{what}: A must be finite")
    return A, B, C


def relative_degree(A, B, C, tol: float = 1e-12) -> int:
    """Smallest ``rho >= 1`` with ``C A^(rho-1) B != 0`` (relative to the matrices' scale).

    ``nx + 1`` when no such ``rho`` exists (the input never reaches the output).
    """
    A, B, C = _abc(A, B, C, "linear system")
    scale = max(1.0, float(np.abs(A).max()))
    v = B.copy()
    for rho in range(1, A.shape[0] + 1):
        if abs(C @ v) > tol * scale**rho * max(1.0, np.abs(B).max() * np.abs(C).max()):
            return rho
        v = A @ v
    return A.shape[0] + 1


def _ss_params(A, B, C) -> tuple[tuple[str, ...], tuple[float, ...]]:
    k = A.shape[0]
    names = tuple(f"A_{i + 1}_{j + 1}" for i in range(k) for j in range(k))
    names += tuple(f"B_{i + 1}" for i in range(k)) + tuple(f"C_{i + 1}" for i in range(k))
    vals = tuple(np.concatenate([A.ravel(), B, C]).tolist())
    return names, vals


@dataclass(frozen=True)
class LinearPlant(Plant):
    """The plant ``x' = A x + B u``, ``y = C x`` with its true output derivatives by (1).

    Build it with :meth:`from_matrices` (or :func:`adaptctl.interop.control.plant_from_tf`
    from a python-control transfer function). Its parameters are ``plant.A_i_j``,
    ``plant.B_i``, ``plant.C_i``; its states ``plant.x1 .. plant.x<nx>``.

    Its ``output_derivatives`` kernel takes one argument more than the :class:`Plant`
    contract, ``(t, x, z, p, work, out)``: the ``2 nx`` scratch floats of (1), the loop
    signal ``<name>_work`` its own :meth:`declare` passes; call
    :meth:`output_derivatives_at` from Python.
    """

    def declare(self, context: Mapping) -> Declaration:
        k = len(self.states)
        work = f"{self.name}_work"
        sigs = [Signal("y", measured=True), Signal(work, shape=2 * k)]
        calls = [Call(self.output, ("t", "x", "p"), returns="y"),
                 Call(self.rhs, ("t", "x", "u", "p", "dx"))]
        n = context.get("n")
        if n:
            sigs.append(Signal("Y", shape=int(n), labels=tuple(f"Y.d{i}" for i in range(n))))
            z = "z" if context.get("m", 0) else "empty"
            calls.append(Call(self.output_derivatives, ("t", "x", z, "p", f"out:{work}",
                                                        "out:Y")))
        return Declaration(
            states=tuple(f"{self.name}.{s}" for s in self.states), x0=self.x0,
            params=(ParamGroup("", self.param_names, tuple(self._pvec)),),
            signals=tuple(sigs), calls=tuple(calls))

    @classmethod
    def from_matrices(cls, A, B, C, x0: Sequence[float] = (), name: str = "plant",
                      description: str = "") -> LinearPlant:
        """The plant of a strictly proper realisation ``(A, B, C)``.

        Shapes (nx, nx), (nx,), (nx,); ``x0`` shape (nx,) (default 0).
        """
        A, B, C = _abc(A, B, C, "linear plant")
        if relative_degree(A, B, C) > A.shape[0]:
            raise ParameterError("linear plant: C A^k B = 0 for every k, the input never "
                                 "reaches the output", hint="check the realisation")
        names, vals = _ss_params(A, B, C)
        return cls(states=tuple(f"x{i + 1}" for i in range(A.shape[0])),
                   params=dict(zip(names, vals)), rhs=_ss_rhs, output=_ss_output,
                   output_derivatives=_ss_derivatives, x0=tuple(x0), name=name,
                   description=description or "linear plant x' = A x + B u, y = C x")

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C)`` from the parameter values."""
        k = len(self.states)
        p = self._pvec
        return p[:k * k].reshape(k, k).copy(), p[k * k:k * k + k].copy(), p[k * k + k:].copy()

    def output_derivatives_at(self, t: float, x, z=()) -> np.ndarray:
        """Checked ``(y, y', ..., y^(k-1))`` by (1) for ``k = nx`` and integrators ``z``."""
        k = len(self.states)
        x = finite_array(x, "plant state", k)
        out, work = np.empty(k), np.empty(2 * k)
        _ss_derivatives(float(t), x, np.asarray(z, dtype=float).ravel(), self._pvec, work, out)
        return out


@dataclass(frozen=True)
class StateSpaceReference(_Reference):
    """Reference model ``z' = A z + B r``, ``y_r = C z`` giving ``Y_R`` by (1), up to ``y_r^(rho)``.

    Parameters
    ----------
    A, B, C : array_like, shapes (k, k), (k,), (k,)
        A strictly proper, asymptotically stable realisation of ``G_m(s)``.
    command : SineCommand, ConstantCommand or MultiSineCommand
    x0 : tuple of float, shape (k,)
    """

    A: tuple
    B: tuple
    C: tuple
    command: object
    x0: tuple[float, ...] = ()
    name: str = "reference"

    rhs = staticmethod(_ss_reference_rhs)
    signals = staticmethod(_ss_reference_signals)

    def __post_init__(self):
        A, B, C = _abc(self.A, self.B, self.C, "reference model")
        if not np.all(np.linalg.eigvals(A).real < 0):
            raise ParameterError("reference model: A is not Hurwitz (eigenvalues "
                                 + ", ".join(f"{z:.4g}" for z in np.linalg.eigvals(A)) + ")",
                                 hint="a reference model must be asymptotically stable")
        if not (hasattr(self.command, "value") and hasattr(self.command, "param_vector")):
            raise ParameterError(f"reference-model command must be a command object "
                                 f"(SineCommand, ConstantCommand, ...), got {self.command!r}")
        object.__setattr__(self, "A", tuple(map(as_tuple, A)))
        object.__setattr__(self, "B", as_tuple(B))
        object.__setattr__(self, "C", as_tuple(C))
        x0 = finite_array(self.x0 if len(self.x0) else np.zeros(len(B)),
                          "reference-model initial state", len(B))
        object.__setattr__(self, "x0", tuple(x0))

    @property
    def order(self) -> int:
        return len(self.B)

    @property
    def max_derivative(self) -> int:
        return relative_degree(self.A, self.B, self.C)

    @property
    def states(self) -> tuple[str, ...]:
        return tuple(f"z{i + 1}" for i in range(self.order))

    def param_vector(self) -> np.ndarray:
        return np.array(_ss_params(*_abc(self.A, self.B, self.C, "reference"))[1])

    @property
    def ref_param_names(self) -> tuple[str, ...]:
        return _ss_params(*_abc(self.A, self.B, self.C, "reference"))[0]

    def declare(self, context: Mapping) -> Declaration:
        d = super().declare(context)
        work = f"{self.name}_work"
        calls = tuple(Call(c.kernel, c.args[:-1] + (f"out:{work}", c.args[-1]))
                      if c.kernel is _ss_reference_signals else c for c in d.calls)
        return Declaration(states=d.states, x0=d.x0, params=d.params,
                           signals=d.signals + (Signal(work, shape=2 * self.order),),
                           calls=calls)

    def evaluate(self, t: float, x, n: int) -> np.ndarray:
        """Checked ``Y_R`` at ``(t, x)``, shape (n+1,)."""
        if n > self.max_derivative:
            raise ParameterError(f"this reference model provides derivatives up to "
                                 f"{self.max_derivative}, {n} requested")
        x = finite_array(x, "reference state", self.order)
        out, work = np.empty(n + 1), np.empty(2 * self.order)
        _ss_reference_signals(float(t), x, self.command(t), self.param_vector(), work, out)
        return out


@dataclass(frozen=True)
class ExternalInput(Component):
    """Signals whose values are parameters: how a loop reads a signal from outside.

    Each signal ``s`` is the parameter ``<name>.<s>`` (default 0). A wrapper that drives
    the loop from outside (python-control's solver, a co-simulation) writes the value into
    the parameter array before each evaluation of the vector field; nothing else changes
    in the engine, and the compiled module is shared by every value.

    Parameters
    ----------
    signals : tuple of str
        Wiring names written (``("y",)``: the plant's measurement, for a controller alone).
    values : tuple of float, optional
        Default values (zeros).
    name : str
    """

    signals: tuple[str, ...] = ("y",)
    values: tuple[float, ...] = ()
    name: str = "input"

    kind = "system"

    def __post_init__(self):
        if isinstance(self.signals, str):
            raise ParameterError(f"ExternalInput signals must be a sequence of names, got "
                                 f"{self.signals!r}", hint="e.g. signals=('y',)")
        object.__setattr__(self, "signals", tuple(self.signals))
        for s in self.signals:
            check_name(s, "external input signal")
        vals = self.values if len(self.values) else np.zeros(len(self.signals))
        object.__setattr__(self, "values",
                           as_tuple(finite_array(vals, "external input values",
                                                 len(self.signals))))

    def declare(self, context: Mapping) -> Declaration:
        return Declaration(
            params=tuple(ParamGroup(s, (s,), (v,)) for s, v in zip(self.signals, self.values)),
            signals=tuple(Signal(s) for s in self.signals),
            calls=tuple(Call(_input_value, (f"p.{s}",), returns=s) for s in self.signals))
