"""The whole design of Khalil's adaptive output feedback, computed, with a report.

Khalil, Lecture 4, slides 9-16 (state feedback: ``K``, ``P``, the sets and constants, the
saturation levels) and slide 21 (the high-gain observer); spec A.3-A.8. Given a model in
input-output form and the sets, :func:`khalil_design` computes, in order,

=====================  ==============================================================
``K``, ``A_m``         ``A_m = A - bK`` Hurwitz (slide 9)
``P``                  ``P A_m + A_m'P = -Q`` (scipy.linalg), or checked if given
``c1``                 ``max_{E0} e'Pe`` (exact over the vertices of a box ``E0``)
``c2``                 ``max 1/2 (theta_hat - theta)' Gamma^-1 (theta_hat - theta)``
``c3``, ``c4``         ``c1 + c2 < c3 < c4``; ``E1 = {e'Pe <= c4}``
``c0``                 ``lambda_min(Q) / lambda_max(P)`` (slide 22)
``Z``                  bound on the input integrators over ``E1`` (m > 0; slide 14)
``S``, ``S_i``         ``max |psi|``, ``max |phi_i|`` over ``E1 x Z x Y_R x Omega_delta``
=====================  ==============================================================

and compares each with the value the lecture prints, if any. A printed saturation level
below the computed maximum is reported as *not a valid bound*, together with the level
``c`` of the ellipsoid ``{e'Pe <= c}`` on which it would be (Example 1: the printed
10.1 / 10 / 32.2 are the maxima over ``c ~ 2.5``, about half of ``c4 = 4.8``; spec A.10).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from adaptctl.analysis.design_cache import reporter
from adaptctl.analysis.excitation import excitation_level, regressor_along_reference
from adaptctl.analysis.zero_dynamics import zero_dynamics_bound
from adaptctl.components.controller import CertaintyEquivalenceController
from adaptctl.design.lyapunov import lyapunov_P
from adaptctl.design.maxima import ellipsoid_extent, maximize_abs
from adaptctl.design.polynomials import chain_matrices, check_hurwitz, observer_poles, tracking_matrix
from adaptctl.design.gain import gain_range
from adaptctl.design.sets import Box, Ellipsoid, c1_box, c2_box, c2_ellipsoid
from adaptctl.errors import DesignError
from adaptctl.components.controller import output_slices
from adaptctl.components.evaluate import controller_values


@dataclass(frozen=True)
class Entry:
    """One design constant: its value, how it was obtained, and the printed value."""

    name: str
    value: object
    formula: str
    printed: object = None
    note: str = ""

    def as_dict(self) -> dict:
        return {"name": self.name, "value": _plain(self.value), "formula": self.formula,
                "printed": _plain(self.printed), "note": self.note}


def _plain(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, complex):
        return [v.real, v.imag]
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, (float, np.floating)):
        return f"{v:.6g}"
    if isinstance(v, complex):
        return f"{v.real:.4g}{v.imag:+.4g}j"
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


@dataclass(frozen=True)
class DesignReport:
    """Every constant of the design with its formula; ``as_dict`` for JSON, ``to_text`` to read."""

    title: str
    entries: tuple[Entry, ...]
    data: dict = field(default_factory=dict)

    def __getitem__(self, name: str):
        for e in self.entries:
            if e.name == name:
                return e.value
        raise KeyError(f"no design constant {name!r}; have: "
                       + ", ".join(e.name for e in self.entries))

    def entry(self, name: str) -> Entry:
        for e in self.entries:
            if e.name == name:
                return e
        raise KeyError(name)

    def as_dict(self) -> dict:
        return {"title": self.title, "entries": [e.as_dict() for e in self.entries],
                "data": {k: _plain(v) for k, v in self.data.items()}}

    def to_json(self) -> str:
        return json.dumps(self.as_dict(), indent=2, default=_plain)

    def to_text(self) -> str:
        rows = [(e.name, _fmt(e.value), _fmt(e.printed), e.formula + (f"  [{e.note}]" if e.note else ""))
                for e in self.entries]
        w0 = max(len(r[0]) for r in rows)
        w1 = min(max(len(r[1]) for r in rows), 44)
        w2 = max(max(len(r[2]) for r in rows), len("printed"))
        lines = [self.title, "=" * len(self.title),
                 f"{'constant':<{w0}}  {'computed':<{w1}}  {'printed':<{w2}}  how"]
        for r in rows:
            lines.append(f"{r[0]:<{w0}}  {r[1]:<{w1}}  {r[2]:<{w2}}  {r[3]}")
        return "\n".join(lines)


def _saturation_fun(ctrl, n, m, p, ellipsoid=None):
    # ellipsoid: theta_hat in Omega_delta itself, from the cube [-1, 1]^p (Ellipsoid.from_cube)
    def fun(E, W):
        TH = W[:, m + n + 1:] if ellipsoid is None else ellipsoid.from_cube(W[:, m + n + 1:])
        out = controller_values(ctrl, E, W[:, :m], W[:, m:m + n + 1], TH)
        sl = output_slices(p)  # psi and the unsaturated phi_i, by the controller's layout
        return out[:, [sl["psi"].start] + list(range(sl["phi"].start, sl["phi"].stop))]
    return fun


def khalil_design(model, *, K: Sequence[float], omega: Box, delta: float, gamma,
                  yr_bounds: Sequence[float], Q=None, P=None, E0: Sequence[float] | None = None,
                  c1: float | None = None, c4: float | None = None, c3: float | None = None,
                  z0_bounds: Sequence[float] | None = None, z_bound: Sequence[float] | None = None,
                  observer_alpha: Sequence[float] | None = None, eps: float | None = None,
                  printed: Mapping[str, object] | None = None, initial_errors=(),
                  reference=None, theta_true=None, pe_window: float | None = None,
                  pe_horizon: float | None = None,
                  explain_printed: bool = True, n_samples: int = 200_000, seed: int = 0,
                  title: str = "adaptive output-feedback design",
                  progress: Callable[[str], None] | None = None) -> DesignReport:
    """Compute the design constants of slides 9-16 and 21 and compare them with printed values.

    Parameters
    ----------
    model : IOModel
    K : sequence of float, shape (n,)
    omega : Box or Ellipsoid
        ``Omega``, the set of the true parameter. An ellipsoid (the smooth projection of
        Pomet and Praly) is used as itself: ``c2`` and the gain's extremes over ``theta``
        in closed form, the saturation maxima over ``theta_hat`` in the ellipsoid
        ``Omega_delta`` (sampled and refined through :meth:`Ellipsoid.from_cube`); only
        the zero-dynamics bound (``m > 0``) uses its bounding box.
    delta : float
        Projection margin; ``Omega_delta = Omega`` enlarged by ``delta`` (for an
        ellipsoid, ``{P <= delta}``: the level ``1 + delta``).
    gamma : float or sequence, shape (p,)
        ``Gamma = diag(gamma)``.
    yr_bounds : sequence of float, shape (n + 1,)
        ``|y_r^(k)| <= yr_bounds[k]``, ``k = 0..n`` (the set ``Y_R``).
    Q, P : ndarray, shape (n, n)
        Give ``Q`` (default ``I``) and get ``P`` from the Lyapunov equation, or give ``P``.
    E0 : sequence of float, shape (n,), optional
        Box ``{|e_i| <= E0_i}`` of initial errors; or give ``c1`` (``E0 = {e'Pe <= c1}``).
    c4, c3 : float, optional
        Chosen levels; defaults ``c4 = 1.1 (c1 + c2)`` and ``c3 = (c1 + c2 + c4) / 2``.
    z0_bounds : sequence of float, shape (m,), optional
        ``Z0`` (default ``z(0) = 0``).
    z_bound : sequence of float, shape (m,), optional
        Use this bound on ``|z_i|`` for the saturation levels (the lecture's printed one)
        instead of the computed one; both are reported.
    observer_alpha, eps : optional
        The high-gain observer, to report its poles ``roots / eps``.
    printed : mapping, optional
        Values the document prints, keyed by entry name (``"S"``, ``"S_1"``, ``"c2"``,
        ``"z_bound"``, ...), shown beside the computed ones.
    initial_errors : sequence of arrays, shape (n,)
        Initial errors to test against ``E0`` (``e(0)'Pe(0) <= c1``?).
    reference, theta_true : optional
        With both, the regressor ``w_r`` along the reference and its windowed excitation
        level are reported (slides 17-20), over ``pe_horizon`` seconds (default 60) with
        windows of ``pe_window`` seconds (default 20).
    explain_printed : bool
        For a printed saturation level below the computed maximum, find the ellipsoid
        level on which it would be the maximum (a few extra maximisations).
    n_samples, seed : int
        Sampling of :func:`adaptctl.design.maxima.maximize_abs`.
    title : str
    progress : callable(str), optional
        Called with one line as each step starts (``"design: saturation maxima ..."``);
        default: the callback installed by
        :func:`adaptctl.analysis.design_cache.reporting_to`, if any.
    """
    say = reporter(progress)
    n, m, p = model.n, model.m, model.p
    printed = dict(printed or {})
    E: list[Entry] = []

    def add(name, value, formula, note=""):
        E.append(Entry(name, value, formula, printed.get(name), note))

    K = np.asarray(K, dtype=float)
    if K.shape != (n,):
        raise DesignError(f"K must have {n} entries, got {K.size}")
    _, b, _ = chain_matrices(n)
    Am = tracking_matrix(K)
    check_hurwitz(K[::-1], "A_m = A - bK (the gain K)")
    roots = np.linalg.eigvals(Am)
    add("K", K, "A_m = A - bK Hurwitz (slide 9)")
    add("eig(A_m)", sorted(roots, key=lambda z: (z.real, z.imag)),
        "roots of s^n + K_n s^(n-1) + ... + K_1")
    gam = np.broadcast_to(np.asarray(gamma, dtype=float), (p,)) if np.ndim(gamma) == 0 \
        else np.asarray(gamma, dtype=float)
    if gam.shape != (p,) or not np.all(np.isfinite(gam)) or np.any(gam <= 0):
        raise DesignError(f"gamma must be > 0, a number or one per parameter ({p}); got {gamma}")
    yb_in = np.asarray(yr_bounds, dtype=float).ravel()
    if yb_in.size not in (1, n + 1) or not np.all(np.isfinite(yb_in)) or np.any(yb_in < 0):
        raise DesignError(f"yr_bounds must give |y_r^(k)| <= b_k for k = 0..{n} ({n + 1} "
                          f"numbers >= 0), got {_fmt(yb_in)}")
    if E0 is not None and np.asarray(E0, dtype=float).ravel().size != n:
        raise DesignError(f"E0 must give {n} half-widths |e_i| <= E0_i, "
                          f"got {_fmt(np.ravel(np.asarray(E0, dtype=float)))}")
    for name, M in (("Q", Q), ("P", P)):
        if M is not None:
            M = np.asarray(M, dtype=float)
            if M.shape != (n, n) or not np.all(np.isfinite(M)):
                raise DesignError(f"{name} must be a finite {n} x {n} matrix, got shape {M.shape}")
            if np.max(np.abs(M - M.T)) > 1e-12 * max(1.0, np.max(np.abs(M))) or \
                    np.linalg.eigvalsh(0.5 * (M + M.T)).min() <= 0:
                raise DesignError(f"{name} must be symmetric positive definite",
                                  hint="e.g. Q = I (the default)")
    say(f"design: K, P (Lyapunov), the sets and c1..c4 (n = {n}, m = {m}, p = {p})")
    if P is None:
        Qm = np.eye(n) if Q is None else np.asarray(Q, dtype=float)
        Pm = lyapunov_P(Am, Qm)
        add("P", Pm, "P A_m + A_m'P = -Q (scipy.linalg.solve_continuous_lyapunov)")
    else:
        Pm = np.asarray(P, dtype=float)
        Qm = -(Pm @ Am + Am.T @ Pm)
        if np.linalg.eigvalsh(0.5 * (Qm + Qm.T)).min() <= 0:
            raise DesignError("the given P does not make P A_m + A_m'P negative definite",
                              hint="give Q instead and let the library solve for P")
        add("P", Pm, "given; Q = -(P A_m + A_m'P) checked > 0")
    add("Q", Qm, "Q = -(P A_m + A_m'P)")
    lamP = np.linalg.eigvalsh(Pm)
    add("eig(P)", lamP, "eigenvalues of P")
    add("2Pb", 2 * Pm @ b, "so that 2 e'Pb = (2Pb) . e")
    ell = omega if isinstance(omega, Ellipsoid) else None
    od = omega.enlarged(delta)
    add("Omega", str(omega), "given")
    add("Omega_delta", str(od), "Omega enlarged by delta (slide 12)" if ell is None else
        "{P <= delta}, P = (theta - c)'E(theta - c) - 1 (Pomet and Praly, 1992)")
    if ell is None and not model.state_dependent_gain:
        add("min|g0+theta'g|", model.check_gain(od), "over the vertices of Omega_delta (slide 3)")
    elif not model.state_dependent_gain:
        gr = gain_range(model, None, 1.0, np.zeros(n + 1), od)
        add("min|g0+theta'g|", gr.g_min, "over the ellipsoid Omega_delta (slide 3)", gr.method)
    if c1 is None:
        if E0 is None:
            raise DesignError("give E0 (a box of initial errors) or c1 (E0 = {e'Pe <= c1})")
        c1v = c1_box(Pm, E0)
        add("c1", c1v, f"max e'Pe over the 2^{n} vertices of E0 = {{|e_i| <= {_fmt(list(E0))}}} (exact)")
    else:
        c1v = float(c1)
        add("c1", c1v, "chosen: E0 = {e'Pe <= c1}")
    if ell is None:
        c2v = c2_box(omega, delta, gamma)
        add("c2", c2v, "sum_i (b_i - a_i + delta)^2 / (2 gamma_i) (exact, separable; slide 14)")
    else:
        c2v = c2_ellipsoid(omega, delta, gam)
        add("c2", c2v, "(1 + sqrt(1 + delta))^2 lambda_max(L^-1 Gamma^-1 L^-T) / 2, E = LL' "
            "(exact over the ellipsoids; slide 14)")
    if c4 is None:
        c4v = 1.1 * (c1v + c2v)
        c4_note = "chosen: 1.1 (c1 + c2)"
    else:
        c4v = float(c4)
        c4_note = "given"
    if not c4v > c1v + c2v:
        raise DesignError(f"c4 = {c4v:g} must exceed c1 + c2 = {c1v + c2v:g} (slide 14)",
                          hint="enlarge c4 or shrink E0, Omega or 1/gamma")
    c3v = 0.5 * (c1v + c2v + c4v) if c3 is None else float(c3)
    if not (c1v + c2v < c3v < c4v):
        raise DesignError(f"need c1 + c2 < c3 < c4, got {c1v + c2v:g}, {c3v:g}, {c4v:g}")
    add("c1+c2", c1v + c2v, "must be < c3 < c4")
    add("c3", c3v, "chosen: (c1 + c2 + c4)/2" if c3 is None else "given")
    add("c4", c4v, c4_note + "; E1 = {e'Pe <= c4}")
    c0 = float(np.linalg.eigvalsh(0.5 * (Qm + Qm.T)).min() / lamP.max())
    add("c0", c0, "lambda_min(Q) / lambda_max(P) (slide 22)")
    add("max_E1|e_i|", [ellipsoid_extent(Pm, c4v, np.eye(n)[i]) for i in range(n)],
        "sqrt(c4 (P^-1)_ii) (exact)")
    add("max_E1|2e'Pb|", ellipsoid_extent(Pm, c4v, 2 * Pm @ b), "sqrt(c4 (2Pb)'P^-1(2Pb)) (exact)")
    for k, e0 in enumerate(initial_errors):
        e0 = np.asarray(e0, dtype=float)
        v = float(e0 @ Pm @ e0)
        add(f"e(0)'Pe(0) [{k + 1}]", v, f"e(0) = {_fmt(e0)}",
            "inside E0" if v <= c1v else "outside E0 (c1): the theory's sufficient condition "
            "does not cover it")
    yb = np.broadcast_to(np.asarray(yr_bounds, dtype=float), (n + 1,))
    data = {"P": Pm, "Q": Qm, "K": K, "c1": c1v, "c2": c2v, "c3": c3v, "c4": c4v}
    if model.state_dependent_gain:  # slide 7: the sign condition over E1 x Y_R x Omega_delta
        say("design: the sign of g0(X, z) + theta'g(X, z) over E1 x Y_R x Omega_delta")
        gr = gain_range(model, Pm, c4v, yb, od, seed=seed)
        data["gain_range"] = gr.as_dict()
        add("min|g0+theta'g|", gr.g_min, "over E1 x Y_R x Omega_delta, X = e + Y_r "
            "(slides 3, 7)", gr.method)
        add("range g0+theta'g", [gr.lo, gr.hi], "its smallest and largest values there",
            "the sign condition holds")
    zb = np.zeros(m)
    if m > 0:
        say(f"design: zero-dynamics bound over E1 x Y_R x Omega (m = {m})")
        zr = zero_dynamics_bound(model, Pm, c4v, yb[:n],
                                 omega if ell is None else ell.bounding_box(), z0_bounds,
                                 seed=seed)
        data["zero_dynamics"] = zr.as_dict()
        add("zero dynamics", "contracting" if zr.contracting else "NOT shown bounded",
            f"max mu(dF/dzeta) = {-zr.rate:.4g} over {zr.n_samples} samples", zr.method)
        add("max|F(0,x,theta)|", zr.forcing_max, "zero-dynamics forcing over E1 x Y_R x Omega")
        add("z_bound", list(zr.z_max), "|zeta| bound + max|x_(n-m+i)|/|g| (slides 6, 14)",
            f"simulated max |z| = {_fmt(list(zr.sim_z_max))}")
        if z_bound is not None:
            zb = np.broadcast_to(np.asarray(z_bound, dtype=float), (m,)).copy()
            ok = zr.contracting and np.all(zb >= np.asarray(zr.z_max))
            E[-1] = Entry("z_bound", list(zr.z_max), E[-1].formula, printed.get("z_bound", list(zb)),
                          E[-1].note + ("; the printed bound is valid" if ok else
                                        "; the printed bound is NOT shown valid"))
        elif zr.contracting:
            zb = np.asarray(zr.z_max)
        else:
            raise DesignError("the zero dynamics were not shown bounded over E1, so there is "
                              "no set Z for the saturation levels",
                              hint="give z_bound explicitly, or check the minimum-phase "
                                   "assumption of slide 6")
    # saturation levels
    ctrl = CertaintyEquivalenceController(model, K=tuple(K), P=Pm)
    th_lo, th_hi = (od.lo, od.hi) if ell is None else (-np.ones(p), np.ones(p))
    lo_w = np.concatenate([-zb, -yb, th_lo])
    hi_w = np.concatenate([zb, yb, th_hi])
    fun = _saturation_fun(ctrl, n, m, p, None if ell is None else od)
    say(f"design: saturation levels S, {'S_1' if p == 1 else f'S_1..S_{p}'}: maxima over "
        f"E1 x Y_R x Omega_delta"
        f"{' x Z' if m else ''} ({n_samples} samples, then local refinement)")
    res = maximize_abs(fun, Pm, c4v, lo_w, hi_w, n_samples=n_samples, seed=seed)
    names = ["S"] + [f"S_{j + 1}" for j in range(p)]
    what = ["|psi|"] + [f"|phi_{j + 1}| ({model.theta_names[j]})" for j in range(p)]
    zs = f" x Z(|z| <= {_fmt(list(zb))})" if m else ""
    for name, w, r in zip(names, what, res):
        note = f"{r.n_agree}/{r.n_starts} refinements agree"
        pv = printed.get(name)
        if pv is not None:
            note += ("; printed level is a valid bound" if pv >= r.value * (1 - 1e-9) else
                     "; printed level is BELOW the maximum")
        if ell is not None:
            note += "; theta_hat over the ellipsoid Omega_delta itself (from the cube)"
        E.append(Entry(name, r.value, f"max {w} over E1 x Y_R x Omega_delta{zs}", pv, note))
    data["saturation_maxima"] = {nm: r.as_dict() for nm, r in zip(names, res)}
    if explain_printed:
        low = [(j, nm) for j, nm in enumerate(names)
               if printed.get(nm) is not None and printed[nm] < res[j].value]
        if low:
            say(f"design: the ellipsoid levels of the printed {', '.join(nm for _, nm in low)}")
            ce = _effective_levels(fun, Pm, c4v, lo_w, hi_w, [(j, printed[nm]) for j, nm in low],
                                   seed)
            for (j, nm), c in zip(low, ce):
                add(f"c_eff({nm})", c, f"the level c at which max over {{e'Pe <= c}} equals "
                    f"the printed {nm} = {printed[nm]:g}", f"c4 = {c4v:g}; ratio {c / c4v:.3f}")
    if reference is not None and theta_true is not None:
        Tpe = 60.0 if pe_horizon is None else float(pe_horizon)
        win = 20.0 if pe_window is None else float(pe_window)
        say(f"design: excitation of the regressor along the reference over {Tpe:g} s")
        tg = np.linspace(0.0, Tpe, int(Tpe * 200) + 1)
        w, _, _ = regressor_along_reference(model, theta_true, reference, tg)
        ex = excitation_level(tg, w, win, t_skip=min(10.0, Tpe - win))
        data["excitation"] = ex.as_dict()
        add("max|w_r|", list(ex.amplitude), "regressor along the reference, w_r = f + g psi "
            "at e = 0, theta_hat = theta (slide 18)")
        add("PE level", ex.level, f"min over windows of lambda_min((1/T) int w_r w_r'), T = {win:g} s",
            "exciting" if ex.exciting else "NOT exciting: weakest direction "
            + _fmt(list(ex.weakest_direction)))
    if observer_alpha is not None and eps is not None:
        add("observer poles", sorted(observer_poles(observer_alpha, eps), key=lambda z: z.imag),
            f"roots of s^n + alpha_1 s^(n-1) + ... + alpha_n, divided by eps = {eps:g} (slide 21)")
    return DesignReport(title=title, entries=tuple(E), data=data)


def _effective_levels(fun, P, c4, lo, hi, targets, seed, iters: int = 14):
    """Bisection on ``c`` so that ``max |f_j|`` over ``{e'Pe <= c}`` equals each target."""
    out = []
    for j, target in targets:
        a, b = 1e-6 * c4, c4
        for _ in range(iters):
            mid = 0.5 * (a + b)
            val = maximize_abs(lambda E, W: fun(E, W)[:, j], P, mid, lo, hi, n_samples=30_000,
                               n_starts=6, seed=seed)[0].value
            a, b = (mid, b) if val < target else (a, mid)
        out.append(0.5 * (a + b))
    return out
