"""Scenario files that are not what they claim to be (issue 9: hangs, tracebacks, execution).

Every case is refused with a ParameterError naming the file (and the section and key where
there is one), and through the CLI with exit status 2, the message on stderr and no
traceback.
"""

import copy
import os
import tomllib
from pathlib import Path

import pytest

from adaptctl.cli import main
from adaptctl.errors import ParameterError
from adaptctl.scenarios import file_schema, get
from adaptctl.scenarios.from_file import load_scenario
from tests.security.toml_writer import dumps

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "pendulum.toml"
GOOD = tomllib.loads(EXAMPLE.read_text())


def _cli_refuses(path, capsys, *fragments):
    """``params``, ``run`` and ``design`` exit 2 with every fragment in the message."""
    for argv in (["params", str(path)], ["run", str(path), "--set", "T=0.01", "--quiet"],
                 ["design", str(path), "--quiet"]):
        assert main(argv) == 2, argv
        out, err = capsys.readouterr()
        assert "Traceback" not in out + err
        assert err.startswith("error: ")
        for frag in fragments:
            assert frag in err, (frag, err)


def _write(tmp_path, doc, name="case.toml"):
    p = tmp_path / name
    p.write_text(dumps(doc) if isinstance(doc, dict) else doc)
    return p


# -- paths that are not small regular files ---------------------------------------------------
def test_a_fifo_is_refused_without_blocking(tmp_path, capsys):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    with pytest.raises(ParameterError, match="not a regular file"):
        load_scenario(fifo)
    _cli_refuses(fifo, capsys, "fifo.toml", "not a regular file")


def test_a_fifo_swapped_in_after_the_check_is_not_waited_on(tmp_path, monkeypatch):
    # the race between stat and open: stat sees a file, open finds a FIFO. O_NONBLOCK
    # makes the open return at once, and fstat refuses it.
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    real_stat = os.stat

    def stat(p, *args, **kwargs):
        return real_stat(EXAMPLE) if Path(p) == fifo else real_stat(p, *args, **kwargs)

    monkeypatch.setattr(file_schema.os, "stat", stat)
    with pytest.raises(ParameterError, match="not a regular file"):
        load_scenario(fifo)


def test_a_directory_is_refused(tmp_path, capsys):
    d = tmp_path / "dir.toml"
    d.mkdir()
    _cli_refuses(d, capsys, "dir.toml", "is a directory")


def test_a_symlink_loop_is_refused(tmp_path, capsys):
    loop = tmp_path / "loop.toml"
    loop.symlink_to(loop)
    _cli_refuses(loop, capsys, "loop.toml", "symbolic link loop")


def test_a_missing_file_is_refused(tmp_path, capsys):
    _cli_refuses(tmp_path / "missing.toml", capsys, "missing.toml", "does not exist")
    _cli_refuses(tmp_path / "not-a-dir.toml" / "x.toml", capsys, "does not exist")


def test_an_unreadable_file_is_refused(tmp_path, capsys, monkeypatch):
    p = _write(tmp_path, GOOD)
    if os.geteuid() != 0:  # root reads anything: then only the simulated denial is tested
        p.chmod(0)
        _cli_refuses(p, capsys, "case.toml", "permission denied")
        p.chmod(0o600)

    def deny(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(file_schema.os, "open", deny)
    with pytest.raises(ParameterError, match="case.toml: permission denied"):
        load_scenario(p)


def test_a_path_with_a_nul_byte_is_refused():
    with pytest.raises(ParameterError, match="NUL byte"):
        get("bad\x00name.toml")


def test_a_large_file_is_refused(tmp_path, capsys):
    p = _write(tmp_path, "#" * (file_schema.MAX_FILE_BYTES + 1))
    _cli_refuses(p, capsys, "case.toml", f"the limit is {file_schema.MAX_FILE_BYTES}")


def test_get_refuses_a_non_string():
    with pytest.raises(ParameterError, match="named by a string, got NoneType"):
        get(None)


# -- contents that are not a scenario document -----------------------------------------------
@pytest.mark.parametrize("text, what", [
    pytest.param("name = ", "not valid TOML", id="truncated"),
    pytest.param("x = " + "[" * 50_000 + "]" * 50_000, "nested too deeply", id="50000-arrays"),
    pytest.param("x = " + "{a = " * 5_000 + "1" + "}" * 5_000, "nested too deeply",
                 id="5000-tables"),
    pytest.param("x = " + "1" * 5000, "cannot represent", id="5000-digit-integer"),
    pytest.param(b"\xff\xfe name = 1", "not UTF-8", id="not-utf8"),
    pytest.param("[model]\nn = 2\n", "missing section [plant]", id="no-plant"),
    pytest.param("bogus = 1\n", "unknown section(s) ['bogus']", id="unknown-section"),
])
def test_malformed_documents_are_refused(tmp_path, capsys, text, what):
    p = tmp_path / "case.toml"
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text)
    _cli_refuses(p, capsys, "case.toml", what)


@pytest.mark.parametrize("value, what", [(float("inf"), "T = inf is not a finite number"),
                                         (float("nan"), "T = nan is not a finite number"),
                                         ("20", "T = '20' is not a number"),
                                         (True, "T = True is not a number")])
def test_non_finite_or_non_numeric_numbers_are_refused(tmp_path, capsys, value, what):
    doc = copy.deepcopy(GOOD)
    doc["simulation"]["T"] = value
    _cli_refuses(_write(tmp_path, doc), capsys, "case.toml", "[simulation] " + what)


def _every_key():
    """(section or None, key) for every key of the schema."""
    for sec, kind in file_schema.SCHEMA.items():
        if isinstance(kind, file_schema._Section):
            for key in kind.keys:
                yield sec, key
        else:
            yield None, sec


@pytest.mark.parametrize("sec, key", list(_every_key()))
def test_a_wrong_type_for_any_key_is_refused_naming_it(tmp_path, capsys, sec, key):
    # a boolean is the one TOML value no key accepts; a table is refused by every scalar
    for bad in (True, {"zz": [1]}):
        doc = copy.deepcopy(GOOD)
        if sec is None:
            doc[key] = bad
            where = key
        else:
            doc.setdefault(sec, {})[key] = bad
            where = f"[{sec}] {key}"
        _cli_refuses(_write(tmp_path, doc), capsys, "case.toml", where)


@pytest.mark.parametrize("sec, key, value, what", [
    (None, "name", "../../outside", "name = '../../outside' must be a name of letters"),
    (None, "name", "/tmp/x", "name = '/tmp/x' must be a name"),
    (None, "summary", "ok\x1b]0;title\x07", "summary = 'ok\\x1b]0;title\\x07' contains control"),
    ("model", "n", 0, "n = 0 must be an integer from 1 to"),
    ("model", "n", 1000000, "must be an integer from 1 to"),
    ("model", "m", 2, "needs 0 <= m < n"),
    ("model", "f", {}, "[model] f = {}"),
    ("model", "f0", [1, 2], "[model] f0 = [1, 2]: expected an expression"),
    ("plant", "states", [], "[plant] states = []"),
    ("plant", "x0", [0.1], "[plant] x0 has 1 entries, expected 2"),
    ("design", "K", [1.0, 2.0, 3.0], "[design] K has 3 entries, expected 2"),
    ("design", "Q", [[1.0]], "[design] Q must be an 2 x 2 matrix"),
    ("design", "Omega", {"a": [5.0]}, "[design] Omega.a = [5.0]"),
    ("design", "gamma", [1.0], "[design] gamma has 1 entries, expected 3"),
    ("design", "saturation", "sometimes", "[design] saturation = 'sometimes'"),
    ("design", "gama", 3.0, "[design] unknown key(s) 'gama'"),
    ("observer", "alpha", 2.0, "[observer] alpha must be a list of 2 numbers"),
    ("reference", "type", "square", "[reference] type = 'square' must be one of"),
    ("simulation", "method", "euler", "[simulation] method = 'euler' must be one of"),
    ("simulation", "theta_hat0", [7.0, "x", 1.5], "malformed entry [simulation] theta_hat0"),
    ("disturbance", "direction", [1.0], "[disturbance] direction has 1 entries, expected 2"),
    ("plant", "theta", {"a": "sqrt(a0 - 20)", "b": "b0", "c": "c0"}, "cannot be checked"),
])
def test_bad_values_are_refused_naming_section_and_key(tmp_path, capsys, sec, key, value, what):
    doc = copy.deepcopy(GOOD)
    if sec is None:
        doc[key] = value
    else:
        doc.setdefault(sec, {})[key] = value
    _cli_refuses(_write(tmp_path, doc), capsys, "case.toml", what)


@pytest.mark.parametrize("sec, key, sub", [("model", "f0", None), ("model", "f", "a"),
                                           ("plant", "rhs", "dq"), ("plant", "output", None),
                                           ("plant", "theta", "a")])
@pytest.mark.parametrize("text, what", [
    ("0*__import__('os').system('touch {marker}')", "not allowed: attribute access"),
    ("open('{marker}', 'w')", "not allowed: calling 'open'"),
    ("[1, 2]", "not allowed: a list"), ('Function("hh")(y)', "not allowed: calling a computed"),
    ("Integral(y, y)", "not allowed: calling 'Integral'"), ("lambda: 1", "not allowed: a lambda"),
    ("9**9**9", "not allowed: a power tower"),
    ("(q + dq + u + a0 + b0 + c0)**100", "expands to more than"),
])
def test_every_expression_field_refuses_attacks(tmp_path, capsys, sec, key, sub, text, what):
    marker = tmp_path / "pwned"
    doc = copy.deepcopy(GOOD)
    if sub is None:
        doc[sec][key] = text.format(marker=marker)
    else:
        doc[sec][key][sub] = text.format(marker=marker)
    _cli_refuses(_write(tmp_path, doc), capsys, "case.toml", f"[{sec}]", what)
    assert not marker.exists()


def test_the_example_still_loads():
    sc = load_scenario(EXAMPLE)
    assert sc.name == "pendulum" and "a0" in sc.param_names
