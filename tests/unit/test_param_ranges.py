"""Every name ``--set`` accepts is listed by ``adaptctl params``, and the loop parameters
set by name are checked against the ranges their components declare (issue 27, item 4).

Completeness both ways, for every registered scenario and ``examples/pendulum.toml``: each
listed name is accepted by ``--set NAME=<its default>``; and the names the machinery
accepts (the scenario's parameters, the alias table, the built loops' parameter names) are
all listed, while a name that is not listed is refused.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from adaptctl.cli import main
from adaptctl.errors import ParameterError
from adaptctl.scenarios import SCENARIOS, get
from adaptctl.scenarios.base import LOOP_ALIASES
from adaptctl.scenarios.settable import settable
from adaptctl.sim.contract import NONNEGATIVE, POSITIVE, ParamGroup, ParamRange

PENDULUM = str(Path(__file__).resolve().parents[2] / "examples" / "pendulum.toml")
ALL = list(SCENARIOS) + [PENDULUM]


def _text(v):
    return v if isinstance(v, str) else repr(v)


def _machinery_names(sc) -> set[str]:
    """What build() accepts, read from the machinery: the scenario's parameters, the
    aliases whose target the loop has, the loops' parameter names (continuous and, where
    the scenario has one, sampled)."""
    setup, _ = sc.build({})
    names = set(setup.loop.param_names)
    try:
        names |= set(sc.build({"Ts": "0.001"})[0].loop.param_names)
    except ParameterError:  # no sampled-data mode (the sliding loops)
        pass
    return set(sc.param_names) | {a for a, t in LOOP_ALIASES.items() if t in names} | names


@pytest.mark.parametrize("name", ALL, ids=lambda n: Path(n).stem)
def test_params_lists_exactly_what_set_accepts(name):
    sc = get(name)
    entries = settable(sc)
    listed = [e.name for e in entries]
    assert len(listed) == len(set(listed))
    assert set(listed) == _machinery_names(sc)
    base = {"T": "0.01"}
    for e in entries:  # the design path, one name at a time
        if e.group != "loop":
            sc.build({**base, e.name: _text(e.default)})
    loop_entries = [e for e in entries if e.group == "loop"]
    for needs in {tuple(sorted((e.needs or {}).items())) for e in loop_entries}:
        over = {e.name: _text(e.default) for e in loop_entries
                if tuple(sorted((e.needs or {}).items())) == needs}
        setup, _ = sc.build({**base, **{k: str(v) for k, v in needs}, **over})
        p = setup.params
        for k, v in over.items():  # each set to its listed default, unchanged
            assert p[setup.loop.param_index(k)] == float(v), k
    for bad in ("nope", "observer.nope", listed[-1] + "x", "plant.a.b"):
        assert bad not in listed
        with pytest.raises(ParameterError):
            sc.build({**base, bad: "1"})


def test_params_cli_groups_and_ranges(capsys):
    assert main(["params", "khalil-ex1-unknown"]) == 0
    out = capsys.readouterr().out
    for title in ("scenario parameters", "sampling and noise", "integrator",
                  "loop parameters component.name"):
        assert title in out
    lines = {ln.split()[0]: ln for ln in out.splitlines() if ln.startswith("    ")}
    assert "noise_std" in lines and "noise_std >= 0" in lines["noise_std"]
    assert "observer.eps >= 1e-12" in lines["observer.eps"]
    assert "observer.alpha_1 > 0" in lines["observer.alpha_1"]
    assert "law.lo.a < law.hi.a" in lines["law.lo.a"]
    assert "controller.S > 0" in lines["controller.S"]
    assert "one of rodas4, rodas5p, dopri5, rk4" in lines["method"]
    assert set(lines) == {e.name for e in settable(get("khalil-ex1-unknown"))}


def test_param_range_text_and_check():
    r = ParamRange(lo=0.0, hi=2.0**31, hi_open=True, integer=True)
    assert r.text("seed") == "0 <= seed < 2.14748e+09, a whole number"
    assert r.contains(3) and not r.contains(3.5) and not r.contains(2.0**31)
    assert POSITIVE.text("eps") == "eps > 0" and NONNEGATIVE.text("d") == "d >= 0"
    assert not POSITIVE.contains(0.0) and NONNEGATIVE.contains(0.0)
    assert not NONNEGATIVE.contains(float("nan")) and not POSITIVE.contains(float("inf"))
    with pytest.raises(ParameterError, match=r"x = -1 is out of range: need x > 0"):
        POSITIVE.check("x", -1)
    with pytest.raises(ParameterError, match="must name one of its parameters"):
        ParamGroup("", ("a",), (1.0,), ranges={"b": POSITIVE})
    with pytest.raises(ParameterError, match="ordered pair"):
        ParamGroup("", ("a",), (1.0,), ordered=(("a", "b"),))


@pytest.fixture(scope="module")
def ex1():
    return get("khalil-ex1-unknown").build({})[0]


@pytest.mark.parametrize("name,value,needle", [
    ("observer.eps", -1.0, "observer.eps = -1 is out of range: need observer.eps >= 1e-12"),
    ("observer.alpha_2", 0.0, "observer.alpha_2 > 0"),
    ("controller.S.c", -3.0, "controller.S.c > 0"),
    ("law.gamma.a", 0.0, "law.gamma.a > 0"),
    ("law.delta.c", -0.1, "law.delta.c > 0"),
    ("noise.rate", 0.0, "noise.rate > 0"),
    ("noise.seed", 1.5, "a whole number"),
    ("disturbance.gain", -1.0, "disturbance.gain >= 0"),
    ("law.lo.c", 2.9, "law.lo.c = 2.9 and law.hi.c = 2.9 leave an empty set"),
    ("law.hi.a", -2.0, "need law.lo.a < law.hi.a"),
])
def test_loop_params_refuses_values_outside_the_declared_range(ex1, name, value, needle):
    loop = ex1.loop
    with pytest.raises(ParameterError, match=needle.replace("(", r"\(")) as info:
        loop.params(loop.param_vector(), **{name: value})
    assert "declared by" in info.value.hint or "empty set" in info.value.message
    loop.params(**{name: loop.param_vector()[loop.param_index(name)]})  # the default: fine


def test_every_scenarios_defaults_lie_in_their_declared_ranges():
    for name in ALL:
        setup, _ = get(name).build({})
        loop = setup.loop
        loop.check_param_values(loop.param_vector(), loop.param_names)  # raises if not


def test_set_out_of_range_is_exit_2_before_anything_compiles(capsys, monkeypatch):
    from adaptctl.sim.closed_loop import ClosedLoop

    def refuse(self):
        raise AssertionError("compiled")

    monkeypatch.setattr(ClosedLoop, "compile", refuse)
    assert main(["run", "khalil-ex1-unknown", "--quiet", "--set", "observer.eps=-1"]) == 2
    err = capsys.readouterr().err
    assert "error: observer.eps = -1 is out of range: need observer.eps >= 1e-12" in err
    assert "Traceback" not in err


def test_sweep_refuses_a_dotted_value_out_of_range():
    from adaptctl.studies.sweep import sweep

    sc = get("khalil-ex1-unknown")
    with pytest.raises(ParameterError, match=r"--grid observer.eps: observer.eps = -1 is out "
                       r"of range: need observer.eps >= 1e-12"):
        sweep(sc, grid={"observer.eps": [0.01, -1.0]}, overrides={"T": 0.05}, progress=False)
    with pytest.raises(ParameterError, match=r"noise.rate > 0"):
        sweep(sc, grid={"noise_rate": [0.0]}, overrides={"T": 0.05}, progress=False)
    # a bound against the other one: that row refused (invalid), the others run
    res = sweep(sc, grid={"law.lo.a": [-1.9, 3.0]}, overrides={"T": 0.05}, progress=False)
    rows = res.table.to_pylist()
    assert [r["status"] for r in rows][1] == "invalid" and rows[0]["status"] == "ok"
    assert "empty set" in rows[1]["message"]
    assert np.isclose(rows[0]["law.lo.a"], -1.9)


# -- initial states outside the design's sets (issue 27, item 4.3) ----------------------

def _outside_file(tmp_path) -> str:
    text = Path(PENDULUM).read_text()
    # the pendulum at rest with the reference: e(0) = (0.3 - 0, 0 - y_r'(0)); y_r'(0) = 1.72
    text = text.replace("E0 = [0.5, 0.5]", "E0 = [0.1, 2.0]")
    path = tmp_path / "outside.toml"
    path.write_text(text)
    return str(path)


def test_initial_error_outside_e0_warns_with_the_numbers(tmp_path, capsys):
    from adaptctl.scenarios.initial import initial_findings

    path = _outside_file(tmp_path)
    setup, _ = get(path).build({"T": "0.01"})
    (f,) = initial_findings(setup)
    # e(0) = (q(0) - y_r(0), q'(0) - y_r'(0)) = (0.3, -(0.8 * 1 + 0.4 * 2.3))
    assert np.allclose(f.value, (0.3, -1.72)) and f.what == "e(0)"
    assert main(["run", path, "--quiet", "--set", "T=0.01"]) == 0
    err = capsys.readouterr().err
    assert "warning: initial tracking error e(0) = [0.3, -1.72]" in err
    assert "E0 = {|e_i| <= [0.1, 2]}" in err and "|e_1(0)| = 0.3 > 0.1" in err
    assert main(["run", path, "--quiet", "--strict", "--set", "T=0.01"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: initial tracking error e(0) = [0.3, -1.72]")
    assert main(["sweep", path, "--quiet", "--strict", "--set", "T=0.01", "--grid", "eps=0.01",
                 "--out", str(tmp_path / "s")]) == 2
    assert not (tmp_path / "s" / "study.json").exists()


def test_initial_estimate_outside_omega_warns(capsys):
    argv = ["run", "khalil-ex1-unknown", "--quiet", "--set", "T=0.01", "--set", "law.lo.a=0.5"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert ("warning: initial estimate theta_hat.a(0) = 0 lies outside Omega: "
            "[law.lo.a, law.hi.a] = [0.5, 1.9]") in err
    assert main(argv + ["--strict"]) == 2


def test_a_builtin_scenarios_defaults_start_inside(capsys):
    from adaptctl.scenarios.initial import initial_findings

    assert initial_findings(get("khalil-ex1-unknown").build({})[0]) == []
    assert main(["run", "khalil-ex1-unknown", "--quiet", "--strict", "--set", "T=0.01"]) == 0
    assert "warning" not in capsys.readouterr().err
