"""The sliding observer with the fault parameter (Marino-Tomei filtered transformation;
issue 25, item 1): the filter (8) against a plain-Python integration, the transformed
system (7) against the original under z = zeta - M pi, the loop bit for bit with the
pi-term off, and the fault estimated on a plant of class (5)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from numba import njit
from scipy.integrate import solve_ivp

from adaptctl.components import SinusoidReference
from adaptctl.components.fault import ActuatorFault
from adaptctl.components.fault_observer import FaultSlidingObserver
from adaptctl.components.plant import Plant
from adaptctl.errors import ParameterError
from adaptctl.loops.sliding import SlidingDesign, SlidingLoop
from adaptctl.models.flexjoint_sliding import NOMINAL, flexjoint_affine
from adaptctl.sim import (Call, ClosedLoop, Component, Declaration, SolverOptions, Signal,
                          simulate)
from adaptctl.symbolic.affine import AffineModel

B4 = (1.0, 3.0, 3.0, 1.0)  # (s + 1)^3, the robot's b


def _A_N(b):
    """A_N = [-b_bar | (I_(n-2); 0)] and B_N = [-b_bar  I_(n-1)], from their definitions."""
    bb = np.asarray(b[1:], dtype=float)
    k = bb.size
    A = np.zeros((k, k))
    A[:, 0] = -bb
    A[: k - 1, 1:] += np.eye(k - 1)
    B = np.hstack([-bb[:, None], np.eye(k)])
    return A, B


def _robot_observer(**kw):
    m = flexjoint_affine()
    kern = m.kernels()
    nominal = {k: NOMINAL[k] for k in m.params}
    subs = {sym: nominal[str(sym)] for sym in m.param_symbols}
    lglf = np.array([float(e.subs(subs)) for e in m.lie_g_lie_f])
    obs = FaultSlidingObserver(kern.psi, nominal, (-13.0, -33.0, -31.0, -10.0),
                               (-1.0, -150.0, -7500.0, -125000.0), b=B4, **kw)
    return m, kern, nominal, lglf, obs


@njit(cache=True)
def _u_of_t(t):
    return 40.0 * math.sin(3.0 * t) + 5.0


@dataclass(frozen=True)
class KnownInput(Component):
    """u(t) = 40 sin 3t + 5: drives the filter with an input known in closed form."""

    name: str = "controller"
    kind = "controller"

    def declare(self, context):
        return Declaration(signals=(Signal("u"),), calls=(Call(_u_of_t, ("t",), returns="u"),))


def test_filter_8_matches_a_plain_integration():
    m, kern, nominal, lglf, obs = _robot_observer()
    true = dict(m.params)
    plant = Plant(states=m.state_names, params=true, rhs=kern.rhs, output=kern.output)
    obs = FaultSlidingObserver(obs.psi, obs.nominal, obs.Gamma, obs.theta0, b=B4,
                               measurement="y")
    loop = ClosedLoop((plant, KnownInput(), obs), feedback="output", context={"n": 4, "m": 0})
    T = 2.0
    res = simulate(loop, T, dt_save=0.01, record="all",
                   options=SolverOptions(method="dopri5", rtol=1e-12, atol=1e-12))
    assert res.status == "ok"
    A, B = _A_N(B4)  # N' = A_N N + B_N Psi(u), Psi = [L_g L_f^i h] u (the nominal model's)
    ref = solve_ivp(lambda t, N: A @ N + B @ (lglf * _u_of_t(t)), (0.0, T), np.zeros(3),
                    t_eval=res.t, rtol=1e-13, atol=1e-13, method="DOP853")
    N = np.array([res.signal(f"N.{i}") for i in (1, 2, 3)])
    scale = np.abs(ref.y).max(axis=1, keepdims=True)  # N.3 reaches ~1e6
    assert np.max(np.abs(N - ref.y) / scale) < 1e-10
    # M's first row is 0, so z_1 = zeta_1 = y: the estimate of T(x) differs from the
    # filtered state only below the first row, by N pi_hat (0 here: gamma_pi = 0)
    assert np.array_equal(res.signal("z_hat.1"), res.signal("zf_hat.1"))


def test_transformed_system_7_equals_the_original_under_z_equal_zeta_minus_M_pi():
    """At random points, d/dt (zeta - M pi) from (5) and (8) equals the kernel's (7)."""
    m, kern, nominal, lglf, obs = _robot_observer()
    n = 4
    pvec = np.array(list(nominal.values()))
    rng = np.random.default_rng(7)
    A_c = np.eye(n, k=1)
    _, B = _A_N(B4)
    A, _ = _A_N(B4)
    for _ in range(20):
        zeta = rng.normal(size=n) * np.array([1.0, 5.0, 50.0, 500.0])
        N = rng.normal(size=n - 1) * np.array([10.0, 1e3, 1e5])
        pi, u = rng.uniform(-0.4, 0.4), rng.uniform(-50, 50)
        M = np.concatenate([[0.0], N])
        z = zeta - M * pi
        # the original (5): zeta' = A_c zeta + psi_o(zeta, u) + Psi(u) pi
        psi = np.empty(n + 1)
        kern.psi(zeta, zeta[0], pvec, np.empty(3 * n + n * n), psi)
        psi_o = np.concatenate([psi[1:n] * u, [psi[0] + psi[n] * u]])
        Psi = lglf * u
        dzeta = A_c @ zeta + psi_o + Psi * pi
        dM = np.concatenate([[0.0], A @ N + B @ Psi])
        want = dzeta - dM * pi
        # the kernel's z' with the observer's corrections off (S_o = 0, theta = 0)
        x = np.concatenate([z, np.zeros(n), N, [pi]])
        dx = obs.dynamics(x, y=z[0], u=u)
        np.testing.assert_allclose(dx[:n], want, rtol=1e-10, atol=1e-10 * np.abs(want).max())
        # (7) itself: A_c z + psi_o(zeta) + b beta pi, beta = N_1 + Psi_1
        beta = N[0] + Psi[0]
        np.testing.assert_allclose(want, A_c @ z + psi_o + np.array(B4) * beta * pi,
                                   rtol=1e-10, atol=1e-10 * np.abs(want).max())
        np.testing.assert_allclose(dx[2 * n:3 * n - 1], A @ N + B @ Psi, rtol=1e-12)


def _robot_loop(fault_observer: bool):
    d = SlidingDesign(xi=(10.0,), fault_observer=fault_observer, gamma_pi=0.0)
    ref = SinusoidReference(amplitude=1.0, frequency=2.0, phase=math.pi / 2, offset=1.0)
    m = flexjoint_affine()
    true = dict(m.params)
    return SlidingLoop(m, ref, d, true_params=true, nominal_params=NOMINAL)


def test_with_the_pi_term_off_the_loop_is_the_plain_sliding_loop_bit_for_bit():
    opts = SolverOptions(method="rk4", h=5e-4)
    runs = [simulate(_robot_loop(f), 0.5, dt_save=1e-3, options=opts,
                     record=["y", "u", "S_o", "S_c", "z_hat.1", "z_hat.2", "z_hat.3",
                             "z_hat.4", "eta"])
            for f in (False, True)]
    for lab in ("y", "u", "S_o", "S_c", "z_hat.1", "z_hat.2", "z_hat.3", "z_hat.4", "eta"):
        assert np.array_equal(runs[0].signal(lab), runs[1].signal(lab)), lab


PENDULUM = dict(states=["q", "dq"], f=["dq", "-a*sin(q)"], g=["0", "b"], h="q",
                params={"a": 9.81, "b": 2.0})


def _pendulum(gamma_pi, fault="5:-0.2", **kw):
    # the frictionless pendulum is of class (5): L_f^2 h = -a sin y depends on y only, and
    # L_g L_f h = b is constant (output injection)
    m = AffineModel(**PENDULUM)
    d = SlidingDesign(fault_observer=True, gamma_pi=gamma_pi, **kw)
    ref = SinusoidReference(amplitude=1.0, frequency=2.0, phase=math.pi / 2, offset=1.0)
    return SlidingLoop(m, ref, d, fault=ActuatorFault.from_text(fault) if fault else None)


def test_the_fault_is_estimated_on_a_plant_of_class_5():
    opts = SolverOptions(method="dopri5", rtol=1e-8, atol=1e-8)
    res = simulate(_pendulum(1e4), 9.0, dt_save=1e-3, options=opts,
                   record=["pi_hat", "pi_true", "y", "yr"])
    t, ph = res.t, res.signal("pi_hat")
    assert np.array_equal(res.signal("pi_true"), np.where(t >= 5.0, -0.2, 0.0))
    assert np.max(np.abs(ph[t < 5.0])) < 1e-6  # exact model: nothing to estimate before
    assert ph[-1] == pytest.approx(-0.2, abs=0.02)  # 90 % of the step within 4 s
    # and the estimate pays: the tracking error after the fault is smaller with it
    off = simulate(_pendulum(0.0), 9.0, dt_save=1e-3, options=opts, record=["y", "yr"])
    late = t >= 7.0
    e_on = np.abs(res.signal("y") - res.signal("yr"))[late].max()
    e_off = np.abs(off.signal("y") - off.signal("yr"))[late].max()
    assert e_on < 0.25 * e_off


def test_what_the_fault_observer_refuses():
    with pytest.raises(ParameterError, match="depends on q"):  # L_g L_f h = b (1 + q^2)
        m = AffineModel(["q", "dq"], f=["dq", "-sin(q)"], g=["0", "1 + q**2"], h="q")
        ref = SinusoidReference(amplitude=1.0, frequency=2.0, phase=0.0, offset=0.0)
        SlidingLoop(m, ref, SlidingDesign(fault_observer=True))
    with pytest.raises(ParameterError, match="dead or reversed"):
        ActuatorFault.from_text("5:-1")
    with pytest.raises(ParameterError, match="empty"):
        _pendulum(1.0, pi_box=(0.3, 0.1))
    with pytest.raises(ParameterError, match="sampled-data"):
        _pendulum(1.0).sampled(1e-3)


def test_the_detector_on_a_known_signal():
    from adaptctl.scenarios.sliding_pendulum_fault import detection

    t = np.arange(0.0, 10.0, 0.01)
    ph = np.where(t < 5.0, 0.02, 0.02 - 0.2 * (1 - np.exp(-(t - 5.0))))  # 63 % after 1 s
    d = detection(t, ph, arm=2.0, threshold=0.15, onset=5.0)
    assert d["pi_hat_armed"] == 0.02 and not d["false_alarm"]
    want = 5.0 - math.log(1 - 0.15 / 0.2)  # |pi_hat - pi_hat(2 s)| = 0.15 first
    assert d["fault_detected_at"] == pytest.approx(want, abs=0.011)
    assert d["detection_delay"] == pytest.approx(want - 5.0, abs=0.011)
    early = detection(t, ph, arm=2.0, threshold=0.15, onset=None)  # no fault: a false alarm
    assert early["false_alarm"] and early["detection_delay"] is None
    assert detection(t, np.full_like(t, 0.3), 2.0, 0.15, 5.0)["fault_detected_at"] is None


def test_the_fault_scenario_from_the_cli(tmp_path, capsys):
    import json

    from adaptctl.cli import main

    assert main(["run", "sliding-pendulum-fault", "--set", "T=8", "--out", str(tmp_path / "f"),
                 "--quiet"]) == 0
    s = json.loads((tmp_path / "f" / "summary.json").read_text())
    assert s["fault_time"] == 5.0 and s["pi_true"] == -0.2 and not s["false_alarm"]
    assert 0.3 < s["detection_delay"] < 3.0 and -0.2 < s["pi_hat_final"] < -0.13
    assert main(["run", "sliding-pendulum-fault", "--set", "fault=none", "--set", "T=8",
                 "--set", "noise_std=1e-3", "--out", str(tmp_path / "n"), "--quiet"]) == 0
    s = json.loads((tmp_path / "n" / "summary.json").read_text())
    assert s["fault_time"] is None and s["fault_detected_at"] is None and not s["false_alarm"]
    capsys.readouterr()
    assert main(["run", "sliding-pendulum-fault", "--set", "fault=5:-1.5", "--out",
                 str(tmp_path / "b")]) == 2
    assert "dead or reversed" in capsys.readouterr().err


def test_a_scenario_file_declares_the_fault(tmp_path, capsys):
    import json
    from pathlib import Path

    from adaptctl.cli import main

    root = Path(__file__).resolve().parents[2]
    f = root / "examples" / "pendulum_fault.toml"
    assert main(["run", str(f), "--set", "T=8", "--out", str(tmp_path / "f"), "--quiet"]) == 0
    s = json.loads((tmp_path / "f" / "summary.json").read_text())
    assert main(["run", "sliding-pendulum-fault", "--set", "T=8", "--out",
                 str(tmp_path / "b"), "--quiet"]) == 0
    built = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert s["fault_time"] == 5.0 and not s["false_alarm"]
    assert s["pi_hat_final"] == pytest.approx(built["pi_hat_final"], abs=1e-3)
    assert s["fault_detected_at"] == pytest.approx(built["fault_detected_at"], abs=0.01)
    # the schedule is text, parsed number by number; a Khalil file has no [fault]
    bad = tmp_path / "bad.toml"
    bad.write_text(f.read_text().replace('schedule = "5:-0.2"', 'schedule = "5:-2"'))
    capsys.readouterr()
    assert main(["run", str(bad), "--out", str(tmp_path / "x")]) == 2
    assert "dead or reversed" in capsys.readouterr().err
    khalil = tmp_path / "k.toml"
    khalil.write_text((root / "examples" / "pendulum.toml").read_text()
                      + '\n[fault]\nschedule = "5:-0.2"\n')
    assert main(["run", str(khalil), "--out", str(tmp_path / "y")]) == 2
    assert "[fault] belongs to an [affine]" in capsys.readouterr().err


def test_the_default_b_is_that_of_18_and_a_b_that_does_not_fit_gamma_is_refused():
    from adaptctl.design.sliding import default_b

    m, kern, nominal, lglf, obs = _robot_observer()
    d = FaultSlidingObserver(obs.psi, obs.nominal, obs.Gamma, obs.theta0)  # no b given
    assert d.b == default_b(4) == B4  # (s + 1)^3, as Gamma was built with
    A, _ = _A_N(d.b)
    assert np.all(np.linalg.eigvals(A).real < 0)  # A_N Hurwitz: N stays bounded
    with pytest.raises(ParameterError, match="not -A_c b - sigma b"):
        FaultSlidingObserver(obs.psi, obs.nominal, obs.Gamma, obs.theta0, b=(1.0, 2.0, 2.0, 1.0))
    g = tuple(-np.eye(4, k=1) @ np.ones(4) - np.ones(4))  # b = 1s: (s+1)(s^2+1), not Hurwitz
    with pytest.raises(ParameterError, match="does not fit.*not Hurwitz"):
        FaultSlidingObserver(obs.psi, obs.nominal, g, obs.theta0, b=(1.0, 1.0, 1.0, 1.0))
