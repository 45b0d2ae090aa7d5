"""Many runs of one compiled loop: parameter vectors and initial states in, reductions out.

A Monte-Carlo study changes only the parameter array (``loop.params(...)``) and the initial
state, so every run shares one compiled module. :func:`simulate_batch` runs them on all
cores with a thread pool: the driver is compiled with ``nogil=True``, so the threads run
the compiled loops in parallel, and each run keeps no trajectory (``record="none"``), only
its final state and the reductions asked for, so memory does not grow with the horizon or
the number of runs. A run that diverges is recorded with its status and message and does
not stop the others; Ctrl-C stops the batch and returns what finished (the rest has status
``"not run"``).

Why threads rather than processes here: the runs share the loaded module and the arrays,
and start in microseconds; a process pool would pickle the loop and load the module once
per worker (the loops pickle, see :mod:`adaptctl.sim.kernels`, for when that is needed).

The fast path (every run summary-only, ``record`` empty): each thread takes blocks of runs
and integrates a whole block in one compiled call (``_batch`` of the driver,
``sim/_driver.py``), so no run pays the Python round trip of
:func:`~adaptctl.sim.simulate.simulate` (its checks, its allocations and the dispatch of a
call with 40 arguments: about 0.8 ms a run, measured on one thread). Blocks grow to about
:data:`BLOCK_SECONDS` of work, and Ctrl-C is honoured between blocks. A run that needs more
than :data:`FAST_CALL_STEPS` step attempts in one call is run again on the checked path,
which watches for a collapsing step. Every run equals the same run through ``simulate``
bit for bit (tested).
"""

from __future__ import annotations

import math
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from adaptctl.errors import ParameterError
from adaptctl.sim.recording import Reduction, compile_reductions
from adaptctl.sim import _driver as D
from adaptctl.sim.options import SolverOptions
from adaptctl.sim.simulate import (
    DEFAULT_CHUNK,
    MEMORY_BUDGET,
    STALL_STEPS,
    STATS_SIZE,
    _engine,
    default_step,
    make_grid,
    method_data,
    run_compiled,
    state_bounds,
    stop_message,
    warm_up,
)
from adaptctl.sim.tableaus import METHODS


#: Step attempts a run may take in one compiled call of the fast path; a run that needs
#: more (a collapsing step, a very long horizon) is run again on the checked path of
#: simulate(), with its stall detection. The stall test's own window, so a run the fast
#: path gives up on is one that simulate() would watch.
FAST_CALL_STEPS = STALL_STEPS
#: Save points per driver call, simulate()'s default ``chunk``: the runs are then bit for
#: bit those of simulate().
CHUNK = DEFAULT_CHUNK
#: Target seconds of one compiled call over a block of runs (Ctrl-C is honoured between
#: blocks), and the most runs in a block.
BLOCK_SECONDS = 0.05
MAX_BLOCK = 64


@dataclass(frozen=True)
class BatchResult:
    """The outcome of :func:`simulate_batch`, one entry per run.

    Attributes
    ----------
    status : ndarray of str, shape (R,)
        ``"ok"``, a stop status of :class:`SimulationResult`, or ``"not run"``.
    messages : tuple of str, shape (R,)
    reductions : dict name -> ndarray, shape (R,)
    final_states : ndarray, shape (R, nx)
        NaN rows for runs that did not run.
    state_names : tuple of str
    wall_time : float
        Seconds for the whole batch.
    interrupted : bool
    trajectories : dict label -> ndarray, shape (R, N)
        The labels asked for with ``record``, on the save grid ``t`` (NaN where a run
        stopped early or did not run); empty without ``record``.
    t : ndarray, shape (N,)
        The save grid of ``trajectories`` (empty without ``record``).
    """

    status: np.ndarray
    messages: tuple[str, ...]
    reductions: dict
    final_states: np.ndarray
    state_names: tuple[str, ...]
    wall_time: float
    interrupted: bool = False
    stats: dict = field(default_factory=dict)
    trajectories: dict = field(default_factory=dict)
    t: np.ndarray = field(default_factory=lambda: np.empty(0))

    @property
    def ok(self) -> np.ndarray:
        return self.status == "ok"


def simulate_batch(loop, t_final: float, *, options: SolverOptions | None = None, params=None,
                   x0=None, dt_save: float = 1e-2, method: str | None = None,
                   h: float | None = None, rtol: float | None = None,
                   atol: float | None = None, reductions: tuple[Reduction, ...] = (),
                   bounds: float = 1e8, max_steps: int | None = None,
                   workers: int | None = None, progress=None, record: tuple[str, ...] = (),
                   locate_switches: bool | None = None) -> BatchResult:
    """Run ``loop`` once per row of ``params`` (and ``x0``), in parallel.

    Parameters
    ----------
    loop : ClosedLoop or an assembly with an ``engine``
    t_final : float
    params : ndarray, shape (R, np), optional
        One parameter array per run (rows of ``loop.params(...)``); default one run with
        the loop's defaults, or as many runs as ``x0`` has rows.
    x0 : ndarray, shape (R, nx) or (nx,), optional
        Initial states (default the loop's).
    dt_save : float
        The grid the reductions are evaluated on.
    options, method, h, rtol, atol, bounds, max_steps, locate_switches
        As in :func:`adaptctl.sim.simulate` (the same defaults,
        :class:`adaptctl.sim.SolverOptions`); the default RK4 step follows each run's
        parameters.
    reductions : sequence of Reduction
    workers : int, optional
        Threads (default: the number of cores).
    progress : callable(done, total), optional
        Called as runs finish.
    record : sequence of str, optional
        Labels (signals or states) whose trajectories on the save grid are kept for every
        run (``BatchResult.trajectories``); memory ``8 R N len(record)`` bytes. By default
        nothing is kept but the final state and the reductions.

    Returns
    -------
    BatchResult
    """
    # checked here for both paths (the slow one would refuse it inside every worker)
    opts = SolverOptions.of(options, method=method, h=h, rtol=rtol, atol=atol,
                            max_steps=max_steps, locate_switches=locate_switches)
    eng = _engine(loop)
    P = np.atleast_2d(eng.param_vector() if params is None else np.asarray(params, float))
    if P.ndim != 2 or P.shape[1] != len(eng.param_names):
        raise ParameterError(f"params must have shape (R, {len(eng.param_names)}), got "
                             f"{np.shape(params)}", hint="stack rows of loop.params(...)")
    if x0 is None:
        X0 = np.broadcast_to(eng.initial_state(), (P.shape[0], eng.nx))
    else:
        X0 = np.asarray(x0, dtype=float)
        if X0.ndim == 1:
            X0 = np.broadcast_to(X0, (P.shape[0], eng.nx)) if X0.shape == (eng.nx,) else X0
        if X0.ndim == 2 and P.shape[0] == 1 and X0.shape[0] > 1:
            P = np.broadcast_to(P, (X0.shape[0], P.shape[1]))
        if X0.shape != (P.shape[0], eng.nx):
            raise ParameterError(f"x0 must have shape ({P.shape[0]}, {eng.nx}) or ({eng.nx},), "
                                 f"got {np.shape(x0)}")
    for i in range(P.shape[0]):
        eng.check_params(P[i])
    if eng.sampled:  # every row's period, before any run (a worker must not raise)
        col = P[:, eng.param_index(eng.period)]
        bad = np.flatnonzero(~(np.isfinite(col) & (col > 0)))
        if bad.size:
            raise ParameterError(f"params row {bad[0]}: sampling period {eng.period} = "
                                 f"{col[bad[0]]:g}, needs a finite number > 0")
    if not np.all(np.isfinite(X0)):
        raise ParameterError("x0 must be finite")
    R = P.shape[0]
    record = tuple(record or ())
    for lab in record:
        if not isinstance(lab, str):
            raise ParameterError(f"record entries are labels (str), got {lab!r}")
        eng.column(lab)  # an unknown label is refused before any run
    if record:
        n_save = make_grid(t_final, dt_save, count_only=True) + 1
        need = 8.0 * R * n_save * len(record)
        if need > MEMORY_BUDGET:
            raise ParameterError(
                f"the recorded trajectories would need {need / 1024**3:.3g} GiB ({R} runs x "
                f"{n_save} save points x {len(record)} labels), over the budget of "
                f"{MEMORY_BUDGET / 1024**3:.3g} GiB",
                hint="run fewer runs per batch, record fewer labels or use a larger dt_save")
        grid = make_grid(t_final, dt_save)
        traj = {lab: np.full((R, grid.size), np.nan) for lab in record}
    else:
        grid, traj = np.empty(0), {}
    bnd = state_bounds(eng, bounds)
    mod = eng.compile()
    warm_up()  # the driver loaded before the threads start
    nworkers = max(1, min(R, workers or os.cpu_count() or 1))
    stop = threading.Event()
    status = np.array(["not run"] * R, dtype=object)
    messages = ["not run"] * R
    finals = np.full((R, eng.nx), np.nan)
    reds = {r.name: np.full(R, np.nan) for r in reductions}
    steps = np.zeros(R, dtype=np.int64)
    walls = np.zeros(R)
    done = [0]
    lock = threading.Lock()

    def halt(t, tf):
        if stop.is_set():
            raise KeyboardInterrupt

    def one(i):
        if stop.is_set():
            return
        p = np.ascontiguousarray(P[i])
        res = run_compiled(mod, X0[i], p, t_final, options=opts, dt_save=dt_save, bounds=bnd,
                           loop=eng, chunk=CHUNK, record=list(record) if record else "none",
                           reductions=reductions, progress=halt)
        status[i] = res.status
        messages[i] = res.message
        finals[i] = res.final_state
        steps[i] = res.stats["steps"]
        walls[i] = res.wall_time
        for k, v in res.reductions.items():
            reds[k][i] = v
        if record:
            n = min(res.t.size, grid.size)
            n -= n > 0 and res.t[n - 1] != grid[n - 1]  # a last state between save times
            for lab in record:
                traj[lab][i, :n] = res.signal(lab)[:n]
        with lock:
            done[0] += 1
            if progress is not None:
                progress(done[0], R)

    fast = not record
    if fast:  # the compiled loop over runs; every argument checked as run_compiled does
        method_ = method_data(METHODS[opts.method], switches=opts.locate_switches)
        rt, at, max_steps = opts.rtol, opts.atol, opts.max_steps
        H0 = np.array([default_step(eng, P[i]) if opts.h is None else opts.h
                       for i in range(R)])
        rk_, ra_, rb_, rt0_, rt1_, rc_ = compile_reductions(eng, reductions)
        tg = make_grid(t_final, dt_save)
        Pc, X0c = np.ascontiguousarray(P, dtype=float), np.ascontiguousarray(X0, dtype=float)
        ACC, CNT = np.zeros((R, rk_.size)), np.zeros((R, rk_.size))
        STATS, FIN = np.zeros((R, STATS_SIZE)), np.full((R, eng.nx), np.nan)
        names = tuple(eng.state_names)
        cursor = [0]

        tol = D.Tolerances(rt, at, math.inf, int(max_steps))
        red = D.Reductions(rk_, ra_, rb_, rt0_, rt1_, rc_, np.zeros(rk_.size),
                           np.zeros(rk_.size))

        def call(idx):
            D._batch(idx, Pc, X0c, H0, tg, bnd, method_, mod.glue, tol, red, ACC, CNT, FIN,
                     STATS, FAST_CALL_STEPS, CHUNK)

        call(np.zeros(0, dtype=np.int64))  # compiled (or loaded) before the threads start

        def finish(i, wall):
            code = int(STATS[i, D.STATUS])
            if code == D.PAUSED:  # more attempts than the fast path allows: the checked path
                one(i)
                return
            if code == D.DONE:
                status[i], messages[i] = "ok", f"completed t = {tg[-1]:g} s"
            else:
                status[i], messages[i] = stop_message(
                    code, STATS[i], names, bnd, max_steps, float(STATS[i, D.T_NOW]), mod, FIN[i],
                    Pc[i], rt, at)
            finals[i] = FIN[i]
            steps[i] = int(STATS[i, D.STEPS])
            walls[i] = wall
            for j, r in enumerate(reductions):
                reds[r.name][i] = r.value(ACC[i, j], CNT[i, j])
            with lock:
                done[0] += 1
                if progress is not None:
                    progress(done[0], R)

        def worker():
            size = 1  # runs per compiled call, grown to about BLOCK_SECONDS a call
            while not stop.is_set():
                with lock:
                    a = cursor[0]
                    cursor[0] = min(R, a + size)
                if a >= R:
                    return
                idx = np.arange(a, min(R, a + size), dtype=np.int64)
                w = time.perf_counter()
                call(idx)
                per = (time.perf_counter() - w) / idx.size
                for i in idx:
                    finish(int(i), per)
                size = int(min(MAX_BLOCK, max(1, BLOCK_SECONDS / per))) if per > 0 else MAX_BLOCK

    w0 = time.perf_counter()
    interrupted = False
    pool = ThreadPoolExecutor(max_workers=nworkers)
    try:
        if fast:
            futures = [pool.submit(worker) for _ in range(nworkers)]
        else:
            futures = [pool.submit(one, i) for i in range(R)]
        for f in futures:
            f.result()
    except KeyboardInterrupt:
        interrupted = True
        stop.set()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return BatchResult(status=status.astype(str), messages=tuple(messages), reductions=reds,
                       final_states=finals, state_names=eng.state_names,
                       wall_time=time.perf_counter() - w0, interrupted=interrupted,
                       stats={"steps": steps, "wall": walls, "workers": nworkers,
                              "method": opts.method},
                       trajectories=traj, t=grid)
