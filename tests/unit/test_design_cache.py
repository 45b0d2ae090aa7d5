"""The design cache: a result stored by its inputs comes back unchanged, damage is ignored."""

import json
import os
from pathlib import Path

import pytest

from adaptctl.analysis import design_cache
from adaptctl.errors import DesignError

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "pendulum.toml"


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A private, empty design directory (the kernels stay in the user's cache)."""
    d = tmp_path / "designs"
    d.mkdir(mode=0o700)
    monkeypatch.setattr(design_cache, "design_dir", lambda: d)
    design_cache.clear_memory()
    yield d
    design_cache.clear_memory()


class Counter:
    def __init__(self, result):
        self.result, self.calls = result, 0

    def __call__(self):
        self.calls += 1
        return dict(self.result)


def _entries(d, kind=None):
    """The entries in ``d`` (of one ``kind``: a scenario's build also stores its Lyapunov
    solution, ``lyapunov/P``)."""
    return sorted(p for p in d.glob("*.json")
                  if kind is None or json.loads(p.read_text()).get("kind") == kind)


def test_stored_then_loaded_unchanged(cache):
    comp = Counter({"S": 12.0571, "S_1": 1 / 3})
    first = design_cache.cached_design("t/levels", {"a": 1.0, "b": [1, 2]}, comp)
    assert comp.calls == 1 and first == {"S": 12.0571, "S_1": 1 / 3}
    (path,) = _entries(cache)
    entry = json.loads(path.read_text())
    assert entry["inputs"] == {"a": 1.0, "b": [1, 2]} and entry["kind"] == "t/levels"
    design_cache.clear_memory()          # as in a new process: only the file is left
    again = design_cache.cached_design("t/levels", {"b": [1, 2], "a": 1.0}, comp)
    assert comp.calls == 1 and again == first          # floats survive JSON exactly


def test_other_inputs_or_kind_are_other_entries(cache):
    comp = Counter({"S": 1.0})
    design_cache.cached_design("t/levels", {"a": 1.0}, comp)
    design_cache.cached_design("t/levels", {"a": 1.5}, comp)
    design_cache.cached_design("t/other", {"a": 1.0}, comp)
    assert comp.calls == 3 and len(_entries(cache)) == 3


@pytest.mark.parametrize("damage", [
    lambda text: text[: len(text) // 2],                                   # truncated
    lambda text: "\x00\xff garbage",                                       # not JSON
    lambda text: json.dumps({**json.loads(text), "key": "0" * 64}),        # another key
    lambda text: json.dumps({**json.loads(text), "inputs": {"a": 2.0}}),   # other inputs
    lambda text: json.dumps({**json.loads(text), "result": {"S": "NaN"}}),  # not a number
    lambda text: json.dumps({**json.loads(text), "result": {"S": True}}),
    lambda text: json.dumps({**json.loads(text), "format": 999}),
    lambda text: "[]",
])
def test_a_damaged_entry_is_ignored_and_rewritten(cache, damage):
    comp = Counter({"S": 2.5})
    design_cache.cached_design("t/levels", {"a": 1.0}, comp)
    (path,) = _entries(cache)
    path.write_text(damage(path.read_text()))
    design_cache.clear_memory()
    assert design_cache.cached_design("t/levels", {"a": 1.0}, comp) == {"S": 2.5}
    assert comp.calls == 2
    assert json.loads(path.read_text())["result"] == {"S": 2.5}   # rewritten whole
    design_cache.clear_memory()
    assert design_cache.cached_design("t/levels", {"a": 1.0}, comp) == {"S": 2.5}
    assert comp.calls == 2
    assert not list(cache.glob("*.tmp"))


def test_a_directory_others_can_write_is_not_used(cache):
    os.chmod(cache, 0o777)
    comp = Counter({"S": 1.0})
    lines = []
    design_cache.cached_design("t/levels", {"a": 1.0}, comp, progress=lines.append)
    design_cache.clear_memory()
    design_cache.cached_design("t/levels", {"a": 1.0}, comp, progress=lines.append)
    assert comp.calls == 2 and _entries(cache) == []
    assert any("not private" in line for line in lines)


def test_non_finite_results_are_refused_not_stored(cache):
    with pytest.raises(DesignError, match="not finite"):
        design_cache.cached_design("t/levels", {"a": 1.0}, lambda: {"S": float("inf")})
    assert _entries(cache) == []


def test_progress_reports_compute_then_load(cache):
    lines = []
    design_cache.cached_design("t/levels", {"a": 1.0}, lambda: {"S": 1.0}, progress=lines.append)
    design_cache.clear_memory()
    with design_cache.reporting_to(lines.append):
        design_cache.cached_design("t/levels", {"a": 1.0}, lambda: {"S": 1.0})
    assert lines[0].startswith("design: computing") and "stored" in lines[1]
    assert lines[-1].startswith("design: loaded from the cache")


def test_scenario_file_levels_from_cache_equal_a_fresh_design(cache, monkeypatch):
    from adaptctl.analysis import design_report
    from adaptctl.scenarios.from_file import load_scenario

    sc = load_scenario(EXAMPLE)
    values = sc.resolve({})
    fresh = sc.report(values, excitation=False)          # computed, no cache involved
    names = ["S", "S_1", "S_2", "S_3"]
    setup, _ = sc.build({}, "output")                    # computed through the cache
    sat = setup.design["saturation"]
    assert [sat["S"], sat["S1"], sat["S2"], sat["S3"]] == [fresh[n] for n in names]
    assert len(_entries(cache, "scenario-file/levels")) == 1

    # a new process: the levels come from the file, the design code is never called
    design_cache.clear_memory()

    def no_design(*args, **kwargs):
        raise AssertionError("the design was recomputed although it is cached")

    with monkeypatch.context() as m:
        m.setattr(design_report, "khalil_design", no_design)
        again, _ = load_scenario(EXAMPLE).build({"T": "5", "eps": "0.02"}, "output")
    assert again.design["saturation"] == sat             # neither T nor eps is a design input

    # damaged: ignored, recomputed to the same numbers, rewritten
    (path,) = _entries(cache, "scenario-file/levels")
    path.write_text(path.read_text()[:40])
    design_cache.clear_memory()
    third, _ = load_scenario(EXAMPLE).build({}, "output")
    assert third.design["saturation"] == sat
    # the levels and c4 (E1 = {e'Pe <= c4}: the saturated observers' bounds) are kept
    assert json.loads(path.read_text())["result"] == {**{n: fresh[n] for n in names},
                                                      "c4": fresh["c4"]}


def test_flexjoint_levels_do_not_depend_on_the_horizon():
    from adaptctl.scenarios import get

    sc = get("khalil-flexjoint")
    short, _ = sc.build({"T": "10"})
    default, _ = sc.build({})
    assert short.design["saturation"] == default.design["saturation"]
