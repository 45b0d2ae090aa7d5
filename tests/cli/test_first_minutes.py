"""A newcomer's first minutes: light start-up, the scenario registry, labels that say the truth."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from adaptctl.cli import main

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "pendulum.toml"

HEAVY = ("numpy", "numba", "scipy", "sympy", "matplotlib")


def _imported_after(code: str) -> set[str]:
    """Top-level packages among HEAVY that ``code`` imports, run in a fresh interpreter."""
    probe = (f"import sys\n{code}\n"
             f"print(sorted({{m.split('.')[0] for m in sys.modules}} & {set(HEAVY)!r}))")
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                       timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return set(json.loads(r.stdout.strip().splitlines()[-1].replace("'", '"')))


def test_list_and_help_import_no_numerics():
    assert _imported_after("from adaptctl.cli import main; main(['list'])") == set()
    assert _imported_after("from adaptctl.cli import main\n"
                           "try:\n    main(['--help'])\nexcept SystemExit:\n    pass") == set()


def test_a_run_with_printed_levels_imports_no_design_plotting_or_symbolic_code():
    got = _imported_after(
        "from adaptctl.cli import main\n"
        "assert main(['run', 'khalil-ex1-unknown', '--set', 'T=0.2', '--quiet']) == 0\n"
        "assert not any(m in sys.modules for m in ('scipy.optimize', 'scipy.integrate',"
        " 'adaptctl.analysis.design_report'))")
    assert "sympy" not in got and "matplotlib" not in got


def test_registry_names_and_summaries_match_the_scenarios():
    from adaptctl.scenarios import SCENARIOS, get, names, summaries

    # the registry's summaries name no feedback mode; khalil_ex1.py and khalil_flexjoint.py
    # still say "output feedback" until the engine rewrite merges (then drop _PENDING)
    assert list(SCENARIOS) == list(names()) == list(summaries())
    assert len(SCENARIOS) == 11 and "khalil-ex2" in SCENARIOS and "nope" not in SCENARIOS
    for name, summary in summaries().items():
        sc = get(name)
        assert sc is SCENARIOS[name] and sc.name == name
        assert sc.summary == summary, name
    with pytest.raises(KeyError):
        SCENARIOS["nope"]


def test_list_prints_every_registered_scenario(capsys):
    from adaptctl.scenarios import summaries

    assert main(["list"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in out] == list(summaries())
    assert all("output feedback" not in line for line in out)


def test_run_header_states_the_feedback_mode(tmp_path, capsys):
    assert main(["run", str(EXAMPLE), "--feedback", "state", "--set", "T=0.5",
                 "--out", str(tmp_path)]) == 0
    header = capsys.readouterr().err.splitlines()[0]
    assert header.startswith("pendulum (state feedback): ")
    assert "output feedback" not in header


def test_file_parameters_are_tagged_by_where_they_come_from(tmp_path, capsys):
    text = EXAMPLE.read_text()
    assert main(["params", str(EXAMPLE)]) == 0
    rows = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()[3:]
            if line.strip() and not line.rstrip().endswith(":")}  # the groups' headings
    assert "[U: given in the scenario file]" in rows["eps"]        # [observer] eps
    assert "[U: given in the scenario file]" in rows["a0"]         # [plant] params
    assert "[disturbance]" not in text and not re.search(r"^h\s*=", text, re.M)
    for name in ("d", "d_freq", "h"):                              # absent from the file
        assert "[D: library default]" in rows[name] and "has no" in rows[name]


def test_design_report_shows_the_zero_dynamics_method_not_a_placeholder():
    from adaptctl.scenarios import get

    rep = get("khalil-ex2").design_report()
    entry = rep.entry("zero dynamics")
    assert "data.zero_dynamics" not in entry.formula + entry.note
    assert entry.note == rep.data["zero_dynamics"]["method"]
    assert "central differences" in entry.note
