"""Scenario files with a state-dependent gain (slide 7) and an ellipsoidal Omega (Pomet and
Praly, 1992): ``examples/pendulum_ellipsoid.toml`` runs and tracks; a gain that changes
sign over the design's sets and a malformed ellipsoid exit with status 2, saying where.
"""

from __future__ import annotations

import copy
import json
import tomllib
from pathlib import Path

import pytest

from adaptctl.cli import main
from tests.security.toml_writer import dumps

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "pendulum_ellipsoid.toml"
GOOD = tomllib.loads(EXAMPLE.read_text())


def _write(tmp_path, doc):
    p = tmp_path / "case.toml"
    p.write_text(dumps(doc))
    return p


def _refused(argv, capsys, *fragments):
    assert main(argv) == 2, argv
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err and err.startswith("error: ")
    for frag in fragments:
        assert frag in err, (frag, err)
    return err


def test_a_gain_that_changes_sign_over_the_sets_is_refused_saying_where(tmp_path, capsys):
    # c cos(y): positive on Omega_delta, but y = e_1 + y_r reaches past pi/2 over
    # E1 x Y_R (|y_r| <= 1.2, |e_1| <= 0.78)
    doc = copy.deepcopy(GOOD)
    doc["model"]["g"] = {"c": "cos(y)"}
    doc["plant"]["rhs"]["dq"] = "-a0*sin(q) - b0*dq + c0*cos(q)*u"
    path = _write(tmp_path, doc)
    err = _refused(["design", str(path), "--quiet"], capsys, "case.toml",
                   "g0 + theta'g changes sign", "E1 x Y_R x Omega_delta", "X = (y = ",
                   "theta = (a = ")
    assert "slides 3 and 7" in err


BAD_OMEGA = [
    ({"E": [[0.0625, -0.05], [0.05, 1.2]]}, "[design] Omega.E must be symmetric"),
    ({"E": [[0.0625, 0.5], [0.5, 1.2]]}, "[design] Omega.E must be positive definite"),
    ({"E": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]},
     "[design] Omega.E must be a 2 x 2 matrix"),
    ({"center": {"a": 10.0}}, "[design] Omega.center: no entry for ['c']"),
    ({"center": {"a": 10.0, "c": 2.0, "b": 1.0}}, "['b'] are not unknowns"),
    ({"semi_axes": {"a": 4.0, "c": 0.9}}, "exactly one of E"),
    ({"type": "sphere"}, "[design] Omega.type = 'sphere' must be one of 'ellipsoid'"),
    ({"radius": 2.0}, "unknown key(s) 'radius'"),
    ({"E": "diag"}, "[design] Omega.E = 'diag'"),
]


@pytest.mark.parametrize("change, message", BAD_OMEGA, ids=[m for _, m in BAD_OMEGA])
def test_a_malformed_ellipsoid_is_refused_naming_the_key(tmp_path, capsys, change, message):
    doc = copy.deepcopy(GOOD)
    doc["design"]["Omega"].update(change)
    _refused(["params", _write(tmp_path, doc).as_posix()], capsys, "case.toml", message)


def test_semi_axes_delta_and_the_true_theta(tmp_path, capsys):
    doc = copy.deepcopy(GOOD)
    del doc["design"]["Omega"]["E"]
    doc["design"]["Omega"]["semi_axes"] = {"a": 4.0, "c": -0.9}
    _refused(["params", str(_write(tmp_path, doc))], capsys,
             "[design] Omega.semi_axes: ['c'] must be > 0")
    for tiny in (1e-200, 1e200):  # 1/r^2 outside a double: named, no numpy warning
        doc["design"]["Omega"]["semi_axes"] = {"a": 4.0, "c": tiny}
        err = _refused(["params", str(_write(tmp_path, doc))], capsys,
                       "[design] Omega.semi_axes: ['c'] give 1/r^2 outside")
        assert "RuntimeWarning" not in err
    doc = copy.deepcopy(GOOD)
    doc["design"]["delta"] = [0.1, 0.1]
    _refused(["params", str(_write(tmp_path, doc))], capsys,
             "[design] delta: an ellipsoidal Omega takes one number")
    doc = copy.deepcopy(GOOD)
    doc["plant"]["params"]["c0"] = 2.9  # inside the bounding box, outside the ellipse
    _refused(["run", str(_write(tmp_path, doc)), "--set", "T=0.01", "--quiet"], capsys,
             "the true theta", "(theta - c)'E(theta - c) = ")


@pytest.mark.slow
def test_the_example_runs_and_tracks(tmp_path, capsys):
    """examples/pendulum_ellipsoid.toml, 60 s in output feedback: max |e| over the last
    10 s is below 0.01 (measured 0.0033) and the estimates are within 3 % of the truth
    (measured a_hat = 9.754, c_hat = 1.977 for 9.81, 2)."""
    out = tmp_path / "pe"
    rc = main(["run", str(EXAMPLE), "--plot", "--out", str(out), "--quiet"])
    assert rc == 0, capsys.readouterr().err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok" and s["max_error_last_10s"] < 0.01
    for k, v in s["true_parameters"].items():
        assert abs(s["final_estimates"][k] / v - 1.0) < 0.03, (k, s["final_estimates"])
    assert (out / "figure.png").stat().st_size > 10_000
    # the fully discrete law has no ellipsoidal form, so the C printer has nothing to print
    _refused(["codegen", str(EXAMPLE), "--set", "Ts=1e-3", "--out", str(tmp_path / "c")],
             capsys, "discrete_law: the adaptive law (EllipsoidProjectionLaw) has no "
             "discrete-time form")
