"""Sweeps and Monte Carlo studies over a scenario: one compiled loop, resumable Parquet rows.

A designer never trusts one simulation: Khalil's Lecture 4 results hold for every true
parameter in Omega (Example 1, slides 26-35: ``(a, c)`` in ``[-1.9, 1.9] x [1.1, 2.9]``),
so a study draws the unknown parameters from Omega, sweeps the design constants and looks
at the worst run. :func:`sweep` runs such a study; ``adaptctl sweep`` is its command line
(``docs/sweeps.md``).

The runs
    Grids (``NAME=v1,v2,...``) combine as a cartesian product, in the order given (the last
    grid varies fastest); each grid point is run with ``n`` random draws. Run ``r`` is
    grid point ``r // n``, draw ``r % n``. The random values of run ``r`` are drawn, in the
    order the distributions were given, from ``numpy.random.default_rng([seed, r])``: a run
    is reproducible from the seed and its index alone, whatever else ran. Instead of grids
    a list of explicit points (``cases``: the sliding study's rows, each setting some
    parameters, ``method`` or ``observer_mode`` included) runs in the order given.

One compile
    A swept parameter that is a plain entry of the loop's parameter array (a dotted loop
    name such as ``plant.a``, or a scenario parameter listed in ``Scenario.loop_names``:
    ``eps``, ``d``, and for Example 1 the true ``a`` and ``c``) only changes that array:
    the loop is built once and every run shares its compiled module. Any other scenario
    parameter changes the design (``gamma``, the saturation levels, ``Ts``); the runs are
    grouped by the values of those, and each group is built once. A rebuilt design whose
    structure is unchanged loads the same compiled module (its key is a content hash), so
    it costs the design only.

The files (``DIR/``)
    ``study.json`` holds the definition (scenario, feedback, seed, n, grids, distributions,
    every resolved parameter); ``runs.parquet/`` is a directory of part files
    ``part-00000.parquet, ...``, one per batch of finished runs, each written to a hidden
    temporary name and renamed into place (:func:`adaptctl.io.atomic_write_bytes`). A
    SIGKILL therefore loses at most the batch in flight, never damages a written part, and
    readers (``pyarrow.parquet.read_table(DIR/"runs.parquet")``, pandas) ignore the hidden
    temporaries. ``resume=True`` redoes only the runs that no part holds and refuses a
    changed definition or a part whose rows disagree with it.

Columns of ``runs.parquet`` (a contract, see :func:`columns`)::

    run, <each swept parameter by name>, status, message,
    rms_error_last_10s, max_error_last_10s, max_abs_u, [time_saturated,]
    integral_abs_error, peak_error, settling_time, control_energy, peak_e_hat.<i>...,
    theta_converge_time.<name>..., [the scenario's trajectory columns: chattering.<measure>
    for the sliding scenarios,] theta_hat.<name>..., theta_err.<name>..., steps

``rms_error_last_10s`` and ``max_error_last_10s`` are the RMS and the maximum of
``|y - y_r|`` over the last 10 s of the horizon (``window=W``: ``rms_error_last_<W>s``
over the last ``W`` s), ``max_abs_u`` the peak of ``|u|``,
``time_saturated`` the time with ``psi != psi^s`` (the summary of ``adaptctl run``),
then over the run the IAE, the peak error, the settling time to the band
``SETTLING_BAND``, ``int u^2 dt``, the observer's peaks and the time each estimate takes to
stay within ``THETA_TOL`` of its true value, all computed in the compiled loop on the save
grid (``record="none"``, the loop's ``summary_reductions``); ``theta_hat.<name>`` the
final estimate, ``theta_err.<name>`` the final estimate minus the run's true value;
``steps`` the integrator's steps. ``status`` is ``"ok"``, a stop status of the simulator
(``"nonfinite"``, ``"bound"``, ...) or ``"invalid"`` (a draw outside the parameter's
limits or, for Example 1, outside Omega: not simulated); ``message`` says why.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from adaptctl import _signals
from adaptctl.analysis.metrics import TrajectoryMetrics
from adaptctl.errors import AdaptctlError, ParameterError
from adaptctl.sim import simulate
from adaptctl.studies import sweep_backends as _backends
from adaptctl.studies.sweep_spec import (
    LAST,
    SETTLING_BAND,
    THETA_TOL,
    Distribution,
    SweepDefinition,
    _differences,
    check_size,
    parse_distribution,
    parse_grid,
    parse_random,
)
from adaptctl.studies.sweep_store import (
    PARTS as _PARTS,
    _next_part,
    _read_parts,
    _schema,
    _write_part,
    columns,
    read_runs,
    red_column,
)

__all__ = ["Distribution", "SweepDefinition", "SweepInterrupted", "SweepResult",
           "TrajectoryMetrics", "columns",
           "parse_distribution", "read_runs", "sweep"]

#: Status of a run whose values were refused before it ran.
INVALID = "invalid"
_NOT_WRITTEN = {"not run", "interrupted"}
_FEEDBACK = ("output", "state")

# ---------------------------------------------------------------------------------------
# what a run needs: the build groups and the parameter rows


@dataclass(frozen=True)
class _Swept:
    name: str
    loop_name: str | None  # set in the parameter array, or None: the design changes
    check: Callable  # value -> checked value (raises ParameterError)
    text: bool = False  # a string-valued scenario parameter (grid only)


def _classify(sc, names, base_loop) -> dict[str, _Swept]:
    from adaptctl.scenarios.base import LOOP_ALIASES, check_loop_value

    by_name = {p.name: p for p in sc.params}
    loop_names = dict(getattr(sc, "loop_names", {}) or {})
    pnames = set(base_loop.param_names)
    out = {}
    for name in names:
        if name in by_name:
            p = by_name[name]
            ln = loop_names.get(name)
            out[name] = _Swept(name, ln if ln in pnames else None, p.check,
                               p.choices is not None or getattr(p, "text", None) is not None)
            continue
        dotted = LOOP_ALIASES.get(name, name)
        if dotted in pnames:
            # the range its component declared (observer.eps >= 1e-12, noise.rate > 0)
            out[name] = _Swept(name, dotted,
                               lambda v, d=dotted: check_loop_value(d, v, base_loop))
            continue
        raise ParameterError(f"scenario {sc.name} has no parameter {name!r} to sweep",
                             hint="valid: " + ", ".join(sc.param_names)
                             + "; or a loop parameter (adaptctl params --loop "
                             f"{sc.name})")
    seen: dict[str, str] = {}
    for sw in out.values():
        if sw.loop_name is not None:
            if sw.loop_name in seen:
                raise ParameterError(f"{seen[sw.loop_name]} and {sw.name} are the same loop "
                                     f"parameter {sw.loop_name}", hint="sweep one of them")
            seen[sw.loop_name] = sw.name
    return out


def _grid_value(sw: _Swept, text):
    """A grid value, checked against its parameter's limits (bad input: refused at once)."""
    if isinstance(text, str) and not sw.text:
        try:
            text = float(text)
        except ValueError:
            raise ParameterError(f"--grid {sw.name}: {text!r} is not a number") from None
    try:
        v = sw.check(text)
    except AdaptctlError as exc:
        raise ParameterError(f"--grid {sw.name}: {exc.message}", hint=exc.hint) from None
    return v if sw.text else float(v)


@dataclass
class _Group:
    """Runs sharing one built set-up (the same design values)."""

    setup: object
    runs: list = field(default_factory=list)
    rows: list = field(default_factory=list)  # parameter arrays, one per run
    #: what its runs are given beside the base settings (its reductions: their windows
    #: follow its horizon and their labels its loop; sweep_backends.group_kw)
    kw: dict = field(default_factory=dict)
    #: estimate name -> index of its state in this group's loop (a swept N or
    #: approximator changes the layout: every group reads its own by name)
    est_cols: dict = field(default_factory=dict)


# ---------------------------------------------------------------------------------------
# the result


@dataclass(frozen=True)
class SweepResult:
    """The finished study.

    Attributes
    ----------
    table : pyarrow.Table
        Every row (earlier calls' included), sorted by ``run``.
    definition : SweepDefinition
    out : Path or None
    new_runs : int
        Runs computed by this call.
    wall_time : float
        Seconds this call spent simulating (the backend's time, start-up excluded).
    interrupted : bool
    backend : str
    """

    table: object
    definition: SweepDefinition
    out: Path | None
    new_runs: int
    wall_time: float
    interrupted: bool = False
    backend: str = "threads"

    @property
    def failures(self) -> int:
        """Rows whose status is not ``"ok"``."""
        return sum(1 for s in self.table.column("status").to_pylist() if s != "ok")

    def column(self, name: str) -> np.ndarray:
        return np.asarray(self.table.column(name).to_numpy(zero_copy_only=False))


# ---------------------------------------------------------------------------------------
# the study


def _progress_bar(total: int, initial: int, enabled):
    if not enabled:
        return None
    from adaptctl._progress import bar

    # a tqdm bar on a terminal; separate lines (a tenth of the runs, or 10 s) in a file
    return bar(total, desc="sweep", unit="run", initial=initial)


#: names of runs.parquet's own columns that a scenario parameter could also have
_OWN_COLUMNS = frozenset({"run", "status", "message", "steps"})


def sweep(scenario, *, grid: Mapping[str, Sequence] | Sequence[str] | None = None,
          random: Mapping[str, str | Distribution] | Sequence[str] | None = None,
          n: int | None = None, seed: int = 0, feedback: str = "output",
          overrides: Mapping[str, object] | None = None,
          out_dir: str | os.PathLike | None = None, resume: bool = False,
          workers: int | None = None, dask=None, backend: str = "threads",
          batch_size: int | None = None, flush_s: float = 5.0, progress=True,
          note: Callable[[str], None] | None = None, keep_runs: Sequence[int] = (),
          keep_worst: int = 0, by: str = "rms_error_last_10s",
          post: TrajectoryMetrics | None = None,
          cases: Sequence[Mapping[str, object]] | None = None,
          window: float | None = None) -> SweepResult:
    """Run a scenario over grids and random draws (see the module docstring).

    Parameters
    ----------
    scenario : Scenario or str
        A scenario or its name (``adaptctl list``, or a ``.toml`` file).
    grid : mapping name -> values, or sequence of ``"NAME=v1,v2"``
        Cartesian product, in order (the last varies fastest).
    random : mapping name -> ``"uniform(lo,hi)"`` / ``"normal(mu,sigma)"``, or sequence of
        ``"NAME=uniform(lo,hi)"``
    n : int, optional
        Draws per grid point (default 1; with distributions, they are what is drawn).
    seed : int
        Run ``r`` draws from ``numpy.random.default_rng([seed, r])``.
    feedback : {"output", "state"}
    overrides : mapping, optional
        Fixed parameters (``--set``); they may not name a swept parameter.
    out_dir : path, optional
        Where ``study.json`` and ``runs.parquet/`` go (created and locked). A study there
        with rows is refused unless ``resume`` (one without rows and with the same
        definition, e.g. after a failed start, simply starts); with ``resume`` a study with
        the same definition continues (missing runs only), one with another is refused.
    workers : int, optional
        Threads (``backend="threads"``, default the number of cores) or processes.
    dask : str or distributed.Client, optional
        Run on this Dask cluster (``tcp://host:port``) instead of locally.
    backend : {"threads", "processes"}
        The local engine: the batch runner's threads (default, measured faster here, see
        ``docs/sweeps.md``) or a process pool of pickled loops.
    batch_size : int, optional
        Rows per part file at most (default 250); a part is also written every
        ``flush_s`` seconds once it holds a row.
    progress : bool or tqdm-like
        A tqdm bar on stderr (runs done, failures, runs/s, time left).
    note : callable(str), optional
        Told about the plan (groups, resumed rows).
    keep_runs : sequence of int
        Runs whose trajectories are written to ``DIR/trajectories/run-NNNNNN.csv`` (the
        columns of ``trajectory.csv``) once the study is complete (needs ``out_dir``).
    keep_worst : int
        Also keep the trajectories of the ``keep_worst`` runs with the largest ``|by|``.
    by : str
        The metric column that ranks the worst runs.
    post : TrajectoryMetrics, optional
        Extra columns computed from each run's recorded trajectories (the epsilon study's
        comparison with state feedback, :mod:`adaptctl.studies.epsilon`); default the
        scenario's ``sweep_metrics`` (the sliding scenarios' chattering of ``u``).
    cases : sequence of mapping name -> value, optional
        Explicit points instead of ``grid``: run ``r`` is case ``r // n``, in the order
        given (the sliding study's rows). A case sets some parameters (scenario parameters,
        structural ones such as ``method`` or ``observer_mode`` included, or loop
        parameters); the others keep their resolved values, which are stored with the case
        (``"cases"`` in ``study.json``). Every case once.
    window : float, optional
        The error window [s] of ``rms_e`` and ``max_abs_e`` (default 10: the columns
        ``rms_error_last_10s`` and ``max_error_last_10s``; over a 2 s window they are
        ``rms_error_last_2s`` and ``max_error_last_2s``); ``0 < window <= T``.

    Returns
    -------
    SweepResult

    Raises
    ------
    ParameterError
        Bad input: unknown names, malformed distributions, grid values out of range, a
        directory holding another study.
    KeyboardInterrupt
        On Ctrl-C, after the finished runs are written.
    """
    from adaptctl import __version__
    from adaptctl.scenarios import get

    sc = get(scenario) if isinstance(scenario, str) else scenario
    if feedback not in _FEEDBACK:
        raise ParameterError(f"feedback {feedback!r} is not one of: output, state")
    if backend not in ("threads", "processes"):
        raise ParameterError(f"backend {backend!r} is not one of: threads, processes")
    grids = _as_pairs(grid, parse_grid, "--grid")
    randoms = [(k, parse_distribution(v)) for k, v in _as_pairs(random, parse_random,
                                                                 "--random")]
    case_list = _as_cases(cases)
    if case_list and grids:
        raise ParameterError("give grids or cases, not both",
                             hint="a case list names every point it runs")
    case_names = list(dict.fromkeys(k for c in case_list for k in c))
    names = [k for k, _ in grids] + case_names + [k for k, _ in randoms]
    if len(set(names)) != len(names):
        raise ParameterError("a parameter is swept twice: " + ", ".join(
            sorted({x for x in names if names.count(x) > 1})), hint="give each name once")
    taken = sorted(set(names) & _OWN_COLUMNS)
    if taken:  # runs.parquet has a column of that name already (a contract: it stays)
        raise ParameterError(f"--grid {taken[0]}: runs.parquet has its own column "
                             f"{taken[0]!r} (the integrator's steps), so it cannot be swept",
                             hint=f"run one study per {taken[0]} value (--set "
                             f"{taken[0]}=...)")
    n = 1 if n is None else n
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ParameterError(f"-n {n!r}: the number of draws must be a whole number >= 1")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"--seed {seed!r}: the seed must be a whole number >= 0")
    if workers is not None and (not isinstance(workers, (int, np.integer)) or workers < 1):
        raise ParameterError(f"--workers {workers!r}: need a whole number >= 1")
    overrides = dict(overrides or {})
    clash = sorted(set(overrides) & set(names))
    if clash:
        raise ParameterError(f"--set {clash[0]}=... conflicts with the swept values of "
                             f"{clash[0]}", hint="sweep it or set it, not both")
    base = sc.resolve(overrides)
    T = float(base["T"])
    if window is None:
        window = LAST
    else:
        window = float(window)
        if not (math.isfinite(window) and 0 < window <= T):
            raise ParameterError(f"the error window {window:g} s must lie in (0, T = {T:g}]",
                                 hint="e.g. window=10")
    from adaptctl.analysis.design_cache import reporting_to

    with reporting_to(None):
        base_setup, _ = sc.build(base, feedback)
    swept = _classify(sc, names, base_setup.loop)
    for k, _ in randoms:
        if swept[k].text:
            raise ParameterError(f"--random {k}: {k} takes a name, not a number",
                                 hint=f"use --grid {k}=...")
    gvals = [(k, tuple(_grid_value(swept[k], v) for v in vals)) for k, vals in grids]
    cvals = _case_values(case_list, case_names, swept, base, base_setup)
    gvals += [(k, tuple(c[i][1] for c in cvals)) for i, k in enumerate(case_names)]
    for k, vals in gvals:
        if swept[k].loop_name == "sampler.Ts" and any(v == 0 for v in vals):
            # Ts = 0 is the continuous-time loop, another loop than the sampled one
            swept[k] = _Swept(k, None, swept[k].check, swept[k].text)
    gvals = gvals[:len(grids)]  # the case values are points, not grids
    for k, vals in gvals:
        if len(set(vals)) != len(vals):
            raise ParameterError(f"--grid {k}: a value repeats", hint="give each value once")
    definition = SweepDefinition(
        scenario=sc.name, feedback=feedback, seed=int(seed), n=int(n), grids=tuple(gvals),
        randoms=tuple(randoms),
        parameters={k: v for k, v in base.items() if k not in names
                    and not (k == "Ts" and v == 0)},
        cases=tuple(cvals), window=window)
    spec = definition.to_json()
    if post is None and getattr(sc, "sweep_metrics", None) is not None:
        post = sc.sweep_metrics(base)  # the scenario's measures on recorded trajectories
    if post is not None:
        spec["post"] = json.loads(json.dumps(post.spec))
    if isinstance(scenario, str) and scenario.endswith(".toml"):
        import hashlib

        from adaptctl import io

        spec["scenario_file_sha256"] = hashlib.sha256(io.read_bytes(scenario)).hexdigest()
        # the path, not only the name the file gives itself: `adaptctl report` simulates
        # runs again from it (with the name alone it found no scenario: no trajectories)
        spec["scenario_file"] = os.path.abspath(scenario)
    theta = list(base_setup.theta_true)
    red_names = [r.name for r in _reductions(base_setup.loop, T, sc,
                                             base_setup.theta_true, names, window)]
    text_cols = {k for k in names if swept[k].text}
    cols = columns(theta, names, red_names, post.columns if post else (), window)
    from adaptctl._limits import forced

    # before anything is planned or written: the runs' count and memory, from the inputs
    check_size(definition.n_runs, len(cols), len(base_setup.loop.param_names),
               forced=forced())
    schema = _schema(cols, text_cols)
    keep_runs = sorted({int(r) for r in keep_runs})
    if keep_runs or keep_worst:
        if out_dir is None:
            raise ParameterError("keeping trajectories needs --out DIR")
        bad = [r for r in keep_runs if not 0 <= r < definition.n_runs]
        if bad:
            raise ParameterError(f"--keep-runs {bad[0]}: the study has runs 0 .. "
                                 f"{definition.n_runs - 1}")
        import pyarrow as pa

        if by not in cols or by in names or not pa.types.is_float64(schema.field(by).type):
            raise ParameterError(f"--by {by!r} is not a metric column",
                                 hint="one of: " + ", ".join(
                                     c for c in cols[len(names) + 3:] if c != "steps"))
        if isinstance(keep_worst, bool) or not isinstance(keep_worst, (int, np.integer)) \
                or keep_worst < 0:
            raise ParameterError(f"--keep-worst {keep_worst!r}: need a whole number >= 0")
    if out_dir is None:
        return _execute(sc, definition, base, base_setup, swept, theta, schema, [], None,
                        workers, dask, backend, batch_size, flush_s, progress, note, post)
    from adaptctl import io

    out = io.prepare_output_dir(out_dir)
    with io.DirectoryLock(out, "sweep"):
        meta = out / "study.json"
        hint = f"use --resume to continue it, another --out, or delete {out}"
        if os.path.lexists(meta):
            try:
                old = io.read_json(meta)
            except AdaptctlError as exc:
                raise ParameterError(exc.message, hint=f"restore or delete {meta}, or use "
                                     "another --out") from None
            diffs = _differences(old if isinstance(old, dict) else {}, spec)
            started = (out / _PARTS).exists() and any((out / _PARTS).glob("part-*.parquet"))
            if not resume and started and not diffs:
                raise ParameterError(f"{out} already holds a study", hint=hint)
            if diffs and not resume and not started:  # no rows yet: nothing to mix
                write_meta = True
            elif diffs:
                raise ParameterError(f"{out} holds a study with another definition ("
                                     + "; ".join(diffs) + "); refusing to mix them",
                                     hint=f"use another --out, or delete {out} to start over")
            else:
                write_meta = False
        else:
            write_meta = True
            if (out / _PARTS).exists() and any((out / _PARTS).glob("part-*.parquet")):
                raise ParameterError(f"{out / _PARTS} exists but {meta.name} is missing, so "
                                     "the definition of its rows is unknown",
                                     hint=f"use another --out, or delete {out}")
        if write_meta:
            io.atomic_write_text(meta, json.dumps({**spec, "format": 1,
                                                   "adaptctl": __version__}, indent=2) + "\n")
        parts = io.ensure_subdir(out, _PARTS)
        done = _read_parts(parts, schema, definition, text_cols)
        res = _execute(sc, definition, base, base_setup, swept, theta, schema, done, parts,
                       workers, dask, backend, batch_size, flush_s, progress, note, post)
        if keep_runs or keep_worst:
            chosen = set(keep_runs) | set(_worst(res.table, by, keep_worst))
            _keep_trajectories(sc, definition, base, base_setup, swept, sorted(chosen),
                               res.table, out / "trajectories", note)
        return res


def _worst(table, by: str, k: int) -> list[int]:
    """The ``k`` runs with the largest ``|by|`` (runs without the metric are not ranked)."""
    if k <= 0:
        return []
    v = np.abs(np.asarray(table.column(by).to_numpy(zero_copy_only=False), dtype=float))
    runs = np.asarray(table.column("run").to_numpy())
    ok = np.isfinite(v)
    order = np.lexsort((runs[ok], -v[ok]))  # largest first, ties by run
    return [int(r) for r in runs[ok][order][:k]]


def _keep_trajectories(sc, definition, base, base_setup, swept, runs, table, where, note):
    """Simulate ``runs`` again, recorded, and write each one's ``trajectory.csv``.

    A run is a pure function of the definition and its index, so the recorded run is the
    run of the table (its summary agrees with the row to rounding; a test checks it).
    """
    from adaptctl import io

    note = note or (lambda s: None)
    status = dict(zip(table.column("run").to_pylist(), table.column("status").to_pylist()))
    io.ensure_subdir(where.parent, where.name)
    groups: dict = {}
    written = []
    for r in runs:
        if r not in status:
            continue  # not computed (an interrupted study)
        plan = _plan(sc, definition, base, base_setup, swept, groups, r, definition.point(r))
        if isinstance(plan, str):
            note(f"run {r} was not simulated ({plan}): no trajectory")
            continue
        res = _simulate_recorded(*plan)
        io.write_trajectory(res, where / f"run-{r:06d}.csv")
        written.append(r)
    note(f"kept the trajectories of runs {', '.join(map(str, written)) or '(none)'} in "
         f"{where}")


def _estimate_labels(loop) -> dict:
    """Parameter name -> the label of its estimate (the loop's ``estimates`` view)."""
    eng = getattr(loop, "engine", loop)
    views = getattr(eng, "result_views", None)
    return dict(views["estimates"]) if views else {}


def _simulate_recorded(g, p):
    """The run of group ``g`` with parameter array ``p``, recorded (a study's run again)."""
    return simulate(g.setup.loop, g.setup.t_final, options=g.setup.options,
                    dt_save=g.setup.dt_save, params=p)


def rerun(out_dir, runs: Sequence[int]) -> dict:
    """Simulate runs of the study in ``out_dir`` again, recorded (for ``adaptctl report``).

    A run is a pure function of the definition in ``study.json`` and its index, so the
    result is the run of its row (the same rule as ``keep_runs``).

    Returns
    -------
    dict run -> SimulationResult or str
        The recorded run, or why it was not simulated (refused before running).

    Raises
    ------
    ParameterError
        ``study.json`` is unreadable, or its definition is not the one this adaptctl
        builds from it (a scenario file that changed, another version's parameters).
    """
    from adaptctl import io
    from adaptctl.analysis.design_cache import reporting_to

    out = Path(out_dir)
    try:
        spec = io.read_json(out / "study.json")
        grids = tuple((str(k), tuple(v)) for k, v in spec["grids"])
        randoms = tuple((str(k), parse_distribution(t)) for k, t in spec["random"])
        sc, feedback = _study_scenario(spec), spec["feedback"]
        params = dict(spec["parameters"])
        seed, n = int(spec["seed"]), int(spec["n"])
        cases = tuple(tuple((str(k), v) for k, v in c.items()) for c in spec.get("cases", ()))
        window = float(spec.get("metrics_window_s", LAST))
    except AdaptctlError:
        raise
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ParameterError(f"cannot read the study definition {out / 'study.json'}: "
                             f"{exc}") from None
    base = sc.resolve(params)
    with reporting_to(None):
        base_setup, _ = sc.build(base, feedback)
    names = ([k for k, _ in grids] + ([k for k, _ in cases[0]] if cases else [])
             + [k for k, _ in randoms])
    swept = _classify(sc, names, base_setup.loop)
    definition = SweepDefinition(scenario=sc.name, feedback=feedback, seed=seed, n=n,
                                 grids=grids, randoms=randoms, parameters=params,
                                 cases=cases, window=window)
    # the file's hash and a study's trajectory metrics (TrajectoryMetrics) are not part of
    # what a run is: its values, loop and integrator
    diffs = _differences({k: v for k, v in spec.items()
                          if k not in ("scenario_file_sha256", "scenario_file", "post")},
                         definition.to_json())
    if diffs:
        raise ParameterError(f"{out / 'study.json'} does not rebuild here ("
                             + "; ".join(diffs) + "): its runs cannot be simulated again")
    groups: dict = {}
    done = {}
    for r in runs:
        plan = _plan(sc, definition, base, base_setup, swept, groups, int(r),
                     definition.point(int(r)))
        done[int(r)] = plan if isinstance(plan, str) else _simulate_recorded(*plan)
    return done


def _study_scenario(spec: dict):
    """The scenario a stored study ran: by name, or from its scenario file (checked to be
    the file the study ran, by its hash)."""
    from adaptctl.scenarios import get

    path = spec.get("scenario_file")
    if not path:
        return get(spec["scenario"])
    import hashlib

    from adaptctl import io

    try:
        data = io.read_bytes(path)
    except FileNotFoundError:
        raise ParameterError(f"the study's scenario file {path} is gone",
                             hint="restore it to simulate the study's runs again") from None
    if hashlib.sha256(data).hexdigest() != spec.get("scenario_file_sha256"):
        raise ParameterError(f"the study's scenario file {path} changed since the study ran",
                             hint="restore the file the study ran with")
    return get(str(path))


def _as_cases(cases) -> list[dict]:
    """``cases`` as a list of dicts (name -> value); None: no cases."""
    if cases is None:
        return []
    if isinstance(cases, (str, Mapping)) or not isinstance(cases, Sequence):
        raise ParameterError(f"cases= takes a list of mappings name -> value, got "
                             f"{type(cases).__name__}", hint="e.g. cases=[{}, {'k_o': 100}]")
    if not cases:
        raise ParameterError("cases=[]: no cases", hint="give at least one, e.g. cases=[{}]")
    out = []
    for i, c in enumerate(cases):
        if not isinstance(c, Mapping):
            raise ParameterError(f"case {i}: a mapping name -> value, got {type(c).__name__}")
        out.append({str(k): v for k, v in c.items()})
    return out


def _case_values(case_list, case_names, swept, base, base_setup) -> list[tuple]:
    """Each case as ``((name, checked value), ...)`` over every case name, a name a case
    does not give at its resolved value (the scenario's, or the loop's own entry)."""
    if not case_list:
        return []
    loop_default = {}
    for k in case_names:
        if k not in base:  # a loop parameter: its value in the base loop's array
            p = (base_setup.params if base_setup.params is not None
                 else base_setup.loop.param_vector())
            loop_default[k] = float(p[list(base_setup.loop.param_names).index(
                swept[k].loop_name)])
    out, seen = [], {}
    for i, c in enumerate(case_list):
        vals = []
        for k in case_names:
            v = c[k] if k in c else base.get(k, loop_default.get(k))
            try:
                vals.append((k, _grid_value(swept[k], v)))
            except ParameterError as exc:
                raise ParameterError(f"case {i}: {exc.message.replace('--grid ', '')}",
                                     hint=exc.hint) from None
        key = tuple(vals)
        if key in seen:
            raise ParameterError(f"cases {seen[key]} and {i} are the same point",
                                 hint="give each case once")
        seen[key] = i
        out.append(key)
    return out


def _as_pairs(value, parse, option) -> list[tuple]:
    if value is None:
        return []
    if isinstance(value, str):
        value = [value]
    what = "grid" if option == "--grid" else "random"
    if isinstance(value, Mapping):
        out = []
        for k, v in value.items():
            if option == "--grid":
                if isinstance(v, str):
                    v = v.split(",")
                elif isinstance(v, (list, tuple, range, np.ndarray)):
                    v = list(v)
                else:
                    raise ParameterError(f"{what}={{{k!r}: ...}}: give a list of values, got "
                                         f"{type(v).__name__}", hint="e.g. grid={'gamma': [5, 10]}")
                if not v:
                    raise ParameterError(f"{what}={{{k!r}: ...}}: no values")
            out.append((str(k), v))
        return out
    if not isinstance(value, (list, tuple)):
        raise ParameterError(f"{what}= takes a mapping of names or a list of \"NAME=...\" "
                             f"texts, got {type(value).__name__}",
                             hint="e.g. grid={'gamma': [5, 10]} or grid=['gamma=5,10']")
    return [parse(v) for v in value]


def _reductions(loop, T, sc=None, theta_true=None, names=(), window=LAST):
    """The loop's summary reductions, then ``theta_converge_time.<k>`` for each estimate.

    ``theta_converge_time.<k>`` is the last save time with ``|theta_hat.k - theta_k| >
    THETA_TOL``. The true ``theta_k`` is the loop parameter it maps to (``plant.a``; read
    from each run's own parameter array, so a swept truth is compared per run) or, when it
    is not a loop parameter and not swept, the scenario's constant value; a truth swept as a
    design parameter gets no such column.
    """
    from adaptctl.sim.recording import Reduction, tracking_reductions

    fn = getattr(loop, "summary_reductions", None)
    if fn is not None:
        reds = tuple(fn(T, window, SETTLING_BAND))
    else:
        reds = tracking_reductions(loop, T, window, SETTLING_BAND)
    if sc is None:
        return reds
    loop_names = dict(getattr(sc, "loop_names", {}) or {})
    pnames, labels = set(loop.param_names), set(loop.labels)
    est_label = _estimate_labels(loop)
    extra = []
    for k, v in dict(theta_true or {}).items():
        est = est_label.get(k, f"theta_hat.{k}")
        if est not in labels:
            continue
        ln = loop_names.get(k)
        if ln in pnames:
            extra.append(Reduction(f"theta_converge_time.{k}", "last_outside", est, ln,
                                   tol=THETA_TOL))
        elif k not in names:
            extra.append(Reduction(f"theta_converge_time.{k}", "last_outside", est,
                                   tol=THETA_TOL, offset=float(v)))
    return reds + tuple(extra)


def _plan(sc, definition, base, base_setup, swept, groups: dict, r: int, point: dict):
    """Run ``r``'s build group and parameter array, or why it is invalid (a str).

    ``groups`` caches one :class:`_Group` (or the reason its design failed) per distinct
    value of the design parameters, so each design is built once.
    """
    from adaptctl.analysis.design_cache import reporting_to

    names = definition.names
    design_names = [k for k in names if swept[k].loop_name is None]
    try:
        vals = {k: swept[k].check(v) for k, v in point.items()}
    except AdaptctlError as exc:
        return exc.message
    key = tuple(vals[k] for k in design_names)
    if key not in groups:
        try:
            with reporting_to(None):
                groups[key] = _Group(setup=base_setup if not design_names else sc.build(
                    {**base, **{k: vals[k] for k in design_names}}, definition.feedback)[0])
        except AdaptctlError as exc:
            groups[key] = exc.message  # the reason, for every run of this design
    g = groups[key]
    if isinstance(g, str):
        return g
    if getattr(sc, "point_check", None) is not None:
        try:
            sc.point_check({**base, **{k: v for k, v in vals.items() if k in sc.param_names}})
        except AdaptctlError as exc:
            return exc.message
    over = {swept[k].loop_name: vals[k] for k in names if swept[k].loop_name is not None}
    if not over:
        return g, (g.setup.params if g.setup.params is not None
                   else g.setup.loop.param_vector())
    from adaptctl.scenarios.base import check_loop_params

    try:  # the whole array: a swept bound against the other one (an empty Omega)
        p = g.setup.loop.params(g.setup.params, **over)
        check_loop_params(g.setup.loop, p, over)
    except AdaptctlError as exc:
        return exc.message
    return g, p


def _execute(sc, definition, base, base_setup, swept, theta, schema, done_tables, parts,
             workers, dask, backend, batch_size, flush_s, progress, note, post=None):
    import pyarrow as pa

    note = note or (lambda s: None)
    names = definition.names
    done = set()
    for t in done_tables:
        done.update(t.column("run").to_pylist())
    todo = [r for r in range(definition.n_runs) if r not in done]
    if done:
        note(f"resuming: {len(done)} of {definition.n_runs} runs already in {parts}")
    design_names = [k for k in names if swept[k].loop_name is None]
    groups: dict[tuple, object] = {}
    invalid: list[dict] = []
    blank = {c: None for c in schema.names}

    def invalid_row(r, point, why):
        return {**blank, "run": r, **point, "status": INVALID, "message": why, "steps": 0,
                **{c: math.nan for c in schema.names if schema.field(c).type == pa.float64()
                   and c not in point}}

    points: dict[int, dict] = {}  # drawn once per run (a generator costs ~50 us to seed)
    for r in todo:
        point = points[r] = definition.point(r)
        plan = _plan(sc, definition, base, base_setup, swept, groups, r, point)
        if isinstance(plan, str):
            invalid.append(invalid_row(r, point, plan))
            continue
        g, p = plan
        g.runs.append(r)
        g.rows.append(p)
    run_groups = [g for g in groups.values() if isinstance(g, _Group) and g.runs]
    if design_names:
        note(f"{len(groups)} designs (the swept {', '.join(design_names)} change the design: "
             "one build each)")
    # the truths per run, for theta_err: the swept value where theta is swept
    loop_of = {swept[k].loop_name: k for k in names if swept[k].loop_name is not None}
    truth_name = {}
    for k in theta:
        ln = dict(sc.loop_names or {}).get(k)
        truth_name[k] = k if k in names else loop_of.get(ln)
    # each group runs its own set-up: its horizon, save interval and integrator settings
    # (sweep_backends.group_kw: a swept T, dt_save, rtol or method builds one group per
    # value), its reductions, and its estimates read by name from its own loop's layout
    group_of: dict[int, _Group] = {}
    for g in run_groups:
        g.kw = {"reductions": _reductions(g.setup.loop, g.setup.t_final, sc,
                                          g.setup.theta_true, names, definition.window)}
        state_names = list(g.setup.loop.state_names)
        est_label = _estimate_labels(g.setup.loop)  # the law's role, whatever the names
        g.est_cols = {k: state_names.index(est_label[k]) for k in theta
                      if est_label.get(k) in state_names}
        group_of.update((r, g) for r in g.runs)
    kw = {}
    if post is not None:
        kw["record"] = tuple(post.record)

    total_new = len(todo)
    own_bar = progress is None or isinstance(progress, bool)
    bar = _progress_bar(definition.n_runs, len(done), progress) if own_bar else progress
    if bar is not None:
        bar.set_postfix(failures=0, refresh=False)
    failures = [sum(1 for t in done_tables for s in t.column("status").to_pylist()
                    if s != "ok")]
    buffer: list[dict] = []
    new_tables: list = []
    part_index = [_next_part(parts) if parts is not None else 0]
    last_flush = [time.monotonic()]
    batch = int(batch_size or 250)

    def flush(final=False) -> bool:
        # one batch written and recorded as a whole: a Ctrl-C landing in here is held back
        # to the end (landing between the part's write and the buffer's clearing, it had the
        # final flush write the same runs into a second part: every run of the batch twice).
        # True when a Ctrl-C was held back; raised as KeyboardInterrupt unless ``final``
        if not buffer:
            return False
        with _signals.holding() as held:
            buffer.sort(key=lambda row: row["run"])
            if parts is not None:
                _write_part(parts, part_index[0], buffer, schema)
                part_index[0] += 1
            new_tables.append(pa.Table.from_pylist(list(buffer), schema=schema))
            buffer.clear()
            last_flush[0] = time.monotonic()
        if held and not final:
            raise KeyboardInterrupt
        return bool(held)

    def add(row):
        buffer.append(row)
        if row["status"] != "ok":
            failures[0] += 1
            if bar is not None:
                bar.set_postfix(failures=failures[0], refresh=False)
        if len(buffer) >= batch or time.monotonic() - last_flush[0] >= flush_s:
            flush()

    def tick():
        if bar is not None:
            bar.update(1)

    red_columns = [c for c in schema.names if schema.field(c).type == pa.float64()
                   and c not in names and not c.startswith(("theta_hat.", "theta_err."))
                   and (post is None or c not in post.columns)]
    for row in invalid:
        add(row)
        tick()
    w0 = time.perf_counter()
    interrupted = False
    ncores = workers or os.cpu_count() or 1
    if dask is not None:
        chunk = max(1, min(50, -(-total_new // 16) or 1))
        stream = _backends.dask(run_groups, kw, dask, chunk)
        backend_used = "dask"
    elif backend == "processes":
        chunk = max(1, min(50, -(-total_new // (4 * ncores)) or 1))
        stream = _backends.processes(run_groups, kw, ncores, chunk)
        backend_used = "processes"
    else:
        stream = _backends.threads(run_groups, kw, ncores, max(batch, 8 * ncores), tick)
        backend_used = "threads"
    try:
        for runs, res in stream:
            for i, r in enumerate(runs):
                st = res["status"][i]
                if st in _NOT_WRITTEN:
                    continue
                point = points[r]
                g = group_of[r]
                row = {"run": r, **point, "status": st,
                       "message": res["messages"][i], "steps": int(res["steps"][i])}
                for c in red_columns:  # a group whose loop lacks one: NaN, not a stale value
                    row[c] = math.nan
                for rn, v in res["reductions"].items():
                    row[red_column(rn, definition.window)] = float(v[i])
                fin = res["final"][i]
                for k in theta:
                    est = float(fin[g.est_cols[k]]) if k in g.est_cols else math.nan
                    tn = truth_name[k]
                    true = (float(point[tn]) if tn is not None else
                            float(g.setup.theta_true.get(k, base_setup.theta_true[k])))
                    row[f"theta_hat.{k}"] = est
                    row[f"theta_err.{k}"] = est - true
                if post is not None:
                    traj = {lab: res["trajectories"][lab][i] for lab in post.record}
                    row.update(post.compute(point, res["t"], traj,
                                            {**row, "wall_s": float(res["wall"][i])}))
                add(row)
                if backend_used != "threads":
                    tick()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if flush(final=True):
            interrupted = True
        if bar is not None and own_bar:
            bar.close()
    wall = time.perf_counter() - w0
    tables = list(done_tables) + new_tables
    table = (pa.concat_tables(tables) if tables else schema.empty_table())
    table = table.sort_by("run")
    result = SweepResult(table=table, definition=definition,
                         out=parts.parent if parts is not None else None,
                         new_runs=sum(t.num_rows for t in new_tables), wall_time=wall,
                         interrupted=interrupted, backend=backend_used)
    if interrupted:
        raise SweepInterrupted(result)
    return result


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`sweep`; ``.result`` holds what was computed (and written)."""

    def __init__(self, result: SweepResult):
        super().__init__("sweep interrupted")
        self.result = result
