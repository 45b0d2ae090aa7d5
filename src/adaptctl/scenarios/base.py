"""Scenarios: a document's simulation set-up as one named, parameterised definition.

The CLI (``adaptctl run``), the example scripts, the benchmarks and the reproduction
tests all build from the same :class:`Scenario`. Every parameter carries a status tag,
those of the reconstruction of the lecture in ``docs/equations.md`` (C certain, V
verified, R reconstructed, G guess, F inferred from figure axes, X inconsistency resolved,
P printed) or, for a scenario file, U (given in the file) and D (the library's default),
so that users see which values the documents print and which were chosen here.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from adaptctl.errors import ParameterError
from adaptctl.sim import ClosedLoop, SimulationResult, simulate

TAGS = {"C": "certain (printed)", "V": "verified", "R": "reconstructed", "G": "guess",
        "F": "inferred from figure axes", "X": "source inconsistent, resolved", "P": "printed",
        "U": "given in the scenario file", "D": "library default"}


@dataclass(frozen=True)
class Param:
    """One scenario parameter.

    Attributes
    ----------
    name : str
        Name used by ``--set NAME=VALUE``.
    default : float or str
    doc : str
    tag : str
        Status tag (see :data:`TAGS`).
    choices : tuple of str, optional
        For string parameters.
    """

    name: str
    default: float | str
    doc: str
    tag: str = "C"
    choices: tuple[str, ...] | None = None

    def parse(self, text: str) -> float | str:
        if self.choices is not None:
            if text not in self.choices:
                raise ParameterError(f"{self.name}={text!r} is not one of: " + ", ".join(self.choices))
            return text
        try:
            v = float(text)
        except ValueError:
            raise ParameterError(f"--set {self.name}={text!r}: not a number",
                                 hint=f"write e.g. --set {self.name}={self.default}") from None
        if math.isnan(v):
            raise ParameterError(f"--set {self.name}: NaN is not a valid value")
        return v


@dataclass(frozen=True)
class Setup:
    """What a scenario builds: the closed loop and how to run it."""

    loop: ClosedLoop
    t_final: float
    dt_save: float
    method: str
    h: float | None
    theta_true: dict[str, float]
    design: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Scenario:
    """A named simulation set-up from the documents.

    Attributes
    ----------
    name : str
    summary : str
        One line, shown by ``adaptctl list``.
    citation : str
        Document, slides and spec section.
    params : tuple of Param
    builder : callable(values: dict, feedback: str) -> Setup
    figure : callable(result, setup, values) -> matplotlib Figure
    report : callable(values: dict) -> DesignReport, optional
        The design computed from the parameters, with the printed constants beside the
        computed ones (``adaptctl design``).
    """

    name: str
    summary: str
    citation: str
    params: tuple[Param, ...]
    builder: Callable[[dict, str], Setup]
    figure: Callable | None = None
    report: Callable | None = None

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def defaults(self) -> dict[str, float | str]:
        return {p.name: p.default for p in self.params}

    def resolve(self, overrides: Mapping[str, str | float] | None = None) -> dict:
        """Defaults updated by ``overrides``; string values are parsed.

        Raises
        ------
        ParameterError
            For an unknown name (the message lists the valid ones) or a malformed value.
        """
        values = self.defaults()
        by_name = {p.name: p for p in self.params}
        for k, v in (overrides or {}).items():
            if k not in by_name:
                raise ParameterError(
                    f"scenario {self.name} has no parameter {k!r}",
                    hint="valid names: " + ", ".join(self.param_names),
                )
            values[k] = by_name[k].parse(v) if isinstance(v, str) else v
        return values

    def build(self, overrides=None, feedback: str = "output") -> tuple[Setup, dict]:
        values = self.resolve(overrides)
        return self.builder(values, feedback), values

    def design_report(self, overrides=None):
        """The :class:`~adaptctl.analysis.DesignReport` for these parameters."""
        if self.report is None:
            raise ParameterError(f"scenario {self.name} has no design report")
        return self.report(self.resolve(overrides))

    def run(self, overrides=None, feedback: str = "output", progress=None):
        """Build and simulate; returns ``(result, setup, values)``."""
        setup, values = self.build(overrides, feedback)
        res = simulate(setup.loop, setup.t_final, dt_save=setup.dt_save, method=setup.method,
                       h=setup.h, progress=progress)
        return res, setup, values


def parse_assignments(items: list[str]) -> dict[str, str]:
    """``["eps=0.005", "gamma=20"]`` -> ``{"eps": "0.005", "gamma": "20"}``."""
    out = {}
    for it in items or []:
        if "=" not in it or not it.split("=", 1)[0].strip():
            raise ParameterError(f"--set expects NAME=VALUE, got {it!r}",
                                 hint="e.g. --set eps=0.005")
        k, v = it.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def summarize(result: SimulationResult, setup: Setup, values: dict, last: float = 10.0) -> dict:
    """The numbers of ``summary.json``: final estimates, errors over the last ``last`` s, max |u|."""
    t = result.t
    e = result.tracking_error()
    mask = t >= (t[-1] - last)
    u = result.signal("u")
    fin = {k: float(v[-1]) for k, v in result.estimates.items()}
    return {
        "status": result.status,
        "message": result.message,
        "t_end": float(t[-1]),
        "final_estimates": fin,
        "true_parameters": setup.theta_true,
        "rms_error_last_10s": float(np.sqrt(np.mean(e[mask] ** 2))),
        "max_error_last_10s": float(np.max(np.abs(e[mask]))),
        "max_abs_u": float(np.max(np.abs(u))),
        "wall_time_s": result.wall_time,
        "integrator": result.stats,
        "parameters": values,
        "design": setup.design,
    }
