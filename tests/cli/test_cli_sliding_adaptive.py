"""sliding-flexjoint-adaptive: its summary compares the adaptive gains with constant ones
from a second run that differs only in the gains (docs/sliding.md, "Where adaptation
matters")."""

import json

import numpy as np

from adaptctl.cli import main
from adaptctl.scenarios import get
from adaptctl.scenarios.sliding_flexjoint import adaptive_metrics, constant_gain_setup

NAME = "sliding-flexjoint-adaptive"


def test_the_cli_writes_both_metrics_and_the_ratio(tmp_path, capsys):
    out = tmp_path / "a"
    rc = main(["run", NAME, "--set", "T=1", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    s = json.loads((out / "summary.json").read_text())
    mine, theirs = s["max_abs_e_last_5s"], s["constant_gain_max_abs_e_last_5s"]
    assert s["constant_gain_status"] == "ok" and mine > 0 and theirs > 0
    assert mine != theirs  # vartheta_o = 1000: the gains move within the first second
    assert s["adaptive_to_constant_ratio"] == mine / theirs
    # a 1 s run: the last 5 s are the whole run, so the metric is the run's max |e|
    assert mine == s["max_error_last_10s"]
    assert "constant gains" in capsys.readouterr().out


def test_the_twin_differs_only_in_the_two_adaptation_switches():
    setup, _ = get(NAME).build({"T": "0.1"})
    eng = setup.loop.engine
    p, q = eng.params(setup.params), constant_gain_setup(setup).params
    changed = {eng.param_names[i] for i in np.flatnonzero(p != q)}
    assert changed == {"observer.adaptive", "controller.adaptive"}
    assert q[eng.param_index("observer.adaptive")] == 0.0


def test_without_adaptation_both_numbers_are_equal():
    # lambda = vartheta = 0: theta_i and eta are constant in (32), (37) as well, so the
    # adaptive run and its constant-gain twin are the same trajectory, bit for bit
    over = {"T": "1", "lam_o": "0", "vartheta_o": "0", "lam_c": "0", "vartheta_c": "0"}
    res, setup, values = get(NAME).run(over)
    m = adaptive_metrics(res, setup, values)
    assert m["max_abs_e_last_5s"] == m["constant_gain_max_abs_e_last_5s"]
    assert m["adaptive_to_constant_ratio"] == 1.0
