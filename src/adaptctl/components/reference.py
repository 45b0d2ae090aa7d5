"""Reference generators: the signal ``Y_R = [y_r, y_r', ..., y_r^(n)]`` the controller tracks.

References
----------
[K] slide 3 (``Y_R`` bounded, piecewise continuous), slides 26-27 (Example 1: the reference
    model ``G_m(s) = omega^2 / (s^2 + 2 zeta omega s + omega^2)`` driven by a command r).

Kernel contracts (module-level ``@njit``):

1. Command: ``value(t, p) -> float``, the command ``r(t)``.
2. Reference: ``rhs(t, x, r, p, dx)`` for its own states (may be empty), and
   ``signals(t, x, r, p, out)`` writing ``out[i] = y_r^(i)`` for ``i = 0..len(out)-1``.

Loop declaration (:mod:`adaptctl.sim.contract`): states ``reference.<state>``; parameter
groups ``cmd`` (the command's, ``reference.cmd.<name>``) and ``ref``; writes the command
``r``, ``YR = (y_r, ..., y_r^(n))`` (labels ``yr.d0 .. yr.d<n>``; ``n`` from the loop's
context) and the scalar view ``yr = YR[0]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from adaptctl._jit import kernel

from adaptctl.components._base import as_tuple, finite_array, finite_number
from adaptctl.design.polynomials import check_hurwitz
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import Call, Component, Declaration, ParamGroup, Signal, Switches


@kernel
def _no_command(t, p):
    return 0.0


def _multisine_names(k: int) -> tuple[str, ...]:
    return ("offset",) + tuple(f"{q}_{j + 1}" for j in range(k) for q in ("A", "w", "phi"))


class _Reference(Component):
    """The loop declaration shared by every reference generator (see the module docstring)."""

    kind = "reference"

    @property
    def ref_param_names(self) -> tuple[str, ...]:
        raise NotImplementedError

    def declare(self, context: Mapping) -> Declaration:
        n = int(context.get("n", 1))
        cmd = self.command
        cmd_names = tuple(cmd.param_names) if cmd is not None else ()
        cmd_vals = tuple(cmd.param_vector()) if cmd is not None else ()
        value = cmd.value if cmd is not None else _no_command
        calls = [Call(value, ("t", "p.cmd"), returns="r"),
                 Call(self.signals, ("t", "x", "r", "p.ref", "out:YR"))]
        if len(self.states):
            calls.append(Call(self.rhs, ("t", "x", "r", "p.ref", "dx")))
        sw = getattr(cmd, "switches", None)  # a piecewise command's jumps (StepsCommand)
        return Declaration(
            switches=Switches(sw, ("t", "p.cmd"), cmd.n_switches) if sw is not None else None,
            states=tuple(f"{self.name}.{s}" for s in self.states), x0=self.x0,
            params=(ParamGroup("cmd", tuple(f"cmd.{c}" for c in cmd_names), cmd_vals),
                    ParamGroup("ref", self.ref_param_names, tuple(self.param_vector()))),
            signals=(Signal("r"),
                     Signal("YR", shape=n + 1, labels=tuple(f"yr.d{i}" for i in range(n + 1))),
                     Signal("yr", source="YR[0]")),
            calls=tuple(calls))


@kernel
def _sine_value(t, p):
    return p[0] * math.sin(p[1] * t + p[2]) + p[3]


@kernel
def _multisine_value(t, p):
    # p = [offset, A_1, w_1, phi_1, A_2, ...]
    acc = p[0]
    for j in range((p.size - 1) // 3):
        acc += p[1 + 3 * j] * math.sin(p[2 + 3 * j] * t + p[3 + 3 * j])
    return acc


def _multisine_init(obj, what: str) -> None:
    """Validate and normalise ``amplitudes, frequencies, phases`` of a frozen multi-sine."""
    k = len(obj.amplitudes)
    if k == 0:
        raise ParameterError(f"a multi-sine {what} needs at least one sinusoid")
    ph = obj.phases if len(obj.phases) else np.zeros(k)
    for name, vals in (("amplitudes", obj.amplitudes), ("frequencies", obj.frequencies),
                       ("phases", ph)):
        object.__setattr__(obj, name, as_tuple(finite_array(vals, f"{what} {name}", k)))


def _multisine_vector(obj) -> np.ndarray:
    """``[offset, A_1, w_1, phi_1, A_2, ...]``: the kernels' parameter block."""
    terms = np.column_stack([obj.amplitudes, obj.frequencies, obj.phases]).ravel()
    return np.concatenate([[float(obj.offset)], terms])


@kernel
def _constant_value(t, p):
    return p[0]


@kernel
def _steps_value(t, p):
    # p = [t_1 .. t_k, l_1 .. l_k]: r(t) = l_j on [t_j, t_(j+1)), 0 before t_1 (slide 3:
    # a piecewise-continuous command)
    k = p.size // 2
    r = 0.0
    for j in range(k):
        if t >= p[j]:
            r = p[k + j]
    return r


@kernel
def _steps_switches(t, p, g):
    # the command's jumps (contract item 14): t - t_j changes sign at each step time
    k = p.size // 2
    for j in range(k):
        g[j] = t - p[j]


@kernel
def _square_value(t, p):
    # p = [amplitude, frequency, offset]: amplitude sign(sin(frequency t)) + offset, the
    # sign of 0 taken as +1 (so r(0) = amplitude + offset)
    s = math.sin(p[1] * t)
    return (p[0] if s >= 0.0 else -p[0]) + p[2]


@kernel
def _square_switches(t, p, g):
    # the square wave's jumps: the zeros of sin(frequency t)
    g[0] = math.sin(p[1] * t)


@dataclass(frozen=True)
class SquareCommand:
    """``r(t) = amplitude sign(sin(frequency t)) + offset``: a square wave (slide 3: a
    piecewise-continuous command), its jumps declared as a switching function."""

    amplitude: float = 1.0
    frequency: float = 1.0
    offset: float = 0.0

    value = staticmethod(_square_value)
    switches = staticmethod(_square_switches)
    param_names = ("amplitude", "frequency", "offset")
    n_switches = 1

    def __post_init__(self):
        for f in self.param_names:
            finite_number(getattr(self, f), f"square command {f}")
        if not self.frequency > 0:
            raise ParameterError(f"square command frequency must be > 0, got {self.frequency}")

    def param_vector(self) -> np.ndarray:
        return np.array([self.amplitude, self.frequency, self.offset], dtype=float)

    def __call__(self, t: float) -> float:
        return float(_square_value(float(t), self.param_vector()))


#: The most steps a StepsCommand takes.
MAX_STEPS = 64


def parse_steps(text: str, what: str = "steps") -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``"t1:l1,t2:l2,.."`` -> ``(times, levels)``: finite numbers, times >= 0 and increasing
    (plain text, split and converted number by number: never evaluated)."""
    if not isinstance(text, str) or not text.strip():
        raise ParameterError(f"{what} is empty", hint='e.g. "0:1,10:-1,20:0.5"')
    times, levels = [], []
    for item in text.split(","):
        parts = item.split(":")
        if len(parts) != 2:
            raise ParameterError(f"{what}: {item.strip()!r} is not TIME:LEVEL",
                                 hint='e.g. "0:1,10:-1,20:0.5" (the level from each time on)')
        try:
            t, lv = float(parts[0]), float(parts[1])
        except ValueError:
            raise ParameterError(f"{what}: {item.strip()!r} is not two numbers TIME:LEVEL",
                                 hint='e.g. "0:1,10:-1"') from None
        if not (math.isfinite(t) and math.isfinite(lv) and t >= 0):
            raise ParameterError(f"{what}: {item.strip()!r} needs a finite time >= 0 and a "
                                 "finite level")
        if times and not t > times[-1]:
            raise ParameterError(f"{what}: the times must increase ({times[-1]:g} then {t:g})")
        times.append(t)
        levels.append(lv)
    if len(times) > MAX_STEPS:
        raise ParameterError(f"{what}: {len(times)} steps, at most {MAX_STEPS}")
    return tuple(times), tuple(levels)


@dataclass(frozen=True)
class StepsCommand:
    """A piecewise-constant command: ``r(t) = levels[j]`` on ``[times[j], times[j+1])``, 0
    before ``times[0]`` (Khalil, Lecture 4, slide 3: a piecewise-continuous command).

    Its jumps are declared as switching functions (``t - t_j``), so the adaptive steps stop
    on them; after each jump the loop peaks and saturates again, as at ``t = 0``.

    Parameters
    ----------
    times : tuple of float, shape (k,)
        Increasing, >= 0.
    levels : tuple of float, shape (k,)
    """

    times: tuple[float, ...]
    levels: tuple[float, ...]

    value = staticmethod(_steps_value)
    switches = staticmethod(_steps_switches)

    def __post_init__(self):
        text = ",".join(f"{t!r}:{lv!r}" for t, lv in zip(self.times, self.levels))
        if len(self.times) != len(self.levels) or not len(self.times):
            raise ParameterError("a steps command needs as many levels as times (at least one)")
        times, levels = parse_steps(text)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "levels", levels)

    @classmethod
    def from_text(cls, text: str) -> StepsCommand:
        """From ``"t1:l1,t2:l2,.."`` (:func:`parse_steps`)."""
        return cls(*parse_steps(text))

    @property
    def param_names(self) -> tuple[str, ...]:
        k = len(self.times)
        return (tuple(f"time_{j + 1}" for j in range(k))
                + tuple(f"level_{j + 1}" for j in range(k)))

    def param_vector(self) -> np.ndarray:
        return np.array(self.times + self.levels, dtype=float)

    @property
    def n_switches(self) -> int:
        return len(self.times)

    def __call__(self, t: float) -> float:
        return float(_steps_value(float(t), self.param_vector()))


@dataclass(frozen=True)
class SineCommand:
    """``r(t) = amplitude sin(frequency t + phase) + offset``."""

    amplitude: float = 1.0
    frequency: float = 1.0
    phase: float = 0.0
    offset: float = 0.0

    value = staticmethod(_sine_value)
    param_names = ("amplitude", "frequency", "phase", "offset")

    def __post_init__(self):
        for f in self.param_names:
            finite_number(getattr(self, f), f"sine command {f}")

    def param_vector(self) -> np.ndarray:
        return finite_array([self.amplitude, self.frequency, self.phase, self.offset],
                            "sine command parameters")

    def __call__(self, t: float) -> float:
        return float(_sine_value(float(t), self.param_vector()))


@dataclass(frozen=True)
class MultiSineCommand:
    """``r(t) = offset + sum_j A_j sin(w_j t + phi_j)``: a command rich enough to excite
    several parameters (``k`` distinct frequencies are sufficiently rich of order ``2k``)."""

    amplitudes: tuple[float, ...]
    frequencies: tuple[float, ...]
    phases: tuple[float, ...] = ()
    offset: float = 0.0

    value = staticmethod(_multisine_value)

    def __post_init__(self):
        _multisine_init(self, "command")
        finite_number(self.offset, "command offset")

    @property
    def param_names(self) -> tuple[str, ...]:
        return _multisine_names(len(self.amplitudes))

    def param_vector(self) -> np.ndarray:
        return _multisine_vector(self)

    def __call__(self, t: float) -> float:
        return float(_multisine_value(float(t), self.param_vector()))


@dataclass(frozen=True)
class ConstantCommand:
    """``r(t) = value``."""

    value_: float = 0.0

    value = staticmethod(_constant_value)
    param_names = ("value",)

    def __post_init__(self):
        finite_number(self.value_, "constant command value")

    def param_vector(self) -> np.ndarray:
        return finite_array([self.value_], "constant command")

    def __call__(self, t: float) -> float:
        return float(self.value_)


@kernel
def _linear_model_rhs(t, x, r, p, dx):
    k = x.size
    for i in range(k - 1):
        dx[i] = x[i + 1]
    acc = p[k] * r
    for i in range(k):
        acc -= p[i] * x[k - 1 - i]
    dx[k - 1] = acc


@kernel
def _linear_model_signals(t, x, r, p, out):
    # out.size <= k + 1 is checked when the closed loop is built
    k = x.size
    acc = p[k] * r
    for i in range(k):
        if i < out.size:
            out[i] = x[i]
        acc -= p[i] * x[k - 1 - i]
    if out.size > k:
        out[k] = acc


@dataclass(frozen=True)
class LinearReferenceModel(_Reference):
    """Reference model ``y_r^(k) + a_1 y_r^(k-1) + ... + a_k y_r = b0 r(t)``.

    States ``(y_r, ..., y_r^(k-1))``; it provides ``y_r`` up to ``y_r^(k)`` (the last
    algebraically from ``r``). For Example 1, ``den = (2 zeta omega, omega^2)`` and
    ``gain = omega^2`` (unit DC gain), see :meth:`second_order`.

    Parameters
    ----------
    den : tuple of float, shape (k,)
        Hurwitz coefficients ``a_1..a_k``.
    gain : float
        ``b0``.
    command : SineCommand, MultiSineCommand, ConstantCommand or StepsCommand
    x0 : tuple of float, shape (k,)
    """

    den: tuple[float, ...]
    gain: float
    command: object
    x0: tuple[float, ...] = ()
    name: str = "reference"

    rhs = staticmethod(_linear_model_rhs)
    signals = staticmethod(_linear_model_signals)

    def __post_init__(self):
        finite_number(self.gain, "reference-model gain b0")
        if not (hasattr(self.command, "value") and hasattr(self.command, "param_vector")):
            raise ParameterError(f"reference-model command must be a command object "
                                 f"(SineCommand, ConstantCommand, ...), got {self.command!r}")
        den = as_tuple(check_hurwitz(self.den, "reference-model denominator"))
        object.__setattr__(self, "den", den)
        x0 = finite_array(self.x0 if len(self.x0) else np.zeros(len(den)),
                          "reference-model initial state", len(den))
        object.__setattr__(self, "x0", tuple(x0))

    @classmethod
    def second_order(cls, zeta: float, omega: float, command, x0=(0.0, 0.0)):
        """``G_m = omega^2 / (s^2 + 2 zeta omega s + omega^2)`` (slide 26)."""
        finite_number(zeta, "reference-model zeta")
        finite_number(omega, "reference-model omega", positive=True)
        return cls((2 * zeta * omega, omega**2), omega**2, command, tuple(x0))

    @property
    def order(self) -> int:
        return len(self.den)

    @property
    def max_derivative(self) -> int:
        return self.order

    @property
    def states(self) -> tuple[str, ...]:
        return tuple("yr" if i == 0 else f"yr_d{i}" for i in range(self.order))

    def param_vector(self) -> np.ndarray:
        return np.array(self.den + (self.gain,), dtype=float)

    @property
    def ref_param_names(self) -> tuple[str, ...]:
        return tuple(f"a_{i + 1}" for i in range(self.order)) + ("b0",)

    def evaluate(self, t: float, x, n: int) -> np.ndarray:
        """Checked ``Y_R`` at ``(t, x)``, shape (n+1,)."""
        if n > self.max_derivative:
            raise ParameterError(f"this reference model provides derivatives up to "
                                 f"{self.max_derivative}, {n} requested")
        x = finite_array(x, "reference state", self.order)
        out = np.empty(n + 1)
        _linear_model_signals(float(t), x, self.command(t), self.param_vector(), out)
        return out


@kernel
def _sinusoid_rhs(t, x, r, p, dx):
    pass


@kernel
def _sinusoid_signals(t, x, r, p, out):
    # y_r = A sin(w t + phi) + offset; the k-th derivative is A w^k sin(w t + phi + k pi/2).
    a, w, ph = p[0], p[1], p[2]
    for k in range(out.size):
        out[k] = a * w**k * math.sin(w * t + ph + 0.5 * math.pi * k)
    out[0] += p[3]


@dataclass(frozen=True)
class SinusoidReference(_Reference):
    """``y_r(t) = amplitude sin(frequency t + phase) + offset`` with exact derivatives."""

    amplitude: float = 1.0
    frequency: float = 1.0
    phase: float = 0.0
    offset: float = 0.0

    rhs = staticmethod(_sinusoid_rhs)
    signals = staticmethod(_sinusoid_signals)
    command = None
    x0: tuple[float, ...] = ()
    states: tuple[str, ...] = ()
    max_derivative = 10**6
    name: str = "reference"

    ref_param_names = ("amplitude", "frequency", "phase", "offset")

    def __post_init__(self):
        for f in self.ref_param_names:
            finite_number(getattr(self, f), f"sinusoid reference {f}")
        if len(self.states) or len(self.x0):
            raise ParameterError("a sinusoid reference has no states")

    def param_vector(self) -> np.ndarray:
        return finite_array([self.amplitude, self.frequency, self.phase, self.offset],
                            "sinusoid reference parameters")

    def evaluate(self, t: float, x=(), n: int = 0) -> np.ndarray:
        out = np.empty(n + 1)
        _sinusoid_signals(float(t), np.empty(0), 0.0, self.param_vector(), out)
        return out


@kernel
def _multisine_signals(t, x, r, p, out):
    # y_r = offset + sum_j A_j sin(w_j t + phi_j); p = [offset, A_1, w_1, phi_1, A_2, ...]
    for k in range(out.size):
        out[k] = 0.0
    for j in range((p.size - 1) // 3):
        a, w, ph = p[1 + 3 * j], p[2 + 3 * j], p[3 + 3 * j]
        for k in range(out.size):
            out[k] += a * w**k * math.sin(w * t + ph + 0.5 * math.pi * k)
    out[0] += p[0]


@dataclass(frozen=True)
class MultiSineReference(_Reference):
    """``y_r(t) = offset + sum_j A_j sin(w_j t + phi_j)`` with exact derivatives of any order.

    A sum of ``k`` sinusoids of distinct nonzero frequencies is sufficiently rich of order
    ``2k``; use it when one sinusoid does not excite every parameter (slides 17-20).

    Parameters
    ----------
    amplitudes, frequencies : tuple of float, shape (k,)
    phases : tuple of float, shape (k,), optional
    offset : float
    """

    amplitudes: tuple[float, ...]
    frequencies: tuple[float, ...]
    phases: tuple[float, ...] = ()
    offset: float = 0.0

    rhs = staticmethod(_sinusoid_rhs)
    signals = staticmethod(_multisine_signals)
    command = None
    x0: tuple[float, ...] = ()
    states: tuple[str, ...] = ()
    max_derivative = 10**6
    name: str = "reference"

    def __post_init__(self):
        _multisine_init(self, "reference")
        finite_number(self.offset, "reference offset")

    @property
    def ref_param_names(self) -> tuple[str, ...]:
        return _multisine_names(len(self.amplitudes))

    def param_vector(self) -> np.ndarray:
        return _multisine_vector(self)

    def evaluate(self, t: float, x=(), n: int = 0) -> np.ndarray:
        out = np.empty(n + 1)
        _multisine_signals(float(t), np.empty(0), 0.0, self.param_vector(), out)
        return out
