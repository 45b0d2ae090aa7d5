"""The component contract: what every block of a closed loop declares, and the kernels it brings.

A closed loop (:class:`adaptctl.sim.ClosedLoop`) is a set of components. It knows nothing
about what they compute: it reads their :class:`Declaration` (states, parameters, the
signals they write, the kernel calls that compute them and the signals those calls read),
orders the calls by data dependence, lays out one state vector, one parameter vector and one
signal buffer, and generates the glue that calls the kernels (cf. python-control's named
``inputs/outputs/states`` and ``interconnect``; scipy's ``OdeSolver`` implementer checklist).

Implementer's checklist (one line per item; checked when the loop is built)
--------------------------------------------------------------------------
1. Subclass :class:`Component`; set the class attribute ``kind`` (see :data:`KINDS`) and give
   the instance a ``name`` (unique in the loop; it prefixes the parameter names).
2. ``declare(context) -> Declaration``. ``context`` is a read-only mapping the loop's assembler
   passes to every component (the Khalil assembly passes ``n`` and ``m``); do not keep it.
3. ``Declaration.states``: the recorded names of the component's states (e.g. ``e_hat.1``),
   with ``x0``, their initial values (same length).
4. ``Declaration.params``: :class:`ParamGroup` blocks. A parameter's public name is
   ``<component name>.<local name>`` (``observer.eps``); local names are unique in a
   component. Values are floats; the loop concatenates all blocks into one flat array.
   Declare each entry's range (``ranges={"eps": POSITIVE}``, :class:`ParamRange`) and the
   pairs that must be ordered (``ordered=(("lo.a", "hi.a"),)``): a value set by name after
   the build (``loop.params``, ``--set observer.eps=...``) is checked against them.
5. ``Declaration.signals``: the :class:`Signal` s the component writes, each a scalar
   (``shape=None``) or a vector (``shape=k``), either in the loop's signal buffer or a *view*
   (``source``) of the component's own state (``"x"``, ``"x[i]"``, ``"x[i:j]"``) or of another
   of its own signals (``"ce[1]"``, ``"ce[2:4]"``). A signal name is global in the loop: exactly
   one component writes it.
6. ``Declaration.calls``: :class:`Call` s of module-level ``@njit`` kernels. Each argument is
   one of ``"t"``; ``"x"`` / ``"dx"`` (own state / own derivative, arrays); ``"p"`` or
   ``"p.<group>"`` (own parameters, arrays); ``"<signal>"`` (read: a float for a scalar signal,
   an array view for a vector); ``"out:<signal>"`` (write an own vector signal in place);
   ``"dx:<component>"`` (add into another component's derivative; runs after that component's
   own ``dx`` call); a numeric literal; ``"empty"`` (an empty float array, for an array
   argument a kernel does not use in this loop). ``returns="<signal>"`` stores a kernel's float return
   value in an own scalar signal. ``guard="<param>"`` runs the call only while that parameter
   is non-zero (its signals are 0 otherwise), so an unused feature costs nothing.
7. A component with states has exactly one call taking ``"dx"``; it must write every entry
   (or, for discrete states, none: item 11).
8. Kernels must accept the declared arguments: the loop checks the arity by inspection when it
   is built, and the types when it is first compiled; a failure is an :class:`AdaptctlError`
   naming the component and the call.
9. ``Declaration.state_feedback``: ``{signal: substitute}``, reads swapped in the explicit
   state-feedback mode (the Khalil controller reads ``e_hat`` in output feedback and the true
   error ``e`` in state feedback).
10. Output feedback is enforced by the loop: a signal is *privileged* if a plant writes it and
    does not declare it ``measured``, or if a call that reads a privileged signal writes it. In
    output feedback no ``controller``, ``observer``, ``law`` or ``approximator`` reads one.
11. Sampled data: ``Call(..., at="sample")`` runs only at the sampling instants
    ``t_k = t_0 + k Ts`` (``Ts`` is the loop's ``period`` parameter, see
    :class:`~adaptctl.sim.ClosedLoop`), in data-dependence order, after the continuous
    signals are evaluated at ``(t_k, x(t_k))``. Its arguments follow item 6, except that
    ``dx`` / ``dx:<c>`` are refused and that it writes states, never the signal buffer: ``x``
    is writable (the component's own states, updated in place), and ``out:<signal>`` /
    ``returns=`` name views of the component's own state. The argument ``"Ts"`` (any call)
    passes the period as a float. A component with states, no ``dx`` call and a sample call
    that updates them has *discrete* states: held between samples, derivative 0 (the glue
    writes the zeros; nothing may add into it with ``dx:<c>``). ``Call(..., held=(name,))``
    reads the signal ``name`` as it was held before this instant: the call runs before
    the sample calls that update it (a discrete adaptive law driven by the regressor of the
    previous sample, while the controller reads the estimate the law just updated).
12. Optional: ``fastest_rate(block) -> float``, the fastest time constant's inverse (rad/s)
    given the component's flat parameter block; fixed-step integration takes its default
    step from the loop's maximum.
13. Components are immutable (frozen dataclasses); they pickle with their kernels by
    reference (module and name; a kernel in a generated module travels with the module's
    source), so a loop simulates in another process bit for bit (:mod:`adaptctl.sim.kernels`).
14. Optional: ``Declaration.switches``, a :class:`Switches` kernel writing ``n`` switching
    functions whose sign changes mark where the component's vector field is not smooth (a
    saturation's level, a projection's edges). Its arguments follow item 6 (reads only: no
    ``dx``, ``dx:<c>`` or ``out:``), and the kernel takes the output array ``g`` (``n``
    entries) as one more, last, argument. Adaptive steps are then tested for a sign change
    at interior points of their dense output and retried up to it (see
    :func:`adaptctl.sim.simulate`, ``locate_switches``). A switch kernel may read any
    signal, privileged ones included: the integrator evaluates it, not the controller.
"""

from __future__ import annotations

import math
import re
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from adaptctl.errors import ParameterError
from adaptctl.sim.kernels import KernelPickle

#: Component kinds. The loop treats them alike except for the output-feedback check (item 10).
KINDS = ("plant", "reference", "observer", "controller", "law", "approximator", "disturbance",
         "noise", "monitor", "system")

#: When a call runs: in the vector field, or at the sampling instants only (item 11).
CALL_TIMES = ("continuous", "sample")

#: Kinds that must not read privileged (plant-state) signals in output feedback.
OUTPUT_FEEDBACK_KINDS = frozenset({"controller", "observer", "law", "approximator"})

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_LOCAL = re.compile(r"^[A-Za-z_][A-Za-z0-9_.]*$")
_SOURCE = re.compile(r"^(?P<base>[A-Za-z_][A-Za-z0-9_]*)(\[(?P<a>\d+)(?P<colon>:(?P<b>\d+))?\])?$")


@dataclass(frozen=True)
class Signal:
    """A named signal a component writes.

    Parameters
    ----------
    name : str
        The wiring name (an identifier), global in the loop: ``"y"``, ``"YR"``, ``"e_hat"``.
    shape : int or None
        ``None`` for a scalar (passed to kernels as a float), ``k >= 0`` for a vector of ``k``
        entries (passed as an array view, even when ``k == 1``).
    labels : tuple of str
        Recorded names, one per entry (``("yr.d0", "yr.d1")``); default ``name`` for a scalar
        and ``name.1 .. name.k`` for a vector. A view of the component's states defaults to
        the state labels.
    source : str, optional
        ``None``: the signal has its own place in the signal buffer. Otherwise a view:
        ``"x"``, ``"x[i]"`` or ``"x[i:j]"`` of the component's state, or ``"<signal>[i]"`` /
        ``"<signal>[i:j]"`` of another of its own buffered signals.
    measured : bool
        Only for plants: the signal is a measurement, readable in output feedback.
    """

    name: str
    shape: int | None = None
    labels: tuple[str, ...] = ()
    source: str | None = None
    measured: bool = False

    def __post_init__(self):
        if not (isinstance(self.name, str) and _NAME.match(self.name)):
            raise ParameterError(f"signal name {self.name!r} is not an identifier")
        if self.shape is not None and not (isinstance(self.shape, (int, np.integer))
                                           and self.shape >= 0):
            raise ParameterError(f"signal {self.name}: shape must be None (scalar) or an "
                                 f"integer >= 0, got {self.shape!r}")
        object.__setattr__(self, "labels", tuple(self.labels))

    @property
    def width(self) -> int:
        return 1 if self.shape is None else int(self.shape)


@dataclass(frozen=True)
class ParamRange:
    """The values one parameter may take: bounds (inclusive, or strict), a whole number.

    Every value is also finite. A loop checks the range whenever the parameter is set by
    name after the components were built (``loop.params(**{"observer.eps": ...})``,
    ``--set observer.eps=...``, a sweep over it), since such a value bypasses the
    component's own checks.

    Parameters
    ----------
    lo, hi : float, optional
        Bounds; ``None``: unbounded on that side.
    lo_open, hi_open : bool
        The bound itself is excluded (``lo = 0, lo_open = True``: ``> 0``).
    integer : bool
        The value must be a whole number.
    why : str
        What the range protects, shown with a refusal (``"Omega's edges"``).
    """

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False
    why: str = ""

    def text(self, name: str = "x") -> str:
        """The range in words: ``"observer.eps >= 1e-12"``, ``"0 <= noise.seed < 2.147e+09,
        a whole number"``; ``"NAME finite"`` when unbounded."""
        lo_op, hi_op = ("<" if self.lo_open else "<="), ("<" if self.hi_open else "<=")
        if self.lo is not None and self.hi is not None:
            out = f"{self.lo:g} {lo_op} {name} {hi_op} {self.hi:g}"
        elif self.lo is not None:
            out = f"{name} {lo_op.replace('<', '>')} {self.lo:g}"
        elif self.hi is not None:
            out = f"{name} {hi_op} {self.hi:g}"
        else:
            out = f"{name} finite"
        return out + (", a whole number" if self.integer else "")

    def contains(self, value: float) -> bool:
        v = float(value)
        if not math.isfinite(v):
            return False
        if self.lo is not None and not (v > self.lo if self.lo_open else v >= self.lo):
            return False
        if self.hi is not None and not (v < self.hi if self.hi_open else v <= self.hi):
            return False
        return not self.integer or v == math.floor(v)

    def check(self, name: str, value: float, where: str = "") -> float:
        """``float(value)`` if it lies in the range.

        Raises
        ------
        ParameterError
            Naming the parameter, the value and the range (``where``: who declared it).
        """
        v = float(value)
        if not self.contains(v):
            why = f" ({self.why})" if self.why else ""
            raise ParameterError(f"{name} = {v:g} is out of range: need {self.text(name)}{why}",
                                 hint=f"declared by {where}" if where else "")
        return v


#: Common ranges: ``> 0``, ``>= 0``.
POSITIVE = ParamRange(lo=0.0, lo_open=True)
NONNEGATIVE = ParamRange(lo=0.0)


@dataclass(frozen=True)
class ParamGroup:
    """A block of a component's parameters.

    Parameters
    ----------
    name : str
        Group name, used in call arguments as ``"p.<name>"`` (``""``: the whole block is
        addressed as ``"p"`` only).
    names : tuple of str
        Local parameter names (unique within the component).
    values : tuple of float
        Default values, same length.
    ranges : mapping local name -> ParamRange, optional
        The values each entry may take (entries not named: any finite value). Stored as a
        tuple of ``(name, range)`` pairs.
    ordered : tuple of (str, str), optional
        Pairs ``(a, b)`` of local names of this group that must satisfy ``a < b`` (a set's
        lower and upper edges).
    """

    name: str
    names: tuple[str, ...]
    values: tuple[float, ...]
    ranges: Mapping[str, ParamRange] | tuple = ()
    ordered: tuple[tuple[str, str], ...] = ()

    def __post_init__(self):
        names = tuple(self.names)
        vals = np.asarray(self.values, dtype=float).ravel()
        if len(names) != vals.size:
            raise ParameterError(f"parameter group {self.name!r}: {len(names)} names for "
                                 f"{vals.size} values")
        for n in names:
            if not (isinstance(n, str) and _LOCAL.match(n)):
                raise ParameterError(f"parameter name {n!r} is not a dotted identifier")
        ranges = tuple(dict(self.ranges).items())
        ordered = tuple((str(a), str(b)) for a, b in self.ordered)
        for n, r in ranges:
            if n not in names or not isinstance(r, ParamRange):
                raise ParameterError(f"parameter group {self.name!r}: range for {n!r} must "
                                     "name one of its parameters and be a ParamRange",
                                     hint="names: " + ", ".join(names))
        for pair in ordered:
            if any(n not in names for n in pair):
                raise ParameterError(f"parameter group {self.name!r}: ordered pair {pair} "
                                     "must name two of its parameters")
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "values", tuple(float(v) for v in vals))
        object.__setattr__(self, "ranges", ranges)
        object.__setattr__(self, "ordered", ordered)

    def range_of(self, name: str) -> ParamRange | None:
        """The declared range of the local name ``name`` (``None``: any finite value)."""
        return dict(self.ranges).get(name)


@dataclass(frozen=True)
class Call(KernelPickle):
    """One kernel call of a component, with its arguments named by the contract.

    Parameters
    ----------
    kernel : numba dispatcher
        A module-level ``@njit`` function.
    args : tuple of str
        See item 6 of the module docstring.
    returns : str, optional
        An own scalar signal receiving the kernel's return value.
    guard : str, optional
        Local name of one of the component's parameters; the call runs only while it is != 0.
    at : {"continuous", "sample"}
        ``"continuous"``: part of the vector field (every stage of every step).
        ``"sample"``: only at the sampling instants ``t_0 + k Ts``; it updates states in
        place (item 11 of the module docstring).
    held : tuple of str
        Signal arguments a sample call reads as held before this instant's updates: it runs
        before the sample calls that write them (item 11).
    """

    kernel: object
    args: tuple[str, ...]
    returns: str | None = None
    guard: str | None = None
    at: str = "continuous"
    held: tuple[str, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "args", tuple(self.args))
        object.__setattr__(self, "held", tuple(self.held))
        if self.at not in CALL_TIMES:
            raise ParameterError(f"Call.at must be 'continuous' or 'sample', got {self.at!r}")
        bad = [h for h in self.held if h not in self.args]
        if bad:
            raise ParameterError(f"Call.held names {bad[0]!r}, which is not one of the call's "
                                 f"arguments {self.args}")
        if self.held and self.at != "sample":
            raise ParameterError("Call.held is for sample calls (at='sample'): a continuous "
                                 "call always reads the present value")

    @property
    def sampled(self) -> bool:
        return self.at == "sample"


@dataclass(frozen=True)
class TimeEvents:
    """Instants ``t = k / rate`` (k = 1, 2, ...) where a component's output jumps.

    A held input (measurement noise at a sensor's rate, a zero-order-hold command) makes the
    vector field piecewise smooth in time. An adaptive step that straddles a jump fails and
    is retried smaller until it has located it; with the jumps declared, the driver ends
    steps exactly on them instead, evaluates the last stages of such a step at the left
    limit, and restarts from the right limit (Hairer, Norsett, Wanner I, II.6, "discontinuous
    right-hand sides": integrate piecewise between the jumps).

    Parameters
    ----------
    rate : str
        The local name of the parameter holding the rate (per second, > 0).
    active : tuple of str
        Local parameter names: the events exist while any of them is non-zero (e.g. the
        noise's ``std`` and ``bound``); empty: always. Zero noise costs no steps.
    """

    rate: str
    active: tuple[str, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "active", tuple(self.active))


@dataclass(frozen=True)
class Switches(KernelPickle):
    """The switching functions of a component: where its vector field has a kink.

    A saturation ``sat(v / S)`` has a kink where ``|v| = S``, a parameter projection where
    the estimate crosses its set's edges and, outside the set, where the update's sign
    changes. An adaptive step across such a point is accurate only to low order there, and
    its error estimate can miss it: a step long enough to span a short excursion (a pulse
    of the regressor) with no stage inside it loses the excursion whole. With the switching
    functions declared, the integrator tests every accepted step for a sign change of any
    of them at interior points of its dense output, locates the first by bisection and
    retries the step up to just past it (event location; Hairer, Norsett, Wanner I, II.6,
    "discontinuous right-hand sides"; Shampine and Thompson, "Event location for ordinary
    differential equations", Comput. Math. Appl. 39, 2000).

    Parameters
    ----------
    kernel : numba dispatcher
        A module-level ``@njit`` function ``kernel(*args, g)`` writing all of ``g[0:n]``
        (an entry left unwritten stays 0 and never changes sign); the sign
        of ``g[i]`` (``> 0`` or not) is what is tested, so a function that is 1 where it
        does not matter (e.g. a projection's update sign while the estimate is inside its
        set) costs no located crossings.
    args : tuple of str
        The arguments before ``g``, as for :class:`Call` (item 6 of the module docstring),
        reads only.
    n : int
        How many switching functions (``>= 1``).
    """

    kernel: object
    args: tuple[str, ...]
    n: int

    def __post_init__(self):
        object.__setattr__(self, "args", tuple(self.args))
        if not (isinstance(self.n, (int, np.integer)) and not isinstance(self.n, bool)
                and self.n >= 1):
            raise ParameterError(f"Switches.n must be an integer >= 1, got {self.n!r}")
        object.__setattr__(self, "n", int(self.n))
        bad = [a for a in self.args
               if a == "dx" or a.startswith(("dx:", "out:"))]
        if bad:
            raise ParameterError(f"a switching-function kernel only reads; argument "
                                 f"{bad[0]!r} writes",
                                 hint="its output is the array g, passed as its last "
                                 "argument (not declared in args)")


@dataclass(frozen=True)
class Declaration:
    """Everything a component tells the loop (see the module docstring's checklist).

    Attributes
    ----------
    states : tuple of str, shape (nx_c,)
    x0 : tuple of float, shape (nx_c,)
    params : tuple of ParamGroup
    signals : tuple of Signal
    calls : tuple of Call
    state_feedback : mapping signal -> signal
    bounds : tuple of float, shape (nx_c,), optional
        The run stops when ``|x_i|`` exceeds its bound (default: the simulator's).
    time_events : TimeEvents, optional
        The vector field jumps at the instants ``k / rate`` (a held input, e.g. sensor
        noise): adaptive steps stop on them instead of failing across them.
    switches : Switches, optional
        Where the component's vector field has kinks (item 14): adaptive steps are retried
        up to a sign change of these functions instead of stepping across it.
    """

    states: tuple[str, ...] = ()
    x0: tuple[float, ...] = ()
    params: tuple[ParamGroup, ...] = ()
    signals: tuple[Signal, ...] = ()
    calls: tuple[Call, ...] = ()
    state_feedback: Mapping[str, str] = field(default_factory=dict)
    bounds: tuple[float, ...] | None = None
    time_events: TimeEvents | None = None
    switches: Switches | None = None

    def __post_init__(self):
        object.__setattr__(self, "states", tuple(self.states))
        if self.switches is not None and not isinstance(self.switches, Switches):
            raise ParameterError(f"Declaration.switches must be a Switches, got "
                                 f"{type(self.switches).__name__}")
        if self.time_events is not None:
            names = {n for g in self.params for n in g.names}
            te = self.time_events
            for n in (te.rate, *te.active):
                if n not in names:
                    raise ParameterError(f"time_events names {n!r}, which is not one of the "
                                         "component's parameters",
                                         hint="parameters: " + ", ".join(sorted(names)))
        x0 = np.asarray(self.x0, dtype=float).ravel()
        if x0.size != len(self.states):
            raise ParameterError(f"{len(self.states)} states declared with {x0.size} initial "
                                 "values")
        object.__setattr__(self, "x0", tuple(float(v) for v in x0))
        object.__setattr__(self, "params", tuple(self.params))
        object.__setattr__(self, "signals", tuple(self.signals))
        object.__setattr__(self, "calls", tuple(self.calls))
        object.__setattr__(self, "state_feedback", dict(self.state_feedback))

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(n for g in self.params for n in g.names)


class Component(KernelPickle, ABC):
    """Base class of every closed-loop component (see the module docstring's checklist).

    Subclasses are frozen dataclasses with a ``name`` field; they set ``kind``. Kernels in
    their fields travel by reference (module, name) when pickled, never as code objects.
    """

    kind: ClassVar[str] = "system"
    name: str

    @abstractmethod
    def declare(self, context: Mapping[str, object]) -> Declaration:
        """The component's states, parameters, signals and kernel calls."""

    def fastest_rate(self, block: np.ndarray) -> float:
        """Inverse of the fastest time constant (rad/s) for the parameter block; 0: none."""
        return 0.0


def parse_source(source: str) -> tuple[str, int | None, int | None, bool]:
    """``"x[2:4]" -> ("x", 2, 4, False)``; ``"ce[1]" -> ("ce", 1, 2, True)``; ``"x" -> ("x", None, None, False)``.

    The last item is true for a single-entry index (a scalar view).
    """
    m = _SOURCE.match(source or "")
    if m is None:
        raise ParameterError(f"signal source {source!r} is not 'name', 'name[i]' or 'name[i:j]'")
    base = m.group("base")
    if m.group("a") is None:
        return base, None, None, False
    a = int(m.group("a"))
    if m.group("colon"):
        return base, a, int(m.group("b")), False
    return base, a, a + 1, True


def is_number(text: str) -> bool:
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


def check_name(name: object, what: str) -> str:
    if not (isinstance(name, str) and _NAME.match(name)):
        raise ParameterError(f"{what} name {name!r} is not an identifier",
                             hint="use letters, digits and underscores")
    return name


def labels_for(sig: Signal, state_labels: Sequence[str] = ()) -> tuple[str, ...]:
    """Recorded labels of a signal (explicit, or the defaults of :class:`Signal`)."""
    if sig.labels:
        if len(sig.labels) != sig.width:
            raise ParameterError(f"signal {sig.name}: {len(sig.labels)} labels for "
                                 f"{sig.width} entries")
        return sig.labels
    if state_labels:
        return tuple(state_labels)
    if sig.shape is None:
        return (sig.name,)
    return tuple(f"{sig.name}.{i + 1}" for i in range(sig.width))
