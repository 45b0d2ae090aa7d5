"""Declared time events (contract.TimeEvents): adaptive steps stop on the jumps of a held
input instead of failing across them, against a piecewise closed form."""

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pytest

from adaptctl.errors import ParameterError
from adaptctl.sim import ClosedLoop, simulate
from adaptctl.sim.contract import Call, Component, Declaration, ParamGroup, TimeEvents
from tests.unit.kernels_for_tests import held_square

RATE = 10.0


@dataclass(frozen=True)
class HeldSquare(Component):
    declare_events: bool = True
    name: str = "sq"
    kind = "system"

    def declare(self, context: Mapping) -> Declaration:
        return Declaration(
            states=("x",), x0=(0.0,), params=(ParamGroup("", ("rate",), (RATE,)),),
            calls=(Call(held_square, ("t", "x", "p", "dx")),),
            time_events=TimeEvents("rate") if self.declare_events else None)


def _exact(t):
    out = np.empty_like(t)
    xk, tk = 0.0, 0.0
    for i, ti in enumerate(t):
        while ti >= tk + 1 / RATE - 1e-12:  # advance whole intervals
            u = 1.0 if round(tk * RATE) % 2 == 0 else -1.0
            xk = u + (xk - u) * np.exp(-1 / RATE)
            tk += 1 / RATE
        u = 1.0 if round(tk * RATE) % 2 == 0 else -1.0
        out[i] = u + (xk - u) * np.exp(-(ti - tk))
    return out


T = np.linspace(0.0, 3.0, 301)


@pytest.mark.parametrize("method", ["dopri5", "rodas4", "rodas5p"])
def test_steps_stop_on_the_declared_jumps(method):
    loop = ClosedLoop((HeldSquare(),))
    res = simulate(loop, t_eval=T, method=method, rtol=1e-10, atol=1e-12)
    assert res.status == "ok"
    assert np.max(np.abs(res.states[:, 0] - _exact(T))) < 1e-8
    # without the declaration every jump costs rejected steps
    blind = simulate(ClosedLoop((HeldSquare(declare_events=False),)), t_eval=T,
                     method=method, rtol=1e-10, atol=1e-12)
    assert res.stats["rejected_steps"] <= 3
    assert blind.stats["rejected_steps"] > 5 * max(res.stats["rejected_steps"], 1)
    assert res.stats["rhs_evaluations"] < blind.stats["rhs_evaluations"]


@pytest.mark.parametrize("method", ["dopri5", "rodas4", "rodas5p"])
def test_results_do_not_depend_on_pauses(method, monkeypatch):
    """The driver pauses every few steps (progress, Ctrl-C); the PI memory, the sample and
    event indices travel in stats, and the FSAL stage is recomputed bit for bit."""
    import importlib

    S = importlib.import_module("adaptctl.sim.simulate")

    loop = ClosedLoop((HeldSquare(),))
    a = simulate(loop, t_eval=T, method=method, rtol=1e-8, atol=1e-10)
    monkeypatch.setattr(S, "FIRST_CALL_STEPS", 3)  # a pause every 3 step attempts ...
    monkeypatch.setattr(S, "CALL_SECONDS", 1e-12)  # ... and never more than 16
    b = simulate(loop, t_eval=T, method=method, rtol=1e-8, atol=1e-10)
    assert a.stats["steps"] > 16
    assert np.array_equal(a.states, b.states)


def test_events_name_the_components_parameters():
    with pytest.raises(ParameterError, match="not one of the component's parameters"):
        Declaration(params=(ParamGroup("", ("rate",), (1.0,)),),
                    time_events=TimeEvents("speed"))


def test_noise_with_an_adaptive_method_is_cheap_and_converged():
    """Example 1 with 1 kHz sensor noise: dopri5 stops on each hold instant, and agrees with
    RK4 at a step (1e-5) that divides the hold period."""
    from adaptctl.scenarios import get

    st, _ = get("khalil-ex1-unknown").build({"noise_std": 1e-3, "T": 3})
    rec = ["theta_hat.a", "theta_hat.c"]
    ref = simulate(st.loop, 3, dt_save=1e-3, method="rk4", h=1e-5, params=st.params,
                   record=rec)
    res = simulate(st.loop, 3, dt_save=1e-3, method="dopri5", rtol=1e-8, atol=1e-10,
                   params=st.params, record=rec)
    assert np.max(np.abs(res.states - ref.states)) < 1e-5
    assert res.stats["rejected_steps"] < 0.05 * res.stats["steps"]


@pytest.mark.parametrize("method", ["dopri5", "rodas4", "rodas5p"])
def test_a_paused_khalil_run_is_bit_identical(method, monkeypatch):
    """Example 1 (saturations, projection, peaking) paused every 3 step attempts."""
    import importlib

    from adaptctl.scenarios import get

    S = importlib.import_module("adaptctl.sim.simulate")
    st, _ = get("khalil-ex1-unknown").build({"T": 2})
    # chunk = 50: the calls' targets (where adaptive steps end) are every 50 save points,
    # the same however the run pauses in between
    a = simulate(st.loop, 2, dt_save=1e-2, method=method, params=st.params, chunk=50)
    monkeypatch.setattr(S, "FIRST_CALL_STEPS", 3)
    monkeypatch.setattr(S, "CALL_SECONDS", 1e-12)
    b = simulate(st.loop, 2, dt_save=1e-2, method=method, params=st.params, chunk=50)
    assert np.array_equal(a.states, b.states) and np.array_equal(a.signals, b.signals)
