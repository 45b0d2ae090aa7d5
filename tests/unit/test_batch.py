"""The batch runner: many parameter vectors, one compiled loop, all cores, reductions only."""

import numpy as np

from adaptctl.scenarios import get
from adaptctl.sim import simulate
from adaptctl.sim.batch import simulate_batch


def _draws(loop, R, seed=0):
    rng = np.random.default_rng(seed)
    a, c = rng.uniform(-1.9, 1.9, R), rng.uniform(1.1, 2.9, R)  # Omega of slide 33
    return np.array([loop.params(**{"plant.a": ai, "plant.c": ci}) for ai, ci in zip(a, c)])


def test_batch_equals_the_runs_one_by_one():
    setup, _ = get("khalil-ex1-unknown").build({})
    loop = setup.loop
    P = _draws(loop, 12)
    reds = loop.summary_reductions(20.0)
    b = simulate_batch(loop, 20.0, method="dopri5", params=P, reductions=reds, workers=2)
    assert np.all(b.ok) and b.final_states.shape == (12, loop.nx)
    for i in (0, 5, 11):
        one = simulate(loop, 20.0, dt_save=1e-2, method="dopri5", params=P[i], record="none",
                       reductions=reds)
        assert np.array_equal(one.final_state, b.final_states[i])
        assert all(one.reductions[k] == b.reductions[k][i] for k in one.reductions)
    # the final estimates follow each run's true (a, c): they are not one run repeated
    ia, ic = loop.state_index("theta_hat.a"), loop.state_index("theta_hat.c")
    true_a = P[:, loop.param_index("plant.a")]
    true_c = P[:, loop.param_index("plant.c")]
    assert np.corrcoef(b.final_states[:, ia], true_a)[0, 1] > 0.9
    assert np.corrcoef(b.final_states[:, ic], true_c)[0, 1] > 0.9


def test_recorded_trajectories_equal_each_run_and_stop_where_the_run_stopped():
    setup, _ = get("khalil-ex1-unknown").build({})
    loop = setup.loop
    P = _draws(loop, 3)
    P[1, loop.param_index("controller.S")] = 1e12  # no saturation: the peaking diverges
    P[1, loop.param_index("observer.eps")] = 1e-4
    b = simulate_batch(loop, 5.0, method="dopri5", params=P, dt_save=0.01, bounds=1e3,
                       workers=2,
                       record=("y", "theta_hat.c"))
    assert b.t.shape == (501,) and b.trajectories["y"].shape == (3, 501)
    assert list(b.ok) == [True, False, True]
    for i in (0, 2):
        one = simulate(loop, 5.0, dt_save=0.01, method="dopri5", params=P[i],
                       record=["y", "theta_hat.c"])
        assert np.array_equal(one.t, b.t)
        assert np.array_equal(one.signal("y"), b.trajectories["y"][i])
        assert np.array_equal(one.state("theta_hat.c"), b.trajectories["theta_hat.c"][i])
    y = b.trajectories["y"][1]  # the diverged run: its save points up to the stop, then NaN
    reached = np.isfinite(y)
    assert 0 < reached.sum() < 501 and np.all(reached[: reached.sum()])


def test_the_compiled_loop_over_runs_equals_simulate_and_hands_long_runs_over(monkeypatch):
    # the fast path (summary only): every run as simulate() makes it, bit for bit, also
    # with several driver calls per run; a run over the fast path's step budget is run
    # again on simulate()'s checked path, with the same numbers
    from adaptctl.sim import batch as B

    setup, _ = get("khalil-ex1-unknown").build({})
    loop = setup.loop
    P = _draws(loop, 5, seed=3)
    reds = loop.summary_reductions(5.0)
    monkeypatch.setattr(B, "CHUNK", 70)  # 501 save points: 8 driver calls a run
    kw = dict(params=P, dt_save=0.01, method="rodas4", workers=2, reductions=reds)
    fast = simulate_batch(loop, 5.0, **kw)
    calls = []
    orig = B.run_compiled
    monkeypatch.setattr(B, "run_compiled", lambda *a, **k: calls.append(1) or orig(*a, **k))
    monkeypatch.setattr(B, "FAST_CALL_STEPS", 10)  # every run pauses: the checked path
    slow = simulate_batch(loop, 5.0, **kw)
    assert len(calls) == 5
    for i in range(5):
        one = simulate(loop, 5.0, dt_save=0.01, method="rodas4", params=P[i], record="none",
                       reductions=reds, chunk=70)
        for b in (fast, slow):
            assert b.status[i] == "ok" and b.messages[i] == one.message
            assert np.array_equal(one.final_state, b.final_states[i])
            assert all(one.reductions[k] == b.reductions[k][i] for k in one.reductions)
            assert one.stats["steps"] == b.stats["steps"][i]


def test_a_diverging_run_is_recorded_and_the_others_go_on():
    setup, _ = get("khalil-ex1-unknown").build({})
    loop = setup.loop
    P = _draws(loop, 4)
    P[2, loop.param_index("controller.S")] = 1e12  # no saturation: the peaking reaches the plant
    P[2, loop.param_index("observer.eps")] = 1e-4
    b = simulate_batch(loop, 5.0, method="dopri5", params=P, bounds=1e3, workers=2)
    assert list(b.ok) == [True, True, False, True]
    assert b.status[2] == "bound" and "left its bound" in b.messages[2]
    assert np.all(np.isfinite(b.final_states[[0, 1, 3]]))


def test_initial_states_may_vary_instead_of_parameters():
    setup, _ = get("khalil-ex1-known-c").build({})
    loop = setup.loop
    X0 = np.array([loop.initial_state(**{"plant.y": y}) for y in (0.0, 0.5, 1.0)])
    b = simulate_batch(loop, 2.0, method="dopri5", x0=X0, workers=1)
    assert np.all(b.ok) and len(set(b.final_states[:, 0])) == 3
