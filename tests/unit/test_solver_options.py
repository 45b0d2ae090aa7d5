"""One SolverOptions value carries the integrator's settings, with one set of defaults, from
the scenario's set-up down to the driver (simulate and simulate_batch alike)."""

import numpy as np
import pytest

from adaptctl.errors import ParameterError
from adaptctl.scenarios import get
from adaptctl.sim import SolverOptions, simulate, simulate_batch


def test_simulate_and_the_batch_runner_share_their_defaults():
    # before, simulate defaulted to rodas4 and simulate_batch to dopri5
    setup, _ = get("khalil-ex1-unknown").build({"T": "2"})
    one = simulate(setup.loop, 2.0, dt_save=1e-2, record="none")
    batch = simulate_batch(setup.loop, 2.0, dt_save=1e-2, workers=1)
    assert one.stats["method"] == batch.stats["method"] == SolverOptions().method
    assert np.array_equal(one.final_state, batch.final_states[0])
    same = simulate(setup.loop, 2.0, dt_save=1e-2, record="none", options=SolverOptions())
    assert np.array_equal(one.final_state, same.final_state)


def test_a_keyword_replaces_its_field_of_the_options():
    setup, _ = get("khalil-ex1-unknown").build({"T": "1"})
    opts = SolverOptions(method="dopri5", rtol=1e-8, atol=1e-10)
    a = simulate(setup.loop, 1.0, options=opts, method="rodas5p")
    b = simulate(setup.loop, 1.0, method="rodas5p", rtol=1e-8, atol=1e-10)
    assert a.stats["method"] == "rodas5p" and np.array_equal(a.states, b.states)
    assert SolverOptions.of(opts, rtol=None) is opts  # None: not given


@pytest.mark.parametrize("field,value,words", [
    ("method", "rk45", "unknown method"), ("rtol", 0.0, "rtol must be"),
    ("atol", float("nan"), "atol must be"), ("h", -1e-3, "step h must be"),
    ("max_step", float("inf"), "max_step must be"), ("max_steps", 1.5, "an integer"),
    ("locate_switches", 1, "True or False")])
def test_a_bad_setting_is_refused_naming_it(field, value, words):
    with pytest.raises(ParameterError, match=words):
        SolverOptions(**{field: value})
    setup, _ = get("khalil-ex1-known-c").build({"T": "1"})
    with pytest.raises(ParameterError, match=words):
        simulate(setup.loop, 1.0, **{field: value})


def test_a_scenario_carries_its_settings_in_one_value():
    setup, _ = get("khalil-ex1-unknown").build({"method": "dopri5", "rtol": "1e-7",
                                                "locate_switches": "0"})
    assert setup.options == SolverOptions(method="dopri5", rtol=1e-7, atol=setup.atol,
                                          h=setup.h, locate_switches=False)
    res = get("khalil-ex1-unknown").simulate(setup)
    assert res.stats["method"] == "dopri5" and res.stats["switch_evaluations"] == 0
    with pytest.raises(ParameterError, match="no solver option"):
        SolverOptions.of(None, tolerance=1e-6)
