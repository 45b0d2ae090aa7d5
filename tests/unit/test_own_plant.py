"""Your own plant on the approximation-based designs: the scenario file's [approximation]
section and the Python functions farrell_polycarpou / seshagiri_khalil.

The built-in pendulum scenarios (hand-written kernels and numpy functions,
adaptctl.models.pendulum) are the independent reference: the same plant given once, as
expressions (file and Python) or as Python functions, must give the same run.
"""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from adaptctl.cli import main
from adaptctl.errors import AdaptctlError, DesignError, ParameterError
from adaptctl.scenarios import get
from adaptctl.scenarios.approximation import farrell_polycarpou, seshagiri_khalil
from adaptctl.scenarios.file_schema import SCHEMA, _Section

ROOT = Path(__file__).resolve().parents[2]
PENDULUM_F = "-a*sin(theta) - b*omega - c*tanh(omega/v_s)"
TRUE = dict(a=9.81, b=0.5, c=1.0, v_s=0.5, G=1.0)
NOMINAL = dict(a=9.81 / 1.1, b=0.0, c=0.0, G=1 / 1.452)
SHORT = {"N": 20, "T": 3.0}


# the pendulum as Python functions, at module level (the kernels import them by name)
def pend_F(x):
    return -9.81 * math.sin(x[0]) - 0.5 * x[1] - 1.0 * math.tanh(x[1] / 0.5)


def pend_G(x):
    return 1.0


def pend_F0(x):
    return -(9.81 / 1.1) * math.sin(x[0])


def pend_G0(x):
    return 1.0 / 1.452


def _file(tmp_path, design, body=None, name="own"):
    text = body if body is not None else (
        f'name = "{name}"\n[approximation]\ndesign = "{design}"\n'
        f'states = ["theta", "omega"]\nF = "{PENDULUM_F}"\nG = "G"\n'
        "params = { a = 9.81, b = 0.5, c = 1.0, v_s = 0.5, G = 1.0 }\n"
        f"nominal = {{ a = {9.81 / 1.1!r}, b = 0.0, c = 0.0, G = {1 / 1.452!r} }}\n"
        "N = 20\n[simulation]\nT = 3.0\n")
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def _max_diff(a, b):
    assert a.t.shape == b.t.shape and np.array_equal(a.t, b.t)
    return max(float(np.max(np.abs(a.signal(c) - b.signal(c))))
               for c in ("y", "u", "theta_hat.g", "weight_norm", "F_hat"))


@pytest.mark.parametrize("design,tol", [("farrell-polycarpou", 0.0),
                                        ("seshagiri-khalil", 1e-9)])
def test_file_expressions_and_functions_match_the_builtin_pendulum(tmp_path, design, tol):
    ref, _, _ = get(design).run({k: str(v) for k, v in SHORT.items()}, feedback="state")
    fn = farrell_polycarpou if design == "farrell-polycarpou" else seshagiri_khalil
    from_file, _, _ = get(str(_file(tmp_path, design))).run(feedback="state")
    from_expr, _, _ = fn(PENDULUM_F, "G", states=("theta", "omega"), params=TRUE,
                         nominal=NOMINAL, **SHORT).run(feedback="state")
    from_py, _, _ = fn(pend_F, pend_G, F0=pend_F0, G0=pend_G0, states=("theta", "omega"),
                       **SHORT).run(feedback="state")
    for res in (from_file, from_expr, from_py):
        # FP fits F - F0, equal to the last bit here; SK fits F and F0 apart, whose
        # compiled sin/tanh differ from numpy's in the last bit (u within 2e-12 measured)
        assert _max_diff(res, ref) <= tol


def test_a_van_der_pol_file_meets_its_designed_bound(tmp_path, capsys):
    """examples/vanderpol_sk.toml in output feedback: ||e|| <= b over the last 10 s, as
    tests/reproduction/test_approximation_control.py checks for the pendulum, with smooth
    u at the default (smooth) gains."""
    out = tmp_path / "vdp"
    rc = main(["run", str(ROOT / "examples" / "vanderpol_sk.toml"), "--out", str(out),
               "--quiet"])
    assert rc == 0, capsys.readouterr().err
    import json

    s = json.loads((out / "summary.json").read_text())
    assert s["ultimate_bound"] == 0.5
    assert s["bound_met_last_10s"] and s["max_norm_e_last_10s"] <= 0.5
    # the default gains are the smooth ones (issue 29): u smooth, the certificate reported
    d = s["design"]
    assert d["gains"] == "smooth" and d["inequalities"]
    assert d["certified"] == all(q["holds"] for q in d["inequalities"].values())
    assert s["u_hf_power_share"] <= 0.05 and s["u_sign_changes_per_s"] <= 5


BAD = [
    ("missing F", 'F = "', "needs F"),
    ("unknown family", 'approximator = "neural"', "approximator='neural' is not one of"),
    ("N too small", "N = 1", "N = 1 must be an integer from 2 to 5000"),
    ("b on Farrell-Polycarpou", "b = 0.3", "b: a seshagiri-khalil setting"),
    ("no designer's model", "nominal = ", "the designer's model is missing"),
    ("unknown key", "gama = 3.0", "unknown key(s) 'gama'"),
    ("unknown symbol", 'G = "G + q"', "unknown symbol(s) q"),
]


def _edit(text, what):
    if what.startswith('F = "'):
        return "\n".join(line for line in text.splitlines() if not line.startswith("F ="))
    if what.startswith("nominal = "):
        return "\n".join(line for line in text.splitlines() if not line.startswith("nominal"))
    key = what.split(" =")[0]
    lines = [line for line in text.splitlines() if not line.startswith(key + " =")]
    i = lines.index('states = ["theta", "omega"]')
    return "\n".join(lines[:i + 1] + [what] + lines[i + 1:])


@pytest.mark.parametrize("label,edit,message", BAD, ids=[b[0] for b in BAD])
def test_bad_approximation_files_exit_2_with_a_message(tmp_path, capsys, label, edit, message):
    good = _file(tmp_path, "farrell-polycarpou").read_text()
    path = _file(tmp_path, "farrell-polycarpou", _edit(good, edit), name="bad")
    rc = main(["params", str(path)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert message in err and "Traceback" not in err
    assert err.startswith("error: ") and "bad.toml" in err


def test_a_gain_that_vanishes_on_X_is_refused(tmp_path, capsys):
    good = _file(tmp_path, "seshagiri-khalil").read_text()
    path = _file(tmp_path, "seshagiri-khalil", good.replace('G = "G"', 'G = "G*cos(2*theta)"'),
                 name="vanish")
    # X spans theta in about [-1.2, 1.2] here (y_r = sin t widened by e_sat): cos(2 theta) crosses 0
    rc = main(["design", str(path), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "the input gain G reaches" in err and "G >= g_lo > 0" in err


def test_a_nonconstant_known_gain_is_refused_by_farrell_polycarpou():
    sc = farrell_polycarpou("-x1", "2 + sin(x1)", n=2, F0="0", N=20)
    with pytest.raises(DesignError, match="G0 varies over X"):
        sc.build(feedback="state")


def test_a_python_plant_must_be_a_module_level_function():
    with pytest.raises(ParameterError, match="not a module-level function"):
        farrell_polycarpou(lambda x: -x[0], pend_G, F0=pend_F0, G0=pend_G0, n=2)


def test_unknown_settings_are_named():
    with pytest.raises(ParameterError, match="unknown setting.*'gama'"):
        seshagiri_khalil("-x1", "1", n=2, F0="0", gama=3)


@pytest.mark.parametrize("scenario", ["farrell-polycarpou", "seshagiri-khalil",
                                      "sliding-flexjoint-nominal"])
def test_ts_gives_the_euler_discrete_controller_on_loops_without_a_form_of_their_own(scenario):
    sc = get(scenario)
    assert sc.resolve({"Ts": "0.01"})["Ts"] == 0.01
    ts = next(p for p in sc.params if p.name == "Ts")
    assert "not supported" not in ts.doc
    assert "observer" not in sc.param_names  # the high-gain family is the Khalil loops'


def test_ts_stays_available_on_khalil_scenarios():
    assert get("khalil-ex1-unknown").resolve({"Ts": "0.01"})["Ts"] == 0.01


def test_noise_in_state_feedback_is_refused_with_the_reason():
    sc = get("farrell-polycarpou")
    with pytest.raises(ParameterError, match="changes nothing"):
        sc.build({"noise_std": "0.01", "N": "20"}, feedback="state")


def test_the_design_command_reports_an_approximation_file(capsys):
    rc = main(["design", str(ROOT / "examples" / "vanderpol_fp.toml"), "--quiet"])
    out = capsys.readouterr().out
    assert rc == 0
    assert re.search(r"^lambda_f\s+\d", out, re.M) and "g0" in out


def _doc_sections(text):
    """The part of docs/scenario-files.md about each section, by its `### [section]`
    heading (the top-level keys under their own heading)."""
    parts = re.split(r"^#{2,3} ", text, flags=re.M)
    out = {}
    for part in parts:
        for name in re.findall(r"`\[(\w+)\]`", part.splitlines()[0] if part else ""):
            out.setdefault(name, "")
            out[name] += part
    return out


def test_the_scenario_file_page_names_every_section_and_key():
    text = (ROOT / "docs" / "scenario-files.md").read_text()
    by_section = _doc_sections(text)
    missing = []
    for key, kind in SCHEMA.items():
        if not isinstance(kind, _Section):
            if f"`{key}`" not in text:
                missing.append(key)
            continue
        part = by_section.get(key)
        if part is None:
            missing.append(f"[{key}]")
            continue
        missing += [f"[{key}] {k}" for k in kind.keys if f"`{k}`" not in part]
    assert not missing, f"docs/scenario-files.md does not describe: {missing}"
