"""Printers: a :class:`~adaptctl.sim.plan.Plan` turned into source.

:func:`numba_glue` prints the loop's glue for numba: one function of a ``mode`` over raw
pointers, ``glue(mode, t, x, p, dx, sig, g)`` (the modes of :mod:`adaptctl.sim._driver`),
compiled as a C callback (``numba.cfunc``) that the one cached driver calls through its
address. The kernels are imported by reference; they are compiled once with
``forceinline`` (``adaptctl._jit``) and cached with their bitcode, so LLVM inlines each
into the glue and the glue is all a new loop compiles.

Why one function of a mode and not one function per use (derivative, signals, switching
functions): numba types and lowers one body, ``_body``, once, and LLVM makes the copies:
the callback calls it in one branch per hot mode, and with ``_body`` inlined into each
(``forceinline``) the branch's test tells LLVM the mode, which folds the mode tests away.
Measured on Example 1's loop with a fresh cache for the glue only (kernels and driver
cached): 1.1 s to compile, against 2.2 s for three functions of their own with the kernels
inlined by LLVM and 5.5 s with numba's IR-level inlining (the former per-loop module); one
derivative evaluation 41 ns (54 ns with the mode tested at run time, 45 ns in the former
module). Passing the mode as a literal instead would have numba compile a specialisation of
``_body`` per mode (0.8 s each). A Jacobian column (``JAC``) reads the scalars of the calls
that read no state back from ``sig``, where the evaluation just before it left them.

Generated code is plain text with every array slice a constant: scalars returned by
kernels live in locals (written back to the buffer at the end) and every slice is taken
once at the top, so the values stay in registers instead of being reloaded after each
kernel writes through an array (measured 62 -> 49 ns per call of Example 1's vector
field). The size test at the top of ``_body`` lets LLVM know every array's size, so every
constant slice has a constant size (numba clamps a slice to its array's runtime size) and
the kernels' loops over those views unroll (Example 1: ``_deriv`` 68 -> 45 ns).

Another printer (C for a board) reads the same plan; nothing in the plan is numba's.
"""

from __future__ import annotations

from adaptctl.sim._driver import DERIV, EVAL, JAC, SIGNALS, SWITCHES, UPDATE
from adaptctl.sim.plan import Arg, Plan, PlannedCall

_BIT = {"deriv": (1 << DERIV) | (1 << JAC), "signals": 1 << SIGNALS,
        "switches": 1 << SWITCHES, "eval": 1 << EVAL}
_EVERY = (1 << DERIV) | (1 << JAC) | (1 << SIGNALS) | (1 << SWITCHES) | (1 << EVAL)
_WRITE_BACK = (1 << SIGNALS) | (1 << EVAL)


def _bits(call: PlannedCall) -> int:
    b = 0
    for f in call.functions:
        b |= _BIT[f]
    return b


def kernel_aliases(plan: Plan) -> dict[str, tuple[str, str]]:
    """Local alias -> (module, name) of every kernel the glue calls."""
    return {f"k{i}_{ref.name.lstrip('_')}": (ref.module, ref.name)
            for i, ref in enumerate(plan.kernels)}


class _Body:
    """The lines of ``_body``: views and scalar locals named once, calls in order."""

    def __init__(self, plan: Plan):
        self.plan = plan
        self.alias = {(m, n): a for a, (m, n) in kernel_aliases(plan).items()}
        # the scalars kernels return: locals (the buffer entry -> the local's name)
        self.scalars: dict[int, str] = {}
        for c in plan.calls:
            if c.returns is not None:
                self.scalars[c.returns.start] = f"s{len(self.scalars)}_{c.returns.text}"
        self.views: dict[str, str] = {}

    def expr(self, a: Arg, local: bool = True) -> str:
        """An argument as the glue writes it (a view or a local where there is one)."""
        if a.buffer == "t":
            return "t"
        if a.buffer == "num":
            return repr(a.value)
        if a.buffer == "empty":
            return "x[0:0]"
        if a.scalar:
            if local and a.buffer == "sig" and a.start in self.scalars:
                return self.scalars[a.start]
            return f"{a.buffer}[{a.start}]"
        text = f"{a.buffer}[{a.start}:{a.stop}]"
        if not local:
            return text
        if text not in self.views:
            self.views[text] = f"v{len(self.views)}"
        return self.views[text]

    def call(self, c: PlannedCall, local: bool = True) -> str:
        args = ", ".join(self.expr(a, local) for a in c.args)
        inv = f"{self.alias[(c.kernel.module, c.kernel.name)]}({args})"
        if c.returns is None:
            return inv
        return f"{self.expr(c.returns, local)} = {inv}"

    def zero_lines(self, c: PlannedCall) -> list[str]:
        out = []
        for a in c.zeros:
            if a.scalar:
                out.append(f"{self.expr(a)} = 0.0")
            else:
                out += [f"for _i in range({a.start}, {a.stop}):", f"    sig[_i] = 0.0"]
        return out

    def lines(self) -> list[str]:
        plan = self.plan
        body: list[str] = []
        i = 0
        calls = plan.calls
        while i < len(calls):
            c = calls[i]
            bits = _bits(c)
            if c.state_free and c.functions >= {"deriv"}:  # once per Jacobian: see the docstring
                other = bits & ~(1 << JAC)
                lines = []
                if c.returns is not None:
                    lines += [f"if m & {1 << JAC}:  # a Jacobian column: the value at this t",
                              f"    {self.expr(c.returns)} = sig[{c.returns.start}]"]
                lines += [f"{'elif' if lines else 'if'} m & {other}:",
                          f"    {self.call(c)}  # {c.component}"]
                if c.returns is not None:
                    lines.append(f"    sig[{c.returns.start}] = {self.expr(c.returns)}"
                                 "  # for the columns")
                body += lines
                i += 1
                continue
            # consecutive calls under one mode test and one guard share the tests
            j = i + 1
            while (j < len(calls) and _bits(calls[j]) == bits and calls[j].guard == c.guard
                   and not (calls[j].state_free and calls[j].functions >= {"deriv"})):
                j += 1
            group = calls[i:j]
            lines = []
            if c.guard is None:
                lines += [f"{self.call(k)}  # {k.component}" for k in group]
            else:
                lines.append(f"if p[{c.guard}] != 0.0:  # {c.component}: skipped while "
                             f"{c.guard_name} = 0")
                lines += [f"    {self.call(k)}" for k in group]
                zero = [z for k in group for z in self.zero_lines(k)]
                if zero:
                    lines += ["else:"] + [f"    {z}" for z in zero]
            if bits != _EVERY:
                lines = [f"if m & {bits}:  # " + ", ".join(sorted(c.functions))] + [
                    f"    {ln}" for ln in lines]
            body += lines
            i = j
        if plan.switches:
            body.append(f"if m & {1 << SWITCHES}:  # the switching functions into g")
            for s in plan.switches:
                args = [self.expr(a) for a in s.args] + [self.expr(Arg("g", "g", s.start,
                                                                       s.stop))]
                alias = self.alias[(s.kernel.module, s.kernel.name)]
                body.append(f"    {alias}({', '.join(args)})  # {s.component}")
        # the scalars back into the buffer where the mode records signals
        back = [(_bits(c) & _WRITE_BACK, c) for c in plan.calls
                if c.returns is not None and _bits(c) & _WRITE_BACK]
        for k, (bits, c) in enumerate(back):
            if k == 0 or back[k - 1][0] != bits:
                body.append(f"if m & {bits}:  # the returned scalars, for the save points")
            body.append(f"    sig[{c.returns.start}] = {self.expr(c.returns)}")
        return body


def numba_glue(plan: Plan) -> tuple[dict[str, tuple[str, str]], str]:
    """The numba glue of ``plan``: ``(kernel imports, module body)``.

    The body defines the constants ``NX``, ``NP``, ``NSIG`` (>= 1), ``NSW``, ``TS_INDEX``,
    the compiled ``_body(mode, t, x, p, dx, sig, g)`` and the plain function ``glue(mode,
    t, xp, pp, dxp, sigp, gp)`` over pointers, which :func:`adaptctl.sim.codegen.load_glue`
    compiles as a C callback (:data:`GLUE_SIGNATURE`).
    """
    b = _Body(plan)
    calls = b.lines()
    zeros = [ln for comp, (lo, hi) in plan.discrete.items()
             for ln in (f"for _i in range({lo}, {hi}):  # {comp}: discrete states",
                        "    dx[_i] = 0.0")]
    head = [f"{nm} = {expr}" for expr, nm in b.views.items()]
    init = [f"{nm} = 0.0" for nm in b.scalars.values()]
    conds = ["x.shape[0] != NX", "p.shape[0] != NP", "dx.shape[0] != NX",
             "sig.shape[0] != NSIG", "g.shape[0] != NSW + 1"]
    L = [f"NX = {plan.nx}  # the state's size",
         f"NP = {len(plan.param_names)}  # the parameter vector's size",
         f"NSIG = {max(plan.nsig, 1)}  # the signal buffer's size (at least 1)",
         f"NSW = {plan.nsw}  # switching functions (contract item 14); 0: none",
         f"TS_INDEX = {plan.ts_index}  # the sampling period p[TS_INDEX]; -1: none",
         "", "",
         "# the loop's calls for one mode (adaptctl.sim._driver): 0 deriv, 1 a Jacobian",
         "# column, 2 signals, 3 switching functions, 4 every call. _nrt=False: it only takes",
         "# views of its arrays, which without the runtime's reference counts are free",
         "@njit(cache=True, _nrt=False, error_model='numpy', forceinline=True)",
         "def _body(mode, t, x, p, dx, sig, g):",
         f"    if {' or '.join(conds)}:",
         "        raise ValueError('adaptctl glue: an array of the wrong size')",
         "    m = 1 << mode"]
    L += [f"    {ln}" for ln in head + init + zeros + calls]
    L += ["", "",
          "# the C callback the driver calls (compiled by codegen.load_glue)",
          "def glue(mode, t, xp, pp, dxp, sigp, gp):",
          "    x = carray(xp, NX)",
          "    p = carray(pp, NP)",
          "    dx = carray(dxp, NX)",
          "    sig = carray(sigp, NSIG)",
          "    g = carray(gp, NSW + 1)"]
    if plan.sample_calls:
        L += [f"    if mode == {UPDATE}:  # a sampling instant: every call, then the sample calls",
              f"        _body({EVAL}, t, x, p, dx, sig, g)"]
        for c in plan.sample_calls:
            if c.refresh:
                L.append(f"        _body({EVAL}, t, x, p, dx, sig, g)  # it reads signals of "
                         "updated states")
            stmt = b.call(c, local=False)
            if c.guard is None:
                L.append(f"        {stmt}  # {c.component}")
            else:  # skipped: the held states keep their values
                L += [f"        if p[{c.guard}] != 0.0:  # {c.component}: skipped while "
                      f"{c.guard_name} = 0", f"            {stmt}"]
        L.append("        return")
    else:
        L += [f"    if mode == {UPDATE}:  # no sample calls", "        return"]
    # the hot modes each call _body in a branch of their own: LLVM inlines _body into each
    # (forceinline) and, from the branch's test, knows the mode there and folds its mode
    # tests away, so the stages, the save points and the switch test run straight-line
    # code. The mode is passed as the variable, not the literal, so that numba types and
    # compiles _body once (a literal would be a specialisation of its own, 0.8 s each).
    for mode in (DERIV, JAC, SIGNALS, SWITCHES):
        L += [f"    if mode == {mode}:", "        _body(mode, t, x, p, dx, sig, g)",
              "        return"]
    L.append("    _body(mode, t, x, p, dx, sig, g)  # every call (or what the mode asks)")
    return kernel_aliases(plan), "\n".join(L)
