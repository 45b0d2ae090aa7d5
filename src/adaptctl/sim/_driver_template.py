# ruff: noqa: F821
# Driver template: appended verbatim to every generated closed-loop module, after the
# glue function ``_eval(t, x, p, dx, sig)`` and the constant ``NSIG``. It is the one loop
# that owns stepping, saving and stop conditions (cf. diffrax ``_integrate.py``). It is
# not imported on its own.
#
# The stage loop is written out in both the fixed-step and the adaptive branch on purpose:
# factoring it into a helper (even with inline='always') measured 21 ms instead of 17.6 ms
# for Example 1's 50 s run.
#
# Status codes written to stats[7]: 0 done, 1 non-finite state, 2 state bound exceeded,
# 3 step size underflow, 4 step budget exhausted.
#
# stats layout: [steps, rhs evaluations, rejected steps, last step, t at failure,
#                index of failing state, last grid index saved, status, last good t]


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
def _segment(x, tg, k0, k1, p, A, B, C, E, D, adaptive, h_in, rtol, atol, bounds,
             X, S, stats, max_steps):
    nx = x.size
    ns = B.size
    K = np.empty((ns, nx))
    xs = np.empty(nx)
    xn = np.empty(nx)
    sig = np.empty(NSIG)
    t = tg[k0]
    h = h_in
    nsteps = 0
    nfev = 0
    nrej = 0
    have_k0 = False
    status = 0
    t_fail = 0.0
    i_fail = -1
    k = k0
    while k < k1 and status == 0:
        t_start = t
        t_end = tg[k + 1]
        if not adaptive:
            span = t_end - t_start
            nsub = int(math.ceil(span / h_in - 1e-9))
            if nsub < 1:
                nsub = 1
            hh = span / nsub
            for j in range(nsub):
                _eval(t, x, p, K[0], sig)
                for s in range(1, ns):
                    for i in range(nx):
                        acc = x[i]
                        for r in range(s):
                            acc += hh * A[s, r] * K[r, i]
                        xs[i] = acc
                    _eval(t + C[s] * hh, xs, p, K[s], sig)
                for i in range(nx):
                    acc = 0.0
                    for s in range(ns):
                        acc += B[s] * K[s, i]
                    xn[i] = x[i] + hh * acc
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
                if nsteps >= max_steps:
                    status = 4
                    t_fail = t
                    break
        else:
            # adaptive: step freely up to the chunk's end and fill the save points in
            # between from the method's dense output (Hairer, Norsett, Wanner II.6)
            t_stop = tg[k1]
            while k < k1 and status == 0:
                hit = h >= t_stop - t
                hh = t_stop - t if hit else h
                if not have_k0:
                    _eval(t, x, p, K[0], sig)
                    nfev += 1
                    have_k0 = True
                for s in range(1, ns):
                    for i in range(nx):
                        acc = x[i]
                        for r in range(s):
                            acc += hh * A[s, r] * K[r, i]
                        xs[i] = acc
                    _eval(t + C[s] * hh, xs, p, K[s], sig)
                nfev += ns - 1
                err = 0.0
                for i in range(nx):
                    acc = 0.0
                    eacc = 0.0
                    for s in range(ns):
                        acc += B[s] * K[s, i]
                        eacc += E[s] * K[s, i]
                    xn[i] = x[i] + hh * acc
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
                    t_new = t_stop if hit else t + hh
                    # K[ns-1] = f(t_new, xn) (FSAL): the interpolant below needs it
                    while k < k1 and tg[k + 1] <= t_new:
                        th = (tg[k + 1] - t) / hh
                        th1 = 1.0 - th
                        for i in range(nx):
                            dy = xn[i] - x[i]
                            bsp = hh * K[0, i] - dy
                            r4 = dy - hh * K[ns - 1, i] - bsp
                            r5 = 0.0
                            for s in range(ns):
                                r5 += D[s] * K[s, i]
                            r5 *= hh
                            X[k + 1, i] = x[i] + th * (dy + th1 * (bsp + th * (r4 + th1 * r5)))
                        _eval(tg[k + 1], X[k + 1], p, xs, S[k + 1])
                        k += 1
                    for i in range(nx):
                        K[0, i] = K[ns - 1, i]
                        x[i] = xn[i]
                    t = t_new
                    nsteps += 1
                    fac = 5.0 if err < 1.6e-4 else 0.9 * err ** -0.2  # 0.9 err^-1/5 <= 5
                    if hit:
                        h = h * fac if fac < 1.0 else h
                    else:
                        h = hh * fac
                    if nsteps >= max_steps:
                        status = 4
                        t_fail = t
                else:
                    nrej += 1
                    # NaN error estimates shrink the step hard
                    fac = 0.9 * err ** -0.2 if math.isfinite(err) else 0.2
                    if fac < 0.2:
                        fac = 0.2
                    h = hh * fac
                    if h < 1e-14 * max(1.0, abs(t)):
                        status = 3
                        t_fail = t
            break
        if status != 0:
            break
        k += 1
        for i in range(nx):
            X[k, i] = x[i]
        _eval(t, x, p, xs, S[k])
    stats[0] += nsteps
    stats[1] += nfev
    stats[2] += nrej
    stats[3] = h
    stats[4] = t_fail
    stats[5] = i_fail
    stats[6] = k
    stats[7] = status
    stats[8] = t
    return status
