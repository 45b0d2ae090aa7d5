"""The wiring pass: components in, a plan out.

:func:`build_plan` reads the components' declarations (see :mod:`adaptctl.sim.contract`) and
fixes, once per structure, everything a printer needs to turn the loop into code and a user
needs to read it, as a plain value (:class:`Plan`: tuples, strings, numbers and
:class:`~adaptctl.sim.kernels.KernelRef` s; it pickles, compares and prints):

- the state vector ``x``: the components' states, in the order the components are given;
- the parameter vector ``p``: their parameter groups, in the same order; every entry has a
  public name ``<component>.<local name>``;
- the signal buffer ``sig``: one slot per buffered signal entry; views of states and of
  other signals cost nothing;
- the switching functions ``g`` (item 14 of the contract), in component order;
- the order of the kernel calls: a topological order of their data dependences (a call runs
  after the calls writing what it reads); a cycle is an algebraic loop and is refused. Each
  call's arguments are resolved to places in ``t, x, dx, p, sig, g`` (:class:`Arg`), and
  each call knows which of the glue's functions run it (:attr:`PlannedCall.functions`):
  ``deriv`` (the calls the derivative depends on: every stage), ``signals`` (the calls the
  signals depend on: the save points), ``switches`` (the calls the switching functions read)
  and ``eval`` (every call);
- sampled data (item 11): the sample calls in the order they run, where every call must run
  again before one of them (:attr:`PlannedCall.refresh`), the flat index of the period;
- the time events (a component's ``TimeEvents``), the roles (each component's kind), what
  each component reads and writes, and the checks' results (the privileged signals).

Checks, each an :class:`~adaptctl.errors.AdaptctlError` naming the component and the
signal: duplicate names, a signal read that nobody writes, two writers of one signal, a
kernel whose arity differs from its declared arguments, a component with states but no
derivative, and, in output feedback, a controller, observer, law or approximator reading a
privileged signal (one derived from an unmeasured plant state). For sampled data: a sample
call taking ``dx``, writing the signal buffer or forming a cycle with another sample call,
sample calls without a ``period``, a ``period`` naming no parameter, ``"Ts"`` in a loop
without a period, and ``dx:<c>`` into discrete states.

The printers (:mod:`adaptctl.sim.printers`) turn a plan into source; nothing here prints
code.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

from adaptctl.errors import ParameterError
from adaptctl.sim.contract import (
    OUTPUT_FEEDBACK_KINDS,
    Call,
    Component,
    Declaration,
    check_name,
    is_number,
    labels_for,
    parse_source,
)
from adaptctl.sim.kernels import KernelRef, kernel_ref

FEEDBACK_MODES = ("output", "state")

#: The glue's functions (see :attr:`PlannedCall.functions`).
FUNCTIONS = ("deriv", "signals", "switches", "eval")


@dataclass(frozen=True)
class SignalSlot:
    """Where a signal lives: ``buffer`` is ``"sig"`` or ``"x"``; ``[start, stop)``; scalar or not."""

    name: str
    owner: str
    buffer: str
    start: int
    stop: int
    scalar: bool
    labels: tuple[str, ...]
    privileged: bool = False

    def expr(self) -> str:
        """The buffer expression: ``sig[i]`` or ``x[a:b]``."""
        if self.scalar:
            return f"{self.buffer}[{self.start}]"
        return f"{self.buffer}[{self.start}:{self.stop}]"


@dataclass(frozen=True)
class Arg:
    """One resolved kernel argument: a float or an array view of one of the loop's buffers.

    ``buffer`` is ``"t"``, ``"num"`` (the number ``value``), ``"x"``, ``"dx"``, ``"p"``,
    ``"sig"``, ``"g"`` or ``"empty"`` (an empty float array); a ``scalar`` argument is the
    float ``buffer[start]``, any other the view ``buffer[start:stop]``. ``text`` is the
    argument as the component declared it.
    """

    text: str
    buffer: str
    start: int = 0
    stop: int = 0
    scalar: bool = False
    value: float = 0.0

    def __str__(self) -> str:
        if self.buffer == "t":
            return "t"
        if self.buffer == "num":
            return repr(self.value)
        if self.buffer == "empty":
            return "[]"
        if self.scalar:
            return f"{self.buffer}[{self.start}]"
        return f"{self.buffer}[{self.start}:{self.stop}]"


@dataclass(frozen=True)
class PlannedCall:
    """One kernel call with its arguments resolved.

    Attributes
    ----------
    component : str
    kernel : KernelRef
        The module-level kernel, by reference.
    args : tuple of Arg
    returns : Arg or None
        Where the kernel's float return value goes (a scalar signal, or for a sample call a
        scalar view of the component's state).
    guard : int or None
        Flat parameter index: the call is skipped while ``p[guard] == 0``, its outputs
        (``zeros``) set to 0.
    zeros : tuple of Arg
    functions : frozenset of str
        Which of the glue's functions (:data:`FUNCTIONS`) run it (continuous calls).
    state_free : bool
        It reads no state (only t, parameters, numbers and signals of such calls): a
        Jacobian column at the time of a full evaluation just before it reuses its values.
    refresh : bool
        A sample call before which every continuous call runs again (it reads a signal of
        a state that a sample call before it updated at the same instant).
    """

    component: str
    kernel: KernelRef
    args: tuple[Arg, ...]
    returns: Arg | None = None
    guard: int | None = None
    guard_name: str | None = None
    zeros: tuple[Arg, ...] = ()
    functions: frozenset = frozenset()
    state_free: bool = False
    sampled: bool = False
    refresh: bool = False

    def __str__(self) -> str:
        call = f"{self.kernel.module}.{self.kernel.name}({', '.join(map(str, self.args))})"
        if self.returns is not None:
            call = f"{self.returns} = {call}"
        if self.guard is not None:
            call += f"  [skipped while p[{self.guard}] = {self.guard_name} = 0]"
        return call


@dataclass(frozen=True)
class PlannedSwitches:
    """A component's switching-function kernel, writing ``g[start:stop]``."""

    component: str
    kernel: KernelRef
    args: tuple[Arg, ...]
    start: int
    stop: int


@dataclass(frozen=True)
class Role:
    """A component in the plan: its name, kind (its role), class and what it reads and writes."""

    name: str
    kind: str
    cls: str
    reads: tuple[str, ...]
    writes: tuple[str, ...]
    states: tuple[str, ...]
    params: tuple[str, ...]


@dataclass(frozen=True)
class Plan:
    """A closed loop's wiring, as a plain value (see the module docstring).

    Attributes
    ----------
    feedback : {"output", "state"}
    roles : tuple of Role
        The components in layout order.
    state_names, x0, bounds : tuple, shape (nx,)
    x_ranges : dict component -> (a, b)
        ``x[a:b]`` are the component's states.
    discrete : dict component -> (a, b)
        States updated only at the samples (derivative 0).
    held : tuple of int
        Indices of the states sample calls update.
    param_names, param_defaults : tuple, shape (np,)
    p_ranges : dict component -> (a, b)
    p_groups : dict component -> {group -> (a, b)}
    slots : dict signal -> SignalSlot
    nsig : int
        Entries of the signal buffer.
    labels : dict label -> (buffer, index)
        Every state and signal label.
    calls : tuple of PlannedCall
        The continuous calls, in the order they run.
    sample_calls : tuple of PlannedCall
        The sample calls, in the order they run at an instant.
    switches : tuple of PlannedSwitches
    nsw : int
    ts_index : int
        Flat index of the sampling period when the loop has sample calls, else -1.
    period_index : int
        Flat index of the period parameter (-1: none), for ``"Ts"`` arguments.
    event_rate : int
        Flat index of the time events' rate (-1: none).
    event_active : tuple of int
        Flat indices of the parameters that switch the events on (empty: always on).
    privileged : frozenset of str
        Signals derived from an unmeasured plant state (item 10 of the contract).
    """

    feedback: str
    roles: tuple[Role, ...]
    state_names: tuple[str, ...]
    x0: tuple[float, ...]
    bounds: tuple[float, ...]
    x_ranges: dict
    discrete: dict
    held: tuple[int, ...]
    param_names: tuple[str, ...]
    param_defaults: tuple[float, ...]
    p_ranges: dict
    p_groups: dict
    slots: dict
    nsig: int
    labels: dict
    calls: tuple[PlannedCall, ...]
    sample_calls: tuple[PlannedCall, ...]
    switches: tuple[PlannedSwitches, ...]
    nsw: int
    ts_index: int
    period_index: int
    event_rate: int = -1
    event_active: tuple[int, ...] = ()
    privileged: frozenset = field(default_factory=frozenset)

    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def np(self) -> int:
        return len(self.param_names)

    @property
    def kernels(self) -> tuple[KernelRef, ...]:
        """Every kernel the glue calls, once each, in the order first called."""
        seen = []
        for c in self.calls + self.sample_calls:
            if c.kernel not in seen:
                seen.append(c.kernel)
        for s in self.switches:
            if s.kernel not in seen:
                seen.append(s.kernel)
        return tuple(seen)

    def role(self, kind: str) -> tuple[Role, ...]:
        """The components of one kind (``"observer"``, ``"law"``, ...)."""
        return tuple(r for r in self.roles if r.kind == kind)

    def __str__(self) -> str:
        rows = [f"closed loop ({self.feedback} feedback): {self.nx} states, "
                f"{len(self.param_names)} parameters, {self.nsig} signal entries, "
                f"{self.nsw} switching functions"
                + (f", sampled (Ts = p[{self.ts_index}] = {self.param_names[self.ts_index]})"
                   if self.ts_index >= 0 else ""), "",
                "| component | kind | reads | writes | states | parameters |",
                "|---|---|---|---|---|---|"]
        for r in self.roles:
            a, b = self.x_ranges[r.name]
            pa, pb = self.p_ranges[r.name]
            rows.append(f"| `{r.name}` ({r.cls}) | {r.kind} | {', '.join(r.reads) or '-'} | "
                        f"{', '.join(r.writes) or '-'} | "
                        + (f"x[{a}:{b}]" if b > a else "-") + " | "
                        + (f"p[{pa}:{pb}]" if pb > pa else "-") + " |")
        rows += ["", "signals (sig = signal buffer, x = a view of the state):"]
        for s in self.slots.values():
            mark = " (privileged)" if s.privileged else ""
            rows.append(f"  {s.name:<18} {s.expr():<12} from {s.owner}{mark}")
        short = {"deriv": "D", "signals": "S", "switches": "W", "eval": "E"}
        rows += ["", "calls, in the order they run (D deriv, S signals, W switches, E eval; "
                 "* reused in Jacobian columns):"]
        for i, c in enumerate(self.calls):
            fn = "".join(short[f] for f in FUNCTIONS if f in c.functions)
            rows.append(f"  {i:>2} [{fn:<4}]{'*' if c.state_free else ' '} {c.component}: {c}")
        if self.sample_calls:
            rows += ["", "sample calls, at every t_0 + k Ts:"]
            for c in self.sample_calls:
                rows.append(f"     {'(after every call again) ' if c.refresh else ''}"
                            f"{c.component}: {c}")
        if self.switches:
            rows += ["", "switching functions:"]
            for s in self.switches:
                rows.append(f"  g[{s.start}:{s.stop}] {s.component}: {s.kernel.module}."
                            f"{s.kernel.name}({', '.join(map(str, s.args))})")
        if self.event_rate >= 0:
            rows += ["", f"time events at k / p[{self.event_rate}] "
                     f"({self.param_names[self.event_rate]})"]
        return "\n".join(rows)


# ------------------------------------------------------------------ the pass


def build_plan(components: Sequence[Component], feedback: str = "output",
               context: Mapping | None = None, period: str | None = None
               ) -> tuple[Plan, dict[str, Declaration]]:
    """Wire ``components`` (see the module docstring); return the plan and the declarations.

    Raises
    ------
    ParameterError
        For every check of the module docstring, naming the component and the signal.
    """
    comps = tuple(components)
    if feedback not in FEEDBACK_MODES:
        raise ParameterError(f"feedback must be 'output' or 'state', got {feedback!r}")
    if not comps:
        raise ParameterError("a closed loop needs at least one component")
    seen = set()
    for c in comps:
        if not isinstance(c, Component):
            raise ParameterError(f"{c!r} is not a Component",
                                 hint="subclass adaptctl.sim.contract.Component")
        check_name(getattr(c, "name", None), f"component {type(c).__name__}")
        if c.name in seen:
            raise ParameterError(f"two components are named {c.name!r}",
                                 hint="give each component a unique name=")
        seen.add(c.name)
    return _Wiring(comps, feedback, dict(context or {}), period).plan()


class _Wiring:
    """The steps of :func:`build_plan` over one set of components (used once)."""

    def __init__(self, comps, feedback, context, period):
        self.comps = comps
        self.feedback = feedback
        self.context = context
        self.period = period

    # -- the pass, step by step ---------------------------------------------------------
    def plan(self) -> tuple[Plan, dict[str, Declaration]]:
        self.declare()
        self.lay_out_states_and_params()
        self.lay_out_signals()
        self.collect_calls()
        order = self.order_calls()
        self.check_discrete_targets()
        period_index = self.period_index()
        sample_order, refresh, held = self.order_sample_calls(order)
        privileged = self.mark_privileged(order + sample_order)
        self.check_output_feedback(privileged)
        labels = self.labels()
        deps = [self.deps(name, call) for name, call in order]
        needed, sig_needed = _calls_needed(deps)
        switches, sw_needed = self.switch_layout(deps)
        free = self.state_free_calls(order, needed)
        every = frozenset(range(len(order)))
        calls = []
        for i, (name, call) in enumerate(order):
            fns = {"eval"}
            if i in needed:
                fns.add("deriv")
            if i in sig_needed:
                fns.add("signals")
            if i in sw_needed:
                fns.add("switches")
            calls.append(self.planned(name, call, frozenset(fns), state_free=i in free))
        assert set(range(len(order))) == every
        samples = tuple(replace(self.planned(name, call, frozenset(), sampled=True),
                                refresh=again)
                        for (name, call), again in zip(sample_order, refresh))
        planned_sw = tuple(
            PlannedSwitches(name, KernelRef.of(sw.kernel),
                            tuple(self.resolve(name, a) for a in sw.args), a0, b0)
            for name, sw, a0, b0 in switches)
        ev_rate, ev_active = self.time_events()
        roles = tuple(self.role(c) for c in self.comps)
        plan = Plan(
            feedback=self.feedback, roles=roles, state_names=tuple(self.state_names),
            x0=tuple(float(v) for v in self.x0), bounds=tuple(float(v) for v in self.bounds),
            x_ranges=self.x_ranges, discrete=self.discrete, held=held,
            param_names=tuple(self.pnames), param_defaults=tuple(float(v) for v in self.pvals),
            p_ranges=self.p_ranges, p_groups=self.p_groups, slots=self.slots, nsig=self.nsig,
            labels=labels, calls=tuple(calls), sample_calls=samples, switches=planned_sw,
            nsw=sum(b - a for _, _, a, b in switches),
            ts_index=period_index if sample_order else -1, period_index=period_index,
            event_rate=ev_rate, event_active=ev_active, privileged=frozenset(privileged))
        return plan, self.decls

    def declare(self):
        self.decls: dict[str, Declaration] = {}
        self.kinds = {}
        for c in self.comps:
            d = c.declare(dict(self.context))
            if not isinstance(d, Declaration):
                raise ParameterError(f"component {c.name!r}: declare() returned "
                                     f"{type(d).__name__}, not a Declaration")
            self.decls[c.name] = d
            self.kinds[c.name] = c.kind

    def lay_out_states_and_params(self):
        self.x_ranges, self.p_ranges, self.p_groups = {}, {}, {}
        self.state_names, self.x0, self.bounds, self.pnames, self.pvals = [], [], [], [], []
        for name, d in self.decls.items():
            a = len(self.state_names)
            self.state_names += d.states
            self.x0 += d.x0
            b = d.bounds if d.bounds is not None else (float("inf"),) * len(d.states)
            if len(b) != len(d.states):
                raise ParameterError(f"component {name!r}: {len(b)} bounds for "
                                     f"{len(d.states)} states")
            self.bounds += list(b)
            self.x_ranges[name] = (a, len(self.state_names))
            pa = len(self.pnames)
            groups = {}
            for g in d.params:
                ga = len(self.pnames)
                self.pnames += [f"{name}.{n}" for n in g.names]
                self.pvals += g.values
                if g.name in groups:
                    raise ParameterError(f"component {name!r}: two parameter groups named "
                                         f"{g.name!r}")
                groups[g.name] = (ga, len(self.pnames))
            self.p_ranges[name] = (pa, len(self.pnames))
            self.p_groups[name] = groups
        _unique(self.state_names, "state")
        _unique(self.pnames, "parameter")

    def lay_out_signals(self):
        slots: dict[str, SignalSlot] = {}
        nsig = 0
        for name, d in self.decls.items():
            own = {}
            for s in d.signals:
                if s.name in slots:
                    raise ParameterError(f"signal {s.name!r} is written by both "
                                         f"{slots[s.name].owner!r} and {name!r}")
                if s.measured and self.kinds[name] != "plant":
                    raise ParameterError(f"component {name!r}: only a plant declares measured "
                                         f"signals ({s.name})")
                if s.source is None:
                    slot = SignalSlot(s.name, name, "sig", nsig, nsig + s.width,
                                      s.shape is None, labels_for(s))
                    nsig += s.width
                else:
                    slot = self.view_slot(name, s, own)
                slots[s.name] = own[s.name] = slot
        self.slots, self.nsig = slots, nsig

    def view_slot(self, name, s, own) -> SignalSlot:
        base, i, j, one = parse_source(s.source)
        if base == "x":
            lo, hi = self.x_ranges[name]
            buf, start, stop = "x", lo, hi
            lab_src = self.state_names[lo:hi]
        elif base in own and own[base].buffer == "sig":
            buf, start, stop = "sig", own[base].start, own[base].stop
            lab_src = ()
        else:
            raise ParameterError(f"component {name!r}: signal {s.name} views "
                                 f"{s.source!r}, which is neither its state 'x' "
                                 "nor one of its buffered signals declared before")
        if i is not None:
            if j > stop - start:
                raise ParameterError(f"component {name!r}: signal {s.name} views "
                                     f"{s.source!r}, past the end ({stop - start} "
                                     "entries)")
            lab_src = lab_src[i:j] if lab_src else ()
            start, stop = start + i, start + j
        scalar = s.shape is None
        if scalar and stop - start != 1:
            raise ParameterError(f"component {name!r}: scalar signal {s.name} "
                                 f"views {stop - start} entries",
                                 hint="index one entry, e.g. 'x[0]'")
        if not scalar and stop - start != s.width:
            raise ParameterError(f"component {name!r}: signal {s.name} has shape "
                                 f"{s.shape} but views {stop - start} entries")
        return SignalSlot(s.name, name, buf, start, stop, scalar,
                          labels_for(s, lab_src if buf == "x" else ()))

    def collect_calls(self):
        slots, decls = self.slots, self.decls
        self.reads = {n: set() for n in decls}
        self.call_list, self.sample_list = [], []
        self.discrete = {}
        for name, d in decls.items():
            dx_calls = 0
            updates_x = False  # a sample call updates its states
            for call in d.calls:
                if not isinstance(call, Call):
                    raise ParameterError(f"component {name!r}: {call!r} is not a Call")
                kernel_ref(call.kernel, f"component {name!r} kernel")
                for a in call.args:
                    r = self.read_of(name, a)
                    if r is not None:
                        self.reads[name].add(r)
                if call.sampled:
                    bad = [a for a in call.args if a == "dx" or a.startswith("dx:")]
                    if bad:
                        raise ParameterError(
                            f"component {name!r}: the sample call {_kname(call.kernel)} takes "
                            f"{bad[0]!r}; a sample call updates states in place and writes no "
                            "derivative",
                            hint="pass 'x' (or out:/returns= naming views of its state), or "
                            "make it a continuous call (at='continuous')")
                    updates_x = updates_x or "x" in call.args or bool(_outputs(call))
                elif "dx" in call.args:
                    dx_calls += 1
                npar = _arity(call.kernel)
                if npar is not None and npar != len(call.args):
                    raise ParameterError(
                        f"component {name!r}: kernel {_kname(call.kernel)} takes {npar} "
                        f"arguments but the call declares {len(call.args)}: "
                        f"({', '.join(call.args)})")
                if call.guard is not None and call.guard not in d.param_names:
                    raise ParameterError(f"component {name!r}: guard {call.guard!r} is not one "
                                         "of its parameters")
                if call.returns is not None and not call.sampled:
                    self.check_returns(name, call)
                (self.sample_list if call.sampled else self.call_list).append((name, call))
            nxc = self.x_ranges[name][1] - self.x_ranges[name][0]
            if nxc and dx_calls == 0 and updates_x:
                self.discrete[name] = self.x_ranges[name]  # held between samples: dx = 0
            elif nxc and dx_calls != 1:
                raise ParameterError(f"component {name!r} has {nxc} states and {dx_calls} "
                                     "calls writing its derivative 'dx'; it needs exactly one",
                                     hint="or, for discrete states, none and a sample call "
                                     "(at='sample') that updates them")
        for name, rs in self.reads.items():
            for r in sorted(rs):
                if r not in slots:
                    raise ParameterError(
                        f"component {name!r} reads signal {r!r}, which no component writes",
                        hint="signals written: " + ", ".join(sorted(slots)))

    def check_returns(self, name, call):
        slots = self.slots
        sl = slots.get(call.returns)
        if sl is None or sl.owner != name or not sl.scalar or sl.buffer != "sig":
            raise ParameterError(f"component {name!r}: returns={call.returns!r} "
                                 "must name one of its own buffered scalar "
                                 "signals")
        # a returned value lives in a local until the glue's end, and the call
        # order sees only whole-signal writers: a reader of an enclosing vector
        # would get a stale entry, so such a target is refused
        inside = sorted(o for o, osl in slots.items()
                        if o != call.returns and osl.owner == name
                        and osl.buffer == "sig" and not osl.scalar
                        and osl.start <= sl.start < osl.stop)
        if inside:
            raise ParameterError(
                f"component {name!r}: returns={call.returns!r} names an entry of "
                f"its vector signal {inside[0]!r}; a returned value must be a "
                "signal of its own",
                hint=f"write {inside[0]!r} whole with an out:{inside[0]} argument, "
                f"or declare {call.returns!r} without source=")

    def check_discrete_targets(self):
        for name, call in self.call_list:
            for a in call.args:
                if a.startswith("dx:") and a[3:] in self.discrete:
                    raise ParameterError(f"component {name!r} adds into the derivative of "
                                         f"{a[3:]!r}, whose states are discrete (updated at the "
                                         "samples, derivative 0)")

    def check_output_feedback(self, privileged):
        slots = self.slots
        self.slots = {k: (replace(v, privileged=True) if k in privileged else v)
                      for k, v in slots.items()}
        if self.feedback != "output":
            return
        for name, rs in self.reads.items():
            if self.kinds[name] in OUTPUT_FEEDBACK_KINDS:
                bad = sorted(r for r in rs if r in privileged)
                if bad:
                    raise ParameterError(
                        f"output feedback: {self.kinds[name]} {name!r} reads {', '.join(bad)}, "
                        "derived from the plant's unmeasured state",
                        hint="read what is measured (e.g. y), or use feedback='state' "
                        "for the explicit comparison mode")

    def labels(self) -> dict:
        labels = {}
        for i, sname in enumerate(self.state_names):
            labels[sname] = ("x", i)
        for s in self.slots.values():
            for i, lab in enumerate(s.labels):
                where = (s.buffer, s.start + i)
                if lab in labels and labels[lab] != where:
                    raise ParameterError(f"label {lab!r} of signal {s.name} ({s.owner}) names "
                                         "another value already")
                labels[lab] = where
        return labels

    def role(self, c) -> Role:
        d = self.decls[c.name]
        writes = tuple(s.name for s in d.signals)
        return Role(c.name, c.kind, type(c).__name__, tuple(sorted(self.reads[c.name])),
                    writes, tuple(d.states),
                    tuple(self.pnames[slice(*self.p_ranges[c.name])]))

    def time_events(self) -> tuple[int, tuple[int, ...]]:
        found = [(c.name, self.decls[c.name].time_events) for c in self.comps
                 if self.decls[c.name].time_events is not None]
        if not found:
            return -1, ()
        if len(found) > 1:
            raise ParameterError("more than one component declares time events ("
                                 + ", ".join(n for n, _ in found) + "); one rate per loop",
                                 hint="hold both at one rate, or leave one undeclared")
        comp, te = found[0]
        return (self.param_index(f"{comp}.{te.rate}"),
                tuple(self.param_index(f"{comp}.{a}") for a in te.active))

    def param_index(self, name: str) -> int:
        try:
            return self.pnames.index(name)
        except ValueError:
            raise ParameterError(f"the loop has no parameter {name!r}",
                                 hint=_closest(name, self.pnames)) from None

    # -- arguments ----------------------------------------------------------------------
    def read_of(self, comp: str, arg: str) -> str | None:
        """The signal an argument reads (after the state-feedback swap), or ``None``."""
        if (arg in ("t", "x", "dx", "p", "empty", "Ts")
                or arg.startswith(("p.", "out:", "dx:")) or is_number(arg)):
            return None
        if self.feedback == "state":
            return self.decls[comp].state_feedback.get(arg, arg)
        return arg

    def resolve(self, comp: str, arg: str) -> Arg:
        """The place an argument of ``comp``'s kernel reads or writes."""
        if arg == "t":
            return Arg(arg, "t", scalar=True)
        if arg == "empty":
            return Arg(arg, "empty")
        if arg == "Ts":
            return Arg(arg, "p", self.period_ix, self.period_ix + 1, scalar=True)
        if is_number(arg):
            return Arg(arg, "num", scalar=True, value=float(arg))
        if arg in ("x", "dx") or arg.startswith("dx:"):
            a, b = self.x_ranges[comp if ":" not in arg else arg[3:]]
            return Arg(arg, "x" if arg == "x" else "dx", a, b)
        if arg == "p":
            a, b = self.p_ranges[comp]
            return Arg(arg, "p", a, b)
        if arg.startswith("p."):
            g = arg[2:]
            if g not in self.p_groups[comp]:
                raise ParameterError(f"component {comp!r}: argument {arg!r} names no parameter "
                                     "group", hint="groups: " + ", ".join(self.p_groups[comp]))
            a, b = self.p_groups[comp][g]
            return Arg(arg, "p", a, b)
        sl = self.slots[arg[4:] if arg.startswith("out:") else self.read_of(comp, arg)]
        return Arg(arg, sl.buffer, sl.start, sl.stop if not sl.scalar else sl.start + 1,
                   scalar=sl.scalar)

    def planned(self, name: str, call: Call, functions, state_free=False,
                sampled=False) -> PlannedCall:
        args = tuple(self.resolve(name, a) for a in call.args)
        ret = None
        if call.returns is not None:
            sl = self.slots[call.returns]
            ret = Arg(call.returns, sl.buffer, sl.start, sl.start + 1, scalar=True)
        guard, zeros = None, ()
        if call.guard is not None:
            guard = self.param_index(f"{name}.{call.guard}")
            zeros = tuple(a for a in args if a.text.startswith("out:"))
            if ret is not None:
                zeros = (ret,) + zeros
        return PlannedCall(name, KernelRef.of(call.kernel), args, ret, guard,
                           call.guard, zeros, functions, state_free, sampled)

    # -- the call order -----------------------------------------------------------------
    def order_calls(self):
        call_list, slots, decls = self.call_list, self.slots, self.decls
        for name, call in call_list:
            for a in call.args:
                if a.startswith("out:"):
                    sl = slots.get(a[4:])
                    if sl is None or sl.owner != name or sl.buffer != "sig" or sl.scalar:
                        raise ParameterError(f"component {name!r}: argument {a!r} must name "
                                             "one of its own buffered vector signals")
        writer = _writers(call_list, slots)
        dx_call = {name: idx for idx, (name, call) in enumerate(call_list) if "dx" in call.args}
        deps = {i: set() for i in range(len(call_list))}
        for idx, (name, call) in enumerate(call_list):
            for a in call.args:
                if a.startswith("dx:"):
                    target = a[3:]
                    if target not in decls:
                        raise ParameterError(f"component {name!r} adds into the derivative of "
                                             f"{target!r}, which is not in the loop")
                    if target in dx_call:
                        deps[idx].add(dx_call[target])
                    continue
                r = self.read_of(name, a)
                if r is None:
                    continue
                w = writer.get(r)
                if w is not None and w != idx:
                    deps[idx].add(w)
        idx = _toposort(deps, lambda path: (
            "algebraic loop: the calls " + " -> ".join(
                f"{call_list[j][0]}:{_kname(call_list[j][1].kernel)}" for j in path)
            + " depend on each other",
            "break the loop with a state (a filter or an integrator) in one of the components"))
        return [call_list[i] for i in idx]

    def period_index(self) -> int:
        """Flat index of the ``period`` parameter (-1 without one); the checks around it."""
        pnames, sample_list, decls = self.pnames, self.sample_list, self.decls
        if self.period is None:
            if sample_list:
                name, call = sample_list[0]
                raise ParameterError(
                    f"component {name!r} has sample calls ({_kname(call.kernel)}) but the loop "
                    "has no sampling period",
                    hint="name the parameter holding Ts: ClosedLoop(..., period='sampler.Ts') "
                    "with a Sampler component (adaptctl.components.Sampler)")
            for name, d in decls.items():
                argsets = [call.args for call in d.calls]
                if d.switches is not None:  # a switch kernel takes item 6's arguments too
                    argsets.append(d.switches.args)
                for args in argsets:
                    if "Ts" in args:
                        raise ParameterError(f"component {name!r}: argument 'Ts' in a loop "
                                             "without a sampling period",
                                             hint="ClosedLoop(..., period='sampler.Ts')")
            self.period_ix = -1
            return -1
        if not isinstance(self.period, str) or self.period not in pnames:
            raise ParameterError(f"period={self.period!r} names no parameter of the loop",
                                 hint=_closest(str(self.period), pnames))
        self.period_ix = pnames.index(self.period)
        return self.period_ix

    def order_sample_calls(self, order):
        """The sample calls in the order they run, and where every call must run again.

        A sample call writes states: all of its component's with ``x``, or the views named
        by ``out:`` / ``returns=``. It reads states directly (views, its own ``x``) or through
        signals the continuous calls derive from them. Call ``j`` runs before call ``i`` if
        ``i`` reads a state ``j`` writes (declaration order otherwise); a cycle is refused.
        Before call ``i``, every call runs again if a buffered signal it reads derives from
        states written since the last evaluation.
        """
        sample_list, slots, x_ranges = self.sample_list, self.slots, self.x_ranges
        deps = {}  # buffered signal -> the state indices it derives from (continuous calls)
        for name, call in order:  # topological: inputs are settled before outputs
            got = set(range(*x_ranges[name])) if "x" in call.args else set()
            for a in call.args:
                r = self.read_of(name, a)
                if r is not None:
                    got |= _state_set(slots, deps, r)
            for o in _outputs(call):
                for v in _views(slots, o):
                    deps[v] = deps.get(v, set()) | got
        writes, reads, direct, before = [], [], [], []
        for name, call in sample_list:
            for o in _outputs(call):
                sl = slots.get(o)
                if sl is None or sl.owner != name or sl.buffer != "x":
                    raise ParameterError(
                        f"component {name!r}: the sample call {_kname(call.kernel)} writes "
                        f"{o!r}, which is not a view of its own state",
                        hint="a sample call writes states only: declare the held value as a "
                        "view of the component's state (Signal(..., source='x[i:j]'))")
                if o == call.returns and not sl.scalar:
                    raise ParameterError(f"component {name!r}: returns={o!r} must name a "
                                         "scalar view of its state")
            w = set(range(*x_ranges[name])) if "x" in call.args else set()
            for o in _outputs(call):
                w |= set(range(slots[o].start, slots[o].stop))
            r = set(range(*x_ranges[name])) if "x" in call.args else set()
            sigs, prior = set(), set()
            for a in call.args:
                rd = self.read_of(name, a)
                if rd is not None and not a.startswith("out:"):
                    if a in call.held:  # read as held: it runs before their writers
                        prior |= _state_set(slots, deps, rd)
                        continue
                    r |= _state_set(slots, deps, rd)
                    if slots[rd].buffer == "sig":
                        sigs.add(rd)
            writes.append(w)
            reads.append(r)
            direct.append(sigs)
            before.append(prior)
        nsc = len(sample_list)
        after = {i: {j for j in range(nsc) if j != i
                     and (writes[j] & reads[i] or writes[i] & before[j])}
                 for i in range(nsc)}
        idx = _toposort(after, lambda path: (
            "the sample calls " + " -> ".join(f"{sample_list[j][0]}:"
                                              f"{_kname(sample_list[j][1].kernel)}"
                                              for j in path)
            + " depend on each other (each reads states another updates at the same instant)",
            "let one of them read the other's value from the previous sample (a continuous "
            "state, or a state of its own), or merge them into one call"))
        refresh, dirty = [], set()
        for i in idx:
            stale = any(deps.get(sg, set()) & dirty for sg in direct[i])
            refresh.append(stale)
            if stale:
                dirty = set()
            dirty |= writes[i]
        return ([sample_list[i] for i in idx], tuple(refresh),
                tuple(sorted(set().union(set(), *writes))))

    def deps(self, name: str, call: Call) -> _Deps:
        """The signal indices one call reads and writes and the derivative entries it
        touches, from its arguments."""
        slots, x_ranges = self.slots, self.x_ranges
        rs, dx, ws = set(), set(), set()
        for a in call.args:
            if a == "dx" or a.startswith("dx:"):
                dx.update(range(*x_ranges[name if a == "dx" else a[3:]]))
            elif a.startswith("out:"):
                ws.update(_indices(slots[a[4:]]))
            else:
                r = self.read_of(name, a)
                sl = slots[r] if r is not None else None
                if sl is not None and sl.buffer == "sig":
                    rs.update(_indices(sl))
        if call.returns:
            ws.add(slots[call.returns].start)
        return _Deps(frozenset(rs), frozenset(dx), frozenset(ws))

    def mark_privileged(self, calls) -> set[str]:
        slots, decls, kinds, x_ranges = self.slots, self.decls, self.kinds, self.x_ranges

        def with_views(names):
            return set().union(*(_views(slots, n) for n in names))

        priv = with_views({s for s, sl in slots.items()
                           if kinds[sl.owner] == "plant"
                           and not any(sig.measured for sig in decls[sl.owner].signals
                                       if sig.name == s)})
        grew = True
        while grew:  # to a fixed point: a continuous call may read what a sample call held
            grew = False
            for name, call in calls:  # topological within each kind: one pass mostly
                r = {self.read_of(name, a) for a in call.args} - {None}
                if not r & priv:
                    continue
                outs = with_views(_outputs(call))
                if call.sampled and "x" in call.args:  # it updates every state: every view
                    a, b = x_ranges[name]
                    outs |= {s for s, sl in slots.items() if sl.owner == name
                             and sl.buffer == "x" and a <= sl.start and sl.stop <= b}
                if outs - priv:
                    priv |= outs
                    grew = True
        return priv

    def switch_layout(self, deps) -> tuple[tuple, frozenset]:
        """The declared switching functions (item 14 of :mod:`adaptctl.sim.contract`), their
        places ``g[a:b]`` in declaration order, and the calls computing what they read."""
        found, reads, n = [], set(), 0
        for name, d in self.decls.items():
            sw = d.switches
            if sw is None:
                continue
            kernel_ref(sw.kernel, f"component {name!r} switch kernel")
            npar = _arity(sw.kernel)
            if npar is not None and npar != len(sw.args) + 1:
                raise ParameterError(
                    f"component {name!r}: switch kernel {_kname(sw.kernel)} takes {npar} "
                    f"arguments but the declaration gives {len(sw.args)} and the output g: "
                    f"({', '.join(sw.args + ('g',))})",
                    hint="a switch kernel takes its declared arguments, then g")
            for a in sw.args:
                r = self.read_of(name, a)
                if r is None:
                    continue
                if r not in self.slots:
                    raise ParameterError(
                        f"component {name!r}: its switch kernel reads signal {r!r}, which no "
                        "component writes",
                        hint="signals written: " + ", ".join(sorted(self.slots)))
                sl = self.slots[r]
                if sl.buffer == "sig":
                    reads.update(_indices(sl))
            found.append((name, sw, n, n + sw.n))
            n += sw.n
        every = range(len(deps))
        start = {i for i in every if deps[i].out & reads}
        return tuple(found), frozenset(_closure(deps, start, every))

    def state_free_calls(self, order, needed) -> frozenset:
        """Indices (into the call order) of the calls the derivative needs that read no
        state: unguarded, every argument the time, a parameter view, a number or a signal
        written by such a call, and no derivative. In every column of a forward-difference
        Jacobian (one time t, the state perturbed) their values are those of the base
        evaluation."""
        free, written = set(), set()
        for i in sorted(needed):
            comp, call = order[i]
            if call.guard is not None:
                continue
            ok = True
            for a in call.args:
                if a in ("x", "dx", "empty") or a.startswith("dx:"):
                    ok = False
                elif a.startswith("out:"):
                    ok = self.slots[a[4:]].buffer == "sig"
                else:
                    r = self.read_of(comp, a)
                    if r is not None:
                        sl = self.slots[r]
                        ok = sl.buffer == "sig" and set(_indices(sl)) <= written
                if not ok:
                    break
            if ok and call.returns and self.slots[call.returns].buffer != "sig":
                ok = False
            if ok:
                free.add(i)
                for o in _outputs(call):
                    written.update(_indices(self.slots[o]))
        return frozenset(free)


@dataclass(frozen=True)
class _Deps:
    """One call's signal indices read, derivative entries touched (written or added into)
    and signal indices written."""

    sig: frozenset
    dx: frozenset
    out: frozenset


def _closure(deps, start: set, pool) -> set:
    """``start`` grown to what its calls need: the earlier calls (of ``pool``) writing a
    signal they read, and every call of ``pool`` touching a derivative entry they touch (the
    first writer sets it, later ones add into it: all of them run, in order)."""
    need, grew = set(start), True
    while grew:
        grew = False
        for i in sorted(need):
            for j in pool:
                if j in need:
                    continue
                if (j < i and deps[j].out & deps[i].sig) or deps[j].dx & deps[i].dx:
                    need.add(j)
                    grew = True
    return need


def _calls_needed(deps) -> tuple[frozenset, frozenset]:
    """The calls the derivative depends on (the calls touching ``dx`` and what they need;
    monitors and recorded-only signals run only at save points) and the calls the signals
    depend on (the calls writing a signal and what they need; the calls writing only
    derivatives are left out)."""
    every = range(len(deps))
    return (frozenset(_closure(deps, {i for i in every if deps[i].dx}, every)),
            frozenset(_closure(deps, {i for i in every if deps[i].out}, every)))


def _views(slots: dict, name: str) -> set[str]:
    """``name`` and every signal that views (a part of) its place in the signal buffer."""
    base = slots[name]
    if base.buffer != "sig":
        return {name}
    return {name} | {s for s, sl in slots.items()
                     if sl.owner == base.owner and sl.buffer == "sig"
                     and base.start <= sl.start and sl.stop <= base.stop}


def _indices(slot) -> range:
    """The buffer indices of a slot."""
    return range(slot.start, slot.start + 1 if slot.scalar else slot.stop)


def _outputs(call: Call) -> list[str]:
    """The signals a call writes (``out:`` arguments and ``returns``)."""
    outs = [a[4:] for a in call.args if a.startswith("out:")]
    return outs + ([call.returns] if call.returns else [])


def _writers(calls, slots: dict) -> dict[str, int]:
    """Signal -> index in ``calls`` of the call that writes it (views of its buffer too)."""
    writer: dict[str, int] = {}
    for i, (_, call) in enumerate(calls):
        for o in _outputs(call):
            for s in _views(slots, o):
                writer.setdefault(s, i)
    return writer


def _toposort(deps: dict, cycle) -> list[int]:
    """Indices ``0..n-1`` with every ``deps[i]`` before ``i`` (declaration order otherwise);
    ``cycle(path) -> (message, hint)`` words the error for a cycle."""
    done, out, state = set(), [], {}

    def visit(i, path):
        if i in done:
            return
        if state.get(i) == "open":
            msg, hint = cycle(path)
            raise ParameterError(msg, hint=hint)
        state[i] = "open"
        for j in sorted(deps[i]):
            visit(j, path + [j])
        state[i] = "closed"
        done.add(i)
        out.append(i)

    for i in range(len(deps)):
        visit(i, [i])
    return out


def _state_set(slots: dict, deps: dict, name: str) -> set[int]:
    """The state indices a signal is (a view of) or derives from through continuous calls."""
    sl = slots.get(name)
    if sl is None:
        return set()
    if sl.buffer == "x":
        return set(range(sl.start, sl.stop))
    return set(deps.get(name, set()))


def _unique(names: Sequence[str], what: str) -> None:
    seen = set()
    for n in names:
        if n in seen:
            raise ParameterError(f"two {what}s are named {n!r}",
                                 hint="give the components distinct names")
        seen.add(n)


def _arity(fn) -> int | None:
    try:
        sig = inspect.signature(fn.py_func)
    except (TypeError, ValueError):
        return None
    ps = list(sig.parameters.values())
    if any(p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD) for p in ps):
        return None
    return len(ps)


def _kname(fn) -> str:
    py = getattr(fn, "py_func", fn)
    return f"{getattr(py, '__module__', '?')}.{getattr(py, '__name__', '?')}"


def _closest(name: str, names: Sequence[str]) -> str:
    import difflib

    near = difflib.get_close_matches(name, names, n=5, cutoff=0.5)
    if near:
        return "did you mean: " + ", ".join(near)
    shown = list(names)[:40]
    return "valid names: " + ", ".join(shown) + (" ..." if len(names) > 40 else "")
