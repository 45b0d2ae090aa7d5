"""Piecewise-constant commands (Khalil, Lecture 4, slide 3: a piecewise-continuous command).

Independent facts checked here: the command's value is the given level from each time on;
bad text is refused with a message (never evaluated); the loop declares the jumps as
switching functions, and u jumps exactly at the step times while the tracking error stays
small; the sampled-data loop and the generated C code take the same command.
"""

from __future__ import annotations

import numpy as np
import pytest

from adaptctl.components import StepsCommand
from adaptctl.components.reference import parse_steps
from adaptctl.errors import ParameterError
from adaptctl.scenarios import get
from adaptctl.sim import simulate


def test_the_level_holds_from_each_time_on():
    cmd = StepsCommand.from_text("1:2,3:-1,4.5:0.25")
    for t, want in ((0.0, 0.0), (0.999, 0.0), (1.0, 2.0), (2.9, 2.0), (3.0, -1.0),
                    (4.5, 0.25), (100.0, 0.25)):
        assert cmd(t) == want
    assert cmd.param_names == ("time_1", "time_2", "time_3", "level_1", "level_2", "level_3")


@pytest.mark.parametrize("text, match", [
    ("", "empty"), ("1", "not TIME:LEVEL"), ("1:a", "not two numbers"),
    ("2:1,1:0", "must increase"), ("-1:1", "time >= 0"), ("1:inf", "finite level"),
    ("__import__('os'):1", "not two numbers"),
])
def test_bad_steps_are_refused_with_a_message(text, match):
    with pytest.raises(ParameterError, match=match):
        parse_steps(text)


def test_a_step_command_runs_and_u_jumps_at_each_step():
    sc = get("khalil-ex1-unknown")
    setup, _ = sc.build({"command": "steps", "steps": "0:1,10:-1,20:0.5", "T": "30"})
    plan = setup.loop.engine.plan
    assert any(s.component == "reference" for s in plan.switches)  # the jumps declared
    r = simulate(setup.loop, 30.0, options=setup.options, dt_save=1e-3, params=setup.params)
    assert r.ok
    u, t = r.signal("u"), r.t
    for ts in (10.0, 20.0):
        k = int(round(ts / 1e-3))
        assert abs(u[k + 1] - u[k - 1]) > 0.3  # y_r'' jumps with r: u does too
        assert abs(u[k - 1] - u[k - 3]) < 0.05  # and not before
    e = r.tracking_error
    assert np.abs(e[t > 5]).max() < 0.1
    assert r.signal("r")[int(round(15 / 1e-3))] == -1.0


def test_steps_in_the_sampled_loop_and_in_the_generated_code(tmp_path):
    import shutil

    from adaptctl import codegen

    over = {"command": "steps", "steps": "0:1,4:-1", "T": "8", "Ts": "1e-3"}
    setup, _ = get("khalil-ex1-unknown").build({**over, "discrete_law": "1"})
    assert simulate(setup.loop, 8.0, options=setup.options, params=setup.params).ok
    if shutil.which("cc") is None:
        pytest.skip("no C compiler (cc)")
    v = codegen.verify(codegen.generate("khalil-ex1-unknown", tmp_path, over))
    assert v.status == "ok" and v.max_abs_du <= codegen.TOLERANCE


def test_a_scenario_file_takes_a_steps_command(tmp_path):
    from tests.cli.test_documented_commands import ROOT

    text = (ROOT / "examples" / "pendulum.toml").read_text()
    old = 'type = "multisine"\namplitudes = [0.8, 0.4]\nfrequencies = [1.0, 2.3]'
    assert old in text
    new = ('type = "model"\nden = [2.0, 1.0]\ngain = 1.0\n'
           'command = {type = "steps", steps = "0:0.5,3:-0.5"}')
    f = tmp_path / "pendulum_steps.toml"
    f.write_text(text.replace(old, new))
    sc = get(str(f))
    setup, _ = sc.build({"T": "6"})
    r = sc.simulate(setup)
    assert r.ok
    assert r.signal("r")[r.t.searchsorted(4.0)] == -0.5
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(old, new.replace("3:-0.5", "2:1,1:0")))
    with pytest.raises(ParameterError, match=r"command: steps: the times must increase"):
        get(str(bad)).build({"T": "1"})


def test_a_square_wave_command():
    from adaptctl.components import SquareCommand

    cmd = SquareCommand(2.0, np.pi, 0.5)  # period 2 s
    for t, want in ((0.0, 2.5), (0.5, 2.5), (1.5, -1.5), (2.5, 2.5)):
        assert cmd(t) == want
    sc = get("khalil-ex1-unknown")
    setup, _ = sc.build({"command": "square", "r_freq": "0.5", "T": "20"})
    assert any(s.component == "reference" for s in setup.loop.engine.plan.switches)
    r = simulate(setup.loop, 20.0, options=setup.options, dt_save=1e-3, params=setup.params)
    assert r.ok and set(np.unique(r.signal("r"))) == {-1.0, 1.0}
    # r = sign(sin(0.5 t)): it jumps at t = 2 pi; u jumps with y_r'' there
    k = int(round(2 * np.pi / 1e-3))
    assert abs(r.signal("u")[k + 2] - r.signal("u")[k - 2]) > 0.3
