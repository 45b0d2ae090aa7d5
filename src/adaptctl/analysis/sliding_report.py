"""The sliding observer-controller's design report: the gains, the bounds (15)-(16), the
paper's conditions checked (``adaptctl design`` on the sliding scenarios; docs/sliding.md).

Printed, in order:

- the gains (18) and (23) beside the paper's values, the identity (20) (the characteristic
  polynomial of ``A_c + Gamma c'`` is ``(s + sigma) b(s)``, and
  ``c'(sI - A_c - Gamma c')^-1 b = 1/(s + sigma)``), checked numerically;
- ``b``, ``xi`` and ``D`` of (22) Hurwitz, and Remark 4.1's ``k_o > k_c``;
- the region of one run (:func:`adaptctl.analysis.sliding_bounds.region_of_run`) and the
  bounds over it: ``alpha`` (15), ``varphi(epsilon)`` and the Lipschitz pair of (16), with
  the values along the run beside them (a bound below a run's value would be a failed
  maximisation: it is checked);
- the sliding condition (21) along the run, ``theta_1(t) > |z~_2(t)|``;
- what (15)-(16) imply through the equivalent dynamics (22)
  (:func:`~adaptctl.analysis.sliding_bounds.perturbation_check`), and the small-gain
  ``epsilon`` for the last row, ``1 / sup_w |(jwI - D)^-1 e_(n-1)|``.
"""

from __future__ import annotations

import numpy as np

from adaptctl.analysis import sliding_bounds as sb
from adaptctl.analysis.design_report import DesignReport, Entry

__all__ = ["sliding_design_report"]


def _ok(flag: bool) -> str:
    return "holds" if flag else "FAILS"


def _hinf_last_row(D: np.ndarray) -> float:
    """``sup_w ||(jwI - D)^-1 e_last||`` on a log grid refined around its peak."""
    m = D.shape[0]
    e = np.zeros(m)
    e[-1] = 1.0
    lam = np.abs(np.linalg.eigvals(D))
    w = np.concatenate([[0.0], np.logspace(np.log10(lam.min()) - 4, np.log10(lam.max()) + 4,
                                           4000)])

    def gain(w):
        return np.array([np.linalg.norm(np.linalg.solve(1j * x * np.eye(m) - D, e)) for x in w])

    g = gain(w)
    k = int(np.argmax(g))
    lo, hi = w[max(k - 1, 0)], w[min(k + 1, w.size - 1)]
    return float(max(g.max(), gain(np.linspace(lo, hi, 200)).max()))


def _eig(v) -> np.ndarray:
    """Sorted eigenvalues; real where the imaginary parts are rounding (repeated roots)."""
    v = np.sort_complex(np.asarray(v, complex))
    return v.real if np.all(np.abs(v.imag) <= 1e-4 * np.maximum(1.0, np.abs(v))) else v


def _identity_20(Gamma, b, sigma):
    n = len(Gamma)
    A = np.eye(n, k=1)
    Acl = A + np.outer(Gamma, np.eye(n)[0])
    want = np.polymul([1.0, sigma], np.asarray(b, float))
    got = np.poly(Acl)
    poly_err = float(np.max(np.abs(got - want)) / np.max(np.abs(want)))
    s = np.array([0.3, 1.0, 3.0 + 2.0j, 10j, 100.0 + 5j])
    tf = np.array([np.linalg.solve(x * np.eye(n) - Acl, np.asarray(b, float))[0] for x in s])
    tf_err = float(np.max(np.abs(tf * (s + sigma) - 1.0)))
    return Acl, poly_err, tf_err


def sliding_design_report(loop, res, *, true, nominal, k_o, k_c, sigma, theta, b=None,
                          margin: float = 0.1, n_samples: int = 40_000, seed: int = 0,
                          printed=None, title: str = "sliding observer-controller design",
                          progress=None) -> DesignReport:
    """The design report of a :class:`~adaptctl.loops.SlidingLoop` and one run of it.

    Parameters
    ----------
    loop : SlidingLoop
    res : SimulationResult
        A run of ``loop`` (its region is where the bounds are taken).
    true, nominal : mapping parameter -> float
        The plant's and the observer's parameters.
    k_o, k_c, sigma, theta : float
        The design values (Remark 4.1, (18), (23)).
    b : sequence of float, optional
        ``[1, b_2, ..., b_n]`` of (18) (default ``(s + 1)^(n-1)``, the loop's).
    margin : float
        Widening of the run's ranges (:func:`~adaptctl.analysis.sliding_bounds.region_of_run`).
    n_samples, seed
        For each maximum (:func:`~adaptctl.design.maxima.maximize_abs`).
    printed : mapping name -> value, optional
        The paper's values, shown beside the computed ones.
    progress : callable(str), optional

    Returns
    -------
    DesignReport
    """
    from adaptctl.design.sliding import equivalent_matrix

    say = progress or (lambda s: None)
    printed = dict(printed or {})
    model = loop.model
    n, rho = model.n, loop.rho
    Gamma, Theta = np.asarray(loop.Gamma), np.asarray(loop.Theta)
    if b is None:  # the loop's own b of (18), or the default the loop took
        from adaptctl.design.sliding import default_b

        b = loop.design.b if len(loop.design.b) else default_b(n)
    b = np.asarray(b, float)
    xi = loop.engine.component("controller").xi
    E: list[Entry] = []

    def add(name, value, formula, note=""):
        E.append(Entry(name, value, formula, printed.get(name), note))

    # -- gains and their identities
    add("Gamma", Gamma, "(18) Gamma = -A_c b - sigma b")
    Acl, poly_err, tf_err = _identity_20(Gamma, b, sigma)
    add("eig(A_c + Gamma c')", _eig(np.linalg.eigvals(Acl)),
        "(20): the roots of (s + sigma) b(s)")
    add("(20) identity", _ok(poly_err < 1e-9 and tf_err < 1e-9),
        "det(sI - A_c - Gamma c') = (s + sigma) b(s), c'(sI - A_c - Gamma c')^-1 b = "
        "1/(s + sigma) (SPR)", f"polynomial rel. err {poly_err:.1e}; transfer function at "
        f"5 points {tf_err:.1e}")
    rb = np.roots(b) if n > 1 else np.array([])
    add("roots of b", _eig(rb), "(18) s^(n-1) + b_2 s^(n-2) + .. + b_n")
    add("b Hurwitz", _ok(bool(np.all(rb.real < 0))), "(18)")
    add("Theta", Theta, "(23) theta_(i+1) = theta_1 C(n-1, i) theta^i")
    D = equivalent_matrix(Theta)
    eD = np.linalg.eigvals(D)
    add("eig(D)", _eig(eD), "(22) the equivalent dynamics on S_o = 0")
    add("D Hurwitz, poles at -theta",
        _ok(bool(np.allclose(eD.real, -theta, rtol=1e-3) and np.all(eD.real < 0))), "(23)")
    rxi = np.roots(np.r_[1.0, list(xi)[::-1]]) if len(xi) else np.array([])
    add("roots of xi", _eig(rxi), "(33) s^(rho-1) + xi_(rho-1) s^(rho-2) + .. + xi_1")
    add("xi Hurwitz", _ok(bool(np.all(rxi.real < 0))), "(33)")
    add("k_o > k_c", _ok(k_o > k_c), "Remark 4.1", f"{k_o:g} vs {k_c:g}")

    # -- the region and the bounds
    say("uncertainty bounds (15)-(16): sampling and refining over the run's region ...")
    reg = sb.region_of_run(res, model, true, margin, u_limit=loop.design.u_max)
    run = sb.delta_along_run(model, true, nominal, res)
    B = sb.uncertainty_bounds(model, true, nominal, reg, n_samples=n_samples, seed=seed)
    add("region z = T(x)", np.column_stack([reg.z_lo, reg.z_hi]), "box of the true z over "
        "the run", f"widened by {margin:g} of the width each side")
    add("region z~_2..n", np.column_stack([reg.e_lo, reg.e_hi]),
        "box of z~ = z - z_hat over the run (z_hat_1 = y in the observer's T^-1)")
    add("region u", [reg.u_lo, reg.u_hi], "range of u over the run"
        + (f", clipped to |u| <= {loop.design.u_max:g}" if loop.design.u_max > 0 else ""))
    add("alpha", float(B.alpha.value), "(15) max ||[0, .., 0, Delta_rho, .., Delta_(n-1)]||",
        f"along the run {run['alpha_run']:.6g}; {B.alpha.n_agree}/{B.alpha.n_starts} "
        f"SLSQP starts from the best of {n_samples} samples agree")
    add("max |Delta_n|", float(B.max_abs_delta_n.value), "(16) varphi at epsilon = 0",
        f"along the run {run['max_abs_delta_n']:.6g}")
    d = run["distance"]
    dn = np.abs(run["delta"][:, -1])
    for eps, r in B.varphi[1:]:
        add(f"varphi(epsilon={eps:.4g})", float(r.value),
            "(16) max (|Delta_n| - epsilon ||z~||)^+", f"along the run "
            f"{max(float(np.max(dn - eps * d)), 0.0):.6g}; {r.n_agree}/{r.n_starts} agree")
    add("epsilon_L", float(B.epsilon_L.value), "(16) max ||d psi_hat_on/d(z_2..z_n)|| over "
        "the hull of z and z_hat")
    add("varphi_L", float(B.varphi_L.value), "(16) max |Delta_n| at z_hat = T(x): with "
        "epsilon_L, |Delta_n| <= epsilon_L ||z~|| + varphi_L")
    worst = max(float(np.max(dn - e * d - p)) for e, p in B.pairs())
    add("(16) along the run", _ok(worst <= 0), "every pair covers the run (cross-check)",
        f"max of |Delta_n| - epsilon ||z~|| - varphi {worst:.4g}; max ||z~|| "
        f"{run['max_distance']:.4g}")
    add("(15) along the run", _ok(run["alpha_run"] <= B.alpha.value),
        "alpha covers the run (cross-check)", f"{run['alpha_run']:.6g} <= {B.alpha.value:.6g}")

    # -- the sliding condition (21) along the run
    zt2 = np.abs(res.signal("Y.d1") - res.state("z_hat.2"))
    th1 = np.abs(res.state("theta_o.1"))
    m21 = res.signal("sliding_margin")  # th1 - zt2, recorded by the loop's monitor
    add("max |z~_2| (run)", float(zt2.max()), "z~_2 = z_2 - z_hat_2, true z = T(x)",
        f"theta_1 from {th1[0]:.4g} to {th1[-1]:.4g}")
    add("(21) theta_1 > |z~_2|", _ok(bool(np.all(m21 > 0))), "sliding condition (21), "
        "along the run", f"min margin {float(m21.min()):.4g} at t = "
        f"{float(res.t[int(np.argmin(m21))]):.4g} s")

    # -- what (15)-(16) imply through (22)
    pc = sb.perturbation_check(Theta, float(B.alpha.value), B.pairs())
    eps_sg = 1.0 / _hinf_last_row(D)
    add("epsilon* (Lyapunov)", pc["epsilon_star"], "1/(2 lambda_max(P)), D'P + PD = -I "
        "(Khalil Lemma 9.2)", f"lambda_max(P) = {pc['lambda_max_P']:.4g}")
    add("epsilon (small gain)", eps_sg, "1 / sup_w ||(jwI - D)^-1 e_(n-1)||: Delta_n's row "
        "of (22) is stable for epsilon below it")
    for k, q in enumerate(pc["pairs"]):
        which = ("Lipschitz pair" if k == len(pc["pairs"]) - 1
                 else f"eps={q['epsilon']:.4g}")
        add(f"bound on |z~_2| ({which})", q["bound"],
            "2 lmax (alpha + varphi)/(1 - 2 lmax eps) sqrt(lmax/lmin)",
            f"epsilon < epsilon*: {_ok(q['epsilon_ok'])}; theta_1 > bound: "
            f"{_ok(q['sliding_ok'])}")
    q = sb.perturbation_check(Theta, run["alpha_run"], [(0.0, run["max_abs_delta_n"])])
    q = q["pairs"][0]
    add("bound on |z~_2| (the run's own)", q["bound"], "the same with alpha and varphi = "
        "max |Delta_n| taken along the run", f"theta_1 > bound: {_ok(q['sliding_ok'])}")
    add("epsilon_L < epsilon (small gain)", _ok(B.epsilon_L.value < eps_sg),
        "needed for the Lipschitz pair to prove (22) stable",
        f"{B.epsilon_L.value:.4g} vs {eps_sg:.4g}")
    ok_any = any(q["sliding_ok"] for q in pc["pairs"])
    add("(15)-(16) imply (21)", _ok(ok_any), "some pair gives theta_1 > bound on |z~_2|",
        "a sufficient condition: the run's (21) is measured above")
    data = {"bounds": B.as_dict(), "perturbation": pc, "epsilon_small_gain": eps_sg,
            "run": {k: v for k, v in run.items() if k not in ("delta", "distance")},
            "sliding_margin_min": float(m21.min()), "max_abs_z_tilde_2": float(zt2.max())}
    return DesignReport(title, tuple(E), data)
