"""The C printer: the controller side of a loop's plan as one C99 translation unit.

The same :class:`~adaptctl.sim.plan.Plan` the numba printer reads (``sim/printers.py``):
its layout, its calls with their resolved arguments and the order of its sample calls.
:func:`partition` splits the plan at the sensor and the actuator: the *controller side* is
every component of kind ``reference``, ``observer``, ``controller``, ``law`` or
``approximator`` plus the one holding the sampling period; the rest (plant, disturbance, measurement noise, monitors)
stays in the simulator. The controller side must

- have discrete states only (``discrete_law=1``: updated at the samples, held between);
- read exactly one signal from the plant side, the measurement (``y``, or ``y_meas``
  behind the noise), which becomes ``PREFIX_step``'s argument ``y``;
- give exactly one scalar signal to the plant side, the actuator command ``u`` (monitors,
  which only record, are not counted), which ``PREFIX_step`` returns.

:func:`print_c` then writes ``PREFIX_step`` as the numba glue's ``UPDATE`` mode does at a
sampling instant: the controller side's continuous calls (the command, ``y_r`` and its
derivatives at ``t_k``), then the sample calls in the plan's order, each translated by
:mod:`adaptctl.codegen.kernel_c` with every argument resolved to a struct field
(``s->observer.e_hat[0]``, ``p->observer_eps``) or a local. A check that fails is an
:class:`~adaptctl.errors.AdaptctlError` naming the component (exit status 2).
"""

from __future__ import annotations

import keyword
import re
from dataclasses import dataclass

from adaptctl.codegen.kernel_c import Arr, Emitter, KernelTranslationError, Real, translate_call
from adaptctl.errors import AdaptctlError

#: Component kinds that run on the board.
CONTROLLER_KINDS = ("reference", "observer", "controller", "law", "approximator")

_C_KEYWORDS = set("""auto break case char const continue default do double else enum extern
float for goto if inline int long register restrict return short signed sizeof static struct
switch typedef union unsigned void volatile while _Bool _Complex _Imaginary""".split())


class CodegenError(AdaptctlError):
    """The loop cannot be printed as C (names the component and what to change)."""


def c_identifier(text: str) -> str:
    """``text`` as a C identifier: other characters become ``_``; a keyword gets ``_``."""
    out = re.sub(r"\W", "_", text, flags=re.ASCII)
    if not out or out[0].isdigit():
        out = "_" + out
    if out in _C_KEYWORDS or keyword.iskeyword(out):
        out += "_"
    return out


@dataclass(frozen=True)
class Partition:
    """The controller side of a plan (module docstring).

    Attributes
    ----------
    components : tuple of str
        In layout order.
    states : tuple of int
        Flat state indices, in layout order (the C state, flattened).
    params : tuple of int
        Flat parameter indices, in layout order (the C parameters, flattened).
    measurement : str
        The signal the controller side reads from the plant side.
    measurement_index : int
        Its place in the signal buffer.
    output : str
        The signal the plant side reads (``u``).
    output_index : int
        Its flat state index (the actuator command is held: a discrete state).
    views : tuple of (name, start, stop, scalar)
        Other signals the plant side reads, views of the controller's state (a plant's
        ``z = (u, .., u^(m-1))`` for its output derivatives).
    """

    components: tuple[str, ...]
    states: tuple[int, ...]
    params: tuple[int, ...]
    measurement: str
    measurement_index: int
    output: str
    output_index: int
    views: tuple = ()


def partition(plan) -> Partition:
    """The controller side of ``plan``, checked (see the module docstring)."""
    if plan.ts_index < 0:
        raise CodegenError("the loop is not sampled: the C code runs at the samples",
                           hint="set a sampling period, e.g. --set Ts=1e-3")
    owner_of_period = next((r.name for r in plan.roles
                            if plan.p_ranges.get(r.name, (0, 0))[0] <= plan.ts_index
                            < plan.p_ranges.get(r.name, (0, 0))[1]), None)
    comps = tuple(r.name for r in plan.roles
                  if r.kind in CONTROLLER_KINDS or r.name == owner_of_period)
    side = set(comps)
    for r in plan.roles:
        if r.name not in side:
            continue
        a, b = plan.x_ranges.get(r.name, (0, 0))
        if b > a and plan.discrete.get(r.name) != (a, b):
            raise CodegenError(
                f"component {r.name!r} ({r.cls}) integrates its states "
                f"({', '.join(plan.state_names[a:b][:3])}{', ...' if b - a > 3 else ''}) in "
                "continuous time; the C code updates the controller at the samples only",
                hint="generate from the fully discrete controller: --set discrete_law=1 "
                "(the codegen command sets it), or give the component a discrete-time form")
    writes = {w for r in plan.roles if r.name in side for w in r.writes}
    reads = {w for r in plan.roles if r.name in side for w in r.reads}
    outside = sorted(reads - writes)
    if len(outside) != 1:
        raise CodegenError(
            "the controller side must read one signal from the plant side (the "
            f"measurement), it reads {outside or 'none'}",
            hint="the C step takes one measurement y(t_k)")
    meas = outside[0]
    mslot = plan.slots[meas]
    if not mslot.scalar or mslot.buffer != "sig":
        raise CodegenError(f"the measurement {meas!r} must be a scalar signal")
    if meas in plan.privileged:
        raise CodegenError(f"the controller reads {meas!r}, which is not measured")
    given = sorted({s for r in plan.roles if r.name not in side and r.kind != "monitor"
                    for s in r.reads if s in writes})
    out = "u" if "u" in given else given[0] if len(given) == 1 else None
    if out is None:
        raise CodegenError(f"the controller side must give the plant one actuator command "
                           f"'u', it gives {given or 'none'}",
                           hint="the C step returns one u(t_k)")
    for g in given:  # what else the plant side reads (a plant's z = u, u', ... for its Y)
        sl = plan.slots[g]
        if sl.buffer != "x":
            raise CodegenError(f"the plant side reads {g!r} from the controller, which is not "
                               "held between samples")
    oslot = plan.slots[out]
    if not (oslot.scalar and oslot.buffer == "x"):
        raise CodegenError(f"the actuator command {out!r} must be held between samples (a "
                           "scalar view of a discrete state)")
    states = tuple(i for r in plan.roles if r.name in side
                   for i in range(*plan.x_ranges.get(r.name, (0, 0))))
    params = tuple(i for r in plan.roles if r.name in side
                   for i in range(*plan.p_ranges.get(r.name, (0, 0))))
    extra = tuple((g, plan.slots[g].start, plan.slots[g].stop, plan.slots[g].scalar)
                  for g in given if g != out)
    return Partition(comps, states, params, meas, mslot.start, out, oslot.start, extra)


@dataclass(frozen=True)
class Field:
    """One member of the state struct: ``s-><component>.<name>`` (``size``: an array)."""

    component: str
    name: str
    size: int  # 0: a scalar
    labels: tuple[str, ...]
    index: tuple[int, ...]  # the flat state indices


def state_fields(plan, part: Partition) -> dict[str, list[Field]]:
    """The state struct's members, per component: consecutive labels ``head.tail`` with
    the same ``head`` become one array ``head[k]``; a label without a dot a scalar."""
    out: dict[str, list[Field]] = {}
    for comp in part.components:
        a, b = plan.x_ranges.get(comp, (0, 0))
        if b <= a:
            continue
        fields: list[Field] = []
        used: set[str] = set()
        i = a
        while i < b:
            lab = plan.state_names[i]
            if lab.startswith(comp + "."):
                lab = lab[len(comp) + 1:]
            head, dot, _ = lab.partition(".")
            j = i + 1
            if dot:
                while j < b:
                    nxt = plan.state_names[j]
                    if nxt.startswith(comp + "."):
                        nxt = nxt[len(comp) + 1:]
                    if nxt.partition(".")[0] != head or "." not in nxt:
                        break
                    j += 1
            name = c_identifier(head)
            base, k = name, 2
            while name in used:
                name, k = f"{base}_{k}", k + 1
            used.add(name)
            fields.append(Field(comp, name, j - i if dot else 0,
                                tuple(plan.state_names[i:j]), tuple(range(i, j))))
            i = j
        out[comp] = fields
    return out


def param_fields(plan, part: Partition) -> dict[int, str]:
    """Flat parameter index -> the params struct's member (dots become underscores)."""
    out, seen = {}, {}
    for i in part.params:
        name = c_identifier(plan.param_names[i].replace(".", "_"))
        if name in seen:
            raise CodegenError(f"the parameters {plan.param_names[seen[name]]!r} and "
                               f"{plan.param_names[i]!r} both become the C name {name!r}",
                               hint="rename one of them")
        seen[name] = i
        out[i] = name
    return out


class _Places:
    """Where the plan's buffers live in C: states in ``*s``, parameters in ``*p``, signals
    in the local ``sig``, ``t`` and the measurement in the step's arguments."""

    def __init__(self, plan, part: Partition, fields, pnames):
        self.plan = plan
        self.part = part
        self.x: dict[int, str] = {}
        for flist in fields.values():
            for f in flist:
                for k, i in enumerate(f.index):
                    self.x[i] = (f"s->{c_identifier(f.component)}.{f.name}"
                                 + (f"[{k}]" if f.size else ""))
        self.p = {i: f"p->{n}" for i, n in pnames.items()}
        sig = sorted({i for c in self._calls() for a in c.args + ((c.returns,) if c.returns
                                                                   else ())
                      if a is not None and a.buffer == "sig"
                      for i in range(a.start, a.stop if not a.scalar else a.start + 1)}
                     - {part.measurement_index})
        self.sig = {i: f"sig[{k}]" for k, i in enumerate(sig)}
        self.sig[part.measurement_index] = "yk"
        self.nsig = len(sig)

    def _calls(self):
        side = set(self.part.components)
        return [c for c in self.plan.calls + self.plan.sample_calls if c.component in side]

    def place(self, buffer: str, i: int, comp: str) -> str:
        table = {"x": self.x, "p": self.p, "sig": self.sig}.get(buffer)
        if table is None or i not in table:
            raise CodegenError(f"component {comp!r} reads {buffer}[{i}], which is not on the "
                               "controller side")
        return table[i]

    def arg(self, a, comp: str, em: Emitter):
        if a.buffer == "t":
            return Real("tk")
        if a.buffer == "num":
            return float(a.value)
        if a.buffer == "empty":
            return Arr(())
        if a.buffer in ("dx", "g"):
            raise CodegenError(f"component {comp!r}: a call writes {a.buffer}, which the C "
                               "code has no use for at a sample")
        if a.scalar:
            return Real(self.place(a.buffer, a.start, comp))
        elems = tuple(self.place(a.buffer, i, comp) for i in range(a.start, a.stop))
        return Arr(elems, writable=a.buffer != "p")


def _write_call(em: Emitter, places: _Places, c) -> None:
    where = f"component {c.component!r}"
    args = [places.arg(a, c.component, em) for a in c.args]
    ret = places.place(c.returns.buffer, c.returns.start, c.component) if c.returns else None
    kernel = c.kernel.resolve()
    try:
        if c.guard is not None:
            em.emit(f"if ({places.p[c.guard]} != {em.lit(0.0)}) {{  /* skipped while "
                    f"{c.guard_name} = 0 */")
            em.depth += 1
            translate_call(em, kernel, args, where, ret)
            em.depth -= 1
            zeros = [places.place(z.buffer, i, c.component) for z in c.zeros
                     for i in range(z.start, z.stop if not z.scalar else z.start + 1)]
            if zeros:
                em.emit("} else {")
                for z in zeros:
                    em.emit(f"    {z} = {em.lit(0.0)};")
            em.emit("}")
        else:
            translate_call(em, kernel, args, where, ret)
    except KernelTranslationError:
        raise
    except AdaptctlError as exc:
        raise CodegenError(f"{where}: {exc.message}", hint=exc.hint) from None


@dataclass(frozen=True)
class CSource:
    """The printed controller: header, implementation and the PIL shim."""

    header: str
    source: str
    shim: str
    fields: dict
    param_names: dict  # flat index -> C member
    partition: Partition
    real: str = "double"


def print_c(plan, prefix: str, real: str = "double", defaults=None, x0=None,
            title: str = "") -> CSource:
    """``PREFIX.h``, ``PREFIX.c`` and the verification shim for the controller side.

    Parameters
    ----------
    plan : adaptctl.sim.plan.Plan
    prefix : str
        A C identifier prefixing every public name.
    real : {"double", "float"}
        The type the controller computes in (the API keeps ``double`` t, y and u).
    defaults : array_like, shape (np,)
        The parameter values of this design (default: the plan's).
    x0 : array_like, shape (nx,)
        The initial state (default: the plan's).
    title : str
        One line for the files' heads (the scenario).
    """
    part = partition(plan)
    fields = state_fields(plan, part)
    pnames = param_fields(plan, part)
    places = _Places(plan, part, fields, pnames)
    defaults = list(plan.param_defaults if defaults is None else defaults)
    x0 = list(plan.x0 if x0 is None else x0)
    P = prefix
    R = f"{P}_real"
    em = Emitter(real, R)
    em.known = {places.p[i]: float(defaults[i]) for i in part.params}
    side = set(part.components)
    cont = [c for c in plan.calls if c.component in side]
    samples = [c for c in plan.sample_calls if c.component in side]
    lit = em.lit

    # ---- header
    H = [f"/* {P}.h: the adaptive output-feedback controller generated by adaptctl.",
         f" * {title}" if title else " *",
         " * C99, one translation unit (" + P + ".c); no allocation, no global mutable state,",
         " * no recursion. Call " + P + "_init once, then " + P + "_step at every sample t_k. */",
         f"#ifndef {P.upper()}_H", f"#define {P.upper()}_H", "",
         f"/* the type the controller computes in */", f"typedef {real} {R};", "",
         "/* the controller's whole discrete state, updated by each step */",
         "typedef struct {"]
    for comp in part.components:
        fl = fields.get(comp)
        if not fl:
            continue
        H.append("    struct {")
        for f in fl:
            labs = ", ".join(f.labels)
            H.append(f"        {R} {f.name}{f'[{f.size}]' if f.size else ''};  /* {labs} */")
        H.append(f"    }} {c_identifier(comp)};  /* {comp} */")
    H += [f"}} {P}_state;", "",
          "/* every design constant, named as `adaptctl params SCENARIO --loop` names it */",
          "typedef struct {"]
    for i in part.params:
        H.append(f"    {R} {pnames[i]};  /* {plan.param_names[i]} */@STRUCT{i}@")
    H += [f"}} {P}_params;", "",
          f"/* the constants of this design */",
          f"extern const {P}_params {P}_default_params;", "",
          f"/* the state before the first sample */",
          f"void {P}_init({P}_state *s, const {P}_params *p);", "",
          f"/* one sample: t = t_k [s], y = y(t_k); returns u, held on [t_k, t_k + Ts) */",
          f"double {P}_step({P}_state *s, const {P}_params *p, double t, double y);", "",
          f"#endif /* {P.upper()}_H */", ""]

    # ---- source
    body = [f"/* {P}.c: generated by adaptctl from the loop's plan; see README.md. */",
            f"#include <math.h>", f'#include "{P}.h"', "",
            f"const {P}_params {P}_default_params = {{"]
    for i in part.params:
        body.append(f"    /* {plan.param_names[i]} */ {lit(defaults[i])},")
    body += ["};", "", f"void {P}_init({P}_state *s, const {P}_params *p)", "{",
             "    (void)p;"]
    for i in part.states:
        body.append(f"    {places.x[i]} = {lit(x0[i])};  /* {plan.state_names[i]} */")
    body += ["}", "", f"double {P}_step({P}_state *s, const {P}_params *p, double t, double y)",
             "{", f"    const {R} tk = ({R})t;", f"    const {R} yk = ({R})y;"]
    if places.nsig:
        sig_doc = ", ".join(f"sig[{k}] {_signal_name(plan, i)}" for i, k in
                            sorted((i, int(v[4:-1])) for i, v in places.sig.items()
                                   if v.startswith("sig[")))
        body.append(f"    {R} sig[{places.nsig}];  /* the signals at t_k: {sig_doc} */")
    body.append("    (void)tk;")
    body.append("    (void)yk;")
    em.lines = []
    em.depth = 1

    def eval_all(note):
        em.emit(f"/* {note} */")
        for c in cont:
            _write_call(em, places, c)

    eval_all("the controller's signals at t_k (as the simulator evaluates them first)")
    for c in samples:
        if c.refresh:
            eval_all("again: the next call reads signals of states updated at t_k")
        em.emit(f"/* {c.component}: {c.kernel.name} (at the sample) */")
        _write_call(em, places, c)
    body += em.lines
    body += [f"    return (double){places.x[part.output_index]};  /* {part.output} */", "}", ""]
    structural = {i for i in part.params if places.p[i] in em.structural}
    H = [re.sub(r"@STRUCT(\d+)@", lambda m: (
        "  /* structural: the code is generated for this value */"
        if int(m.group(1)) in structural else ""), ln) for ln in H]

    # ---- the verification shim (not part of the deliverable): flat doubles <-> structs
    sh = [f'#include "{P}.h"', "",
          "/* adaptctl's processor-in-the-loop shim: the state and the parameters as flat",
          " * double arrays in the plan's order */",
          f"double adaptctl_pil_step(double *x, const double *pv, double t, double y)", "{",
          f"    {P}_state s;", f"    {P}_params p;", "    double u;"]
    for k, i in enumerate(part.states):
        sh.append(f"    {places.x[i].replace('s->', 's.')} = ({R})x[{k}];")
    for k, i in enumerate(part.params):
        sh.append(f"    p.{pnames[i]} = ({R})pv[{k}];")
    sh.append(f"    u = {P}_step(&s, &p, t, y);")
    for k, i in enumerate(part.states):
        sh.append(f"    x[{k}] = (double){places.x[i].replace('s->', 's.')};")
    sh += ["    return u;", "}", "",
           "void adaptctl_pil_init(double *x, double *pv)", "{", f"    {P}_state s;",
           f"    {P}_init(&s, &{P}_default_params);"]
    for k, i in enumerate(part.states):
        sh.append(f"    x[{k}] = (double){places.x[i].replace('s->', 's.')};")
    for k, i in enumerate(part.params):
        sh.append(f"    pv[{k}] = (double){P}_default_params.{pnames[i]};")
    sh += ["}", ""]
    return CSource("\n".join(H), "\n".join(body), "\n".join(sh), fields, pnames, part, real)


def _signal_name(plan, i: int) -> str:
    best = None
    for name, sl in plan.slots.items():
        if sl.buffer == "sig" and sl.start <= i < (sl.stop if not sl.scalar else sl.start + 1):
            if best is None or (sl.stop - sl.start) > (best[1].stop - best[1].start):
                best = (name, sl)
    if best is None:
        return "?"
    name, sl = best
    return name if sl.scalar else f"{name}[{i - sl.start}]"
