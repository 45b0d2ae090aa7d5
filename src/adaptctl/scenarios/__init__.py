"""The registry of scenarios reproducing the documents' examples.

The registry is a table ``name -> (module, attribute, summary)``: ``adaptctl list`` reads
names and one-line summaries from it without importing a scenario module, because those
modules import the components, numba and scipy (most of a second at start-up, while a
listing needs none of it). A scenario's module is imported on the first :func:`get` of it.
:data:`SCENARIOS` is a read-only mapping ``name -> Scenario`` that loads on access.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING

from adaptctl.errors import ParameterError

if TYPE_CHECKING:
    from adaptctl.scenarios.base import Param, Scenario, Setup, parse_assignments, summarize

#: name -> (module, attribute, summary); each summary must equal the Scenario's own
#: (tests/unit/test_startup.py checks it). The summaries name no feedback mode: that is a
#: run option (``--feedback``), and the run header states it.
_REGISTRY: dict[str, tuple[str, str, str]] = {
    "khalil-ex1-known-c": (
        "adaptctl.scenarios.khalil_ex1", "KNOWN_C",
        "Example 1, c/(s(s+a)) with c = 2 known, a = 1 adapted (slides 31-32)"),
    "khalil-ex1-unknown": (
        "adaptctl.scenarios.khalil_ex1", "UNKNOWN",
        "Example 1, c/(s(s+a)) with a = -1, c = 2 both adapted, y(0) = 1 (slides 33-35)"),
    "khalil-ex1-no-pe": (
        "adaptctl.scenarios.khalil_ex1", "NO_PE",
        "Example 1 with r = 0: no persistent excitation, e -> 0 while theta_hat stops "
        "away from theta (slides 17-20)"),
    "khalil-ex2": (
        "adaptctl.scenarios.khalil_ex2", "EX2",
        "Example 2, xi1' = xi2 + theta xi1^2 (n = 3, m = 1), theta = 1, y_r = 0.1 sin t "
        "(slides 36-42)"),
    "khalil-flexjoint": (
        "adaptctl.scenarios.khalil_flexjoint", "FLEXJOINT",
        "single-link flexible-joint manipulator of slide 8 (n = 4, four unknown theta), "
        "exciting three-sine reference"),
    "sliding-flexjoint-nominal": (
        "adaptctl.scenarios.sliding_flexjoint", "NOMINAL_SCENARIO",
        "sliding paper, flexible-joint robot, Fig. 1: true plant, hat model, no noise, no limit"),
    "sliding-flexjoint-uncertain": (
        "adaptctl.scenarios.sliding_flexjoint", "UNCERTAIN_SCENARIO",
        "sliding paper, flexible-joint robot, Fig. 2: +5 % parameters, noise 1e-3 held at "
        "1 kHz, |u| <= 100"),
    "sliding-flexjoint-adaptive": (
        "adaptctl.scenarios.sliding_flexjoint", "ADAPTIVE_SCENARIO",
        "sliding paper, flexible-joint robot: where adaptive gains beat constant ones "
        "(z_hat_3(0) = 350 outside the constant gains' domain, +5 % parameters); "
        "summary.json compares with a constant-gain run"),
    "sliding-pendulum-fault": (
        "adaptctl.scenarios.sliding_pendulum_fault", "FAULT_SCENARIO",
        "sliding observer with the fault parameter (Marino-Tomei): a pendulum whose "
        "actuator loses 20 % at 5 s; the fault estimated and detected"),
    "farrell-polycarpou": (
        "adaptctl.scenarios.approximation", "FARRELL_POLYCARPOU",
        "adaptive approximation-based feedback linearization (slides 49-52) of a pendulum "
        "with unknown friction and gravity; any approximator family"),
    "seshagiri-khalil": (
        "adaptctl.scenarios.approximation", "SESHAGIRI_KHALIL",
        "robust adaptive approximation-based control with a high-gain observer (slides 53-61) "
        "of a pendulum with unknown friction and gravity; any approximator family"),
}


def names() -> tuple[str, ...]:
    """The built-in scenarios' names, in listing order (imports nothing)."""
    return tuple(_REGISTRY)


def summaries() -> dict[str, str]:
    """``name -> one-line summary`` of the built-in scenarios (imports nothing)."""
    return {name: entry[2] for name, entry in _REGISTRY.items()}


def _load(name: str) -> Scenario:
    module, attr, _ = _REGISTRY[name]
    return getattr(importlib.import_module(module), attr)


class _LazyScenarios(Mapping):
    """``name -> Scenario`` over the registry; a scenario's module is imported on access."""

    def __getitem__(self, name: str) -> Scenario:
        if name not in _REGISTRY:
            raise KeyError(name)
        return _load(name)

    def __iter__(self) -> Iterator[str]:
        return iter(_REGISTRY)

    def __len__(self) -> int:
        return len(_REGISTRY)

    def __repr__(self) -> str:
        return f"SCENARIOS({', '.join(_REGISTRY)})"


SCENARIOS: Mapping[str, Scenario] = _LazyScenarios()


def get(name: str) -> Scenario:
    """The scenario called ``name``, or loaded from ``name`` if it is a ``.toml`` file path."""
    if not isinstance(name, str):
        raise ParameterError(f"a scenario is named by a string, got {type(name).__name__}",
                             hint="run `adaptctl list`, or give a scenario file NAME.toml, "
                             'e.g. get("khalil-ex1-unknown") or get("examples/pendulum.toml")')
    if name.endswith(".toml"):
        from adaptctl.scenarios.from_file import load_scenario

        return load_scenario(name)
    if name not in _REGISTRY:
        raise ParameterError(f"unknown scenario {name!r}",
                             hint="run `adaptctl list`, or give a scenario file NAME.toml; valid: "
                             + ", ".join(_REGISTRY))
    return _load(name)


_FROM_BASE = frozenset({"Param", "Scenario", "Setup", "parse_assignments", "summarize"})


def __getattr__(attr: str):
    # Param, Scenario, ... live in .base, which imports numpy and the simulator: load it
    # only when one of them is asked for, so that `import adaptctl.scenarios` stays light.
    if attr in _FROM_BASE:
        from adaptctl.scenarios import base

        return getattr(base, attr)
    raise AttributeError(f"module {__name__!r} has no attribute {attr!r}")


__all__ = ["SCENARIOS", "Param", "Scenario", "Setup", "get", "names", "parse_assignments",
           "summaries", "summarize"]
