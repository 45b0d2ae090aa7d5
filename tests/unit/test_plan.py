"""The wiring pass's result is a plain value: it pickles and compares, holds no compiled
object, prints as the architecture document's table, and a printer turns it into the same
source in any process."""

import dataclasses
import pickle
import subprocess
import sys

import numpy as np

from adaptctl.scenarios import get
from adaptctl.sim.kernels import KernelRef
from adaptctl.sim.plan import Plan
from adaptctl.sim.printers import numba_glue

PLAIN = (str, int, float, bool, type(None), KernelRef)


def _walk(obj, path="plan"):
    """Every leaf of ``obj`` with its path; fails on anything but plain data."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            yield from _walk(getattr(obj, f.name), f"{path}.{f.name}")
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from _walk(k, f"{path}[key]")
            yield from _walk(v, f"{path}[{k!r}]")
    elif isinstance(obj, (tuple, list, frozenset, set)):
        for i, v in enumerate(obj):
            yield from _walk(v, f"{path}[{i}]")
    else:
        yield path, obj


def test_the_plan_is_plain_data_that_pickles_and_compares():
    setup, _ = get("khalil-ex2").build({"Ts": "0.01"})  # sample calls, switches, events
    plan = setup.loop.engine.plan
    bad = [(p, type(v).__name__) for p, v in _walk(plan) if not isinstance(v, PLAIN)]
    assert bad == []
    again = pickle.loads(pickle.dumps(plan))
    assert isinstance(again, Plan) and again == plan
    assert numba_glue(again) == numba_glue(plan)
    assert plan.sample_calls and plan.nsw > 0 and plan.ts_index >= 0


def test_the_plan_prints_as_the_architecture_table(scenario_setup):
    plan = scenario_setup("khalil-ex1-unknown").loop.engine.plan
    text = str(plan)
    assert "| component | kind | reads | writes | states | parameters |" in text
    assert "| `observer` (HighGainObserver) | observer | y_meas, yr | e_hat | x[4:6] |" in text
    assert "| `law` (ProjectionLaw) | law | phi_s | theta_hat | x[6:8] |" in text
    # every call with its resolved arguments and the glue functions that run it
    assert "[DE  ]  observer: adaptctl.components.observer._hgo_tracking_rhs(x[4:6], sig[7]" in text
    assert "g[3:9] law: adaptctl.components.adaptation._proj_switches(" in text


CODE = """
import pickle, sys
from adaptctl.sim.printers import numba_glue
from adaptctl.sim import codegen
plan = pickle.loads(sys.stdin.buffer.read())
print(codegen.build_source(*numba_glue(plan))[0])
"""


def test_a_plan_prints_the_same_source_in_another_process(scenario_setup):
    eng = scenario_setup("khalil-ex1-unknown").loop.engine
    out = subprocess.run([sys.executable, "-c", CODE], input=pickle.dumps(eng.plan),
                         capture_output=True, check=True).stdout.decode().strip()
    assert out == eng.key


def test_layout_views_of_the_plan_agree_with_the_loop(scenario_setup):
    eng = scenario_setup("khalil-flexjoint").loop.engine
    plan = eng.plan
    assert plan.state_names == eng.state_names and plan.param_names == eng.param_names
    assert np.array_equal(np.array(plan.param_defaults), eng.param_vector())
    for name, (a, b) in plan.x_ranges.items():
        assert eng.state_slice(name) == slice(a, b)
    # the calls that read no state are exactly those the Jacobian columns reuse
    free = {c.kernel.name for c in plan.calls if c.state_free}
    assert free and all("deriv" in c.functions for c in plan.calls if c.state_free)
