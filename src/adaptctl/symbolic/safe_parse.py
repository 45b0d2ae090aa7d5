"""Expressions from files and the command line, parsed without evaluating any code.

SymPy's ``parse_expr`` and ``sympify`` run Python's ``eval`` on the text, so a scenario
file with ``f0 = "0*__import__('os').system('...')"`` used to run a command. This module
reads the text with :func:`ast.parse` (``mode="eval"``; the tree is only inspected, never
compiled or run), checks every node against a whitelist and builds the SymPy expression
itself. A SymPy expression handed over from Python is checked against the same whitelist
(:func:`check_expression`).

Grammar (everything else is refused with a :class:`~adaptctl.errors.ParameterError` whose
message says ``not allowed: ...``, what and at which column)::

    expr    := number | name | call | "(" expr ")"
             | ("+" | "-") expr
             | expr ("+" | "-" | "*" | "/" | "**") expr
    call    := function "(" expr ["," expr] ")"        positional arguments only
    number  := integer or decimal literal, e.g. 2, 0.5, 1e-3 (finite; integers at most 10**15)
    name    := a declared symbol, or the constant pi or E

Functions (:data:`FUNCTIONS`): ``sin cos tan asin acos atan atan2(y, x) sinh cosh tanh exp
log log(x, base) sqrt Abs abs sign``. A declared symbol shadows a constant of the same name
(a plant parameter may be called ``E``). ``^`` is refused with the hint to write ``**``:
Python and SymPy read ``^`` as exclusive or, not as a power.

Limits, so that no text can make the parser, SymPy or the kernel printer run for long or
overflow the stack (each one has its own message):

- :data:`MAX_LENGTH` characters of text;
- :data:`MAX_NODES` syntax-tree nodes (numbers, names, operators, calls);
- :data:`MAX_DEPTH` levels of nesting in the text (a chain ``a + b - c + ...`` or
  ``a * b / c ...`` counts as one level), and :data:`MAX_TREE_NODES` nodes and
  :data:`MAX_TREE_DEPTH` levels in the SymPy expression (SymPy's own algorithms recurse
  on nested functions and fail near 150 levels);
- a numeric exponent of magnitude at most :data:`MAX_EXPONENT`; a power tower
  ``a**b**c`` is refused outright (``9**9**9`` has 370 million digits);
- integers (written, or folded from constants such as ``10**20``) of magnitude at most
  :data:`MAX_INTEGER`: the kernels are printed for numba, whose integers have 64 bits;
  write larger constants as decimals (``1e20``);
- no value that is not a finite real number: ``1/0``, ``log(0)``, ``sqrt(-1)``, ``1e999``;
- at most :data:`MAX_EXPANDED_TERMS` terms once products and integer powers of sums are
  multiplied out (:func:`expanded_terms_bound`). The plant's output derivatives are
  expanded, and ``(q + dq + u + a0 + b0 + c0)**100``, 28 characters, would expand to
  96 million terms: SymPy would run for days.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Mapping

import sympy as sp

from adaptctl.errors import ParameterError

MAX_LENGTH = 10_000
MAX_NODES = 1_000
MAX_DEPTH = 30
MAX_TREE_NODES = 5_000
MAX_TREE_DEPTH = 60
MAX_EXPONENT = 100
MAX_INTEGER = 10**15
MAX_EXPANDED_TERMS = 2_000

#: name -> (SymPy function, allowed numbers of arguments)
FUNCTIONS: dict[str, tuple[object, tuple[int, ...]]] = {
    "sin": (sp.sin, (1,)), "cos": (sp.cos, (1,)), "tan": (sp.tan, (1,)),
    "asin": (sp.asin, (1,)), "acos": (sp.acos, (1,)), "atan": (sp.atan, (1,)),
    "atan2": (sp.atan2, (2,)),
    "sinh": (sp.sinh, (1,)), "cosh": (sp.cosh, (1,)), "tanh": (sp.tanh, (1,)),
    "exp": (sp.exp, (1,)), "log": (sp.log, (1, 2)), "sqrt": (sp.sqrt, (1,)),
    "Abs": (sp.Abs, (1,)), "abs": (sp.Abs, (1,)), "sign": (sp.sign, (1,)),
}

#: constants usable by name unless a declared symbol has the same name
CONSTANTS: dict[str, sp.Expr] = {"pi": sp.pi, "E": sp.E}

# the SymPy classes an accepted expression may contain (sqrt is a Pow, E**x an exp)
_FUNCTION_CLASSES = (sp.sin, sp.cos, sp.tan, sp.asin, sp.acos, sp.atan, sp.atan2, sp.sinh,
                     sp.cosh, sp.tanh, sp.exp, sp.log, sp.Abs, sp.sign)

_HINT = ("expressions use numbers, the declared names, + - * / ** and the functions "
         + ", ".join(FUNCTIONS) + "; see docs/general-design.md, 'Expressions'")

# operators refused with a specific hint
_OPERATOR_HINTS = {
    ast.BitXor: "'^' is not a power here (Python reads it as exclusive or): write ** instead",
    ast.FloorDiv: "'//' (floor division) is not supported: write /",
    ast.Mod: "'%' (remainder) is not supported",
    ast.MatMult: "'@' (matrix product) is not supported: write *",
}

_NODE_WORDS = {
    ast.List: "a list", ast.Tuple: "a tuple", ast.Set: "a set", ast.Dict: "a dict",
    ast.ListComp: "a comprehension", ast.SetComp: "a comprehension",
    ast.DictComp: "a comprehension", ast.GeneratorExp: "a generator",
    ast.Lambda: "a lambda", ast.Attribute: "attribute access", ast.Subscript: "a subscript",
    ast.Compare: "a comparison", ast.BoolOp: "'and'/'or'", ast.IfExp: "'... if ... else ...'",
    ast.Starred: "a starred argument", ast.NamedExpr: "an assignment (:=)",
    ast.JoinedStr: "a string", ast.FormattedValue: "a string", ast.Await: "await",
    ast.Yield: "yield", ast.YieldFrom: "yield", ast.Slice: "a slice",
}


def _spelled(c: str) -> str:
    return f"{c!r} (U+{ord(c):04X})"


def identifier_problem(name) -> str | None:
    """Why ``name`` cannot name a symbol, state or parameter, or None.

    Names are ASCII identifiers. Python reads identifiers after NFKC normalisation
    (``ast.parse("ｑ")`` is the name ``q``), so a name in another spelling either did not
    match its own declaration (SymPy's lambdify raised a SyntaxError) or silently meant
    another name (a fullwidth ``ｑ`` in an expression was the state ``q``). The message
    names both spellings.
    """
    import unicodedata

    if not isinstance(name, str):
        return f"{name!r} is not a string"
    if name.isascii():
        return None if name.isidentifier() else (
            f"{name!r} is not a valid identifier (letters, digits and _, not starting with "
            "a digit)")
    bad = next(c for c in name if not c.isascii())
    nf = unicodedata.normalize("NFKC", name)
    reads = (f"; Python reads it as {nf!r} (NFKC), another spelling of that name"
             if nf != name and nf.isascii() and nf.isidentifier() else "")
    return f"{name!r} is not an ASCII identifier (it contains {_spelled(bad)}){reads}"


def check_identifier(name, what: str) -> str:
    """``name`` if :func:`identifier_problem` finds nothing, else a :class:`ParameterError`."""
    why = identifier_problem(name)
    if why is not None:
        raise ParameterError(f"{what} name {why}",
                             hint="use ASCII letters, digits and underscores, e.g. theta_1")
    return name


def _short(text: str, limit: int = 60) -> str:
    return repr(text if len(text) <= limit else text[:limit] + "...")


def _refuse(what: str, detail: str, node: ast.AST | None = None, hint: str = _HINT):
    col = getattr(node, "col_offset", None)
    where = f" (column {col + 1})" if col is not None else ""
    raise ParameterError(f"{what}: not allowed: {detail}{where}", hint=hint)


def parse_expression(text: str, symbols: Mapping[str, sp.Symbol], what: str) -> sp.Expr:
    """Parse ``text`` into a SymPy expression in ``symbols`` without evaluating code.

    Parameters
    ----------
    text : str
        The expression, in the grammar of the module docstring.
    symbols : mapping name -> sympy.Symbol
        The declared names. Other names are kept as plain symbols here so that the
        caller can report all of them at once (:func:`adaptctl.symbolic.printer.to_expr`).
    what : str
        What the expression is (``"f0"``, ``"rhs of dq"``), for the messages.

    Returns
    -------
    sympy.Expr
        Checked by :func:`check_expression`.

    Raises
    ------
    ParameterError
        ``cannot parse`` for a syntax error, ``not allowed: ...`` for anything outside the
        grammar or the limits.
    """
    if not isinstance(text, str):
        raise ParameterError(f"{what}: expected an expression as text, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        _refuse(what, f"an expression of {len(text)} characters (at most {MAX_LENGTH})")
    src = text.strip()
    if not src:
        raise ParameterError(f"{what}: the expression is empty", hint="write e.g. \"0\"")
    if not src.isascii():  # identifiers are ASCII: see identifier_problem
        import unicodedata

        col, bad = next((i, c) for i, c in enumerate(src) if not c.isascii())
        nf = unicodedata.normalize("NFKC", bad)
        reads = f", which Python reads as {nf!r}" if nf != bad and nf.isascii() else ""
        _refuse(what, f"the non-ASCII character {_spelled(bad)}{reads} at column {col + 1}",
                hint="expressions are written in ASCII: names of ASCII letters, digits "
                "and _, and the operators + - * / **")
    try:
        tree = ast.parse(src, mode="eval")
    except SyntaxError as exc:
        col = f" at column {exc.offset}" if exc.offset else ""
        raise ParameterError(f"{what}: cannot parse {_short(src)}: {exc.msg}{col}",
                             hint=_HINT) from None
    except (RecursionError, MemoryError, ValueError):
        # CPython's parser gives up on very deep nesting (e.g. 5000 unary minus signs)
        _refuse(what, f"nesting deeper than {MAX_DEPTH} levels")
    _check_shape(tree.body, what)
    expr = _Builder(symbols, what).build(tree.body)
    return check_expression(expr, what)


def _check_shape(root: ast.expr, what: str) -> None:
    """Node count and nesting depth, iteratively (the tree may be deeper than the stack)."""
    count = 0
    stack = [(root, 1)]
    while stack:
        node, depth = stack.pop()
        count += 1
        if count > MAX_NODES:
            _refuse(what, f"more than {MAX_NODES} operations, names and numbers")
        if depth > MAX_DEPTH:
            _refuse(what, f"nesting deeper than {MAX_DEPTH} levels", node)
        if isinstance(node, ast.BinOp) and _family(node.op) is not None:
            # a + b - c is left-nested in the tree; the builder walks the chain in a loop,
            # so the whole chain counts as one level
            same = _family_of(node.left) == _family(node.op)
            stack.append((node.left, depth if same else depth + 1))
            stack.append((node.right, depth + 1))
            continue
        for child in ast.iter_child_nodes(node):
            if not isinstance(child, (ast.operator, ast.unaryop, ast.expr_context)):
                stack.append((child, depth + 1))


def _family(op: ast.operator):
    if isinstance(op, (ast.Add, ast.Sub)):
        return "sum"
    if isinstance(op, (ast.Mult, ast.Div)):
        return "product"
    return None


def _family_of(node: ast.AST):
    return _family(node.op) if isinstance(node, ast.BinOp) else None


class _Builder:
    """Builds the SymPy expression from a shape-checked tree (recursion depth <= MAX_DEPTH)."""

    def __init__(self, symbols: Mapping[str, sp.Symbol], what: str):
        self.symbols = symbols
        self.what = what

    def build(self, node: ast.AST) -> sp.Expr:
        what = self.what
        if isinstance(node, ast.Constant):
            return self._number(node)
        if isinstance(node, ast.Name):
            return self._name(node)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return self._checked(-self.build(node.operand), node)
            if isinstance(node.op, ast.UAdd):
                return self.build(node.operand)
            word = "'not'" if isinstance(node.op, ast.Not) else "'~'"
            _refuse(what, f"the operator {word}", node)
        if isinstance(node, ast.BinOp):
            fam = _family(node.op)
            if fam is not None:
                return self._chain(node, fam)
            if isinstance(node.op, ast.Pow):
                return self._power(node)
            hint = _OPERATOR_HINTS.get(type(node.op), _HINT)
            _refuse(what, f"the operator {_op_symbol(node.op)}", node, hint=hint)
        if isinstance(node, ast.Call):
            return self._call(node)
        _refuse(what, _NODE_WORDS.get(type(node), type(node).__name__), node)

    # -- leaves --------------------------------------------------------------------------
    def _number(self, node: ast.Constant) -> sp.Expr:
        v = node.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            word = {str: "a string", bytes: "a byte string", complex: "a complex number",
                    bool: "a boolean"}.get(type(v), repr(v))
            _refuse(self.what, word, node)
        if isinstance(v, int):
            if abs(v) > MAX_INTEGER:
                _refuse(self.what, f"the integer {v} (magnitude above {MAX_INTEGER:.0e})", node,
                        hint="write large constants as decimals, e.g. 1e20")
            return sp.Integer(v)
        if not math.isfinite(v):
            _refuse(self.what, "a number that is not finite (it overflows a float)", node)
        return sp.Float(v)

    def _name(self, node: ast.Name) -> sp.Expr:
        name = node.id
        if name in self.symbols:
            return self.symbols[name]
        if name in CONSTANTS:
            return CONSTANTS[name]
        if name in FUNCTIONS:
            _refuse(self.what, f"the function {name} without arguments", node,
                    hint=f"call it, e.g. {name}(y)")
        # an undeclared name: the caller lists every unknown name with the valid ones
        return sp.Symbol(name, real=True)

    # -- operators -----------------------------------------------------------------------
    def _chain(self, node: ast.BinOp, fam: str) -> sp.Expr:
        # a - b + c * ... is a left-nested chain; walk it in a loop, not by recursion
        items = []
        while isinstance(node, ast.BinOp) and _family(node.op) == fam:
            items.append((node.op, node.right, node))
            node = node.left
        first = self.build(node)
        parts = [first]
        for op, right, at in reversed(items):
            val = self.build(right)
            if isinstance(op, ast.Sub):
                val = -val
            elif isinstance(op, ast.Div):
                val = sp.Pow(val, -1)
            parts.append(val)
        out = sp.Add(*parts) if fam == "sum" else sp.Mul(*parts)
        return self._checked(out, items[0][2])

    def _power(self, node: ast.BinOp) -> sp.Expr:
        if isinstance(node.right, ast.BinOp) and isinstance(node.right.op, ast.Pow):
            _refuse(self.what, "a power tower a**b**c", node,
                    hint="compute the exponent, or write (a**b)**c")
        base = self.build(node.left)
        expo = self.build(node.right)
        _check_exponent(expo, self.what, node)
        return self._checked(sp.Pow(base, expo), node)

    def _call(self, node: ast.Call) -> sp.Expr:
        what = self.what
        if isinstance(node.func, ast.Attribute):
            _refuse(what, f"attribute access (.{node.func.attr})", node.func)
        if not isinstance(node.func, ast.Name):
            _refuse(what, "calling a computed function, e.g. f(a)(b)", node)
        name = node.func.id
        if name in self.symbols:
            _refuse(what, f"calling {name}, which is a declared symbol, not a function", node)
        if name not in FUNCTIONS:
            _refuse(what, f"calling {name!r} (not one of the allowed functions)", node)
        if node.keywords:
            _refuse(what, f"keyword arguments in {name}(...)", node,
                    hint=f"pass the arguments of {name} by position")
        if any(isinstance(a, ast.Starred) for a in node.args):
            _refuse(what, f"a starred argument in {name}(...)", node)
        fn, arities = FUNCTIONS[name]
        if len(node.args) not in arities:
            want = " or ".join(str(a) for a in arities)
            _refuse(what, f"{name} with {len(node.args)} argument(s) (it takes {want})", node)
        args = [self.build(a) for a in node.args]
        try:
            val = fn(*args)
        except (TypeError, ValueError, ArithmeticError) as exc:
            _refuse(what, f"{name} of these arguments ({exc})", node)
        return self._checked(val, node)

    def _checked(self, val: sp.Expr, node: ast.AST | None) -> sp.Expr:
        """Refuse a constant that folded to something not representable, at once, so that
        the next operation never works on a huge integer."""
        if isinstance(val, sp.Number) or val is sp.zoo:
            _check_number(val, self.what, node)
        return val


def _op_symbol(op: ast.operator) -> str:
    return {ast.BitXor: "'^'", ast.BitAnd: "'&'", ast.BitOr: "'|'", ast.LShift: "'<<'",
            ast.RShift: "'>>'", ast.FloorDiv: "'//'", ast.Mod: "'%'",
            ast.MatMult: "'@'"}.get(type(op), type(op).__name__)


def _check_exponent(expo: sp.Expr, what: str, node: ast.AST | None) -> None:
    if not expo.is_number:
        return  # a symbolic exponent such as y**dy is never expanded
    try:
        val = complex(expo.evalf(20))
    except (TypeError, ValueError, ArithmeticError):
        val = complex("nan")
    if val.imag != 0 or not math.isfinite(val.real):
        _refuse(what, f"the exponent {_short(str(expo), 40)} (not a finite real number)", node)
    if abs(val.real) > MAX_EXPONENT:
        _refuse(what, f"the exponent {_short(str(expo), 40)} (magnitude above {MAX_EXPONENT})",
                node, hint="expand large powers of the signals by hand, or use exp(k*log(x))")


def _check_number(val: sp.Expr, what: str, node: ast.AST | None = None) -> None:
    if val in (sp.zoo, sp.oo, -sp.oo, sp.nan):
        _refuse(what, f"a value that is not a finite number ({val}; e.g. a division by zero)",
                node)
    if isinstance(val, sp.Rational):
        if abs(val.p) > MAX_INTEGER or val.q > MAX_INTEGER:
            _refuse(what, f"the integer or fraction {_short(str(val), 40)} (numerator or "
                    f"denominator above {MAX_INTEGER:.0e})", node,
                    hint="write large constants as decimals, e.g. 1e20")
    elif isinstance(val, sp.Float):
        if not math.isfinite(float(val)):
            _refuse(what, f"the number {_short(str(val), 40)} (it overflows a float)", node)


def check_expression(expr, what: str) -> sp.Expr:
    """Check a SymPy expression against the whitelist of the module docstring.

    Used for expressions passed from Python and, as a last check, for parsed text.

    Parameters
    ----------
    expr : sympy.Expr
    what : str
        For the messages.

    Returns
    -------
    sympy.Expr
        ``expr`` itself.

    Raises
    ------
    ParameterError
        ``not allowed: ...`` for an object outside the whitelist (an undefined function,
        an integral, a comparison, the imaginary unit, infinity), an exponent or integer
        over the limits, or a tree larger or deeper than the limits.
    """
    if not isinstance(expr, sp.Expr):
        _refuse(what, f"a {type(expr).__name__}, which is not an expression")
    count = 0
    stack = [(expr, 1)]
    while stack:
        node, depth = stack.pop()
        count += 1
        if count > MAX_TREE_NODES:
            _refuse(what, f"an expression of more than {MAX_TREE_NODES} nodes")
        if depth > MAX_TREE_DEPTH:
            _refuse(what, f"an expression nested deeper than {MAX_TREE_DEPTH} levels")
        if type(node) is sp.Symbol or node in (sp.pi, sp.E):
            continue
        if isinstance(node, sp.Number) or node in (sp.zoo, sp.nan, sp.oo, -sp.oo):
            _check_number(node, what)
            continue
        if node == sp.I:
            _refuse(what, "a complex value (the imaginary unit I, e.g. from sqrt(-1))")
        if isinstance(node, (sp.Add, sp.Mul)):
            pass
        elif isinstance(node, sp.Pow):
            _check_exponent(node.exp, what, None)
        elif isinstance(node, _FUNCTION_CLASSES):
            pass
        else:
            _refuse(what, f"{_describe(node)} (allowed: numbers, symbols, + - * / **, "
                    + ", ".join(FUNCTIONS) + ", pi, E)")
        stack.extend((a, depth + 1) for a in node.args)
    terms = expanded_terms_bound(expr, MAX_EXPANDED_TERMS)
    if terms > MAX_EXPANDED_TERMS:
        _refuse(what, f"an expression that expands to more than {MAX_EXPANDED_TERMS} terms "
                "(products and powers of sums multiplied out)",
                hint="write the polynomial in fewer terms, or introduce a parameter for a "
                "repeated factor")
    return expr


def expanded_terms_bound(expr: sp.Expr, cap: int) -> int:
    """An upper bound on the number of terms of ``sympy.expand(expr)``, capped at ``cap + 1``.

    A sum has at most the sum of its terms' counts, a product the product, ``b**k`` with
    an integer ``k > 0`` the multinomial count ``C(t + k - 1, k)`` for ``t`` terms of
    ``b``; everything else is one term, but its arguments are expanded too (``expand`` is
    deep), so they must stay under the cap as well. Computed bottom-up without
    recursion, each shared subexpression once.
    """
    over = cap + 1
    bound: dict = {}
    stack = [(expr, False)]
    while stack:
        node, done = stack.pop()
        if node in bound:
            continue
        if not done:
            stack.append((node, True))
            stack.extend((a, False) for a in node.args if a not in bound)
            continue
        args = [bound[a] for a in node.args]
        if any(a >= over for a in args):
            return over  # an argument alone is over the cap
        if isinstance(node, sp.Add):
            val = sum(args)
        elif isinstance(node, sp.Mul):
            val = 1
            for a in args:
                val = min(val * a, over)
        elif isinstance(node, sp.Pow) and node.exp.is_Integer:
            k, t = abs(int(node.exp)), args[0]
            val = 1 if t == 1 else min(math.comb(t + k - 1, k), over)
            if node.exp < 0 and val < over:
                val = 1  # 1/(a + b)**2: the expanded denominator is one term
        else:
            val = 1
        bound[node] = min(val, over)
    return bound[expr]


def _describe(node) -> str:
    if isinstance(node, sp.core.function.AppliedUndef):
        return f"the undefined function {node.func}"
    if isinstance(node, sp.Symbol):
        return f"the special symbol {node} ({type(node).__name__})"
    return f"{type(node).__name__}"
