"""A kernel to C by partial evaluation of its Python source, for one call of the plan.

Every kernel of the engine is a module-level ``@njit`` function in a small subset of
Python (:mod:`adaptctl.sim.contract`): loops over ``range`` with sizes from the arrays,
``if`` on floats, float arithmetic, ``math.*``, calls to other kernels. For one call of a
loop's plan, every array's size is known, so this translator runs the kernel's syntax tree
with the integers *concrete* (loop counters, sizes, indices: evaluated here, in Python) and
the floats *symbolic* (C expressions): loops unroll, every index becomes a constant, and
each array entry becomes the place the plan gives it (a struct field, a local). What is
left is straight-line C in the kernel's own operation order, so the C result matches
numba's to the last bits where the two evaluate the same IEEE operations (a test compares
them in the loop). Branches on floats stay C ``if`` statements; a ``return`` inside one
becomes ``break`` out of a ``do { } while (0)`` block.

Hand-written because no library does this: numba compiles to LLVM IR, not C, and its IR is
specialised to numba's runtime; SymPy's C printer needs expressions, and most kernels are
loops and branches. The subset is checked as it is read: anything outside it (a
``while`` loop, an integer that depends on a float, a string) is refused with an
:class:`~adaptctl.errors.AdaptctlError` naming the kernel and the line, which the command
line turns into exit status 2.

Powers with an integer exponent are written as numba computes them (repeated squaring:
``x**2`` is ``x*x``); other powers call ``pow``. Floats that are concrete (``0.5 * math.pi *
k`` with ``k`` a loop counter) are folded here in IEEE double, as LLVM folds them.
"""

from __future__ import annotations

import ast
import inspect
import math
import re
import textwrap
from dataclasses import dataclass

from adaptctl.errors import AdaptctlError

#: math functions of one or two float arguments with a C99 <math.h> equivalent
_MATH = {"sin": "sin", "cos": "cos", "tan": "tan", "asin": "asin", "acos": "acos",
         "atan": "atan", "atan2": "atan2", "sinh": "sinh", "cosh": "cosh", "tanh": "tanh",
         "exp": "exp", "log": "log", "log10": "log10", "sqrt": "sqrt", "fabs": "fabs",
         "floor": "floor", "ceil": "ceil", "pow": "pow", "copysign": "copysign",
         "hypot": "hypot", "expm1": "expm1", "log1p": "log1p", "fmod": "fmod"}
_MATH_CONST = {"pi": math.pi, "e": math.e, "inf": math.inf, "tau": math.tau}


class KernelTranslationError(AdaptctlError):
    """A kernel uses something the C printer cannot translate."""


@dataclass(frozen=True)
class Real:
    """A float-valued C expression."""

    text: str


@dataclass(frozen=True)
class CInt:
    """An int-valued C expression known only at run time (``int(s)`` of a float: a spline's
    active cell). It indexes an array only where the array's entries are one C array."""

    text: str


@dataclass(frozen=True)
class Bool:
    """A C condition."""

    text: str


@dataclass(frozen=True)
class Arr:
    """An array argument: its entries as C places (or literals, not writable)."""

    elems: tuple[str, ...]
    writable: bool = True


@dataclass(frozen=True)
class _MathFn:
    name: str


class _Return(Exception):
    """A ``return`` at the function's top level: the value, translation of it ends."""

    def __init__(self, value):
        self.value = value


class Emitter:
    """The C lines being written, unique local names and the real type's spelling."""

    def __init__(self, real: str = "double", ctype: str | None = None):
        if real not in ("double", "float"):
            raise AdaptctlError(f"real type must be double or float, got {real!r}")
        self.real = real
        self.ctype = ctype or real  # how locals are declared (the generated typedef)
        #: places whose value is known at generation time (the design's parameters): an
        #: ``int(p[i])`` of one (a structural integer: a relative degree, a spline order)
        #: is evaluated here; the places so used are recorded in ``structural``
        self.known: dict[str, float] = {}
        self.structural: set[str] = set()
        self.lines: list[str] = []
        self.depth = 1
        self._n = 0

    def emit(self, line: str) -> None:
        self.lines.append("    " * self.depth + line)

    def fresh(self, hint: str) -> str:
        self._n += 1
        base = "".join(ch if ch.isalnum() else "_" for ch in hint).strip("_") or "v"
        return f"{base}_{self._n}"

    def lit(self, v) -> str:
        """A number as a C literal of the real type."""
        v = float(v)
        if math.isnan(v):
            raise KernelTranslationError("a NaN constant has no C literal here")
        if math.isinf(v):
            return "INFINITY" if v > 0 else "(-INFINITY)"
        text = repr(v)
        if "e" not in text and "." not in text:
            text += ".0"
        if self.real == "float":
            text += "f"
        return f"({text})" if text.startswith("-") else text

    def fn(self, name: str) -> str:
        c = _MATH[name]
        return c + "f" if self.real == "float" else c


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class _Function:
    """One inlined invocation of a kernel: its environment and its C block."""

    def __init__(self, em: Emitter, fn, args: list, where: str):
        self.em = em
        py = getattr(fn, "py_func", fn)
        self.py = py
        self.name = f"{py.__module__}.{py.__name__}"
        self.where = where
        try:
            src = textwrap.dedent(inspect.getsource(py))
        except (OSError, TypeError) as exc:
            raise KernelTranslationError(f"{where}: the source of kernel {self.name} is not "
                                         f"available ({exc})") from None
        tree = ast.parse(src)
        fdef = tree.body[0]
        if not isinstance(fdef, ast.FunctionDef):
            raise KernelTranslationError(f"{where}: kernel {self.name} is not a function")
        self.fdef = fdef
        self.line0 = py.__code__.co_firstlineno - 1
        params = [a.arg for a in fdef.args.args]
        if len(params) != len(args) or fdef.args.vararg or fdef.args.kwonlyargs:
            raise KernelTranslationError(f"{where}: kernel {self.name} takes {len(params)} "
                                         f"arguments, the call gives {len(args)}")
        self.globals = py.__globals__
        self.env: dict[str, object] = {}
        self.cvars: set[str] = set()  # names bound to a C local of the real type
        self.decl: list[str] = []
        self.idecl: list[str] = []  # locals of type int (CInt values)
        self.ivars: set[str] = set()
        self.symbolic = 0  # depth of run-time branches around the statement
        self.params = list(zip(params, args))
        nested = any(isinstance(n, ast.Return) for stmt in fdef.body
                     for n in ast.walk(stmt) if not isinstance(stmt, ast.Return))
        self.wrap = nested
        self.ret = None

    # -- errors and locals --------------------------------------------------------------
    def fail(self, node, what: str):
        line = getattr(node, "lineno", 1) + self.line0
        raise KernelTranslationError(
            f"{self.where}: kernel {self.name} (line {line}): {what}",
            hint="the C printer translates the kernel subset of adaptctl.sim.contract: "
            "for-loops over range with integer bounds, if on floats, float arithmetic, "
            "math.*, calls to other kernels; write the kernel in it, or give the component "
            "a C form")

    def _new_local(self, hint: str, init: str | None) -> str:
        name = self.em.fresh(hint)
        self.decl.append(name)
        if init is not None:
            self.em.emit(f"{name} = {init};")
        return name

    # -- running ------------------------------------------------------------------------
    def run(self):
        em = self.em
        start = len(em.lines)
        em.emit("{  /* " + self.name + " */")
        em.depth += 1
        mark = len(em.lines)
        places = {el for _, v in self.params if isinstance(v, Arr) and v.writable
                  for el in v.elems}
        for name, val in self.params:
            if isinstance(val, Real) and any(pl in val.text for pl in places):
                # a scalar argument is passed by value: a copy where the kernel could write
                # a place it reads through an array argument (unused copies are dropped)
                self.env[name] = Real(self._new_local(name, val.text))
            elif isinstance(val, Bool):
                self.env[name] = Real(self._new_local(name, self.real_text(val, self.fdef)))
            else:
                self.env[name] = val
        result = None
        if self.wrap:
            returns_value = any(isinstance(n, ast.Return) and n.value is not None
                                for n in ast.walk(self.fdef))
            if returns_value:
                self.ret = self.em.fresh("ret")
                self.decl.append(self.ret)
            em.emit("do {")
            em.depth += 1
        try:
            self.block(self.fdef.body)
        except _Return as r:
            if self.wrap:
                self._store_return(r.value, self.fdef)
            else:
                result = r.value
        if self.wrap:
            em.depth -= 1
            em.emit("} while (0);")
            if self.ret is not None:
                result = Real(self.ret)
        if isinstance(result, (Real, Bool)):
            # the value may read locals of this block: copy it out through an outer local
            result = Real(self.real_text(result, self.fdef))
            out = em.fresh("val")
            em.lines.insert(start, "    " * (em.depth - 1) + f"{em.ctype} {out};")
            mark += 1
            em.emit(f"{out} = {result.text};")
            result = Real(out)
        self._drop_dead(mark)
        # the block's locals, declared at its top
        if self.decl:
            em.lines.insert(mark, "    " * em.depth + f"{em.ctype} " + ", ".join(self.decl)
                            + ";")
        if self.idecl:
            em.lines.insert(mark, "    " * em.depth + "int " + ", ".join(self.idecl) + ";")
        em.depth -= 1
        em.emit("}")
        return result

    def _drop_dead(self, mark: int) -> None:
        # locals written and never read (a symbolic kernel's unused inputs, a loop's last
        # update): their assignments have no side effect, so they go, until none is left
        lines = self.em.lines
        changed = True
        while changed:
            changed = False
            text = "\n".join(lines[mark:])
            for name in list(self.decl) + list(self.idecl):
                uses = len(re.findall(rf"\b{name}\b", text))
                writes = [k for k in range(mark, len(lines))
                          if re.match(rf"\s*{name} = ", lines[k])]
                if uses == len(writes):
                    for k in reversed(writes):
                        del lines[k]
                    (self.decl if name in self.decl else self.idecl).remove(name)
                    changed = True
                    break

    def _store_return(self, value, node):
        if value is not None:
            if self.ret is None:
                self.fail(node, "a return with a value in a function that also returns none")
            self.em.emit(f"{self.ret} = {self.real_text(value, node)};")
        self.em.emit("break;")

    def block(self, stmts):
        for st in stmts:
            self.stmt(st)

    def stmt(self, st):
        em = self.em
        if isinstance(st, ast.Expr):
            if isinstance(st.value, ast.Constant) and isinstance(st.value.value, str):
                return  # a docstring
            self.expr(st.value)
            return
        if isinstance(st, ast.Pass):
            return
        if isinstance(st, ast.Assign):
            if len(st.targets) != 1:
                self.fail(st, "chained assignment")
            value = self.expr(st.value)
            self.assign(st.targets[0], value, st)
            return
        if isinstance(st, ast.AugAssign):
            cur = self.expr(_load(st.target))
            value = self.binop(st.op, cur, self.expr(st.value), st)
            self.assign(st.target, value, st)
            return
        if isinstance(st, ast.For):
            if st.orelse:
                self.fail(st, "for ... else")
            if not isinstance(st.target, ast.Name):
                self.fail(st, "a for-loop target that is not a name")
            it = st.iter
            if not (isinstance(it, ast.Call) and isinstance(it.func, ast.Name)
                    and it.func.id == "range"):
                self.fail(st, "a for-loop over anything but range(...)")
            bounds = [self.expr(a) for a in it.args]
            if not all(isinstance(b, int) and not isinstance(b, bool) for b in bounds):
                self.fail(st, "a range(...) whose bounds are not known integers")
            for i in range(*bounds):
                self.env[st.target.id] = i
                self.block(st.body)
            return
        if isinstance(st, ast.If):
            test = self.expr(st.test)
            if isinstance(test, Real):  # a float's truth: != 0
                test = Bool(f"({test.text} != {em.lit(0.0)})")
            if isinstance(test, Bool):
                self.symbolic_if(test, st)
            elif self.truth(test, st):
                self.block(st.body)
            else:
                self.block(st.orelse)
            return
        if isinstance(st, ast.Return):
            value = self.expr(st.value) if st.value is not None else None
            if self.symbolic:  # in a run-time branch: store, break out of the do-block
                self._store_return(value, st)
                raise _SkipRest()
            raise _Return(value)
        if isinstance(st, ast.Raise):
            self.fail(st, "a raise that the given sizes reach")
        self.fail(st, f"a {type(st).__name__} statement")

    def symbolic_if(self, test: Bool, st: ast.If):
        em = self.em
        # names a branch assigns that now hold a known number: into C locals first, so that
        # the branch not taken keeps the value
        assigned = {n.id for n in ast.walk(st) if isinstance(n, ast.Name)
                    and isinstance(n.ctx, ast.Store)}
        for name in sorted(assigned):
            v = self.env.get(name)
            if isinstance(v, bool) or (isinstance(v, int) and name in self.env):
                continue  # checked below: an integer must not change
            if _is_num(v):
                self.env[name] = Real(self._new_local(name, em.lit(v)))
                self.cvars.add(name)
            elif isinstance(v, (Real, Bool)) and name not in self.cvars:
                # a scalar argument (or a value bound without a local): the branch not
                # taken must still see it
                self.env[name] = Real(self._new_local(name, self.real_text(v, st)))
                self.cvars.add(name)
        before = {k: v for k, v in self.env.items() if isinstance(v, (int, bool))}
        em.emit(f"if ({test.text}) {{")
        for k, branch in enumerate((st.body, st.orelse)):
            if k and not branch:
                break
            if k:
                em.emit("} else {")
            em.depth += 1
            self.symbolic += 1
            try:
                self.block(branch)
            except _SkipRest:
                pass
            finally:
                self.symbolic -= 1
            em.depth -= 1
            self._check_ints(before, st)
        em.emit("}")

    def _check_ints(self, before, st):
        for k, v in before.items():
            if self.env.get(k) is not v and self.env.get(k) != v:
                self.fail(st, f"the integer {k!r} changes under a run-time condition")

    def assign(self, target, value, node):
        em = self.em
        if isinstance(target, ast.Tuple):
            if not isinstance(value, tuple) or len(value) != len(target.elts):
                self.fail(node, "a tuple assignment that does not match")
            # the right side is evaluated whole before any target is written (a, b = b, a)
            snap = [Real(self._new_local("tup", v.text)) if isinstance(v, Real) else v
                    for v in value]
            for t, v in zip(target.elts, snap):
                self.assign(t, v, node)
            return
        if isinstance(target, ast.Name):
            name = target.id
            if name in self.ivars:
                if not (isinstance(value, CInt) or isinstance(value, int)):
                    self.fail(node, f"{name!r} is a run-time integer and then a float")
                em.emit(f"{self.env[name].text} = {self.int_text(value)};")
                return
            if isinstance(value, CInt):
                if name in self.cvars:
                    self.fail(node, f"{name!r} is a float and then a run-time integer")
                local = self.em.fresh(name)
                self.idecl.append(local)
                em.emit(f"{local} = {value.text};")
                self.env[name] = CInt(local)
                self.ivars.add(name)
                return
            if name in self.cvars:
                if isinstance(value, (Arr, tuple)):
                    self.fail(node, f"{name!r} is a float and then an array")
                em.emit(f"{self.env[name].text} = {self.real_text(value, node)};")
                return
            if isinstance(value, Real) or isinstance(value, Bool):
                if isinstance(value, Bool):
                    value = Real(f"(({value.text}) ? {em.lit(1.0)} : {em.lit(0.0)})")
                self.env[name] = Real(self._new_local(name, value.text))
                self.cvars.add(name)
                return
            if self.symbolic and _is_num(value) and self.env.get(name) != value:
                # a number set under a run-time condition: a float local
                self.env[name] = Real(self._new_local(name, em.lit(value)))
                self.cvars.add(name)
                return
            self.env[name] = value
            return
        if isinstance(target, ast.Subscript):
            arr = self.expr(target.value)
            idx = self.expr(target.slice)
            if not isinstance(arr, Arr):
                self.fail(node, "an item assignment to something that is not an array")
            if isinstance(idx, CInt):
                if not arr.writable:
                    self.fail(node, "a write into a read-only argument")
                em.emit(f"{self.dynamic(arr, idx, node)} = {self.real_text(value, node)};")
                return
            if not isinstance(idx, int) or isinstance(idx, bool):
                self.fail(node, "an array index that is not a known integer")
            if not -len(arr.elems) <= idx < len(arr.elems):
                self.fail(node, f"index {idx} out of range for an array of {len(arr.elems)}")
            if not arr.writable:
                self.fail(node, "a write into a read-only argument")
            em.emit(f"{arr.elems[idx]} = {self.real_text(value, node)};")
            return
        self.fail(node, f"an assignment to a {type(target).__name__}")

    # -- expressions --------------------------------------------------------------------
    def int_text(self, v) -> str:
        return v.text if isinstance(v, CInt) else str(int(v))

    def dynamic(self, arr: Arr, idx: CInt, node) -> str:
        """``arr[idx]`` for a run-time index: the entries must be one C array, in order."""
        first = re.fullmatch(r"(.+)\[(\d+)\]", arr.elems[0]) if arr.elems else None
        if first is None:
            self.fail(node, "a run-time index into an array whose entries are not one C array")
        base, start = first.group(1), int(first.group(2))
        if any(el != f"{base}[{start + k}]" for k, el in enumerate(arr.elems)):
            self.fail(node, "a run-time index into an array whose entries are not one C array")
        return f"{base}[{start} + ({idx.text})]" if start else f"{base}[{idx.text}]"

    def real_text(self, v, node) -> str:
        if isinstance(v, CInt):
            return f"(({self.em.ctype})({v.text}))"
        if isinstance(v, Real):
            return v.text
        if isinstance(v, Bool):
            return f"(({v.text}) ? {self.em.lit(1.0)} : {self.em.lit(0.0)})"
        if _is_num(v) or isinstance(v, bool):
            return self.em.lit(float(v))
        self.fail(node, f"a {type(v).__name__} where a float is expected")

    def truth(self, v, node) -> bool:
        if isinstance(v, (bool, int, float)):
            return bool(v)
        self.fail(node, "a condition that is not known here")

    def expr(self, e):
        em = self.em
        if isinstance(e, ast.Constant):
            if isinstance(e.value, (bool, int, float)):
                return e.value
            if e.value is None:
                return None
            self.fail(e, f"the constant {e.value!r}")
        if isinstance(e, ast.Name):
            if e.id in self.env:
                return self.env[e.id]
            if e.id in ("True", "False"):
                return e.id == "True"
            g = self.globals.get(e.id, _MISSING)
            if g is _MISSING:
                import builtins

                g = getattr(builtins, e.id, _MISSING)
            if g is _MISSING:
                self.fail(e, f"the unknown name {e.id!r}")
            if g is math or getattr(g, "__name__", None) == "numpy":
                return g
            if _is_num(g):
                return g
            return g
        if isinstance(e, ast.Attribute):
            base = self.expr(e.value)
            if getattr(base, "__name__", None) == "numpy" and not isinstance(base, Arr):
                fname = {"abs": "fabs", "absolute": "fabs"}.get(e.attr, e.attr)
                if fname in _MATH:
                    return _MathFn(fname)
                if e.attr in _MATH_CONST:
                    return _MATH_CONST[e.attr]
                self.fail(e, f"np.{e.attr}")
            if base is math:
                if e.attr in _MATH_CONST:
                    return _MATH_CONST[e.attr]
                if e.attr in _MATH:
                    return _MathFn(e.attr)
                self.fail(e, f"math.{e.attr}")
            if isinstance(base, Arr):
                if e.attr == "size":
                    return len(base.elems)
                if e.attr == "shape":
                    return (len(base.elems),)
                if e.attr == "ndim":
                    return 1
            self.fail(e, f"the attribute .{e.attr}")
        if isinstance(e, ast.Subscript):
            base = self.expr(e.value)
            if isinstance(e.slice, ast.Slice):
                if not isinstance(base, Arr):
                    self.fail(e, "a slice of something that is not an array")
                parts = [self.expr(x) if x is not None else None
                         for x in (e.slice.lower, e.slice.upper, e.slice.step)]
                if not all(p is None or (isinstance(p, int) and not isinstance(p, bool))
                           for p in parts):
                    self.fail(e, "a slice whose bounds are not known integers")
                return Arr(base.elems[slice(*parts)], base.writable)
            idx = self.expr(e.slice)
            if isinstance(base, tuple):
                return base[idx]
            if not isinstance(base, Arr):
                self.fail(e, "an index into something that is not an array")
            if isinstance(idx, CInt):
                return Real(self.dynamic(base, idx, e))
            if not isinstance(idx, int) or isinstance(idx, bool):
                self.fail(e, "an array index that is not a known integer")
            if not -len(base.elems) <= idx < len(base.elems):
                self.fail(e, f"index {idx} out of range for an array of {len(base.elems)}")
            return Real(base.elems[idx])
        if isinstance(e, ast.Tuple):
            return tuple(self.expr(x) for x in e.elts)
        if isinstance(e, ast.UnaryOp):
            v = self.expr(e.operand)
            if isinstance(e.op, ast.USub):
                return -v if _is_num(v) else Real(f"(-{self.real_text(v, e)})")
            if isinstance(e.op, ast.UAdd):
                return v
            if isinstance(e.op, ast.Not):
                if isinstance(v, Bool):
                    return Bool(f"(!{v.text})")
                return not self.truth(v, e)
            self.fail(e, "a unary operator")
        if isinstance(e, ast.BinOp):
            return self.binop(e.op, self.expr(e.left), self.expr(e.right), e)
        if isinstance(e, ast.BoolOp):
            is_and = isinstance(e.op, ast.And)
            parts = []
            for x in e.values:
                v = self.expr(x)
                if isinstance(v, Bool):
                    parts.append(v.text)
                    continue
                t = self.truth(v, x)
                if is_and and not t:
                    return False if not parts else Bool("0")
                if not is_and and t:
                    return True if not parts else Bool("1")
            if not parts:
                return is_and
            return Bool("(" + (" && " if is_and else " || ").join(parts) + ")")
        if isinstance(e, ast.Compare):
            left = self.expr(e.left)
            out = []
            for op, right_node in zip(e.ops, e.comparators):
                right = self.expr(right_node)
                out.append(self.compare(op, left, right, e))
                left = right
            if all(isinstance(v, bool) for v in out):
                return all(out)
            texts = [v.text if isinstance(v, Bool) else ("1" if v else "0") for v in out]
            return Bool(texts[0] if len(texts) == 1 else "(" + " && ".join(texts) + ")")
        if isinstance(e, ast.IfExp):
            test = self.expr(e.test)
            if isinstance(test, Real):
                test = Bool(f"({test.text} != {em.lit(0.0)})")
            if isinstance(test, Bool):
                a, b = self.expr(e.body), self.expr(e.orelse)
                return Real(f"(({test.text}) ? {self.real_text(a, e)} : "
                            f"{self.real_text(b, e)})")
            return self.expr(e.body if self.truth(test, e) else e.orelse)
        if isinstance(e, ast.Call):
            return self.call(e)
        self.fail(e, f"a {type(e).__name__} expression")

    def compare(self, op, a, b, node):
        ops = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==",
               ast.NotEq: "!="}
        sym = ops.get(type(op))
        if sym is None:
            self.fail(node, "a comparison other than < <= > >= == !=")
        if _is_num(a) and _is_num(b):
            return {"<": a < b, "<=": a <= b, ">": a > b, ">=": a >= b, "==": a == b,
                    "!=": a != b}[sym]
        return Bool(f"({self.real_text(a, node)} {sym} {self.real_text(b, node)})")

    def binop(self, op, a, b, node):
        ints = (isinstance(a, (CInt, int)) and not isinstance(a, bool)
                and isinstance(b, (CInt, int)) and not isinstance(b, bool))
        if ints and (isinstance(a, CInt) or isinstance(b, CInt)):
            sym = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*"}.get(type(op))
            if sym is None:  # // and % differ for negatives between C and Python
                if isinstance(op, ast.Div):
                    return Real(f"({self.real_text(a, node)} / {self.real_text(b, node)})")
                self.fail(node, f"the operator {type(op).__name__} on a run-time integer")
            return CInt(f"({self.int_text(a)} {sym} {self.int_text(b)})")
        if _is_num(a) and _is_num(b):
            try:
                return _fold(op, a, b)
            except (ZeroDivisionError, OverflowError, TypeError):
                self.fail(node, "a constant expression that fails")
        if isinstance(op, ast.Pow):
            return self.power(a, b, node)
        sym = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}.get(type(op))
        if sym is None:
            self.fail(node, f"the operator {type(op).__name__} on floats")
        return Real(f"({self.real_text(a, node)} {sym} {self.real_text(b, node)})")

    def power(self, a, b, node):
        em = self.em
        if isinstance(b, int) and not isinstance(b, bool) and 0 <= b <= 64:
            # numba's float ** int: repeated squaring (its int_power)
            if b == 0:
                return 1.0
            base = self.real_text(a, node)
            if not _simple(base):
                base = self._new_local("base", base)
            result, sq, n = None, base, b
            while n:
                if n & 1:
                    result = sq if result is None else f"({result} * {sq})"
                n >>= 1
                if n:
                    sq = f"({sq} * {sq})"
            return Real(result)
        return Real(f"{em.fn('pow')}({self.real_text(a, node)}, {self.real_text(b, node)})")

    def call(self, e: ast.Call):
        em = self.em
        if e.keywords:
            self.fail(e, "keyword arguments")
        fn = self.expr(e.func)
        args = [self.expr(a) for a in e.args]
        if isinstance(fn, _MathFn):
            if all(_is_num(a) for a in args):
                return float(getattr(math, fn.name)(*args))
            return Real(f"{em.fn(fn.name)}(" + ", ".join(self.real_text(a, e) for a in args)
                        + ")")
        if fn is float:
            return float(args[0]) if _is_num(args[0]) else Real(self.real_text(args[0], e))
        if fn is int:
            if _is_num(args[0]):
                return int(args[0])
            if isinstance(args[0], Real) and args[0].text in em.known:
                em.structural.add(args[0].text)
                return int(em.known[args[0].text])
            if isinstance(args[0], CInt):
                return args[0]
            if isinstance(args[0], Real):  # C's cast truncates toward zero, as int() does
                return CInt(f"((int)({args[0].text}))")
            self.fail(e, "int(...) of something that is not a number")
        if fn is abs:
            if _is_num(args[0]):
                return abs(args[0])
            return Real(f"{em.fn('fabs')}({self.real_text(args[0], e)})")
        if fn in (min, max):
            if all(_is_num(a) for a in args):
                return fn(*args)
            if len(args) != 2:
                self.fail(e, "min/max of other than two floats")
            c = {min: "<", max: ">"}[fn]
            x, y = (self.real_text(a, e) for a in args)
            return Real(f"(({x} {c} {y}) ? {x} : {y})")
        if fn is len:
            if isinstance(args[0], Arr):
                return len(args[0].elems)
            self.fail(e, "len of something that is not an array")
        if hasattr(fn, "py_func"):  # another kernel: inlined
            return _Function(em, fn, args, self.where).run()
        self.fail(e, f"a call of {getattr(fn, '__name__', fn)!r}")


class _SkipRest(Exception):
    """The rest of a run-time branch after its ``return`` (a ``break`` was written)."""


_MISSING = object()


def _simple(text: str) -> bool:
    return all(ch.isalnum() or ch in "_.[]->" for ch in text)


def _load(target):
    """The expression that reads an augmented assignment's target."""
    if isinstance(target, ast.Name):
        return ast.Name(id=target.id, ctx=ast.Load())
    if isinstance(target, ast.Subscript):
        return ast.Subscript(value=target.value, slice=target.slice, ctx=ast.Load())
    return target


def _fold(op, a, b):
    if isinstance(op, ast.Add):
        return a + b
    if isinstance(op, ast.Sub):
        return a - b
    if isinstance(op, ast.Mult):
        return a * b
    if isinstance(op, ast.Div):
        return a / b
    if isinstance(op, ast.FloorDiv):
        return a // b
    if isinstance(op, ast.Mod):
        return a % b
    if isinstance(op, ast.Pow):
        return a ** b
    if isinstance(a, int) and isinstance(b, int):  # integer bit operations
        if isinstance(op, ast.LShift):
            return a << b
        if isinstance(op, ast.RShift):
            return a >> b
        if isinstance(op, ast.BitAnd):
            return a & b
        if isinstance(op, ast.BitOr):
            return a | b
    raise TypeError


def translate_call(em: Emitter, kernel, args: list, where: str, ret: str | None = None):
    """Write one kernel call into ``em``.

    Parameters
    ----------
    em : Emitter
    kernel : numba dispatcher
    args : list
        Per argument: a :class:`Real` (a scalar place or expression), an :class:`Arr` (an
        array's entries), or a Python number (a literal argument).
    where : str
        What the call is, for messages (``"component 'observer'"``).
    ret : str, optional
        The place the kernel's returned float goes.
    """
    value = _Function(em, kernel, args, where).run()
    if ret is not None:
        if value is None:
            raise KernelTranslationError(f"{where}: kernel returns nothing, the plan stores "
                                         "its value")
        em.emit(f"{ret} = {_as_text(em, value)};")


def _as_text(em: Emitter, v) -> str:
    if isinstance(v, Real):
        return v.text
    if isinstance(v, Bool):
        return f"(({v.text}) ? {em.lit(1.0)} : {em.lit(0.0)})"
    if _is_num(v) or isinstance(v, bool):
        return em.lit(float(v))
    raise KernelTranslationError(f"a kernel returned a {type(v).__name__}, not a float")
