"""The closed loop: components wired by the names of the signals they read and write.

A :class:`ClosedLoop` is a compiler pipeline over its components:

1. the wiring pass (:func:`adaptctl.sim.plan.build_plan`): the declarations in, a plain
   :class:`~adaptctl.sim.plan.Plan` out (``loop.plan``: the layout of ``x``, ``p``, ``sig``
   and ``g``, the ordered calls with their arguments resolved, the roles and the checks'
   results; ``print(loop.plan)`` shows it);
2. a printer (:func:`adaptctl.sim.printers.numba_glue`): the plan in, the glue's source out
   (``loop.source``);
3. the compile (:meth:`ClosedLoop.compile`): the glue as a C callback, cached on disk by its
   content (:mod:`adaptctl.sim.codegen`), which the one driver (:mod:`adaptctl.sim._driver`,
   compiled once per installation) integrates.

On top of the plan it offers the names: every parameter, state and signal can be looked up
(:meth:`param_index`, :meth:`params`, :meth:`state_slice`, :meth:`signal_slot`,
:meth:`column`), so a sweep changes values without rebuilding or recompiling.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from types import ModuleType

import numpy as np

from adaptctl.errors import ParameterError
from adaptctl.sim import _driver, codegen
from adaptctl.sim.contract import Component, Declaration, ParamRange
from adaptctl.sim.plan import FEEDBACK_MODES, Plan, SignalSlot, _closest, build_plan
from adaptctl.sim.printers import numba_glue
from adaptctl import _signals
from adaptctl.sim.ticker import ticking

__all__ = ["FEEDBACK_MODES", "ClosedLoop", "CompiledLoop", "SignalSlot"]


@dataclass(frozen=True)
class CompiledLoop:
    """A loop's compiled glue, as the driver takes it.

    Attributes
    ----------
    glue : adaptctl.sim._driver.Glue
        The callback's address and the loop's sizes (the driver's ``glue`` argument).
    module : module
        The generated module (its source: ``loop.source``).
    callbacks : tuple of numba CFunc
        The compiled C callbacks, the glue and the LU of the state's size (kept alive here:
        the driver holds only their addresses).
    """

    glue: _driver.Glue
    module: ModuleType
    callbacks: tuple

    @property
    def nx(self) -> int:
        return self.glue.nx

    @property
    def nsig(self) -> int:
        """Entries of the signal buffer (at least 1)."""
        return self.glue.nsig

    @property
    def nsw(self) -> int:
        return self.glue.nsw

    @property
    def ts_index(self) -> int:
        return self.glue.ts_index

    @property
    def __name__(self) -> str:
        return self.module.__name__

    def _arrays(self, **arrays) -> None:
        # the glue reads and writes its buffers at constant sizes: a wrong size is refused
        # here, never a read or write past an array's end
        want = {"x": self.glue.nx, "dx": self.glue.nx, "p": self.glue.np,
                "sig": self.glue.nsig}
        for name, a in arrays.items():
            if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.ndim == 1
                    and a.flags.c_contiguous and a.flags.writeable and a.size == want[name]):
                raise ParameterError(
                    f"{name} must be a writeable, contiguous float64 array of shape "
                    f"({want[name]},), got {type(a).__name__} "
                    f"{getattr(a, 'dtype', '')} {getattr(a, 'shape', '')}",
                    hint="build x with loop.initial_state(), p with loop.params(), sig with "
                    "np.zeros(compiled.nsig)")

    def eval_at(self, t: float, x: np.ndarray, p: np.ndarray, sig: np.ndarray) -> np.ndarray:
        """Every call at ``(t, x)``: returns ``dx`` (shape (nx,)), fills ``sig`` (shape (nsig,))."""
        self._arrays(x=x, p=p, sig=sig)
        return _driver.eval_at(self.glue, float(t), x, p, sig)

    def signals(self, t: float, x, p, sig) -> None:
        """The save points' calls: every signal into ``sig`` (the calls writing only a
        derivative left out)."""
        self._arrays(x=x, p=p, sig=sig)
        _driver.signals_at(self.glue, float(t), x, p, sig)

    def deriv(self, t: float, x, p, dx, sig, jac: bool = False) -> None:
        """The derivative's calls only, into ``dx`` (``jac``: a Jacobian column, see
        :mod:`adaptctl.sim._driver`)."""
        self._arrays(x=x, p=p, dx=dx, sig=sig)
        _driver.deriv_at(self.glue, float(t), x, p, dx, sig, bool(jac))

    def switches(self, t: float, x, p, sig) -> np.ndarray:
        """The switching functions at ``(t, x)``, shape (nsw,)."""
        self._arrays(x=x, p=p, sig=sig)
        return _driver.switches_at(self.glue, float(t), x, p, sig)

    def update(self, t: float, x, p, sig) -> None:
        """The sample calls at ``t`` (``x`` updated in place)."""
        self._arrays(x=x, p=p, sig=sig)
        _driver.update_at(self.glue, float(t), x, p, sig)


#: The compiled loops of this process by content key and the time events' parameters
#: (which the glue's source does not hold: they are data for the driver): every loop of
#: one structure, built anywhere (another scenario build, an unpickled copy), shares one.
_COMPILED: dict[tuple, CompiledLoop] = {}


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
    views : mapping, optional
        The result's named views, as an assembly declares them through its roles
        (:func:`adaptctl.loops.roles.views`: ``estimates``, ``observer``, ``output``,
        ``reference``). Default: by the package's naming (states ``theta_hat.<name>``, the
        signal ``e_hat``, ``y`` and ``yr``); see :attr:`result_views`.

    Examples
    --------
    >>> loop = ClosedLoop((plant, controller))              # doctest: +SKIP
    >>> print(loop.plan)                                     # doctest: +SKIP
    >>> loop.param_index("plant.a")                          # doctest: +SKIP
    >>> p = loop.params(**{"observer.eps": 1e-3})           # doctest: +SKIP
    """

    components: tuple
    feedback: str = "output"
    context: Mapping = field(default_factory=dict)
    record: tuple[str, ...] | None = None
    period: str | None = None
    views: Mapping | None = None

    def __post_init__(self):
        object.__setattr__(self, "components", tuple(self.components))
        object.__setattr__(self, "context", dict(self.context))
        if self.record is not None:
            object.__setattr__(self, "record", tuple(self.record))
        plan, decls = build_plan(self.components, self.feedback, self.context, self.period)
        object.__setattr__(self, "_cache_plan", plan)
        object.__setattr__(self, "_cache_decls", decls)
        object.__setattr__(self, "_cache_arrays", (
            np.array(plan.param_defaults, dtype=float), np.array(plan.x0, dtype=float),
            np.array(plan.bounds, dtype=float)))
        # memo of pure functions of this (immutable) loop and small keys: the recording
        # plans and time scales that every simulate() call needs (~0.4 ms of Python a call
        # otherwise, against a 2-3 ms run); see _memo()
        object.__setattr__(self, "_cache_memo", {})

    # -- pickling: the components (kernels by reference) and the settings; plan rebuilt --
    def __getstate__(self):
        return {"components": self.components, "feedback": self.feedback,
                "context": dict(self.context), "record": self.record, "period": self.period,
                "views": self.views}

    def __setstate__(self, state):
        for k, v in state.items():
            object.__setattr__(self, k, v)
        self.__post_init__()

    # -- the plan and names -------------------------------------------------------------
    @property
    def plan(self) -> Plan:
        """The wiring pass's result (:class:`~adaptctl.sim.plan.Plan`): a plain value."""
        return self._cache_plan

    @property
    def nx(self) -> int:
        return self.plan.nx

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.plan.state_names

    @property
    def param_names(self) -> tuple[str, ...]:
        return self.plan.param_names

    @property
    def signal_names(self) -> tuple[str, ...]:
        """Every signal label (views of states are listed under :attr:`state_names`)."""
        return tuple(lab for lab, (buf, _) in self.plan.labels.items() if buf == "sig")

    @property
    def nsig(self) -> int:
        return self.plan.nsig

    @property
    def sampled(self) -> bool:
        """Whether the loop has sample calls (then ``Ts = p[loop.period]`` must be > 0)."""
        return bool(self.plan.sample_calls)

    @property
    def discrete_states(self) -> tuple[str, ...]:
        """Names of the states the sample calls update (held between samples)."""
        return tuple(self.plan.state_names[i] for i in self.plan.held)

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise ParameterError(f"no component named {name!r}",
                             hint="components: " + ", ".join(c.name for c in self.components))

    def declaration(self, name: str) -> Declaration:
        self.component(name)
        return self._cache_decls[name]

    def param_index(self, name: str) -> int:
        """Flat index of the parameter ``name`` (e.g. ``"observer.eps"``)."""
        try:
            return self.plan.param_names.index(name)
        except ValueError:
            raise ParameterError(f"the loop has no parameter {name!r}",
                                 hint=_closest(name, self.plan.param_names)) from None

    def param_slice(self, name: str) -> slice:
        """Slice of a component's parameters (``"observer"``), a group (``"controller.model"``) or one name."""
        if name in self.plan.p_ranges:
            return slice(*self.plan.p_ranges[name])
        comp, _, group = name.partition(".")
        if comp in self.plan.p_groups and group in self.plan.p_groups[comp]:
            return slice(*self.plan.p_groups[comp][group])
        i = self.param_index(name)
        return slice(i, i + 1)

    def param_vector(self) -> np.ndarray:
        """The flat parameter array ``p`` of the defaults (a fresh copy)."""
        return self._cache_arrays[0].copy()

    def params(self, base: np.ndarray | None = None, **values: float) -> np.ndarray:
        """A new parameter array: ``base`` (default: the defaults) with named entries replaced.

        Each value given is checked against the range its component declared
        (:class:`~adaptctl.sim.contract.ParamRange`) and against the ordered pairs it is part
        of (``law.lo.a < law.hi.a``), since a value set here bypasses the component's own
        checks.

        Raises
        ------
        ParameterError
            For an unknown name, a value that is not a finite number, or one outside its
            declared range (the message names the parameter, the value and the range).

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
        self.check_param_values(p, values)
        return p

    def param_range(self, name: str) -> ParamRange | None:
        """The range the component of ``name`` declared for it (``None``: any finite value)."""
        self.param_index(name)
        return self._param_checks()[0].get(name)

    def param_pairs(self) -> tuple[tuple[str, str], ...]:
        """The declared ordered pairs ``(a, b)``, public names, that need ``a < b``."""
        return self._param_checks()[1]

    def check_param_values(self, p, names) -> None:
        """Refuse ``p`` if an entry of ``names`` breaks its declared range, or an ordered
        pair one of them belongs to is not ordered.

        Raises
        ------
        ParameterError
            Naming the parameter, its value, the range and the component that declared it.
        """
        ranges, pairs = self._param_checks()
        index = self.plan.param_names.index
        names = set(names)
        for n in names:
            r = ranges.get(n)
            if r is not None:
                comp = self.component(n.split(".", 1)[0])
                r.check(n, p[index(n)], where=f"{comp.name} ({type(comp).__name__})")
        for a, b in pairs:
            if a in names or b in names:
                va, vb = float(p[index(a)]), float(p[index(b)])
                if not va < vb:
                    raise ParameterError(f"{a} = {va:g} and {b} = {vb:g} leave an empty set: "
                                         f"need {a} < {b}",
                                         hint=f"set both, or see adaptctl params SCENARIO "
                                         f"for {a} and {b}")

    def _param_checks(self):
        def compute():
            ranges, pairs = {}, []
            for c in self.components:
                for g in self._cache_decls[c.name].params:
                    ranges.update({f"{c.name}.{n}": r for n, r in g.ranges})
                    pairs += [(f"{c.name}.{a}", f"{c.name}.{b}") for a, b in g.ordered]
            return ranges, tuple(pairs)

        return self._memo(("param_checks",), compute)

    def check_params(self, params) -> np.ndarray:
        p = np.asarray(params, dtype=float)
        if p.shape != (len(self.plan.param_names),):
            raise ParameterError(f"params must have shape ({len(self.plan.param_names)},), got "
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
            return self.plan.state_names.index(name)
        except ValueError:
            raise ParameterError(f"the loop has no state {name!r}",
                                 hint=_closest(name, self.plan.state_names)) from None

    def state_slice(self, name: str) -> slice:
        """Slice of a component's states (``"observer"``) or of one state label."""
        if name in self.plan.x_ranges:
            return slice(*self.plan.x_ranges[name])
        i = self.state_index(name)
        return slice(i, i + 1)

    def signal_slot(self, name: str) -> SignalSlot:
        """Where the signal ``name`` (wiring name, e.g. ``"e_hat"``) lives."""
        try:
            return self.plan.slots[name]
        except KeyError:
            raise ParameterError(f"the loop has no signal {name!r}",
                                 hint="signals: " + ", ".join(sorted(self.plan.slots))) from None

    def column(self, label: str) -> int:
        """Index of a state or signal label in the combined vector ``[x | sig]``."""
        try:
            buf, i = self.plan.labels[label]
        except KeyError:
            raise ParameterError(f"the loop has no state or signal {label!r}",
                                 hint=_closest(label, tuple(self.plan.labels))) from None
        return i if buf == "x" else self.nx + i

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(self.plan.labels)

    def initial_state(self, **values: float) -> np.ndarray:
        """The initial state ``x(0)``, with named entries replaced (``**{"plant.y": 1.0}``)."""
        x = self._cache_arrays[1].copy()
        for k, v in values.items():
            x[self.state_index(k)] = float(v)
        return x

    @property
    def bounds(self) -> np.ndarray:
        return self._cache_arrays[2].copy()

    @property
    def result_views(self) -> dict:
        """The named views of this loop's results (``SimulationResult.views``): the views
        given, else by the package's naming (estimates: states ``theta_hat.<name>``;
        observer: the labels of the signal ``e_hat``, else states ``e_hat.<i>``; ``y`` and
        ``yr``)."""
        def derive():
            names = self.plan.state_names
            est = {s[len("theta_hat."):]: s for s in names if s.startswith("theta_hat.")}
            if "e_hat" in self.plan.slots:
                obs = self.plan.slots["e_hat"].labels
            else:
                obs = tuple(s for s in names if s.startswith("e_hat."))
            out = {"estimates": est, "observer": tuple(obs), "output": "y",
                   "reference": "yr"}
            given = dict(self.views or {})
            for k, v in given.items():
                out[k] = dict(v) if k == "estimates" else (tuple(v) if k == "observer" else v)
            for k in ("estimates",):
                for name, lab in out[k].items():
                    self.column(lab)  # a view names a label of this loop
            for lab in out["observer"]:
                self.column(lab)
            return out

        return {k: (dict(v) if isinstance(v, dict) else v)
                for k, v in self._memo(("views",), derive).items()}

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
            if self.record is None or self.nx + self.plan.nsig <= self.RECORD_ALL_UP_TO:
                sigs = tuple(self.plan.labels)  # views of states (u = z_1) included, as aliases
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
                a, b = self.plan.p_ranges[c.name]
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

    # -- printing and compiling ---------------------------------------------------------
    @cached_property
    def _cache_source(self) -> tuple[str, str]:
        imports, body = numba_glue(self.plan)
        return codegen.build_source(imports, body)

    @property
    def source(self) -> str:
        """The generated glue module's source."""
        return self._cache_source[1]

    @property
    def key(self) -> str:
        """Content key of the generated module (same structure, same key, in any process)."""
        return self._cache_source[0]

    def compile(self) -> CompiledLoop:
        """The compiled glue for this structure (cached on disk and in-process).

        The first call compiles the glue (or loads it from the disk cache); a kernel that
        does not accept its declared arguments is reported with its component's name. The
        driver is compiled once per installation and loaded on a process's first run.
        """
        done = self.__dict__.get("_cache_compiled")
        if done is not None:
            return done
        key, src = self._cache_source
        memo = (key, self.plan.event_rate, self.plan.event_active)
        done = _COMPILED.get(memo)
        if done is not None:
            object.__setattr__(self, "_cache_compiled", done)
            return done
        plan = self.plan
        what = (f"the loop's glue ({plan.nx} states, {len(plan.calls) + len(plan.sample_calls)}"
                " kernel calls)")
        # a Ctrl-C that numba's callbacks swallow here is raised again after the block
        with _signals.unswallowed(), ticking(what):
            try:
                mod, cb = codegen.load_glue(key, src)
            except Exception as exc:  # numba's TypingError and friends: trace them to a call
                from numba.core.errors import NumbaError

                if not isinstance(exc, NumbaError):
                    raise
                raise self._diagnose(exc) from None
            lu = codegen.load_callback(*_driver.lu_source(plan.nx), "lu",
                                       _driver.LU_SIGNATURE, prefix="adaptctl_lu")
        glue = _driver.Glue(int(cb.address), plan.nx, len(plan.param_names), max(plan.nsig, 1),
                            plan.nsw, plan.ts_index, plan.event_rate,
                            np.array(plan.event_active, dtype=np.int64), int(lu.address))
        done = _COMPILED[memo] = CompiledLoop(glue, mod, (cb, lu))
        object.__setattr__(self, "_cache_compiled", done)
        return done

    def _diagnose(self, exc) -> ParameterError:
        """Compile each call alone to find the one whose kernel rejects its arguments."""
        from adaptctl.sim.printers import _Body

        nx, nsig = self.nx, max(self.plan.nsig, 1)
        body = _Body(self.plan)

        def probe(ref, line, signature, *extra):
            # the first line of the error compiling ``line`` alone raises (None: it compiles)
            src = "\n".join(["@njit(cache=False, error_model='numpy')",
                             f"def _probe({signature}):", f"    {line}"])
            mod = codegen.load_kernels(src, prefix="adaptctl_probe",
                                       imports={"kk": (ref.module, ref.name)})
            try:
                mod._probe(0.0, np.zeros(nx), self.param_vector(), np.zeros(nx),
                           np.zeros(nsig), *extra)
            except Exception as e2:
                return next((ln for ln in str(e2).strip().splitlines() if ln.strip()), "")
            return None

        for c in self.plan.calls + self.plan.sample_calls:
            line = body.call(c, local=False).replace(
                body.alias[(c.kernel.module, c.kernel.name)] + "(", "kk(", 1)
            first = probe(c.kernel, line, "t, x, p, dx, sig")
            if first is not None:
                return ParameterError(
                    f"component {c.component!r}: kernel {c.kernel.module}.{c.kernel.name} does "
                    f"not accept its declared arguments ({', '.join(a.text for a in c.args)}): "
                    f"{first}",
                    hint="check the kernel's signature against item 6 of "
                    "adaptctl.sim.contract (scalars are floats, vectors 1-D float arrays)")
        for s in self.plan.switches:
            args = ", ".join([body.expr(a, local=False) for a in s.args]
                             + [f"g[{s.start}:{s.stop}]"])
            first = probe(s.kernel, f"kk({args})", "t, x, p, dx, sig, g",
                          np.zeros(self.plan.nsw))
            if first is not None:
                names = tuple(a.text for a in s.args) + ("g",)
                return ParameterError(
                    f"component {s.component!r}: switch kernel {s.kernel.module}."
                    f"{s.kernel.name} does not accept its declared arguments "
                    f"({', '.join(names)}): {first}",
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
        comp = self.compile()
        sig = np.zeros(comp.nsig)
        dx = comp.eval_at(float(t), x, p, sig)
        out = {}
        for lab, (buf, i) in self.plan.labels.items():
            out[lab] = float(sig[i] if buf == "sig" else x[i])
        return dx, out
