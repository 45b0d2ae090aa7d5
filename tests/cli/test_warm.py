"""``adaptctl warm``: the scenarios' loops compiled and cached before their first run."""

import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from adaptctl.cli import main
from adaptctl.sim.closed_loop import ClosedLoop

SCENARIO = "khalil-ex1-known-c"  # the cheapest loop; other tests compile it too


def _adaptctl(*args, cache):
    env = dict(os.environ, ADAPTCTL_CACHE_DIR=str(cache))
    r = subprocess.run([sys.executable, "-m", "adaptctl", *args], env=env, cwd=cache.parent,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return r


def _entries(cache: Path) -> dict[str, int]:
    """Every file of the kernel cache and its size (the entries' .lock files aside)."""
    return {str(p.relative_to(cache)): p.stat().st_size for p in cache.rglob("*")
            if p.is_file() and p.suffix != ".lock"}


def test_warm_compiles_once_then_finds_it_cached_and_a_run_only_loads(tmp_path):
    cache = tmp_path / "cache"
    first = _adaptctl("warm", SCENARIO, "--quiet", cache=cache).stdout.splitlines()
    assert [ln.split(":")[0] for ln in first] == [
        "the integration driver", f"{SCENARIO} (output feedback)", f"{SCENARIO} (state feedback)"]
    assert all(ln.endswith(" s") for ln in first)
    assert ": compiled, " in first[1] and ": compiled, " in first[2]
    glue = sorted(p.name for p in (cache / "kernels").glob("adaptctl_cl_*.py"))
    assert len(glue) == 2  # one loop a feedback mode
    entries = _entries(cache)
    assert sum(name.endswith(".nbc") for name in entries) >= 2

    second = _adaptctl("warm", SCENARIO, cache=cache)
    lines = second.stdout.splitlines()
    assert len(lines) == 3 and all(": already cached, " in ln for ln in lines), lines
    assert f"compiling {SCENARIO} (state feedback)" in second.stderr  # the bar names it
    assert _entries(cache) == entries

    # a run of either loop finds it: nothing is added to or rewritten in the cache
    for feedback in ("output", "state"):
        _adaptctl("run", SCENARIO, "--feedback", feedback, "--set", "T=1", "--quiet",
                  cache=cache)
    assert _entries(cache) == entries


def test_unknown_scenario_is_exit_2_before_anything_compiles(monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(ClosedLoop, "compile", lambda self: calls.append(self))
    monkeypatch.setattr(importlib.import_module("adaptctl.sim.simulate"), "warm_up", lambda: calls.append("driver"))
    assert main(["warm", SCENARIO, "no-such-scenario"]) == 2
    out, err = capsys.readouterr()
    assert calls == [] and out == ""
    assert err.startswith("error: unknown scenario 'no-such-scenario'") and "Traceback" not in err


def test_ctrl_c_is_130_and_the_loops_finished_before_are_reported(monkeypatch, capsys):
    real = ClosedLoop.compile
    calls = []

    def compile_then_interrupt(self):
        calls.append(self)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(self)

    monkeypatch.setattr(ClosedLoop, "compile", compile_then_interrupt)
    assert main(["warm", SCENARIO, "khalil-ex2"]) == 130
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert [ln.split(":")[0] for ln in lines] == ["the integration driver",
                                                   f"{SCENARIO} (output feedback)"]
    assert "interrupted (Ctrl-C): 2 of 5 steps done" in err and "Traceback" not in err


def test_names_are_warmed_once_each_and_in_order(monkeypatch, capsys):
    assert main(["warm", SCENARIO, SCENARIO, "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert err == ""  # --quiet: no bar
    assert [ln.split(":")[0] for ln in out.splitlines()] == [
        "the integration driver", f"{SCENARIO} (output feedback)", f"{SCENARIO} (state feedback)"]


@pytest.mark.parametrize("argv", [["warm", "--help"]])
def test_help_says_what_it_does(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "both feedback modes" in text and "already cached" in text and "--quiet" in text


def test_a_scenario_without_a_state_feedback_mode_says_so_and_succeeds(monkeypatch, capsys):
    from types import SimpleNamespace

    loaded = SimpleNamespace(callbacks=(SimpleNamespace(cache_hits=1),))
    monkeypatch.setattr(ClosedLoop, "compile", lambda self: loaded)  # as if cached
    assert main(["warm", "sliding-flexjoint-nominal", "--quiet"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].startswith("sliding-flexjoint-nominal (output feedback): already cached, ")
    assert lines[2].startswith("sliding-flexjoint-nominal (state feedback): not available "
                               "(the sliding observer-controller runs in output feedback only)")
