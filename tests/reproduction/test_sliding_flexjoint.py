"""The sliding paper's flexible-joint robot, Figs. 1 and 2 (docs/sliding.md).

Numbers from an independent reconstruction (LSODA, max step 5e-4; spec B.6/B.7 of the
project's reconstruction): nominal max|y - y_r| on [5, 10] s = 0.0098, u in [-116, 142]
for t > 1 s, 2-5 du/dt sign changes per second; uncertain (+5 %, noise 1e-3, |u| <= 100)
max|e| ~ 0.005, u in [-60, 84], hundreds of sign changes per second.
"""

import numpy as np
import pytest

from adaptctl.cli import main
from adaptctl.scenarios import get
from adaptctl.sim import simulate


@pytest.fixture(scope="module")
def nominal():
    return get("sliding-flexjoint-nominal").run()


@pytest.fixture(scope="module")
def uncertain():
    return get("sliding-flexjoint-uncertain").run()


def _metrics(run):
    res, setup, values = run
    return get("sliding-flexjoint-nominal").metrics(res, setup, values)


def test_nominal_tracks_as_the_reconstruction_reports(nominal):
    res = nominal[0]
    assert res.status == "ok"
    m = _metrics(nominal)
    assert m["max_error_5_10s"] == pytest.approx(0.0098, rel=0.05)
    lo, hi = m["u_range_after_1s"]
    assert lo == pytest.approx(-116, abs=2) and hi == pytest.approx(142, abs=2)
    assert m["chattering_after_1s"]["sign_changes_per_s"] < 10


def test_the_sliding_condition_21_holds_and_the_observer_slides_first(nominal, uncertain):
    """Condition (21), theta_1 > |z~_2|, as the recorded margin; Remark 4.1 as times."""
    for run in (nominal, uncertain):
        res = run[0]
        margin = res.signal("sliding_margin")
        want = np.abs(res.signal("theta_o.1")) - np.abs(res.signal("Y.d1") - res.signal("z_hat.2"))
        assert np.array_equal(margin, want)
        m = _metrics(run)
        assert m["observer_first"] is True
        assert m["observer_surface_reached_at"] < m["controller_surface_reached_at"] < 0.5
        assert m["sliding_margin_min"] == pytest.approx(margin[res.t >= m[
            "observer_surface_reached_at"]].min())
        assert 0.3 < m["sliding_margin_min"] < 1.0  # it holds, with theta_1 ~ 1


def test_uncertain_tracks_with_limited_u_and_chatters(nominal, uncertain):
    res = uncertain[0]
    assert res.status == "ok"
    m = _metrics(uncertain)
    assert m["max_error_5_10s"] < 0.007
    lo, hi = m["u_range_after_1s"]
    assert lo == pytest.approx(-60, abs=3) and hi == pytest.approx(84, abs=3)
    assert np.max(np.abs(res.signal("u"))) <= 100.0
    ch_u, ch_n = m["chattering_after_1s"], _metrics(nominal)["chattering_after_1s"]
    assert ch_u["sign_changes_per_s"] > 30 * ch_n["sign_changes_per_s"]
    assert ch_u["total_variation_per_s"] > 2 * ch_n["total_variation_per_s"]
    assert ch_u["high_frequency_power_share"] > ch_n["high_frequency_power_share"]


def test_default_integration_is_converged(nominal, uncertain):
    # against dopri5 at 1e-10 (itself within 2e-8 / 1e-2 in u of RK4 at h = 1e-5)
    for run, tol_u, tol_y in ((nominal, 1e-5, 1e-8), (uncertain, 1e-2, 2e-5)):
        res, setup, _ = run
        assert res.stats["method"] == "dopri5"
        fine = simulate(setup.loop, setup.t_final, dt_save=setup.dt_save, method="dopri5",
                        rtol=1e-10, atol=1e-10)
        assert np.max(np.abs(fine.signal("u") - res.signal("u"))) < tol_u
        assert np.max(np.abs(fine.signal("y") - res.signal("y"))) < tol_y


def test_gains_adapt_with_the_paper_signs(uncertain):
    res = uncertain[0]
    th = np.column_stack([res.signal(f"theta_o.{i}") for i in range(1, 5)])
    assert th[0].tolist() == [-1.0, -150.0, -7500.0, -125000.0]
    assert np.all(th < 0) and np.all(np.abs(th[-1]) < np.abs(th[0]))
    assert np.all(res.signal("eta") < 0)


def test_cli_run_writes_the_contract_columns_and_the_figure(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "sliding-flexjoint-nominal", "--out", str(out), "--plot", "--quiet",
                 "--set", "T=2"]) == 0
    head = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert head == (["t", "y", "yr", "u"] + [f"z_hat.{i}" for i in range(1, 5)]
                    + [f"theta_o.{i}" for i in range(1, 5)] + ["eta"])
    assert (out / "figure.png").stat().st_size > 10_000
    import json

    s = json.loads((out / "summary.json").read_text())
    assert s["chattering"]["grid_s"] == 1e-3 and "u_range_after_1s" in s


def test_modes_the_sliding_loop_lacks_are_refused_with_a_message(capsys):
    assert main(["run", "sliding-flexjoint-nominal", "--quiet", "--feedback", "state"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "output feedback only" in err


def test_the_sampled_sliding_controller_is_euler_discrete_and_tends_to_the_continuous():
    # Ts > 0: the observer and the controller step by forward Euler at the samples, u held
    # (adaptctl.sim.euler); the tracking tends to the continuous loop's as Ts shrinks
    import numpy as np

    from adaptctl.scenarios import get
    from adaptctl.sim import simulate

    sc = get("sliding-flexjoint-nominal")
    cont, _ = sc.build({"T": "3"})
    ref = simulate(cont.loop, 3.0, options=cont.options, dt_save=1e-3, params=cont.params)
    dev = []
    for Ts in (1e-3, 2.5e-4):
        s, _ = sc.build({"T": "3", "Ts": str(Ts)})
        assert type(s.loop.engine.component("controller")).__name__ == "EulerSampled"
        assert s.design["sampling"]["discrete_law"] == 1
        r = simulate(s.loop, 3.0, options=s.options, dt_save=1e-3, params=s.params)
        assert r.ok
        dev.append(np.abs(r.signal("y") - ref.signal("y")).max())
    assert dev[1] < dev[0] / 2.5, dev  # first order in Ts
    # u is held between the samples
    s, _ = sc.build({"T": "0.1", "Ts": "1e-2"})
    r = simulate(s.loop, 0.1, options=s.options, dt_save=2.5e-3, params=s.params)
    u = r.signal("u")[:-1].reshape(-1, 4)
    np.testing.assert_array_equal(u, u[:, :1].repeat(4, axis=1))


def test_the_first_rho_observer_errors_shrink_as_theta_grows():
    """After (31): the first rho = 2 transformed errors are small for large theta, the
    others only bounded (examples/sliding_theta_study.py; docs/sliding.md)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / "sliding_theta_study.py"
    spec = importlib.util.spec_from_file_location("sliding_theta_study", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    lo, hi = mod.study([20.0, 200.0], T=6.0)
    assert lo["status"] == hi["status"] == "ok"
    assert hi["z1"] < lo["z1"] / 3 and hi["z2"] < lo["z2"] / 3
    assert hi["z3"] < 1e3 and hi["z4"] < 1e4  # bounded, not small
