"""Named parameters (Python and --set), a study on one built loop, summary-only recording, stalls."""

import numpy as np
import pytest

from adaptctl.cli import main
from adaptctl.errors import ParameterError
from adaptctl.scenarios import get
from adaptctl.sim import Reduction, simulate
from adaptctl.studies.epsilon import _run_point


def test_loop_parameter_from_set_equals_the_scenario_parameter():
    sc = get("khalil-ex1-unknown")
    a, _, _ = sc.run({"eps": "0.005", "T": "3"})
    b, setup, values = sc.run({"observer.eps": "0.005", "T": "3"})
    assert values["observer.eps"] == 0.005
    assert setup.params[setup.loop.param_index("observer.eps")] == 0.005
    assert np.array_equal(a.states, b.states) and np.array_equal(a.signals, b.signals)


def test_unknown_loop_parameter_is_refused_with_suggestions(capsys):
    assert main(["run", "khalil-ex1-unknown", "--set", "observer.esp=0.01", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no parameter 'observer.esp'" in err and "did you mean: observer.eps" in err
    assert main(["params", "khalil-ex1-unknown", "--loop"]) == 0
    assert "observer.eps" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["khalil-ex1-unknown", "khalil-ex2"])
def test_study_point_on_one_loop_equals_a_rebuilt_run(name):
    sc = get(name)
    base = sc.resolve({"T": "3"})
    built = {}
    for eps, d in [(0.02, 0.0), (0.005, 0.1)]:
        for fb in ("output", "state"):
            fast = _run_point(sc, base, eps, d, fb, built)
            slow = _run_point(sc, base, eps, d, fb)  # rebuilds the scenario
            assert np.array_equal(fast.states, slow.states), (eps, d, fb)
            assert np.array_equal(fast.signals, slow.signals), (eps, d, fb)
    assert set(built) == {"output", "state"}  # one loop per feedback mode, reused


def test_summary_only_run_equals_reductions_of_the_recorded_run():
    setup, _ = get("khalil-ex1-unknown").build({"T": "20"})
    loop = setup.loop
    reds = loop.summary_reductions(20.0) + (
        Reduction("iae", "integral_abs", "y", "yr"), Reduction("max_c", "max", "theta_hat.c"),
        Reduction("min_u", "min", "u"), Reduction("final_a", "final", "theta_hat.a"),
        # the true a from the run's parameter array, the true c as a constant offset
        Reduction("err_a", "final", "theta_hat.a", "plant.a"),
        Reduction("conv_a", "last_outside", "theta_hat.a", "plant.a", tol=0.1),
        Reduction("conv_c", "last_outside", "theta_hat.c", tol=0.1, offset=2.0),
        Reduction("inside", "last_outside", "y", "yr", tol=1e9, t0=5.0),
        Reduction("e2_late", "integral_square", "y", "yr", t0=10.0))
    full = simulate(loop, 20.0, dt_save=1e-3, method="dopri5", reductions=reds)
    summ = simulate(loop, 20.0, dt_save=1e-3, method="dopri5", record="none", reductions=reds)
    assert summ.states.shape == (1, loop.nx) and summ.t[-1] == 20.0
    assert np.array_equal(summ.final_state, full.final_state)
    assert full.reductions == summ.reductions  # same samples, same order: bit for bit
    t, e, u = full.t, full.tracking_error, full.signal("u")
    w = t >= 10.0
    r = summ.reductions
    assert r["rms_e"] == pytest.approx(np.sqrt(np.mean(e[w] ** 2)), rel=1e-12)
    assert r["max_abs_e"] == np.max(np.abs(e[w]))
    assert r["max_abs_u"] == np.max(np.abs(u))
    assert r["min_u"] == np.min(u)
    assert r["max_c"] == np.max(full.state("theta_hat.c"))
    assert r["final_a"] == full.state("theta_hat.a")[-1]
    assert r["iae"] == pytest.approx(np.sum(np.abs(e[1:]) * np.diff(t)), rel=1e-12)
    sat = (full.signal("psi") != full.signal("psi_s"))[1:]
    assert r["time_saturated"] == pytest.approx(np.sum(np.diff(t)[sat]), rel=1e-12)
    assert 0.05 < r["time_saturated"] < 1.0  # u saturates during the peaking only (slide 35)
    assert summ.estimates["c"][-1] == full.estimates["c"][-1]
    # the issue-12 metrics, against numpy on the recorded trajectory
    dt = np.diff(t)
    assert r["integral_abs_error"] == r["iae"]
    assert r["peak_error"] == np.max(np.abs(e))
    assert r["control_energy"] == pytest.approx(np.sum(u[1:] ** 2 * dt), rel=1e-12)
    assert r["e2_late"] == pytest.approx(np.sum((e[1:] ** 2 * dt)[t[1:] >= 10.0]), rel=1e-12)

    def last_outside(v, tol):
        out = np.flatnonzero(~(np.abs(v) <= tol))
        return t[out[-1]] if out.size else t[0]

    assert r["settling_time"] == last_outside(e, 0.05)
    assert 0.5 < r["settling_time"] < 20.0  # leaves the band after the peaking, settles
    for i in (1, 2):
        assert r[f"peak_e_hat.{i}"] == np.max(np.abs(full.state(f"e_hat.{i}")))
    assert r["peak_e_hat.2"] > 5 * np.max(np.abs(full.signal("e.2")))  # peaking (slide 35)
    a_hat, c_hat = full.state("theta_hat.a"), full.state("theta_hat.c")
    assert setup.theta_true == {"a": -1.0, "c": 2.0}
    assert r["err_a"] == a_hat[-1] - (-1.0)
    assert r["conv_a"] == last_outside(a_hat + 1.0, 0.1)
    assert r["conv_c"] == last_outside(c_hat - 2.0, 0.1)
    assert 0.0 < r["conv_a"] and 0.0 < r["conv_c"]
    assert r["inside"] == 5.0  # never outside: the window's first save time
    with pytest.raises(ParameterError, match="tol > 0"):
        Reduction("x", "last_outside", "y", "yr")
    with pytest.raises(ParameterError, match="last_outside only"):
        Reduction("x", "max_abs", "y", tol=0.1)
    with pytest.raises(ParameterError, match="no state or signal 'plant.b'"):
        simulate(loop, 1.0, record="none", reductions=(Reduction("x", "final", "y", "plant.b"),))


def test_recording_chosen_columns_only():
    setup, _ = get("khalil-ex1-unknown").build({"T": "2"})
    res = simulate(setup.loop, 2.0, dt_save=0.01, record=["y", "theta_hat.a"])
    assert res.state_names == ("theta_hat.a",) and res.signal_names == ("y",)
    full = simulate(setup.loop, 2.0, dt_save=0.01)
    assert np.array_equal(res.signal("y"), full.signal("y"))
    with pytest.raises(Exception, match="not recorded"):
        res.state("theta_hat.c")


def test_memory_budget_refuses_a_huge_save_grid():
    setup, _ = get("khalil-ex1-unknown").build({})
    with pytest.raises(Exception, match=r"would need .* GiB"):
        simulate(setup.loop, 50.0, dt_save=1e-9)


def test_a_collapsed_step_stops_with_a_message_instead_of_running_for_hours():
    # Example 2 with the saturation removed and y(0) = 3 (a case from the hardening issue):
    # theta_hat's vector field switches sign on a surface the solution then slides on; the
    # explicit pair collapses its step there (Rodas4, L-stable, slides through it)
    sc = get("khalil-ex2")
    res, _, _ = sc.run({"y0": "3", "S": "1e9", "S1": "1e9", "method": "dopri5", "rtol": "1e-6"})
    assert res.status == "stalled"
    assert "step size collapsed" in res.message and "theta_hat.theta" in res.message
    assert res.t[-1] < 0.01 and np.all(np.isfinite(res.states))


def test_large_loops_record_the_contract_columns_by_default(monkeypatch):
    from adaptctl.sim import ClosedLoop

    setup, _ = get("khalil-ex1-unknown").build({"T": "1"})
    small = simulate(setup.loop, 1.0, dt_save=0.01)
    assert set(setup.loop.signal_names) <= set(small.signal_names) | set(small.aliases)
    monkeypatch.setattr(ClosedLoop, "RECORD_ALL_UP_TO", 0)  # as if it had hundreds of weights
    big = simulate(setup.loop, 1.0, dt_save=0.01)
    recorded = set(big.signal_names) | set(big.aliases)
    assert {"y", "yr", "u", "v", "psi", "psi_s", "e.1", "e.2", "d"} <= recorded
    assert "phi.a" not in recorded and "X.d0" not in recorded
    assert big.state_names == setup.loop.state_names
    assert np.array_equal(big.signal("u"), small.signal("u"))


def test_a_run_calls_the_driver_with_the_types_it_was_warmed_up_with():
    """The one driver has one signature for every method, loop and recording: no run
    compiles a second specialisation (which would cost a whole compile of the driver)."""
    from adaptctl.sim import _driver

    setup, _ = get("khalil-ex1-unknown").build({"T": "1"})
    sampled, _ = get("khalil-ex2").build({"T": "1", "Ts": "0.01"})
    for loop in (setup.loop, sampled.loop):
        for kw in ({}, {"method": "dopri5"}, {"method": "rk4"}, {"method": "rodas5p"},
                   {"record": "none", "reductions": (Reduction("m", "max_abs", "u"),)},
                   {"t_eval": np.linspace(0, 1, 11)[::2]}):
            simulate(loop, 1.0, **kw)
    assert len(_driver._segment.signatures) == 1


@pytest.mark.parametrize("method", ["dopri5", "rodas4", "rk4"])
def test_a_run_that_keeps_nothing_skips_the_save_points_and_ends_where_a_full_run_does(method):
    # record="none" without reductions: the save points need no interpolation and no
    # signals (the driver skips them), and the steps, hence the end, are the full run's
    setup, _ = get("khalil-ex1-unknown").build({"T": "5"})
    full = simulate(setup.loop, 5.0, dt_save=1e-3, method=method)
    bare = simulate(setup.loop, 5.0, dt_save=1e-3, method=method, record="none")
    assert np.array_equal(bare.final_state, full.final_state)
    assert bare.stats["rhs_evaluations"] == full.stats["rhs_evaluations"]
    for lab in ("u", "psi", "e.1", "yr"):
        assert bare.signal(lab)[-1] == full.signal(lab)[-1]
