"""The engine is open: components defined here, in a test file, plug into a loop unchanged.

Three components that the package does not have, written against the contract of
``adaptctl.sim.contract`` only (nothing under ``src/adaptctl/sim`` knows them):

- ``EModificationLaw``: a sigma-modified gradient law that reads the measured tracking
  error, ``theta_hat' = Proj(theta_hat, gamma (phi^s - sigma |y - y_r| theta_hat))``
  (Narendra and Annaswamy's e-modification, kept in the box by its own projection: without
  one, c_hat crosses zero during the observer's peaking and the control flips sign, a
  discontinuity the solution then slides on);
- ``ExtendedHighGainObserver``: one state more than the model's order, also estimating the
  lumped uncertainty ``sigma = e^(n)`` (Freidovich and Khalil, 2008):
  ``e_hat_i' = e_hat_(i+1) + a_i/eps^i (e_1 - e_hat_1)``, ``e_hat_n' = sigma_hat + a_n/eps^n (...)``,
  ``sigma_hat' = a_(n+1)/eps^(n+1) (e_1 - e_hat_1)``;
- ``IntegralController``: a controller with a state of its own, the integral of
  ``e_hat_1``: ``u = (-k1 e_hat_1 - k2 e_hat_2 - ki xi + y_r'' + a_n (e_hat_2 + y_r')) / c_n``,
  ``xi' = e_hat_1``, saturated at ``+-S``.

Each runs in a loop with the Example-1 servo, is compared with a plain-Python transcription
(vector field to 1e-12, trajectory against scipy), and the engine's build-time checks are
exercised with deliberately broken components.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pytest
from numba import njit
from scipy.integrate import solve_ivp

from adaptctl.components import (
    CertaintyEquivalenceController,
    HighGainObserver,
    LinearReferenceModel,
    SineCommand,
    TrackingError,
)
from adaptctl.design import gain_for_polynomial, lyapunov_P, tracking_matrix
from adaptctl.errors import ParameterError
from adaptctl.models.servo import servo_model, servo_plant
from adaptctl.sim import Call, ClosedLoop, Component, Declaration, ParamGroup, Signal, simulate

# -- kernels (module level: the generated module imports them by name) --------------------


@njit(cache=True)
def _emod_law(th, phi_s, y, yr, p, dth):
    # p = [gamma, sigma, delta, lo (q), hi (q)]; slide 13's projection of the modified phi
    q = th.size
    e1 = abs(y - yr)
    for i in range(q):
        ph = phi_s[i] - p[1] * e1 * th[i]
        lo, hi = p[3 + i], p[3 + q + i]
        f = 1.0
        if th[i] > hi and ph > 0.0:
            f = 1.0 + (hi - th[i]) / p[2]
        elif th[i] < lo and ph < 0.0:
            f = 1.0 + (th[i] - lo) / p[2]
        dth[i] = p[0] * f * ph


@njit(cache=True)
def _ehgo_rhs(x, y, yr, p, dx):
    # p = [eps, a_1, ..., a_(n+1)]; x = [e_hat_1..e_hat_n, sigma_hat]
    m = x.size
    eps = p[0]
    innov = (y - yr) - x[0]
    scale = 1.0
    for i in range(m):
        scale *= eps
        nxt = x[i + 1] if i < m - 1 else 0.0
        dx[i] = nxt + p[1 + i] / scale * innov


@njit(cache=True)
def _integral_control(e, YR, xi, p, out):
    # p = [k1, k2, ki, a_n, c_n, S]; out = [u, psi]
    psi = (-p[0] * e[0] - p[1] * e[1] - p[2] * xi[0] + YR[2] + p[3] * (e[1] + YR[1])) / p[4]
    out[1] = psi
    out[0] = max(-p[5], min(p[5], psi))


@njit(cache=True)
def _integrate_error(e, dxi):
    dxi[0] = e[0]


@njit(cache=True)
def _wrong_types(x, y, p, dx):
    dx[0] = x[0] + y[3]  # y is declared scalar: indexing a float fails to type


@njit(cache=True)
def _copy_scalar(a):
    return a


# -- components -----------------------------------------------------------------------


@dataclass(frozen=True)
class EModificationLaw(Component):
    names: tuple[str, ...]
    theta0: tuple[float, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    gamma: float = 10.0
    sigma: float = 0.1
    delta: float = 0.1
    name: str = "law"

    kind = "law"

    def declare(self, context: Mapping) -> Declaration:
        q = len(self.names)
        names = (("gamma", "sigma", "delta") + tuple(f"lo_{i}" for i in range(q))
                 + tuple(f"hi_{i}" for i in range(q)))
        return Declaration(
            states=tuple(f"theta_hat.{n}" for n in self.names), x0=self.theta0,
            params=(ParamGroup("", names, (self.gamma, self.sigma, self.delta) + tuple(self.lo)
                               + tuple(self.hi)),),
            signals=(Signal("theta_hat", shape=len(self.names), source="x"),),
            calls=(Call(_emod_law, ("x", "phi_s", "y", "yr", "p", "dx")),))


@dataclass(frozen=True)
class ExtendedHighGainObserver(Component):
    alpha: tuple[float, ...]  # n + 1 coefficients
    eps: float
    name: str = "observer"

    kind = "observer"

    def declare(self, context: Mapping) -> Declaration:
        n = len(self.alpha) - 1
        return Declaration(
            states=tuple(f"e_hat.{i + 1}" for i in range(n)) + ("sigma_hat",),
            x0=(0.0,) * (n + 1),
            params=(ParamGroup("", ("eps",) + tuple(f"alpha_{i + 1}" for i in range(n + 1)),
                               (self.eps,) + tuple(self.alpha)),),
            signals=(Signal("e_hat", shape=n, source=f"x[0:{n}]"),
                     Signal("sigma_hat", source=f"x[{n}]")),
            calls=(Call(_ehgo_rhs, ("x", "y", "yr", "p", "dx")),))

    def fastest_rate(self, block):
        return float(np.max(np.abs(np.roots((1.0,) + tuple(block[1:]))))) / float(block[0])


@dataclass(frozen=True)
class IntegralController(Component):
    k: tuple[float, float, float]
    a_nom: float
    c_nom: float
    S: float
    name: str = "controller"

    kind = "controller"

    def declare(self, context: Mapping) -> Declaration:
        return Declaration(
            states=("xi",), x0=(0.0,),
            params=(ParamGroup("", ("k1", "k2", "ki", "a_nom", "c_nom", "S"),
                               tuple(self.k) + (self.a_nom, self.c_nom, self.S)),),
            signals=(Signal("out", shape=2, labels=("u", "psi")),
                     Signal("u", source="out[0]"), Signal("xi", shape=1, source="x")),
            calls=(Call(_integral_control, ("e_hat", "YR", "xi", "p", "out:out")),
                   Call(_integrate_error, ("e_hat", "dx"))),
            state_feedback={"e_hat": "e"})


@dataclass(frozen=True)
class Broken(Component):
    """A component made wrong on purpose, one way per ``how``."""

    how: str
    name: str = "broken"

    kind = "controller"

    def declare(self, context: Mapping) -> Declaration:
        if self.how == "arity":
            return Declaration(states=("b",), x0=(0.0,),
                               calls=(Call(_integrate_error, ("y", "x", "dx")),))
        if self.how == "types":
            return Declaration(states=("b",), x0=(0.0,),
                               calls=(Call(_wrong_types, ("x", "y", "p", "dx")),))
        if self.how == "unwritten":
            return Declaration(states=("b",), x0=(0.0,),
                               calls=(Call(_integrate_error, ("nobody_writes_this", "dx")),))
        if self.how == "reads_plant":
            return Declaration(states=("b",), x0=(0.0,),
                               calls=(Call(_integrate_error, ("Y", "dx")),))
        if self.how == "two_writers":
            return Declaration(signals=(Signal("y"),),
                               calls=(Call(_copy_scalar, ("yr",), returns="y"),))
        if self.how == "no_dx":
            return Declaration(states=("b",), x0=(0.0,))
        if self.how == "returns_into_vector":  # w[0] returned, w read whole elsewhere
            return Declaration(signals=(Signal("w", shape=2), Signal("w0", source="w[0]")),
                               calls=(Call(_copy_scalar, ("yr",), returns="w0"),))
        if self.how == "cycle":
            return Declaration(signals=(Signal("c1"), Signal("c2")),
                               calls=(Call(_copy_scalar, ("c2",), returns="c1"),
                                      Call(_copy_scalar, ("c1",), returns="c2")))
        raise AssertionError(self.how)


# -- a loop of package components around the servo -----------------------------------------

A_TRUE, C_TRUE = -1.0, 2.0
ZETA, OMEGA = 0.7, 1.0
BOX = ((-1.9, 1.9), (1.1, 2.9))  # Omega of slide 33


def _emod(sigma=0.1):
    return EModificationLaw(("a", "c"), (0.0, 1.1), (-1.9, 1.1), (1.9, 2.9), gamma=10.0,
                            sigma=sigma)


def _reference():
    return LinearReferenceModel.second_order(ZETA, OMEGA, SineCommand(1.0, 1.0))


def _ce_controller():
    K = gain_for_polynomial([2 * ZETA * OMEGA, OMEGA**2])
    Q = 0.5 * np.diag([2 * OMEGA**2, 2 * (4 * ZETA - 1)])
    P = lyapunov_P(tracking_matrix(K), Q)
    return CertaintyEquivalenceController(servo_model(), K=tuple(K), P=P, S=10.1,
                                          S_phi=(10.0, 32.2))


def _servo():
    return servo_plant(A_TRUE, C_TRUE, y0=1.0)


def _loop(*extra, feedback="output", observer=None):
    obs = observer if observer is not None else HighGainObserver((1.0, 1.0), 0.01)
    comps = (_servo(), _reference(), obs) + tuple(extra) + (TrackingError(2),)
    return ClosedLoop(comps, feedback=feedback, context={"n": 2, "m": 0})


def _yr_derivs(t, x):
    r = math.sin(t)
    return x[2], x[3], -2 * ZETA * OMEGA * x[3] - OMEGA**2 * x[2] + OMEGA**2 * r


def _ce_python(e, yr1, yr2, ah, ch):
    """Slide 29's psi and phi for the servo, written out (S = 10.1, S1 = 10, S2 = 32.2)."""
    psi = (-(OMEGA**2 * e[0] + 2 * ZETA * OMEGA * e[1]) + yr2 + ah * (e[1] + yr1)) / ch
    w = 2 * 0.5 * (e[0] + 2 * e[1] / OMEGA)
    phi = np.array([-w * (e[1] + yr1), w * psi])
    return np.clip(psi, -10.1, 10.1), np.clip(phi, [-10.0, -32.2], [10.0, 32.2])


def _law_py(ah, ch, phis, e1, gamma=10.0, sigma=0.1):
    """The e-modified law with slide 13's projection on BOX (delta = 0.1), written out."""
    th = np.array([ah, ch])
    ph = phis - sigma * abs(e1) * th
    dth = gamma * ph
    for i, (lo, hi) in enumerate(BOX):
        if th[i] > hi and ph[i] > 0:
            dth[i] *= 1 + (hi - th[i]) / 0.1
        elif th[i] < lo and ph[i] < 0:
            dth[i] *= 1 + (th[i] - lo) / 0.1
    return dth


# -- 1. the e-modification law --------------------------------------------------------------

def _emod_python(gamma=10.0, sigma=0.1, eps=0.01):
    def rhs(t, x):
        y, yd, yr, yrd, eh1, eh2, ah, ch = x
        yr_, yr1, yr2 = _yr_derivs(t, x)
        u, phis = _ce_python((eh1, eh2), yr1, yr2, ah, ch)
        e1 = y - yr
        dth = _law_py(ah, ch, phis, e1, gamma, sigma)
        return np.array([yd, -A_TRUE * yd + C_TRUE * u, yrd, yr2,
                         eh2 + (e1 - eh1) / eps, (e1 - eh1) / eps**2, dth[0], dth[1]])
    return rhs


def test_sigma_modified_law_reading_the_error_matches_its_transcription():
    loop = _loop(_ce_controller(), _emod())
    assert loop.state_names == ("plant.y", "plant.ydot", "reference.yr", "reference.yr_d1",
                                "e_hat.1", "e_hat.2", "theta_hat.a", "theta_hat.c")
    rhs = _emod_python()
    rng = np.random.default_rng(1)
    for _ in range(100):
        x = rng.normal(scale=[1, 1, 1, 1, 2, 20, 1, 0.5], size=8)
        x[7] += 2.0
        t = float(rng.uniform(0, 20))
        dx, _ = loop.dynamics(t, x)
        assert np.allclose(dx, rhs(t, x), rtol=1e-12, atol=1e-12)
    res = simulate(loop, 5.0, dt_save=0.01, method="dopri5", rtol=1e-10, atol=1e-12)
    ref = solve_ivp(rhs, (0, 5), loop.initial_state(), method="DOP853", t_eval=res.t,
                    rtol=1e-11, atol=1e-12)
    assert res.ok and np.max(np.abs(res.states - ref.y.T)) < 1e-5
    # sigma is a named parameter: a new value needs no rebuild
    p = loop.params(**{"law.sigma": 0.0})
    assert p[loop.param_index("law.sigma")] == 0.0
    dx0, _ = loop.dynamics(1.0, np.ones(8), p)
    assert np.allclose(dx0, _emod_python(sigma=0.0)(1.0, np.ones(8)), rtol=1e-12, atol=1e-12)


# -- 2. the extended high-gain observer ---------------------------------------------------------

def test_extended_observer_with_one_more_state_matches_its_transcription():
    # (s + 1)^3 = s^3 + 3 s^2 + 3 s + 1
    ehgo = ExtendedHighGainObserver((3.0, 3.0, 1.0), 0.02)
    loop = _loop(_ce_controller(), _emod(sigma=0.0), observer=ehgo)
    assert loop.state_slice("observer") == slice(4, 7)
    assert loop.state_names[4:7] == ("e_hat.1", "e_hat.2", "sigma_hat")
    assert loop.fastest_rate() == pytest.approx(1 / 0.02, rel=1e-3)  # triple root: np.roots ~1e-5
    eps = 0.02

    def rhs(t, x):
        y, yd, yr, yrd, eh1, eh2, sh, ah, ch = x
        yr_, yr1, yr2 = _yr_derivs(t, x)
        u, phis = _ce_python((eh1, eh2), yr1, yr2, ah, ch)
        innov = (y - yr) - eh1
        dth = _law_py(ah, ch, phis, y - yr, sigma=0.0)
        return np.array([yd, -A_TRUE * yd + C_TRUE * u, yrd, yr2,
                         eh2 + 3 / eps * innov, sh + 3 / eps**2 * innov, innov / eps**3,
                         dth[0], dth[1]])

    rng = np.random.default_rng(2)
    for _ in range(100):
        x = rng.normal(scale=[1, 1, 1, 1, 2, 20, 50, 1, 0.5], size=9)
        x[8] += 2.0
        t = float(rng.uniform(0, 20))
        dx, sig = loop.dynamics(t, x)
        assert np.allclose(dx, rhs(t, x), rtol=1e-12, atol=1e-12)
        assert sig["sigma_hat"] == x[6]
    res = simulate(loop, 10.0, dt_save=0.01, method="dopri5", rtol=1e-10, atol=1e-12)
    ref = solve_ivp(rhs, (0, 10), loop.initial_state(), method="Radau", t_eval=res.t,
                    rtol=1e-11, atol=1e-12)
    assert res.ok and np.max(np.abs(res.states - ref.y.T)) < 1e-5
    # the extra state tracks the lumped e'' = y'' - y_r'' with an O(eps |sigma'|) lag, small
    # once the estimates have settled
    late = res.t > 8
    true = -A_TRUE * res.state("plant.ydot") + C_TRUE * res.signal("u")
    yr2 = np.array([_yr_derivs(t, x)[2] for t, x in zip(res.t, res.states)])
    err = np.abs(res.state("sigma_hat") - (true - yr2))[late]
    assert np.max(err) < 0.02


# -- 3. a controller with its own state ------------------------------------------------------------

def test_controller_with_its_own_state_matches_its_transcription():
    ctrl = IntegralController((OMEGA**2 + 0.5, 2 * ZETA * OMEGA, 0.2), a_nom=-0.8, c_nom=1.8,
                              S=10.0)
    loop = _loop(ctrl)
    assert loop.state_names[-1] == "xi"
    eps = 0.01

    def rhs(t, x):
        y, yd, yr, yrd, eh1, eh2, xi = x
        _, yr1, yr2 = _yr_derivs(t, x)
        psi = (-(OMEGA**2 + 0.5) * eh1 - 2 * ZETA * OMEGA * eh2 - 0.2 * xi + yr2
               + (-0.8) * (eh2 + yr1)) / 1.8
        u = np.clip(psi, -10, 10)
        e1 = y - yr
        return np.array([yd, -A_TRUE * yd + C_TRUE * u, yrd, yr2, eh2 + (e1 - eh1) / eps,
                         (e1 - eh1) / eps**2, eh1])

    rng = np.random.default_rng(3)
    for _ in range(100):
        x = rng.normal(scale=[1, 1, 1, 1, 2, 20, 1], size=7)
        t = float(rng.uniform(0, 20))
        dx, sig = loop.dynamics(t, x)
        assert np.allclose(dx, rhs(t, x), rtol=1e-12, atol=1e-12)
    res = simulate(loop, 10.0, dt_save=0.01, method="dopri5", rtol=1e-10, atol=1e-12)
    ref = solve_ivp(rhs, (0, 10), loop.initial_state(), method="DOP853", t_eval=res.t,
                    rtol=1e-11, atol=1e-12)
    assert res.ok and np.max(np.abs(res.states - ref.y.T)) < 1e-5
    # state feedback swaps e_hat for the true error, through the declaration alone
    sf = _loop(ctrl, feedback="state")
    x = np.array([0.3, 0.1, 0.2, 0.0, 0.05, -0.4, 0.1])
    x2 = x.copy()
    x2[4:6] = [9.0, 9.0]  # the observer's estimate no longer matters
    assert sf.dynamics(1.0, x)[1]["u"] == sf.dynamics(1.0, x2)[1]["u"]
    assert loop.dynamics(1.0, x)[1]["u"] != loop.dynamics(1.0, x2)[1]["u"]


# -- build-time checks ----------------------------------------------------------------------------

@pytest.mark.parametrize("how, message", [
    ("arity", "takes 2 arguments but the call declares 3"),
    ("unwritten", "reads signal 'nobody_writes_this', which no component writes"),
    ("reads_plant", "output feedback: controller 'broken' reads Y"),
    ("two_writers", "signal 'y' is written by both 'plant' and 'broken'"),
    ("no_dx", "has 1 states and 0 calls writing its derivative"),
    ("cycle", "algebraic loop"),
    ("returns_into_vector", "returns='w0' names an entry of its vector signal 'w'"),
])
def test_build_time_checks_name_the_component(how, message):
    with pytest.raises(ParameterError, match=message.replace("(", r"\(").replace(")", r"\)")):
        _loop(_ce_controller(), _emod(), Broken(how))


def test_reading_the_true_error_is_refused_in_output_feedback_only():
    ctrl = IntegralController((1.5, 1.4, 0.2), -0.8, 1.8, 10.0)

    @dataclass(frozen=True)
    class Peeking(IntegralController):
        def declare(self, context):
            d = super().declare(context)
            calls = (Call(_integral_control, ("e", "YR", "xi", "p", "out:out")), d.calls[1])
            return Declaration(d.states, d.x0, d.params, d.signals, calls)

    with pytest.raises(ParameterError, match="controller 'controller' reads e, derived from"):
        _loop(Peeking(ctrl.k, ctrl.a_nom, ctrl.c_nom, ctrl.S))
    assert _loop(Peeking(ctrl.k, ctrl.a_nom, ctrl.c_nom, ctrl.S), feedback="state").nx == 7


def test_kernel_type_error_is_traced_to_the_component():
    loop = _loop(_ce_controller(), _emod(), Broken("types"))
    with pytest.raises(ParameterError, match=r"component 'broken': kernel .*_wrong_types does "
                       r"not accept its declared arguments"):
        loop.compile()


def test_names_index_the_flat_arrays():
    loop = _loop(_ce_controller(), _emod())
    p = loop.param_vector()
    assert p[loop.param_index("observer.eps")] == 0.01
    assert p[loop.param_index("plant.a")] == A_TRUE
    assert list(p[loop.param_slice("observer")]) == [0.01, 1.0, 1.0]
    assert loop.state_slice("law") == slice(6, 8)
    slot = loop.signal_slot("e_hat")
    assert (slot.buffer, slot.start, slot.stop) == ("x", 4, 6)
    with pytest.raises(ParameterError, match="did you mean: observer.eps"):
        loop.param_index("observer.esp")
    with pytest.raises(ParameterError, match="shape"):
        simulate(loop, 1.0, params=np.zeros(3))
    with pytest.raises(ParameterError, match="shape"):
        simulate(loop, 1.0, x0=np.zeros(2))
    x0 = loop.initial_state(**{"plant.y": 0.5})
    assert x0[0] == 0.5 and loop.initial_state()[0] == 1.0


def test_the_documented_own_observer_example_runs(tmp_path):
    """docs/architecture.md's worked example: a new observer in one module, end to end."""
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "examples" / "own_observer.py"
    out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert "observer.M_2" in lines[0]
    plain = next(ln for ln in lines if ln.startswith("high-gain observer"))
    clipped = next(ln for ln in lines if ln.startswith("clipped estimates"))
    assert "max |e_hat_2| = 54.6" in plain  # slide 35 (b): the estimate peaks to ~55
    assert "max |e_hat_2| = 6," in clipped  # clipped at M_2 = 6
    # into results/ (git-ignored), never the directory it runs from
    assert (tmp_path / "results" / "own_observer.png").stat().st_size > 10_000
    assert not (tmp_path / "own_observer.png").exists()


# -- remembered time scales and recording plans -----------------------------------------------

def test_remembered_time_scales_follow_the_parameters(monkeypatch):
    """``fastest_rate`` remembers each component's rate by its parameter block; asking again
    with other parameters, after the memo filled and started afresh, gives their rate."""
    from adaptctl.scenarios import get

    monkeypatch.setattr(ClosedLoop, "MEMO_SIZE", 3)
    loop = get("khalil-ex1-unknown").build({})[0].loop.engine
    for eps in (1e-2, 1e-3, 1e-2, 1e-4, 2e-3, 1e-2, 1e-3):
        # alpha = (1, 1): the roots of s^2 + s + 1 have modulus 1, so the rate is 1 / eps
        rate = loop.fastest_rate(loop.params(**{"observer.eps": eps}))
        assert rate == pytest.approx(1.0 / eps, rel=1e-12)
        assert len(loop._cache_memo) <= 3


def test_unusual_record_arguments_are_refused_with_a_message_not_remembered():
    from adaptctl.scenarios import get

    setup = get("khalil-ex1-unknown").build({"T": "1"})[0]
    simulate(setup.loop, 0.1, dt_save=0.01)  # None remembered
    for bad in ((["u"],), ("default", ("u",)), ("u", 3)):
        with pytest.raises(ParameterError, match="record"):
            simulate(setup.loop, 0.1, dt_save=0.01, record=bad)


def test_the_driver_refuses_a_state_of_another_size():
    # its loops run over the module's constant NX, unchecked inside the compiled code
    import importlib

    from adaptctl.scenarios import get

    S = importlib.import_module("adaptctl.sim.simulate")
    eng = get("khalil-ex1-unknown").build({"T": "1"})[0].loop.engine
    with pytest.raises(ParameterError, match=r"state must have shape \(8,\)"):
        S.run_compiled(eng.compile(), np.zeros(7), eng.param_vector(), 0.1, loop=eng)
