"""Run a compiled closed loop on a save grid.

The compiled driver integrates towards the end of a chunk of the grid and returns after a
bounded number of steps; this Python loop hands it chunks, so that progress is shown, a
wall-time budget is honoured and an interrupt (Ctrl-C) returns everything computed so far
within a fraction of a second, however long a chunk or however small the step.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from adaptctl.errors import ParameterError
from adaptctl.sim import _driver as D
from adaptctl.sim._driver import STATS_SIZE
from adaptctl.sim.options import DEFAULT_METHOD as _DEFAULT_METHOD
from adaptctl.sim.options import SolverOptions
from adaptctl.sim.options import _number as _positive
from adaptctl.sim.recording import Reduction, compile_reductions, resolve_record
from adaptctl.sim.result import SimulationResult
from adaptctl.sim.tableaus import METHODS, pi_exponents
from adaptctl import _signals
from adaptctl.sim.ticker import ticking

_STATUS = {D.DONE: "ok", D.NONFINITE: "nonfinite", D.BOUND: "bound",
           D.UNDERFLOW: "step_underflow", D.BUDGET: "max_steps", D.BAD_PERIOD: "bad_period"}

#: RK4 step as a fraction of the fastest time constant, ``h = STEP_FACTOR / |lambda|_max``.
#: RK4 is stable up to |h lambda| ~ 2.8 on the real axis; 0.1 keeps the fast observer
#: transient accurate to ~1e-6 relative (checked in tests/unit/test_integrators.py).
STEP_FACTOR = 0.1

#: Step when no component declares a time scale.
FALLBACK_STEP = 1e-3

#: Largest trajectory (bytes) a run allocates unless ``max_memory`` says otherwise.
MEMORY_BUDGET = 2 * 1024**3

#: A run whose last STALL_STEPS steps advanced time by less than STALL_FRACTION of the
#: horizon has stalled (a step collapsed on a discontinuity the solution slides on): it is
#: stopped with status "stalled" instead of running for hours.
STALL_STEPS = 200_000
STALL_FRACTION = 1e-6

#: Step attempts of the first compiled call (then tuned to CALL_SECONDS per call).
FIRST_CALL_STEPS = 20000

#: Target seconds per compiled call: short enough for Ctrl-C and progress, long enough that
#: the Python round trip (~5 us) is negligible.
CALL_SECONDS = 0.1


#: Save points per compiled call (simulate's ``chunk``).
DEFAULT_CHUNK = 20000

#: The method a run uses when none is given (``SolverOptions``' default).
DEFAULT_METHOD = _DEFAULT_METHOD


#: whether this process has loaded the driver (``warm_up``)
_WARM = []


def warm_up() -> None:
    """Load (or, once per installation, compile) the driver with the types every run uses,
    by one zero-length call: one cache load per process, for every method and loop."""
    if _WARM:
        return
    glue = D.Glue(0, 1, 1, 1, 0, -1, -1, np.zeros(0, dtype=np.int64), 0)
    z = np.zeros(0, dtype=np.int64)
    red = D.Reductions(z, z, z, np.zeros(0), np.zeros(0), np.zeros((0, 2)), np.zeros(0),
                       np.zeros(0))
    rec = D.Record(np.zeros((1, 1)), np.zeros((1, 1)), z, z, True, False)
    # k = k1 = 0: nothing is integrated and the callbacks (address 0) are never called
    with _signals.unswallowed(), ticking("the integration driver (once per installation)"):
        D._segment(0.0, np.zeros(1), 1e-3, np.array([0.0, 1.0]), 0, 0, np.zeros(1),
                   np.full(1, np.inf), method_data(METHODS[DEFAULT_METHOD]),
                   glue, D.Tolerances(1e-6, 1e-9, np.inf, 1), rec, red, np.zeros(STATS_SIZE),
                   1, False)
    _WARM.append(True)


#: The switch test (``locate_switches``, contract item 14) evaluates the loop's switching
#: functions at the end of every accepted adaptive step and at interior points chosen so
#: that no stretch of the step longer than this fraction is seen neither by a stage of the
#: method nor by a test point (:func:`switch_points`). A stage inside a short excursion
#: shows it to the error estimate; a test point shows it to the sign test.
SWITCH_GAP = 0.25


def switch_points(tab) -> np.ndarray:
    """The interior points (fractions of a step) where the switch test evaluates.

    Each gap between consecutive stage nodes ``c`` of the method (0 and 1 included) wider
    than :data:`SWITCH_GAP` is cut into ``ceil(gap / SWITCH_GAP)`` equal parts; the points
    are the cuts. dopri5 (nodes 0, 0.2, 0.3, 0.8, 0.89, 1): one point, 0.55; Rodas4: one;
    Rodas5P (nodes 0, 0.41, 0.43, 0.64, 0.98, 1): two, 0.20 and 0.81. Measured on Example 1
    (docs/integration.md): the test at these points keeps the worst theta_hat error over 12
    step sequences within that of 3 equally spaced points, in fewer evaluations.

    Returns
    -------
    ndarray, shape (m,)
        Increasing, in (0, 1).
    """
    nodes = np.unique(np.concatenate([[0.0, 1.0], np.clip(np.asarray(tab.c, float), 0, 1)]))
    pts = []
    for a, b in zip(nodes[:-1], nodes[1:]):
        k = int(math.ceil((b - a) / SWITCH_GAP - 1e-12))
        pts += [a + (b - a) * j / k for j in range(1, k)]
    return np.array(pts, dtype=float)


#: method_data's answers, by (id(tab), fixed, switches); each entry holds its tableau
#: (which keeps the id from being reused). The driver only reads these arrays.
_METHODS: dict = {}


def method_data(tab, fixed: bool = False, switches: bool = True) -> D.Method:
    """The method as the driver takes it (:class:`adaptctl.sim._driver.Method`; ``fixed``:
    a Rosenbrock method at a fixed step, for order tests; ``pi``: the two PI exponents and
    the switch test's interior points, ``m = -1`` without ``switches``). Remembered per
    tableau (tableaus are frozen)."""
    hit = _METHODS.get((id(tab), fixed, switches))
    if hit is not None and hit[0] is tab:
        return hit[1]
    data = _method_data(tab, fixed, switches)
    if len(_METHODS) >= 64:  # tableaus built at run time: keep the memory bounded
        _METHODS.clear()
    _METHODS[(id(tab), fixed, switches)] = (tab, data)
    return data


def _method_data(tab, fixed: bool, switches: bool = True) -> D.Method:
    s = tab.stages
    z = np.zeros(s)
    P = tab.P if tab.P is not None else np.zeros((s, 1))
    pts = switch_points(tab) if (switches and tab.adaptive) else np.zeros(0)
    m = pts.size if (switches and tab.adaptive) else -1
    # the PI exponents, then the switch test's interior points (m, then the m fractions)
    pi = np.array((*(pi_exponents(tab) if tab.adaptive else (0.2, 0.0)), m, *pts),
                  dtype=float)

    def arr(a, ndim):  # the driver's one signature: C-contiguous, writeable float64
        out = np.array(a, dtype=float, order="C", copy=True)
        return out.reshape((1,) * (ndim - out.ndim) + out.shape) if out.ndim < ndim else out

    if tab.family == "rosenbrock":
        kind = D.FIXED_ROSENBROCK if fixed else D.ADAPTIVE_ROSENBROCK
        return D.Method(arr(tab.A, 2), arr(tab.m, 1), arr(tab.c, 1), arr(tab.e, 1),
                        arr(P, 2), arr(tab.G, 2), arr(tab.d, 1), float(tab.gamma), kind,
                        float(tab.error_estimator_order + 1), pi)
    kind = D.FIXED_EXPLICIT if (fixed or not tab.adaptive) else D.ADAPTIVE_EXPLICIT
    E = tab.e if tab.e is not None else z
    order = float(tab.error_estimator_order + 1) if tab.adaptive else 1.0
    return D.Method(arr(tab.A, 2), arr(tab.b, 1), arr(tab.c, 1), arr(E, 1), arr(P, 2),
                    np.zeros((s, s)), z.copy(), 0.0, kind, order, pi)


def _engine(loop):
    """The :class:`~adaptctl.sim.ClosedLoop` behind ``loop`` (an assembly may wrap one)."""
    from adaptctl.sim.closed_loop import ClosedLoop

    if isinstance(loop, ClosedLoop):
        return loop
    eng = getattr(loop, "engine", loop)
    if not isinstance(eng, ClosedLoop):
        raise ParameterError(f"simulate needs a ClosedLoop, got {type(loop).__name__}")
    return eng


def default_step(loop, params=None) -> float:
    """Fixed RK4 step ``STEP_FACTOR / rate``, ``rate`` the fastest declared time scale.

    For a high-gain observer the rate is ``max|roots(alpha)| / eps``, so ``h = 0.1 eps /
    max|roots(alpha)|``; it follows ``params`` (e.g. a new eps) without rebuilding.
    """
    rate = _engine(loop).fastest_rate(params)
    return STEP_FACTOR / rate if rate > 0 else FALLBACK_STEP


def _finite(v) -> bool:
    """``math.isfinite`` of a real number, False for an int too large for a float (a
    ufunc call, ``np.isfinite``, costs ~1 us on a Python number)."""
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def make_grid(t_final: float, dt_save: float, t0: float = 0.0, count_only: bool = False):
    """The save grid ``t0, t0 + dt_save, ..., t_final`` (``t_final`` appended if off-grid).

    With ``count_only`` only the arguments are checked (nothing is allocated).
    """
    if not (isinstance(t_final, (int, float, np.floating, np.integer))
            and _finite(t_final) and t_final > t0):
        raise ParameterError(f"horizon must be a finite number > {t0:g}, got {t_final!r}",
                             hint="e.g. --set T=50")
    if not (isinstance(dt_save, (int, float, np.floating, np.integer))
            and _finite(dt_save) and dt_save > 0):
        raise ParameterError(f"save interval dt_save must be a number > 0, got {dt_save!r}")
    n = (t_final - t0) / dt_save
    if n > 1e12:
        raise ParameterError(f"T / dt_save = {n:.3g} save points is more than any run can hold",
                             hint="use a larger dt_save")
    n = int(math.floor(n + 1e-9))
    if count_only:
        return n + 1
    grid = np.arange(n + 1, dtype=float)
    grid *= dt_save  # in place: this runs at every simulate() call
    if t0 != 0.0:
        grid += t0
    if t_final - grid[-1] > 1e-12 * max(1.0, t_final):
        grid = np.append(grid, t_final)
    return grid


def simulate(
    loop,
    t_final: float | None = None,
    *,
    options: SolverOptions | None = None,
    dt_save: float = 1e-3,
    t_eval: np.ndarray | None = None,
    method: str | None = None,
    h: float | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    max_step: float | None = None,
    params: np.ndarray | None = None,
    x0: np.ndarray | None = None,
    bounds: float | np.ndarray = 1e8,
    max_steps: int | None = None,
    max_wall: float | None = None,
    chunk: int = DEFAULT_CHUNK,
    record=None,
    reductions: tuple[Reduction, ...] = (),
    max_memory: float = MEMORY_BUDGET,
    progress: Callable[[float, float], None] | None = None,
    locate_switches: bool | None = None,
) -> SimulationResult:
    """Simulate ``loop`` and return the trajectory on a save grid.

    Parameters
    ----------
    loop : ClosedLoop
        Or an assembly with an ``engine`` attribute (e.g. :class:`adaptctl.loops.KhalilLoop`).
    t_final : float
        Horizon (> 0). Ignored if ``t_eval`` is given.
    options : SolverOptions, optional
        The integrator's settings (:class:`adaptctl.sim.SolverOptions`, whose defaults
        are the defaults here); each of ``method``, ``h``, ``rtol``, ``atol``,
        ``max_step``, ``max_steps`` and ``locate_switches`` given as a keyword replaces
        its field.
    dt_save : float
        Save interval of the uniform grid ``0, dt_save, ..., t_final``.
    t_eval : ndarray, shape (N,), optional
        Strictly increasing save times (overrides ``t_final``/``dt_save``).
    method : {"rodas4", "rodas5p", "dopri5", "rk4"}
        The stiff-aware Rodas4 (default: adaptive, linearly implicit, its cost flat as a
        high-gain observer's eps shrinks; a dense Jacobian by forward differences, so for
        loops with hundreds of states prefer an explicit method), Rodas5P (the same family,
        order 5: about half Rodas4's steps at the same tolerance, the default of Khalil's
        Example 2; less robust across the kinks of Example 1, docs/integration.md), the
        adaptive Dormand-Prince 5(4) pair, or fixed-step classical RK4 (step from the fastest
        declared time scale; it steps exactly onto every save time). The adaptive methods
        fill the save times from their dense output (docs/integration.md).
    h : float, optional
        RK4 step, or the adaptive methods' first step (default :func:`default_step`).
    rtol, atol : float
        Tolerances of the adaptive methods (> 0; default 1e-6 and 1e-9).
    max_step : float, optional
        Largest step of the adaptive methods (default unlimited).
    params : ndarray, shape (np,), optional
        Parameter array (default the loop's; build one with ``loop.params(**names)``).
    x0 : ndarray, shape (nx,), optional
        Initial state (default ``loop.initial_state()``).
    bounds : float or ndarray, shape (nx,)
        The run stops when ``|x_i| > bounds_i`` (or a state is not finite); a component's
        declared bound applies where it is tighter. A single number does not apply to
        discrete states (:attr:`ClosedLoop.discrete_states`, held copies of what a
        continuous loop has as signals, e.g. the unsaturated ``psi``, which peaks): they
        stop the run only when not finite or past their component's declared bound.
    max_steps : int
        Step budget (default 10**9); the run stops with status ``"max_steps"`` when it is
        spent.
    max_wall : float, optional
        Wall-time budget in seconds; the run stops with status ``"wall_time"`` naming the
        state that forced the smallest steps. Independently, a run whose step has collapsed
        (:data:`STALL_STEPS` steps advancing less than :data:`STALL_FRACTION` of the
        horizon) stops with status ``"stalled"``.
    chunk : int
        Save points integrated per compiled call at most (>= 1): the calls end on the save
        points ``chunk, 2 chunk, ...``, where an adaptive step ends too, so the result
        depends on ``chunk`` (at the level of the tolerances) but never on where a run
        paused in between (progress, Ctrl-C).
    record : None, "all", "none" or sequence of str
        Labels to record (see :meth:`ClosedLoop.column`); ``None``: the loop's
        ``default_record``; ``"none"``: no trajectory, only the final state and signals and
        the ``reductions`` (memory independent of the horizon).
    reductions : sequence of Reduction
        Running reductions computed in the compiled loop (:mod:`adaptctl.sim.recording`).
    max_memory : float
        Refuse a trajectory larger than this many bytes (default 2 GiB).
    progress : callable(t, t_final), optional
        Called after each compiled call.
    locate_switches : bool
        For a loop whose components declare switching functions (the kinks of a saturation
        or a projection; :class:`~adaptctl.sim.contract.Switches`), test every accepted
        adaptive step for a sign change at its end and at interior points of its dense
        output (:func:`switch_points`: where the method's stages leave gaps), and retry it up to just past the first change, located
        by bisection (default). ``False``: step across the kinks (the error estimate alone
        decides; cheaper, but a short excursion inside one step can pass unseen). Fixed-step
        methods never test. The counts are in ``stats["switch_evaluations"]`` and
        ``stats["switches_located"]``.

    Returns
    -------
    SimulationResult
        Its ``status`` is ``"ok"`` or says why the run stopped; the trajectory up to the
        stop is kept.
    """
    opts = SolverOptions.of(options, method=method, h=h, rtol=rtol, atol=atol,
                            max_step=max_step, max_steps=max_steps,
                            locate_switches=locate_switches)
    eng = _engine(loop)
    p = eng.param_vector() if params is None else eng.check_params(params)
    x = eng.initial_state() if x0 is None else eng.check_state(x0)
    bnd = state_bounds(eng, bounds)
    return run_compiled(eng.compile(), x, p, t_final, options=opts, dt_save=dt_save,
                        t_eval=t_eval, bounds=bnd, max_wall=max_wall, chunk=chunk,
                        progress=progress, loop=eng, record=record, reductions=reductions,
                        max_memory=max_memory)


def state_bounds(eng, bounds) -> np.ndarray:
    """Per-state bounds from ``bounds`` (a number or shape (nx,)), see :func:`simulate`."""
    if not (np.ndim(bounds) == 0 or np.shape(bounds) == (eng.nx,)):
        raise ParameterError(f"bounds must be a number or have shape ({eng.nx},), got shape "
                             f"{np.shape(bounds)}")
    def compute():
        bnd = np.broadcast_to(np.asarray(bounds, dtype=float), (eng.nx,)).copy()
        if np.ndim(bounds) == 0:
            for name in eng.discrete_states:
                bnd[eng.state_index(name)] = np.inf
        return np.minimum(bnd, eng.bounds)

    if np.ndim(bounds) == 0:
        return eng._memo(("bounds", float(bounds)), compute).copy()
    return compute()


def _record_plan(loop, record):
    """``resolve_record``'s answer, the column arrays ``ix``, ``isg`` of ``record`` and
    whether they are every column in layout order (the driver's ``direct``), remembered per
    loop for the usual forms of ``record`` (fresh copies returned)."""
    def plan():
        xs, ss, store, aliases = resolve_record(loop, record)
        ix = np.array([loop.column(s) for s in xs], dtype=np.int64)
        isg = np.array([loop.column(s) - loop.nx for s in ss], dtype=np.int64)
        # NSIG is at least 1 (its buffer): a loop without signals is never direct
        direct = bool(store and np.array_equal(ix, np.arange(loop.nx))
                      and np.array_equal(isg, np.arange(max(loop.nsig, 1))))
        return xs, ss, store, aliases, ix, isg, direct

    # remembered only in the usual forms: None (keyed by what it means now), a string, or
    # labels; anything else is checked afresh and refused with resolve_record's message
    if record is None:
        key = ("default", tuple(loop.default_record))
    elif isinstance(record, str):
        key = ("name", record)
    elif isinstance(record, (list, tuple)) and all(isinstance(r, str) for r in record):
        key = ("labels", tuple(record))
    else:
        return plan()
    xs, ss, store, aliases, ix, isg, direct = loop._memo(("record", key), plan)
    return list(xs), list(ss), store, dict(aliases), ix.copy(), isg.copy(), direct


#: uniform save grids by (t_final, dt_save), shared by the runs that use them: the driver
#: only reads its grid and the result keeps a copy (5001 points: ~5 us a run otherwise)
_GRIDS: dict = {}


def _check_grid(t_final, dt_save, t_eval):
    if t_eval is None:
        if t_final is None:
            raise ParameterError("give t_final or t_eval")
        key = (t_final, dt_save)
        try:
            return _GRIDS[key]
        except (KeyError, TypeError):  # TypeError: unhashable, refused by make_grid
            pass
        grid = make_grid(t_final, dt_save)
        if len(_GRIDS) >= 16:
            _GRIDS.clear()
        _GRIDS[key] = grid
        return grid
    # a contiguous, writeable copy: the driver's one compiled signature takes that
    grid = np.array(t_eval, dtype=float, order="C", copy=True)
    if (grid.ndim != 1 or grid.size < 2 or not np.all(np.isfinite(grid))
            or np.any(np.diff(grid) <= 0)):
        raise ParameterError("t_eval must be a finite, strictly increasing array of >= 2 times")
    return grid


def run_compiled(mod, x0, params, t_final=None, *, loop, options: SolverOptions | None = None,
                 dt_save=1e-3, t_eval=None, bounds=1e8, max_wall=None, chunk=DEFAULT_CHUNK,
                 progress=None, record=None, reductions=(), max_memory=MEMORY_BUDGET,
                 fixed=False, **settings):
    """Integrate the compiled loop ``mod`` (``loop.compile()``) on a save grid; see
    :func:`simulate` (``settings``: fields of ``options`` to replace; ``fixed``: a
    Rosenbrock method at a fixed step, for order tests)."""
    opts = SolverOptions.of(options, **settings)
    method, rtol, atol, max_steps = opts.method, opts.rtol, opts.atol, opts.max_steps
    tab = METHODS[method]
    adaptive = bool(tab.adaptive and not fixed)
    chunk = _positive("chunk", chunk, integer=True)
    max_wall = _positive("max_wall", max_wall, allow_none=True)
    hmax = math.inf if opts.max_step is None else opts.max_step
    p = np.ascontiguousarray(params, dtype=float)
    if not p.flags.writeable:  # the driver's one compiled signature takes writeable arrays
        p = p.copy()
    h0 = opts.h if opts.h is not None else default_step(loop, p)
    x = np.array(x0, dtype=float).copy()
    nx = x.size
    if x.shape != (mod.nx,):
        raise ParameterError(f"state must have shape ({mod.nx},), got {x.shape}",
                             hint="build it with loop.initial_state(...)")
    if p.shape != (mod.glue.np,):  # the glue reads p at its constant size
        raise ParameterError(f"params must have shape ({mod.glue.np},), got {p.shape}",
                             hint="build it with loop.params(...)")
    if isinstance(bounds, np.ndarray) and bounds.shape == (nx,):
        bnd = bounds.astype(float)  # a copy (simulate's state_bounds): no broadcast (~8 us)
    else:
        bnd = np.broadcast_to(np.asarray(bounds, dtype=float), (nx,)).copy()
    nsig = mod.nsig
    xs_lab, ss_lab, store, aliases, ix, isg, direct = _record_plan(loop, record)
    rk, ra, rb, rt0, rt1, rc = compile_reductions(loop, reductions)
    # the memory the save grid and the trajectory need, checked before allocating either
    if t_eval is None:
        if t_final is None:
            raise ParameterError("give t_final or t_eval")
        N = make_grid(t_final, dt_save, count_only=True) + 1  # + t_final if off the grid
    else:
        N = int(np.size(t_eval))
    rows = N if store else 1
    need = 8.0 * (rows * (ix.size + isg.size) + N)
    if need > max_memory:
        raise ParameterError(
            f"the trajectory would need {need / 1024**3:.3g} GiB ({N} save points x "
            f"{ix.size + isg.size} columns), over the budget of {max_memory / 1024**3:.3g} GiB",
            hint="use a larger dt_save, record fewer signals (record=[...]), "
            "record='none' for a summary only, or raise max_memory")
    grid = _check_grid(t_final, dt_save, t_eval)
    N = grid.size
    # not NaN-filled: the driver writes every row up to the last save point it reaches
    # (k), and only rows 0..k are returned; filling 5001 x 31 doubles cost 41 us a run.
    # Row 0 is NaN until the first call records it (a Ctrl-C before that call returns it)
    X = np.empty((rows, ix.size))
    S = np.empty((rows, isg.size))
    X[:1] = np.nan
    S[:1] = np.nan
    acc = np.zeros(rk.size)
    cnt = np.zeros(rk.size)
    method_ = method_data(tab, fixed=fixed, switches=opts.locate_switches)
    warm_up()
    stats = np.zeros(STATS_SIZE)
    _check_period(mod, p, loop)
    glue = mod.glue
    tol = D.Tolerances(rtol, atol, hmax, int(max_steps))
    rec = D.Record(X, S, ix, isg, bool(store), bool(direct))
    red = D.Reductions(rk, ra, rb, rt0, rt1, rc, acc, cnt)

    def seg(t, xx, hh, k, k1, st, call_steps, first):
        # the argument types match warm_up's, so this never compiles inside the timed loop
        return D._segment(float(t), xx, float(hh), grid, int(k), int(k1), p, bnd, method_,
                          glue, tol, rec, red, st, int(call_steps), bool(first))

    k = 0
    first = True  # the first call also records the initial point
    t = float(grid[0])
    stats[D.K_SAVED], stats[D.T_NOW] = k, t  # every call's end point; read on Ctrl-C
    status = 0
    interrupted = False
    out_of_time = False
    stalled = None
    span = float(grid[-1] - grid[0])
    mark_t, mark_steps = t, 0.0
    wall = 0.0
    hcur = h0
    call_steps = FIRST_CALL_STEPS
    w_start = time.perf_counter()
    try:
        while k < N - 1:
            # a call's target is the next multiple of chunk save points, fixed whatever the
            # pauses: adaptive steps end on it, so a target that moved with the pauses (which
            # follow the wall clock) would make results depend on the machine's speed
            k1 = min(N - 1, (k // chunk + 1) * chunk)
            w0 = time.perf_counter()
            status = seg(t, x, hcur, k, k1, stats, call_steps, first)
            first = False
            dw = time.perf_counter() - w0
            wall += dw
            k = int(stats[D.K_SAVED])
            t = float(stats[D.T_NOW])
            hcur = stats[D.LAST_STEP] if adaptive else h0
            # results do not depend on where a call stops; tune the stops to ~CALL_SECONDS
            if dw < 0.25 * CALL_SECONDS and call_steps < 10**8:
                call_steps *= 2
            elif dw > 2 * CALL_SECONDS and call_steps > 16:
                call_steps //= 2
            if progress is not None:
                progress(float(t), float(grid[-1]))
            if status == D.PAUSED:
                status = D.DONE
            if status != D.DONE:
                break
            if max_wall is not None and time.perf_counter() - w_start > max_wall and k < N - 1:
                out_of_time = True
                break
            if stats[D.STEPS] - mark_steps >= STALL_STEPS:
                if t - mark_t < STALL_FRACTION * span:
                    stalled = (stats[D.STEPS] - mark_steps, t - mark_t)
                    break
                mark_t, mark_steps = t, stats[D.STEPS]
    except KeyboardInterrupt:
        interrupted = True
        # a Ctrl-C between a call's return and the lines reading its stats: x has advanced
        # with that call, so its end point comes from stats (always consistent with x)
        k = int(stats[D.K_SAVED])
        t = float(stats[D.T_NOW])
        if status == D.PAUSED:  # Ctrl-C right after a paused call: the run itself was fine
            status = D.DONE
    names = tuple(xs_lab)
    if store:
        t_keep = grid[: k + 1].copy()
        Xk, Sk = X[: k + 1], S[: k + 1]
    else:
        t_keep = grid[k: k + 1].copy()
        Xk, Sk = X, S
    t_good = t
    full_x = x.copy()
    if t_good > t_keep[-1] or not store:
        # keep the last state reached (between two save times, or the only row of a
        # summary-only run)
        sig = np.empty(nsig)
        mod.eval_at(t_good, x, p, sig)
        if store:
            t_keep = np.append(t_keep, t_good)
            Xk = np.vstack([Xk, x[ix][None, :]])
            Sk = np.vstack([Sk, sig[isg][None, :]])
        else:
            # summary only: one row, the final value of every state and signal
            ss_lab, isg_all = loop._memo(("all signals",), lambda: (
                list(loop.signal_names),
                np.array([loop.column(s) - nx for s in loop.signal_names], dtype=np.int64)))
            ss_lab = list(ss_lab)
            names = tuple(loop.state_names)
            t_keep = np.array([t_good])
            Xk, Sk = x[None, :].copy(), sig[isg_all][None, :]
    state_names = tuple(loop.state_names)
    if status != D.DONE:
        st, msg = stop_message(status, stats, state_names, bnd, max_steps, t_good, mod, x, p,
                               rtol, atol)
    elif interrupted:
        st, msg = "interrupted", f"interrupted at t = {t_good:.6g}; trajectory so far is kept"
    elif stalled is not None:
        st = "stalled"
        msg = (f"the step size collapsed: {int(stalled[0])} steps advanced t by only "
               f"{stalled[1]:.3g} s (h = {hcur:.3g}) at t = {t_good:.6g}; the vector field is "
               f"likely discontinuous there (a switch the solution slides on); fastest state: "
               f"{_stiffest(mod, t_good, x, p, rtol, atol, state_names)}")
    elif out_of_time:
        st = "wall_time"
        msg = (f"wall-time budget of {max_wall:g} s spent at t = {t_good:.6g} after "
               f"{int(stats[D.STEPS])} steps; fastest state: "
               f"{_stiffest(mod, t_good, x, p, rtol, atol, state_names)}")
    else:
        st, msg = "ok", f"completed t = {grid[-1]:g} s"
    reds = {r.name: r.value(acc[i], cnt[i]) for i, r in enumerate(reductions)}
    return SimulationResult(
        t=t_keep, states=Xk, signals=Sk, state_names=names,
        signal_names=tuple(ss_lab),
        status=st, message=msg, wall_time=wall,
        stats=stats_dict(stats, method, h0 if not adaptive else None),
        reductions=reds, final_state=full_x, all_state_names=state_names, aliases=aliases,
        views=loop.result_views if hasattr(loop, "result_views") else {},
    )


def stats_dict(stats, method: str, h_fixed: float | None) -> dict:
    """The counts of ``SimulationResult.stats`` from the driver's ``stats`` slots."""
    return {"steps": int(stats[D.STEPS]), "rhs_evaluations": int(stats[D.RHS_EVALUATIONS]),
            "rejected_steps": int(stats[D.REJECTED]), "method": method,
            "jacobians": int(stats[D.JACOBIANS]),
            "h": h_fixed if h_fixed is not None else float(stats[D.LAST_STEP]),
            "switch_evaluations": int(stats[D.SWITCH_EVALUATIONS]),
            "switches_located": int(stats[D.SWITCHES_LOCATED])}


def stop_message(status, stats, state_names, bnd, max_steps, t_good, mod, x, p, rtol,
                 atol) -> tuple[str, str]:
    """``(status name, message)`` of a run the driver stopped with code ``status``
    (``adaptctl.sim._driver``'s status codes), ``x`` its last state at ``t_good``."""
    i_fail = int(stats[D.I_FAIL])
    what = state_names[i_fail] if 0 <= i_fail < len(state_names) else "?"
    t_fail = stats[D.T_FAIL]
    if status == D.NONFINITE:
        msg = (f"state {what} became non-finite at t = {t_fail:.6g}; the trajectory up to "
               f"t = {t_good:.6g} is kept")
    elif status == D.BOUND:
        msg = (f"state {what} left its bound |{what}| <= {bnd[i_fail]:g} at t = {t_fail:.6g}; "
               f"the trajectory up to t = {t_good:.6g} is kept")
    elif status == D.BAD_PERIOD:
        msg = "the sampling period is not a number > 0; nothing was integrated"
    elif status == D.UNDERFLOW:
        msg = (f"step size underflow at t = {t_fail:.6g} (the problem may be too stiff; "
               f"fastest state: {_stiffest(mod, t_good, x, p, rtol, atol, state_names)})")
    else:
        msg = (f"step budget of {max_steps} steps exhausted at t = {t_fail:.6g}; fastest "
               f"state: {_stiffest(mod, t_good, x, p, rtol, atol, state_names)}")
    return _STATUS[status], msg


def _check_period(mod, p, loop) -> None:
    """Refuse a sampled-data loop whose period ``p[TS_INDEX]`` is not a finite number > 0."""
    i = mod.ts_index
    if i < 0:
        return
    Ts = float(p[i])
    if not (math.isfinite(Ts) and Ts > 0):
        name = loop.param_names[i] if i < len(loop.param_names) else "Ts"
        raise ParameterError(
            f"sampling period {name} = {Ts:g}: a loop with sample calls needs a finite Ts > 0",
            hint=f"set it with loop.params(**{{{name!r}: 1e-3}}) (or --set Ts=1e-3); for the "
            "continuous-time loop build it without sampling (Ts = 0 in a scenario)")


def _stiffest(mod, t, x, p, rtol, atol, names) -> str:
    """The state whose derivative is largest against its tolerance scale at ``(t, x)``."""
    try:
        sig = np.empty(mod.nsig)
        dx = mod.eval_at(t, x, p, sig)
        score = np.abs(dx) / (atol + rtol * np.abs(x))
        score[~np.isfinite(score)] = np.inf
        i = int(np.argmax(score))
        return f"{names[i]} (|dx/dt| = {abs(dx[i]):.3g})"
    except Exception:  # diagnostics only: never mask the run's own message
        return "?"
