"""Run a compiled closed loop on a save grid.

The compiled driver integrates one chunk of the grid per call; this Python loop only
hands it chunks, so that progress can be shown and an interrupt (Ctrl-C) between chunks
returns everything computed so far instead of losing it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from adaptctl.errors import ParameterError
from adaptctl.sim.closed_loop import ClosedLoop
from adaptctl.sim.result import SimulationResult
from adaptctl.sim.tableaus import METHODS

_STATUS = {0: "ok", 1: "nonfinite", 2: "bound", 3: "step_underflow", 4: "max_steps"}

#: RK4 step as a fraction of the fastest observer time constant, ``h = STEP_FACTOR / |lambda|_max``.
#: RK4 is stable up to |h lambda| ~ 2.8 on the real axis; 0.1 keeps the fast observer
#: transient accurate to ~1e-6 relative (checked in tests/unit/test_integrators.py).
STEP_FACTOR = 0.1


def default_step(loop: ClosedLoop) -> float:
    """Fixed RK4 step from the fastest observer pole: ``STEP_FACTOR * eps / max|roots(alpha)|``."""
    return STEP_FACTOR / loop.observer.fastest_pole


def make_grid(t_final: float, dt_save: float, t0: float = 0.0) -> np.ndarray:
    if not (np.isfinite(t_final) and t_final > t0):
        raise ParameterError(f"horizon must be a finite number > {t0:g}, got {t_final}",
                             hint="e.g. --set T=50")
    if not (np.isfinite(dt_save) and dt_save > 0):
        raise ParameterError(f"save interval dt_save must be > 0, got {dt_save}")
    n = int(math.floor((t_final - t0) / dt_save + 1e-9))
    grid = t0 + dt_save * np.arange(n + 1)
    if t_final - grid[-1] > 1e-12 * max(1.0, t_final):
        grid = np.append(grid, t_final)
    return grid


def simulate(
    loop: ClosedLoop,
    t_final: float | None = None,
    *,
    dt_save: float = 1e-3,
    t_eval: np.ndarray | None = None,
    method: str = "rk4",
    h: float | None = None,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    params: np.ndarray | None = None,
    x0: np.ndarray | None = None,
    bounds: float | np.ndarray = 1e8,
    max_steps: int = 10**9,
    chunk: int = 20000,
    progress: Callable[[float, float], None] | None = None,
) -> SimulationResult:
    """Simulate ``loop`` and return the trajectory on a save grid.

    Parameters
    ----------
    loop : ClosedLoop
    t_final : float
        Horizon (> 0). Ignored if ``t_eval`` is given.
    dt_save : float
        Save interval of the uniform grid ``0, dt_save, ..., t_final``.
    t_eval : ndarray, shape (N,), optional
        Strictly increasing save times (overrides ``t_final``/``dt_save``).
    method : {"rk4", "dopri5"}
        Fixed-step classical RK4 (default; step from the fastest observer pole; it steps
        exactly onto every save time) or the adaptive Dormand-Prince 5(4) pair, which
        steps freely and fills the save times from its 4th-order dense output.
    h : float, optional
        RK4 step, or the initial step of dopri5 (default :func:`default_step`).
    rtol, atol : float
        Tolerances of dopri5.
    params, x0 : ndarray, optional
        Override the loop's parameter array / initial state (same layout); used by sweeps.
    bounds : float or ndarray, shape (nx,)
        The run stops when ``|x_i| > bounds_i`` (or a state is not finite).
    chunk : int
        Save points integrated per compiled call.
    progress : callable(t, t_final), optional
        Called after each chunk.

    Returns
    -------
    SimulationResult
        Its ``status`` is ``"ok"`` or says why the run stopped; the trajectory up to the
        stop is kept.
    """
    h0 = default_step(loop) if h is None else h
    p = loop.param_vector() if params is None else params
    x = loop.initial_state() if x0 is None else x0
    return run_compiled(loop.compile(), x, p, t_final, dt_save=dt_save, t_eval=t_eval,
                        method=method, h=h0, rtol=rtol, atol=atol, bounds=bounds,
                        max_steps=max_steps, chunk=chunk, progress=progress,
                        state_names=loop.state_names, signal_names=loop.signal_names,
                        theta_names=loop.controller.model.theta_names)


def run_compiled(mod, x0, params, t_final=None, *, dt_save=1e-3, t_eval=None, method="rk4",
                 h=1e-3, rtol=1e-6, atol=1e-9, bounds=1e8, max_steps=10**9, chunk=20000,
                 progress=None, state_names=(), signal_names=(), theta_names=()):
    """Integrate a generated module (``_eval`` + driver) on a save grid; see :func:`simulate`."""
    if method not in METHODS:
        raise ParameterError(f"unknown method {method!r}", hint="choose one of: " +
                             ", ".join(METHODS))
    tab = METHODS[method]
    if t_eval is None:
        if t_final is None:
            raise ParameterError("give t_final or t_eval")
        grid = make_grid(float(t_final), float(dt_save))
    else:
        grid = np.asarray(t_eval, dtype=float)
        if grid.ndim != 1 or grid.size < 2 or np.any(np.diff(grid) <= 0) or not np.all(np.isfinite(grid)):
            raise ParameterError("t_eval must be a finite, strictly increasing array of >= 2 times")
    h0 = float(h)
    if not (np.isfinite(h0) and h0 > 0):
        raise ParameterError(f"step h must be > 0, got {h}")
    p = np.ascontiguousarray(params, dtype=float)
    x = np.array(x0, dtype=float).copy()
    nx = x.size
    bnd = np.broadcast_to(np.asarray(bounds, dtype=float), (nx,)).copy()
    nsig = int(mod.NSIG)
    N = grid.size
    X = np.full((N, nx), np.nan)
    S = np.full((N, nsig), np.nan)
    X[0] = x
    mod._eval_at(grid[0], x, p, S[0])
    stats = np.zeros(9)
    E = tab.e if tab.e is not None else np.zeros(tab.stages)
    D = tab.d if tab.d is not None else np.zeros(tab.stages)
    # compile (or load from the disk cache) before the clock starts: a zero-length segment
    mod._segment(x.copy(), grid, 0, 0, p, tab.A, tab.b, tab.c, E, D, tab.adaptive, h0,
                 rtol, atol, bnd, X, S, np.zeros(9), max_steps)
    k = 0
    status = 0
    interrupted = False
    wall = 0.0
    hcur = h0
    try:
        while k < N - 1:
            k1 = min(N - 1, k + chunk)
            w0 = time.perf_counter()
            status = mod._segment(x, grid, k, k1, p, tab.A, tab.b, tab.c, E, D, tab.adaptive,
                                  hcur, rtol, atol, bnd, X, S, stats, max_steps)
            wall += time.perf_counter() - w0
            k = int(stats[6])
            if tab.adaptive:
                hcur = stats[3]
            if progress is not None:
                progress(float(grid[k]), float(grid[-1]))
            if status != 0:
                break
    except KeyboardInterrupt:
        interrupted = True
    names = tuple(state_names) or tuple(f"x{i}" for i in range(nx))
    t_keep = grid[: k + 1].copy()
    Xk, Sk = X[: k + 1], S[: k + 1]
    if status != 0:
        t_good = float(stats[8])
        if t_good > t_keep[-1]:
            # keep the last good state reached between two save times
            sig = np.empty(nsig)
            mod._eval_at(t_good, x, p, sig)
            t_keep = np.append(t_keep, t_good)
            Xk = np.vstack([Xk, x])
            Sk = np.vstack([Sk, sig])
        i_fail = int(stats[5])
        what = names[i_fail] if 0 <= i_fail < nx else "?"
        if status == 1:
            msg = (f"state {what} became non-finite at t = {stats[4]:.6g}; the trajectory up to "
                   f"t = {t_good:.6g} is kept")
        elif status == 2:
            msg = (f"state {what} left its bound |{what}| <= {bnd[i_fail]:g} at t = {stats[4]:.6g}; "
                   f"the trajectory up to t = {t_good:.6g} is kept")
        elif status == 3:
            msg = f"step size underflow at t = {stats[4]:.6g} (the problem may be too stiff)"
        else:
            msg = f"step budget of {max_steps} steps exhausted at t = {stats[4]:.6g}"
        st = _STATUS[status]
    elif interrupted:
        st, msg = "interrupted", f"interrupted at t = {t_keep[-1]:.6g}; trajectory so far is kept"
    else:
        st, msg = "ok", f"completed t = {grid[-1]:g} s"
    return SimulationResult(
        t=t_keep, states=Xk, signals=Sk, state_names=names,
        signal_names=tuple(signal_names) or tuple(f"s{i}" for i in range(nsig)),
        status=st, message=msg, wall_time=wall,
        stats={"steps": int(stats[0]), "rhs_evaluations": int(stats[1]),
               "rejected_steps": int(stats[2]), "method": method,
               "h": h0 if not tab.adaptive else float(stats[3])},
        theta_names=tuple(theta_names),
    )
