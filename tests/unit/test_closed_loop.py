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
    """The save points' calls (the plan's ``signals``) leave out the calls that write only a
    derivative (the observer's and the law's right-hand sides) and keep the rest, the
    disturbance included (it returns a signal and adds into the plant's derivative, so the
    plant's right-hand side stays too); every signal they write equals a full evaluation's,
    bit for bit, and they write every signal (buffers start as NaN)."""
    setup, _ = get("khalil-ex1-unknown").build(over, feedback)
    eng = setup.loop.engine
    saved = {c.kernel.name for c in eng.plan.calls if "signals" in c.functions}
    assert "_hgo_tracking_rhs" not in saved and "_proj_rhs" not in saved
    assert "_add_disturbance" in saved and "_servo_rhs" in saved
    # sampled, the controller runs at the samples, not in the continuous calls
    assert ("_ce_control" in saved) == ("Ts" not in over)
    comp = eng.compile()
    p = eng.param_vector()  # the build's values
    assert p[eng.param_index("disturbance.gain")] == float(over.get("d", 0.0))
    rng = np.random.default_rng(3)
    nx = eng.nx
    for _ in range(50):
        x = rng.normal(scale=1.0, size=nx)
        t = rng.uniform(0, 50)
        s_full, s_save = np.full(comp.nsig, np.nan), np.full(comp.nsig, np.nan)
        comp.eval_at(t, x, p, s_full)
        comp.signals(t, x, p, s_save)
        assert np.array_equal(s_full, s_save) and not np.any(np.isnan(s_save))


def test_compiled_glue_refuses_arrays_of_the_wrong_size():
    """The glue reads and writes its buffers at the loop's constant sizes (the slices have
    constant sizes): a state, parameter, derivative or signal buffer of another size (or
    type) is refused before the call, never read or written past its end."""
    eng = get("khalil-ex1-unknown").build({}, "output")[0].loop.engine
    comp = eng.compile()
    nx, p = eng.nx, eng.param_vector()
    x = eng.initial_state()
    good = dict(x=x, p=p, dx=np.zeros(nx), sig=np.zeros(comp.nsig))
    for fn, names in ((comp.deriv, ("x", "p", "dx", "sig")),
                      (comp.signals, ("x", "p", "sig")), (comp.eval_at, ("x", "p", "sig")),
                      (comp.switches, ("x", "p", "sig"))):
        args = [good[n] for n in names]
        fn(0.0, *args)  # the right sizes pass
        for i, name in enumerate(names):
            for bad in (np.zeros(args[i].size + 1), np.zeros(args[i].size - 1),
                        np.zeros(args[i].size, dtype=np.float32), np.zeros(2 * args[i].size)[::2]):
                with pytest.raises(ParameterError, match=f"{name} must be"):
                    fn(0.0, *[bad if j == i else a for j, a in enumerate(args)])
    from adaptctl.sim.simulate import run_compiled

    with pytest.raises(ParameterError, match="params must have shape"):
        run_compiled(comp, x, np.zeros(p.size + 1), 0.1, loop=eng)


def test_jacobian_columns_reuse_the_calls_that_read_no_state():
    """A forward-difference Jacobian column (the glue's ``JAC``) skips the calls that read no
    state (Example 1: the reference's sine of t) and takes their values from where the
    derivative evaluation at the same t left them: at a perturbed state it equals a full
    evaluation bit for bit, and it does read them from the buffer."""
    eng = get("khalil-ex1-unknown").build({}, "output")[0].loop.engine
    free = [c.kernel.name for c in eng.plan.calls if c.state_free]
    assert free == ["_sine_value"]
    comp, nx, p = eng.compile(), eng.nx, eng.param_vector()
    rng = np.random.default_rng(5)
    for _ in range(50):
        t = rng.uniform(0, 50)
        x = rng.normal(scale=[1, 1, 1, 1, 2, 20, 1, 0.5], size=nx)
        sig = np.zeros(comp.nsig)
        comp.deriv(t, x, p, np.zeros(nx), sig, False)
        xj = x.copy()
        xj[rng.integers(nx)] += 1e-3
        col, full = np.zeros(nx), np.zeros(nx)
        comp.deriv(t, xj, p, col, sig, True)
        comp.deriv(t, xj, p, full, np.zeros(comp.nsig), False)
        assert np.array_equal(col, full)
    sig[eng.column("r") - nx] += 1.0  # the reference as the column evaluation finds it
    comp.deriv(t, xj, p, col, sig, True)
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
        "from adaptctl.sim import _driver\n"
        "s, _ = get('khalil-ex1-known-c').build({'T': '1'})\n"
        "simulate(s.loop, 1.0)\n"
        "glue, lu = s.loop.compile().callbacks\n"
        "print(glue._cache_hits, lu._cache_hits, len(_driver._segment.stats.cache_misses))\n"
    )
    env = {"ADAPTCTL_CACHE_DIR": str(tmp_path), "PATH": "/usr/bin:/bin"}
    import os
    env = {**os.environ, **env}
    first = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                           check=True).stdout.split()
    second = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                            check=True).stdout.split()
    assert first[:2] == ["0", "0"]  # the loop's glue and LU compiled into the fresh cache
    assert second == ["1", "1", "0"]  # loaded from disk, the driver too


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
