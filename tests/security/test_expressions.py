"""Expressions are parsed, never evaluated (issue 9, item 1): adaptctl.symbolic.safe_parse."""

import numpy as np
import pytest
import sympy as sp

from adaptctl.errors import ParameterError
from adaptctl.symbolic import SymbolicIOModel, SymbolicPlant, check_io_form, safe_parse
from adaptctl.symbolic.printer import to_expr

NAMES = ("y dy d2y u du q dq a0 b0 c0 theta xi1 xi2 xi3 I J M L k g q1 q2 dq1 dq2 E").split()
S = {n: sp.Symbol(n, real=True) for n in NAMES}

# every expression of examples/pendulum.toml, Example 2 (slides 36-37) and the flexible
# joint (slide 8), as the models and tests write them
GOOD = ["0", "-sin(y)", "-dy", "dq", "-a0*sin(q) - b0*dq + c0*u", "q", "a0",
        "u + y - d2y", "2*(y*dy + dy**2 + y*d2y)", "xi2 + theta*xi1**2", "u + xi3",
        "-xi3 + xi1", "dy**2*sin(y) - d2y*cos(y)", "-d2y", "-(M*g*L*sin(q1) + k*(q1 - q2))/I",
        "(k*(q1 - q2) + u)/J", "g*L*M/I", "k/I + k/J", "g*k*L*M/(I*J)", "k/(I*J)",
        "1/2*y - 0.25*dy**-1.5", "sqrt(y) + exp(-y) + log(y) + log(y, 2) + atan2(y, dy)",
        "Abs(y) + abs(dy) + sign(u) + tan(y) + asin(y) + acos(y) + atan(y)",
        "sinh(y) + cosh(y) + tanh(y) + pi*y", "y**(1/3)", "-+-y", "  y  "]


@pytest.mark.parametrize("text", GOOD)
def test_good_expressions_give_the_sympy_result_of_before(text):
    # the constant strings here are trusted: SymPy's own parser is the oracle for them
    assert safe_parse.parse_expression(text, S, "f0") == sp.parse_expr(text, local_dict=dict(S))


def test_the_built_expressions_are_the_hand_written_ones():
    y, dy, d2y, q, dq, u = (S[n] for n in ("y", "dy", "d2y", "q", "dq", "u"))
    a0, b0, c0 = S["a0"], S["b0"], S["c0"]
    P = safe_parse.parse_expression
    assert P("2*(y*dy + dy**2 + y*d2y)", S, "f") - 2 * (y * dy + dy**2 + y * d2y) == 0
    assert P("-a0*sin(q) - b0*dq + c0*u", S, "rhs") == -a0 * sp.sin(q) - b0 * dq + c0 * u
    assert P("1/2", S, "c") == sp.Rational(1, 2)
    assert P("0.5", S, "c") == sp.Float(0.5)


def test_a_declared_symbol_shadows_a_constant():
    # a plant parameter may be called E (the constant e otherwise)
    assert safe_parse.parse_expression("E*y", S, "f") == S["E"] * S["y"]
    assert safe_parse.parse_expression("E*y", {"y": S["y"]}, "f") == sp.E * S["y"]


def _attack(marker):
    return [f"0*__import__('os').system('touch {marker}')",
            f"open('{marker}', 'w')",
            f"__builtins__.open('{marker}', 'w')",
            "().__class__.__base__.__subclasses__()",
            f"exec(\"open('{marker}', 'w')\")",
            f"eval(\"open('{marker}', 'w')\")",
            f"(lambda: open('{marker}', 'w'))()",
            "getattr(y, 'x')"]


def test_attacks_are_refused_and_never_run(tmp_path):
    marker = tmp_path / "pwned"
    for text in _attack(marker):
        with pytest.raises(ParameterError, match="not allowed"):
            safe_parse.parse_expression(text, S, "f0")
        # the same through the public constructors (the reproduction)
        with pytest.raises(ParameterError, match="not allowed"):
            SymbolicIOModel(2, 0, f0=text, f={"a": "-dy"})
        with pytest.raises(ParameterError, match="not allowed"):
            SymbolicPlant(["q"], [text], "q")
        assert not marker.exists(), text


@pytest.mark.parametrize("text, what", [
    ("[1, 2]", "a list"), ('Function("hh")(y)', "computed function"),
    ("Integral(y, y)", "'Integral'"), ("lambda: 1", "a lambda"), ("y.real", "attribute"),
    ("y[0]", "subscript"), ("sin(y, x=1)", "keyword"), ("'abc'", "string"),
    ("y < 1", "comparison"), ("y and dy", "'and'/'or'"), ("sin(*[y])", "starred"),
    ("y if dy else u", "if"), ("{1: 2}", "dict"), ("(y, dy)", "tuple"), ("{y}", "set"),
    ("[y for y in (1,)]", "comprehension"), ("(y := 1)", ":="), ("~y", "'~'"),
    ("not y", "'not'"), ("y // 2", "'//'"), ("y % 2", "'%'"), ("y @ dy", "'@'"),
    ("y & dy", "'&'"), ("1j", "complex"), ("True", "boolean"), ("sin", "without arguments"),
    ("pi(1)", "'pi'"), ("y(1)", "declared symbol"), ("sin(y, dy)", "2 argument"),
    ("atan2(y)", "1 argument"), ("Symbol('x')", "'Symbol'"), ("f'{y}'", "string"),
])
def test_unsupported_syntax_is_refused(text, what):
    with pytest.raises(ParameterError, match="not allowed") as ei:
        safe_parse.parse_expression(text, S, "f0")
    assert what in ei.value.message
    assert ei.value.message.startswith("f0: ")


def test_caret_gets_the_power_hint():
    with pytest.raises(ParameterError, match="not allowed: the operator '\\^'") as ei:
        safe_parse.parse_expression("y^2", S, "f0")
    assert "**" in ei.value.hint


def test_the_column_is_named():
    with pytest.raises(ParameterError, match=r"column 7"):
        safe_parse.parse_expression("y + 2*open('x')", S, "f0")


@pytest.mark.parametrize("text, what", [
    ("9**9**9", "power tower"),            # used to hang the parser
    ("2**2**2", "power tower"),
    ("y**1000", "exponent '1000'"),
    ("(y**10)**11", "exponent '110'"),     # SymPy folds it to y**110
    ("exp(y)**200", "exponent '200'"),
    ("y**(9*9*9)", "exponent '729'"),
    ("10**20", "above 1e+15"),
    ("12345678901234567", "above 1e+15"),
    ("(10**15)**100", "above 1e+15"),     # refused at 10**1500, not computed further
    ("1e999", "not finite"),
    ("1e300*1e300*y", "overflows a float"),
    ("1/0", "not a finite number"),
    ("y/(1 - 1)", "not a finite number"),
    ("log(0)", "not a finite number"),
    ("sqrt(-1)", "complex"),
    ("log(-1)", "complex"),
])
def test_exponents_and_constants_are_bounded(text, what):
    with pytest.raises(ParameterError, match="not allowed") as ei:
        safe_parse.parse_expression(text, S, "f0")
    assert what in ei.value.message


def test_size_and_depth_are_bounded():
    lim = safe_parse
    cases = [("y" * (lim.MAX_LENGTH + 1), f"at most {lim.MAX_LENGTH}"),
             ("+".join(["y"] * (lim.MAX_NODES // 2 + 1)), f"more than {lim.MAX_NODES}"),
             ("sin(" * (lim.MAX_DEPTH + 1) + "y" + ")" * (lim.MAX_DEPTH + 1), "nesting deeper"),
             ("-" * 5000 + "y", "nesting deeper"),   # CPython's parser overflows first
             ("(" * 300 + "y" + ")" * 300, "too many nested parentheses")]
    for text, what in cases:
        with pytest.raises(ParameterError) as ei:
            safe_parse.parse_expression(text, S, "f0")
        assert what in ei.value.message, (text[:20], ei.value.message)
    # long sums are one nesting level: 150 terms (899 nodes) are accepted
    long = safe_parse.parse_expression(" + ".join(f"{i}*y**2" for i in range(150)), S, "f0")
    assert long == sum(range(150)) * S["y"] ** 2
    deep = "sin(" * lim.MAX_DEPTH + "y" + ")" * lim.MAX_DEPTH
    with pytest.raises(ParameterError, match="nesting deeper"):
        safe_parse.parse_expression(deep, S, "f0")
    ok = "sin(" * (lim.MAX_DEPTH - 1) + "y" + ")" * (lim.MAX_DEPTH - 1)
    assert safe_parse.parse_expression(ok, S, "f0").has(sp.sin)


def test_the_expanded_size_is_bounded():
    # 28 characters that SymPy would expand into 96 million terms (the Lie derivatives
    # of the plant are expanded), and their relatives
    for text in ["(q + dq + u + a0 + b0 + c0)**100", "(q + dq + u + a0 + b0 + c0)**20",
                 "sin((q + dq + u + a0 + b0 + c0)**20)", "1/(q + dq + u + a0 + b0 + c0)**20",
                 "(q + dq + u)**30*(a0 + b0 + c0)**30"]:
        with pytest.raises(ParameterError, match="expands to more than 2000 terms"):
            safe_parse.parse_expression(text, S, "rhs")
    # the bound is exact for these, and they stay accepted
    for text, n in [("(q + dq + u + a0 + b0 + c0)**6", 462), ("(q + dq)**100", 101),
                    ("((q + dq)*(u + a0))**10", 121), ("2*(y*dy + dy**2 + y*d2y)", 3)]:
        e = safe_parse.parse_expression(text, S, "rhs")
        assert safe_parse.expanded_terms_bound(e, 2000) == n == len(sp.expand(e).args)


def test_syntax_errors_and_empty_text():
    with pytest.raises(ParameterError, match="cannot parse 'y \\+\\* 2'"):
        safe_parse.parse_expression("y +* 2", S, "f0")
    with pytest.raises(ParameterError, match="empty"):
        safe_parse.parse_expression("   ", S, "f0")
    with pytest.raises(ParameterError, match="cannot parse"):
        safe_parse.parse_expression("y\x00", S, "f0")


def test_unknown_names_are_listed_with_the_valid_ones():
    with pytest.raises(ParameterError, match="unknown symbol.*__import__, zz") as ei:
        to_expr("__import__ + zz + y", {"y": S["y"]}, "f0")
    assert ei.value.hint == "allowed names: y"


# -- SymPy expressions and numbers passed from Python -------------------------------------
y, dy = S["y"], S["dy"]


@pytest.mark.parametrize("expr", [sp.sin(y) + dy**2, sp.Abs(y) * sp.sign(dy), sp.sqrt(y),
                                  sp.exp(y) + sp.log(y) + sp.pi, sp.atan2(y, dy), 0, 1.5,
                                  np.float64(2.0), np.int64(3), sp.Integer(0)])
def test_python_expressions_within_the_whitelist_are_accepted(expr):
    out = to_expr(expr, {"y": y, "dy": dy}, "f0")
    assert out == sp.sympify(expr)


@pytest.mark.parametrize("expr, what", [
    (sp.Function("hh")(y), "undefined function hh"), (sp.Integral(y, y), "Integral"),
    (sp.Derivative(sp.sin(y), y), "Derivative"), (sp.I * y, "imaginary unit"),
    (sp.oo * y, "not a finite number"), (y**1000, "exponent"),
    (sp.Eq(y, 1), "not an expression"), (sp.Piecewise((y, y > 0), (0, True)), "Piecewise"),
    (sp.Dummy("y"), "Dummy"), (sp.Integer(10**20) * y, "above 1e+15"),
    (sp.Float("1e400") * y, "overflows"), (sp.gamma(y), "gamma"),
])
def test_python_expressions_outside_the_whitelist_are_refused(expr, what):
    with pytest.raises(ParameterError, match="not allowed") as ei:
        to_expr(expr, {"y": y, "dy": dy}, "f0")
    assert what in ei.value.message


@pytest.mark.parametrize("value", [True, None, [1, 2], {"a": 1}, b"y", float("inf"),
                                   float("nan"), object()])
def test_values_that_are_not_expressions_are_refused(value):
    with pytest.raises(ParameterError, match="not an expression|not allowed"):
        to_expr(value, {"y": y}, "f0")


def test_large_python_expressions_are_refused():
    big = sp.Add(*(sp.Symbol(f"s{i}", real=True) * y ** (i % 7) for i in range(2000)))
    with pytest.raises(ParameterError, match=f"more than {safe_parse.MAX_TREE_NODES} nodes"):
        to_expr(big, {"y": y}, "f0")
    deep = y
    for _ in range(safe_parse.MAX_TREE_DEPTH):
        deep = sp.sin(deep)
    with pytest.raises(ParameterError, match="nested deeper"):
        to_expr(deep, {"y": y}, "f0")


def test_non_smooth_output_derivatives_are_refused():
    # y' = sign(x2) has no derivative a kernel can compute (DiracDelta)
    from adaptctl.errors import DesignError

    pl = SymbolicPlant(["x1", "x2"], {"x1": "sign(x2)", "x2": "u"}, "x1")
    with pytest.raises(DesignError, match="non-smooth"):
        pl.output_derivatives(2, 0)


def test_an_io_form_that_cannot_be_evaluated_anywhere_is_refused():
    # theta = sqrt(-1 - th^2) is never real: the residual is NaN at every point, which
    # the check used to count as 0
    from adaptctl.errors import DesignError

    model = SymbolicIOModel(1, 0, f0="0", f={"a": "y"}, g0=1.0)
    plant = SymbolicPlant(["x"], ["th*x + u"], "x", params={"th": 1.0})
    assert check_io_form(plant, model, {"a": "th"})["max_residual"] < 1e-12
    with pytest.raises(DesignError, match="not a finite number at any"):
        check_io_form(plant, model, {"a": "sqrt(-1 - th**2)"}, simplify=False)
