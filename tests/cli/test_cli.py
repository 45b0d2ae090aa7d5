"""The command-line contract of the foundation issue."""

import csv
import json

import pytest

from adaptctl.cli import main


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "khalil-ex1-known-c" in out and "khalil-ex1-unknown" in out


def test_run_writes_contract_files(tmp_path, capsys):
    import matplotlib.pyplot as plt

    out = tmp_path / "r"
    before = set(plt.get_fignums())
    rc = main(["run", "khalil-ex1-unknown", "--set", "T=12", "--out", str(out), "--plot", "--quiet"])
    assert rc == 0
    assert set(plt.get_fignums()) == before  # the figure is written and closed, not kept
    with open(out / "trajectory.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t", "y", "yr", "u", "theta_hat.a", "theta_hat.c", "e_hat.1", "e_hat.2"]
    assert float(rows[-1][0]) == pytest.approx(12.0)
    s = json.loads((out / "summary.json").read_text())
    for key in ("final_estimates", "rms_error_last_10s", "max_error_last_10s", "max_abs_u",
                "wall_time_s"):
        assert key in s
    assert set(s["final_estimates"]) == {"a", "c"}
    assert s["max_abs_u"] == pytest.approx(10.1)
    assert (out / "figure.png").stat().st_size > 10000


def test_known_c_columns(tmp_path):
    assert main(["run", "khalil-ex1-known-c", "--set", "T=1", "--out", str(tmp_path), "--quiet"]) == 0
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0]
    assert header == "t,y,yr,u,theta_hat.a,e_hat.1,e_hat.2"


@pytest.mark.parametrize("argv,needle", [
    (["run", "nope"], "unknown scenario"),
    (["run", "khalil-ex1-unknown", "--set", "bogus=1"], "valid names: a, c"),
    (["run", "khalil-ex1-unknown", "--set", "eps=abc"], "not a number"),
    (["run", "khalil-ex1-unknown", "--set", "eps"], "NAME=VALUE"),
    (["run", "khalil-ex1-unknown", "--set", "eps=-0.01"], "epsilon"),
    (["run", "khalil-ex1-unknown", "--set", "T=-3"], "horizon"),
])
def test_bad_input_exit_2_with_message(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_feedback_state_and_set(tmp_path, capsys):
    assert main(["run", "khalil-ex1-unknown", "--feedback", "state", "--set", "T=5", "--set",
                 "gamma=20", "--out", str(tmp_path), "--quiet"]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["design"]["feedback"] == "state" and s["parameters"]["gamma"] == 20.0
    assert s["max_abs_u"] < 10.1  # no peaking under state feedback (slide 16)


def test_blow_up_keeps_partial_trajectory(tmp_path, capsys):
    # RK4 with h = 0.05 against observer poles of modulus 100 is unstable: the run must stop
    rc = main(["run", "khalil-ex1-unknown", "--set", "method=rk4", "--set", "h=0.05",
               "--set", "dt_save=0.05",
               "--out", str(tmp_path), "--quiet"])
    assert rc == 1
    err = capsys.readouterr().err
    assert "stopped early" in err and ("theta_hat" in err or "e_hat" in err)
    rows = (tmp_path / "trajectory.csv").read_text().splitlines()
    assert len(rows) >= 2
    assert json.loads((tmp_path / "summary.json").read_text())["status"] in ("bound", "nonfinite")


def test_a_scenario_metric_that_fails_is_a_message_not_a_traceback(tmp_path, monkeypatch,
                                                                    capsys):
    """A scenario's own metrics raising printed a bare traceback and wrote nothing: the
    run and the common summary are written, the error said, exit 1."""
    import dataclasses

    from adaptctl import scenarios

    real = scenarios.get("khalil-ex1-known-c")

    def boom(res, setup, values):
        raise TypeError("unsupported format string passed to NoneType.__format__")

    monkeypatch.setattr(scenarios, "get", lambda name: dataclasses.replace(real, metrics=boom))
    out = tmp_path / "r"
    assert main(["run", "khalil-ex1-known-c", "--set", "T=1", "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "own summary metrics failed (TypeError" in err and "Traceback" not in err
    assert "stopped early" not in err
    s = json.loads((out / "summary.json").read_text())
    assert s["metrics_error"].startswith("TypeError") and "max_abs_u" in s
    assert (out / "trajectory.csv").exists()
