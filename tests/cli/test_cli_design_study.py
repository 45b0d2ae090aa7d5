"""CLI: Example 2's contract, `design`, `study` (resumable) and scenario files."""

import csv
import json
from pathlib import Path

import pytest

from adaptctl.cli import main
from adaptctl.studies import STUDY_COLUMNS

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "pendulum.toml"


def test_list_has_the_new_scenarios(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "khalil-ex2" in out and "khalil-flexjoint" in out


def test_ex2_trajectory_columns(tmp_path):
    out = tmp_path / "ex2"
    assert main(["run", "khalil-ex2", "--set", "T=1", "--out", str(out), "--quiet"]) == 0
    with open(out / "trajectory.csv") as fh:
        header = next(csv.reader(fh))
    assert header == ["t", "y", "yr", "u", "v", "theta_hat.theta", "e_hat.1", "e_hat.2", "e_hat.3"]


def test_design_prints_and_writes_the_report(tmp_path, capsys):
    out = tmp_path / "d"
    assert main(["design", "khalil-ex2", "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "c2" in text and "0.2205" in text and "z_bound" in text
    rep = json.loads((out / "design.json").read_text())
    by = {e["name"]: e for e in rep["entries"]}
    assert by["S"]["printed"] == 75 and by["S"]["value"] == pytest.approx(48.7, abs=0.05)
    assert by["c2"]["formula"]
    assert (out / "design.txt").read_text().startswith("Khalil Lecture 4, Example 2")


def _rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_study_writes_rows_and_resumes(tmp_path, capsys):
    out = tmp_path / "s"
    args = ["study", "khalil-ex2", "--eps", "0.02,0.01", "--d", "0,0.1", "--set", "T=3",
            "--out", str(out), "--quiet"]
    assert main(args + ["--plot"]) == 0
    rows = _rows(out / "study.csv")
    assert tuple(rows[0]) == STUDY_COLUMNS
    assert {(float(r["eps"]), float(r["d"])) for r in rows} == {(0.02, 0), (0.01, 0), (0.02, 0.1),
                                                              (0.01, 0.1)}
    assert (out / "study.png").stat().st_size > 0
    assert (out / "runs.parquet").is_dir() and (out / "study.json").exists()
    # the same settings again: resumed, nothing to do, the same rows
    assert main(args) == 0
    assert _rows(out / "study.csv") == rows
    # other settings in the same directory are refused
    capsys.readouterr()
    assert main(["study", "khalil-ex2", "--eps", "0.02", "--set", "T=4", "--out", str(out),
                 "--quiet"]) == 2
    assert "another definition" in capsys.readouterr().err


def test_study_bad_input(capsys, tmp_path):
    assert main(["study", "khalil-ex2", "--eps", "0.01,abc", "--out", str(tmp_path)]) == 2
    assert "comma-separated" in capsys.readouterr().err
    assert main(["study", "khalil-ex2", "--eps", "-0.01", "--out", str(tmp_path)]) == 2
    assert "must be > 0" in capsys.readouterr().err
    assert main(["study", "khalil-ex2", "--eps", "0.01", "--set", "eps=0.1",
                 "--out", str(tmp_path)]) == 2
    assert "conflicts" in capsys.readouterr().err


def test_scenario_file_runs_and_designs(tmp_path, capsys):
    out = tmp_path / "p"
    assert main(["run", str(EXAMPLE), "--set", "T=3", "--out", str(out), "--plot", "--quiet"]) == 0
    header = next(csv.reader(open(out / "trajectory.csv")))
    assert header == ["t", "y", "yr", "u", "theta_hat.a", "theta_hat.b", "theta_hat.c",
                      "e_hat.1", "e_hat.2"]
    assert main(["design", str(EXAMPLE), "--quiet"]) == 0
    assert "PE level" in capsys.readouterr().out
    assert main(["params", str(EXAMPLE)]) == 0
    assert "a0" in capsys.readouterr().out


def _write(tmp_path, text):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return str(p)


def test_scenario_file_errors(tmp_path, capsys):
    good = EXAMPLE.read_text()
    # an expression with an unknown symbol
    bad = _write(tmp_path, good.replace('b = "-dy"', 'b = "-ydot"'))
    assert main(["run", bad, "--quiet"]) == 2
    assert "unknown symbol" in capsys.readouterr().err
    # a plant that does not satisfy the stated input-output form
    bad = _write(tmp_path, good.replace('"-a0*sin(q) - b0*dq + c0*u"', '"-a0*q - b0*dq + c0*u"'))
    assert main(["run", bad, "--quiet"]) == 2
    assert "does not satisfy the model's input-output form" in capsys.readouterr().err
    # a gain that vanishes on Omega_delta
    bad = _write(tmp_path, good.replace("c = [1.0, 3.0]", "c = [-1.0, 3.0]").replace(
        "theta_hat0 = [7.0, 0.3, 1.5]", "theta_hat0 = [7.0, 0.3, 1.0]"))
    assert main(["run", bad, "--quiet"]) == 2
    assert "vanishes on Omega_delta" in capsys.readouterr().err
    # a missing key, a non-number, incomplete printed levels: each named, no traceback
    for old, new, msg in [("alpha = [2.0, 1.0]", "", "missing key 'alpha'"),
                          ("eps = 0.01", 'eps = "abc"', "eps = 'abc' is not a number"),
                          ('saturation = "computed"', "saturation = { S = 10.0 }",
                           "saturation levels miss"),
                          ("theta_hat0 = [7.0, 0.3, 1.5]", 'theta_hat0 = [7.0, "x", 1.5]',
                           "malformed entry")]:
        assert old in good
        assert main(["run", _write(tmp_path, good.replace(old, new)), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert msg in err and "Traceback" not in err
    # not TOML
    bad = _write(tmp_path, "name = ")
    assert main(["run", bad, "--quiet"]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "missing.toml"), "--quiet"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_python_example_runs(tmp_path):
    import subprocess
    import sys

    script = Path(__file__).resolve().parents[2] / "examples" / "custom_model.py"
    r = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                       text=True, timeout=600, env={**__import__("os").environ, "MPLBACKEND": "Agg"})
    assert r.returncode == 0, r.stderr
    assert "I/O form residual is zero: True" in r.stdout
    assert (tmp_path / "results" / "custom_model.png").exists()
