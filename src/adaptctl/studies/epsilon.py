"""The epsilon / disturbance study: tracking error against the observer's epsilon and a disturbance bound.

Khalil, Lecture 4: under output feedback the mean-square tracking error is ``O(eps)``
(slide 22), ``O(eps + d1)`` with a bounded disturbance ``|d| <= d1`` (slides 46-47; spec
A.8-A.9), and output-feedback trajectories approach the state-feedback ones as
``eps -> 0`` (slide 25). The spec warns that for Example 1 at ``eps = 0.01`` they are not
yet close (``sup |y_of - y_sf| ~ 0.12``; recovery is visible only for ``eps <~ 1e-3``).

:func:`epsilon_study` runs the scenario over a grid of ``eps`` and ``d``, and for each ``d``
once in state feedback; each finished run is appended to ``study.csv`` at once, so an
interrupted study loses nothing and a second call with the same settings resumes where
it stopped. ``eps`` and ``d`` live in the flat parameter array, so all runs share one
compiled module per feedback mode.

``study.csv`` columns (a contract, see :data:`STUDY_COLUMNS`)::

    eps, d, mse, rms, max_abs_e, msd_sf, sup_dev_y, sup_dev_y_after, status, wall_s

``mse`` and ``rms`` are ``mean(e^2)`` and its root over ``[t_skip, T]``; ``max_abs_e`` is
``max |e|`` there; ``msd_sf`` is ``mean((y_of - y_sf)^2)`` over ``[t_skip, T]``,
``sup_dev_y`` is ``sup |y_of - y_sf|`` over ``[0, T]`` and ``sup_dev_y_after`` over
``[t_skip, T]`` (against the state-feedback run with the same ``d``).

What to expect: ``mean(e^2) <= V(0)/T_w + k eps + k' d`` over a window ``T_w``, so the
``eps``-dependence shows once the window excludes the transient; under persistent
excitation and ``d = 0`` the error tends to 0 for every small ``eps``, and the
``eps``-dependence is in the gap to state feedback (``sup_dev_y``, ``msd_sf``), which
shrinks about linearly in ``eps``.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from adaptctl.errors import ParameterError

STUDY_COLUMNS = ("eps", "d", "mse", "rms", "max_abs_e", "msd_sf", "sup_dev_y",
                 "sup_dev_y_after", "status", "wall_s")


@dataclass(frozen=True)
class EpsilonStudy:
    """Rows of the study (one dict per ``(eps, d)``) and its settings."""

    scenario: str
    rows: tuple[dict, ...]
    settings: dict

    def table(self, key: str, d: float) -> tuple[np.ndarray, np.ndarray]:
        """``(eps, key)`` for one disturbance bound, sorted by ``eps``."""
        r = sorted((x for x in self.rows if x["d"] == d), key=lambda x: x["eps"])
        return np.array([x["eps"] for x in r]), np.array([x[key] for x in r], dtype=float)

    def slope(self, d: float = 0.0, key: str = "mse") -> float:
        """Least-squares slope of ``log key`` against ``log eps`` (1 means ``O(eps)``)."""
        e, v = self.table(key, d)
        ok = (e > 0) & (v > 0) & np.isfinite(v)
        if ok.sum() < 2:
            return math.nan
        return float(np.polyfit(np.log(e[ok]), np.log(v[ok]), 1)[0])


def _check_values(name: str, values: Sequence[float], positive: bool) -> list[float]:
    vals = [float(x) for x in values]
    if not vals:
        raise ParameterError(f"the study needs at least one value of {name}")
    for x in vals:
        if not math.isfinite(x) or (positive and x <= 0) or (not positive and x < 0):
            raise ParameterError(f"{name} = {x:g} is not allowed in the study",
                                 hint=f"{name} must be {'> 0' if positive else '>= 0'}")
    return vals


def _key(eps: float, d: float) -> tuple[str, str]:
    return (repr(float(eps)), repr(float(d)))


def epsilon_study(scenario, eps_values: Sequence[float], d_values: Sequence[float] = (0.0,), *,
                  overrides: Mapping[str, object] | None = None, t_skip: float | None = None,
                  out_dir: str | os.PathLike | None = None,
                  progress: Callable[[int, int, dict], None] | None = None) -> EpsilonStudy:
    """Run the scenario over ``eps x d`` (output feedback) and each ``d`` in state feedback.

    Parameters
    ----------
    scenario : Scenario
        Must have parameters ``eps`` and, if any ``d != 0``, ``d``.
    eps_values, d_values : sequences of float
    overrides : mapping, optional
        Other scenario parameters (``--set``).
    t_skip : float, optional
        Start of the window for the error statistics (default: 20 % of the horizon, the
        transient of the estimates and of the peaking).
    out_dir : path, optional
        Where ``study.csv`` and ``study.json`` go; an existing study with the same
        settings is resumed, one with different settings is refused.
    progress : callable(done, total, row), optional
    """
    names = set(scenario.param_names)
    if "eps" not in names:
        raise ParameterError(f"scenario {scenario.name} has no parameter eps to sweep")
    eps_values = _check_values("eps", eps_values, positive=True)
    d_values = _check_values("d", d_values, positive=False)
    if any(d != 0 for d in d_values) and "d" not in names:
        raise ParameterError(f"scenario {scenario.name} has no disturbance parameter d",
                             hint="sweep eps only (--d 0)")
    overrides = dict(overrides or {})
    for k in ("eps", "d"):
        if k in overrides:
            raise ParameterError(f"--set {k}=... conflicts with the swept values; use --{k}")
    base = scenario.resolve(overrides)
    T = float(base["T"])
    if not (math.isfinite(T) and T > 0):
        raise ParameterError(f"horizon T must be a finite number > 0, got {T:g}", hint="e.g. --set T=20")
    t_skip = 0.2 * T if t_skip is None else float(t_skip)
    if not 0 <= t_skip < T:
        raise ParameterError(f"t_skip = {t_skip:g} must lie in [0, T = {T:g})")
    settings = {"scenario": scenario.name, "overrides": {k: base[k] for k in overrides},
                "t_skip": t_skip, "T": T}
    done: dict[tuple[str, str], dict] = {}
    csv_path = None
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        csv_path = out / "study.csv"
        meta = out / "study.json"
        if meta.exists():
            old = json.loads(meta.read_text())
            if old != settings:
                raise ParameterError(
                    f"{out} holds a study with other settings ({old}); refusing to mix them",
                    hint="choose another --out directory or delete that one")
        meta.write_text(json.dumps(settings, indent=2) + "\n")
        if csv_path.exists():
            with csv_path.open() as fh:
                for r in csv.DictReader(fh):
                    row = {k: (r[k] if k == "status" else float(r[k])) for k in STUDY_COLUMNS}
                    done[_key(row["eps"], row["d"])] = row
        else:
            with csv_path.open("w", newline="") as fh:
                csv.writer(fh).writerow(STUDY_COLUMNS)
    todo = [(e, d) for d in d_values for e in eps_values if _key(e, d) not in done]
    total = len(eps_values) * len(d_values)
    sf_cache: dict[float, object] = {}
    rows = [done[_key(e, d)] for d in d_values for e in eps_values if _key(e, d) in done]
    for e, d in todo:
        t0 = time.perf_counter()
        ov = {**overrides, "eps": e}
        if "d" in names:
            ov["d"] = d
        res, _, _ = scenario.run(ov, feedback="output")
        if d not in sf_cache:
            sf_cache[d], _, _ = scenario.run({**overrides, **({"d": d} if "d" in names else {})},
                                             feedback="state")
        sf = sf_cache[d]
        m = res.t >= t_skip
        err = res.tracking_error()[m]
        n = min(res.t.size, sf.t.size)
        dev = np.abs(res.signal("y")[:n] - sf.signal("y")[:n])
        row = {"eps": e, "d": d, "mse": float(np.mean(err**2)) if err.size else math.nan,
               "rms": float(np.sqrt(np.mean(err**2))) if err.size else math.nan,
               "max_abs_e": float(np.max(np.abs(err))) if err.size else math.nan,
               "msd_sf": float(np.mean(dev[res.t[:n] >= t_skip] ** 2))
               if np.any(res.t[:n] >= t_skip) else math.nan,
               "sup_dev_y": float(dev.max()), "sup_dev_y_after": float(dev[res.t[:n] >= t_skip].max())
               if np.any(res.t[:n] >= t_skip) else math.nan,
               "status": res.status if sf.ok else f"{res.status}/sf:{sf.status}",
               "wall_s": time.perf_counter() - t0}
        rows.append(row)
        if csv_path is not None:
            with csv_path.open("a", newline="") as fh:
                csv.writer(fh).writerow([row[k] for k in STUDY_COLUMNS])
        if progress is not None:
            progress(len(rows), total, row)
    return EpsilonStudy(scenario=scenario.name, rows=tuple(rows), settings=settings)


def plot_epsilon_study(study: EpsilonStudy):
    """Mean-square error against eps (log-log, one line per d), against d, and the OF-SF gap."""
    import matplotlib.pyplot as plt

    ds = sorted({r["d"] for r in study.rows})
    fig, ax = plt.subplots(1, 3, figsize=(14, 4.2), constrained_layout=True)
    for d in ds:
        e, v = study.table("mse", d)
        ax[0].loglog(e, v, "o-", label=f"d = {d:g} (slope {study.slope(d):.2f})")
        e, g = study.table("sup_dev_y", d)
        ax[2].loglog(e, g, "o-", label=f"d = {d:g} (slope {study.slope(d, 'sup_dev_y'):.2f})")
    ax[0].set(xlabel="eps", ylabel=f"mean e^2 over [{study.settings['t_skip']:g}, T]",
              title="mean-square tracking error vs eps (slide 22: O(eps))")
    ax[0].legend()
    epss = sorted({r["eps"] for r in study.rows})
    for e in epss:
        r = sorted((x for x in study.rows if x["eps"] == e), key=lambda x: x["d"])
        ax[1].plot([x["d"] for x in r], [x["mse"] for x in r], "o-", label=f"eps = {e:g}")
    ax[1].set(xlabel="disturbance bound d", ylabel="mean e^2", yscale="log",
              title="vs the disturbance bound (slide 47: O(eps + d))")
    ax[1].legend(fontsize=8)
    ax[2].set(xlabel="eps", ylabel="sup |y_of - y_sf|",
              title="output vs state feedback (slide 25)")
    ax[2].legend()
    fig.suptitle(f"{study.scenario}: epsilon / disturbance study")
    return fig
