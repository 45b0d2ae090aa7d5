"""Names in scenario files are ASCII identifiers (issue 28, item 4).

Python reads identifiers after NFKC normalisation: in an expression the fullwidth ``ｑ``
is the name ``q``. Before the fix a scenario file whose expressions used such a spelling
ran silently with it read as another name (``-a0*sin(ｑ)`` was ``-a0*sin(q)``), and a
declared name in another spelling failed deep inside (SymPy's lambdify, a SyntaxError) or
mismatched its own equations. Every declared name (a key of a table of names, a state,
the input) and every expression is now ASCII, and the message names the character and
the spelling Python would read.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from adaptctl.cli import main
from adaptctl.errors import ParameterError

EXAMPLE = (Path(__file__).resolve().parents[2] / "examples" / "pendulum.toml").read_text()

CASES = {  # what is replaced -> by what; the spelling Python reads it as
    "a state": ('states = ["q", "dq"]', 'states = ["ｑ", "dq"]', "'q'"),
    "a second state that reads as the first": (
        'states = ["q", "dq"]', 'states = ["q", "dq", "ｑ"]', "'q'"),
    "a name in an expression": ("-a0*sin(q)", "-a0*sin(ｑ)", "'q'"),
    "a key of rhs": ('rhs = { q = "dq"', 'rhs = { "ｑ" = "dq"', "'q'"),
    "an unknown parameter": ('f = { a = "-sin(y)"', 'f = { "ａ" = "-sin(y)"', "'a'"),
    "a plant parameter (a ligature)": ("params = { a0 = 9.81", 'params = { "ﬁ" = 1.0, a0 = 9.81',
                                       "'fi'"),
    "an Omega key": ("Omega = { a = [5.0, 15.0]", 'Omega = { "ａ" = [5.0, 15.0], a = [5.0, 15.0]',
                     "'a'"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_name_in_another_spelling_is_refused_naming_both(case, tmp_path, capsys):
    old, new, reads = CASES[case]
    assert old in EXAMPLE
    f = tmp_path / "u.toml"
    f.write_text(EXAMPLE.replace(old, new, 1), encoding="utf-8")
    assert main(["params", str(f)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "not allowed" in err or "not an ASCII identifier" in err
    assert "U+FF" in err or "U+FB01" in err  # the character, named
    assert reads in err  # and the spelling Python reads it as


def test_the_python_api_refuses_them_too():
    from adaptctl.symbolic import SymbolicPlant

    with pytest.raises(ParameterError, match=r"'ｑ' is not an ASCII identifier.*reads it as 'q'"):
        SymbolicPlant(["ｑ", "dq"], {"ｑ": "dq", "dq": "-sin(q)"}, "q")
    with pytest.raises(ParameterError, match=r"non-ASCII character 'ｑ'"):
        SymbolicPlant(["q", "dq"], {"q": "dq", "dq": "-sin(ｑ)"}, "q")
