"""Fuzz the scenario-file format and the command line (issue 9, item 6).

Documents start from ``examples/pendulum.toml`` and are mutated: expression strings are
replaced by random text built from attack fragments (``__import__``, ``os.system``,
``open(``, ``lambda``, quotes, brackets, ``**``, ...), keys are dropped, values change
type, unknown keys appear. Each document goes through ``adaptctl params FILE`` and
``adaptctl run FILE --set T=0.01 --quiet`` in-process (``adaptctl.cli.main``). The
properties:

- the exit status is 0 or 2 (1 only for ``run``, when the run itself stopped early);
- nothing escapes ``main`` as an exception, and no output contains ``Traceback``;
- no attack fragment ever creates the marker file it tries to write.

Argument lists are fuzzed the same way (random ``--set NAME=VALUE``, flags, scenarios),
each with at least one invalid entry, so that no case starts real work: exit 2, no
traceback.

The number of examples is fixed and the examples are derandomised, so that CI runs the
same cases in about half a minute; set ``ADAPTCTL_FUZZ_EXAMPLES=N`` for a longer run
with fresh random cases.
"""

from __future__ import annotations

import contextlib
import copy
import io
import os
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from adaptctl.cli import main
from tests.security.toml_writer import dumps

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "pendulum.toml"
GOOD = tomllib.loads(EXAMPLE.read_text())

_N = os.environ.get("ADAPTCTL_FUZZ_EXAMPLES")
FUZZ = settings(max_examples=int(_N) if _N else 250, deadline=None, derandomize=not _N,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

COUNTS = {"documents": 0, "argument lists": 0}


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """A directory for the documents, and the marker path the attacks try to create."""
    d = tmp_path_factory.mktemp("fuzz")
    yield d, d / "pwned"
    print(f"\nfuzz cases run: {COUNTS}")


MARKER = "MARKER"  # replaced by the real marker path when a document is written


def _fragments():
    return [f"__import__('os').system('touch {MARKER}')", "__import__", "('os')",
            ".system(", "os.system", f"open('{MARKER}', 'w')", "open(", "lambda", "lambda: ",
            "exec(", "eval(", "getattr(", "__class__", "__subclasses__()", "__builtins__",
            "Function(", "Integral(", "'", '"', "[", "]", "(", ")", "{", "}", "**", "*", "+",
            "-", "/", "^", ",", ".", ":", "=", "\\", " ", "#", "\n", "9", "0", "1e308", "9**9**9",
            "1/0", "y", "dy", "q", "dq", "u", "a0", "b0", "sin(", "exp(", "log(", "sqrt(",
            "sign(", "E", "pi", "x", "_"]


attack_text = st.one_of(
    st.lists(st.sampled_from(_fragments()), max_size=14).map("".join),
    st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=40),
    st.just(f"0*__import__('os').system('touch {MARKER}')"),
    st.just(f"(lambda: open('{MARKER}', 'w'))()"),
)

scalars = st.one_of(st.booleans(), st.integers(-5, 5), st.floats(-10, 10),
                    st.sampled_from([float("inf"), float("-inf"), float("nan"), 0, 1e308]),
                    st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=8))
toml_values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4),
    st.dictionaries(st.sampled_from(["a", "b", "c", "S", "zz", "type"]), inner, max_size=3)),
    max_leaves=8)


def _paths(doc, prefix=()):
    for k, v in doc.items():
        yield prefix + (k,)
        if isinstance(v, dict):
            yield from _paths(v, prefix + (k,))


PATHS = list(_paths(GOOD))
EXPR_PATHS = [("model", "f0"), ("model", "f", "a"), ("model", "f", "b"), ("model", "f", "c"),
              ("plant", "rhs", "q"), ("plant", "rhs", "dq"), ("plant", "output"),
              ("plant", "theta", "a"), ("plant", "theta", "b"), ("plant", "theta", "c")]


def _set(doc, path, value):
    for k in path[:-1]:
        nxt = doc.get(k)
        if not isinstance(nxt, dict):
            return
        doc = nxt
    doc[path[-1]] = value


def _drop(doc, path):
    for k in path[:-1]:
        doc = doc.get(k)
        if not isinstance(doc, dict):
            return
    doc.pop(path[-1], None)


_expr = st.tuples(st.just("expr"), st.sampled_from(EXPR_PATHS), attack_text)
_set_value = st.tuples(st.just("set"), st.sampled_from(PATHS), toml_values)
# weighted towards expressions and values: an unknown key is refused before anything else
# is looked at, so it hides the document's other mutations
mutation = st.one_of(
    _expr, _expr, _expr, _set_value, _set_value,
    st.tuples(st.just("drop"), st.sampled_from(PATHS), st.none()),
    st.tuples(st.just("add"), st.sampled_from([p for p in PATHS if len(p) > 1]), toml_values),
)


def _mutated(mutations):
    doc = copy.deepcopy(GOOD)
    for op, path, value in mutations:
        if op == "expr" or op == "set":
            _set(doc, path, value)
        elif op == "drop":
            _drop(doc, path)
        else:
            _set(doc, path[:-1] + ("zz_" + path[-1],), value)
    return doc


def _run(argv):
    """``main(argv)`` with its output captured: (status, stdout + stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as exc:  # argparse's own usage errors (status 2) and --help (0)
            rc = exc.code
    return rc, out.getvalue() + err.getvalue()


@FUZZ
@given(st.lists(mutation, min_size=1, max_size=3))
def test_mutated_scenario_files_never_escape_or_execute(work, mutations):
    d, marker = work
    doc = _mutated(mutations)
    text = dumps(doc).replace(MARKER, str(marker).replace("\\", "/"))
    path = d / "case.toml"
    path.write_text(text)
    COUNTS["documents"] += 1
    rc, out = _run(["params", str(path)])
    assert rc in (0, 2), out
    assert "Traceback" not in out
    rc, out = _run(["run", str(path), "--set", "T=0.01", "--quiet"])
    COUNTS[f"run exit {rc}"] = COUNTS.get(f"run exit {rc}", 0) + 1
    if "not allowed" in out:
        COUNTS["not allowed"] = COUNTS.get("not allowed", 0) + 1
    assert rc in (0, 1, 2), out
    assert "Traceback" not in out
    if rc == 1:
        assert "stopped early" in out
    assert not marker.exists(), text


# -- argument lists --------------------------------------------------------------------------
words = st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=12)
bad_assignments = st.one_of(
    st.builds(lambda n, v: f"{n}={v}", st.sampled_from(["zz_unknown", "E", "1x", "",
                                                        "__import__('os')"]), words),
    st.builds(lambda n, v: f"{n}={v}", st.sampled_from(["eps", "T", "gamma", "d", "a0"]),
              st.sampled_from(["abc", "", "nan", "NaN", "1,0", "0x10", "1e", "--", "eps"])),
    st.builds(lambda n: n, st.sampled_from(["eps", "noequals", "=1", " =2", ""])),
)
assignments = st.one_of(bad_assignments,
                        st.builds(lambda n, v: f"{n}={v}", st.sampled_from(["eps", "T", "d"]),
                                  st.sampled_from(["0.01", "1", "inf", "-1", "1e-300"])))
scenarios = st.one_of(st.sampled_from(["khalil-ex1-unknown", "khalil-ex2", "khalil-flexjoint",
                                       str(EXAMPLE), "missing.toml", "/", "/dev/null.toml",
                                       "", "-", "--set"]), words)
flags = st.one_of(
    st.builds(lambda v: ["--set", v], assignments),
    st.builds(lambda v: ["--feedback", v], st.sampled_from(["output", "state", "both", ""])),
    st.builds(lambda v: ["--t-skip", v], st.sampled_from(["1", "abc", "nan", "-1"])),
    st.builds(lambda v: ["--d", v], st.sampled_from(["0", "a,b", ",", "1e999"])),
    st.sampled_from([["--quiet"], ["--set"], ["--bogus"], ["-x"], ["--eps"], ["extra"]]),
)


@st.composite
def argument_lists(draw):
    cmd = draw(st.sampled_from(["run", "design", "study", "params", "list", "bogus", ""]))
    argv = [cmd, draw(scenarios)] if draw(st.booleans()) or cmd != "list" else [cmd]
    for f in draw(st.lists(flags, max_size=4)):
        argv += f
    # one invalid entry that every command checks before it starts work, so that no
    # example runs a simulation, a design or a study
    if cmd == "study":
        argv += ["--eps", draw(st.sampled_from(["abc", "0.01,x", "1e", "--"]))]
    else:
        argv += ["--set", draw(bad_assignments)]
    return argv


@FUZZ
@given(argument_lists())
def test_bad_argument_lists_exit_2_without_a_traceback(work, argv):
    COUNTS["argument lists"] += 1
    rc, out = _run(argv)
    assert rc == 2, (argv, out)
    assert "Traceback" not in out
