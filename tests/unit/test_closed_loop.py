"""The compiled closed loop against the plain-Python transcription of slides 26-29."""

import subprocess
import sys

import numpy as np
import pytest

from adaptctl.errors import ParameterError
from adaptctl.scenarios import get
from adaptctl.scenarios.khalil_ex1 import python_closed_loop


@pytest.mark.parametrize("feedback", ["output", "state"])
def test_vector_field_equals_python_transcription(feedback):
    setup, values = get("khalil-ex1-unknown").build({}, feedback)
    rhs, u_of, _ = python_closed_loop(values, feedback)
    rng = np.random.default_rng(0)
    for _ in range(200):
        x = rng.normal(scale=[1, 1, 1, 1, 2, 20, 1, 0.5], size=8)
        x[7] += 2.0
        t = rng.uniform(0, 50)
        dx, sig = setup.loop.dynamics(t, x)
        assert np.allclose(dx, rhs(t, x), rtol=1e-12, atol=1e-12)
        assert sig["u"] == pytest.approx(u_of(t, x), rel=1e-12, abs=1e-12)


def test_output_feedback_controller_ignores_plant_derivative():
    """In output feedback, changing y' (unmeasured) changes nothing the controller computes."""
    setup, _ = get("khalil-ex1-unknown").build({}, "output")
    x = np.array([0.3, 0.1, 0.2, 0.0, 0.05, -0.4, 0.0, 2.0])
    x2 = x.copy()
    x2[1] = 7.0
    _, s1 = setup.loop.dynamics(1.0, x)
    _, s2 = setup.loop.dynamics(1.0, x2)
    assert s1["u"] == s2["u"] and s1["phi_s.a"] == s2["phi_s.a"]
    setup_sf, _ = get("khalil-ex1-unknown").build({}, "state")
    _, s3 = setup_sf.loop.dynamics(1.0, x)
    _, s4 = setup_sf.loop.dynamics(1.0, x2)
    assert s3["u"] != s4["u"]


@pytest.mark.parametrize("feedback,over", [
    ("output", {"d": "0.5"}), ("state", {"d": "0.5"}), ("output", {}),  # guard off: zeroed
    ("output", {"d": "0.5", "Ts": "0.002"})])  # sampled: held states, sample calls
def test_save_points_compute_every_signal_without_the_derivative_only_calls(feedback, over):
    """``_signals`` (save points) leaves out the calls that write only a derivative (the
    observer's and the law's right-hand sides) and keeps the rest, the disturbance included
    (it returns a signal and adds into the plant's derivative, so the plant's right-hand
    side stays too); every signal it writes equals a full evaluation's, bit for bit, and it
    writes every signal (buffers start as NaN)."""
    setup, _ = get("khalil-ex1-unknown").build(over, feedback)
    eng = setup.loop.engine
    src = eng.source
    body = src[src.index("def _signals("):src.index("def _update(")]
    assert "_hgo_tracking_rhs(" not in body and "_proj_rhs(" not in body
    assert "_add_disturbance(" in body and "_servo_rhs(" in body
    # sampled, the controller runs at the samples (_update), not in the continuous glue
    assert ("_ce_control(" in body) == ("Ts" not in over)
    mod = eng.compile()
    p = eng.param_vector()  # the build's values
    assert p[eng.param_index("disturbance.gain")] == float(over.get("d", 0.0))
    rng = np.random.default_rng(3)
    nx = eng.nx
    for _ in range(50):
        x = rng.normal(scale=1.0, size=nx)
        t = rng.uniform(0, 50)
        s_full, s_save = np.full(mod.NSIG, np.nan), np.full(mod.NSIG, np.nan)
        mod._eval(t, x, p, np.zeros(nx), s_full)
        mod._signals(t, x, p, np.zeros(nx), s_save)
        assert np.array_equal(s_full, s_save) and not np.any(np.isnan(s_save))


def test_glue_refuses_arrays_of_the_wrong_size():
    """Every glue function tests its arrays' sizes first (past the test the compiler knows
    them: the slices have constant sizes): a state, parameter, derivative, signal or
    switching-function buffer of another size is an error, never a read past its end or a
    silently truncated evaluation."""
    eng = get("khalil-ex1-unknown").build({}, "output")[0].loop.engine
    mod = eng.compile()
    nx, p = eng.nx, eng.param_vector()
    x = eng.initial_state()
    good = dict(x=x, p=p, dx=np.zeros(nx), sig=np.zeros(mod.NSIG))
    for fn, more in ((mod._deriv, (False,)), (mod._signals, ()), (mod._eval, ())):
        fn(0.0, *good.values(), *more)  # the right sizes pass
        for name, arr in good.items():
            bad = dict(good, **{name: np.zeros(arr.size + 1)})
            with pytest.raises(ValueError, match="wrong size"):
                fn(0.0, *bad.values(), *more)
    mod._switches(0.0, *good.values(), np.zeros(mod.NSW))
    with pytest.raises(ValueError, match="wrong size"):
        mod._switches(0.0, *good.values(), np.zeros(mod.NSW - 1))


def test_jacobian_columns_reuse_the_calls_that_read_no_state():
    """``_deriv(..., jac=True)`` (a forward-difference Jacobian column) skips the calls that
    read no state (Example 1: the reference's sine of t) and takes their values from where
    the evaluation with ``jac=False`` at the same t left them: at a perturbed state it
    equals a full evaluation bit for bit, and it does read them from the buffer."""
    eng = get("khalil-ex1-unknown").build({}, "output")[0].loop.engine
    free = [eng._L.order[i][1].kernel.__name__ for i in eng._state_free_calls()]
    assert free == ["_sine_value"]
    mod, nx, p = eng.compile(), eng.nx, eng.param_vector()
    rng = np.random.default_rng(5)
    for _ in range(50):
        t = rng.uniform(0, 50)
        x = rng.normal(scale=[1, 1, 1, 1, 2, 20, 1, 0.5], size=nx)
        sig = np.zeros(mod.NSIG)
        mod._deriv(t, x, p, np.zeros(nx), sig, False)
        xj = x.copy()
        xj[rng.integers(nx)] += 1e-3
        col, full = np.zeros(nx), np.zeros(nx)
        mod._deriv(t, xj, p, col, sig, True)
        mod._deriv(t, xj, p, full, np.zeros(mod.NSIG), False)
        assert np.array_equal(col, full)
    sig[eng.column("r") - nx] += 1.0  # the reference as the column evaluation finds it
    mod._deriv(t, xj, p, col, sig, True)
    assert not np.array_equal(col, full)


def test_new_parameter_values_reuse_the_compiled_module():
    sc = get("khalil-ex1-unknown")
    a, _ = sc.build({"eps": "0.01", "gamma": "10"})
    b, _ = sc.build({"eps": "0.005", "gamma": "20", "a": "0.5"})
    assert a.loop.compile() is b.loop.compile()
    assert not np.array_equal(a.loop.param_vector(), b.loop.param_vector())


def test_second_process_loads_kernels_from_disk_cache(tmp_path):
    code = (
        "from adaptctl.scenarios import get\n"
        "from adaptctl.sim import simulate\n"
        "s, _ = get('khalil-ex1-known-c').build({'T': '1'})\n"
        "simulate(s.loop, 1.0)\n"
        "m = s.loop.compile()\n"
        "d = m._segment_ros\n"
        "print(sum(d.stats.cache_hits.values()), sum(d.stats.cache_misses.values()))\n"
    )
    env = {"ADAPTCTL_CACHE_DIR": str(tmp_path), "PATH": "/usr/bin:/bin"}
    import os
    env = {**os.environ, **env}
    first = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                           check=True).stdout.split()
    second = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                            check=True).stdout.split()
    assert first == ["0", "1"]  # compiled
    assert second == ["1", "0"]  # loaded from disk


def test_state_feedback_needs_plant_derivatives():
    from dataclasses import replace

    setup, _ = get("khalil-ex1-unknown").build({}, "output")
    plant = replace(setup.loop.plant, output_derivatives=None)
    with pytest.raises(ParameterError, match="state feedback"):
        replace(setup.loop, plant=plant, feedback="state")


def test_interrupt_keeps_what_was_computed():
    from adaptctl.sim import simulate

    setup, _ = get("khalil-ex1-known-c").build({"T": "10"})
    calls = []

    def progress(t, tf):
        calls.append(t)
        if len(calls) == 2:
            raise KeyboardInterrupt

    res = simulate(setup.loop, 10.0, dt_save=1e-3, chunk=1000, progress=progress)
    assert res.status == "interrupted"
    assert res.t[-1] == pytest.approx(2.0)  # two chunks of 1000 save points
    assert np.all(np.isfinite(res.states))
    full = simulate(setup.loop, 2.0, dt_save=1e-3)
    assert np.allclose(res.states, full.states)


def test_interrupt_right_after_a_paused_call():
    """Ctrl-C delivered as a compiled call returns paused (mid-chunk, status 5): the run
    is 'interrupted', not a crash (it was a KeyError before)."""
    from adaptctl.sim import simulate

    setup, _ = get("khalil-ex1-known-c").build({"T": "50"})

    def progress(t, tf):
        raise KeyboardInterrupt

    # one chunk of 501 save points spans 50 000 steps: the first call pauses after 20 000
    res = simulate(setup.loop, 50.0, dt_save=0.1, method="rk4", progress=progress)
    assert res.status == "interrupted" and 0 < res.t[-1] < 50.0


def _ctrl_c_at(monkeypatch, n):
    """Make the ``n``-th ``time.perf_counter()`` call of ``run_compiled`` raise
    KeyboardInterrupt, as a Ctrl-C landing there would (the 1st is before the run's loop,
    the 2nd inside it before the first compiled call, the 3rd right after that call)."""
    import sys
    import time as time_mod

    class Clock:
        count = 0

        def perf_counter(self):
            if sys._getframe(1).f_code.co_name == "run_compiled":
                Clock.count += 1
                if Clock.count == n:
                    raise KeyboardInterrupt
            return time_mod.perf_counter()

        def __getattr__(self, name):
            return getattr(time_mod, name)

    monkeypatch.setattr(sys.modules["adaptctl.sim.simulate"], "time", Clock())


def test_interrupt_before_the_first_call_returns_no_made_up_row(monkeypatch):
    """The result arrays are not NaN-filled (the driver writes every row it returns), but
    a Ctrl-C inside the run's loop before its first compiled call returns row 0 unwritten:
    it must read NaN, not whatever the memory held."""
    from adaptctl.sim import simulate

    setup, _ = get("khalil-ex1-known-c").build({"T": "1"})
    simulate(setup.loop, 0.05, dt_save=0.01)  # compiled and warm
    for _ in range(3):  # freed blocks of non-NaN numbers left for the allocator to reuse
        junk = np.full((6, 60), 1.2345e300)
        del junk
        with monkeypatch.context() as m:
            _ctrl_c_at(m, 2)  # inside the run's loop, before the first compiled call
            res = simulate(setup.loop, 0.05, dt_save=0.01)
        assert res.status == "interrupted"
        assert res.t[0] == 0.0 and np.all(np.isnan(res.states[0]))
        assert np.all(np.isnan(res.signals[0]))


def test_interrupt_right_after_a_call_keeps_state_and_time_together(monkeypatch):
    """A Ctrl-C landing after a compiled call has returned (the state advanced in place)
    but before its end point is read back: the kept state must carry its own time, also in
    a summary-only run (it carried the time before the call)."""
    from adaptctl.sim import simulate

    setup, _ = get("khalil-ex1-known-c").build({"T": "1"})
    full = simulate(setup.loop, 0.05, dt_save=0.01, record="none")
    for record in ("none", None):
        with monkeypatch.context() as m:
            _ctrl_c_at(m, 3)  # right after the first compiled call returned
            res = simulate(setup.loop, 0.05, dt_save=0.01, record=record)
        assert res.status == "interrupted"
        # the one call integrated the whole horizon: it is all kept, with its time
        assert res.t[-1] == pytest.approx(0.05)
        assert np.array_equal(res.final_state, full.final_state)
