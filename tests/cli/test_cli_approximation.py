"""adaptctl run on the approximation-based scenarios: every family through --set, the files'
columns (approx_error, weight_norm), the designed ultimate_bound in summary.json, and clear
refusals (docs/approximation-control.md)."""

import csv
import json

import numpy as np
import pytest

from adaptctl.cli import main


def test_run_writes_approx_error_weight_norm_and_the_designed_bound(tmp_path, capsys):
    out = tmp_path / "sk"
    rc = main(["run", "seshagiri-khalil", "--feedback", "state", "--set", "approximator=spline",
               "--set", "N=40", "--set", "T=30", "--out", str(out), "--plot", "--quiet"])
    assert rc == 0, capsys.readouterr().err
    s = json.loads((out / "summary.json").read_text())
    assert s["ultimate_bound"] == 0.5 and s["bound_met_last_10s"] is True
    assert s["max_norm_e_last_10s"] <= s["ultimate_bound"]
    assert s["max_error_last_10s"] <= s["max_norm_e_last_10s"]  # |e_1| <= ||e||
    assert s["N"] == 36 and s["approximator"] == "spline"  # the size closest to 40: 6 x 6
    # the smooth-control measures after the transient (10 s): in state feedback u is smooth
    w = s["u_smoothness"]
    assert w["window_s"] == [10.0, 30.0] and w["cutoff_hz"] == 5.0 and w["resampled"]
    assert 0 <= s["u_hf_power_share"] <= 0.05 and s["u_sign_changes_per_s"] <= 5
    assert 0 < s["u_total_variation_per_s"] < 50
    # F - F_hat with the final weights along the last 10 s of the orbit: near the error of
    # the moving weights, as the smooth weights move slowly
    assert s["approx_error_rms_on_orbit"] == pytest.approx(s["rms_approx_error_last_10s"],
                                                           rel=0.1)
    d = s["design"]
    lmin = np.linalg.eigvalsh(np.array(d["P"])).min()
    # the default gains are the smooth ones: the certificate of slide 60 is reported
    assert d["gains"] == "smooth" and d["weights_hz"] == 1.0
    assert d["certified_bound"] == pytest.approx(
        np.sqrt((d["theta_term"] + d["robust_term"]) / lmin), rel=1e-12)
    assert d["certified"] == (lmin * s["ultimate_bound"] ** 2 > d["theta_term"] + d["robust_term"])
    rows = list(csv.DictReader((out / "trajectory.csv").open()))
    cols = tuple(rows[0])
    assert cols[:5] == ("t", "y", "yr", "u", "theta_hat.g")
    assert {"approx_error", "weight_norm", "F_hat", "G_hat", "v1"} <= set(cols)
    assert not any(c.startswith("w.") for c in cols)  # the weights are summarized
    r = rows[-1]
    assert float(r["weight_norm"]) == pytest.approx(s["final_weight_norm"], rel=1e-9)
    assert (out / "figure.png").stat().st_size > 10_000


@pytest.mark.parametrize("setting,match", [
    ("approximator=chebyshev", "not one of: poly, spline, rbf, mlp, fuzzy, wavelet"),
    ("N=1", "N = 1 is out of range"),
    ("g_lo=1.5", "must contain the true"),
    ("Ts=1e-9", "below 1e-06 s"),
])
def test_bad_settings_exit_2_with_a_message(setting, match, capsys):
    rc = main(["run", "seshagiri-khalil", "--set", setting, "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and match in err and "Traceback" not in err


def test_too_few_weights_is_a_design_error_naming_lambda(capsys):
    rc = main(["run", "seshagiri-khalil", "--set", "approximator=mlp", "--set", "N=5",
               "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "is not below k0" in err and "Traceback" not in err

