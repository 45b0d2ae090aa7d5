"""The one integration loop: every method, every loop, compiled once and cached.

One compiled function, :func:`_segment`, integrates any closed loop with any method of
:mod:`adaptctl.sim.tableaus` (classical RK4, Dormand-Prince 5(4), Rodas4, Rodas5P): the
method is data (its coefficients, a :class:`Method`), and so is the loop. A loop reaches
the driver as a :class:`Glue`: the address of its generated glue function (a C callback,
``sim/printers.py``) and its sizes. The driver calls the glue through that address, so it
depends on no loop and is compiled once per installation, kept in numba's disk cache
beside this file (or in adaptctl's private cache for a read-only install, ``_cache.py``),
and only the glue, a few dozen lines, is compiled for a new loop (cf. scipy's
``OdeSolver`` with the method as a tableau, and diffrax's single solve loop).

The glue is one function of a ``mode`` (:data:`DERIV` ... :data:`UPDATE`) over raw
pointers, ``glue(mode, t, x, p, dx, sig, g)``:

- ``DERIV``: only the calls the derivative depends on, into ``dx`` (every stage of every
  step); ``JAC``: the same at the time of a ``DERIV`` evaluation just before it (a column
  of the forward-difference Jacobian), the calls that read no state not run again, their
  scalars read back from ``sig`` where that evaluation left them;
- ``SIGNALS``: every signal into ``sig`` (the save points; ``dx`` is scratch there);
- ``SWITCHES``: the switching functions into ``g`` (contract item 14);
- ``EVAL``: every call (the checked public path and the start of a sampling instant);
- ``UPDATE``: the sample calls of a sampling instant ``t_0 + k Ts``.

It is the one loop that owns stepping, saving, reductions and stop conditions (cf.
diffrax ``_integrate.py``). What differs between the families is written once each:
explicit stages (with FSAL for the adaptive pair), Rosenbrock stages (a forward-difference
Jacobian, an LU factorisation and ``s`` solves a step), the error estimate, and the
dense-output scale. Everything else (the step and its limits, sampling instants and time
events, the switch test, the save points, the PI controller, the stop conditions) is
shared.

A call integrates from the current time ``t`` (between save points ``tg[k]`` and
``tg[k + 1]``) towards ``tg[k1]`` and returns early after ``call_steps`` step attempts
(status :data:`PAUSED`), so that the Python caller regains control often enough to show
progress and to honour Ctrl-C even when the steps collapse. Fixed steps pause only at save
points; adaptive ones recompute f(t, x) on resumption, which equals bit for bit the FSAL
stage they would have reused (that stage is evaluated at the step's end point itself);
the PI controller's memory and the rest of the stepping state are carried in ``stats``
(:data:`STATS_SIZE` named slots): results do not depend on where a run paused.

Fixed steps (RK4; a Rosenbrock method at a fixed step, for order tests) cut each piece
between two save times (or a save time and a sampling instant before it) into ``nsub``
equal steps of ``span / nsub`` that end exactly on the piece's end. Adaptive steps run
freely up to the chunk's end and fill the save points from the method's dense output
(Hairer, Norsett, Wanner II.6); they never exceed ``hmax``.

Switching functions (the glue's ``nsw > 0`` and ``pi[2] = m >= 0``; contract item 14):
every accepted adaptive step is tested for a sign change of a switching function at m
interior points of its dense output (``pi[3:3 + m]``, where the method's stages leave
gaps) and at its end (:func:`_switch_find`); the first change is located by bisection on
the dense output and the step retried up to just past it (the Jacobian and the first stage
kept), so that no step integrates across a kink of the vector field and no short
excursion (a pulse of the regressor between two stages) is stepped over unseen. The retry
is not tested again, a run of :data:`SWITCH_ROW` retries in a row ends with a step
accepted across its change (a state resting on a surface), and the step after a retry is
the PI controller's (raising it to the full attempt's proposal, which crossed the kink,
measured worse: on Example 2 one of 12 dopri5 step sequences off by 5.6e-5 against
1.3e-6).

Sampled data (``ts_index >= 0``, ``Ts = p[ts_index]``): no step crosses a sampling instant
``t_0 + k Ts`` (``t_0 = tg[0]``); steps stop exactly on it, the glue's ``UPDATE`` runs the
sample calls there, and integration restarts from the updated state (the adaptive steps
recompute their first stage). The sample at ``t_0`` is taken before the first save point
is recorded, and a save time that is a sampling instant records the state after the
update. The instants are ``t_0 + k Ts`` with ``k`` kept in ``stats``, never accumulated
sums, so they do not drift and do not depend on where a run paused.

Time events (a component's ``TimeEvents``: ``Glue.ev_rate``, the flat index of the rate
parameter, and ``Glue.ev_active``, those of the parameters that switch the events on):
adaptive steps end on the jumps ``k / rate`` of a held input and evaluate their last
stages at its left limit.

Recording: at save point k the state columns ``ix`` and signal columns ``isg`` go to
``X[k]``, ``S[k]`` (when ``store``); with ``direct`` (every column, in layout order) the rows
are written in place instead of gathered (measured: the gather cost 0.6 ms of a 2 ms run).
Reductions r (kinds: 0 max |a - b|, 1 sum (a - b)^2 (the mean square is acc / cnt), 2
final a - b, 3 time with a != b, 4 integral |a - b| dt, 5 max (a - b), 6 min (a - b), 7
integral (a - b)^2 dt, 8 the last save time with |a - b| > rc[r, 0] (the window's first
save time if none)) run over the save points with rt0[r] <= t <= rt1[r]; b includes the
constant offset rc[r, 1] (a - b - offset is reduced); column indices below nx are states,
nx + j is signal j, nx + nsig + i is the parameter p[i] (so a true parameter set per run is
read from the run's own p); rb[r] < 0 means b = 0.

The small helpers are ordinary calls, not numba's IR-level ``inline='always'``: LLVM
inlines them when it optimises the linked module, and numba's inlining copies and re-types
their IR at every call site (the first compile of a loop measured 16.3 s -> 13.0 s without
it, warm runs unchanged, when this driver was still compiled with every loop). Every
helper that allocates nothing is compiled without numba's runtime (``_nrt=False``): a
called helper that takes arrays, or tuples of them, otherwise counts references to each
(two atomic operations an array a call), which at every save point measured 150 ns of a
recording's ``Record`` and ``Reductions`` (dopri5 on Example 1's 5001 points 3.41 against
2.66 ms a run).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from adaptctl._jit import driver as _compiled
from adaptctl._jit import driver_helper as _helper

# ------------------------------------------------------------------ names

#: The glue's modes (its first argument); see the module docstring.
DERIV, JAC, SIGNALS, SWITCHES, EVAL, UPDATE = 0, 1, 2, 3, 4, 5

#: Method codes (``Method.kind``): fixed-step explicit, adaptive explicit, adaptive
#: Rosenbrock, fixed-step Rosenbrock.
FIXED_EXPLICIT, ADAPTIVE_EXPLICIT, ADAPTIVE_ROSENBROCK, FIXED_ROSENBROCK = 0, 1, 2, 3

#: Status codes (``stats[STATUS]``).
DONE, NONFINITE, BOUND, UNDERFLOW, BUDGET, PAUSED, BAD_PERIOD = 0, 1, 2, 3, 4, 5, 6

#: The slots of ``stats``. Counts: STEPS (accepted), RHS_EVALUATIONS (Jacobians included),
#: REJECTED, JACOBIANS, SWITCH_EVALUATIONS, SWITCHES_LOCATED. The call's end: LAST_STEP,
#: T_FAIL and I_FAIL (where and which state a run stopped on), K_SAVED (the last save
#: point written), STATUS, T_NOW. The stepping state carried over pauses: NEXT_SAMPLE (k of
#: the next sampling instant), ERR_OLD and LAST_REJECTED (the PI controller's memory),
#: NEXT_EVENT (k of the next time event), SWITCH_STATE and SWITCH_RUN (the switch test's
#: state and its run of retries).
(STEPS, RHS_EVALUATIONS, REJECTED, LAST_STEP, T_FAIL, I_FAIL, K_SAVED, STATUS, T_NOW,
 NEXT_SAMPLE, JACOBIANS, ERR_OLD, LAST_REJECTED, NEXT_EVENT, SWITCH_EVALUATIONS,
 SWITCHES_LOCATED, SWITCH_STATE, SWITCH_RUN) = range(18)
STATS_SIZE = 18

#: The integration method as the driver takes it (``simulate.method_data``): the stage
#: matrix ``A``, the propagated weights ``B`` (Rosenbrock: ``m``), the nodes ``C``, the error
#: weights ``E``, the dense-output matrix ``P``, the Rosenbrock ``G`` (``Gamma / gamma``
#: form), ``Dt`` (the df/dt weights) and ``gamma``, the ``kind`` code, ``order`` (the error
#: estimator's order + 1) and ``pi`` (the PI exponents, then the switch test's ``m`` and its
#: interior points).
Method = namedtuple("Method", "A B C E P G Dt gamma kind order pi")

#: A compiled loop as the driver takes it: ``addr`` of its glue, the sizes of x, p, sig
#: (>= 1) and g, the flat index of the sampling period (-1: none), of the time events'
#: rate (-1: none) and of the parameters that switch them on (int64 array), and ``lu``, the
#: address of the LU callback for the state's size (:func:`lu_source`).
Glue = namedtuple("Glue", "addr nx np nsig nsw ts_index ev_rate ev_active lu")

#: Step control: tolerances, the largest adaptive step and the run's step budget.
Tolerances = namedtuple("Tolerances", "rtol atol hmax max_steps")

#: What the save points keep: ``X[k, j] = x[ix[j]]``, ``S[k, j] = sig[isg[j]]`` when
#: ``store``; ``direct``: every column in layout order, written in place.
Record = namedtuple("Record", "X S ix isg store direct")

#: The running reductions (see the module docstring) and their accumulators.
Reductions = namedtuple("Reductions", "rk ra rb rt0 rt1 rc acc cnt")

# ------------------------------------------------------------------ the glue call
_F64P = types.CPointer(types.float64)


@intrinsic
def _call(typingctx, addr, mode, t, x, p, dx, sig, g):
    """``glue(mode, t, x, p, dx, sig, g)`` through its address (the loop's C callback).

    Hand-written because numba's first-class function types make a function taking them
    uncacheable, and the driver must be cached: the address is an ordinary int64 argument
    and the call an indirect one (``inttoptr`` of a run-time value keeps the module
    self-contained, as numba's cache requires).
    """
    signature = types.void(types.int64, types.int64, types.float64, _F64P, _F64P, _F64P,
                           _F64P, _F64P)

    def codegen(context, builder, sig_, args):
        dbl = ir.DoubleType()
        fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(64), dbl] + [dbl.as_pointer()] * 5)
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(fn, list(args[1:]))
        return context.get_dummy_value()

    return signature, codegen


@intrinsic
def _call_lu(typingctx, addr, mode, M, piv, b):
    """``lu(mode, M, piv, b)`` through its address (the LU callback of the state's size):
    mode 0 factorises ``M`` in place (returns 1, or 0 for a singular matrix), mode 1 solves
    in place into ``b``."""
    if not (isinstance(M, types.Array) and M.ndim == 2 and M.layout == "C"
            and isinstance(piv, types.Array) and piv.dtype == types.int64
            and isinstance(b, types.Array) and b.layout == "C"):
        return None

    def codegen(context, builder, sig_, args):
        ptrs = [context.make_array(ty)(context, builder, v).data
                for ty, v in zip(sig_.args[2:], args[2:])]
        i64 = ir.IntType(64)
        fnty = ir.FunctionType(i64, [i64] + [q.type for q in ptrs])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, [args[1]] + ptrs)

    return types.int64(types.int64, types.int64, M, piv, b), codegen


@intrinsic
def _ptr(typingctx, arr):
    """The data pointer of a C-contiguous float64 array (no reference count: a borrow)."""
    if not (isinstance(arr, types.Array) and arr.dtype == types.float64 and arr.layout == "C"):
        return None

    def codegen(context, builder, sig_, args):
        return context.make_array(sig_.args[0])(context, builder, args[0]).data

    return _F64P(arr), codegen


@intrinsic
def _row(typingctx, arr, k):
    """The data pointer of row ``k`` of a C-contiguous 2-D float64 array (``S[k]`` without
    the view's reference count, which measured about 4 % of Example 1's run at every save
    point)."""
    if not (isinstance(arr, types.Array) and arr.ndim == 2 and arr.dtype == types.float64
            and arr.layout == "C" and isinstance(k, types.Integer)):
        return None

    def codegen(context, builder, sig_, args):
        ary = context.make_array(sig_.args[0])(context, builder, args[0])
        ncol = builder.extract_value(ary.shape, 1)
        kk = context.cast(builder, args[1], sig_.args[1], types.intp)
        return builder.gep(ary.data, [builder.mul(kk, ncol)])

    return _F64P(arr, k), codegen


@_helper(_nrt=False, forceinline=True)
def _glue(glue, mode, t, x, p, dx, sig, g):
    _call(glue.addr, mode, t, _ptr(x), _ptr(p), _ptr(dx), _ptr(sig), _ptr(g))


@_helper(_nrt=False, forceinline=True)
def _deriv(glue, t, x, p, dx, sig, g, jac):
    _call(glue.addr, JAC if jac else DERIV, t, _ptr(x), _ptr(p), _ptr(dx), _ptr(sig), _ptr(g))


@_helper(_nrt=False, forceinline=True)
def _signals_row(glue, t, x, k, p, dx, S, g):
    # the signals at state x straight into row k of S
    _call(glue.addr, SIGNALS, t, _ptr(x), _ptr(p), _ptr(dx), _row(S, k), _ptr(g))


@_compiled()
def eval_at(glue, t, x, p, sig):
    """Every call at ``(t, x)``: the derivative (returned) and every signal into ``sig``."""
    dx = np.empty(x.size)
    g = np.zeros(glue.nsw + 1)
    _glue(glue, EVAL, t, x, p, dx, sig, g)
    return dx


@_compiled()
def signals_at(glue, t, x, p, sig):
    """The save points' calls at ``(t, x)``: every signal into ``sig``."""
    dx = np.empty(x.size)
    g = np.zeros(glue.nsw + 1)
    _glue(glue, SIGNALS, t, x, p, dx, sig, g)


@_compiled()
def update_at(glue, t, x, p, sig):
    """The sample calls at ``t`` (``x`` updated in place), for tests and tools."""
    dx = np.empty(x.size)
    g = np.zeros(glue.nsw + 1)
    _glue(glue, UPDATE, t, x, p, dx, sig, g)


@_compiled()
def switches_at(glue, t, x, p, sig):
    """The switching functions at ``(t, x)`` (shape (nsw,))."""
    dx = np.empty(x.size)
    g = np.zeros(glue.nsw + 1)
    _glue(glue, SWITCHES, t, x, p, dx, sig, g)
    return g[:glue.nsw].copy()


@_compiled()
def deriv_at(glue, t, x, p, dx, sig, jac):
    """The glue's ``DERIV`` (``JAC`` with ``jac``) into ``dx``, for tests and tools."""
    g = np.zeros(glue.nsw + 1)
    _deriv(glue, t, x, p, dx, sig, g, jac)


# ------------------------------------------------------------------ helpers


@_helper(forceinline=True)
def _sample_tol(t, Ts):
    # a sampling instant this close to a stop (a save time, a chunk's end) is that stop: the
    # two are computed as t0 + k dt_save and t0 + j Ts and may differ by a few ulps
    return 1e-9 * Ts + 4e-16 * abs(t)


@_helper(forceinline=True)
def _sample_stop(t, t_end, t0, Ts, ks, ts_index):
    # where a step starting at t must stop on its way to t_end, and whether the sample calls
    # run there: the next sampling instant t0 + ks Ts if it comes first (one within
    # tolerance of t_end is t_end)
    if ts_index < 0:
        return t_end, False
    ts = t0 + ks * Ts
    tol = _sample_tol(t_end, Ts)
    if ts < t_end - tol:
        return ts, True
    return t_end, ts <= t_end + tol


#: a step that ends on a time event evaluates its last stages this fraction of the event
#: period before it (the left limit); a held input's kernel must read the new value from
#: 1e-8 periods before the instant on (components/noise.py: floor(t rate + 1e-8))
EVENT_LEFT = 1e-6


@_helper(forceinline=True)
def _event_stop(t_lim, at_sample, erate, ke):
    # the next declared time event ke / erate if it comes before t_lim (then the step stops
    # there instead); returns (stop, sample calls there, event there)
    if not (erate > 0.0):
        return t_lim, at_sample, False
    te = ke / erate
    tol = 1e-9 / erate + 4e-16 * abs(t_lim)
    if te < t_lim - tol:
        return te, False, True
    return t_lim, at_sample, te <= t_lim + tol


@_helper(_nrt=False, forceinline=True)
def _event_rate(glue, p):
    # the rate of the declared time events k / rate (0.0: none, or none switched on)
    if glue.ev_rate < 0:
        return 0.0
    if glue.ev_active.size:
        on = False
        for i in range(glue.ev_active.size):
            if p[glue.ev_active[i]] != 0.0:
                on = True
        if not on:
            return 0.0
    return p[glue.ev_rate]


@_helper(_nrt=False, forceinline=True)
def _take_samples(glue, t, x, p, dxs, sig, g, t0, Ts, ks):
    # run the sample calls for the sampling instant at t (and any missed before it, within
    # tolerance); returns the index of the next instant
    if glue.ts_index >= 0:
        while t0 + ks * Ts <= t + _sample_tol(t, Ts):
            _glue(glue, UPDATE, t, x, p, dxs, sig, g)
            ks += 1
    return ks


@_helper(_nrt=False, forceinline=True)
def _first_bad(xn, bounds):
    for i in range(xn.size):
        # written so that NaN fails the test too
        if not (abs(xn[i]) <= bounds[i]):
            return i
    return -1


@_helper(_nrt=False, forceinline=True)
def _reduce(t, tprev, xk, sig, nsig, p, red):
    # The column lookups are written out rather than called: a called lookup measured
    # 16 ms against 1.5 ms written out on 12 reductions x 50,000 save points.
    nx = xk.size
    rk, ra, rb, rc, acc, cnt = red.rk, red.ra, red.rb, red.rc, red.acc, red.cnt
    for r in range(rk.size):
        if not (t >= red.rt0[r] and t <= red.rt1[r]):
            continue
        c = ra[r]
        if c < nx:
            va = xk[c]
        elif c < nx + nsig:
            va = sig[c - nx]
        else:
            va = p[c - nx - nsig]
        vb = rc[r, 1]
        c = rb[r]
        if c >= 0:
            if c < nx:
                vb += xk[c]
            elif c < nx + nsig:
                vb += sig[c - nx]
            else:
                vb += p[c - nx - nsig]
        kind = rk[r]
        dt = t - tprev
        if kind == 3:
            if va != vb:
                acc[r] += dt
        else:
            v = va - vb
            if kind == 0:
                av = abs(v)
                if cnt[r] == 0 or not (av <= acc[r]):
                    acc[r] = av
            elif kind == 1:
                acc[r] += v * v
            elif kind == 2:
                acc[r] = v
            elif kind == 4:
                acc[r] += abs(v) * dt
            elif kind == 5:
                if cnt[r] == 0 or not (v <= acc[r]):
                    acc[r] = v
            elif kind == 6:
                if cnt[r] == 0 or not (v >= acc[r]):
                    acc[r] = v
            elif kind == 7:
                acc[r] += v * v * dt
            elif kind == 8:
                # written so that NaN is outside the band too
                if cnt[r] == 0 or not (abs(v) <= rc[r, 0]):
                    acc[r] = t
        cnt[r] += 1


@_helper(_nrt=False, forceinline=True)
def _record(glue, k, tk, tprev, xk, p, sig, dxs, g, rec, red):
    # save point k at time tk from the state xk: the rows in place when every column is
    # recorded, else the recorded columns gathered; then the reductions
    if rec.direct:
        X = rec.X
        for i in range(xk.size):
            X[k, i] = xk[i]
        _signals_row(glue, tk, xk, k, p, dxs, rec.S, g)
        if red.rk.size:
            _reduce(tk, tprev, xk, rec.S[k], glue.nsig, p, red)
        return
    if rec.store or red.rk.size:
        _glue(glue, SIGNALS, tk, xk, p, dxs, sig, g)
    if rec.store:
        X, S, ix, isg = rec.X, rec.S, rec.ix, rec.isg
        for j in range(ix.size):
            X[k, j] = xk[ix[j]]
        for j in range(isg.size):
            S[k, j] = sig[isg[j]]
    if red.rk.size:
        _reduce(tk, tprev, xk, sig, glue.nsig, p, red)


@_helper(forceinline=True)
def _pi_factor(err, errold, rejected, expo1, expo2):
    # PI step-size control (Gustafsson; Hairer-Wanner II, IV.2 (2.43)): the factor grows
    # with a falling error and is damped by the previous one, which keeps the step from
    # oscillating between acceptance and rejection near a kink
    e = err if err > 1e-10 else 1e-10
    fac = 0.9 * e ** (-expo1) * errold ** expo2
    if fac > 5.0:
        fac = 5.0
    elif fac < 0.2:
        fac = 0.2
    if rejected and fac > 1.0:
        fac = 1.0
    return fac


#: a step holding this many save points or more forms its interpolant's coefficients once
#: (nq x ns x nx sums) and evaluates them by Horner at each point (nq x nx); below it the
#: weights are formed per point ((ns + nx) x nq + ns x nx). Measured on Example 1 on the 1 ms
#: grid, alternated: dopri5 at rtol 1e-8 9.57 -> 7.82 ms, Rodas5P at rtol 1e-6 7.92 ->
#: 7.15 ms; on the 10 ms grid (2 to 8 points a step) unchanged within noise.
POLY_FROM = 3

#: forward-difference increment of the Rosenbrock Jacobian, sqrt(machine epsilon)
SQRT_EPS = 1.4901161193847656e-08


@_helper(_nrt=False, forceinline=True)
def _horner(Q, x, th, xk):
    # the dense output at theta = th from _interpolant's coefficients, into xk:
    # x + th (Q[0] + th (Q[1] + ...)), Horner over all states at once
    nq = Q.shape[0]
    nx = xk.size
    for i in range(nx):
        xk[i] = Q[nq - 1, i]
    for q in range(nq - 2, -1, -1):
        for i in range(nx):
            xk[i] = xk[i] * th + Q[q, i]
    for i in range(nx):
        xk[i] = x[i] + xk[i] * th


@_helper(_nrt=False, forceinline=True)
def _dense(th, x, K, P, scale, wts, xk):
    # the dense output at theta = th into xk, x + sum_s (scale sum_q P[s, q] th^(q+1)) K[s]
    # (tableaus.py): the weights per point, for a step with few save points
    ns = P.shape[0]
    nq = P.shape[1]
    for s in range(ns):
        w = 0.0
        pw = th
        for q in range(nq):
            w += P[s, q] * pw
            pw *= th
        wts[s] = w * scale
    for i in range(x.size):
        a_ = 0.0
        for s in range(ns):  # no test for zero weights: it measured slower
            a_ += wts[s] * K[s, i]
        xk[i] = x[i] + a_


#: a located sign change this close to an accepted step's end or start (as a fraction of
#: the step) is not retried. One at the start is where the step began (a state resting on
#: a switching surface: a projection's estimate on its set's edge while the update is
#: ~1e-15, which a retry of a few ulps could not move off it; without this rule such a state
#: took 15,000 retries of 6e-12 s each), so the test goes on from just past it. 1e-3 let
#: Example 2's dopri5 steps cross kinks up to 0.1 % into a step and cost one of 12 step
#: sequences 1.4e-4 in y (1e-6: within 1.6e-5; the bisection's resolution is 1e-7)
SWITCH_EDGE = 1e-6

#: the bisection on the dense output stops when the bracket is this fraction of the step:
#: a retried step ends at most this far past the crossing (its error from the kink is then
#: of the order of this fraction squared)
SWITCH_TOL = 1e-7


@_helper(_nrt=False, forceinline=True)
def _dense_at(th, x, K, P, scale, xk):
    # the dense output at theta = th into xk, x + scale sum_s K[s] sum_q P[s, q] th^(q+1)
    # (the save points' formula, tableaus.py), for the switch test
    ns = P.shape[0]
    nq = P.shape[1]
    for i in range(x.size):
        xk[i] = x[i]
    for s in range(ns):
        w = 0.0
        pw = th
        for q in range(nq):
            w += P[s, q] * pw
            pw *= th
        w *= scale
        for i in range(x.size):
            xk[i] += w * K[s, i]


@_helper(_nrt=False, forceinline=True)
def _sign_changed(g0, g, nsw):
    # a switching function on the other side of zero (> 0 or not: NaN counts as not)
    for i in range(nsw):
        if (g0[i] > 0.0) != (g[i] > 0.0):
            return True
    return False


@_helper(_nrt=False, forceinline=True)
def _switch_find(glue, m, pi, t, hh, t_last, x, xn, K, P, scale, p, sig, dxs, g0, g, xk):
    # the first sign change, against g0 (the values at the step's start), of a switching
    # function inside the accepted step [t, t + hh]: tested at the m interior points
    # pi[3:3 + m] (fractions of the step, simulate.switch_points) of the dense output and at
    # the end (xn, evaluated at t_last: the end, or the left limit of a time event there),
    # then located by bisection on the dense output. A change within SWITCH_EDGE of the
    # start is where the step began: g0 takes the values just past it and the test goes on
    # from there (at most nsw times). Returns (found, theta just past the change,
    # evaluations); when none is found g holds the end's values
    nsw = glue.nsw
    lo = 0.0
    nev = 0
    restarts = 0
    j = 1
    while j <= m + 1:
        if j == m + 1:
            th = 1.0
            _glue(glue, SWITCHES, t_last, xn, p, dxs, sig, g)
        else:
            th = pi[2 + j]
            _dense_at(th, x, K, P, scale, xk)
            _glue(glue, SWITCHES, min(t + th * hh, t_last), xk, p, dxs, sig, g)
        nev += 1
        if not _sign_changed(g0, g, nsw):
            lo = th
            j += 1
            continue
        hi = th
        while hi - lo > SWITCH_TOL:
            mid = 0.5 * (lo + hi)
            _dense_at(mid, x, K, P, scale, xk)
            # never past t_last: a step ending on a time event is evaluated at its left limit
            _glue(glue, SWITCHES, min(t + mid * hh, t_last), xk, p, dxs, sig, g)
            nev += 1
            if _sign_changed(g0, g, nsw):
                hi = mid
            else:
                lo = mid
        if hi > SWITCH_EDGE or restarts >= nsw:
            return True, hi, nev
        # at the step's start: the values just past it (g at hi) are the new reference
        _dense_at(hi, x, K, P, scale, xk)
        _glue(glue, SWITCHES, min(t + hi * hh, t_last), xk, p, dxs, sig, g0)
        nev += 1
        lo = hi
        restarts += 1
    return False, 1.0, nev


#: a run of this many consecutive located retries ends with a step accepted across its
#: change: a state resting on a switching surface (a projection's estimate on its set's
#: bound while its update is ~1e-10) changes sign by rounding at every step, and retrying
#: each time held the flexible joint at rtol 1e-8 to steps of 4e-9 s (3.4 million retries,
#: then the stall stop). Examples 1 and 2 locate at most 4 in a row (Rodas5P, Rodas4 and
#: dopri5 from 5 initial steps each)
SWITCH_ROW = 8


@_helper(_nrt=False, forceinline=True)
def _switch_step(glue, m, state, row, pi, t, hh, t_last, x, xn, K, P, scale, p, sig, dxs,
                 g0, g1, xk):
    # the switch test of an accepted adaptive step (see the module docstring). state: 0
    # test; 1 the located step's retry, not tested again. row: located retries in a row
    # (SWITCH_ROW). Returns (the fraction of the step to retry to, or -1.0 to accept it; the
    # next state; the next row; evaluations); on acceptance g0 holds the switching functions
    # at the step's end
    if state != 0:
        _glue(glue, SWITCHES, t_last, xn, p, dxs, sig, g0)
        return -1.0, 0, row, 1
    found, th, nev = _switch_find(glue, m, pi, t, hh, t_last, x, xn, K, P, scale, p, sig,
                                  dxs, g0, g1, xk)
    if not found:  # g1 holds the end's values
        for i in range(glue.nsw):
            g0[i] = g1[i]
        return -1.0, 0, 0, nev
    if (SWITCH_EDGE < th < 1.0 - SWITCH_EDGE and th * hh > 1e-12 * max(1.0, abs(t))
            and row < SWITCH_ROW):
        return th, 1, row + 1, nev
    # at the very start or end, or the end of a run of retries: accepted as it is
    _glue(glue, SWITCHES, t_last, xn, p, dxs, sig, g0)
    return -1.0, 0, 0, nev + 1


@_helper(_nrt=False, forceinline=True)
def _interpolant(tg, k, k1, t_new, P, K, Q, scale):
    # with POLY_FROM save points or more inside the step ending at t_new, the interpolant's
    # coefficients Q[q] = scale sum_s P[s, q] K[s] are formed once (True) and each point
    # costs nq x nx (Horner) instead of (ns + nx) x nq + ns x nx
    nin = 0
    while nin < POLY_FROM and k + 1 + nin <= k1 and tg[k + 1 + nin] < t_new:
        nin += 1
    if nin < POLY_FROM:
        return False
    for q in range(Q.shape[0]):
        for i in range(Q.shape[1]):
            a_ = 0.0
            for s in range(K.shape[0]):
                a_ += P[s, q] * K[s, i]
            Q[q, i] = a_ * scale
    return True


@_helper(_nrt=False, forceinline=True)
def _finish(stats, nsteps, nfev, nrej, njev, h, t_fail, i_fail, k, status, t, ks, ke, errold,
            rejected, nswev, nloc, swstate, swrow):
    # the call's counts and the stepping state that carries over a pause
    stats[STEPS] += nsteps
    stats[RHS_EVALUATIONS] += nfev
    stats[REJECTED] += nrej
    stats[JACOBIANS] += njev
    stats[SWITCH_EVALUATIONS] += nswev
    stats[SWITCHES_LOCATED] += nloc
    stats[LAST_STEP] = h
    stats[T_FAIL] = t_fail
    stats[I_FAIL] = i_fail
    stats[K_SAVED] = k
    stats[STATUS] = status
    stats[T_NOW] = t
    stats[NEXT_SAMPLE] = ks
    stats[NEXT_EVENT] = ke
    stats[ERR_OLD] = errold
    stats[LAST_REJECTED] = 1.0 if rejected else 0.0
    stats[SWITCH_STATE] = swstate
    stats[SWITCH_RUN] = swrow


def lu_source(n: int) -> tuple[dict, str]:
    """The LU callback for ``n x n`` matrices, ``lu(mode, M, piv, b)`` over pointers (see
    :func:`_call_lu`) with the size a constant (``sim/_lu_template.py``): ``(imports,
    body)`` for ``codegen.load_callback``, compiled once per size and cached (every loop
    with ``n`` states shares it)."""
    from importlib import resources

    text = resources.files("adaptctl.sim").joinpath("_lu_template.py").read_text()
    return {}, f"N = {int(n)}\n\n" + text


#: The LU callback's C signature: ``int64 lu(int64 mode, double *M, int64 *piv, double *b)``.
LU_SIGNATURE = types.int64(types.int64, _F64P, types.CPointer(types.int64), _F64P)


# ------------------------------------------------------------------ the loop


#: The driver's scratch arrays, allocated once a call by :func:`_segment` (see there).
Work = namedtuple("Work", "K xs xn xk dxs wts Q sig g0 g1 J W piv f0 ft rhs")


@_compiled(nogil=True)
def _segment(t, x, h, tg, k, k1, p, bounds, method, glue, tol, rec, red, stats, call_steps,
             save_first):
    """Integrate from ``t`` (between ``tg[k]`` and ``tg[k + 1]``) towards ``tg[k1]``.

    nogil: the batch runner's threads run compiled loops in parallel (``sim/batch.py``).
    Returns the status; the end point and the counts are in ``stats``.

    It allocates the scratch arrays and hands them to :func:`_integrate`, which is compiled
    without numba's runtime: there no array, view or tuple of arrays passed to a helper
    costs a reference count (written out in the former driver, a called helper with a
    dozen arrays measured 1.3 ms of a 4 ms run).
    """
    nx = x.size
    ns = method.B.size
    nj = nx if (method.kind == ADAPTIVE_ROSENBROCK or method.kind == FIXED_ROSENBROCK) else 0
    work = Work(np.empty((ns, nx)), np.empty(nx), np.empty(nx), np.empty(nx), np.empty(nx),
                np.empty(ns), np.empty((method.P.shape[1], nx)), np.empty(glue.nsig),
                np.zeros(glue.nsw + 1), np.zeros(glue.nsw + 1), np.empty((nj, nj)),
                np.empty((nj, nj)), np.empty(nj, dtype=np.int64), np.empty(nj), np.empty(nj),
                np.empty(nx))
    return _integrate(t, x, h, tg, k, k1, p, bounds, method, glue, tol, rec, red, stats,
                      call_steps, save_first, work)


@_helper(_nrt=False)
def _integrate(t, x, h, tg, k, k1, p, bounds, method, glue, tol, rec, red, stats,
               call_steps, save_first, work):
    # the loop of _segment, over its scratch arrays
    A, B, C, E, P, G, Dt = method.A, method.B, method.C, method.E, method.P, method.G, method.Dt
    kind = method.kind
    pi = method.pi
    fixed = kind == FIXED_EXPLICIT or kind == FIXED_ROSENBROCK
    ros = kind == ADAPTIVE_ROSENBROCK or kind == FIXED_ROSENBROCK
    rtol, atol, hmax = tol.rtol, tol.atol, tol.hmax
    nx = x.size
    ns = B.size
    K, xs, xn, xk, dxs, wts, Q = work.K, work.xs, work.xn, work.xk, work.dxs, work.wts, work.Q
    nq = P.shape[1]
    sig = work.sig
    scale = 1.0 if ros else 0.0  # the dense output's scale: 1 (Rosenbrock), else h
    keep = rec.store or red.rk.size > 0  # a save point records or reduces something
    nsteps = 0
    nfev = 0
    nrej = 0
    njev = 0
    have_k0 = False
    status = DONE
    t_fail = 0.0
    i_fail = -1
    steps_left = tol.max_steps - int(stats[STEPS])  # of the run's budget
    # PI step-size control exponents (tableaus.py): fac = 0.9 err^-pi[0] errold^pi[1]
    expo1 = pi[0]
    expo2 = pi[1]
    errold = stats[ERR_OLD] if stats[ERR_OLD] > 0.0 else 1e-4  # carried over pauses
    rejected = stats[LAST_REJECTED] != 0.0
    # the switch test: m = pi[2] interior points pi[3:3 + m], -1 (or nsw = 0): none
    msw = int(pi[2]) if (glue.nsw > 0 and not fixed) else -1
    # the switching functions at the step's start (zeros: an entry a kernel leaves unwritten
    # never changes sign); one entry more than nsw, so that a loop without any has a buffer
    g0 = work.g0
    g1 = work.g1
    nswev = 0
    nloc = 0
    swstate = int(stats[SWITCH_STATE])
    swrow = int(stats[SWITCH_RUN])
    # declared time events ke / erate (erate = 0: none), the next index kept in stats
    erate = _event_rate(glue, p)
    ke = int(stats[NEXT_EVENT])
    if erate > 0.0 and ke < 1:
        ke = int(math.floor(t * erate + 1e-8)) + 1
    # sampling instants t0s + ks Ts (ts_index >= 0 only)
    ts_index = glue.ts_index
    Ts = p[ts_index] if ts_index >= 0 else 0.0
    t0s = tg[0]
    ks = int(stats[NEXT_SAMPLE])
    if ts_index >= 0 and not (Ts > 0.0):
        status = BAD_PERIOD  # simulate refuses this before the run; never loop on it here
    else:
        ks = _take_samples(glue, t, x, p, dxs, sig, g0, t0s, Ts, ks)  # before saving t_0
    if save_first:  # the initial point, recorded like every other save point
        _record(glue, k, t, t, x, p, sig, dxs, g1, rec, red)
    if msw >= 0:  # not counted: the count would depend on where a run paused
        _glue(glue, SWITCHES, t, x, p, dxs, sig, g0)
    # Rosenbrock: the Jacobian J and df/dt by forward differences at a step's start, kept
    # over rejections, and W = I / (h gamma) - J factorised (Hairer-Wanner II, IV.7)
    J, W, piv, f0, ft, rhs = work.J, work.W, work.piv, work.f0, work.ft, work.rhs
    have_jac = False
    t_stop = tg[k1]
    # a fixed-step piece: from t_start to t_piece (the next save time, or a sampling
    # instant before it) in nsub equal steps hp; j_sub of them taken
    t_start = t
    t_piece = t
    piece_sample = False
    nsub = 0
    j_sub = 0
    hp = h
    while k < k1 and status == DONE:
        # ---- the step [t, t_end]
        if fixed:
            if j_sub == nsub:  # a new piece
                t_start = t
                t_piece, piece_sample = _sample_stop(t, tg[k + 1], t0s, Ts, ks, ts_index)
                span = t_piece - t_start
                nsub = int(math.ceil(span / h - 1e-9))
                if nsub < 1:
                    nsub = 1
                hp = span / nsub
                j_sub = 0
            hh = hp
            hit = j_sub == nsub - 1
            t_end = t_piece if hit else t_start + (j_sub + 1) * hp
            at_sample = piece_sample
            at_event = False  # fixed steps do not stop on time events
        else:
            if h > hmax:
                h = hmax
            # a step ends on the chunk's end, a sampling instant or a time event, never beyond
            t_lim, at_sample = _sample_stop(t, t_stop, t0s, Ts, ks, ts_index)
            t_lim, at_sample, at_event = _event_stop(t_lim, at_sample, erate, ke)
            # t + h can round onto t_lim although h < t_lim - t: that step is the hit (else
            # it ended on a sampling instant without its sample calls, and the next step had
            # length 0: "step size underflow", khalil-ex1-known-c at Ts = 1e-3, t = 0.009)
            hit = h >= t_lim - t or t + h >= t_lim
            hh = t_lim - t if hit else h
            t_end = t_lim if hit else t + hh
        event_now = at_event and hit
        t_cap = t_end - EVENT_LEFT / erate if event_now else t_end
        if not ros:
            scale = hh
        # ---- the stages, the new point xn and the error estimate err
        if not ros:
            if fixed or not have_k0:
                _deriv(glue, t, x, p, K[0], sig, g1, False)
                nfev += 1
                have_k0 = True
            for s in range(1, ns):
                for i in range(nx):
                    xs[i] = x[i]
                for r in range(s):  # stage by stage: the same sums per entry, zeros skipped
                    a = hh * A[s, r]
                    if A[s, r] != 0.0:
                        for i in range(nx):
                            xs[i] += a * K[r, i]
                ts_ = t + C[s] * hh
                if not fixed:
                    # the FSAL stage is evaluated exactly where the step ends, (t_end, xs):
                    # on resumption after a pause f(t, x) is then recomputed bit for bit
                    if s == ns - 1:
                        ts_ = t_end
                    if ts_ >= t_cap:
                        ts_ = t_cap
                _deriv(glue, ts_, xs, p, K[s], sig, g1, False)
            nfev += ns - 1
            err = 0.0
            if fixed:
                for i in range(nx):
                    acc_ = 0.0
                    for s in range(ns):
                        acc_ += B[s] * K[s, i]
                    xn[i] = x[i] + hh * acc_
            else:
                for i in range(nx):
                    eacc = 0.0
                    for s in range(ns):
                        eacc += E[s] * K[s, i]
                    xn[i] = xs[i]  # FSAL: the last stage's point is the new solution
                    ax = abs(x[i])
                    axn = abs(xn[i])
                    sc = atol + rtol * (ax if ax > axn else axn)
                    err += (hh * eacc / sc) ** 2
                err = math.sqrt(err / nx)
        else:
            if not have_jac:
                # forward differences, one evaluation a column, the calls that read no state
                # not run again (JAC: they have the base evaluation's values at this t).
                # Re-running only the calls each column changes was measured and dropped:
                # Example 1's columns still run the controller and the projection law, most
                # of an evaluation (608 against 603 ns a Jacobian)
                _deriv(glue, t, x, p, f0, sig, g1, False)
                for j in range(nx):
                    xj = x[j]
                    dj = SQRT_EPS * (abs(xj) if abs(xj) > 1.0 else 1.0)
                    x[j] = xj + dj
                    # 1 / the increment actually represented: multiplications below, as in
                    # _lu_solve (divisions there and here cost 13 % of the steps, measured)
                    dj = 1.0 / (x[j] - xj)
                    _deriv(glue, t, x, p, rhs, sig, g1, True)
                    x[j] = xj
                    for i in range(nx):
                        J[i, j] = (rhs[i] - f0[i]) * dj
                dt_ = SQRT_EPS * (abs(t) if abs(t) > 1.0 else 1.0)
                _deriv(glue, t + dt_, x, p, rhs, sig, g1, False)
                dt_ = 1.0 / dt_
                for i in range(nx):
                    ft[i] = (rhs[i] - f0[i]) * dt_
                nfev += nx + 2
                njev += 1
                have_jac = True
            ginv = 1.0 / (hh * method.gamma)
            for i in range(nx):
                for j in range(nx):
                    W[i, j] = -J[i, j]
                W[i, i] += ginv
            err = math.inf
            if _call_lu(glue.lu, 0, W, piv, rhs) != 0:
                for s in range(ns):
                    if s == 0:
                        for i in range(nx):
                            rhs[i] = f0[i]
                    else:
                        for i in range(nx):
                            xs[i] = x[i]
                        for r in range(s):
                            a = A[s, r]
                            if a != 0.0:
                                for i in range(nx):
                                    xs[i] += a * K[r, i]
                        ts_ = t + C[s] * hh
                        _deriv(glue, ts_ if ts_ < t_cap else t_cap, xs, p, rhs, sig, g1,
                               False)
                    for r in range(s):
                        gg = G[s, r]
                        if gg != 0.0:
                            gg = gg / hh
                            for i in range(nx):
                                rhs[i] += gg * K[r, i]
                    if Dt[s] != 0.0:
                        dd = hh * Dt[s]
                        for i in range(nx):
                            rhs[i] += dd * ft[i]
                    _call_lu(glue.lu, 1, W, piv, rhs)
                    for i in range(nx):
                        K[s, i] = rhs[i]
                nfev += ns - 1
                err = 0.0
                for i in range(nx):
                    acc_ = 0.0
                    eacc = 0.0
                    for s in range(ns):
                        acc_ += B[s] * K[s, i]
                        eacc += E[s] * K[s, i]
                    xn[i] = x[i] + acc_
                    ax = abs(x[i])
                    axn = abs(xn[i])
                    sc = atol + rtol * (ax if ax > axn else axn)
                    err += (eacc / sc) ** 2
                err = math.sqrt(err / nx)
                if fixed and math.isfinite(err):
                    err = 0.0
        # ---- accept or reject
        if err <= 1.0:
            bad = _first_bad(xn, bounds)
            if bad >= 0:
                status = NONFINITE if not math.isfinite(xn[bad]) else BOUND
                t_fail = t_end if kind == FIXED_EXPLICIT else t + hh
                i_fail = bad
                break
            if msw >= 0:  # the switch test (see the module docstring)
                th_sw, swstate, swrow, nev = _switch_step(glue, msw, swstate, swrow, pi, t, hh,
                                                          t_cap, x, xn, K, P, scale, p, sig,
                                                          dxs, g0, g1, xk)
                nswev += nev
                if th_sw > 0.0:  # retried up to just past the change, J and f(t, x) kept
                    h = th_sw * hh
                    nloc += 1
                    continue
            t_new = t_end
            sample_now = at_sample and hit
            t_dense = t_new - _sample_tol(t_new, Ts) if sample_now else t_new
            # the save points inside the accepted step [t, t_new] from the dense output,
            # x(t + th hh) = x + scale sum_s K[s] sum_q P[s, q] th^(q+1) (tableaus.py), or
            # the new point itself (every fixed step ends on its save time); a save time on a
            # sampling instant is recorded after the update, below
            poly = keep and not fixed and _interpolant(tg, k, k1, t_new, P, K, Q, scale)
            while k < k1 and (tg[k + 1] < t_dense if sample_now else tg[k + 1] <= t_new):
                if not keep:  # nothing recorded or reduced: no work here
                    k += 1
                    continue
                # into the scratch xk (a view X[k + 1] costs its reference count here)
                if tg[k + 1] == t_new:
                    for i in range(nx):
                        xk[i] = xn[i]
                elif poly:
                    _horner(Q, x, (tg[k + 1] - t) / hh, xk)
                else:
                    _dense((tg[k + 1] - t) / hh, x, K, P, scale, wts, xk)
                k += 1
                _record(glue, k, tg[k], tg[k - 1], xk, p, sig, dxs, g1, rec, red)
            for i in range(nx):
                x[i] = xn[i]
            if not ros and not fixed:
                for i in range(nx):
                    K[0, i] = K[ns - 1, i]  # FSAL
            t = t_new
            have_jac = False
            if fixed:
                j_sub += 1
            if event_now:  # the input jumped: f(t, x) is computed afresh, right limit
                while ke / erate <= t + 1e-9 / erate:
                    ke += 1
                have_k0 = False
            if sample_now:
                ks = _take_samples(glue, t, x, p, dxs, sig, g1, t0s, Ts, ks)
                have_k0 = False  # the state jumped: f(t, x) is computed afresh
                while k < k1 and tg[k + 1] <= t + _sample_tol(t, Ts):
                    k += 1
                    _record(glue, k, tg[k], tg[k - 1], x, p, sig, dxs, g1, rec, red)
            if msw >= 0 and (event_now or sample_now):  # the switching functions jumped
                _glue(glue, SWITCHES, t, x, p, dxs, sig, g0)
                nswev += 1
            nsteps += 1
            if not fixed:
                fac = _pi_factor(err, errold, rejected, expo1, expo2)
                errold = err if err > 1e-4 else 1e-4
                rejected = False
                if hit:
                    h = h * fac if fac < 1.0 else h
                else:
                    h = hh * fac
            if nsteps >= steps_left:
                status = BUDGET
                t_fail = t
            elif fixed:  # fixed steps pause only on a save point (the piece is not carried)
                if j_sub == nsub and t_piece == tg[k] and nsteps >= call_steps and k < k1:
                    status = PAUSED
            elif nsteps + nrej >= call_steps and k < k1:
                status = PAUSED
        else:
            if fixed:  # a fixed step that failed to solve: nothing to retry with
                status = NONFINITE
                t_fail = t + hh
                i_fail = 0
                break
            nrej += 1
            rejected = True
            # NaN error estimates shrink the step hard
            fac = 0.9 * err ** (-1.0 / method.order) if math.isfinite(err) else 0.2
            if fac < 0.2:
                fac = 0.2
            h = hh * fac
            if h < 1e-14 * max(1.0, abs(t)):
                status = UNDERFLOW
                t_fail = t
            elif nsteps + nrej >= call_steps:
                status = PAUSED
    _finish(stats, nsteps, nfev, nrej, njev, h, t_fail, i_fail, k, status, t, ks, ke, errold,
            rejected, nswev, nloc, swstate, swrow)
    return status


@_compiled(nogil=True)
def _batch(runs, P, X0, H0, tg, bounds, method, glue, tol, red, ACC, CNT, FINAL, STATS,
           call_steps, chunk):
    """The batch runner's compiled loop over runs (``sim/batch.py``).

    Each run of ``runs`` integrates the whole horizon in calls of ``chunk`` save points,
    summary only (no trajectory: the reductions into ``ACC[i]``, ``CNT[i]``, the final state
    into ``FINAL[i]`` and the stats into ``STATS[i]``), which removes the Python round trip
    of every run (measured: about 0.8 ms a run, half of a short run's time). A run that
    needs more than ``call_steps`` attempts in one call pauses and is left to the caller,
    which runs it again on the checked path (stall detection, wall-time budget). Results
    equal a run through ``simulate`` bit for bit: the driver's results do not depend on
    where a run paused. ``red`` holds the reductions' specification; its accumulators are
    replaced by each run's rows.
    """
    # typed, not literal, constants: a literal (Literal[bool](False)) would compile a
    # second specialization of the whole driver
    rec = Record(np.full((1, 0), np.nan), np.full((1, 0), np.nan), np.zeros(0, dtype=np.int64),
                 np.zeros(0, dtype=np.int64), np.bool_(False), np.bool_(False))
    adaptive = method.kind == ADAPTIVE_EXPLICIT or method.kind == ADAPTIVE_ROSENBROCK
    for ii in range(runs.size):
        i = runs[ii]
        x = X0[i].copy()
        red_i = Reductions(red.rk, red.ra, red.rb, red.rt0, red.rt1, red.rc, ACC[i], CNT[i])
        n = tg.size
        k = np.int64(0)
        t = tg[0]
        h = H0[i]
        first = np.bool_(True)
        while k < n - 1:  # the targets of simulate(): every chunk save points
            k1 = min(n - 1, (k // chunk + 1) * chunk)
            status = _segment(t, x, h, tg, k, k1, P[i], bounds, method, glue, tol, rec, red_i,
                              STATS[i], call_steps, first)
            first = np.bool_(False)
            k = np.int64(STATS[i, K_SAVED])
            t = STATS[i, T_NOW]
            h = STATS[i, LAST_STEP] if adaptive else H0[i]
            if status != DONE:
                break  # stopped, or paused: the caller runs it again, checked
        for j in range(x.size):
            FINAL[i, j] = x[j]
