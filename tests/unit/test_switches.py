"""Switching functions (contract item 14): declared kinks located by the adaptive driver.

Independent facts used here: the integral of a pulse known in closed form, the time of a
kink known in closed form, and a converged reference for Khalil's Example 1.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass

import numpy as np
import pytest
from numba import njit

from adaptctl.errors import ParameterError
from adaptctl.sim import (Call, ClosedLoop, Component, Declaration, ParamGroup, Signal,
                          Switches, simulate, simulate_batch)
from adaptctl.sim.simulate import SWITCH_GAP, switch_points
from adaptctl.sim.tableaus import METHODS

T_C, W = 0.5, 0.05  # the pulse f(t) = max(0, W^2 - (t - T_C)^2) on [T_C - W, T_C + W]


@njit(cache=True)
def _pulse_rhs(t, x, p, dx):
    # x' = max(0, w^2 - (t - tc)^2): zero but for a pulse of width 2 w around tc
    v = p[1] ** 2 - (t - p[0]) ** 2
    dx[0] = v if v > 0.0 else 0.0


@njit(cache=True)
def _pulse_switches(t, p, g):
    g[0] = p[1] ** 2 - (t - p[0]) ** 2


@njit(cache=True)
def _two_args(t, g):
    g[0] = t


@dataclass(frozen=True)
class Pulse(Component):
    """x' = rhs(t, x, p) with parameters tc, w, and the given switching functions."""

    name: str = "pulse"
    rhs: object = _pulse_rhs
    switches: Switches | None = Switches(_pulse_switches, ("t", "p"), 1)
    kind = "plant"

    def declare(self, context):
        return Declaration(
            states=("x",), x0=(0.0,),
            params=(ParamGroup("", ("tc", "w"), (T_C, W)),),
            signals=(Signal("xv", source="x[0]"),),
            calls=(Call(self.rhs, ("t", "x", "p", "dx")),),
            switches=self.switches)


def _run(loop, method="dopri5", **kw):
    # a first step of 1 s spans the pulse; placed around a test point of the method (below),
    # the pulse holds none of the method's stage nodes c, so the error estimate is exactly 0
    return simulate(loop, 2.0, dt_save=0.5, method=method, h=1.0, rtol=1e-6, atol=1e-9,
                    record="all", **kw)


def _at_test_point(method, w=W):
    """A pulse loop centred on the first interior test point of ``method``'s first step."""
    tc = float(switch_points(METHODS[method])[0])
    # no stage node inside the pulse: the test point alone can see it
    assert not np.any(np.abs(METHODS[method].c - tc) < w)
    loop = ClosedLoop((Pulse(),), feedback="state")
    return loop, loop.params(**{"pulse.tc": tc, "pulse.w": w})


def test_the_test_points_fill_the_gaps_between_stage_nodes():
    for name, tab in METHODS.items():
        if not tab.adaptive:
            continue
        nodes = np.unique(np.concatenate([[0.0, 1.0], tab.c, switch_points(tab)]))
        assert np.max(np.diff(nodes)) <= SWITCH_GAP + 1e-12, name
    np.testing.assert_allclose(switch_points(METHODS["dopri5"]), [0.55])


@pytest.mark.parametrize("method", ["dopri5", "rodas4", "rodas5p"])
def test_a_pulse_inside_one_step_is_found_and_integrated(method):
    loop, p = _at_test_point(method)
    exact = 4.0 * W**3 / 3.0  # the integral of w^2 - s^2 over [-w, w]
    res = _run(loop, method, params=p)
    assert res.status == "ok"
    assert res.stats["switches_located"] >= 2  # the pulse's start and end
    assert abs(res.final_state[0] - exact) <= 10 * 1e-9  # within ten atol
    # without the test the steps pass over the pulse unseen: it is lost whole
    off = _run(loop, method, locate_switches=False, params=p)
    assert off.stats["switches_located"] == 0 and off.stats["switch_evaluations"] == 0
    assert abs(off.final_state[0]) < 1e-3 * exact


def test_a_loop_without_switches_runs_as_before():
    plain = ClosedLoop((Pulse(switches=None),), feedback="state")
    a, b = _run(plain), _run(plain, locate_switches=False)
    assert a.stats["switch_evaluations"] == 0
    np.testing.assert_array_equal(a.states, b.states)
    assert "NSW = 0" in plain.source


def test_batch_runs_locate_like_simulate():
    # pulses of three widths around dopri5's test point 0.55 (one narrower than a quarter of
    # a step placed elsewhere in a gap could pass unseen: the test samples, it does not bound)
    loop, _ = _at_test_point("dopri5")
    ws = np.array([0.03, 0.04, 0.05])
    P = np.stack([loop.params(**{"pulse.tc": 0.55, "pulse.w": w}) for w in ws])
    b = simulate_batch(loop, 2.0, params=P, dt_save=0.5, method="dopri5", h=1.0, rtol=1e-6,
                       atol=1e-9)
    np.testing.assert_allclose(b.final_states[:, 0], 4.0 * ws**3 / 3.0, atol=1e-8, rtol=0)
    one = simulate(loop, 2.0, dt_save=0.5, method="dopri5", h=1.0, rtol=1e-6, atol=1e-9,
                   params=P[1], record="none")
    np.testing.assert_array_equal(b.final_states[1], one.final_state)


def test_results_do_not_depend_on_where_a_run_paused(monkeypatch):
    from adaptctl.scenarios import get

    sim_mod = importlib.import_module("adaptctl.sim.simulate")
    setup, _ = get("khalil-ex1-unknown").build({"T": 1.0})
    kw = dict(method="rodas5p", rtol=5e-7, atol=1e-7, dt_save=1e-2, record="all")
    ref = simulate(setup.loop, 1.0, **kw)
    assert ref.stats["switches_located"] > 5
    # a pause after every step attempt (and every located retry's attempt)
    monkeypatch.setattr(sim_mod, "FIRST_CALL_STEPS", 1)
    monkeypatch.setattr(sim_mod, "CALL_SECONDS", 0.0)
    paused = simulate(setup.loop, 1.0, **kw)
    np.testing.assert_array_equal(ref.states, paused.states)
    np.testing.assert_array_equal(ref.signals, paused.signals)
    assert ref.stats["switches_located"] == paused.stats["switches_located"]


def _example_1_errors(locate: bool) -> np.ndarray:
    """theta_hat errors of Rodas5P 5e-7/1e-7 from 12 initial steps (0.5-2 ms), Example 1
    at eps = 1e-2, against dopri5 at rtol 1e-12; every 0.1 ms over the peaking."""
    from adaptctl.scenarios import get

    setup, _ = get("khalil-ex1-unknown").build({"T": 1.0})
    loop = setup.loop
    grid = np.concatenate([np.arange(1000) * 1e-4, 0.1 + 0.01 * np.arange(91)])
    cols = ["theta_hat.a", "theta_hat.c"]
    ref = simulate(loop, 1.0, t_eval=grid, method="dopri5", rtol=1e-12, atol=1e-14,
                   record=cols, locate_switches=False)
    R = np.stack([ref.state(c) for c in cols], 1)
    errs = []
    for h0 in np.linspace(0.5e-3, 2e-3, 12):
        r = simulate(loop, 1.0, t_eval=grid, method="rodas5p", rtol=5e-7, atol=1e-7, h=h0,
                     record=cols, locate_switches=locate)
        errs.append(np.abs(np.stack([r.state(c) for c in cols], 1) - R).max())
    return np.array(errs)


def test_example_1_is_robust_to_the_step_sequence_with_the_switch_test():
    # the 0.35 ms pulse of phi_a at t = 0.036 s while a_hat rests on the projection band's
    # edge: steps that span it unseen lose a_hat's 3.8e-4 move (docs/integration.md)
    off = _example_1_errors(False)
    assert off.max() > 1e-4
    on = _example_1_errors(True)
    assert on.max() <= 1e-5, on


def test_switch_declarations_are_checked():
    with pytest.raises(ParameterError, match="n must be an integer"):
        Switches(_pulse_switches, ("t", "p"), 0)
    with pytest.raises(ParameterError, match="only reads"):
        Switches(_pulse_switches, ("t", "dx"), 1)
    with pytest.raises(ParameterError, match="must be a Switches"):
        Declaration(switches=object())

    with pytest.raises(ParameterError, match="takes 2 arguments"):
        ClosedLoop((Pulse(switches=Switches(_two_args, ("t", "p"), 1)),), feedback="state")
    with pytest.raises(ParameterError, match="reads signal 'nothing'"):
        ClosedLoop((Pulse(switches=Switches(_pulse_switches, ("t", "nothing"), 1)),),
                   feedback="state")
    with pytest.raises(ParameterError, match="locate_switches must be True or False"):
        simulate(ClosedLoop((Pulse(),), feedback="state"), 1.0, locate_switches="yes")


def test_the_scenario_parameter_turns_the_test_off():
    from adaptctl.scenarios import get

    sc = get("khalil-ex1-unknown")
    on, _ = sc.build({"T": 0.2})
    off, _ = sc.build({"T": 0.2, "locate_switches": "0"})
    assert on.locate_switches is True and off.locate_switches is False
    assert sc.simulate(on).stats["switches_located"] > 0
    res = sc.simulate(off)
    assert res.stats["switch_evaluations"] == 0 and res.status == "ok"


@njit(cache=True)
def _ts_switches(t, Ts, g):
    g[0] = t - Ts


@njit(cache=True)
def _bump_rhs(t, x, p, dx):
    v = p[1] ** 2 - (t - p[0]) ** 2
    dx[0] = 1e3 * v if v > 0.0 else 0.0


@njit(cache=True)
def _line_switches(t, p, g):
    g[0] = t - p[0] - 0.4 * p[1]  # a surface inside the bump, where the steps are hard


#: a bump of height 1e3 w^2 with a switching surface inside it
BUMP = Pulse(rhs=_bump_rhs, switches=Switches(_line_switches, ("t", "p"), 1))


@pytest.mark.parametrize("method", ["dopri5", "rodas5p"])
def test_a_rejected_retry_does_not_return_to_the_full_step(method):
    # the full attempt over the surface was accepted on a poor error estimate; its retry
    # fails: the step after it must not go back to the full attempt's proposal, which
    # crossed the surface again (measured: the one crossing located 12 times with dopri5
    # and 19 with Rodas5P that way, against 4 and 2)
    res = _run(ClosedLoop((BUMP,), feedback="state"), method)
    assert res.status == "ok"
    assert res.stats["switches_located"] <= 5, res.stats
    exact = 1e3 * 4.0 * W**3 / 3.0
    assert abs(res.final_state[0] - exact) <= 1e-4 * exact


def test_ts_in_a_switch_kernel_needs_a_sampling_period():
    with pytest.raises(ParameterError, match="'Ts' in a loop without a sampling period"):
        ClosedLoop((Pulse(switches=Switches(_ts_switches, ("t", "Ts"), 1)),), feedback="state")


def test_scenario_files_and_sweeps_take_the_setting():
    from pathlib import Path

    from adaptctl.scenarios.from_file import load_scenario
    from adaptctl.studies.sweep import sweep

    toml = Path(__file__).resolve().parents[2] / "examples" / "pendulum.toml"
    sc = load_scenario(toml)
    off, _ = sc.build({"T": 0.5, "locate_switches": "0"})
    assert off.locate_switches is False
    assert sc.simulate(off).stats["switch_evaluations"] == 0
    # a sweep over it runs each group with its own value
    res = sweep("khalil-ex1-unknown", grid={"locate_switches": [0, 1]},
                overrides={"T": 0.3}, progress=False)
    steps = res.table.column("steps").to_pylist()
    one = [_steps(v) for v in (0, 1)]
    assert steps == one


def _steps(v):
    from adaptctl.scenarios import get

    sc = get("khalil-ex1-unknown")
    setup, _ = sc.build({"T": 0.3, "locate_switches": v})
    return sc.simulate(setup, record="none").stats["steps"]


@njit(cache=True)
def _unit_rhs(t, x, p, dx):
    dx[0] = 1.0


@njit(cache=True)
def _fast_switches(t, p, g):
    g[0] = math.sin(1e4 * t)  # a sign change every 0.31 ms that changes nothing


#: x' = 1 with a switching function that changes sign every 0.31 ms
CHATTER = Pulse(rhs=_unit_rhs, switches=Switches(_fast_switches, ("t", "p"), 1))


def test_a_run_of_retries_ends():
    # switching functions that change sign at every step whatever the step (the rounding of
    # a state resting on a surface, here a fast oscillation): the retries stop after
    # SWITCH_ROW in a row, or the run would resolve every one of 6,400 changes
    from adaptctl.sim._driver import SWITCH_ROW

    res = simulate(ClosedLoop((CHATTER,), feedback="state"), 2.0, dt_save=0.5,
                   method="rodas5p", rtol=1e-6, atol=1e-9, record="all")
    assert res.status == "ok"
    assert res.stats["switches_located"] >= SWITCH_ROW
    # measured: 486 steps; 6363 with no end to the runs (every change located)
    assert res.stats["steps"] < 1500, res.stats
    np.testing.assert_allclose(res.final_state[0], 2.0, rtol=1e-12)
