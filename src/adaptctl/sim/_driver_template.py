# ruff: noqa: F821
# Driver template: appended verbatim to every generated closed-loop module, after the
# glue functions ``_eval(t, x, p, dx, sig)`` (every call; for dynamics() and the sample
# instants), ``_signals`` (every signal, not the calls writing only dx; at save points:
# Example 1's 65 -> 49 ns a point) and ``_deriv`` (only what dx depends on; used in the
# stages; with its last argument ``jac`` true, a Jacobian column at the time of the
# evaluation just before it: the calls that read no state are not run again) and the
# constants ``NSIG`` and ``NX`` (the state's size; the Rosenbrock branch and its LU loop
# over it, and a constant trip count lets LLVM unroll the 8 x 8 factorisation
# and the solves: Example 1's Rodas4 steps 2.95 -> 2.48 ms a run, alternated; the explicit
# branch gained nothing from it). It is
# the one loop that owns stepping, saving, reductions and stop conditions (cf. diffrax
# ``_integrate.py``).
# It is not imported on its own.
#
# The stage loop is written out in both the fixed-step and the adaptive branch on purpose:
# factoring it into a helper (even with inline='always') measured 21 ms instead of 17.6 ms
# for Example 1's 50 s run.
#
# The small helpers below are ordinary calls, not numba's IR-level inline='always': LLVM
# inlines them anyway when it optimises the linked module, and numba's inlining copies and
# re-types their IR at every call site. Measured on Example 1 (alternating the two): the
# first compile of a loop 16.3 s -> 13.0 s, warm runs unchanged (dopri5 3.4-3.5 ms against
# 3.8 ms, RK4 23.6 against 28.2 ms, Rodas4 4.6-4.8 against 4.7-5.1 ms).
#
# A call integrates from the current time ``t`` (between save points ``tg[k]`` and
# ``tg[k + 1]``) towards ``tg[k1]`` and returns early after ``call_steps`` step attempts
# (status 5, "paused"), so that the Python caller regains control often enough to show
# progress and to honour Ctrl-C even when the steps collapse. The fixed-step branch pauses
# only at save points and the adaptive one recomputes f(t, x) on resumption, which equals
# bit for bit the FSAL stage it would have reused (that stage is evaluated at the step's
# end point itself); the PI controller's memory is carried in ``stats``: results do not
# depend on where a run paused.
#
# Status codes written to stats[7]: 0 done, 1 non-finite state, 2 state bound exceeded,
# 3 step size underflow, 4 step budget exhausted, 5 paused, 6 sampling period Ts <= 0.
#
# ``kind``: 0 fixed-step explicit, 1 adaptive explicit, 2 adaptive Rosenbrock, 3 fixed-step
# Rosenbrock (tableaus.py). ``order`` is the error estimator's order + 1, ``pi`` the two PI
# exponents; adaptive steps never exceed ``hmax``.
#
# stats layout (STATS_SIZE = 20): [0 steps, 1 rhs evaluations (Jacobians included),
#   2 rejected steps, 3 last step, 4 t at failure, 5 index of failing state, 6 last grid
#   index saved, 7 status, 8 current t, 9 index of the next sampling instant, 10 Jacobians,
#   11 previous error (PI control), 12 last step rejected, 13 index of the next time
#   event (TimeEvents), 14 switching-function evaluations, 15 located switches, 16 the
#   switch test's state and 17 its run of retries (_switch_step), 18-19 spare]; 9, 11, 12,
#   13, 16 and 17 carry the stepping state over pauses, so results do not depend on where a
#   run paused.
#
# Switching functions (the glue's NSW > 0 and pi[2] = m >= 0; contract item 14): every
# accepted adaptive step is tested for a sign change of a switching function at m interior
# points of its dense output (pi[3:3 + m], where the method's stages leave gaps) and at its
# end (_switch_find); the first change is located by
# bisection on the dense output and the step retried up to just past it (the Jacobian and
# the first stage kept), so that no step integrates across a kink of the vector field and
# no short excursion (a pulse of the regressor between two stages) is stepped over unseen.
# The retry is not tested again, a run of SWITCH_ROW retries in a row ends with a step
# accepted across its change (a state resting on a surface), and the step after a retry is
# the PI controller's (raising it to the full attempt's proposal, which crossed the kink,
# measured worse: on Example 2 one of 12 dopri5 step sequences off by 5.6e-5 against
# 1.3e-6). With NSW = 0 (a constant) all of this folds away.
#
# Sampled data (the glue's TS_INDEX >= 0, Ts = p[TS_INDEX]): no step crosses a sampling
# instant t_0 + k Ts (t_0 = tg[0]); steps stop exactly on it, the glue's _update runs the
# sample calls there, and integration restarts from the updated state (the adaptive branch
# recomputes its first stage). The sample at t_0 is taken before the first save point is
# recorded, and a save time that is a sampling instant records the state after the update.
# The instants are t_0 + k Ts with k kept in stats[9], never accumulated sums, so they do
# not drift and do not depend on where a run paused. With TS_INDEX = -1 (a constant) the
# helpers below fold away and the arithmetic is that of a loop without sampling.
#
# Recording: at save point k the state columns ``ix`` and signal columns ``isg`` go to
# X[k], S[k] (when ``store``); with ``direct`` (every column, in layout order) the rows are
# written in place instead of gathered (measured: the gather cost 0.6 ms of a 2 ms run). Reductions r (kinds: 0 max |a - b|, 1 sum (a - b)^2 (the
# mean square is acc / cnt), 2 final a - b, 3 time with a != b, 4 integral |a - b| dt,
# 5 max (a - b), 6 min (a - b), 7 integral (a - b)^2 dt, 8 the last save time with
# |a - b| > rc[r, 0] (the window's first save time if none)) run over the save points with
# rt0[r] <= t <= rt1[r]; b includes the constant offset rc[r, 1] (a - b - offset is reduced);
# column indices below nx are states, nx + j is signal j, nx + NSIG + i is the parameter
# p[i] (so a true parameter set per run is read from the run's own p); rb[r] < 0 means b = 0.


@njit(cache=True, error_model='numpy')
def _sample_tol(t, Ts):
    # a sampling instant this close to a stop (a save time, a chunk's end) is that stop: the
    # two are computed as t0 + k dt_save and t0 + j Ts and may differ by a few ulps
    return 1e-9 * Ts + 4e-16 * abs(t)


@njit(cache=True, error_model='numpy')
def _sample_stop(t, t_end, t0, Ts, ks):
    # where a step starting at t must stop on its way to t_end, and whether the sample calls
    # run there: the next sampling instant t0 + ks Ts if it comes first (one within
    # tolerance of t_end is t_end)
    if TS_INDEX < 0:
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


@njit(cache=True, error_model='numpy')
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


@njit(cache=True, error_model='numpy')
def _take_samples(t, x, p, sig, t0, Ts, ks):
    # run the sample calls for the sampling instant at t (and any missed before it, within
    # tolerance); returns the index of the next instant
    if TS_INDEX >= 0:
        while t0 + ks * Ts <= t + _sample_tol(t, Ts):
            _update(t, x, p, sig)
            ks += 1
    return ks


@njit(cache=True, error_model='numpy')
def _record(k, tk, tprev, xk, p, sig, dxs, X, S, ix, isg, store, direct, rk, ra, rb, rt0, rt1, rc,
            acc, cnt):
    # save point k at time tk from the state xk (the rows in place when every column is
    # recorded, as in the fixed-step branch)
    if direct:
        for i in range(xk.size):
            X[k, i] = xk[i]
        _signals_row(tk, xk, k, p, dxs, S)
        if rk.size:
            _reduce(tk, tprev, xk, S[k], p, rk, ra, rb, rt0, rt1, rc, acc, cnt)
    else:
        _save(k, tk, tprev, xk, p, sig, dxs, X, S, ix, isg, store, rk, ra, rb, rt0, rt1, rc, acc,
              cnt)


@njit(cache=True, error_model='numpy')
def _eval_at(t, x, p, sig):
    dx = np.empty(x.size)
    _eval(t, x, p, dx, sig)
    return dx


@njit(cache=True, error_model='numpy')
def _first_bad(xn, bounds):
    for i in range(xn.size):
        # written so that NaN fails the test too
        if not (abs(xn[i]) <= bounds[i]):
            return i
    return -1


@njit(cache=True, error_model='numpy')
def _reduce(t, tprev, xk, sig, p, rk, ra, rb, rt0, rt1, rc, acc, cnt):
    # The column lookups are written out rather than called: a call that passes the three
    # arrays costs their reference counts (atomic NRT operations) unless LLVM inlines it,
    # and measured on 12 reductions x 50,000 save points a called lookup took 16 ms against
    # 1.5 ms written out (Example 1, 1 ms grid: 36 ms a run against 17 ms without
    # reductions).
    nx = xk.size
    for r in range(rk.size):
        if not (t >= rt0[r] and t <= rt1[r]):
            continue
        c = ra[r]
        if c < nx:
            va = xk[c]
        elif c < nx + NSIG:
            va = sig[c - nx]
        else:
            va = p[c - nx - NSIG]
        vb = rc[r, 1]
        c = rb[r]
        if c >= 0:
            if c < nx:
                vb += xk[c]
            elif c < nx + NSIG:
                vb += sig[c - nx]
            else:
                vb += p[c - nx - NSIG]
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


@njit(cache=True, error_model='numpy')
def _save(k, t, tprev, xk, p, sig, dxs, X, S, ix, isg, store, rk, ra, rb, rt0, rt1, rc, acc, cnt):
    # a save point when only some columns are recorded (or none): gather them. Written out
    # at the save points inside the steps' loops: a call passing these ~12 arrays costs their
    # reference counts (atomic NRT operations) at every save point
    _signals(t, xk, p, dxs, sig)
    if store:
        for j in range(ix.size):
            X[k, j] = xk[ix[j]]
        for j in range(isg.size):
            S[k, j] = sig[isg[j]]
    if rk.size:
        _reduce(t, tprev, xk, sig, p, rk, ra, rb, rt0, rt1, rc, acc, cnt)


@njit(cache=True, error_model='numpy')
def _lu_factor(M, piv):
    # LU with partial pivoting, in place (LAPACK getrf's convention: whole rows swapped).
    # Hand-written because numba's np.linalg.solve factorises and allocates at every call,
    # while a Rosenbrock step solves s times with one small matrix inside a nogil loop.
    # U's diagonal is stored as its reciprocals (_lu_solve multiplies by them).
    n = NX  # M is NX x NX: a constant size lets LLVM unroll the loops (below)
    for kk in range(n):
        imax = kk
        vmax = abs(M[kk, kk])
        for i in range(kk + 1, n):
            if abs(M[i, kk]) > vmax:
                vmax = abs(M[i, kk])
                imax = i
        piv[kk] = imax
        if not (vmax > 0.0 and vmax < math.inf):
            return False
        if imax != kk:
            for j in range(n):
                tmp = M[kk, j]
                M[kk, j] = M[imax, j]
                M[imax, j] = tmp
        inv = 1.0 / M[kk, kk]
        M[kk, kk] = inv  # the reciprocal pivot, for _lu_solve's multiplications
        for i in range(kk + 1, n):
            lik = M[i, kk] * inv
            M[i, kk] = lik
            if lik != 0.0:
                for j in range(kk + 1, n):
                    M[i, j] -= lik * M[kk, j]
    return True


@njit(cache=True, error_model='numpy')
def _lu_solve(M, piv, b):
    # solves M0 z = b in place, M holding _lu_factor's factors of M0 (reciprocal pivots on
    # its diagonal)
    n = NX
    for kk in range(n):
        ip = piv[kk]
        if ip != kk:
            tmp = b[kk]
            b[kk] = b[ip]
            b[ip] = tmp
    # column-oriented substitutions: the updates of the rows below (above) b[j] are
    # independent of each other, where the row-oriented dot products were one dependent
    # chain per row (latency-bound: 61 against 39 ns a solve, measured)
    for j in range(n):
        bj = b[j]
        for i in range(j + 1, n):
            b[i] -= M[i, j] * bj
    for j in range(n - 1, -1, -1):
        bj = b[j] * M[j, j]
        b[j] = bj
        for i in range(j):
            b[i] -= M[i, j] * bj


@njit(cache=True, error_model='numpy')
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


@njit(cache=True, _nrt=False, error_model='numpy')
def _signals_row(t, x, k, p, dx, S):
    # the signals at state x into row k of S: without the runtime (as the glue) the view
    # S[k] costs no reference count, which at every save point measured about 4 % of
    # Example 1's run (with the Horner loop below, 1.74 -> 1.65 ms)
    _signals(t, x, p, dx, S[k])


@njit(cache=True, _nrt=False, error_model='numpy')
def _horner(Q, x, th, xk):
    # the dense output at theta = th from _interpolant's coefficients, into xk:
    # x + th (Q[0] + th (Q[1] + ...)), Horner over all states at once (the inner loops run
    # over the NX states); a function of four arrays, inlined, costs nothing over the
    # loops written out (the save-point loop itself stays written out, see its comment)
    nq = Q.shape[0]
    for i in range(NX):
        xk[i] = Q[nq - 1, i]
    for q in range(nq - 2, -1, -1):
        for i in range(NX):
            xk[i] = xk[i] * th + Q[q, i]
    for i in range(NX):
        xk[i] = x[i] + xk[i] * th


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


@njit(cache=True, _nrt=False, error_model='numpy')
def _dense_at(th, x, K, P, scale, xk):
    # the dense output at theta = th into xk, x + scale sum_s K[s] sum_q P[s, q] th^(q+1)
    # (the save points' formula, tableaus.py), for the switch test
    ns = P.shape[0]
    nq = P.shape[1]
    for i in range(NX):
        xk[i] = x[i]
    for s in range(ns):
        w = 0.0
        pw = th
        for q in range(nq):
            w += P[s, q] * pw
            pw *= th
        w *= scale
        for i in range(NX):
            xk[i] += w * K[s, i]


@njit(cache=True, _nrt=False, error_model='numpy')
def _sign_changed(g0, g):
    # a switching function on the other side of zero (> 0 or not: NaN counts as not)
    for i in range(NSW):
        if (g0[i] > 0.0) != (g[i] > 0.0):
            return True
    return False


@njit(cache=True, _nrt=False, error_model='numpy')
def _switch_find(m, pi, t, hh, t_last, x, xn, K, P, scale, p, sig, dxs, g0, g, xk):
    # the first sign change, against g0 (the values at the step's start), of a switching
    # function inside the accepted step [t, t + hh]: tested at the m interior points
    # pi[3:3 + m] (fractions of the step, simulate.switch_points) of the dense output and at
    # the end (xn, evaluated at t_last: the end, or the left limit of a
    # time event there), then located by bisection on the dense output. A change within
    # SWITCH_EDGE of the start is where the step began: g0 takes the values just past it and
    # the test goes on from there (at most NSW times). Returns (found, theta just past the
    # change, evaluations); when none is found g holds the end's values
    lo = 0.0
    nev = 0
    restarts = 0
    j = 1
    while j <= m + 1:
        if j == m + 1:
            th = 1.0
            _switches(t_last, xn, p, dxs, sig, g)
        else:
            th = pi[2 + j]
            _dense_at(th, x, K, P, scale, xk)
            _switches(min(t + th * hh, t_last), xk, p, dxs, sig, g)
        nev += 1
        if not _sign_changed(g0, g):
            lo = th
            j += 1
            continue
        hi = th
        while hi - lo > SWITCH_TOL:
            mid = 0.5 * (lo + hi)
            _dense_at(mid, x, K, P, scale, xk)
            # never past t_last: a step ending on a time event is evaluated at its left limit
            _switches(min(t + mid * hh, t_last), xk, p, dxs, sig, g)
            nev += 1
            if _sign_changed(g0, g):
                hi = mid
            else:
                lo = mid
        if hi > SWITCH_EDGE or restarts >= NSW:
            return True, hi, nev
        # at the step's start: the values just past it (g at hi) are the new reference
        _dense_at(hi, x, K, P, scale, xk)
        _switches(min(t + hi * hh, t_last), xk, p, dxs, sig, g0)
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


@njit(cache=True, _nrt=False, error_model='numpy')
def _switch_step(m, state, row, pi, t, hh, t_last, x, xn, K, P, scale, p, sig, dxs, g0, g1,
                 xk):
    # the switch test of an accepted adaptive step (see the header), for both adaptive
    # branches. state: 0 test; 1 the located step's retry, not tested again. row: located
    # retries in a row (SWITCH_ROW). Returns (the fraction of the step to retry to, or -1.0
    # to accept it; the next state; the next row; evaluations); on acceptance g0 holds the
    # switching functions at the step's end
    if state != 0:
        _switches(t_last, xn, p, dxs, sig, g0)
        return -1.0, 0, row, 1
    found, th, nev = _switch_find(m, pi, t, hh, t_last, x, xn, K, P, scale, p, sig, dxs, g0,
                                  g1, xk)
    if not found:  # g1 holds the end's values
        for i in range(NSW):
            g0[i] = g1[i]
        return -1.0, 0, 0, nev
    if (SWITCH_EDGE < th < 1.0 - SWITCH_EDGE and th * hh > 1e-12 * max(1.0, abs(t))
            and row < SWITCH_ROW):
        return th, 1, row + 1, nev
    # at the very start or end, or the end of a run of retries: accepted as it is
    _switches(t_last, xn, p, dxs, sig, g0)
    return -1.0, 0, 0, nev + 1


@njit(cache=True, error_model='numpy')
def _interpolant(tg, k, k1, t_new, P, K, Q, scale):
    # with POLY_FROM save points or more inside the step ending at t_new, the interpolant's
    # coefficients Q[q] = scale sum_s P[s, q] K[s] are formed once (True) and each point
    # costs nq x nx (Horner) instead of (ns + nx) x nq + ns x nx; called once a step from
    # both adaptive branches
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


@njit(cache=True, error_model='numpy')
def _finish(stats, nsteps, nfev, nrej, njev, h, t_fail, i_fail, k, status, t, ks, ke, errold,
            rejected, nswev, nloc, swstate, swrow):
    # the call's counts and the stepping state that carries over a pause (layout above)
    stats[14] += nswev
    stats[15] += nloc
    stats[16] = swstate
    stats[17] = swrow
    stats[0] += nsteps
    stats[1] += nfev
    stats[2] += nrej
    stats[3] = h
    stats[4] = t_fail
    stats[5] = i_fail
    stats[6] = k
    stats[7] = status
    stats[8] = t
    stats[13] = ke
    stats[10] += njev
    stats[11] = errold
    stats[12] = 1.0 if rejected else 0.0
    stats[9] = ks


# The explicit Runge-Kutta methods (kind 0 fixed step, 1 adaptive). The Rosenbrock methods
# have their own function below, with the same arguments: numba compiles a function with
# all its branches, and one family's branch alone halves the first compile of a loop.
# nogil: the batch runner's threads run compiled loops in parallel (adaptctl.sim.batch)
@njit(cache=True, error_model='numpy', nogil=True)
def _segment_rk(t, x, h, tg, k, k1, p, A, B, C, E, P, G, Dt, gamma, kind, order, pi, rtol,
             atol, hmax, bounds, X, S, ix, isg, store, direct, rk, ra, rb, rt0, rt1, rc, acc, cnt, stats,
             max_steps, call_steps, save_first):
    nx = x.size
    ns = B.size
    K = np.empty((ns, nx))
    xs = np.empty(nx)
    xn = np.empty(nx)
    xk = np.empty(nx)
    dxs = np.empty(nx)
    wts = np.empty(ns)
    nq = P.shape[1]
    Q = np.empty((nq, nx))  # the dense output's coefficients in a step
    sig = np.empty(NSIG)
    keep = store or rk.size > 0  # a save point records or reduces something
    nsteps = 0
    nfev = 0
    nrej = 0
    njev = 0
    have_k0 = False
    status = 0
    t_fail = 0.0
    i_fail = -1
    steps_left = max_steps - int(stats[0])  # of the run's budget
    # PI step-size control exponents (tableaus.py, StepController): fac = 0.9 err^-pi[0]
    # errold^pi[1]
    expo1 = pi[0]
    expo2 = pi[1]
    errold = stats[11] if stats[11] > 0.0 else 1e-4  # carried over pauses
    rejected = stats[12] != 0.0
    # the switch test (see the header): m = pi[2] interior points pi[3:3 + m], -1 (or
    # NSW = 0): none
    msw = int(pi[2]) if (NSW > 0 and (kind == 1 or kind == 2)) else -1
    # the switching functions at the step's start (zeros: an entry a kernel leaves unwritten
    # never changes sign)
    g0 = np.zeros(NSW)
    g1 = np.zeros(NSW)
    nswev = 0
    nloc = 0
    swstate = int(stats[16])  # _switch_step's state and run of retries (carried over pauses)
    swrow = int(stats[17])
    # declared time events ke / erate (erate = 0: none), the next index kept in stats[13]
    erate = _event_rate(p)
    ke = int(stats[13])
    if erate > 0.0 and ke < 1:
        ke = int(math.floor(t * erate + 1e-8)) + 1
    # sampling instants t0s + ks Ts (TS_INDEX >= 0 only)
    Ts = p[TS_INDEX] if TS_INDEX >= 0 else 0.0
    t0s = tg[0]
    ks = int(stats[9])
    if TS_INDEX >= 0 and not (Ts > 0.0):
        status = 6  # simulate refuses this before the run; never loop on it here
    else:
        ks = _take_samples(t, x, p, sig, t0s, Ts, ks)  # the sample at t_0, before saving it
    if save_first:  # the initial point, recorded like every other save point
        _record(k, t, t, x, p, sig, dxs, X, S, ix, isg, store, direct, rk, ra, rb, rt0, rt1,
                rc, acc, cnt)
    if msw >= 0:  # not counted: the count would depend on where a run paused
        _switches(t, x, p, dxs, sig, g0)
    if kind == 0:
        while k < k1 and status == 0:
            t_start = t
            # up to the next save time, or to a sampling instant before it
            t_end, at_sample = _sample_stop(t, tg[k + 1], t0s, Ts, ks)
            span = t_end - t_start
            nsub = int(math.ceil(span / h - 1e-9))
            if nsub < 1:
                nsub = 1
            hh = span / nsub
            for j in range(nsub):
                _deriv(t, x, p, K[0], sig, False)
                for s in range(1, ns):
                    for i in range(nx):
                        xs[i] = x[i]
                    for r in range(s):  # stage by stage: the same sums per entry, zeros skipped
                        a = hh * A[s, r]
                        if A[s, r] != 0.0:
                            for i in range(nx):
                                xs[i] += a * K[r, i]
                    _deriv(t + C[s] * hh, xs, p, K[s], sig, False)
                for i in range(nx):
                    acc_ = 0.0
                    for s in range(ns):
                        acc_ += B[s] * K[s, i]
                    xn[i] = x[i] + hh * acc_
                nfev += ns
                nsteps += 1
                t_new = t_end if j == nsub - 1 else t_start + (j + 1) * hh
                bad = _first_bad(xn, bounds)
                if bad >= 0:
                    status = 1 if not math.isfinite(xn[bad]) else 2
                    t_fail = t_new
                    i_fail = bad
                    break
                for i in range(nx):
                    x[i] = xn[i]
                t = t_new
                if nsteps >= steps_left:
                    status = 4
                    t_fail = t
                    break
            if status != 0:
                break
            if at_sample:  # the state after the update: integration restarts from it
                ks = _take_samples(t, x, p, sig, t0s, Ts, ks)
            if t_end != tg[k + 1]:
                continue  # a sampling instant before the save time: the next piece
            k += 1
            if direct:  # every column recorded in layout order: rows written in place
                for i in range(nx):
                    X[k, i] = x[i]
                _signals_row(t, x, k, p, dxs, S)
                if rk.size:
                    _reduce(t, tg[k - 1], x, S[k], p, rk, ra, rb, rt0, rt1, rc, acc, cnt)
            elif keep:  # _save written out (see _save); nothing to do otherwise
                _signals(t, x, p, dxs, sig)
                if store:
                    for j in range(ix.size):
                        X[k, j] = x[ix[j]]
                    for j in range(isg.size):
                        S[k, j] = sig[isg[j]]
                if rk.size:
                    _reduce(t, tg[k - 1], x, sig, p, rk, ra, rb, rt0, rt1, rc, acc, cnt)
            if nsteps >= call_steps and k < k1:
                status = 5
    elif kind == 1:
        # adaptive explicit: step freely up to the chunk's end and fill the save points in
        # between from the method's dense output (Hairer, Norsett, Wanner II.6)
        t_stop = tg[k1]
        while k < k1 and status == 0:
            if h > hmax:
                h = hmax
            # a step ends on the chunk's end or on the next sampling instant, never beyond
            t_lim, at_sample = _sample_stop(t, t_stop, t0s, Ts, ks)
            t_lim, at_sample, at_event = _event_stop(t_lim, at_sample, erate, ke)
            hit = h >= t_lim - t
            hh = t_lim - t if hit else h
            t_end = t_lim if hit else t + hh
            event_now = at_event and hit
            t_cap = t_end - EVENT_LEFT / erate if event_now else t_end
            if not have_k0:
                _deriv(t, x, p, K[0], sig, False)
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
                # the FSAL stage is evaluated exactly where the step ends, (t_end, xs): on
                # resumption after a pause f(t, x) is then recomputed bit for bit, so results
                # do not depend on where a run paused
                ts_ = t_end if s == ns - 1 else t + C[s] * hh
                _deriv(ts_ if ts_ < t_cap else t_cap, xs, p, K[s], sig, False)
            nfev += ns - 1
            err = 0.0
            for i in range(nx):
                acc_ = 0.0
                eacc = 0.0
                for s in range(ns):
                    acc_ += B[s] * K[s, i]
                    eacc += E[s] * K[s, i]
                xn[i] = xs[i]  # FSAL: the last stage's point is the new solution
                ax = abs(x[i])
                axn = abs(xn[i])
                sc = atol + rtol * (ax if ax > axn else axn)
                err += (hh * eacc / sc) ** 2
            err = math.sqrt(err / nx)
            if err <= 1.0:
                bad = _first_bad(xn, bounds)
                if bad >= 0:
                    status = 1 if not math.isfinite(xn[bad]) else 2
                    t_fail = t + hh
                    i_fail = bad
                    break
                if msw >= 0:  # the switch test (see the header)
                    th_sw, swstate, swrow, nev = _switch_step(msw, swstate, swrow, pi, t, hh,
                                                              t_cap, x, xn, K, P, hh, p, sig,
                                                              dxs, g0, g1, xk)
                    nswev += nev
                    if th_sw > 0.0:  # retried up to just past the change, f(t, x) kept
                        h = th_sw * hh
                        nloc += 1
                        continue
                t_new = t_end
                sample_now = at_sample and hit
                t_dense = t_new - _sample_tol(t_new, Ts) if sample_now else t_new
                # K[ns-1] = f(t_new, xn) (FSAL): the interpolant uses it; save times at a
                # sampling instant are recorded after its update, below
                # the save points inside the accepted step [t, t_new] from the dense-output matrix P,
                # x(t + th hh) = x + scale sum_s K[s] sum_q P[s, q] th^(q+1) (tableaus.py); a save time
                # on a sampling instant is recorded after the update, below. Written out in both
                # adaptive branches: as a called function it cost 1.3 ms of Example 1's 4 ms run (~30
                # arguments per call), and numba fails to inline it into sampled loops.
                # (the save-point loop itself; its interpolant's coefficients: _interpolant)
                poly = keep and _interpolant(tg, k, k1, t_new, P, K, Q, hh)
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
                        th = (tg[k + 1] - t) / hh
                        for s in range(ns):
                            w = 0.0
                            pw = th
                            for q in range(nq):
                                w += P[s, q] * pw
                                pw *= th
                            wts[s] = w * hh
                        for i in range(nx):
                            a_ = 0.0
                            for s in range(ns):  # no test for zero weights: it measured slower
                                a_ += wts[s] * K[s, i]
                            xk[i] = x[i] + a_
                    k += 1
                    if direct:  # every column recorded: straight into the rows
                        for i in range(nx):
                            X[k, i] = xk[i]
                        _signals_row(tg[k], xk, k, p, dxs, S)
                        if rk.size:
                            _reduce(tg[k], tg[k - 1], xk, S[k], p, rk, ra, rb, rt0, rt1, rc, acc,
                                    cnt)
                    else:  # _save written out (see _save)
                        _signals(tg[k], xk, p, dxs, sig)
                        if store:
                            for j in range(ix.size):
                                X[k, j] = xk[ix[j]]
                            for j in range(isg.size):
                                S[k, j] = sig[isg[j]]
                        if rk.size:
                            _reduce(tg[k], tg[k - 1], xk, sig, p, rk, ra, rb, rt0, rt1, rc, acc,
                                    cnt)
                for i in range(nx):
                    K[0, i] = K[ns - 1, i]
                    x[i] = xn[i]
                t = t_new
                if event_now:  # the input jumped: f(t, x) is computed afresh, right limit
                    while ke / erate <= t + 1e-9 / erate:
                        ke += 1
                    have_k0 = False
                if sample_now:
                    ks = _take_samples(t, x, p, sig, t0s, Ts, ks)
                    have_k0 = False  # the state jumped: f(t, x) is computed afresh
                    while k < k1 and tg[k + 1] <= t + _sample_tol(t, Ts):
                        k += 1
                        _record(k, tg[k], tg[k - 1], x, p, sig, dxs, X, S, ix, isg, store,
                                direct, rk, ra, rb, rt0, rt1, rc, acc, cnt)
                if msw >= 0 and (event_now or sample_now):  # the switching functions jumped
                    _switches(t, x, p, dxs, sig, g0)
                    nswev += 1
                nsteps += 1
                fac = _pi_factor(err, errold, rejected, expo1, expo2)
                errold = err if err > 1e-4 else 1e-4
                rejected = False
                if hit:
                    h = h * fac if fac < 1.0 else h
                else:
                    h = hh * fac
                if nsteps >= steps_left:
                    status = 4
                    t_fail = t
                elif nsteps + nrej >= call_steps and k < k1:
                    status = 5
            else:
                nrej += 1
                rejected = True
                # NaN error estimates shrink the step hard
                fac = 0.9 * err ** (-1.0 / order) if math.isfinite(err) else 0.2
                if fac < 0.2:
                    fac = 0.2
                h = hh * fac
                if h < 1e-14 * max(1.0, abs(t)):
                    status = 3
                    t_fail = t
                elif nsteps + nrej >= call_steps:
                    status = 5
    _finish(stats, nsteps, nfev, nrej, njev, h, t_fail, i_fail, k, status, t, ks, ke, errold,
            rejected, nswev, nloc, swstate, swrow)
    return status


# The Rosenbrock methods (kind 2 adaptive, 3 fixed step); arguments as _segment_rk's. The
# set-up at the top is _segment_rk's, repeated on purpose (see there).
# nogil: the batch runner's threads run compiled loops in parallel (adaptctl.sim.batch)
@njit(cache=True, error_model='numpy', nogil=True)
def _segment_ros(t, x, h, tg, k, k1, p, A, B, C, E, P, G, Dt, gamma, kind, order, pi, rtol,
             atol, hmax, bounds, X, S, ix, isg, store, direct, rk, ra, rb, rt0, rt1, rc, acc, cnt, stats,
             max_steps, call_steps, save_first):
    nx = NX  # == x.size; a constant (the glue's) for the unrolled solves
    ns = B.size
    K = np.empty((ns, nx))
    xs = np.empty(nx)
    xn = np.empty(nx)
    xk = np.empty(nx)
    dxs = np.empty(nx)
    wts = np.empty(ns)
    nq = P.shape[1]
    Q = np.empty((nq, nx))  # the dense output's coefficients in a step
    sig = np.empty(NSIG)
    keep = store or rk.size > 0  # a save point records or reduces something
    nsteps = 0
    nfev = 0
    nrej = 0
    njev = 0
    have_k0 = False
    status = 0
    t_fail = 0.0
    i_fail = -1
    steps_left = max_steps - int(stats[0])  # of the run's budget
    # PI step-size control exponents (tableaus.py, StepController): fac = 0.9 err^-pi[0]
    # errold^pi[1]
    expo1 = pi[0]
    expo2 = pi[1]
    errold = stats[11] if stats[11] > 0.0 else 1e-4  # carried over pauses
    rejected = stats[12] != 0.0
    # the switch test (see the header): m = pi[2] interior points pi[3:3 + m], -1 (or
    # NSW = 0): none
    msw = int(pi[2]) if (NSW > 0 and (kind == 1 or kind == 2)) else -1
    # the switching functions at the step's start (zeros: an entry a kernel leaves unwritten
    # never changes sign)
    g0 = np.zeros(NSW)
    g1 = np.zeros(NSW)
    nswev = 0
    nloc = 0
    swstate = int(stats[16])  # _switch_step's state and run of retries (carried over pauses)
    swrow = int(stats[17])
    # declared time events ke / erate (erate = 0: none), the next index kept in stats[13]
    erate = _event_rate(p)
    ke = int(stats[13])
    if erate > 0.0 and ke < 1:
        ke = int(math.floor(t * erate + 1e-8)) + 1
    # sampling instants t0s + ks Ts (TS_INDEX >= 0 only)
    Ts = p[TS_INDEX] if TS_INDEX >= 0 else 0.0
    t0s = tg[0]
    ks = int(stats[9])
    if TS_INDEX >= 0 and not (Ts > 0.0):
        status = 6  # simulate refuses this before the run; never loop on it here
    else:
        ks = _take_samples(t, x, p, sig, t0s, Ts, ks)  # the sample at t_0, before saving it
    if save_first:  # the initial point, recorded like every other save point
        _record(k, t, t, x, p, sig, dxs, X, S, ix, isg, store, direct, rk, ra, rb, rt0, rt1,
                rc, acc, cnt)
    if msw >= 0:  # not counted: the count would depend on where a run paused
        _switches(t, x, p, dxs, sig, g0)
    if kind == 2 or kind == 3:
        # Rosenbrock (kind 2 adaptive, 3 fixed step): stages solve with W = I/(h gamma) - J,
        # J and df/dt by forward differences at the step's start, kept over rejections
        # (Hairer-Wanner II, IV.7; tableaus.py)
        J = np.empty((nx, nx))
        W = np.empty((nx, nx))
        piv = np.empty(nx, dtype=np.int64)
        f0 = np.empty(nx)
        ft = np.empty(nx)
        rhs = np.empty(nx)
        have_jac = False
        t_stop = tg[k1]
        while k < k1 and status == 0:
            if kind == 3:  # fixed: equal steps onto every save point (or sampling instant)
                t_lim, at_sample = _sample_stop(t, tg[k + 1], t0s, Ts, ks)
                at_event = False  # fixed steps do not stop on time events (as RK4)
                rem = t_lim - t
                nsub = int(math.ceil(rem / h - 1e-9))
                if nsub < 1:
                    nsub = 1
                hit = nsub == 1
                hh = rem / nsub
                t_end = t_lim if hit else t + hh
            else:
                if h > hmax:
                    h = hmax
                t_lim, at_sample = _sample_stop(t, t_stop, t0s, Ts, ks)
                t_lim, at_sample, at_event = _event_stop(t_lim, at_sample, erate, ke)
                hit = h >= t_lim - t
                hh = t_lim - t if hit else h
                t_end = t_lim if hit else t + hh
            event_now = kind == 2 and at_event and hit
            t_cap = t_end - EVENT_LEFT / erate if event_now else t_end
            if not have_jac:
                # forward differences, one evaluation a column, without the calls that read
                # no state (jac true: they have the base evaluation's values at this t; the
                # glue's _deriv). Re-running only the calls each column changes was measured
                # and dropped: Example 1's columns still run the controller and the
                # projection law, most of an evaluation (608 against 603 ns a Jacobian)
                _deriv(t, x, p, f0, sig, False)
                for j in range(nx):
                    xj = x[j]
                    dj = SQRT_EPS * (abs(xj) if abs(xj) > 1.0 else 1.0)
                    x[j] = xj + dj
                    # 1 / the increment actually represented: multiplications below, as in
                    # _lu_solve (divisions there and here cost 13 % of the steps, measured)
                    dj = 1.0 / (x[j] - xj)
                    _deriv(t, x, p, rhs, sig, True)  # the same t: see the glue
                    x[j] = xj
                    for i in range(nx):
                        J[i, j] = (rhs[i] - f0[i]) * dj
                dt_ = SQRT_EPS * (abs(t) if abs(t) > 1.0 else 1.0)
                _deriv(t + dt_, x, p, rhs, sig, False)
                dt_ = 1.0 / dt_
                for i in range(nx):
                    ft[i] = (rhs[i] - f0[i]) * dt_
                nfev += nx + 2
                njev += 1
                have_jac = True
            ginv = 1.0 / (hh * gamma)
            for i in range(nx):
                for j in range(nx):
                    W[i, j] = -J[i, j]
                W[i, i] += ginv
            err = math.inf
            if _lu_factor(W, piv):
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
                        _deriv(ts_ if ts_ < t_cap else t_cap, xs, p, rhs, sig, False)
                    for r in range(s):
                        g = G[s, r]
                        if g != 0.0:
                            g = g / hh
                            for i in range(nx):
                                rhs[i] += g * K[r, i]
                    if Dt[s] != 0.0:
                        dd = hh * Dt[s]
                        for i in range(nx):
                            rhs[i] += dd * ft[i]
                    _lu_solve(W, piv, rhs)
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
                if kind == 3 and math.isfinite(err):
                    err = 0.0
            if err <= 1.0:
                bad = _first_bad(xn, bounds)
                if bad >= 0:
                    status = 1 if not math.isfinite(xn[bad]) else 2
                    t_fail = t + hh
                    i_fail = bad
                    break
                if msw >= 0 and kind == 2:  # the switch test (see the header)
                    th_sw, swstate, swrow, nev = _switch_step(msw, swstate, swrow, pi, t, hh,
                                                              t_cap, x, xn, K, P, 1.0, p, sig,
                                                              dxs, g0, g1, xk)
                    nswev += nev
                    if th_sw > 0.0:  # retried up to just past the change, J and f(t, x) kept
                        h = th_sw * hh
                        nloc += 1
                        continue
                t_new = t_end
                sample_now = at_sample and hit
                t_dense = t_new - _sample_tol(t_new, Ts) if sample_now else t_new
                # the save points inside the accepted step [t, t_new] from the dense-output matrix P,
                # x(t + th hh) = x + scale sum_s K[s] sum_q P[s, q] th^(q+1) (tableaus.py); a save time
                # on a sampling instant is recorded after the update, below. Written out in both
                # adaptive branches: as a called function it cost 1.3 ms of Example 1's 4 ms run (~30
                # arguments per call), and numba fails to inline it into sampled loops.
                # (the save-point loop itself; its interpolant's coefficients: _interpolant)
                poly = keep and _interpolant(tg, k, k1, t_new, P, K, Q, 1.0)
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
                        th = (tg[k + 1] - t) / hh
                        for s in range(ns):
                            w = 0.0
                            pw = th
                            for q in range(nq):
                                w += P[s, q] * pw
                                pw *= th
                            wts[s] = w * 1.0
                        for i in range(nx):
                            a_ = 0.0
                            for s in range(ns):  # no test for zero weights: it measured slower
                                a_ += wts[s] * K[s, i]
                            xk[i] = x[i] + a_
                    k += 1
                    if direct:  # every column recorded: straight into the rows
                        for i in range(nx):
                            X[k, i] = xk[i]
                        _signals_row(tg[k], xk, k, p, dxs, S)
                        if rk.size:
                            _reduce(tg[k], tg[k - 1], xk, S[k], p, rk, ra, rb, rt0, rt1, rc, acc,
                                    cnt)
                    else:  # _save written out (see _save)
                        _signals(tg[k], xk, p, dxs, sig)
                        if store:
                            for j in range(ix.size):
                                X[k, j] = xk[ix[j]]
                            for j in range(isg.size):
                                S[k, j] = sig[isg[j]]
                        if rk.size:
                            _reduce(tg[k], tg[k - 1], xk, sig, p, rk, ra, rb, rt0, rt1, rc, acc,
                                    cnt)
                for i in range(nx):
                    x[i] = xn[i]
                t = t_new
                have_jac = False
                if event_now:
                    while ke / erate <= t + 1e-9 / erate:
                        ke += 1
                if sample_now:  # the state jumped: J and f are formed afresh next step
                    ks = _take_samples(t, x, p, sig, t0s, Ts, ks)
                    while k < k1 and tg[k + 1] <= t + _sample_tol(t, Ts):
                        k += 1
                        _record(k, tg[k], tg[k - 1], x, p, sig, dxs, X, S, ix, isg, store,
                                direct, rk, ra, rb, rt0, rt1, rc, acc, cnt)
                if msw >= 0 and (event_now or sample_now):  # the switching functions jumped
                    _switches(t, x, p, dxs, sig, g0)
                    nswev += 1
                nsteps += 1
                if kind == 2:
                    fac = _pi_factor(err, errold, rejected, expo1, expo2)
                    errold = err if err > 1e-4 else 1e-4
                    rejected = False
                    if hit:
                        h = h * fac if fac < 1.0 else h
                    else:
                        h = hh * fac
                if nsteps >= steps_left:
                    status = 4
                    t_fail = t
                elif nsteps + nrej >= call_steps and k < k1:
                    status = 5
            else:
                if kind == 3:  # a fixed step that failed to solve: nothing to retry with
                    status = 1
                    t_fail = t + hh
                    i_fail = 0
                    break
                nrej += 1
                rejected = True
                fac = 0.9 * err ** (-1.0 / order) if math.isfinite(err) else 0.2
                if fac < 0.2:
                    fac = 0.2
                h = hh * fac
                if h < 1e-14 * max(1.0, abs(t)):
                    status = 3
                    t_fail = t
                elif nsteps + nrej >= call_steps:
                    status = 5
    _finish(stats, nsteps, nfev, nrej, njev, h, t_fail, i_fail, k, status, t, ks, ke, errold,
            rejected, nswev, nloc, swstate, swrow)
    return status


# The batch runner's compiled loop over runs (adaptctl.sim.batch), one function per family
# so that a batch compiles only the family it runs: each run of ``runs`` integrates the
# whole horizon in one driver call, summary only (no trajectory: the reductions, the final
# state and the stats), which removes the Python round trip of every run (measured: about
# 0.8 ms a run, half of a short run's time). A run that needs more than ``call_steps``
# attempts pauses (status 5) and is left to the caller, which runs it again on the checked
# path (stall detection, wall-time budget). Results equal a run through simulate() bit for
# bit: the driver's results do not depend on where a run paused. The two functions are the
# same text but for the driver they call, on purpose: one function calling either would
# compile both families' drivers on a loop's first batch (see _segment_rk).
@njit(cache=True, error_model='numpy', nogil=True)
def _batch_rk(runs, P, X0, H0, tg, A, B, C, E, Pd, G, Dt, gamma, kind, order, pi, rtol, atol,
              hmax, bounds, rk, ra, rb, rt0, rt1, rc, ACC, CNT, FINAL, STATS, max_steps,
              call_steps, chunk):
    X = np.full((1, 0), np.nan)
    S = np.full((1, 0), np.nan)
    ix = np.zeros(0, dtype=np.int64)
    isg = np.zeros(0, dtype=np.int64)
    # typed, not literal, constants: a literal argument (Literal[bool](False), Literal[int](0))
    # would compile a second specialization of the whole driver
    store = np.bool_(False)
    direct = np.bool_(False)
    for ii in range(runs.size):
        i = runs[ii]
        x = X0[i].copy()
        n = tg.size
        k = np.int64(0)
        t = tg[0]
        h = H0[i]
        first = np.bool_(True)
        while k < n - 1:  # the targets of simulate(): every chunk save points
            k1 = min(n - 1, (k // chunk + 1) * chunk)
            status = _segment_rk(t, x, h, tg, k, k1, P[i], A, B, C, E, Pd, G, Dt, gamma,
                        kind, order, pi, rtol, atol, hmax, bounds, X, S, ix, isg, store,
                        direct, rk, ra, rb, rt0, rt1, rc, ACC[i], CNT[i], STATS[i],
                        max_steps, call_steps, first)
            first = np.bool_(False)
            k = np.int64(STATS[i, 6])
            t = STATS[i, 8]
            h = STATS[i, 3] if (kind == 1 or kind == 2) else H0[i]
            if status != 0:
                break  # stopped, or paused (status 5): the caller runs it again, checked
        for j in range(x.size):
            FINAL[i, j] = x[j]


@njit(cache=True, error_model='numpy', nogil=True)
def _batch_ros(runs, P, X0, H0, tg, A, B, C, E, Pd, G, Dt, gamma, kind, order, pi, rtol, atol,
               hmax, bounds, rk, ra, rb, rt0, rt1, rc, ACC, CNT, FINAL, STATS, max_steps,
               call_steps, chunk):
    X = np.full((1, 0), np.nan)
    S = np.full((1, 0), np.nan)
    ix = np.zeros(0, dtype=np.int64)
    isg = np.zeros(0, dtype=np.int64)
    # typed, not literal, constants: a literal argument (Literal[bool](False), Literal[int](0))
    # would compile a second specialization of the whole driver
    store = np.bool_(False)
    direct = np.bool_(False)
    for ii in range(runs.size):
        i = runs[ii]
        x = X0[i].copy()
        n = tg.size
        k = np.int64(0)
        t = tg[0]
        h = H0[i]
        first = np.bool_(True)
        while k < n - 1:  # the targets of simulate(): every chunk save points
            k1 = min(n - 1, (k // chunk + 1) * chunk)
            status = _segment_ros(t, x, h, tg, k, k1, P[i], A, B, C, E, Pd, G, Dt, gamma,
                         kind, order, pi, rtol, atol, hmax, bounds, X, S, ix, isg, store,
                         direct, rk, ra, rb, rt0, rt1, rc, ACC[i], CNT[i], STATS[i],
                         max_steps, call_steps, first)
            first = np.bool_(False)
            k = np.int64(STATS[i, 6])
            t = STATS[i, 8]
            h = STATS[i, 3] if (kind == 1 or kind == 2) else H0[i]
            if status != 0:
                break  # stopped, or paused (status 5): the caller runs it again, checked
        for j in range(x.size):
            FINAL[i, j] = x[j]
