"""Assemblies take any component that fills a slot's role, checked by declaration: an
extended high-gain observer written outside the package (n + 1 states, its own state
names) runs in the Example 1 scenario through simulate, trajectory.csv, the command line
and a 20-run sweep, and the result's views follow the roles."""

import json
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import pytest

from adaptctl import io
from adaptctl.errors import ParameterError
from adaptctl.scenarios import get
from adaptctl.sim import simulate
from adaptctl.sim.contract import Call, Component, Declaration, Signal
from adaptctl.studies.sweep import sweep
from tests.unit.own_components import EXTENDED, ExtendedObserver, extended_hgo_rhs

SC = "khalil-ex1-unknown"


def test_an_extended_observer_runs_in_the_scenario_and_its_views_follow():
    setup, _ = get(SC).build({"T": "20"}, observer=EXTENDED)
    loop = setup.loop
    assert loop.engine.component("observer") is not None
    assert "sigma_hat" in loop.state_names and "e_hat.1" not in loop.state_names
    res = simulate(loop, 20.0, dt_save=0.01)
    assert res.ok
    # the views are the roles': the observer's e_hat is its xh.1, xh.2
    assert res.views["observer"] == ("xh.1", "xh.2")
    assert np.array_equal(res.e_hat, np.column_stack([res.state("xh.1"), res.state("xh.2")]))
    # the extended observer recovers e = y - y_r (fast, after the peaking)
    late = res.t > 5
    assert np.max(np.abs(res.e_hat[late, 0] - res.tracking_error[late])) < 1e-3
    # and the adaptive loop still tracks and estimates (a = -1, c = 2)
    assert abs(res.estimates["c"][-1] - 2.0) < 0.3
    assert np.sqrt(np.mean(res.tracking_error[res.t > 15] ** 2)) < 0.02


def test_trajectory_csv_has_the_contract_columns_from_the_views(tmp_path):
    setup, _ = get(SC).build({"T": "5"}, observer=EXTENDED)
    res = get(SC).simulate(setup)
    path = io.write_trajectory(res, tmp_path / "trajectory.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert header == ["t", "y", "yr", "u", "theta_hat.a", "theta_hat.c", "e_hat.1", "e_hat.2"]
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert np.allclose(data[:, 6], res.state("xh.1"), rtol=1e-9, atol=1e-12)
    assert np.allclose(data[:, 4], res.state("theta_hat.a"), rtol=1e-9, atol=1e-12)


def test_a_sweep_with_the_observer_equals_its_runs_one_by_one():
    sc = get(SC).with_components(observer=EXTENDED)
    res = sweep(sc, random={"a": "uniform(-1.9,1.9)", "c": "uniform(1.1,2.9)"}, n=20, seed=3,
                overrides={"T": "5", "dt_save": "0.01"}, progress=False)
    t = res.table.sort_by("run")
    assert t.num_rows == 20 and set(t.column("status").to_pylist()) == {"ok"}
    for r in (0, 7, 19):
        row = {k: t.column(k)[r].as_py() for k in ("a", "c", "theta_hat.a", "theta_hat.c")}
        setup, _ = get(SC).build({"T": "5", "dt_save": "0.01", "a": row["a"], "c": row["c"]},
                                 observer=EXTENDED)
        one = simulate(setup.loop, 5.0, options=setup.options, dt_save=0.01,
                       params=setup.params, record="none")
        assert one.final_state[setup.loop.state_index("theta_hat.a")] == row["theta_hat.a"]
        assert one.final_state[setup.loop.state_index("theta_hat.c")] == row["theta_hat.c"]


def test_the_command_line_takes_the_observer(tmp_path):
    out = tmp_path / "r"
    p = subprocess.run([sys.executable, "-m", "adaptctl", "run", SC, "--set", "T=5",
                        "--component", "observer=tests.unit.own_components:EXTENDED",
                        "--out", str(out), "--quiet"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["design"]["components"] == {"observer": "ExtendedObserver"}
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header.endswith("e_hat.1,e_hat.2")
    bad = subprocess.run([sys.executable, "-m", "adaptctl", "run", SC, "--component",
                          "observer=tests.unit.own_components:nothing_here"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert "not a Component" in bad.stderr


@dataclass(frozen=True)
class _Mute(Component):
    """An 'observer' that writes the wrong signal."""

    name: str = "observer"
    kind = "observer"

    def declare(self, context):
        return Declaration(states=("q",), x0=(0.0,), signals=(Signal("q_hat", source="x[0]"),),
                           calls=(Call(extended_hgo_rhs, ("x", "y_meas", "yr", "p", "dx")),))


def test_a_component_that_does_not_fill_the_role_is_refused_saying_what_it_needs():
    with pytest.raises(ParameterError, match="writes no signal 'e_hat'") as info:
        get(SC).build({}, observer=_Mute())
    assert "e_hat (2 entries) from y_meas" in info.value.hint
    with pytest.raises(ParameterError, match="writes 'e_hat' with 3 entries"):
        get(SC).build({}, observer=ExtendedObserver(alpha=(4.0, 6.0, 4.0, 1.0)))
    with pytest.raises(ParameterError, match="no slot 'observr'"):
        get(SC).build({}, observr=EXTENDED)
    # --set eps is observer.eps: the extended observer has an eps, so it is set there ...
    setup, _ = get(SC).build({"eps": "0.005"}, observer=EXTENDED)
    assert setup.params[setup.loop.param_index("observer.eps")] == 0.005
    # ... and a replaced observer without one refuses it instead of ignoring it
    with pytest.raises(ParameterError, match="does not have"):
        get(SC).build({"eps": "0.005"}, observer=_NoEps())


@dataclass(frozen=True)
class _NoEps(ExtendedObserver):
    """The extended observer with its eps named otherwise."""

    def declare(self, context):
        d = super().declare(context)
        from adaptctl.sim.contract import ParamGroup

        g = d.params[0]
        return Declaration(states=d.states, x0=d.x0, signals=d.signals, calls=d.calls,
                           params=(ParamGroup("", ("scale",) + g.names[1:], g.values),))
