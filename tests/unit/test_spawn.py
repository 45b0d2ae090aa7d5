"""A pickled closed loop simulates in a fresh (spawned) process, bit for bit.

Kernels travel by reference (module and name); the SymPy-generated modules of Example 2,
the flexible joint and the scenario files travel with their source and are rebuilt in the
child's own cache under the same content key, so both processes run the same machine code.
"""

import multiprocessing as mp
import pickle
from pathlib import Path

import numpy as np
import pytest

from adaptctl.scenarios import get, names
from adaptctl.sim import simulate

PENDULUM = str(Path(__file__).resolve().parents[2] / "examples" / "pendulum.toml")
# Every scenario in every feedback mode it has (the sliding loops run in output feedback
# only), and a scenario file: a new loop compiles in 1-3 s since the engine became a
# pipeline (it was ~20 s a case, and the test ran seven).
CASES = ([(n, fb) for n in names() for fb in ("output", "state")
          if not (n.startswith("sliding") and fb == "state")] + [(PENDULUM, "output")])
assert {n for n, _ in CASES} - {PENDULUM} <= set(names())


def _run(loop, method, h):
    res = simulate(loop, 1.0, dt_save=0.01, method=method, h=h)
    return res.status, res.states, res.signals, loop.key


def _run_pickled(blob, method, h):
    return _run(pickle.loads(blob), method, h)


@pytest.fixture(scope="module")
def pool():
    with mp.get_context("spawn").Pool(1) as p:
        yield p


#: the approximation scenarios with the 40 weights their other tests compile (not 100)
SMALL = {"farrell-polycarpou": {"N": "40"}, "seshagiri-khalil": {"N": "40"}}


@pytest.mark.parametrize("name, feedback", CASES)
def test_pickled_loop_simulates_identically_in_a_spawned_process(pool, name, feedback):
    setup, _ = get(name).build({"T": "1", **SMALL.get(name, {})}, feedback)
    blob = pickle.dumps(setup.loop)
    status, X, S, key = pool.apply(_run_pickled, (blob, setup.method, setup.h))
    here = _run(setup.loop, setup.method, setup.h)
    assert status == here[0] == "ok"
    assert key == here[3]  # same generated module, found by its content key
    assert np.array_equal(X, here[1]) and np.array_equal(S, here[2])


def test_pickle_round_trip_keeps_structure_and_names():
    setup, _ = get("khalil-ex1-unknown").build({})
    loop = pickle.loads(pickle.dumps(setup.loop))
    assert loop.key == setup.loop.key
    assert loop.param_names == setup.loop.param_names
    assert np.array_equal(loop.param_vector(), setup.loop.param_vector())
    assert loop.compile() is setup.loop.compile()
