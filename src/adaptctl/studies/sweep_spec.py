"""The definition of a sweep: its grids, its distributions and the rule that numbers its runs.

See :mod:`adaptctl.studies.sweep` and ``docs/sweeps.md``. The distribution text is read by a
small strict parser (regular expressions); nothing a user writes is evaluated.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass, field

import numpy as np

from adaptctl.errors import ParameterError

#: The window of the error metrics: the last 10 s of the horizon, as in ``summary.json``.
LAST = 10.0
#: The band of ``settling_time`` (``|y - y_r|``) and of ``theta_converge_time.<name>``
#: (``|theta_hat - theta|``), stored in ``study.json`` as ``metrics_tolerances``.
SETTLING_BAND = 0.05
THETA_TOL = 0.1

#: The most runs one sweep may define without ``--force`` (the 1000-run Example 1 Monte
#: Carlo takes seconds; a million runs takes hours on a laptop). Above it ``-n 10**12`` ran
#: out of memory after two minutes, with a message about ``--set T=2``.
MAX_RUNS = 10**6
#: Bytes a run's row and bookkeeping take in memory during a sweep, beside 8 per column and
#: 8 per loop parameter (its point, its parameter row, its row of the table), measured
#: generously: the sweep refuses a study that would not fit in the memory available.
ROW_OVERHEAD = 1024


def available_memory() -> int | None:
    """Bytes of memory available now (``MemAvailable``), or None where it is not known."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return None


def check_size(n_runs: int, n_columns: int, n_params: int, forced: bool = False) -> None:
    """Refuse a sweep of ``n_runs`` above :data:`MAX_RUNS` (unless ``forced``) or whose
    rows would not fit in the memory available (forced or not), with the estimate."""
    need = n_runs * (8 * (n_columns + n_params) + ROW_OVERHEAD)
    avail = available_memory()
    if avail is not None and need > 0.8 * avail:
        raise ParameterError(f"the sweep defines {n_runs:,} runs, which need about "
                             f"{need / 1024**3:.3g} GiB of memory; {avail / 1024**3:.3g} GiB "
                             "are available", hint="fewer runs (-n, --grid), or split the "
                             "study into several --out directories")
    if n_runs > MAX_RUNS and not forced:
        raise ParameterError(f"the sweep defines {n_runs:,} runs, more than the limit of "
                             f"{MAX_RUNS:,} (about {need / 1024**3:.3g} GiB of memory)",
                             hint="fewer runs (-n, --grid), or --force to run them anyway")


_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_DIST_RE = re.compile(rf"^\s*(uniform|normal)\s*\(\s*({_NUM})\s*,\s*({_NUM})\s*\)\s*$")
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z0-9_]+)*$")


@dataclass(frozen=True)
class Distribution:
    """``uniform(lo, hi)`` (``lo < hi``) or ``normal(mu, sigma)`` (``sigma > 0``)."""

    kind: str
    a: float
    b: float

    def __post_init__(self):
        if self.kind not in ("uniform", "normal"):
            raise ParameterError(f"unknown distribution {self.kind!r}",
                                 hint="uniform(lo,hi) or normal(mu,sigma)")
        if not (math.isfinite(self.a) and math.isfinite(self.b)):
            raise ParameterError(f"{self.text}: the numbers must be finite")
        if self.kind == "uniform" and not self.a < self.b:
            raise ParameterError(f"{self.text}: needs lo < hi", hint="e.g. uniform(-1.9,1.9)")
        if self.kind == "normal" and not self.b > 0:
            raise ParameterError(f"{self.text}: needs sigma > 0", hint="e.g. normal(0,0.1)")

    @property
    def text(self) -> str:
        """Canonical text, e.g. ``uniform(-1.9,1.9)`` (floats by ``repr``: exact)."""
        return f"{self.kind}({self.a!r},{self.b!r})"

    def draw(self, rng: np.random.Generator) -> float:
        if self.kind == "uniform":
            return float(rng.uniform(self.a, self.b))
        return float(rng.normal(self.a, self.b))


def parse_distribution(text: str) -> Distribution:
    """``"uniform(lo,hi)"`` or ``"normal(mu,sigma)"`` with plain decimal numbers.

    Raises
    ------
    ParameterError
        For anything else (no expressions are evaluated).
    """
    if isinstance(text, Distribution):
        return text
    m = _DIST_RE.match(str(text))
    if m is None:
        raise ParameterError(f"cannot read the distribution {text!r}",
                             hint="write uniform(LO,HI) or normal(MU,SIGMA) with plain "
                             "numbers, e.g. uniform(-1.9,1.9)")
    return Distribution(m.group(1), float(m.group(2)), float(m.group(3)))


def _split_assignment(text: str, option: str) -> tuple[str, str]:
    if not isinstance(text, str) or "=" not in text:
        raise ParameterError(f"{option} expects NAME=..., got {text!r}",
                             hint="e.g. --grid gamma=5,10,20 or --random a=uniform(-1.9,1.9)")
    name, value = (s.strip() for s in text.split("=", 1))
    if not _NAME_RE.match(name):
        raise ParameterError(f"{option} {text!r}: {name!r} is not a parameter name")
    return name, value


def parse_grid(text: str) -> tuple[str, list[str]]:
    """``"NAME=v1,v2,..."`` -> ``(NAME, ["v1", "v2", ...])`` (values parsed later, by name)."""
    name, value = _split_assignment(text, "--grid")
    vals = [v.strip() for v in value.split(",")]
    if not value or any(not v for v in vals):
        raise ParameterError(f"--grid {text!r}: empty value", hint="e.g. --grid gamma=5,10,20")
    return name, vals


def parse_random(text: str) -> tuple[str, Distribution]:
    """``"NAME=uniform(lo,hi)"`` -> ``(NAME, Distribution)``."""
    name, value = _split_assignment(text, "--random")
    return name, parse_distribution(value)


# ---------------------------------------------------------------------------------------
# the definition


@dataclass(frozen=True)
class SweepDefinition:
    """What a study runs; stored in ``study.json`` and compared on resume.

    Attributes
    ----------
    scenario : str
    feedback : str
    seed, n : int
    grids : tuple of (name, tuple of values)
    randoms : tuple of (name, Distribution)
    parameters : dict
        The resolved scenario parameters that are not swept (``--set`` included).
    cases : tuple of tuple of (name, value)
        Explicit points run in the order given, instead of ``grids`` (empty: the grids'
        product). Every case names the same parameters, each with its value (a value a
        case did not give is the parameter's resolved one); stored as ``"cases"`` only when
        there are some, so a grid study's ``study.json`` is unchanged.
    window : float
        The error window [s]: ``rms_e`` and ``max_abs_e`` are over the last ``window``
        seconds of the horizon (``metrics_window_s``; default :data:`LAST`), and name their
        columns (:func:`adaptctl.studies.sweep_store.red_column`).
    """

    scenario: str
    feedback: str
    seed: int
    n: int
    grids: tuple
    randoms: tuple
    parameters: dict = field(default_factory=dict)
    cases: tuple = ()
    window: float = LAST

    @property
    def names(self) -> tuple[str, ...]:
        fixed = tuple(k for k, _ in self.cases[0]) if self.cases else ()
        return tuple(g[0] for g in self.grids) + fixed + tuple(r[0] for r in self.randoms)

    @property
    def n_points(self) -> int:
        if self.cases:
            return len(self.cases)
        return math.prod(len(g[1]) for g in self.grids)

    @property
    def n_runs(self) -> int:
        return self.n_points * self.n

    def point(self, run: int) -> dict:
        """The swept values of run ``run`` (grid values, then draws from ``[seed, run]``)."""
        g = run // self.n
        if self.cases:
            out = dict(self.cases[g])
            if self.randoms:
                rng = np.random.default_rng([self.seed, run])
                for name, dist in self.randoms:
                    out[name] = dist.draw(rng)
            return out
        out = {}
        for name, vals in reversed(self.grids):  # the last grid varies fastest
            out[name] = vals[g % len(vals)]
            g //= len(vals)
        out = {name: out[name] for name, _ in self.grids}
        if self.randoms:
            rng = np.random.default_rng([self.seed, run])
            for name, dist in self.randoms:
                out[name] = dist.draw(rng)
        return out

    def to_json(self) -> dict:
        spec = {
            "scenario": self.scenario, "feedback": self.feedback, "seed": self.seed,
            "n": self.n, "runs": self.n_runs,
            "grids": [[k, list(v)] for k, v in self.grids],
            "random": [[k, d.text] for k, d in self.randoms],
            "metrics_window_s": self.window,
            "metrics_tolerances": {"settling_band": SETTLING_BAND, "theta_tol": THETA_TOL},
            "parameters": self.parameters}
        if self.cases:
            spec["cases"] = [dict(c) for c in self.cases]
        return json.loads(json.dumps(spec))


def differences(old: dict, new: dict, *, unordered=(), ignore=()) -> list[str]:
    """What differs between a stored definition and the current one, in words.

    Keys in ``unordered`` hold lists compared as sets of points; keys in ``ignore`` are
    informational (the version fields).
    """
    diffs = []
    missing = object()
    for k in sorted(set(old) | set(new), key=str):
        if k in ignore:
            continue
        a, b = old.get(k, missing), new.get(k, missing)
        if (k in unordered and isinstance(a, list) and isinstance(b, list)
                and sorted(a, key=repr) == sorted(b, key=repr)):
            continue  # the same points in another order
        if k == "parameters" and isinstance(a, dict) and isinstance(b, dict):
            for name in sorted(set(a) | set(b)):
                if a.get(name, missing) != b.get(name, missing):
                    diffs.append(f"{name}: stored {a.get(name, '(none)')!r}, now "
                                 f"{b.get(name, '(none)')!r}")
        elif a != b:
            diffs.append(f"{k}: stored {'(none)' if a is missing else repr(a)}, now "
                         f"{'(none)' if b is missing else repr(b)}")
    return diffs


def _differences(old: dict, new: dict) -> list[str]:
    """The stored definition against the current one (the version fields informational)."""
    return differences(old, new, unordered=(), ignore=("adaptctl", "format", "scenario_file"))
