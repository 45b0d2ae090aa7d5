"""The closed loop: components wired by the names of the signals they read and write.

A :class:`ClosedLoop` takes components (see :mod:`adaptctl.sim.contract`), reads their
declarations and fixes, once per structure:

- the state vector ``x``: the components' states, in the order the components are given;
- the parameter vector ``p``: their parameter groups, in the same order; every entry has a
  public name ``<component>.<local name>`` (:meth:`ClosedLoop.param_index`,
  :meth:`ClosedLoop.params`), so a sweep changes values without rebuilding or recompiling;
- the signal buffer ``sig``: one slot per buffered signal entry; views of states and of
  other signals cost nothing;
- the order of the kernel calls: a topological order of their data dependences (a call runs
  after the calls writing what it reads); a cycle is an algebraic loop and is refused;
- the glue ``_eval(t, x, p, dx, sig)`` (every call), ``_deriv`` (the calls ``dx`` depends
  on: the stages) and ``_signals`` (the calls the signals depend on: the save points):
  generated source calling each kernel with its arguments as constant slices, compiled by
  numba together with the one driver loop (:mod:`adaptctl.sim.codegen`);
- for loops whose components declare switching functions (item 14 of
  :mod:`adaptctl.sim.contract`): the glue ``_switches(t, x, p, dx, sig, g)``, the calls the
  switch kernels read and then the kernels into ``g`` (``NSW`` entries, in component
  order), which the adaptive driver evaluates on its dense output; ``NSW = 0`` otherwise;
- for sampled-data loops (``Call(..., at="sample")``, item 11 of
  :mod:`adaptctl.sim.contract`): the sampling period, one parameter of the loop named by
  ``period`` (its flat index is the generated constant ``TS_INDEX``, -1 without sample
  calls), and the glue ``_update(t, x, p, sig)`` that the driver runs at every instant
  ``t_0 + k Ts``: the sample calls in data-dependence order (a call reading states that
  another sample call updates runs after it), each after ``_eval`` whenever a signal it
  reads derives from states updated before it at that instant.

Checks at build time, each an :class:`~adaptctl.errors.AdaptctlError` naming the component
and the signal: duplicate names, a signal read that nobody writes, two writers of one
signal, a kernel whose arity differs from its declared arguments, a component with states
but no derivative, and, in output feedback, a controller, observer, law or approximator
reading a privileged signal (one derived from an unmeasured plant state). For sampled data:
a sample call taking ``dx``, writing the signal buffer or forming a cycle with another
sample call, sample calls without a ``period``, a ``period`` naming no parameter, ``"Ts"``
in a loop without a period, and ``dx:<c>`` into discrete states. Type errors in a
kernel surface on the first compile and are traced back to the offending call.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from adaptctl.errors import ParameterError
from adaptctl.sim import codegen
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
from adaptctl.sim.kernels import kernel_ref

FEEDBACK_MODES = ("output", "state")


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
        """The buffer expression the glue reads or writes: ``sig[i]`` or ``x[a:b]``."""
        if self.scalar:
            return f"{self.buffer}[{self.start}]"
        return f"{self.buffer}[{self.start}:{self.stop}]"


@dataclass
class _Layout:
    decls: dict
    x_ranges: dict
    p_ranges: dict
    p_groups: dict
    param_names: tuple
    pvec: np.ndarray
    x0: np.ndarray
    state_names: tuple
    bounds: np.ndarray
    slots: dict
    nsig: int
    labels: dict          # label -> (buffer, index)
    order: list           # [(component name, Call)], the continuous calls
    needed: frozenset     # indices into order of the calls the derivative depends on
    sig_needed: frozenset  # indices into order of the calls the signals depend on
    sample_order: list    # [(component name, Call)], the sample calls in the order they run
    refresh: tuple        # per sample call: _eval before it (it reads a stale signal)
    discrete: dict        # component -> (a, b): discrete states (derivative 0, by the glue)
    held: tuple           # indices of the states sample calls update (sorted)
    ts_index: int         # flat index of the period (-1: no sample calls)
    period_index: int     # flat index of the period (-1: no period), for "Ts" arguments
    switches: tuple = ()  # [(component name, Switches, a, b)]: its functions are g[a:b]
    sw_needed: frozenset = frozenset()  # indices into order of the calls they depend on
    nsw: int = 0          # switching functions in all


@dataclass(frozen=True)
class ClosedLoop:
    """A closed loop of components wired by signal name.

    Parameters
    ----------
    components : sequence of Component
        In the order their states and parameters are laid out.
    feedback : {"output", "state"}
        ``"output"``: no controller, observer, law or approximator may read a privileged
        signal. ``"state"``: the explicit state-feedback comparison mode; reads listed in a
        component's ``state_feedback`` map are swapped for their true counterparts.
    context : mapping, optional
        Passed to every component's ``declare`` (the Khalil assembly passes ``n``, ``m``).
    record : sequence of str, optional
        Signal labels recorded by default (all states are always recorded by default);
        ``None``: every signal.
    period : str, optional
        The public name of the parameter holding the sampling period ``Ts`` (e.g.
        ``"sampler.Ts"``); required when a component has sample calls. It lives in the
        parameter array like any other, so runs at other periods share one compiled module;
        a run with ``Ts <= 0`` is refused before it starts.

    Examples
    --------
    >>> loop = ClosedLoop((plant, controller))              # doctest: +SKIP
    >>> loop.param_index("plant.a")                          # doctest: +SKIP
    >>> p = loop.params(**{"observer.eps": 1e-3})           # doctest: +SKIP
    """

    components: tuple
    feedback: str = "output"
    context: Mapping = field(default_factory=dict)
    record: tuple[str, ...] | None = None
    period: str | None = None

    def __post_init__(self):
        comps = tuple(self.components)
        object.__setattr__(self, "components", comps)
        object.__setattr__(self, "context", dict(self.context))
        if self.record is not None:
            object.__setattr__(self, "record", tuple(self.record))
        if self.feedback not in FEEDBACK_MODES:
            raise ParameterError(f"feedback must be 'output' or 'state', got {self.feedback!r}")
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
        object.__setattr__(self, "_cache_layout", self._build_layout())
        # memo of pure functions of this (immutable) loop and small keys: the recording
        # plans and time scales that every simulate() call needs (~0.4 ms of Python a call
        # otherwise, against a 2-3 ms run); see _memo()
        object.__setattr__(self, "_cache_memo", {})

    # -- pickling: the components (kernels by reference) and the settings; layout rebuilt --
    def __getstate__(self):
        return {"components": self.components, "feedback": self.feedback,
                "context": dict(self.context), "record": self.record, "period": self.period}

    def __setstate__(self, state):
        for k, v in state.items():
            object.__setattr__(self, k, v)
        self.__post_init__()

    # -- layout -----------------------------------------------------------------------
    def _build_layout(self) -> _Layout:
        decls: dict[str, Declaration] = {}
        kinds = {}
        for c in self.components:
            d = c.declare(dict(self.context))
            if not isinstance(d, Declaration):
                raise ParameterError(f"component {c.name!r}: declare() returned "
                                     f"{type(d).__name__}, not a Declaration")
            decls[c.name] = d
            kinds[c.name] = c.kind
        # states and parameters
        x_ranges, p_ranges, p_groups = {}, {}, {}
        state_names, x0, bounds, pnames, pvals = [], [], [], [], []
        for name, d in decls.items():
            a = len(state_names)
            state_names += d.states
            x0 += d.x0
            b = d.bounds if d.bounds is not None else (np.inf,) * len(d.states)
            if len(b) != len(d.states):
                raise ParameterError(f"component {name!r}: {len(b)} bounds for "
                                     f"{len(d.states)} states")
            bounds += list(b)
            x_ranges[name] = (a, len(state_names))
            pa = len(pnames)
            groups = {}
            for g in d.params:
                ga = len(pnames)
                pnames += [f"{name}.{n}" for n in g.names]
                pvals += g.values
                if g.name in groups:
                    raise ParameterError(f"component {name!r}: two parameter groups named "
                                         f"{g.name!r}")
                groups[g.name] = (ga, len(pnames))
            p_ranges[name] = (pa, len(pnames))
            p_groups[name] = groups
        _unique(state_names, "state")
        _unique(pnames, "parameter")
        # signals
        slots: dict[str, SignalSlot] = {}
        nsig = 0
        for name, d in decls.items():
            own = {}
            for s in d.signals:
                if s.name in slots:
                    raise ParameterError(f"signal {s.name!r} is written by both "
                                         f"{slots[s.name].owner!r} and {name!r}")
                if s.measured and kinds[name] != "plant":
                    raise ParameterError(f"component {name!r}: only a plant declares measured "
                                         f"signals ({s.name})")
                if s.source is None:
                    slot = SignalSlot(s.name, name, "sig", nsig, nsig + s.width,
                                      s.shape is None, labels_for(s))
                    nsig += s.width
                else:
                    base, i, j, one = parse_source(s.source)
                    if base == "x":
                        lo, hi = x_ranges[name]
                        buf, start, stop = "x", lo, hi
                        lab_src = state_names[lo:hi]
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
                    slot = SignalSlot(s.name, name, buf, start, stop, scalar,
                                      labels_for(s, lab_src if buf == "x" else ()))
                slots[s.name] = own[s.name] = slot
        # calls: arguments, reads, arity
        reads = {n: set() for n in decls}
        call_list, sample_list = [], []
        discrete = {}
        for name, d in decls.items():
            dx_calls = 0
            updates_x = False  # a sample call updates its states
            for call in d.calls:
                if not isinstance(call, Call):
                    raise ParameterError(f"component {name!r}: {call!r} is not a Call")
                kernel_ref(call.kernel, f"component {name!r} kernel")
                for a in call.args:
                    r = self._read_of(name, a, d)
                    if r is not None:
                        reads[name].add(r)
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
                (sample_list if call.sampled else call_list).append((name, call))
            nxc = x_ranges[name][1] - x_ranges[name][0]
            if nxc and dx_calls == 0 and updates_x:
                discrete[name] = x_ranges[name]  # held between samples: derivative 0
            elif nxc and dx_calls != 1:
                raise ParameterError(f"component {name!r} has {nxc} states and {dx_calls} "
                                     "calls writing its derivative 'dx'; it needs exactly one",
                                     hint="or, for discrete states, none and a sample call "
                                     "(at='sample') that updates them")
        for name, rs in reads.items():
            for r in sorted(rs):
                if r not in slots:
                    raise ParameterError(
                        f"component {name!r} reads signal {r!r}, which no component writes",
                        hint="signals written: " + ", ".join(sorted(slots)))
        order = self._order(call_list, slots, decls)
        for name, call in call_list:
            for a in call.args:
                if a.startswith("dx:") and a[3:] in discrete:
                    raise ParameterError(f"component {name!r} adds into the derivative of "
                                         f"{a[3:]!r}, whose states are discrete (updated at the "
                                         "samples, derivative 0)")
        period_index = self._period_index(pnames, sample_list, decls)
        sample_order, refresh, held = self._sample_order(sample_list, order, slots, decls,
                                                         x_ranges)
        privileged = self._privileged(order + sample_order, slots, decls, kinds, x_ranges)
        slots = {k: (SignalSlot(**{**v.__dict__, "privileged": True}) if k in privileged else v)
                 for k, v in slots.items()}
        if self.feedback == "output":
            for name, rs in reads.items():
                if kinds[name] in OUTPUT_FEEDBACK_KINDS:
                    bad = sorted(r for r in rs if r in privileged)
                    if bad:
                        raise ParameterError(
                            f"output feedback: {kinds[name]} {name!r} reads {', '.join(bad)}, "
                            "derived from the plant's unmeasured state",
                            hint="read what is measured (e.g. y), or use feedback='state' "
                            "for the explicit comparison mode")
        labels = {}
        for i, sname in enumerate(state_names):
            labels[sname] = ("x", i)
        for s in slots.values():
            for i, lab in enumerate(s.labels):
                where = (s.buffer, s.start + i)
                if lab in labels and labels[lab] != where:
                    raise ParameterError(f"label {lab!r} of signal {s.name} ({s.owner}) names "
                                         "another value already")
                labels[lab] = where
        deps = [self._deps(name, call, slots, decls, x_ranges) for name, call in order]
        needed, sig_needed = _calls_needed(deps)
        switches, sw_needed = self._switch_layout(decls, slots, deps)
        return _Layout(decls=decls, x_ranges=x_ranges, p_ranges=p_ranges, p_groups=p_groups,
                       param_names=tuple(pnames), pvec=np.array(pvals, dtype=float),
                       x0=np.array(x0, dtype=float), state_names=tuple(state_names),
                       bounds=np.array(bounds, dtype=float), slots=slots, nsig=nsig,
                       labels=labels, order=order, needed=needed, sig_needed=sig_needed,
                       sample_order=sample_order,
                       refresh=refresh, discrete=discrete, held=held,
                       ts_index=period_index if sample_order else -1,
                       period_index=period_index, switches=switches, sw_needed=sw_needed,
                       nsw=sum(b - a for _, _, a, b in switches))

    def _switch_layout(self, decls, slots, deps) -> tuple[tuple, frozenset]:
        """The declared switching functions (item 14 of :mod:`adaptctl.sim.contract`), their
        places ``g[a:b]`` in declaration order, and the calls computing what they read."""
        found, reads, n = [], set(), 0
        for name, d in decls.items():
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
                r = self._read_of(name, a, d)
                if r is None:
                    continue
                if r not in slots:
                    raise ParameterError(
                        f"component {name!r}: its switch kernel reads signal {r!r}, which no "
                        "component writes", hint="signals written: " + ", ".join(sorted(slots)))
                sl = slots[r]
                if sl.buffer == "sig":
                    reads.update(_indices(sl))
            found.append((name, sw, n, n + sw.n))
            n += sw.n
        every = range(len(deps))
        start = {i for i in every if deps[i].out & reads}
        return tuple(found), frozenset(_closure(deps, start, every))

    def _read_of(self, comp: str, arg: str, d: Declaration) -> str | None:
        """The signal an argument reads (after the state-feedback swap), or ``None``."""
        if (arg in ("t", "x", "dx", "p", "empty", "Ts")
                or arg.startswith(("p.", "out:", "dx:")) or is_number(arg)):
            return None
        if self.feedback == "state":
            return d.state_feedback.get(arg, arg)
        return arg

    def _order(self, call_list, slots, decls):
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
            d = decls[name]
            for a in call.args:
                if a.startswith("dx:"):
                    target = a[3:]
                    if target not in decls:
                        raise ParameterError(f"component {name!r} adds into the derivative of "
                                             f"{target!r}, which is not in the loop")
                    if target in dx_call:
                        deps[idx].add(dx_call[target])
                    continue
                r = self._read_of(name, a, d)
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

    def _period_index(self, pnames, sample_list, decls) -> int:
        """Flat index of the ``period`` parameter (-1 without one); the checks around it."""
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
            return -1
        if not isinstance(self.period, str) or self.period not in pnames:
            raise ParameterError(f"period={self.period!r} names no parameter of the loop",
                                 hint=_closest(str(self.period), pnames))
        return pnames.index(self.period)

    def _sample_order(self, sample_list, order, slots, decls, x_ranges):
        """The sample calls in the order they run, and where ``_eval`` must run again.

        A sample call writes states: all of its component's with ``x``, or the views named
        by ``out:`` / ``returns=``. It reads states directly (views, its own ``x``) or through
        signals the continuous calls derive from them. Call ``j`` runs before call ``i`` if
        ``i`` reads a state ``j`` writes (declaration order otherwise); a cycle is refused.
        Before call ``i``, ``_eval`` runs again if a buffered signal it reads derives from
        states written since the last evaluation.
        """
        deps = {}  # buffered signal -> the state indices it derives from (continuous calls)
        for name, call in order:  # topological: inputs are settled before outputs
            d = decls[name]
            got = set(range(*x_ranges[name])) if "x" in call.args else set()
            for a in call.args:
                r = self._read_of(name, a, d)
                if r is not None:
                    got |= _state_set(slots, deps, r)
            for o in _outputs(call):
                for v in _views(slots, o):
                    deps[v] = deps.get(v, set()) | got
        writes, reads, direct = [], [], []
        for name, call in sample_list:
            d = decls[name]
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
            sigs = set()
            for a in call.args:
                rd = self._read_of(name, a, d)
                if rd is not None and not a.startswith("out:"):
                    r |= _state_set(slots, deps, rd)
                    if slots[rd].buffer == "sig":
                        sigs.add(rd)
            writes.append(w)
            reads.append(r)
            direct.append(sigs)
        after = {i: {j for j in range(len(sample_list)) if j != i and writes[j] & reads[i]}
                 for i in range(len(sample_list))}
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

    def _deps(self, name: str, call: Call, slots, decls, x_ranges) -> _Deps:
        """The signal indices one call reads and writes and the derivative entries it
        touches, from its arguments."""
        d = decls[name]
        rs, dx, ws = set(), set(), set()
        for a in call.args:
            if a == "dx" or a.startswith("dx:"):
                dx.update(range(*x_ranges[name if a == "dx" else a[3:]]))
            elif a.startswith("out:"):
                sl = slots[a[4:]]
                ws.update(_indices(sl))
            else:
                r = self._read_of(name, a, d)
                sl = slots[r] if r is not None else None
                if sl is not None and sl.buffer == "sig":
                    rs.update(_indices(sl))
        if call.returns:
            ws.add(slots[call.returns].start)
        return _Deps(frozenset(rs), frozenset(dx), frozenset(ws))

    def _privileged(self, calls, slots, decls, kinds, x_ranges) -> set[str]:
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
                d = decls[name]
                r = {self._read_of(name, a, d) for a in call.args} - {None}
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

    # -- names ------------------------------------------------------------------------
    @property
    def _L(self) -> _Layout:
        return self._cache_layout

    @property
    def nx(self) -> int:
        return len(self._L.state_names)

    @property
    def state_names(self) -> tuple[str, ...]:
        return self._L.state_names

    @property
    def param_names(self) -> tuple[str, ...]:
        return self._L.param_names

    @property
    def signal_names(self) -> tuple[str, ...]:
        """Every signal label (views of states are listed under :attr:`state_names`)."""
        return tuple(lab for lab, (buf, _) in self._L.labels.items() if buf == "sig")

    @property
    def nsig(self) -> int:
        return self._L.nsig

    @property
    def sampled(self) -> bool:
        """Whether the loop has sample calls (then ``Ts = p[loop.period]`` must be > 0)."""
        return bool(self._L.sample_order)

    @property
    def discrete_states(self) -> tuple[str, ...]:
        """Names of the states the sample calls update (held between samples)."""
        return tuple(self._L.state_names[i] for i in self._L.held)

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise ParameterError(f"no component named {name!r}",
                             hint="components: " + ", ".join(c.name for c in self.components))

    def declaration(self, name: str) -> Declaration:
        self.component(name)
        return self._L.decls[name]

    def param_index(self, name: str) -> int:
        """Flat index of the parameter ``name`` (e.g. ``"observer.eps"``)."""
        try:
            return self._L.param_names.index(name)
        except ValueError:
            raise ParameterError(f"the loop has no parameter {name!r}",
                                 hint=_closest(name, self._L.param_names)) from None

    def param_slice(self, name: str) -> slice:
        """Slice of a component's parameters (``"observer"``), a group (``"controller.model"``) or one name."""
        if name in self._L.p_ranges:
            a, b = self._L.p_ranges[name]
            return slice(a, b)
        comp, _, group = name.partition(".")
        if comp in self._L.p_groups and group in self._L.p_groups[comp]:
            a, b = self._L.p_groups[comp][group]
            return slice(a, b)
        i = self.param_index(name)
        return slice(i, i + 1)

    def param_vector(self) -> np.ndarray:
        """The flat parameter array ``p`` of the defaults (a fresh copy)."""
        return self._L.pvec.copy()

    def params(self, base: np.ndarray | None = None, **values: float) -> np.ndarray:
        """A new parameter array: ``base`` (default: the defaults) with named entries replaced.

        Examples
        --------
        >>> p = loop.params(**{"observer.eps": 1e-3, "plant.a": 0.5})   # doctest: +SKIP
        """
        p = self.param_vector() if base is None else self.check_params(base).copy()
        for k, v in values.items():
            try:
                fv = float(v)
            except (TypeError, ValueError):
                raise ParameterError(f"parameter {k}: {v!r} is not a number") from None
            if not np.isfinite(fv):
                raise ParameterError(f"parameter {k} must be finite, got {v!r}")
            p[self.param_index(k)] = fv
        return p

    def check_params(self, params) -> np.ndarray:
        p = np.asarray(params, dtype=float)
        if p.shape != (len(self._L.param_names),):
            raise ParameterError(f"params must have shape ({len(self._L.param_names)},), got "
                                 f"{p.shape}", hint="build it with loop.params(...)")
        return np.ascontiguousarray(p)

    def check_state(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.nx,):
            raise ParameterError(f"state must have shape ({self.nx},), got {x.shape}",
                                 hint="build it with loop.initial_state(...)")
        return np.array(x, dtype=float)

    def state_index(self, name: str) -> int:
        try:
            return self._L.state_names.index(name)
        except ValueError:
            raise ParameterError(f"the loop has no state {name!r}",
                                 hint=_closest(name, self._L.state_names)) from None

    def state_slice(self, name: str) -> slice:
        """Slice of a component's states (``"observer"``) or of one state label."""
        if name in self._L.x_ranges:
            a, b = self._L.x_ranges[name]
            return slice(a, b)
        i = self.state_index(name)
        return slice(i, i + 1)

    def signal_slot(self, name: str) -> SignalSlot:
        """Where the signal ``name`` (wiring name, e.g. ``"e_hat"``) lives."""
        try:
            return self._L.slots[name]
        except KeyError:
            raise ParameterError(f"the loop has no signal {name!r}",
                                 hint="signals: " + ", ".join(sorted(self._L.slots))) from None

    def column(self, label: str) -> int:
        """Index of a state or signal label in the combined vector ``[x | sig]``."""
        try:
            buf, i = self._L.labels[label]
        except KeyError:
            raise ParameterError(f"the loop has no state or signal {label!r}",
                                 hint=_closest(label, tuple(self._L.labels))) from None
        return i if buf == "x" else self.nx + i

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(self._L.labels)

    def initial_state(self, **values: float) -> np.ndarray:
        """The initial state ``x(0)``, with named entries replaced (``**{"plant.y": 1.0}``)."""
        x = self._L.x0.copy()
        for k, v in values.items():
            x[self.state_index(k)] = float(v)
        return x

    @property
    def bounds(self) -> np.ndarray:
        return self._L.bounds.copy()

    #: Loops with at most this many states and buffered signals record all of them by
    #: default (a few MB at most, and the rows are written in place, the fastest path).
    RECORD_ALL_UP_TO = 96

    @property
    def default_record(self) -> tuple[str, ...]:
        """Labels recorded by default.

        Every state and signal while ``nx + nsig <= RECORD_ALL_UP_TO``; beyond that every
        state and the loop's ``record`` list (for Khalil's loop the columns of
        ``trajectory.csv`` and what the figures read), so that hundreds of weights do not
        multiply the memory of every signal.
        """
        def compute():
            if self.record is None or self.nx + self._L.nsig <= self.RECORD_ALL_UP_TO:
                sigs = tuple(self._L.labels)  # views of states (u = z_1) included, as aliases
            else:
                sigs = self.record
            xs = self.state_names
            return xs + tuple(s for s in sigs if s not in xs)

        # read by every simulate() call; keyed by the threshold, a class attribute
        return self._memo(("default_record", self.RECORD_ALL_UP_TO), compute)

    def fastest_rate(self, params=None) -> float:
        """Max over components of :meth:`Component.fastest_rate` for ``params``."""
        p = self.param_vector() if params is None else self.check_params(params)

        def compute():
            rate = 0.0
            for c in self.components:
                if type(c).fastest_rate is Component.fastest_rate:
                    continue  # declares no time scale (the base method's 0)
                a, b = self._L.p_ranges[c.name]
                block = p[a:b]
                # a component's rate is a function of its own block: a sweep over the
                # plant's parameters reuses the observer's (its roots cost ~50 us a call)
                r = self._memo(("rate", c.name, block.tobytes()),
                               lambda c=c, block=block: float(c.fastest_rate(block.copy())))
                rate = max(rate, r)
            return rate

        # and the whole vector's, for the repeated runs of one parameter set
        return self._memo(("fastest_rate", p.tobytes()), compute)

    #: entries kept by :meth:`_memo` before it starts afresh (keys hold parameter blocks)
    MEMO_SIZE = 256

    def _memo(self, key, compute):
        """``compute()``, remembered under the hashable ``key`` for this loop.

        Only for pure functions of the loop and the key (the loop is immutable), so a
        remembered value is the value; bounded by :attr:`MEMO_SIZE`.
        """
        memo = self._cache_memo
        try:
            return memo[key]
        except KeyError:
            pass
        value = compute()
        if len(memo) >= self.MEMO_SIZE:
            memo.clear()
        memo[key] = value
        return value

    # -- code generation --------------------------------------------------------------
    def _arg_expr(self, comp: str, arg: str) -> str:
        L = self._L
        if arg == "t":
            return arg
        if arg == "empty":
            return "x[0:0]"
        if arg == "Ts":
            return f"p[{L.period_index}]"
        if is_number(arg):
            return repr(float(arg))
        if arg == "x":
            a, b = L.x_ranges[comp]
            return f"x[{a}:{b}]"
        if arg == "dx":
            a, b = L.x_ranges[comp]
            return f"dx[{a}:{b}]"
        if arg.startswith("dx:"):
            a, b = L.x_ranges[arg[3:]]
            return f"dx[{a}:{b}]"
        if arg == "p":
            a, b = L.p_ranges[comp]
            return f"p[{a}:{b}]"
        if arg.startswith("p."):
            g = arg[2:]
            if g not in L.p_groups[comp]:
                raise ParameterError(f"component {comp!r}: argument {arg!r} names no parameter "
                                     "group", hint="groups: " + ", ".join(L.p_groups[comp]))
            a, b = L.p_groups[comp][g]
            return f"p[{a}:{b}]"
        if arg.startswith("out:"):
            return L.slots[arg[4:]].expr()
        r = self._read_of(comp, arg, L.decls[comp])
        return L.slots[r].expr()

    def _call_parts(self, comp: str, call: Call, alias: str, local=None):
        """``(statement, guard index or None, lines zeroing its outputs)`` of one call."""
        loc = local or (lambda e: e)
        args = ", ".join(loc(self._arg_expr(comp, a)) for a in call.args)
        inv = f"{alias}({args})"
        target = loc(self._L.slots[call.returns].expr()) if call.returns else None
        stmt = f"{target} = {inv}" if call.returns else inv
        if call.guard is None:
            return f"{stmt}  # {comp}", None, []
        zero = [f"{target} = 0.0"] if call.returns else []
        for a in call.args:
            if a.startswith("out:"):
                sl = self._L.slots[a[4:]]
                zero += [f"for _i in range({sl.start}, {sl.stop}):", "    sig[_i] = 0.0"]
        return stmt, self.param_index(f"{comp}.{call.guard}"), zero

    def _emit(self, items, comp: str, guard: str | None) -> list[str]:
        """Lines for consecutive calls of one component under one guard (one test)."""
        if items[0][1] is None:
            return [f"    {stmt}" for stmt, _, _ in items]
        lines = [f"    if p[{items[0][1]}] != 0.0:  # {comp}: skipped while {guard} = 0"]
        lines += [f"        {stmt}" for stmt, _, _ in items]
        zero = [z for _, _, zs in items for z in zs]
        if zero:
            lines += ["    else:"] + [f"        {z}" for z in zero]
        return lines

    def _call_stmt(self, comp: str, call: Call, alias: str, local=None) -> list[str]:
        return self._emit([self._call_parts(comp, call, alias, local)], comp, call.guard)

    def _aliases(self) -> dict[str, tuple[str, str]]:
        aliases, seen = {}, {}
        kernels = [call.kernel for _, call in self._L.order + self._L.sample_order]
        for _, sw, _, _ in self._L.switches:
            kernels.append(sw.kernel)
        for kern in kernels:
            ref = kernel_ref(kern)
            if ref not in seen:
                seen[ref] = f"k{len(seen)}_{ref[1].lstrip('_')}"
                aliases[seen[ref]] = ref
        return aliases

    @cached_property
    def _cache_source(self) -> tuple[str, str]:
        aliases = self._aliases()
        by_ref = {v: k for k, v in aliases.items()}
        # Scalars returned by kernels live in locals (written back to the buffer at the end)
        # and every slice is taken once at the top: the values stay in registers instead of
        # being reloaded after each kernel writes through an array (measured 62 -> 49 ns per
        # call of Example 1's vector field, the hand-written glue's speed).
        scalars = {}
        for comp, call in self._L.order:
            if call.returns:
                sl = self._L.slots[call.returns]
                scalars[sl.expr()] = f"s{len(scalars)}_{call.returns}"
        views: dict[str, str] = {}

        live: set = set()  # the scalar returns of the function being emitted (locals there)

        def local(expr: str) -> str:
            if expr in live:
                return scalars[expr]
            if ":" in expr and not expr.startswith("x[0:0]"):
                if expr not in views:
                    views[expr] = f"v{len(views)}"
                return views[expr]
            return expr

        def emit(indices, hoist=frozenset()) -> list[str]:
            body, idx = [], sorted(indices)
            order = [self._L.order[i] for i in idx]
            i = 0
            while i < len(order):
                comp, call = order[i]
                if idx[i] in hoist:  # a call reading no state: once per Jacobian (below)
                    stmt, _, _ = self._call_parts(comp, call, by_ref[kernel_ref(call.kernel)],
                                                  local)
                    body += ["    if not jac:", f"        {stmt}"]
                    if call.returns:
                        slot = self._L.slots[call.returns].expr()
                        body += [f"        {slot} = {local(slot)}  # for the columns",
                                 "    else:", f"        {local(slot)} = {slot}"]
                    i += 1
                    continue
                j = i + 1
                while (call.guard is not None and j < len(order) and order[j][0] == comp
                       and order[j][1].guard == call.guard):
                    j += 1  # consecutive calls under one guard share one test
                parts = [self._call_parts(c, k, by_ref[kernel_ref(k.kernel)], local)
                         for c, k in order[i:j]]
                body += self._emit(parts, comp, call.guard)
                i = j
            return body

        # discrete states (held between samples): derivative 0, written by the glue
        zeros = [ln for comp, (a, b) in self._L.discrete.items()
                 for ln in (f"    for _i in range({a}, {b}):  # {comp}: discrete states",
                            "        dx[_i] = 0.0")]

        def function(name: str, indices, doc: str, write_back: bool = True,
                     first=(), last=None, signature="t, x, p, dx, sig",
                     hoist=frozenset()) -> list[str]:
            # ``first``: lines run before the calls (scalar signals then come from sig);
            # ``last()``: lines after them (formed once the locals are known); ``hoist``:
            # calls run only when ``jac`` is false (see _deriv)
            views.clear()
            live.clear()
            live.update(self._L.slots[self._L.order[i][1].returns].expr() for i in indices
                        if self._L.order[i][1].returns)
            body = list(first) + emit(indices, hoist) + (last(local) if last else [])
            used = {ln.split(" = ")[0].strip() for ln in body if " = " in ln}
            written = [sc for sc in scalars.items() if sc[1] in used and write_back]
            head = [f"    {nm} = {expr}" for expr, nm in views.items()]
            tail = [f"    {expr} = {nm}" for expr, nm in written]
            return (["", "", doc, "@njit(cache=True, _nrt=False, error_model='numpy')",
                     f"def {name}({signature}):"]
                    + (size_guard(signature) + head + zeros + body + tail or ["    pass"]))

        def size_guard(signature: str) -> list[str]:
            # The arrays' sizes, tested once at the top: past the test LLVM knows them, so
            # every constant slice below has a constant size (numba clamps a slice to its
            # array's runtime size) and the kernels' loops over those views are unrolled
            # and branch-free. Measured on Example 1 (alternated, bit-identical results):
            # _deriv 68 -> 45 ns, _signals 56 -> 41 ns, Rodas5P at 5e-7/1e-7 2.09 -> 1.76 ms
            # and dopri5 at 1e-8 3.46 -> 2.76 ms a run. Every caller passes these sizes
            # (the driver's buffers, the checked public path); a wrong one is an error,
            # never a read past an array.
            conds = ["x.shape[0] != NX", "p.shape[0] != NP", "dx.shape[0] != NX"]
            if self._L.nsig:  # with no signals sig is never read (NSIG = 1 for its buffer)
                conds.append("sig.shape[0] != NSIG")
            if signature.endswith(", g"):
                conds.append("g.shape[0] != NSW")
            return [f"    if {' or '.join(conds)}:",
                    "        raise ValueError('adaptctl glue: an array of the wrong size')"]

        def switch_calls(loc) -> list[str]:
            out = []
            for comp, sw, a, b in self._L.switches:
                args = [loc(self._arg_expr(comp, arg)) for arg in sw.args] + [f"g[{a}:{b}]"]
                out.append(f"    {by_ref[kernel_ref(sw.kernel)]}({', '.join(args)})  # {comp}")
            return out

        every = range(len(self._L.order))
        L = [f"NSIG = {max(self._L.nsig, 1)}",
             f"NX = {len(self._L.state_names)}  # the state's size, a constant for the driver",
             f"NP = {len(self._L.param_names)}  # the parameter vector's size",
             f"TS_INDEX = {self._L.ts_index}  # the sampling period p[TS_INDEX]; -1: none",
             f"NSW = {self._L.nsw}  # switching functions (contract item 14); 0: none", "",
             "# _nrt=False: the glue only takes views of x, p, dx and sig; without the runtime's",
             "# reference counting those views are free (with it, ~4 ns each, ~20 per call)."]
        # every call: _signals, then the calls writing only dx (they read what _signals wrote;
        # no signal depends on them). One inlined copy of the signal kernels fewer than a
        # full body: the first compile of Example 1's loop measured 16-22 s with three
        # copies against 13-15 s with two
        L += function("_eval", [i for i in every if i not in self._L.sig_needed],
                      "# every call: for dynamics(), _eval_at and the sample instants",
                      first=["    _signals(t, x, p, dx, sig)"])
        # the stages need dx only: no monitor, no recorded-only signal, no write-back
        # jac: a column of the forward-difference Jacobian, at the time of an evaluation with
        # jac false just before it: the calls that read no state (a reference's sine of t)
        # are not run again, their scalars come back from sig where that evaluation left
        # them. Measured on Example 1 (alternated, bit-identical results): Rodas5P at
        # 5e-7/1e-7 1.58 -> 1.52 ms and at 2e-6/3e-7 1.36 -> 1.33 ms a run
        L += function("_deriv", self._L.needed, "# only what dx depends on: every stage of "
                      "every step; jac: a Jacobian column (the calls reading no state "
                      "skipped)", write_back=False, signature="t, x, p, dx, sig, jac",
                      hoist=self._state_free_calls())
        L += function("_signals", self._L.sig_needed, "# every signal, not the calls writing "
                      "only dx: at save points (dx is scratch there)")
        # the switching functions into g (NSW entries), after the calls they read; only
        # adaptive steps of a loop with NSW > 0 call it (dx is scratch there)
        if self._L.switches:
            L += function("_switches", self._L.sw_needed, "# the switching functions into g: "
                          "the switch test of adaptive steps", write_back=False,
                          last=switch_calls, signature="t, x, p, dx, sig, g")
        else:
            L += ["", "", "# no switching functions (NSW = 0): never called",
                  "@njit(cache=True, _nrt=False, error_model='numpy')",
                  "def _switches(t, x, p, dx, sig, g):", "    pass"]
        L += self._update_source(by_ref)
        L += self._event_source()
        return codegen.build_source(aliases, "\n".join(L))

    def _state_free_calls(self) -> frozenset:
        """Indices (into the call order) of the calls of ``_deriv`` that read no state:
        unguarded, every argument the time, a parameter view, a number or a signal written
        by such a call, and no derivative. In every column of a forward-difference Jacobian
        (one time t, the state perturbed) their values are those of the base evaluation."""
        L = self._L
        free, written = set(), set()
        for i in sorted(L.needed):
            comp, call = L.order[i]
            if call.guard is not None:  # (L.order holds no sample call)
                continue
            d = L.decls[comp]
            ok = True
            for a in call.args:
                if a in ("x", "dx", "empty") or a.startswith("dx:"):
                    ok = False
                elif a.startswith("out:"):
                    ok = L.slots[a[4:]].buffer == "sig"
                else:
                    r = self._read_of(comp, a, d)
                    if r is not None:
                        sl = L.slots[r]
                        ok = sl.buffer == "sig" and set(_indices(sl)) <= written
                if not ok:
                    break
            if ok and call.returns and L.slots[call.returns].buffer != "sig":
                ok = False
            if ok:
                free.add(i)
                for o in _outputs(call):
                    written.update(_indices(L.slots[o]))
        return frozenset(free)

    def _event_source(self) -> list[str]:
        """``_event_rate(p)``: the rate of the declared time events (0: none active)."""
        L = ["", "", "# the rate of the declared time events k / rate (0.0: none), see TimeEvents",
             "@njit(cache=True, error_model='numpy')", "def _event_rate(p):"]
        found = [(c.name, self._L.decls[c.name].time_events) for c in self.components
                 if self._L.decls[c.name].time_events is not None]
        if not found:
            return L + ["    return 0.0"]
        if len(found) > 1:
            raise ParameterError("more than one component declares time events ("
                                 + ", ".join(n for n, _ in found) + "); one rate per loop",
                                 hint="hold both at one rate, or leave one undeclared")
        comp, te = found[0]
        rate = self.param_index(f"{comp}.{te.rate}")
        if te.active:
            cond = " or ".join(f"p[{self.param_index(f'{comp}.{a}')}] != 0.0"
                               for a in te.active)
            L += [f"    if not ({cond}):  # {comp}: no events while its "
                  + "/".join(te.active) + " are 0", "        return 0.0"]
        return L + [f"    return p[{rate}]  # {comp}.{te.rate}"]

    def _update_source(self, by_ref) -> list[str]:
        """``_update(t, x, p, sig)``: the sample calls at one sampling instant, in order."""
        L = ["", "", "# the sample calls, at every sampling instant t_0 + k Ts (TS_INDEX >= 0)",
             "@njit(cache=True, error_model='numpy')", "def _update(t, x, p, sig):"]
        if not self._L.sample_order:
            return L + ["    pass"]
        L += ["    dx = np.empty(x.size)  # scratch for _eval",
              "    _eval(t, x, p, dx, sig)  # the continuous signals at (t_k, x(t_k))"]
        for (comp, call), again in zip(self._L.sample_order, self._L.refresh):
            if again:
                L.append("    _eval(t, x, p, dx, sig)  # it reads signals of updated states")
            stmt, g, _ = self._call_parts(comp, call, by_ref[kernel_ref(call.kernel)])
            if g is None:
                L.append(f"    {stmt}")
            else:  # skipped: the held states keep their values
                L += [f"    if p[{g}] != 0.0:  # {comp}: skipped while {call.guard} = 0",
                      f"        {stmt}"]
        return L

    @property
    def source(self) -> str:
        """The generated module's source (glue + driver)."""
        return self._cache_source[1]

    @property
    def key(self) -> str:
        """Content key of the generated module (same structure, same key, in any process)."""
        return self._cache_source[0]

    def compile(self):
        """The generated, compiled module for this structure (cached on disk and in-process).

        The first call compiles the glue (or loads it from the disk cache); a kernel that
        does not accept its declared arguments is reported with its component's name. The
        driver of an integration method's family compiles on the family's first run
        (:func:`adaptctl.sim.simulate.warm_up`), so a loop run with one method never builds
        the other family's driver.
        """
        mod = self.__dict__.get("_cache_module")
        if mod is not None:
            return mod
        key, src = self._cache_source
        mod = codegen.load(key, src)
        try:
            x = self.initial_state()
            p = self.param_vector()
            sig = np.empty(max(self._L.nsig, 1))
            mod._eval_at(0.0, x.copy(), p, sig)  # every continuous call, typed
            mod._event_rate(p)
            if self._L.sample_order:
                mod._update(0.0, x.copy(), p, sig)  # every sample call, typed
            if self._L.nsw:
                mod._switches(0.0, x.copy(), p, np.empty(x.size), sig,
                              np.empty(self._L.nsw))  # every switch kernel, typed
        except Exception as exc:  # numba's TypingError and friends: trace them to a call
            from numba.core.errors import NumbaError

            if not isinstance(exc, NumbaError):
                raise
            raise self._diagnose(exc) from None
        object.__setattr__(self, "_cache_module", mod)
        return mod

    def _diagnose(self, exc) -> ParameterError:
        """Compile each call alone to find the one whose kernel rejects its arguments."""

        nx, nsig = self.nx, max(self._L.nsig, 1)

        def probe(ref, lines, signature, *extra):
            # the first line of the error compiling ``lines`` alone raises (None: it compiles)
            body = "\n".join(["@njit(cache=False, error_model='numpy')",
                              f"def _probe({signature}):"] + lines)
            mod = codegen.load_kernels(body, prefix="adaptctl_probe", imports={"kk": ref})
            try:
                mod._probe(0.0, np.zeros(nx), self._L.pvec.copy(), np.zeros(nx),
                           np.zeros(nsig), *extra)
            except Exception as e2:
                return next((ln for ln in str(e2).strip().splitlines() if ln.strip()), "")
            return None

        for comp, call in self._L.order + self._L.sample_order:
            ref = kernel_ref(call.kernel)
            first = probe(ref, self._call_stmt(comp, call, "kk"), "t, x, p, dx, sig")
            if first is not None:
                return ParameterError(
                    f"component {comp!r}: kernel {ref[0]}.{ref[1]} does not accept its declared "
                    f"arguments ({', '.join(call.args)}): {first}",
                    hint="check the kernel's signature against item 6 of "
                    "adaptctl.sim.contract (scalars are floats, vectors 1-D float arrays)")
        for comp, sw, a, b in self._L.switches:
            ref = kernel_ref(sw.kernel)
            args = ", ".join([self._arg_expr(comp, arg) for arg in sw.args] + [f"g[{a}:{b}]"])
            first = probe(ref, [f"    kk({args})"], "t, x, p, dx, sig, g",
                          np.zeros(self._L.nsw))
            if first is not None:
                return ParameterError(
                    f"component {comp!r}: switch kernel {ref[0]}.{ref[1]} does not accept its "
                    f"declared arguments ({', '.join(sw.args + ('g',))}): {first}",
                    hint="check the kernel's signature against items 6 and 14 of "
                    "adaptctl.sim.contract")
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        return ParameterError(f"the generated closed loop does not compile: {first}")

    # -- checked public path ----------------------------------------------------------
    def dynamics(self, t: float, x, params=None) -> tuple[np.ndarray, dict[str, float]]:
        """Checked closed-loop vector field and every signal at ``(t, x)``.

        Returns
        -------
        dx : ndarray, shape (nx,)
        signals : dict label -> float
        """
        x = self.check_state(x)
        p = self.param_vector() if params is None else self.check_params(params)
        mod = self.compile()
        sig = np.zeros(max(self._L.nsig, 1))
        dx = np.empty(self.nx)
        mod._eval(float(t), x, p, dx, sig)
        out = {}
        for lab, (buf, i) in self._L.labels.items():
            out[lab] = float(sig[i] if buf == "sig" else x[i])
        return dx, out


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
    """The calls the derivative depends on (``_deriv``: the calls touching ``dx`` and what
    they need; monitors and recorded-only signals run only at save points) and the calls the
    signals depend on (``_signals``: the calls writing a signal and what they need; the calls
    writing only derivatives are left out)."""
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
