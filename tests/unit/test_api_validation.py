"""Wrong types, shapes and lengths in the public API raise AdaptctlError, never a bare
ValueError / TypeError / AttributeError, a segfault or a silently wrong run."""

import math

import numpy as np
import pytest

from adaptctl.components import (
    CertaintyEquivalenceController,
    Disturbance,
    HighGainObserver,
    LinearReferenceModel,
    Plant,
    ProjectionLaw,
    SineCommand,
    SinusoidReference,
)
from adaptctl.design import Box
from adaptctl.errors import AdaptctlError
from adaptctl.loops import KhalilLoop
from adaptctl.models.servo import _servo_output, _servo_rhs, servo_model
from adaptctl.scenarios import get
from adaptctl.sim import simulate

BOX = Box((-1.9, 1.1), (1.9, 2.9), ("a", "c"))


@pytest.fixture(scope="module")
def loop():
    return get("khalil-ex1-unknown").build({"T": "1"})[0].loop


CONSTRUCTORS = [
    lambda: HighGainObserver((1, 1), "0.01"),
    lambda: HighGainObserver(("a", "b"), 0.01),
    lambda: HighGainObserver((1, 1), 1e-300),
    lambda: get(None),
    lambda: get(42),
    lambda: ProjectionLaw(BOX, 0.1, (1.0, 2.0, 3.0), (0.0, 1.5)),
    lambda: ProjectionLaw(BOX, "0.1", 10.0, (0.0, 1.5)),
    lambda: ProjectionLaw("box", 0.1, 10.0, (0.0, 1.5)),
    lambda: ProjectionLaw(BOX, 0.1, 10.0, (0.0,)),
    lambda: SinusoidReference(1.0, math.nan),
    lambda: SineCommand("a"),
    lambda: LinearReferenceModel.second_order(0.7, -1.0, SineCommand()),
    lambda: LinearReferenceModel((1.4, 1.0), 1.0, "not a command"),
    lambda: Disturbance.sine(math.nan, 1.0, (0.0, 1.0)),
    lambda: Plant(states="xy", params={}, rhs=_servo_rhs, output=_servo_output),
    lambda: Plant(states=("y", "ydot"), params={"a": "1"}, rhs=_servo_rhs, output=_servo_output),
    lambda: Plant(states=("y", "ydot"), params={"a": 1.0}, rhs=lambda t: 0, output=_servo_output),
    lambda: CertaintyEquivalenceController("model", K=(1, 1), P=np.eye(2)),
    lambda: CertaintyEquivalenceController(servo_model(), K=(1, 1, 1), P=np.eye(2)),
    lambda: CertaintyEquivalenceController(servo_model(), K=(1, 1), P=np.eye(2), S="10"),
]


@pytest.mark.parametrize("make", CONSTRUCTORS, ids=range(len(CONSTRUCTORS)))
def test_constructors_refuse_bad_input_with_adaptctl_errors(make):
    with pytest.raises(AdaptctlError):
        make()


def test_khalil_loop_refuses_components_of_the_wrong_kind(loop):
    # the observer slot is checked by its role: a component writing e_hat from y_meas
    with pytest.raises(AdaptctlError, match="the observer must be a component"):
        KhalilLoop(loop.plant, loop.reference, None, loop.controller, loop.adaptation)
    with pytest.raises(AdaptctlError, match="must be a component of kind 'observer'"):
        KhalilLoop(loop.plant, loop.reference, loop.adaptation, loop.controller,
                   loop.adaptation)


@pytest.mark.parametrize("kwargs, message", [
    ({"x0": np.zeros(2)}, "state must have shape"),
    ({"x0": np.zeros(0)}, "state must have shape"),
    ({"params": np.zeros(3)}, "params must have shape"),
    ({"chunk": 0}, "chunk must be"),
    ({"rtol": -1.0}, "rtol must be"),
    ({"atol": math.nan}, "atol must be"),
    ({"h": 0.0}, "step h must be"),
    ({"method": 5}, "unknown method"),
    ({"max_wall": -1.0}, "max_wall must be"),
    ({"max_steps": 0}, "max_steps must be"),
    ({"max_steps": 10**400}, "max_steps must be"),  # too large for a float: no OverflowError
    ({"rtol": math.inf}, "rtol must be"),
    ({"dt_save": 10**400}, "dt_save must be"),
    ({"bounds": np.ones(3)}, "bounds must be"),
    ({"dt_save": 0.0}, "dt_save must be"),
    ({"record": ["nope"]}, "no state or signal 'nope'"),
    ({"record": 3}, "record"),
])
def test_simulate_refuses_bad_arguments(loop, kwargs, message):
    with pytest.raises(AdaptctlError, match=message):
        simulate(loop, 1.0, **kwargs)


@pytest.mark.parametrize("t_final", ["2", math.inf, -1.0, None, 10**400, np.float64("nan")])
def test_simulate_refuses_a_bad_horizon(loop, t_final):
    with pytest.raises(AdaptctlError):
        simulate(loop, t_final)


def test_a_remembered_save_grid_is_never_a_results_time_array(loop):
    """Runs on the same (t_final, dt_save) share one save grid; each result's ``t`` is its
    own copy, so writing into one result changes neither the grid nor a later run."""
    r1 = simulate(loop, 1.0, dt_save=0.1)
    r1.t[:] = -1.0
    r2 = simulate(loop, 1.0, dt_save=0.1)
    assert not np.shares_memory(r1.t, r2.t)
    assert np.allclose(r2.t, np.arange(11) * 0.1, rtol=0, atol=1e-15)
