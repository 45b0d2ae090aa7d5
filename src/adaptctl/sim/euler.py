"""A continuous-time controller side made fully discrete: forward Euler at the samples, outputs held.

For a loop whose controller side has no discrete-time form of its own (the sliding
observer-controller of ``docs/sliding.md``), :func:`euler_sampled` wraps each of its
components so that, at every sampling instant ``t_k`` (contract item 11):

1. every call that computes signals runs at ``t_k`` from the held states and the
   measurement, and its signals are *held* until ``t_(k+1)`` (they become states: the
   plant receives ``u(t_k)`` under a zero-order hold);
2. every state takes one forward-Euler step, ``x_(k+1) = x_k + Ts f(x_k, ...)``, with the
   signals of step 1: all components step from the states at ``t_k`` (each reads the
   others' states as held before the instant, ``Call(held=...)``).

This is the discretisation a board runs when no better one is known, and the one
``adaptctl codegen`` then prints (``docs/codegen.md``): it is first order in ``Ts`` and
stable only where ``Ts`` is small against the controller side's fastest time constant.

Each wrapped component keeps its name, kind, parameters and state labels; its states are
``[the original (n) | the held signals | the last rates (n), labelled rate.<label>]``. The Euler step of a
component's ``dx`` kernel is a small generated kernel (``euler_<name>``, cached on disk as
every generated module) that calls the original into the rates and adds ``Ts`` times them.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

from adaptctl.errors import ParameterError
from adaptctl.sim.contract import Call, Component, Declaration, Signal
from adaptctl.sim.kernels import kernel_ref

_VIEW = re.compile(r"^(\w+)\[(\d+)(?::(\d+))?\]$|^(\w+)$")


def _euler_kernel(call: Call):
    """The generated Euler step of one ``dx`` call: ``(args with x, dx replaced, Ts)``."""
    from adaptctl.sim import codegen

    mod, name = kernel_ref(call.kernel)
    args = [f"a{i}" for i in range(len(call.args))]
    ix, idx = call.args.index("x"), call.args.index("dx")
    body = "\n".join([
        "@njit(cache=True, error_model='numpy', forceinline=True)",
        f"def euler_step({', '.join(args)}, Ts):",
        f"    base({', '.join(args)})",
        f"    for i in range({args[ix]}.size):",
        f"        {args[ix]}[i] += Ts * {args[idx]}[i]"])
    return codegen.load_kernels(body, prefix="adaptctl_euler",
                                imports={"base": (mod, name)}).euler_step


@dataclass(frozen=True)
class EulerSampled(Component):
    """``base`` with its calls at the samples and its states stepped by Euler (module
    docstring). ``held_views``: every signal that is a view of a wrapped component's
    original states (read as held before the instant)."""

    base: Component
    held_views: frozenset = frozenset()

    def __post_init__(self):
        if not isinstance(self.base, Component):
            raise ParameterError(f"EulerSampled wraps a Component, got {type(self.base).__name__}")

    @property
    def name(self) -> str:
        return self.base.name

    @property
    def kind(self) -> str:
        return self.base.kind

    def __getattr__(self, attr):
        if attr.startswith("_") or attr in ("base", "held_views"):
            raise AttributeError(attr)
        return getattr(self.base, attr)

    def declare(self, context: Mapping) -> Declaration:
        d = self.base.declare(context)
        n = len(d.states)
        # the buffered signals the non-dx calls write become held states, in order
        held_at, held_states, at = {}, [], n
        for s in d.signals:
            if s.source is None:
                size = s.width
                held_at[s.name] = (at, at + size, s.shape is None)
                labels = s.labels or ((s.name,) if s.shape is None else
                                      tuple(f"{s.name}.{i + 1}" for i in range(size)))
                held_states += list(labels)
                at += size
        for c in d.calls:
            if c.sampled:
                raise ParameterError(f"component {self.name!r} already has sample calls; "
                                     "Euler sampling is for continuous-time components")
            if c.returns is not None and c.returns not in held_at:
                raise ParameterError(f"component {self.name!r}: returns={c.returns!r} is not "
                                     "a buffered signal")
        rate_at = at
        states = tuple(d.states) + tuple(held_states) + tuple(
            f"rate.{lab}" for lab in d.states)
        x0 = tuple(d.x0) + (0.0,) * (len(held_states) + n)
        signals = []
        for s in d.signals:
            if s.name in held_at:
                a, b, scalar = held_at[s.name]
                signals.append(replace(s, source=f"x[{a}]" if scalar else f"x[{a}:{b}]"))
            else:
                signals.append(replace(s, source=self._rebase(s.source, held_at, n)))
        main, rate = f"{self.name}_state", f"{self.name}_rates"
        signals += [Signal(main, shape=n, source=f"x[0:{n}]"),
                    Signal(rate, shape=n, source=f"x[{rate_at}:{rate_at + n}]")]
        views = set(self.held_views) | {main} | {
            s.name for s in d.signals if s.source is not None and s.source.startswith("x")}
        calls = []
        for c in d.calls:
            if "dx" in c.args:
                if any(a.startswith("dx:") for a in c.args) or "x" not in c.args:
                    raise ParameterError(f"component {self.name!r}: an Euler step needs a dx "
                                         "call on its own x (no dx:<other>)")
                args = tuple(f"out:{main}" if a == "x" else f"out:{rate}" if a == "dx" else a
                             for a in c.args) + ("Ts",)
                held = tuple(a for a in args if a in views and not a.startswith("out:"))
                calls.append(Call(_euler_kernel(c), args, guard=c.guard, at="sample",
                                  held=held))
            else:
                args = tuple(main if a == "x" else a for a in c.args)
                held = tuple(a for a in args if a in views)
                calls.append(Call(c.kernel, args, returns=c.returns, guard=c.guard,
                                  at="sample", held=held))
        return Declaration(states=states, x0=x0, params=d.params, signals=tuple(signals),
                           calls=tuple(calls), state_feedback=d.state_feedback)

    def _rebase(self, source: str, held_at: dict, n: int) -> str:
        # a view of a buffered signal ("ctrl[0]") becomes a view of its held state; "x" (the
        # whole original state) the view of the original block
        if source.strip() == "x":
            return f"x[0:{n}]"
        m = _VIEW.match(source.strip())
        if m is None:
            return source
        name = m.group(1) or m.group(4)
        if name not in held_at:
            return source
        a, b, scalar = held_at[name]
        if m.group(4):
            return f"x[{a}]" if scalar else f"x[{a}:{b}]"
        lo = int(m.group(2))
        if m.group(3) is None:
            return f"x[{a + lo}]"
        return f"x[{a + lo}:{a + int(m.group(3))}]"


def euler_sampled(components: Sequence[Component], names: Sequence[str],
                  context: Mapping) -> tuple[Component, ...]:
    """``components`` with those named in ``names`` wrapped (:class:`EulerSampled`), each
    told every wrapped component's views of its original states."""
    names = set(names)
    views = set()
    for c in components:
        if c.name in names:
            for s in c.declare(context).signals:
                if s.source is not None and s.source.strip().startswith("x"):
                    views.add(s.name)
    return tuple(EulerSampled(c, frozenset(views)) if c.name in names else c
                 for c in components)


__all__ = ["EulerSampled", "euler_sampled"]
