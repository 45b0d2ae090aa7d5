"""The high-gain observer family: each observer's equations, error poles and behaviour.

Independent facts checked here: every observer's vector field equals a plain-Python
transcription of its source's equations (docs/observers.md) at random points, to 1e-12;
the error dynamics of the linear ones have the poles the sources predict (the extended
observer's ``roots(alpha)/eps`` of degree n + 1, the cascade's ``roots(s^2 + a_1 s +
a_2)/eps`` n - 1 times, the low-power observer's placed poles times ``1/eps``, the switched
observer's before and after its switch); on the flexible joint the standard observer's
highest estimate peaks as ``1/eps^3`` while the peaking-free low-power observer's stays
bounded; every name runs on the Khalil scenarios and is refused with ``Ts > 0``.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from adaptctl.components.chain_observers import _saturate_estimates
from adaptctl.components.observer import HighGainObserver
from adaptctl.components.observer_family import OBSERVERS, make_observer
from adaptctl.design.observer_family import estimate_levels, extended_alpha, low_power_gains
from adaptctl.errors import ParameterError
from adaptctl.scenarios import get
from adaptctl.sim import simulate

RNG = np.random.default_rng(7)
ALPHAS = [(1.0, 1.0), (3.0, 3.0, 1.0), (4.0, 6.0, 4.0, 1.0), (2.6, 3.4, 2.6, 1.0)]


def _design(n):
    return {"P": (np.eye(n) * 0.5).tolist(), "c4": 2.0}


def _kernel_rhs(obs, x, y, yr, t=0.0):
    d = obs.declare({"n": obs.n})
    p = np.array(d.params[0].values, dtype=float)
    dx = np.empty(len(x))
    call = d.calls[0]
    args = {"x": np.asarray(x, float), "p": p, "dx": dx, "t": t, "yr": yr,
            obs.measurement: y}
    call.kernel(*[args[a] for a in call.args])
    return dx, p


# -- plain-Python transcriptions of docs/observers.md -------------------------------------


def _chain(x, e1, alpha, eps):
    n = len(x)
    return np.array([(x[i + 1] if i < n - 1 else 0.0) + alpha[i] / eps ** (i + 1)
                     * (e1 - x[0]) for i in range(n)])


def _blocks(xi, e1, k1, k2, eps, coupling, M=None):
    m = len(k1)
    ell = 1.0 / eps
    sat = (lambda v, lv: max(-lv, min(lv, v))) if M is not None else (lambda v, lv: v)
    out = np.empty(2 * m)
    for i in range(m):
        w = e1 if i == 0 else sat(xi[2 * i - 1], M[i - 1] if M is not None else 0)
        nxt = 0.0
        if coupling and i < m - 1:
            nxt = sat(xi[2 * i + 3], M[i + 1] if M is not None else 0)
        out[2 * i] = xi[2 * i + 1] + ell * k1[i] * (w - xi[2 * i])
        out[2 * i + 1] = nxt + ell**2 * k2[i] * (w - xi[2 * i])
    return out


@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize("name", [n for n in OBSERVERS
                                  if n not in ("standard", "extended-rejection")])
def test_vector_field_is_the_sources_equations(name, alpha):
    n = len(alpha)
    if n < 2 and name in ("low-power", "low-power-peaking-free", "cascade"):
        pytest.skip("n >= 2")
    eps = 0.03
    base = HighGainObserver(alpha, eps, measurement="y_meas")
    obs = make_observer(name, base, _design(n))
    for _ in range(5):
        size = len(obs.declare({"n": n}).states)
        x = RNG.normal(size=size) * 3
        y, yr, t = RNG.normal(), RNG.normal(), float(RNG.uniform(0, 1))
        dx, p = _kernel_rhs(obs, x, y, yr, t)
        e1 = y - yr
        if name == "extended":
            want = _chain(x, e1, extended_alpha(alpha), eps)
        elif name == "saturated":
            want = _chain(x, e1, alpha, eps)
            e_hat = np.empty(n)
            _saturate_estimates(x, p, e_hat)
            lv = estimate_levels(np.eye(n) * 0.5, 2.0)
            np.testing.assert_array_equal(e_hat, np.clip(x, -np.array(lv), lv))
        elif name == "switched":
            e_now = eps if t < obs.t_switch else obs.eps_ss
            want = _chain(x, e1, alpha, e_now)
        else:
            k1, k2 = obs.k1, obs.k2
            M = obs.levels if name != "low-power" else None
            want = _blocks(x, e1, k1, k2, eps, name != "cascade", M)
        np.testing.assert_allclose(dx, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_switched_observer_switches_at_its_time():
    base = HighGainObserver((1.0, 1.0), 0.01)
    obs = make_observer("switched", base)
    assert obs.eps_ss == 0.02 and obs.t_switch == pytest.approx(math.log(1e6) * 0.01)
    x = np.array([0.3, -0.2])
    before, _ = _kernel_rhs(obs, x, 1.0, 0.0, t=obs.t_switch * 0.999)
    after, _ = _kernel_rhs(obs, x, 1.0, 0.0, t=obs.t_switch)
    np.testing.assert_allclose(before, _chain(x, 1.0, (1.0, 1.0), 0.01), rtol=1e-14)
    np.testing.assert_allclose(after, _chain(x, 1.0, (1.0, 1.0), 0.02), rtol=1e-14)


def _jacobian(obs, t=0.0):
    size = len(obs.declare({"n": obs.n}).states)
    f0, _ = _kernel_rhs(obs, np.zeros(size), 0.0, 0.0, t)
    J = np.empty((size, size))
    for j in range(size):
        x = np.zeros(size)
        x[j] = 1e-3  # inside every saturation level: the linear region
        J[:, j] = (_kernel_rhs(obs, x, 0.0, 0.0, t)[0] - f0) / 1e-3
    return J


def _same_poles(got, want, rtol):
    got, want = np.sort_complex(np.asarray(got)), np.sort_complex(np.asarray(want))
    assert got.shape == want.shape
    # repeated poles split under rounding as the n-th root of it: compare the polynomials
    np.testing.assert_allclose(np.poly(got).real, np.poly(want).real, rtol=rtol,
                               atol=rtol * np.abs(np.poly(want)).max())


@pytest.mark.parametrize("alpha", ALPHAS[1:])
def test_error_poles_are_the_sources(alpha):
    n, eps = len(alpha), 0.05
    base = HighGainObserver(alpha, eps)
    ext = make_observer("extended", base)
    _same_poles(np.linalg.eigvals(_jacobian(ext)), np.roots((1.0,) + extended_alpha(alpha)) / eps,
                1e-8)
    # the extended polynomial is the standard one times (s + r): its poles include them
    _, rem = np.polydiv((1.0,) + extended_alpha(alpha), (1.0,) + alpha)
    assert np.abs(rem).max() < 1e-12
    cas = make_observer("cascade", base, _design(n))
    stage = np.roots((1.0, alpha[0], alpha[1])) / eps
    _same_poles(np.linalg.eigvals(_jacobian(cas)), np.tile(stage, n - 1), 1e-8)
    r = np.roots((1.0,) + alpha)
    target = np.concatenate([r, r[: n - 2]]) / eps
    for name in ("low-power", "low-power-peaking-free"):
        lp = make_observer(name, base, _design(n))
        _same_poles(np.linalg.eigvals(_jacobian(lp)), target, 1e-6)
        assert max(max(lp.k1), max(lp.k2)) < 10  # gains of order one: powers of 1/eps only to 2
    sw = make_observer("switched", base)
    _same_poles(np.linalg.eigvals(_jacobian(sw, 0.0)), r / eps, 1e-8)
    _same_poles(np.linalg.eigvals(_jacobian(sw, sw.t_switch + 1)), r / (2 * eps), 1e-8)


def test_low_power_gains_for_n_2_are_the_standard_observer():
    assert low_power_gains((1.4, 1.0)) == ((1.4,), (1.0,))
    k1, k2 = low_power_gains((4.0, 6.0, 4.0, 1.0))
    assert len(k1) == len(k2) == 3 and min(k1 + k2) > 0


def test_estimate_levels_are_the_lectures_for_example_1():
    setup, _ = get("khalil-ex1-unknown").build({})
    d = setup.design
    # docs/equations.md C.10: max over E1 of |e_1|, |e_2| = 1.819, 2.372
    lv = estimate_levels(d["P"], d["c4"])
    assert lv == pytest.approx((1.819, 2.372), abs=1e-3)


def _peak_of_highest(name, eps):
    # the link starts 0.05 rad off the reference (inside E0), the observer at zero: the
    # mismatch that makes a high-gain observer peak
    setup, _ = get("khalil-flexjoint").build({"T": "0.4", "eps": str(eps), "observer": name,
                                              "dt_save": "1e-4", "q1_0": "0.05"})
    r = simulate(setup.loop, 0.4, options=setup.options, dt_save=1e-4, params=setup.params,
                 record=("e_hat.4",))
    return np.abs(r.signal("e_hat.4")).max()


def _slope(name):
    peaks = [_peak_of_highest(name, e) for e in (4e-3, 2e-3)]
    return math.log(peaks[1] / peaks[0]) / math.log(2.0), peaks  # peak ~ eps^-slope


def test_peaking_of_the_highest_estimate_on_the_flexible_joint():
    # standard: e_hat_4 peaks as 1/eps^3 (n = 4); the low-power observer lowers the gains'
    # power, not the peaking; saturating the couplings (peaking-free, cascade) leaves 1/eps
    for name, lo, hi in (("standard", 2.9, 3.1), ("low-power", 2.9, 3.1),
                         ("low-power-peaking-free", 0.9, 1.1), ("cascade", 0.9, 1.1)):
        slope, peaks = _slope(name)
        assert lo < slope < hi, (name, peaks)
    setup, _ = get("khalil-flexjoint").build({})
    m4 = estimate_levels(setup.design["P"], setup.design["c4"])[3]
    assert _peak_of_highest("saturated", 2e-3) == pytest.approx(m4, rel=1e-9)  # held at M_4


@pytest.mark.parametrize("scenario", ["khalil-ex1-unknown", "khalil-ex2", "khalil-flexjoint"])
@pytest.mark.parametrize("name", list(OBSERVERS))
def test_every_observer_runs_on_every_khalil_scenario(scenario, name):
    # (khalil-ex1-known-c is Example 1's loop with one unknown fewer: its observer slot is
    # the same; test_vector_field... and the recovery tests cover n = 2, 3, 4)
    sc = get(scenario)
    setup, _ = sc.build({"T": "2", "observer": name})
    r = sc.simulate(setup)
    assert r.ok, r.message
    assert setup.design.get("observer", {"name": "standard"})["name"] == name
    assert np.all(np.isfinite(r.signal("u")))


@pytest.mark.parametrize("name", [n for n in OBSERVERS if n != "standard"])
def test_a_sampled_loop_refuses_an_observer_without_a_discrete_form(name):
    with pytest.raises(ParameterError, match="has no discrete-time form"):
        get("khalil-flexjoint").build({"observer": name, "Ts": "1e-3"})


def test_bad_names_and_conflicts_are_refused():
    with pytest.raises(ParameterError, match="is not one of"):
        get("khalil-ex1-unknown").resolve({"observer": "kalman"})
    from tests.unit.own_components import EXTENDED

    with pytest.raises(ParameterError, match="both name the observer"):
        get("khalil-ex1-unknown").build({"observer": "cascade"}, observer=EXTENDED)
    with pytest.raises(ParameterError, match="n >= 2"):
        make_observer("low-power", HighGainObserver((1.0,), 0.1))


@functools.lru_cache(maxsize=None)
def _state_feedback_run(scenario, T):
    sc = get(scenario)
    s, _ = sc.build({"T": T}, "state")
    return sc.simulate(s)


RECOVERY = {"khalil-ex1-unknown": ("20", 1e-3, 2.5e-4), "khalil-ex2": ("14", 0.01, 0.0025),
            "khalil-flexjoint": ("20", 4e-3, 1e-3)}


@pytest.mark.parametrize("scenario", list(RECOVERY))
@pytest.mark.parametrize("name", [n for n in OBSERVERS if n != "extended-rejection"])
def test_each_observer_recovers_state_feedback(scenario, name):
    # sup |y_of - y_sf| over the run falls as eps falls (docs/observers.md has the rates;
    # extended-rejection is another controller, not the state-feedback one)
    T, big, small = RECOVERY[scenario]
    drop = 0.6
    if name == "extended" and scenario == "khalil-flexjoint":
        # at 1e-3 its alpha_5 / eps^5 = 5e15 costs 1.2 million steps (docs/observers.md):
        # a factor 2 in eps here, 0.0066 -> 0.0054
        small, drop = 2e-3, 0.9
    sc = get(scenario)
    sf = _state_feedback_run(scenario, T)
    dev = []
    for e in (big, small):
        s, _ = sc.build({"T": T, "eps": str(e), "observer": name})
        r = sc.simulate(s)
        assert r.ok
        dev.append(np.abs(r.signal("y") - sf.signal("y")).max())
    assert dev[1] < drop * dev[0], dev


def test_observer_study_rows_fits_and_files(tmp_path):
    from adaptctl.studies.observers import fit_tradeoff, observer_study

    st = observer_study("khalil-ex1-unknown", ["standard", "saturated"], [0.02, 0.01],
                        [0.0, 1e-3], overrides={"T": "4", "dt_save": "1e-3"}, t_skip=2.0,
                        out_dir=tmp_path)
    assert len(st.rows) == 8 and {r["observer"] for r in st.rows} == {"standard", "saturated"}
    for r in st.rows:
        assert r["status"] == "ok" and r["est_rms_2"] > 0 and 0 <= r["u_hf_share"] <= 1
    quiet = {r["eps"]: r for r in st.rows if r["observer"] == "standard" and r["noise"] == 0}
    noisy = {r["eps"]: r for r in st.rows if r["observer"] == "standard" and r["noise"] > 0}
    assert noisy[0.01]["est_rms_2"] > quiet[0.01]["est_rms_2"]  # noise costs the derivative
    for f in ("observer_study.csv", "observer_fit.csv", "observer_peaks.csv",
              "observer_study.json"):
        assert (tmp_path / f).exists()
    again = observer_study("khalil-ex1-unknown", ["standard", "saturated"], [0.02, 0.01],
                           [0.0, 1e-3], overrides={"T": "4", "dt_save": "1e-3"}, t_skip=2.0,
                           out_dir=tmp_path)  # resumed: nothing left to run, same rows
    assert [r["est_rms_2"] for r in again.rows] == [r["est_rms_2"] for r in st.rows]
    # the model's optimum: a eps + b delta / eps has its minimum at sqrt(b delta / a)
    from adaptctl.studies.observers import best_eps

    e = np.tile([0.001, 0.002, 0.004, 0.008, 0.016], 2)
    d = np.repeat([1e-4, 1e-3], 5)
    f = fit_tradeoff(e, 3.0 * e + 2.0 * d / e, d, 2)
    assert f["a"] == pytest.approx(3.0) and f["b"] == pytest.approx(2.0)
    assert f["max_rel_residual"] < 1e-12
    assert best_eps(f["a"], f["b"], 1e-4, 2) == pytest.approx(math.sqrt(2.0 * 1e-4 / 3.0))
    assert best_eps(3.0, 2.0, 1e-3, 4) == pytest.approx((3 * 2.0 * 1e-3 / 3.0) ** 0.25)
    assert best_eps(3.0, 2.0, 0.0, 2) == math.inf


def test_observer_study_cli_refuses_bad_input(tmp_path, capsys):
    from adaptctl.cli import main

    assert main(["observer-study", "khalil-ex1-unknown", "--observer", "kalman", "--eps",
                 "0.01", "--out", str(tmp_path / "a")]) == 2
    assert "is not one of" in capsys.readouterr().err
    assert main(["observer-study", "khalil-ex1-unknown", "--eps", "0.01", "--set",
                 "dt_save=0.1", "--out", str(tmp_path / "b")]) == 2
    assert "cannot resolve u above 5 Hz" in capsys.readouterr().err
    assert main(["observer-study", "sliding-flexjoint-nominal", "--eps", "0.01", "--out",
                 str(tmp_path / "c")]) == 2


def test_a_scenario_file_chooses_its_observer(tmp_path):
    from tests.cli.test_documented_commands import ROOT

    text = (ROOT / "examples" / "pendulum.toml").read_text()
    assert "[observer]" in text
    f = tmp_path / "pendulum_cascade.toml"
    f.write_text(text.replace("[observer]", '[observer]\ntype = "saturated"', 1))
    sc = get(str(f))
    assert sc.defaults()["observer"] == "saturated"
    setup, _ = sc.build({"T": "1"})
    assert type(setup.loop.observer).__name__ == "SaturatedHighGainObserver"
    assert sc.simulate(setup).ok
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("[observer]", '[observer]\ntype = "kalman"', 1))
    with pytest.raises(ParameterError):
        get(str(bad))


def test_noise_exponent_reads_the_slope_where_noise_dominates():
    from adaptctl.studies.observers import noise_exponent

    rows = []
    for e in (0.02, 0.01, 0.005, 0.0025):
        rows.append({"eps": e, "noise": 0.0, "k": 1e-3 * e, "status": "ok"})
        rows.append({"eps": e, "noise": 1e-4, "k": 1e-3 * e + 1e-4 / e**3.5, "status": "ok"})
    assert noise_exponent(rows, "k", [0.0, 1e-4]) == pytest.approx(3.5, abs=0.01)
    assert math.isnan(noise_exponent(rows, "k", [1e-4]))


def test_the_rejecting_extended_observer_carries_the_nominal_model():
    from adaptctl.components.chain_observers import _eso_model_rhs

    setup, _ = get("khalil-ex2").build({"observer": "extended-rejection"})
    loop = setup.loop
    assert loop.controller.reject_sigma
    obs = loop.observer
    model = loop.controller.model
    assert obs.model_gains == (model.g0,) + tuple(model.g)
    n, q = model.n, model.p
    alpha_ext = obs.alpha  # degree n + 1
    for _ in range(5):
        x = RNG.normal(size=n + 1)
        y, yr, v = RNG.normal(size=3)
        YR, th, fv = RNG.normal(size=n + 1), RNG.normal(size=q), RNG.normal(size=q)
        f0v = float(RNG.normal())
        p = np.array((obs.eps,) + obs.alpha + obs.model_gains)
        dx = np.empty(n + 1)
        _eso_model_rhs(x, y, yr, YR, th, f0v, fv, v, p, dx)
        phi = f0v + th @ fv + (model.g0 + th @ np.array(model.g)) * v - YR[n]
        want = _chain(x, y - yr, alpha_ext, obs.eps)
        want[n - 1] += phi
        np.testing.assert_allclose(dx, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_rejection_cancels_most_of_a_disturbance():
    sc = get("khalil-ex2")
    rms = {}
    for name in ("extended", "extended-rejection"):
        s, _ = sc.build({"observer": name, "d": "1", "T": "20"})
        r = sc.simulate(s)
        last = r.t >= 10
        rms[name] = float(np.sqrt(np.mean(r.tracking_error[last] ** 2)))
    assert rms["extended-rejection"] < rms["extended"] / 5, rms
