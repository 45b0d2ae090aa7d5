"""Sampled-data mode: sample calls, the discrete high-gain observer, the held controller.

Independent facts checked here: the observer's update against scipy's bilinear
discretisation (``scipy.signal.cont2discrete``) of the continuous observer of slide 21; the
zero-order hold (``u`` changes only at ``k Ts``); first-order convergence to a converged
continuous-time run as ``Ts -> 0``; results bit for bit independent of where the driver
paused; the order of the sample calls follows the data, not the declaration.
"""

from __future__ import annotations

import pickle
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pytest
from numba import njit
from scipy.signal import cont2discrete, dlsim

from adaptctl.components import DiscreteHighGainObserver, Sampler
from adaptctl.errors import ParameterError
from adaptctl.scenarios import get
from adaptctl.sim import Call, ClosedLoop, Component, Declaration, Signal, simulate

TS = 2e-3


@pytest.fixture(scope="module")
def ex1():
    """Example 1 (a, c unknown): the continuous set-up and its sampled loop (one compile)."""
    setup, _ = get("khalil-ex1-unknown").build({"T": "5"})
    return setup, setup.loop.sampled(TS)


# -- the discrete observer against scipy ----------------------------------------------------


def _unscaled(alpha, eps):
    """Slide 21 as e_hat' = (A - H C) e_hat + H e_1, H_i = alpha_i / eps^i."""
    n = len(alpha)
    H = np.array([a / eps ** (i + 1) for i, a in enumerate(alpha)])
    A = np.diag(np.ones(n - 1), 1)
    A[:, 0] -= H
    return A, H[:, None]


@pytest.mark.parametrize("alpha, eps", [((1.0, 1.0), 0.01), ((4.0, 6.0, 4.0, 1.0), 1e-3),
                                        ((3.0, 3.0, 1.0), 0.05)])
@pytest.mark.parametrize("rho", [0.1, 1.0, 5.0])
def test_observer_update_is_scipys_bilinear_discretisation(alpha, eps, rho):
    obs = DiscreteHighGainObserver(alpha, eps)
    n, Ts = len(alpha), rho * eps
    A, H = _unscaled(alpha, eps)
    # scipy on the same system in the coordinates S e_hat, S = diag(eps^i), mapped back: in
    # e_hat itself I - Ts/2 (A - HC) has rcond ~ 1e-17 for n = 4, eps = 1e-3 (the reason the
    # kernel works in the scaled estimates); each entry of S A S^-1 is a single product
    S = np.diag(eps ** np.arange(n))
    Si = np.diag(eps ** -np.arange(n))
    ads, bds, cd, dd, _ = cont2discrete((S @ A @ Si, S @ H, Si, np.zeros((n, 1))), Ts,
                                        "bilinear")
    ad, bd = Si @ ads @ S, Si @ bds  # the same map in e_hat
    rng = np.random.default_rng(1)
    e1 = rng.normal(size=40)
    # from rest: the bilinear system's response (scipy.signal.dlsim) to the samples
    _, want, _ = dlsim((ads, bds, cd, dd, Ts), e1)
    x, prev, got = np.zeros(n), 0.0, []
    for v in e1:
        x = obs.step(x, prev, v, Ts)
        prev = v
        got.append(x)
    scale = np.max(np.abs(want), axis=0)  # e_hat_i is O(eps^-(i-1)): compare per entry
    assert np.max(np.abs(np.array(got) - want) / scale) < 1e-11
    # from any state: the trapezoidal rule xi_k = ad xi_(k-1) + bd/2 (e1_k + e1_(k-1))
    x0 = rng.normal(size=n) / eps ** np.arange(n)
    got = obs.step(x0, 0.3, -0.7, Ts)
    want = ad @ x0 + bd[:, 0] / 2 * (0.3 - 0.7)
    assert np.allclose(got, want, rtol=1e-11, atol=1e-11 * np.max(np.abs(want)))
    # its poles are the bilinear images of roots(alpha) / eps, inside the unit disc: the
    # characteristic polynomials agree (a repeated root, (s + 1)^4, makes the eigenvalues
    # themselves ill-conditioned; in the scaled xi the matrix is well scaled)
    assert np.allclose(np.poly(obs.discrete_poles(Ts)).real,
                       np.poly(S @ ad @ np.linalg.inv(S)), atol=1e-10)
    assert np.all(np.abs(obs.discrete_poles(Ts)) < 1)


def test_observer_depends_on_Ts_over_eps_only():
    """In the scaled estimates eps^(i-1) e_hat_i the update is a function of Ts / eps."""
    a = DiscreteHighGainObserver((2.0, 4.0, 3.0), 0.01)
    b = DiscreteHighGainObserver((2.0, 4.0, 3.0), 0.001)
    xi = np.array([0.2, -0.5, 1.1])
    s_a, s_b = 0.01 ** np.arange(3), 0.001 ** np.arange(3)
    ya = a.step(xi / s_a, 0.1, 0.4, 0.03) * s_a
    yb = b.step(xi / s_b, 0.1, 0.4, 0.003) * s_b
    assert np.allclose(ya, yb, rtol=1e-12, atol=1e-14)


# -- the loop: hold, order, recording ---------------------------------------------------------


def test_u_is_held_between_samples_and_changes_only_at_k_Ts(ex1):
    _, loop = ex1
    res = simulate(loop, 1.0, dt_save=2.5e-4)
    u, t = res.signal("u"), res.t
    k = np.round(t / TS)
    on_sample = np.abs(t - k * TS) < 1e-12
    jumps = np.flatnonzero(np.diff(u) != 0) + 1
    assert jumps.size > 100 and np.all(on_sample[jumps])
    # constant on [t_k, t_(k+1)): every save point inside an interval holds its value
    for j in range(int(1.0 / TS)):
        inside = (t >= j * TS - 1e-12) & (t < (j + 1) * TS - 1e-12)
        assert np.ptp(u[inside]) == 0.0
    # the law integrates in continuous time: theta_hat moves between samples
    c = res.state("theta_hat.c")[:8]
    assert np.all(np.diff(c) != 0)


def test_save_at_a_sample_records_the_update_and_the_controller_reads_fresh_estimates(ex1):
    _, loop = ex1
    res = simulate(loop, 0.5, dt_save=1e-3, record="all")
    t = res.t
    at = np.flatnonzero(np.abs(t / TS - np.round(t / TS)) < 1e-9)[:-1]  # every other point
    # the observer sampled e_1 = y_meas - y_r at that instant (after the update, not before)
    e1 = res.signal("y_meas") - res.signal("yr")
    assert np.array_equal(res.state("e1_sample")[at], e1[at])
    assert not np.array_equal(res.state("e1_sample")[at + 1], e1[at + 1])
    # the observer's update from the previous sample, with the previous held estimate
    obs = loop.engine.component("observer")
    eh = res.e_hat
    for i in at[1:6]:
        want = obs.step(eh[i - 1], res.state("e1_sample")[i - 1], e1[i], TS)
        assert np.allclose(eh[i], want, rtol=1e-13, atol=1e-13)
    # the controller ran after the observer: X = e_hat + Y_R with this sample's estimate
    assert np.array_equal(res.state("X.d0")[at], eh[at, 0] + res.signal("yr")[at])


def test_a_small_Ts_converges_to_the_continuous_run(ex1):
    setup, loop = ex1
    ref = simulate(setup.loop, 10.0, method="dopri5", rtol=1e-10, atol=1e-12, record=["y"])

    def dev(Ts):
        res = simulate(loop, 10.0, params=loop.params(**{"sampler.Ts": Ts}), record=["y"])
        return np.max(np.abs(res.signal("y") - ref.signal("y")))

    d = [dev(4e-4), dev(2e-4), dev(1e-4)]
    # first order (zero-order hold: a delay of Ts/2): halving Ts halves the deviation;
    # measured 1.22e-4, 5.98e-5, 3.01e-5 (all at t = 6.68)
    assert 1.8 < d[0] / d[1] < 2.2 and 1.8 < d[1] / d[2] < 2.2
    assert d[2] < 5e-5


@pytest.mark.parametrize("method, Ts, dt_save", [("rk4", 7e-4, 1e-3), ("rk4", 2e-3, 1e-3),
                                                 ("dopri5", 1e-3, 1e-3)])
def test_results_do_not_depend_on_where_the_driver_paused(ex1, method, Ts, dt_save):
    _, loop = ex1
    p = loop.params(**{"sampler.Ts": Ts})
    runs = [simulate(loop, 0.6, dt_save=dt_save, method=method, params=p, chunk=c)
            for c in (1, 7, 20000)]
    for r in runs[1:]:
        assert np.array_equal(r.states, runs[0].states)
        assert np.array_equal(r.signals, runs[0].signals)


def test_noise_reaches_the_sampled_observer(ex1):
    _, loop = ex1
    p = loop.params(**{"noise.std": 1e-2, "noise.seed": 3})
    res = simulate(loop, 0.2, dt_save=1e-3, params=p, record="all")
    at = np.flatnonzero(np.abs(res.t / TS - np.round(res.t / TS)) < 1e-9)
    e1 = res.signal("y_meas") - res.signal("yr")
    assert np.array_equal(res.state("e1_sample")[at], e1[at])
    assert np.std((res.signal("y_meas") - res.signal("y"))[at]) > 5e-3


def test_zero_period_and_bad_periods_are_refused(ex1):
    setup, loop = ex1
    for bad in (0.0, -1e-3):
        # by name: the sampler's declared range refuses it at once
        with pytest.raises(ParameterError, match=r"sampler.Ts = .* need sampler.Ts > 0"):
            loop.params(**{"sampler.Ts": bad})
        p = loop.param_vector()  # an array written by hand: the simulator refuses it
        p[loop.param_index("sampler.Ts")] = bad
        with pytest.raises(ParameterError, match="sampling period sampler.Ts"):
            simulate(loop, 1.0, params=p)
    with pytest.raises(ParameterError, match="Ts"):
        setup.loop.sampled(-1.0)
    with pytest.raises(ParameterError, match="Ts"):
        Sampler(0.0)
    # Ts = 0: the continuous loop, no sample calls, no sampler
    cont = setup.loop.sampled(0.0)
    assert not cont.engine.sampled and "sampler.Ts" not in cont.param_names
    assert cont.engine.key == setup.loop.engine.key


def test_batch_runs_periods_of_one_compiled_loop(ex1):
    from adaptctl.sim.batch import simulate_batch

    _, loop = ex1
    P = np.stack([loop.params(**{"sampler.Ts": ts}) for ts in (1e-3, 1e-2)])
    red = loop.summary_reductions(5.0, last=2.0)
    got = simulate_batch(loop, 5.0, params=P, method="rk4", dt_save=1e-3, reductions=red)
    one = simulate(loop, 5.0, params=P[1], method="rk4", record="none", reductions=red)
    assert list(got.status) == ["ok", "ok"]
    assert got.reductions["rms_e"][1] == one.reductions["rms_e"]
    zero = P[0].copy()  # written by hand: loop.params refuses Ts = 0 by name
    zero[loop.param_index("sampler.Ts")] = 0.0
    with pytest.raises(ParameterError, match="params row 1: sampling period sampler.Ts = 0"):
        simulate_batch(loop, 5.0, params=np.stack([P[0], zero]))


def test_held_states_escape_the_global_bound(ex1):
    _, loop = ex1
    assert set(loop.engine.discrete_states) >= {"e_hat.1", "psi", "phi_s.c", "e1_sample"}
    assert "plant.y" not in loop.engine.discrete_states
    # the unsaturated psi (a signal of the continuous loop, a held state here) peaks far
    # beyond a bound that the continuous states respect over the first 50 ms
    res = simulate(loop, 0.05, bounds=5.0)
    assert res.status == "ok" and np.max(np.abs(res.signal("psi"))) > 50.0
    stopped = simulate(loop, 0.05, bounds=np.full(loop.nx, 5.0))  # per state: every state
    assert stopped.status == "bound"


def test_projection_keeps_theta_hat_in_omega_delta_with_held_phi(ex1):
    """The law integrates Proj with the held phi_s, so theta_hat stays in Omega_delta
    (a in [-2, 2], c in [1, 3]) even where sampling ruins the tracking (Ts = 0.3); it does
    leave Omega = [-1.9, 1.9] x [1.1, 2.9]. Integrated accurately: RK4 at h = 1e-3 is
    unstable against the edge (rate gamma S_2 / delta = 3220 1/s, h rate = 3.2 > 2.8) and
    was measured to overshoot to c_hat = 0.965."""
    _, loop = ex1
    res = simulate(loop, 12.0, params=loop.params(**{"sampler.Ts": 0.3}), method="dopri5",
                   rtol=1e-10, atol=1e-12)
    a, c = res.estimates["a"], res.estimates["c"]
    assert res.ok and a.min() < -1.99 and c.min() < 1.01
    assert -2.0 - 1e-7 <= a.min() and a.max() <= 2.0 + 1e-7
    assert 1.0 - 1e-7 <= c.min() and c.max() <= 3.0 + 1e-7


def test_sampled_loop_pickles_and_gives_the_same_numbers(ex1):
    _, loop = ex1
    other = pickle.loads(pickle.dumps(loop))
    a, b = simulate(loop, 0.2), simulate(other, 0.2)
    assert other.engine.key == loop.engine.key and np.array_equal(a.states, b.states)


def test_dynamic_extension_holds_v_and_integrates_it():
    """Example 2 (m = 1): v = u' is held, the chain integrates it, so u = z_1 is continuous
    and piecewise linear with the held slope."""
    sc = get("khalil-ex2")
    setup, _ = sc.build({"T": "0.2", "dt_save": "5e-4", "Ts": "2e-3"})
    res = sc.simulate(setup, record="all")
    v, u, t = res.signal("v"), res.signal("u"), res.t
    jumps = np.flatnonzero(np.diff(v) != 0) + 1
    assert np.all(np.abs(t[jumps] / 2e-3 - np.round(t[jumps] / 2e-3)) < 1e-9)
    # between two save points u = z_1 grows with the v held at the first of them
    du = np.diff(u) / np.diff(t)
    assert np.allclose(du, v[:-1], rtol=1e-7, atol=1e-7)


# -- the engine's rules, with components written here -----------------------------------------


@njit(cache=True)
def _count(x):
    x[0] += 1.0


@njit(cache=True)
def _double(a, x):
    x[0] = 2.0 * a


@njit(cache=True)
def _triple(a):
    return 3.0 * a


@njit(cache=True)
def _decay(x, dx):
    dx[0] = -x[0]


@dataclass(frozen=True)
class Held(Component):
    """A component with one discrete state; ``calls`` and ``signals`` say the rest."""

    name: str
    calls: tuple
    signals: tuple = ()
    nstates: int = 1

    def declare(self, context: Mapping) -> Declaration:
        st = tuple(f"{self.name}.{i}" for i in range(self.nstates))
        sigs = self.signals or (Signal(f"{self.name}_x", source="x[0]"),)
        return Declaration(states=st, x0=(0.0,) * self.nstates, signals=sigs,
                           calls=self.calls)


@dataclass(frozen=True)
class Scale3(Component):
    """A continuous signal derived from another component's held state: s = 3 a."""

    name: str = "scale"

    def declare(self, context: Mapping) -> Declaration:
        return Declaration(signals=(Signal("s"),),
                           calls=(Call(_triple, ("a_x",), returns="s"),))


def _loop(*comps, period="sampler.Ts"):
    return ClosedLoop(tuple(comps) + (Sampler(0.1),), period=period)


def test_sample_calls_run_in_data_order_with_fresh_signals():
    # declared first, but each reads what the later-declared "a" updates at the same instant
    b = Held("b", (Call(_double, ("a_x", "x"), at="sample"),))
    c = Held("c", (Call(_double, ("s", "x"), at="sample"),))
    a = Held("a", (Call(_count, ("x",), at="sample"),))
    loop = _loop(b, c, Scale3(), a)
    assert set(loop.discrete_states) == {"a.0", "b.0", "c.0"}
    dx, _ = loop.dynamics(0.0, np.ones(3))
    assert np.array_equal(dx, np.zeros(3))  # discrete: the glue writes the zeros
    res = simulate(loop, 0.25, dt_save=0.05)  # samples at 0, 0.1, 0.2
    k = np.floor(res.t / 0.1 + 1e-9) + 1
    assert np.array_equal(res.state("a.0"), k)
    assert np.array_equal(res.state("b.0"), 2 * k)      # after a: this sample's a
    assert np.array_equal(res.state("c.0"), 6 * k)      # s = 3 a re-evaluated after a


@pytest.mark.parametrize("comps, period, match", [
    ((Held("a", (Call(_decay, ("x", "dx"), at="sample"),)),), "sampler.Ts",
     "writes no derivative"),
    ((Held("a", (Call(_count, ("x",), at="sample"),)),), None, "no sampling period"),
    ((Held("a", (Call(_count, ("x",), at="sample"),)),), "sampler.T", "names no parameter"),
    ((Held("a", (Call(_triple, ("Ts",), returns="v"), Call(_decay, ("x", "dx"))),
           signals=(Signal("a_x", source="x[0]"), Signal("v"))),), None,
     "without a sampling period"),
    ((Held("a", (Call(_triple, ("Ts",), returns="v", at="sample"),),
           signals=(Signal("a_x", source="x[0]"), Signal("v"))),), "sampler.Ts",
     "not a view of its own state"),
    ((Held("a", (Call(_double, ("b_x", "x"), at="sample"),)),
      Held("b", (Call(_double, ("a_x", "x"), at="sample"),))), "sampler.Ts",
     "depend on each other"),
    ((Held("a", (Call(_decay, ("x", "dx")),)),
      Held("b", (Call(_count, ("x",), at="sample"), Call(_decay, ("x", "dx:b"))))),
     "sampler.Ts", "discrete"),
    ((Held("a", ()),), "sampler.Ts", "for discrete states"),
])
def test_build_time_checks(comps, period, match):
    with pytest.raises(ParameterError, match=match):
        ClosedLoop(tuple(comps) + (Sampler(0.1),), period=period)


def test_call_time_is_checked():
    with pytest.raises(ParameterError, match="'continuous' or 'sample'"):
        Call(_count, ("x",), at="sampled")


def test_output_feedback_is_enforced_for_sample_calls():
    from adaptctl.models.servo import servo_plant

    @dataclass(frozen=True)
    class Peek(Component):
        name: str = "peek"
        kind = "controller"

        def declare(self, context):
            return Declaration(states=("peek.0",), x0=(0.0,),
                               signals=(Signal("u", source="x[0]"),),
                               calls=(Call(_double, ("Y", "x"), at="sample"),))

    plant = servo_plant(1.0, 2.0)  # writes the measured y and the privileged Y = (y, y')
    with pytest.raises(ParameterError, match="output feedback: controller 'peek' reads Y"):
        ClosedLoop((plant, Peek(), Sampler(0.1)), period="sampler.Ts",
                   context={"n": 2, "m": 0})


def test_sampler_parameter_is_a_loop_parameter():
    loop = _loop(Held("a", (Call(_count, ("x",), at="sample"),)))
    assert loop.param_names == ("sampler.Ts",) and loop.sampled
    assert loop.params(**{"sampler.Ts": 0.05})[0] == 0.05


@pytest.mark.parametrize("method", ["rodas5p", "rodas4"])
def test_a_step_that_rounds_onto_a_sampling_instant_takes_its_samples(method):
    # khalil-ex1-known-c at Ts = 1e-3: a step with h just below the distance to the instant
    # t = 0.009 ended on it in floating point without the sample calls; the next step had
    # length 0 and the run stopped with "step size underflow". The independent reference
    # is the explicit method, which never took that step sequence.
    sc = get("khalil-ex1-known-c")
    runs = {}
    for m in (method, "dopri5"):
        setup, _ = sc.build({"T": "0.05", "Ts": "1e-3", "method": m})
        runs[m] = sc.simulate(setup)
    assert runs[method].status == "ok", runs[method].message
    assert runs[method].stats["steps"] >= 50  # every sampling instant is a stop
    assert np.allclose(runs[method].states, runs["dopri5"].states, rtol=1e-5, atol=1e-7)
