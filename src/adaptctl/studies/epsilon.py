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
compiled module per feedback mode. Each ``(eps, d)`` point is simulated by one function,
:func:`_run_point`.

Why a study cannot be corrupted:

- **Interrupts.** A run that Ctrl-C stopped (``status == "interrupted"``) is never written:
  the study stops at once (``KeyboardInterrupt`` propagates) and the rows already written
  stay. An interrupt in the state-feedback reference run writes nothing for that ``d``
  (a half reference would give a wrong ``sup_dev_y``).
- **A manifest.** ``study.json`` records every setting: the scenario, every resolved
  parameter, the ``eps`` and ``d`` lists, ``T``, ``t_skip``, the feedback modes and the
  adaptctl version. Resuming with any difference is refused with the list of differences,
  and so is a ``study.csv`` without its ``study.json`` (its rows' settings are unknown).
- **Whole-line appends.** Each row is one ``os.write`` of the full line on an ``O_APPEND``
  descriptor, then ``fsync``; so a crash can damage only the last line. The column contract
  is fixed, so damage is detected without a checksum column: a row is valid iff it ends
  with a newline, has exactly the 10 fields, every numeric field parses, its ``(eps, d)``
  is a point of the study not seen before, and its status is not ``interrupted``. An
  invalid *last* line is dropped (the file is truncated back to the previous newline) and
  that point is redone, with a note; an invalid line before it is refused, naming the line.
- **One writer.** The study holds :class:`adaptctl.io.DirectoryLock` on its directory, so a
  second study on the same directory is refused instead of writing every row twice.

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

import errno
import json
import math
import os
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from adaptctl import __version__
from adaptctl.errors import ParameterError
from adaptctl.sim import simulate

STUDY_COLUMNS = ("eps", "d", "mse", "rms", "max_abs_e", "msd_sf", "sup_dev_y",
                 "sup_dev_y_after", "status", "wall_s")
_HEADER = ",".join(STUDY_COLUMNS)
_FEEDBACK = ("output", "state")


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
    if len(set(vals)) != len(vals):
        twice = sorted({x for x in vals if vals.count(x) > 1})
        raise ParameterError(f"the {name} list repeats " + ", ".join(f"{x:g}" for x in twice),
                             hint=f"give each {name} once")
    return vals


def _key(eps: float, d: float) -> tuple[str, str]:
    return (repr(float(eps)), repr(float(d)))


# ---------------------------------------------------------------------------------------
# one point


def _point_values(scenario, base_values: Mapping, eps: float, d: float) -> dict:
    values = {**base_values, "eps": eps}
    if "d" in scenario.param_names:
        values["d"] = d
    return values


def _run_point(scenario, base_values: Mapping, eps: float, d: float, feedback: str,
               built: dict | None = None):
    """Simulate the study's point ``(eps, d)`` under ``feedback``; the one place a point is run.

    When the scenario maps ``eps`` (and ``d``) to loop parameters (``Scenario.loop_names``)
    and ``built`` is given, the loop is built once per feedback mode (kept in ``built``) and
    each point only sets ``observer.eps`` / ``disturbance.gain`` in the parameter array: no
    rebuild, no recompile, the same numbers as a rebuilt run (tested).

    Parameters
    ----------
    scenario : Scenario
    base_values : mapping
        The resolved parameters of the study (``eps`` and ``d`` are replaced).
    eps, d : float
    feedback : {"output", "state"}
    built : dict, optional
        The study's cache of built set-ups, by feedback mode.

    Returns
    -------
    SimulationResult
        Finished, or stopped early (its status says why).

    Raises
    ------
    KeyboardInterrupt
        If the run was interrupted: its partial numbers must never become a row.
    """
    names = dict(getattr(scenario, "loop_names", {}) or {})
    has_d = "d" in scenario.param_names
    if built is not None and "eps" in names and (not has_d or "d" in names):
        if feedback not in built:
            built[feedback] = scenario.build(dict(base_values), feedback)[0]
        setup = built[feedback]
        over = {names["eps"]: eps}
        if has_d:
            over[names["d"]] = d
        p = setup.loop.params(setup.params, **over)
        res = simulate(setup.loop, setup.t_final, dt_save=setup.dt_save, method=setup.method,
                       h=setup.h, rtol=setup.rtol, atol=setup.atol, params=p)
    else:
        res, _, _ = scenario.run(_point_values(scenario, base_values, eps, d), feedback=feedback)
    if res.status == "interrupted":
        raise KeyboardInterrupt(res.message)
    return res


def _row(res, sf, eps: float, d: float, t_skip: float, wall: float) -> dict:
    """The study.csv row of one output-feedback run against its state-feedback reference."""
    m = res.t >= t_skip
    err = res.tracking_error()[m]
    n = min(res.t.size, sf.t.size)
    dev = np.abs(res.signal("y")[:n] - sf.signal("y")[:n])
    after = res.t[:n] >= t_skip
    return {"eps": eps, "d": d,
            "mse": float(np.mean(err**2)) if err.size else math.nan,
            "rms": float(np.sqrt(np.mean(err**2))) if err.size else math.nan,
            "max_abs_e": float(np.max(np.abs(err))) if err.size else math.nan,
            "msd_sf": float(np.mean(dev[after] ** 2)) if np.any(after) else math.nan,
            "sup_dev_y": float(dev.max()),
            "sup_dev_y_after": float(dev[after].max()) if np.any(after) else math.nan,
            "status": res.status if sf.ok else f"{res.status}/sf:{sf.status}",
            "wall_s": wall}


# ---------------------------------------------------------------------------------------
# the files: manifest, validated rows, whole-line appends


def _differences(old: dict, new: dict, *, unordered=("eps", "d"), ignore=()) -> list[str]:
    """What differs between a stored manifest and the current settings, in words.

    Keys in ``unordered`` hold lists compared as sets of points; keys in ``ignore`` are
    informational (the sweep's manifest passes its version fields).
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


def _check_manifest(out: Path, settings: dict) -> bool:
    """Refuse a directory whose study has other settings; ``True`` if the manifest exists."""
    meta, csv_path = out / "study.json", out / "study.csv"
    hint = f"use another --out, or delete {out} to start the study over"
    if not meta.exists():
        if csv_path.exists():
            raise ParameterError(f"{csv_path} exists but its manifest {meta.name} is missing, "
                                 "so the settings of its rows are unknown; refusing to mix them",
                                 hint=hint)
        return False
    try:
        old = json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ParameterError(f"cannot read the study manifest {meta}: {exc}", hint=hint) from None
    if not isinstance(old, dict):
        raise ParameterError(f"the study manifest {meta} is not a JSON object", hint=hint)
    diffs = _differences(old, settings)
    if diffs:
        raise ParameterError(f"{out} holds a study with other settings ("
                             + "; ".join(diffs) + "); refusing to mix them", hint=hint)
    return True


def _parse_row(raw: bytes, points: set, seen) -> tuple[dict | None, str]:
    """A data line of study.csv (without its newline) as a row, or ``(None, why invalid)``."""
    try:
        fields = raw.decode("utf-8").rstrip("\r").split(",")
    except UnicodeDecodeError:
        return None, "it is not text"
    if len(fields) != len(STUDY_COLUMNS):
        return None, f"it has {len(fields)} fields, not {len(STUDY_COLUMNS)}"
    row: dict = {}
    for col, cell in zip(STUDY_COLUMNS, fields):
        if col == "status":
            if not cell or "interrupted" in cell:
                return None, f"its status {cell!r} is not that of a finished run"
            row[col] = cell
            continue
        try:
            row[col] = float(cell)
        except ValueError:
            return None, f"its {col} {cell!r} is not a number"
    key = _key(row["eps"], row["d"])
    if key not in points:
        return None, f"(eps, d) = ({row['eps']:g}, {row['d']:g}) is not a point of this study"
    if key in seen:
        return None, f"(eps, d) = ({row['eps']:g}, {row['d']:g}) repeats an earlier row"
    return row, ""


def _read_rows(csv_path: Path, points: set, note: Callable[[str], None]) -> dict:
    """The valid rows of ``study.csv``, keyed by point; a damaged last line is dropped.

    Creates the file (header only) if it is missing or empty.
    """
    from adaptctl import io

    hint = f"repair or delete {csv_path} (or use another --out)"
    data = csv_path.read_bytes() if csv_path.exists() else b""
    if not data.strip():
        io.atomic_write_text(csv_path, _HEADER + "\n")
        return {}
    lines = data.split(b"\n")  # the last item is b"" when the file ends with a newline
    if len(lines) == 1 and _HEADER.encode().startswith(lines[0].rstrip(b"\r")):
        # no newline at all: the header itself was cut short (it has no rows yet)
        note(f"{csv_path}: the header was cut short; it is written again")
        io.atomic_write_text(csv_path, _HEADER + "\n")
        return {}
    if len(lines) == 1 or lines[0].rstrip(b"\r") != _HEADER.encode():
        raise ParameterError(f"{csv_path}: line 1 is not the study header {_HEADER!r}",
                             hint=hint)
    done: dict = {}
    offset = len(lines[0]) + 1
    body = lines[1:]
    for i, raw in enumerate(body):
        last = i == len(body) - 1
        if last and raw == b"":
            break  # the file ends with a newline
        complete = not last  # the final item has no newline after it
        row, why = _parse_row(raw, points, done) if complete else (None, "it has no newline")
        is_last_line = last or (i == len(body) - 2 and body[-1] == b"")
        if row is None:
            lineno = i + 2
            if not is_last_line:
                raise ParameterError(f"{csv_path}: line {lineno} is damaged ({why}); it is not "
                                     "the last line, so this is not an interrupted write",
                                     hint=hint)
            note(f"{csv_path}: line {lineno}, the last, is damaged ({why}), as a crash "
                 "in the middle of a write leaves it; it is dropped and its point run again")
            _truncate(csv_path, offset)
            break
        done[_key(row["eps"], row["d"])] = row
        offset += len(raw) + 1
    return done


def _truncate(path: Path, size: int) -> None:
    from adaptctl.io import OutputError

    try:
        fd = os.open(path, os.O_WRONLY)
        try:
            os.ftruncate(fd, size)
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as exc:
        raise OutputError(f"cannot repair {path}: {exc.strerror or exc}") from exc


def _cell(v) -> str:
    # repr round-trips a float exactly, so a resumed row equals the one computed
    return repr(float(v)) if not isinstance(v, str) else v.replace(",", ";")


def _append_row(path: Path, row: Mapping) -> None:
    """Append one row as one whole line: a single ``os.write`` on ``O_APPEND``, then fsync."""
    from adaptctl.io import OutputError

    data = (",".join(_cell(row[k]) for k in STUDY_COLUMNS) + "\n").encode()
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND)
    except OSError as exc:
        raise OutputError(f"cannot append a row to {path}: {exc.strerror or exc}") from exc
    try:
        size = os.fstat(fd).st_size
        try:
            if os.write(fd, data) != len(data):
                raise OSError(errno.ENOSPC, "short write (disk full?)")
            os.fsync(fd)
        except OSError as exc:
            try:  # leave no half row behind
                os.ftruncate(fd, size)
            except OSError:
                pass
            raise OutputError(f"cannot append a row to {path}: {exc.strerror or exc}",
                              hint="free some disk space; the study resumes from the rows kept"
                              ) from exc
    finally:
        os.close(fd)


# ---------------------------------------------------------------------------------------
# the study


def _warn(text: str) -> None:
    warnings.warn(text, RuntimeWarning, stacklevel=3)


def epsilon_study(scenario, eps_values: Sequence[float], d_values: Sequence[float] = (0.0,), *,
                  overrides: Mapping[str, object] | None = None, t_skip: float | None = None,
                  out_dir: str | os.PathLike | None = None,
                  progress: Callable[[int, int, dict], None] | None = None,
                  note: Callable[[str], None] | None = None) -> EpsilonStudy:
    """Run the scenario over ``eps x d`` (output feedback) and each ``d`` in state feedback.

    Parameters
    ----------
    scenario : Scenario
        Must have parameters ``eps`` and, if any ``d != 0``, ``d``.
    eps_values, d_values : sequences of float
        Each value once.
    overrides : mapping, optional
        Other scenario parameters (``--set``).
    t_skip : float, optional
        Start of the window for the error statistics (default: 20 % of the horizon, the
        transient of the estimates and of the peaking).
    out_dir : path, optional
        Where ``study.csv`` and ``study.json`` go (the directory is created and locked for
        the call). An existing study with the same settings is resumed; one with other
        settings, a ``study.csv`` without ``study.json``, or a damaged line before the last
        is refused (see the module docstring).
    progress : callable(done, total, row), optional
        Called after each new row.
    note : callable(str), optional
        Told about repairs (a damaged last row dropped); default: a ``RuntimeWarning``.

    Raises
    ------
    ParameterError
        For bad values or a directory that holds another study.
    KeyboardInterrupt
        On Ctrl-C, after the rows finished so far are written (none of the interrupted run).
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
    for e in eps_values:  # every point's values within their limits, before any run
        for d in d_values:
            scenario.resolve(_point_values(scenario, base, e, d))
    T = float(base["T"])
    if not (math.isfinite(T) and T > 0):
        raise ParameterError(f"horizon T must be a finite number > 0, got {T:g}", hint="e.g. --set T=20")
    t_skip = 0.2 * T if t_skip is None else float(t_skip)
    if not 0 <= t_skip < T:
        raise ParameterError(f"t_skip = {t_skip:g} must lie in [0, T = {T:g})")
    settings = json.loads(json.dumps({
        "adaptctl": __version__, "scenario": scenario.name, "eps": eps_values, "d": d_values,
        "T": T, "t_skip": t_skip, "feedback": list(_FEEDBACK),
        # Ts = 0 (the continuous loop) is left out, so that studies stored before the
        # sampled-data mode existed resume
        "parameters": {k: v for k, v in base.items()
                       if k not in ("eps", "d") and not (k == "Ts" and v == 0)}}))
    if out_dir is None:
        return _sweep(scenario, base, eps_values, d_values, t_skip, settings, {}, None, progress)
    from adaptctl import io

    out = io.prepare_output_dir(out_dir)
    with io.DirectoryLock(out, "study"):
        if not _check_manifest(out, settings):
            io.atomic_write_text(out / "study.json", json.dumps(settings, indent=2) + "\n")
        points = {_key(e, d) for e in eps_values for d in d_values}
        done = _read_rows(out / "study.csv", points, note or _warn)
        return _sweep(scenario, base, eps_values, d_values, t_skip, settings, done,
                      out / "study.csv", progress)


def _sweep(scenario, base, eps_values, d_values, t_skip, settings, done, csv_path,
           progress) -> EpsilonStudy:
    """Run the points not yet ``done`` (state-feedback reference first, per ``d``)."""
    total = len(eps_values) * len(d_values)
    rows = [done[_key(e, d)] for d in d_values for e in eps_values if _key(e, d) in done]
    sf_cache: dict[float, object] = {}
    built: dict[str, object] = {}  # one built loop per feedback mode; points set parameters
    for d in d_values:
        for e in eps_values:
            if _key(e, d) in done:
                continue
            t0 = time.perf_counter()
            if d not in sf_cache:
                sf_cache[d] = _run_point(scenario, base, base["eps"], d, "state", built)
            res = _run_point(scenario, base, e, d, "output", built)
            row = _row(res, sf_cache[d], e, d, t_skip, time.perf_counter() - t0)
            if csv_path is not None:
                _append_row(csv_path, row)
            rows.append(row)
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
