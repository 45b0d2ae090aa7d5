"""Prototype, not part of the library: Rodas5P (and ROS34PW2) transcribed in numpy over the
compiled vector field of Example 1, to find where its theta_hat error comes from and whether
stopping the steps on the projection's and the saturations' switching surfaces removes it.

Measured 2026-12-18 (docs/integration.md, the 1.5 ms target; dev/experiments/README.md).
Run: python dev/experiments/kink_location_prototype.py (about a minute), or with the
argument ``interior`` for the switch test at interior points of each step (12 initial
steps per setting; a few minutes), or ``rosw`` for the ROS34PW2 / stale-Jacobian rows.
"""
import numpy as np
from adaptctl.scenarios import get
from adaptctl.sim import simulate

g = 4.3586652150845900e-01
A = np.array([[0,0,0,0],[8.7173304301691801e-01,0,0,0],[8.4457060015369423e-01,-1.1299064236484185e-01,0,0],[0,0,1.,0]])
Gam = np.array([[g,0,0,0],[-8.7173304301691801e-01,g,0,0],[-9.0338057013044082e-01,5.4180672388095326e-02,g,0],
                [2.4212380706095346e-01,-1.2232505839045147e+00,5.4526025533510214e-01,g]])
b = np.array([2.4212380706095346e-01,-1.2232505839045147e+00,1.5452602553351020e+00,g])
b2 = np.array([3.7810903145819369e-01,-9.6042292212423178e-02,5.0000000000000000e-01,2.1793326075422950e-01])
Bi = np.array([[1.0564298455794094,-1.3864882699759573,0.5721822314575016],
               [2.296429974281067,-8.262611700275677,4.742931142090097],
               [-1.307599564525376,7.250979895056055,-4.398120075195578],
               [-1.045260255335102,2.398120075195581,-0.9169932983520199]])
Gi = np.linalg.inv(Gam)
At = A @ Gi; C = np.diag(1/np.diag(Gam)) - Gi; m = b @ Gi; e = (b - b2) @ Gi; P = Gi.T @ Bi
c = A.sum(1)
# ROS34PW2 (PETSc ra34pw2) in Hairer-Wanner's transformed form: mk_w() below

from adaptctl.sim.tableaus import RODAS5P

def mk_w():
    return dict(A=At, G=C, gamma=g, c=c, d=np.zeros(4), m=m, e=e, P=P, k=3)
def mk(tab):
    return dict(A=tab.A, G=tab.G, gamma=tab.gamma, c=tab.c, d=tab.d, m=tab.m, e=tab.e, P=tab.P, k=tab.error_estimator_order+1)

def run(T_, loop, p, x0, T, rtol, atol, grid, policy="step", refresh=10):
    mod = loop.compile(); sig = np.empty(max(int(mod.NSIG),1))
    f = lambda t, x: mod._eval_at(float(t), np.ascontiguousarray(x), p, sig)
    nx = x0.size; t = 0.0; x = x0.copy(); h = 1e-3
    A_, G_, gam, c_, d_, m_, e_, P_, k = (T_[n] for n in "A G gamma c d m e P k".split())
    ns = m_.size; nq = P_.shape[1]
    J = None; nacc = nrej = nfev = njac = 0; errold = 1e-4; rejected = False; since = 0
    out = np.empty((grid.size, nx)); out[0] = x; kg = 1
    a1 = 1/k - 0.75*0.04; a2 = 0.04
    def jac(t, x, f0):
        J = np.empty((nx, nx))
        for j in range(nx):
            xj = x.copy(); dj = 1.4901161193847656e-08*max(1, abs(x[j])); xj[j] += dj
            J[:, j] = (f(t, xj) - f0)/dj
        dt = 1.4901161193847656e-08*max(1, abs(t))
        ft = (f(t+dt, x) - f0)/dt
        return J, ft
    while t < T - 1e-12:
        if h > T - t: h = T - t
        f0 = f(t, x); nfev += 1
        if J is None or policy == "step" or (policy == "every" and since >= refresh):
            J, ft = jac(t, x, f0); nfev += nx + 1; njac += 1; since = 0
        while True:
            W = np.eye(nx)/(h*gam) - J
            K = np.zeros((ns, nx))
            for s in range(ns):
                if s == 0: rhs = f0.copy()
                else:
                    rhs = f(t + c_[s]*h, x + A_[s, :s] @ K[:s]); nfev += 1
                rhs = rhs + (G_[s, :s] @ K[:s])/h + h*d_[s]*ft
                K[s] = np.linalg.solve(W, rhs)
            xn = x + m_ @ K
            sc = atol + rtol*np.maximum(abs(x), abs(xn))
            err = np.sqrt(np.mean(((e_ @ K)/sc)**2))
            if err <= 1: break
            nrej += 1; rejected = True
            h *= max(0.2, 0.9*err**(-1/k))
            if policy == "every":
                J, ft = jac(t, x, f0); nfev += nx + 1; njac += 1; since = 0
        while kg < grid.size and grid[kg] <= t + h + 1e-12:
            th = (grid[kg] - t)/h
            out[kg] = x + (P_ @ (th**np.arange(1, nq+1))) @ K; kg += 1
        t += h; x = xn; nacc += 1; since += 1
        fac = 0.9*max(err,1e-10)**(-a1)*errold**a2; fac = min(5, max(0.2, fac))
        if rejected and fac > 1: fac = 1
        errold = max(err, 1e-4); rejected = False
        h *= fac
    return out, dict(acc=nacc, rej=nrej, nfev=nfev, njac=njac)

def run2(T_, loop, p, x0, T, rtol, atol, grid, jacmode="fwd", events=False, h0=1e-3,
         interior=0, gf=None):
    """``events``: stop the steps on sign changes of ``gf`` (default ``gfun``) between a
    step's ends; ``interior`` > 0: also test at that many interior points of the dense
    output (a feature inside one step, with the same sign at both ends)."""
    gf = gf or gfun
    mod = loop.compile(); sig = np.empty(max(int(mod.NSIG),1))
    f = lambda t, x: mod._eval_at(float(t), np.ascontiguousarray(x), p, sig)
    nx = x0.size; t = 0.0; x = x0.copy(); h = h0
    A_, G_, gam, c_, d_, m_, e_, P_, k = (T_[n] for n in "A G gamma c d m e P k".split())
    ns = m_.size; nq = P_.shape[1]
    nacc = nrej = 0; errold = 1e-4; rejected = False
    out = np.empty((grid.size, nx)); out[0] = x; kg = 1
    a1 = 1/k - 0.75*0.04; a2 = 0.04
    def jac(t, x, f0):
        J = np.empty((nx, nx))
        for j in range(nx):
            dj = 1.4901161193847656e-08*max(1, abs(x[j]))
            if jacmode == "central":
                dj = 6e-6*max(1, abs(x[j]))
                xp = x.copy(); xp[j] += dj; xm = x.copy(); xm[j] -= dj
                J[:, j] = (f(t, xp) - f(t, xm))/(2*dj)
            else:
                xj = x.copy(); xj[j] += dj; J[:, j] = (f(t, xj) - f0)/dj
        if jacmode == "central":
            dt = 6e-6*max(1, abs(t)); ft = (f(t+dt, x) - f(t-dt, x))/(2*dt)
        elif jacmode == "noft":
            ft = np.zeros(nx)
        else:
            dt = 1.4901161193847656e-08*max(1, abs(t)); ft = (f(t+dt, x) - f0)/dt
        return J, ft
    while t < T - 1e-12:
        if h > T - t: h = T - t
        f0 = f(t, x); J, ft = jac(t, x, f0)
        locked = False
        while True:
            W = np.eye(nx)/(h*gam) - J
            K = np.zeros((ns, nx))
            for s in range(ns):
                rhs = f0.copy() if s == 0 else f(t + c_[s]*h, x + A_[s, :s] @ K[:s])
                rhs = rhs + (G_[s, :s] @ K[:s])/h + h*d_[s]*ft
                K[s] = np.linalg.solve(W, rhs)
            xn = x + m_ @ K
            sc = atol + rtol*np.maximum(abs(x), abs(xn))
            err = np.sqrt(np.mean(((e_ @ K)/sc)**2))
            if err <= 1:
                if events and not locked:
                    g0 = gf(t, x)
                    lo, hi = 0.0, None
                    for th_ in [(j + 1) / (interior + 1) for j in range(interior)] + [1.0]:
                        xm = xn if th_ == 1.0 else x + (P_ @ (th_**np.arange(1, nq+1))) @ K
                        NG[0] += 1
                        if np.any(np.sign(gf(t + th_*h, xm)) != np.sign(g0)):
                            hi = th_
                            break
                        lo = th_
                    if hi is not None:
                        for it in range(30):
                            mid = 0.5*(lo+hi); xm = x + (P_ @ (mid**np.arange(1, nq+1))) @ K
                            NG[0] += 1
                            if np.any(np.sign(gf(t + mid*h, xm)) != np.sign(g0)): hi = mid
                            else: lo = mid
                        if hi is not None and hi < 0.999 and hi*h > 1e-12:
                            h = hi*h; NEV[0] += 1; locked = True
                            continue
                break
            nrej += 1; rejected = True; h *= max(0.2, 0.9*err**(-1/k))
        while kg < grid.size and grid[kg] <= t + h + 1e-12:
            th = (grid[kg] - t)/h; out[kg] = x + (P_ @ (th**np.arange(1, nq+1))) @ K; kg += 1
        t += h; x = xn; nacc += 1
        fac = 0.9*max(err,1e-10)**(-a1)*errold**a2; fac = min(5, max(0.2, fac))
        if rejected and fac > 1: fac = 1
        errold = max(err, 1e-4); rejected = False; h *= fac
    return out, dict(acc=nacc, rej=nrej)
NG = [0]  # switching-function evaluations (one signal evaluation each)
NEV = [0]


def gfun(t, x):
    """The saturations' and Omega's switching surfaces (a_hat, c_hat on Omega's bounds;
    |phi_a|, |phi_c|, |psi| on their saturation levels 10, 32.2, 10.1)."""
    mod._eval_at(float(t), np.ascontiguousarray(x), p, sg)
    return np.array([x[6] + 1.9, x[6] - 1.9, x[7] - 1.1, x[7] - 2.9, abs(sg[ipa]) - 10.0,
                     abs(sg[ipc]) - 32.2, abs(sg[ips]) - 10.1])


def gfun_proj(t, x):
    """gfun and the projection's own switch: the sign of phi_i while theta_hat_i is outside
    Omega (inside it the law is gamma phi whatever the sign: no kink there)."""
    g = gfun(t, x)
    ga = sg[ipa] if (x[6] < -1.9 or x[6] > 1.9) else 1.0
    gc = sg[ipc] if (x[7] < 1.1 or x[7] > 2.9) else 1.0
    return np.concatenate([g, [ga, gc]])


if __name__ == "__main__":
    import sys
    setup, values = get("khalil-ex1-unknown").build({}, "output")
    loop = setup.loop; p = loop.params(**{"observer.eps": 1e-2}); x0 = loop.initial_state()
    mod = loop.compile(); sg = np.empty(mod.NSIG); names = list(loop.signal_names)
    ipa, ipc, ips = names.index("phi.a"), names.index("phi.c"), names.index("psi")
    ia, ic = loop.state_names.index("theta_hat.a"), loop.state_names.index("theta_hat.c")
    if len(sys.argv) > 1 and sys.argv[1] == "rosw":
        # the ROS34PW2 rows of dev/experiments/README.md (rtol 1e-5, atol 1e-8): the W-method
        # with its Jacobian refreshed every 10 steps and on rejections, Rodas4 with a fresh
        # Jacobian every step, and Rodas4 with one kept over 5 steps (it loses its order)
        from adaptctl.sim.tableaus import RODAS4
        grid = np.linspace(0, 50, 5001)
        for label, tab, policy, refresh in (("ros34pw2, J every 10", mk_w(), "every", 10),
                                            ("rodas4", mk(RODAS4), "step", 1),
                                            ("rodas4, J every 5", mk(RODAS4), "every", 5)):
            out, st = run(tab, loop, p, x0, 50.0, 1e-5, 1e-8, grid, policy, refresh)
            print(label, st)
        raise SystemExit(0)
    if len(sys.argv) > 1 and sys.argv[1] == "interior":
        # the pulse at t = 0.036 s (bench_eps.py's docstring): every 1 ms to 0.1 s, so that a
        # lost pulse shows as its 3.5e-4, then every 10 ms; 12 initial steps per setting
        grid = np.concatenate([np.arange(100) * 1e-3, 0.1 + 0.01 * np.arange(4991)])
        ref = simulate(loop, 50.0, method="dopri5", params=p, t_eval=grid, rtol=1e-12,
                       atol=1e-14)
        R = np.stack([ref.state("theta_hat.a"), ref.state("theta_hat.c")], 1)
        settings = ((5e-7, 1e-7, False, 0, None), (5e-7, 1e-7, True, 0, gfun_proj),
                    (5e-7, 1e-7, True, 3, gfun_proj), (1e-6, 1e-7, True, 3, gfun_proj),
                    (3e-6, 1e-6, True, 3, gfun_proj), (1e-5, 1e-6, True, 3, gfun_proj),
                    (1e-5, 1e-7, True, 3, gfun_proj), (3e-6, 1e-6, True, 1, gfun_proj),
                    (3e-6, 1e-6, True, 3, gfun))
        if len(sys.argv) > 2:  # a subset, by index
            settings = [settings[int(i)] for i in sys.argv[2:]]
        for rt, at, ev, m, gf in settings:
            errs, acc, rej, nev, ng = [], [], [], [], []
            for h0 in np.linspace(0.5e-3, 2e-3, 12):
                NEV[0] = NG[0] = 0
                out, st = run2(mk(RODAS5P), loop, p, x0, 50.0, rt, at, grid, "fwd", ev,
                               h0=h0, interior=m, gf=gf)
                errs.append(np.abs(out[:, [ia, ic]] - R).max())
                acc.append(st["acc"]); rej.append(st["rej"]); nev.append(NEV[0]); ng.append(NG[0])
            errs = np.array(errs)
            gname = "" if gf is None else gf.__name__
            print(f"rodas5p {rt:g}/{at:g} events={ev} {gname} interior={m}: worst {errs.max():.2e}, "
                  f"median {np.median(errs):.2e}, above 1e-5: {(errs > 1e-5).sum()}/12; "
                  f"accepted {min(acc)}-{max(acc)}, rejected {min(rej)}-{max(rej)}, "
                  f"located {min(nev)}-{max(nev)}, switch evaluations {min(ng)}-{max(ng)}")
        raise SystemExit(0)
    grid = np.linspace(0, 50, 5001)
    ref = simulate(loop, 50.0, method="dopri5", params=p, t_eval=grid, rtol=1e-12, atol=1e-14)
    R = np.stack([ref.state("theta_hat.a"), ref.state("theta_hat.c")], 1)
    for ev in (False, True):
        for rt, at in ((1e-6, 1e-7), (1e-6, 1e-6), (3e-6, 1e-6), (1e-5, 1e-6)):
            NEV[0] = 0
            out, st = run2(mk(RODAS5P), loop, p, x0, 50.0, rt, at, grid, "fwd", ev)
            err = np.abs(out[:, [ia, ic]] - R); i = np.unravel_index(np.argmax(err), err.shape)
            print("rodas5p events" if ev else "rodas5p", rt, at, "theta err %.2e at t=%.3f" % (err.max(), grid[i[0]]), st, "located", NEV[0])
