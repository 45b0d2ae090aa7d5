# ruff: noqa: F821
# The LU callback of one matrix size: this text, after a line "N = <size>", is the body of
# a generated module (sim/_driver.py, lu_source; sim/codegen.py, load_callback), compiled
# once per size and cached. It is not imported on its own.
#
# The size is a constant, so LLVM unrolls the loops: Rodas5P's factorisation and 8 solves
# of Example 1's 8 x 8 matrix measured 434 ns against 890 ns with the size read from the
# array at run time (the driver, compiled once for every loop, knows no size). The driver
# calls it through its address (_driver._call_lu).
#
# Hand-written because numba's np.linalg.solve factorises and allocates at every call,
# while a Rosenbrock step solves s times with one small matrix inside a nogil loop.


@njit(cache=True, _nrt=False, error_model='numpy')
def _lu_factor(M, piv):
    # LU with partial pivoting, in place (LAPACK getrf's convention: whole rows swapped).
    # U's diagonal is stored as its reciprocals (_lu_solve multiplies by them).
    for kk in range(N):
        imax = kk
        vmax = abs(M[kk, kk])
        for i in range(kk + 1, N):
            if abs(M[i, kk]) > vmax:
                vmax = abs(M[i, kk])
                imax = i
        piv[kk] = imax
        if not (vmax > 0.0 and vmax < math.inf):
            return False
        if imax != kk:
            for j in range(N):
                tmp = M[kk, j]
                M[kk, j] = M[imax, j]
                M[imax, j] = tmp
        inv = 1.0 / M[kk, kk]
        M[kk, kk] = inv  # the reciprocal pivot, for _lu_solve's multiplications
        for i in range(kk + 1, N):
            lik = M[i, kk] * inv
            M[i, kk] = lik
            if lik != 0.0:
                for j in range(kk + 1, N):
                    M[i, j] -= lik * M[kk, j]
    return True


@njit(cache=True, _nrt=False, error_model='numpy')
def _lu_solve(M, piv, b):
    # solves M0 z = b in place, M holding _lu_factor's factors of M0 (reciprocal pivots on
    # its diagonal)
    for kk in range(N):
        ip = piv[kk]
        if ip != kk:
            tmp = b[kk]
            b[kk] = b[ip]
            b[ip] = tmp
    # column-oriented substitutions: the updates of the rows below (above) b[j] are
    # independent of each other, where the row-oriented dot products were one dependent
    # chain per row (latency-bound: 61 against 39 ns a solve, measured)
    for j in range(N):
        bj = b[j]
        for i in range(j + 1, N):
            b[i] -= M[i, j] * bj
    for j in range(N - 1, -1, -1):
        bj = b[j] * M[j, j]
        b[j] = bj
        for i in range(j):
            b[i] -= M[i, j] * bj


def lu(mode, mp, pivp, bp):
    # mode 0: factorise M in place (1, or 0 for a singular matrix); mode 1: solve into b
    M = carray(mp, (N, N))
    piv = carray(pivp, N)
    if mode == 0:
        return 1 if _lu_factor(M, piv) else 0
    b = carray(bp, N)
    _lu_solve(M, piv, b)
    return 0
