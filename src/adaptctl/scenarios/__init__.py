"""The registry of scenarios reproducing the documents' examples."""

from __future__ import annotations

from adaptctl.errors import ParameterError
from adaptctl.scenarios import khalil_ex1, khalil_ex2, khalil_flexjoint
from adaptctl.scenarios.base import Param, Scenario, Setup, parse_assignments, summarize

SCENARIOS: dict[str, Scenario] = {
    s.name: s for s in (khalil_ex1.KNOWN_C, khalil_ex1.UNKNOWN, khalil_ex2.EX2,
                            khalil_flexjoint.FLEXJOINT)
}


def get(name: str) -> Scenario:
    """The scenario called ``name``, or loaded from ``name`` if it is a ``.toml`` file path."""
    if not isinstance(name, str):
        raise ParameterError(f"a scenario is named by a string, got {type(name).__name__}",
                             hint='e.g. get("khalil-ex1-unknown") or '
                             'get("examples/pendulum.toml")')
    if name.endswith(".toml"):
        from adaptctl.scenarios.from_file import load_scenario

        return load_scenario(name)
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ParameterError(f"unknown scenario {name!r}",
                             hint="run `adaptctl list`, or give a scenario file NAME.toml; valid: "
                             + ", ".join(SCENARIOS)) from None


__all__ = ["SCENARIOS", "Param", "Scenario", "Setup", "get", "parse_assignments", "summarize"]
