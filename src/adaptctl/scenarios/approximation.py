"""Approximation-based adaptive control of a pendulum with unknown friction and gravity:
the ``farrell-polycarpou`` and ``seshagiri-khalil`` scenarios.

Source: Khalil, *High-Gain Observers in Nonlinear Feedback Control*, Lecture 4, slides
48-52 (Farrell and Polycarpou, 2006) and 53-61 (Seshagiri and Khalil, 2000). The equations
are reconstructed in docs/equations.md, section A.13. The slides have no example, so the
plant was chosen here [G]: :mod:`adaptctl.models.pendulum`, with ``y_r = sin t``. Every
family of :mod:`adaptctl.approx` runs through ``--set approximator=...`` and ``--set N=...``.

- ``farrell-polycarpou``: state feedback, as on the slides. The known parts ``f_0, g_0``
  come from the nominal model, and the approximator learns ``f = F - f_0``. The weight
  ``g_hat`` is constant and is projected so that ``g_0 + g_hat >= g_lo - delta_g > 0``.
  There is no robust term and no designed bound (``ultimate_bound`` is null).
- ``seshagiri-khalil``: output feedback with the high-gain observer. ``F`` and ``G`` are
  both approximated, starting from the nominal model's fit. ``e_hat`` is saturated outside
  ``e'Pe <= c``, and the robust term ``v_1`` is on. :func:`adaptctl.design.
  seshagiri_khalil_design` chooses ``gamma``, ``gamma_g`` and ``mu`` for the desired
  ultimate bound ``b`` on ``||e||`` (slides 58-60), from the measured approximation
  error ``lambda``; by default (``design=smooth``) the gains are then capped so that the
  weights move no faster than ``weights_hz`` (1 Hz), which keeps ``u`` smooth in output
  feedback (issue 29), and the slide-60 certificate is reported rather than kept.
- Both take ``robust=projection|sigma|emod|deadzone`` (components/approx_law.py);
  ``farrell-polycarpou`` defaults to the sigma-modification (``sigma = 2e-5``), which keeps
  its weights bounded over long runs.
- ``summary.json`` gets the smoothness of ``u`` (:func:`metrics`).

Integration: Dormand-Prince 5(4). Rodas4's finite-difference Jacobian costs ``N + 2n + 1``
evaluations per Jacobian, and the stiffness here is mild (observer poles ``-1/eps``).
"""

from __future__ import annotations

import itertools
from functools import partial
from math import comb

import numpy as np

from adaptctl.approx import FAMILIES
from adaptctl.components import MultiSineReference, SinusoidReference
from adaptctl.components.approx_controller import ApproximationController
from adaptctl.components.approx_law import ApproximationLaw
from adaptctl.components.approximator import ApproximatorComponent
from adaptctl.components.noise import MeasurementNoise
from adaptctl.components.normal_form_plant import NormalFormPlant
from adaptctl.components.observer import HighGainObserver
from adaptctl.design.lyapunov import lyapunov_P
from adaptctl.design.sets import c1_box
from adaptctl.design.polynomials import gain_for_polynomial, tracking_matrix
from adaptctl.errors import DesignError, ParameterError
from adaptctl.loops.approximation import ApproximationLoop
from adaptctl.models import pendulum as pm
from adaptctl.scenarios.base import COMMON_LIMITS, Param, Scenario, Setup, integrator_params, solver_options
from adaptctl.scenarios.figures import finish
from adaptctl.symbolic.normal_form import NormalFormModel

CITATION_FP = ("Khalil, High-Gain Observers in Nonlinear Feedback Control, Lecture 4, slides "
               "48-52 (Farrell and Polycarpou 2006); reconstruction: adaptctl docs/equations.md "
               "A.13; plant chosen here (docs/approximation-control.md)")
CITATION_SK = ("Khalil, High-Gain Observers in Nonlinear Feedback Control, Lecture 4, slides "
               "53-61 (Seshagiri and Khalil 2000); reconstruction: adaptctl docs/equations.md "
               "A.13; plant chosen here (docs/approximation-control.md)")


def _alpha(n: int) -> tuple[float, ...]:
    """The observer polynomial ``(s + 1)^n``: ``(2, 1)`` for n = 2."""
    return tuple(float(comb(n, i)) for i in range(1, n + 1))


def _common(N: int, T: float, eps: float, n: int = 2, x0=None, state_docs=None) -> tuple[Param, ...]:
    """The parameters both designs take, for a plant of order ``n`` (the pendulum's texts
    for the built-in scenarios: ``state_docs``)."""
    x0 = _default_x0(n) if x0 is None else [float(v) for v in x0]
    if state_docs is None:
        state_docs = [(f"initial x{i + 1} (e(0) = x(0) - (y_r(0), ..., y_r^({n - 1})(0)) must "
                       f"lie in E_0)" if i == 0 else f"initial x{i + 1}", -1e3, 1e3)
                      for i in range(n)]
    e_names = [f"e{i + 1}_max" for i in range(n)]
    e_docs = ["E_0 = {" + ", ".join(f"|e_{i + 1}| <= {e}" for i, e in enumerate(e_names))
              + "} (slide 58)"] + [f"E_0, see {e_names[0]}"] * (n - 1)
    return (
        Param("approximator", "spline", "approximator family of F: " + ", ".join(FAMILIES),
              "G", choices=tuple(FAMILIES)),
        Param("N", float(N), "number of F weights (the family's size closest to N)", "G",
              lo=2.0, hi=5000.0, integer=True),
        Param("pole", 2.0, f"A - BK has the polynomial (s + pole)^{n}", "G", positive=True,
              hi=1e3),
        Param("amplitude", 1.0, "y_r = amplitude sin(frequency t)", "G", lo=0.0, hi=3.0),
        Param("frequency", 1.0, "y_r = amplitude sin(frequency t) [rad/s]", "G",
              positive=True, hi=10.0),
        Param("reference", "sine", "sine: y_r = amplitude sin(frequency t); multisine: "
              "amplitude (0.515 sin(w t) + 0.3 sin(1.618 w t)), w = frequency, a quasi-periodic "
              "orbit that fills a region of X (persistently exciting for the approximator; "
              "the same y_r'(0))", "G", choices=("sine", "multisine")),
        *(Param(f"x{i + 1}_0", x0[i], d, "G", lo=lo, hi=hi)
          for i, (d, lo, hi) in enumerate(state_docs)),
        *(Param(e, 0.2, d, "G", positive=True, hi=10.0) for e, d in zip(e_names, e_docs)),
        Param("c_factor", 2.0, "c = c_factor c_0 (slide 58: c > c_0)", "G", lo=1.0001, hi=1e3),
        Param("g_lo", 0.5, "Theta_g = [g_lo, g_hi]: the known range of the input gain G", "G",
              positive=True, hi=1e3),
        Param("g_hi", 2.0, "Theta_g = [g_lo, g_hi]", "G", positive=True, hi=1e3),
        Param("eps", eps, "high-gain observer epsilon (alpha = "
              + ("(2, 1))" if n == 2 else f"{tuple(int(a) for a in _alpha(n))}, (s + 1)^{n})"), "G", lo=1e-6,
              hi=1.0),
        Param("T", T, "horizon [s]", "G", positive=True, hi=1e6),
        Param("dt_save", 0.01, "save interval [s]", "G", lo=1e-6, hi=1e6),
    )


def _robust_params(default: str, sigma: float) -> tuple[Param, ...]:
    """The robust modification of the weights' law (components/approx_law.py; Ioannou and
    Sun 1996, ch. 8; Farrell and Polycarpou 2006, ch. 5), always with the projection."""
    return (
        Param("robust", default, "the weights' law beside the projection: projection (alone), "
              "sigma (leakage sigma towards the centre of Theta), emod (leakage nu 2|e'PB|), "
              "deadzone (no adaptation while |e'PB| <= s0)", "G",
              choices=("projection", "sigma", "emod", "deadzone")),
        Param("sigma", sigma, "sigma-modification: theta' = Proj(Gamma (2 e'PB psi - sigma "
              "(theta - theta_c)))", "G", lo=0.0, hi=1e3),
        Param("nu", 1.0, "e-modification: theta' = Proj(Gamma (2 e'PB psi - nu 2|e'PB| "
              "(theta - theta_c)))", "G", lo=0.0, hi=1e6),
        Param("s0", 1e-3, "dead zone: theta' = Proj(2 Gamma D(e'PB) psi), D(s) = s - s0 "
              "sat(s/s0)", "G", lo=0.0, hi=1e3),
    )


def _law_options(v: dict) -> dict:
    return {"robust": v["robust"], "sigma": v["sigma"], "nu": v["nu"], "s0": v["s0"]}


def _fp_extra() -> tuple[Param, ...]:
    return (
        *_robust_params("sigma", 2e-5),
        Param("gamma", 200.0, "adaptation gain of the f weights (measured, N = 40, state "
              "feedback: max |e| over the last 10 s 0.093 at gamma = 20, 0.0015 at 200)", "G",
              **COMMON_LIMITS["gamma"]),
        Param("gamma_g", 20.0, "adaptation gain of g_hat", "G", **COMMON_LIMITS["gamma"]),
        *integrator_params(1e-7, 1e-9, "measured: theta_hat.g and u within 1e-3 of dopri5 at "
                           "1e-10 (N = 40, 15 s)", method="dopri5"),
    )


def _sk_extra() -> tuple[Param, ...]:
    return (
        *_robust_params("projection", 2e-5),
        Param("design", "smooth", "the gains: smooth (capped so that the weights move no "
              "faster than weights_hz: smooth u in output feedback; measured at N ~ 40 and "
              "100, every family: the bound met, u_hf_power_share < 1e-4; the slide-60 "
              "certificate is reported, not kept) or certified (the smallest gains that "
              "slide 60 certifies for b: u chatters in output feedback)",
              "G", choices=("smooth", "certified")),
        Param("weights_hz", 1.0, "design=smooth: the weights' speed [Hz] (below the 5 Hz "
              "cut-off of u_hf_power_share)", "G", positive=True, hi=1e3),
        Param("b", 0.5, "desired ultimate bound on ||e|| (slide 60)", "G", positive=True,
              hi=1e3),
        Param("auto_eps", 1.0, "1: in output feedback use min(eps, the design's advised eps), "
              "in state feedback (observer only recorded) max(eps, 1e-2); 0: eps as given (a "
              "warning when above the advice)", "G", lo=0.0, hi=1.0, integer=True),
        Param("g_share", 0.5, "share of the weights' term given to the G weight theta_g (its "
              "regressor u is large: a larger share lowers gamma_g and the stiffness of its "
              "projection)", "G", lo=0.001, hi=0.999),
        Param("split", 0.5, "share of the bound's budget given to the weights' term c2/gamma "
              "(the rest to lambda mu / (k (1 - lambda/k0)))", "G", lo=0.01, hi=0.99),
        *integrator_params(1e-10, 1e-12, "measured: u within 4.5e-4 of dopri5 at 1e-11 (N = "
                           "40, 15 s, design=certified)", method="dopri5"),
    )


#: the pendulum's initial state: texts and limits of x1_0, x2_0
_PENDULUM_STATES = [("initial angle [rad] (e(0) = x(0) - (y_r(0), y_r'(0)) must lie in E_0)",
                     -3.0, 3.0), ("initial angular velocity [rad/s]", -10.0, 10.0)]

FP_PARAMS = _common(100, 50.0, 0.01, x0=(0.1, 0.9), state_docs=_PENDULUM_STATES) + _fp_extra()

#: Seshagiri-Khalil defaults [G], measured (docs/approximation-control.md): auto_eps = 1 uses
#: min(eps = 1e-3, EPS_RATE / the weights' speed) in output feedback, since the designed gamma ~ 1e5 makes the weights
#: as fast as the observer at eps = 1e-2 (spline, N = 40: ||e|| over the last 10 s 0.53 at
#: eps = 1e-2, 0.084 at 1e-3, state feedback 7e-5);
#: rtol 1e-10, since u has bursts (|du/dt| ~ 6e3 /s) that make it sensitive (u within
#: 4.5e-4 of rtol 1e-11 at 1e-10, 1.7e-3 at 1e-9)
SK_PARAMS = _common(100, 30.0, 1e-3, x0=(0.1, 0.9), state_docs=_PENDULUM_STATES) + _sk_extra()


#: family options [G]: the normalized Gaussian memberships at width 1 (in grid spacings)
#: instead of the library's 2, whose heavy overlap makes the fitted weights ill-conditioned
#: (at N = 100 the box Theta needed half-width r = 91 instead of 4, and gamma 1e8 instead
#: of 2e5)
FAMILY_OPTIONS = {"fuzzy": {"width": 1.0}}


def _pendulum_G(X) -> np.ndarray:
    return np.full(len(np.asarray(X)), pm.TRUE["G"])


def _pendulum_G0(X) -> np.ndarray:
    return np.full(len(np.asarray(X)), pm.NOMINAL["G"])


#: the built-in plant: the hand-written kernels and numpy functions of
#: :mod:`adaptctl.models.pendulum` (kept written twice on purpose: the independent reference
#: the plants given once, :mod:`adaptctl.symbolic.normal_form`, are tested against)
PENDULUM = NormalFormModel(
    states=("theta", "omega"), F=pm.pendulum_F, G=pm.pendulum_G, params=pm.TRUE,
    F0=pm.pendulum_F, G0=pm.pendulum_G, nominal=pm.NOMINAL, F_numpy=pm.F_numpy,
    G_numpy=_pendulum_G, F0_numpy=pm.F_nominal, G0_numpy=_pendulum_G0,
    G_constant=pm.TRUE["G"], G0_constant=pm.NOMINAL["G"],
    description="pendulum with unknown friction and gravity",
    texts={"F0": "-(9.81/1.1) sin x1 (nominal model)"})


#: ``d^i/dt^i sin`` at 0: sin, cos, -sin, -cos
_SIN_DERIVATIVES_AT_0 = (0.0, 1.0, 0.0, -1.0)


#: the persistently exciting reference (``reference = multisine``) [G]: ``y_r = A sum_j
#: a_j sin(r_j w t)`` with the incommensurate ratio ``r_2`` = the golden ratio, so that
#: ``(y_r, y_r')`` is quasi-periodic and fills a region instead of tracing one closed curve;
#: ``a_1 + a_2 r_2 = 1`` keeps ``y_r'(0) = A w``, hence ``e(0)``, as for the sine
MULTISINE_RATIOS = (1.0, (1.0 + 5.0 ** 0.5) / 2.0)
MULTISINE_WEIGHTS = (1.0 - 0.3 * MULTISINE_RATIOS[1], 0.3)


def _ref_terms(v: dict, A=None, w=None) -> list[tuple[float, float]]:
    """The sinusoids ``(A_j, w_j)`` of ``y_r``: one for the sine, two for the multisine."""
    A = v["amplitude"] if A is None else A
    w = v["frequency"] if w is None else w
    if v.get("reference", "sine") == "multisine":
        return [(A * a, w * r) for a, r in zip(MULTISINE_WEIGHTS, MULTISINE_RATIOS)]
    return [(A, w)]


def _yr0(v: dict, n: int, A=None, w=None) -> list[float]:
    """``(y_r(0), ..., y_r^(n-1)(0))`` for ``y_r = sum_j A_j sin(w_j t)``."""
    terms = _ref_terms(v, A, w)
    return [sum(a * f ** i * _SIN_DERIVATIVES_AT_0[i % 4] for a, f in terms) if i else 0.0
            for i in range(n)]


def _default_x0(n: int) -> list[float]:
    """``x(0) = Y_r(0) + (0.1, -0.1, 0.1, ...)`` at the default reference (the pendulum's
    ``(0.1, 0.9)`` for n = 2): ``e(0)`` inside the default ``E_0``."""
    return [y + (0.1 if i % 2 == 0 else -0.1)
            for i, y in enumerate(_yr0({}, n, 1.0, 1.0))]


def _x0(v: dict, n: int) -> list[float]:
    return [v[f"x{i + 1}_0"] for i in range(n)]


def _e0(v: dict, n: int = 2) -> list[float]:
    """``e(0) = x(0) - (y_r(0), y_r'(0), ...)`` for ``y_r = A sin(w t)``."""
    if n == 2 and v.get("reference", "sine") == "sine":  # as the built-ins always computed it
        return [v["x1_0"], v["x2_0"] - v["amplitude"] * v["frequency"]]
    return [x - y for x, y in zip(_x0(v, n), _yr0(v, n))]


def _e_max(v: dict, n: int) -> list[float]:
    return [v[f"e{i + 1}_max"] for i in range(n)]


def _check_values(v: dict, plant: NormalFormModel) -> None:
    if not v["g_lo"] < v["g_hi"]:
        raise ParameterError(f"need g_lo < g_hi, got {v['g_lo']:g} >= {v['g_hi']:g}")
    G = plant.G_constant
    if G is not None and not v["g_lo"] <= G <= v["g_hi"]:
        raise ParameterError(f"Theta_g = [{v['g_lo']:g}, {v['g_hi']:g}] must contain the true "
                             f"G = {G:g} (slide 55: theta in Theta)")


def _reference(v: dict):
    if v.get("reference", "sine") == "multisine":
        terms = _ref_terms(v)
        return MultiSineReference(amplitudes=tuple(a for a, _ in terms),
                                  frequencies=tuple(f for _, f in terms))
    return SinusoidReference(amplitude=v["amplitude"], frequency=v["frequency"])


def _yr_bound(v: dict, i: int) -> float:
    """``|y_r^(i)| <= sum_j A_j w_j^i`` (``A w^i`` for the sine)."""
    if v.get("reference", "sine") == "sine":
        return v["amplitude"] * v["frequency"] ** i
    return float(sum(a * f ** i for a, f in _ref_terms(v)))


def _yr_bounds(v: dict, n: int) -> np.ndarray:
    """``|y_r^(i)| <= sum_j A_j w_j^i``, shape (n, 2)."""
    a = np.array([_yr_bound(v, i) for i in range(n)])
    return np.column_stack([-a, a])


def _gains(v: dict, n: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """``K`` of ``(s + pole)^n`` and ``P`` with ``Q = I``."""
    pole = v["pole"]
    coeffs = ([2.0 * pole, pole ** 2] if n == 2  # as the built-in scenarios always did
              else [comb(n, i) * pole ** i for i in range(1, n + 1)])
    K = gain_for_polynomial(coeffs)
    return K, lyapunov_P(tracking_matrix(K), np.eye(n))


def _c0(P: np.ndarray, v: dict, n: int = 2) -> float:
    """``c0 = max e'Pe`` over ``E_0`` (slide 58)."""
    return c1_box(P, tuple(_e_max(v, n)))


def _plant(v: dict, plant: NormalFormModel) -> NormalFormPlant:
    return NormalFormPlant(plant.F, plant.G, plant.params, states=plant.states,
                           x0=tuple(_x0(v, plant.n)), description=plant.description)


def _observer(eps: float, n: int = 2) -> HighGainObserver:
    return HighGainObserver(_alpha(n), eps)


def _setup(loop, v, design: dict, theta_true: dict) -> Setup:
    return Setup(loop=loop, t_final=v["T"], dt_save=v["dt_save"],
                 options=solver_options(v, v["h"] if v["h"] > 0 else None),
                 theta_true=theta_true, design=design, record=loop.record_columns)


def _eps_advice(d, eps: float, warn: bool = True) -> dict:
    """:func:`adaptctl.design.approximation.advised_eps`, with a warning through the design
    reporter when ``eps`` is above it and ``warn``."""
    from adaptctl.analysis.design_cache import reporter
    from adaptctl.design.approximation import EPS_RATE, advised_eps

    out = advised_eps(d)
    if warn and eps > out["eps_advised"]:
        msg = (f"eps = {eps:g} is above {out['eps_advised']:.3g} = {EPS_RATE} / (weights' "
               f"speed {out['adaptation_rate']:.4g} rad/s): output feedback may not recover "
               f"the designed bound; lower eps (--set eps={out['eps_advised']:.2g}), or "
               "let auto_eps=1 choose it, or shrink gamma (raise b or N)")
        out["warning"] = msg
        reporter()(f"warning: {msg}")
    return out


def _box_points(lo, hi, count: int = 256) -> np.ndarray:
    """The corners, the centre and random points of the box ``[lo, hi]``, shape (M, n)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    n = lo.size
    corners = (np.array(list(itertools.product((0.0, 1.0), repeat=n))) if n <= 6
               else np.zeros((0, n)))
    u = np.vstack([corners, np.full((1, n), 0.5),
                   np.random.default_rng(0).uniform(size=(count, n))])
    return lo + u * (hi - lo)


def _nominal_gain(plant: NormalFormModel, lo, hi, design: str) -> float:
    """``G0``, the designer's input gain: a constant (its value over the box X)."""
    if plant.G0_constant is not None:
        return plant.G0_constant
    g = np.asarray(plant.G0_numpy(_box_points(lo, hi)), dtype=float)
    if not np.all(np.isfinite(g)):
        raise DesignError("the designer's G0 is not finite everywhere on the box X",
                          hint="check G0 (or the nominal parameter values)")
    if design == "farrell-polycarpou" and g.max() - g.min() > 1e-12 * max(1.0, abs(g).max()):
        raise DesignError(f"Farrell-Polycarpou here learns a constant correction of a constant "
                          f"known gain g0, but the designer's G0 varies over X "
                          f"([{g.min():.6g}, {g.max():.6g}])",
                          hint="give a constant G0 (the G weight then learns G - g0), or use "
                               "seshagiri-khalil")
    return float(0.5 * (g.max() + g.min()))


def _tracking_X(P, c, v, n) -> list[tuple[float, float]]:
    from adaptctl.design.approximation import tracking_box

    _, lo, hi = tracking_box(P, c, _yr_bounds(v, n))
    return [(float(a), float(b)) for a, b in zip(lo, hi)]


def build_seshagiri_khalil(plant: NormalFormModel, values: dict, feedback: str,
                           scenario: str = "seshagiri-khalil") -> Setup:
    """The Seshagiri-Khalil set-up (slides 53-61) of ``plant`` at the resolved ``values``:
    the design of :func:`adaptctl.design.seshagiri_khalil_design` and its loop. Every
    approximation scenario builds through here, the built-in pendulum, the scenario files
    and :func:`seshagiri_khalil` alike."""
    from adaptctl.design.approximation import seshagiri_khalil_design

    v = values
    n = plant.n
    _check_values(v, plant)
    K, P = _gains(v, n)
    em = _e_max(v, n)
    c = v["c_factor"] * _c0(P, v, n)
    G = plant.G_constant if plant.G_constant is not None else plant.G_numpy
    X = _tracking_X(P, c, v, n)
    g0 = _nominal_gain(plant, [a for a, _ in X], [b for _, b in X], "seshagiri-khalil")
    d = seshagiri_khalil_design(
        plant.F_numpy, G, family=v["approximator"], N=int(v["N"]), K=K,
        yr_bounds=_yr_bounds(v, n), e0_box=[(-e, e) for e in em],
        g_range=(v["g_lo"], v["g_hi"]), b=v["b"], c=c,
        F_prior=plant.F0_numpy, g_initial=min(max(g0, v["g_lo"]), v["g_hi"]),
        split=v["split"], options=FAMILY_OPTIONS.get(v["approximator"]), g_share=v["g_share"],
        gains=v["design"], weights_hz=v["weights_hz"],
        yrn_bound=_yr_bound(v, n))
    auto = bool(v["auto_eps"])
    advice = _eps_advice(d, v["eps"], warn=not auto and feedback == "output")
    # automatic eps: in output feedback the advised one when smaller; in state feedback the
    # observer is only recorded, so at least 1e-2 (at 1e-3 it alone forced 354 000 steps
    # in 30 s instead of 25 000)
    eps = v["eps"] if not auto else (min(v["eps"], advice["eps_advised"])
                                     if feedback == "output" else max(v["eps"], 1e-2))
    loop = ApproximationLoop.seshagiri_khalil(d, _plant(v, plant), _reference(v), eps=eps,
                                              alpha=_alpha(n), feedback=feedback,
                                              noise=MeasurementNoise(),
                                              law_options=_law_options(v))
    design = d.summary()
    design.update(advice)
    design["eps"] = eps
    design["scenario"] = scenario
    e0 = _e0(v, n)
    design["e0"] = e0
    design["e0_in_E0"] = bool(all(abs(a) <= e for a, e in zip(e0, em)))
    design["ultimate_bound"] = d.b
    return _setup(loop, v, design, {"g": d.setup.g_star})


def build_farrell_polycarpou(plant: NormalFormModel, values: dict, feedback: str,
                             scenario: str = "farrell-polycarpou") -> Setup:
    """The Farrell-Polycarpou set-up (slides 49-52) of ``plant`` at the resolved
    ``values``; the one builder of every such scenario (see :func:`build_seshagiri_khalil`)."""
    from adaptctl.design.approximation import approximation_setup

    v = values
    n = plant.n
    _check_values(v, plant)
    K, P = _gains(v, n)
    # X as for Seshagiri-Khalil (slide 58): Y_r's range widened by max |e_i| on e'Pe <= c
    c0 = _c0(P, v, n)
    c = v["c_factor"] * c0
    X = _tracking_X(P, c, v, n)
    g0 = _nominal_gain(plant, [a for a, _ in X], [b for _, b in X], "farrell-polycarpou")
    G = plant.G_constant if plant.G_constant is not None else plant.G_numpy
    # the total gain g0 + g_hat lies in [g_lo, g_hi]; the weight is g_hat = total - g0
    s = approximation_setup(plant.f_unknown, G, family=v["approximator"],
                            N=int(v["N"]), X=X, F_prior=None, g_range=(v["g_lo"], v["g_hi"]),
                            g_initial=min(max(g0, v["g_lo"]), v["g_hi"]),
                            options=FAMILY_OPTIONS.get(v["approximator"]),
                            require_lambda_below_k0=False)
    law = ApproximationLaw(tuple(np.r_[s.theta_prior, s.g_initial - g0]),
                           tuple(np.r_[s.theta_lo, s.g_lo - g0]),
                           tuple(np.r_[s.theta_hi, s.g_hi - g0]),
                           gamma=v["gamma"], gamma_g=v["gamma_g"], delta_f=s.delta_f,
                           delta_g=s.delta_g, **_law_options(v))
    ctrl = ApproximationController(tuple(K), tuple(P[:, -1]), lam=0.0, k0=s.k0, mu=1.0,
                                   robust=False, f0=plant.F0, g0=plant.G0,
                                   nominal=plant.nominal)
    loop = ApproximationLoop(_plant(v, plant), _reference(v), _observer(v["eps"], n),
                             ApproximatorComponent(s.approximator), ctrl, law,
                             feedback=feedback, noise=MeasurementNoise())
    design = {"scenario": scenario, "setup": s.summary(), "K": K.tolist(),
              "P": P.tolist(), "c0": c0, "c": c,
              "X": X, "g0": g0, "f0": plant.texts.get("F0", ""),
              "gamma": v["gamma"], "gamma_g": v["gamma_g"],
              "ultimate_bound": None,
              "ultimate_bound_note": "Farrell-Polycarpou (slides 49-52) has no robust term: no "
                                     "bound is designed; see seshagiri-khalil"}
    return _setup(loop, v, design, {"g": s.g_star - g0})


def _build_sk(values: dict, feedback: str) -> Setup:
    return build_seshagiri_khalil(PENDULUM, values, feedback)


def _build_fp(values: dict, feedback: str) -> Setup:
    return build_farrell_polycarpou(PENDULUM, values, feedback)


def _e_norm(res, setup) -> np.ndarray:
    """``||e||`` along the run."""
    n = setup.loop.controller.n
    if n == 2:
        return np.hypot(res.signal("e.1"), res.signal("e.2"))
    return np.sqrt(sum(res.signal(f"e.{i + 1}") ** 2 for i in range(n)))


#: the smooth-control measures (issue 29): power above this cut-off counts as high frequency
SMOOTH_CUTOFF_HZ = 5.0


def smoothness_window_start(t_end: float, t_start: float = 0.0) -> float:
    """Start of the window of the smooth-control measures: 10 s after the start (the
    transient of the weights at the defaults), or the second half of a shorter run."""
    return t_start + min(10.0, 0.5 * (t_end - t_start))


def approx_error_on_orbit(res, setup, plant: NormalFormModel, last: float = 10.0) -> float:
    """The rms of ``F(x) - F_hat_T(x)`` over the true states ``x(t)`` of the last ``last``
    seconds, ``F_hat_T`` the approximator with the *final* weights ``theta_f(T)`` (plus the
    known ``f_0`` for Farrell-Polycarpou): how well the approximator has learned F on the
    visited set, unlike ``rms_approx_error_last_10s``, which follows the moving weights.
    Points outside the box X are evaluated at their projection onto it (as the kernel
    does)."""
    loop = setup.loop
    names = list(res.all_state_names)
    th = np.array([res.final_state[names.index(f"w.{i + 1}")] for i in range(loop.N)])
    approx = loop.engine.component("approximator").approximator
    keep = res.t >= res.t[-1] - last
    x = np.column_stack([res.state(f"plant.{s}")[keep] for s in plant.states])
    lo, hi = np.asarray(approx.domain.lo), np.asarray(approx.domain.hi)
    F_hat = approx.evaluate(np.clip(x, lo, hi), th)
    if setup.design.get("g0") is not None:  # Farrell-Polycarpou: F_hat = f_0 + theta'phi
        F_hat = F_hat + np.asarray(plant.F0_numpy(x), dtype=float)
    err = np.asarray(plant.F_numpy(x), dtype=float) - F_hat
    return float(np.sqrt(np.mean(err ** 2)))


def metrics(res, setup, values, plant: NormalFormModel | None = None) -> dict:
    """``summary.json`` additions: the designed ``ultimate_bound`` beside the measured
    ``max ||e||`` over the last 10 s, the approximation error, the weight norm, and the
    smoothness of ``u`` after the transient (:func:`adaptctl.analysis.chattering.smoothness`:
    ``u_hf_power_share`` above 5 Hz on the save grid, ``u_sign_changes_per_s`` and
    ``u_total_variation_per_s`` on a 1 ms grid, resampled from the save grid)."""
    from adaptctl.analysis.chattering import smoothness

    t = res.t
    last = t >= t[-1] - 10.0
    e_norm = _e_norm(res, setup)
    ae = res.signal("approx_error")
    out = {"ultimate_bound": setup.design.get("ultimate_bound"),
           "max_norm_e_last_10s": float(np.max(e_norm[last])),
           "max_approx_error_last_10s": float(np.max(np.abs(ae[last]))),
           "rms_approx_error_last_10s": float(np.sqrt(np.mean(ae[last] ** 2))),
           "final_weight_norm": float(res.signal("weight_norm")[-1]),
           "N": int(setup.loop.N), "approximator": values["approximator"]}
    b = out["ultimate_bound"]
    if b is not None:
        out["bound_met_last_10s"] = bool(out["max_norm_e_last_10s"] <= b)
    if plant is not None and res.final_state is not None:
        out["approx_error_rms_on_orbit"] = approx_error_on_orbit(res, setup, plant)
    try:
        out.update(smoothness(t, res.signal("u"), t0=smoothness_window_start(t[-1], t[0]),
                              cutoff_hz=SMOOTH_CUTOFF_HZ))
    except ParameterError:  # a run too short for the window: the measures are undefined
        out.update({k: None for k in ("u_hf_power_share", "u_sign_changes_per_s",
                                      "u_total_variation_per_s")})
    return out


#: The built-in plant's units (the pendulum of :mod:`adaptctl.models.pendulum`).
PENDULUM_UNITS = {"y": "rad", "u": "N m", "F": "rad/s^2", "plant": "pendulum"}


def _figure(res, setup, values, units=None):
    """The run's six panels; ``units`` (y, u, F and the plant's name) label the axes. A
    user's plant has none declared, so its panels say "units of y" rather than borrowing
    the pendulum's radians."""
    import matplotlib.pyplot as plt

    units = units or {"y": "units of y", "u": "units of u", "F": "units of y^(n)",
                      "plant": setup.design.get("plant") or "the plant"}

    t = res.t
    fig, ax = plt.subplots(3, 2, figsize=(11, 9), constrained_layout=True)
    ax[0, 0].plot(t, res.signal("y"), label="y")
    ax[0, 0].plot(t, res.signal("yr"), "--", label="y_r")
    ax[0, 0].set(title="output and reference", ylabel=f"y, y_r [{units['y']}]")
    ax[0, 0].legend()
    e_norm = _e_norm(res, setup)
    ax[0, 1].semilogy(t, e_norm + 1e-16, label="||e|| (true)")
    b = setup.design.get("ultimate_bound")
    if b is not None:
        ax[0, 1].axhline(b, color="k", ls="--", label=f"designed bound b = {b:g}")
    ax[0, 1].set(title="tracking error norm", ylabel="||e|| [-]")
    ax[0, 1].legend()
    ax[1, 0].plot(t, res.signal("u"))
    ax[1, 0].set(title="u", ylabel=f"u [{units['u']}]")
    ax[1, 1].plot(t, res.signal("F_true"), label="F(x) (true)")
    ax[1, 1].plot(t, res.signal("F_hat"), "--", label="F_hat")
    ax[1, 1].set(title="the unknown function along the trajectory", ylabel=f"F [{units['F']}]")
    ax[1, 1].legend()
    ax[2, 0].plot(t, res.signal("approx_error"))
    ax[2, 0].set(title="approx_error = F(x) - F_hat", ylabel=f"F - F_hat [{units['F']}]")
    ax[2, 1].plot(t, res.signal("weight_norm"), label="||theta_f||")
    ax2 = ax[2, 1].twinx()
    ax2.plot(t, res.signal("theta_hat.g"), "C1", label="theta_hat.g")
    ax[2, 1].set(title="weights: ||theta_f|| (left), theta_hat.g (right)",
                 ylabel="||theta_f|| [-]")
    ax2.set_ylabel("theta_hat.g [-]")
    return finish(fig, ax.flat, setup, values,
                  f"{setup.design.get('scenario', '')} {units['plant']}, {values['approximator']} "
                  f"approximator, N = {setup.loop.N}")


_PENDULUM_FIGURE = partial(_figure, units=PENDULUM_UNITS)


def _loop_names() -> dict:
    return {"eps": "observer.eps"}


def design_report(setup: Setup, title: str):
    """The design of a built set-up as a :class:`~adaptctl.analysis.DesignReport`
    (``adaptctl design``): each computed constant with how it was obtained."""
    from adaptctl.analysis.design_report import DesignReport, Entry

    d = setup.design
    s = d["setup"]
    rows = [("design", d["scenario"], "slides 49-52 (Farrell-Polycarpou) or 53-61 "
             "(Seshagiri-Khalil)"),
            ("K", d["K"], "A - BK has the polynomial (s + pole)^n (slide 56)"),
            ("P", d["P"], "P (A - BK) + (A - BK)'P = -I"),
            ("c0", d["c0"], "max e'Pe over the box E_0 (slide 58)"),
            ("c", d["c"], "c_factor c0 > c0 (slide 58)"),
            ("X", [[a, b] for a, b in zip(s["X"]["lo"], s["X"]["hi"])],
             "Y_r's range widened by max |e_i| on e'Pe <= c (slide 58)"),
            ("family", s["family"], "the approximator of F (--set approximator=...)"),
            ("N", s["N"], "its size closest to the asked N"),
            ("lambda_f", s["lam_f"], "sup |F - theta*' phi| on X, measured on test points "
             "(slide 55)" if d["scenario"].startswith("seshagiri") else
             "sup |(F - f_0) - theta*' phi| on X, measured on test points"),
            ("lambda_g", s["lam_g"], "half-range of G on X (constant G: 0)"),
            ("k0", s["k0"], "g_lo - delta_g: G_hat >= k0 on Theta_hat (slide 55)"),
            ("r", s["r"], "half-width of Theta_f around the prior's weights"),
            ("gamma", d["gamma"], "adaptation gain of the F weights"),
            ("gamma_g", d["gamma_g"], "adaptation gain of the G weight")]
    if d.get("ultimate_bound") is not None:
        rows += [("mu", d["mu"], "robust term's width, from the budget of slide 60"),
                 ("b", d["ultimate_bound"], "desired ultimate bound on ||e|| (slide 60)"),
                 ("eps", d["eps"], "the observer's eps (auto_eps: min(eps, advised))"),
                 ("eps_advised", d["eps_advised"], "0.2 / the weights' speed")]
        rows += [("gains", d.get("gains", "certified"),
                  "design=smooth: gamma, gamma_g capped so that the weights move no faster "
                  "than weights_hz (docs/approximation-control.md); certified: the smallest "
                  "gains slide 60 certifies for b"),
                 ("certified_bound", d.get("certified_bound"),
                  "the b that slide 60 certifies with these gains")]
        if d.get("gains") == "smooth":
            rows.append(("weights_hz", d["weights_hz"], "the smooth design's weights' speed"))
        rows += [(name, [q["lhs"], q["rhs"]], "holds" if q["holds"] else
                  ("not kept (design=smooth)" if d.get("gains") == "smooth" else "FAILS"))
                 for name, q in d["inequalities"].items()]
    else:
        rows.append(("g0", d["g0"], "the known part of G (the designer's G0)"))
    return DesignReport(title=title, entries=tuple(Entry(k, v, f) for k, v, f in rows),
                        data={"design": d})


def _report_of(build, title: str):
    def report(values):
        return design_report(build(values, "state"), title)
    return report


def _own_params(base: tuple[Param, ...], n: int, x0_default: str,
                settings: dict, where: str) -> tuple[Param, ...]:
    """``base`` with the defaults in ``settings`` (tag U), each checked against its limits."""
    from dataclasses import replace

    by_name = {p.name: p for p in base}
    unknown = sorted(set(settings) - set(by_name))
    if unknown:
        raise ParameterError(f"{where}: unknown setting(s) {', '.join(map(repr, unknown))}",
                             hint="valid: " + ", ".join(by_name))
    out = []
    for p in base:
        if p.name in settings:
            value = settings[p.name]
            if isinstance(value, (int, float)) and not isinstance(value, bool) and not p.choices:
                value = float(value)
            try:
                value = p.check(value)
            except ParameterError as exc:
                raise ParameterError(f"{where}: {exc.message}", hint=exc.hint) from None
            p = replace(p, default=value, tag="U", doc=p.doc + f" ({where})")
        out.append(p)
    return tuple(out)


def _own_scenario(kind: str, plant: NormalFormModel, name: str, summary: str | None,
                  citation: str | None, settings: dict, where: str) -> Scenario:

    n = plant.n
    if kind == "farrell-polycarpou":
        base = _common(100, 50.0, 0.01, n=n) + _fp_extra()
        build, cite, loop_names = build_farrell_polycarpou, CITATION_FP, _loop_names()
    else:
        base = _common(100, 30.0, 1e-3, n=n) + _sk_extra()
        build, cite, loop_names = build_seshagiri_khalil, CITATION_SK, {}
    params = _own_params(base, n, "", settings, where)
    builder = partial(_own_build, build, plant, name)
    what = plant.description or f"a plant of order {n} in normal form"
    return Scenario(
        name=name, summary=summary or f"{kind} on {what}",
        citation=citation or cite.replace("plant chosen here (docs/approximation-control.md)",
                                          "the user's plant"),
        params=params, builder=builder,
        figure=partial(_figure, units={"y": "units of y", "u": "units of u",
                                       "F": "units of y^(n)", "plant": "plant"}),
        metrics=partial(metrics, plant=plant),
        loop_names=loop_names, observer_family=False,
        report=_report_of(builder, f"{name}: {kind} design"))


def _own_build(build, plant, name, values, feedback):
    return build(plant, values, feedback, scenario=name)


def _plant_of(F, G, plant_kwargs: dict) -> NormalFormModel:
    from adaptctl.symbolic.normal_form import normal_form

    kw = {k: v for k, v in plant_kwargs.items() if v is not None}
    return normal_form(F, G, **kw)


def farrell_polycarpou(F, G=None, *, states=None, n=None, params=None, nominal=None,
                       F0=None, G0=None, description: str = "",
                       name: str = "farrell-polycarpou-own", summary: str | None = None,
                       citation: str | None = None, **settings) -> Scenario:
    """Farrell-Polycarpou's approximation-based control (slides 49-52) of your plant.

    The plant ``x_n' = F(x) + G(x) u``, ``y = x_1``, is given once: as SymPy expressions
    (or text) in the states and ``params``, or as Python functions of the state vector
    (:mod:`adaptctl.symbolic.normal_form`); the library makes its kernels and its values at
    many points (the design's fits) from that one definition. The designer's model
    ``F0, G0`` (here the known parts ``f_0, g_0``; ``G0`` must be constant) is ``F, G`` at
    the ``nominal`` parameter values, or given.

    Parameters
    ----------
    F, G : str, sympy.Expr or callable, or a NormalFormModel as F (then no G)
    states, n, params, nominal, F0, G0, description
        As in :func:`adaptctl.symbolic.normal_form.from_expressions` (expressions) or
        :func:`~adaptctl.symbolic.normal_form.from_functions` (functions: ``F0``, ``G0``
        required, no ``params``).
    name, summary, citation : str
        The scenario's (``name`` names ``results/NAME``).
    **settings
        Defaults of the scenario's parameters, by the names ``adaptctl params
        farrell-polycarpou`` lists (``approximator``, ``N``, ``pole``, ``x1_0``,
        ``e1_max``, ``g_lo``, ``gamma``, ``T``, ...; ``x<i>_0`` and ``e<i>_max`` for
        each of the n states).

    Returns
    -------
    Scenario
        ``.run()``, ``.build()``, sweeps and the CLI's functions take it as any other.

    Examples
    --------
    >>> sc = farrell_polycarpou("-a*sin(x1) - b*x2", "1", n=2,        # doctest: +SKIP
    ...                         params={"a": 9.81, "b": 0.5}, nominal={"a": 9.0, "b": 0.0},
    ...                         N=40, T=20.0)
    >>> result, setup, values = sc.run(feedback="state")             # doctest: +SKIP
    """
    plant = _plant_of(F, G, dict(states=states, n=n, params=params, nominal=nominal, F0=F0,
                                 G0=G0, description=description or None))
    return _own_scenario("farrell-polycarpou", plant, name, summary, citation, settings,
                         "farrell_polycarpou()")


def seshagiri_khalil(F, G=None, *, states=None, n=None, params=None, nominal=None,
                     F0=None, G0=None, description: str = "",
                     name: str = "seshagiri-khalil-own", summary: str | None = None,
                     citation: str | None = None, **settings) -> Scenario:
    """Seshagiri and Khalil's robust approximation-based control with a high-gain observer
    (slides 53-61) of your plant, designed for the ultimate bound ``b``.

    The arguments are those of :func:`farrell_polycarpou`; the designer's model is the
    prior (the weights start from its fit; ``G0`` gives the G weight's start, its midpoint
    over X when it varies), and the settings add ``b``, ``auto_eps``, ``g_share`` and
    ``split`` (``adaptctl params seshagiri-khalil``).

    Returns
    -------
    Scenario
    """
    plant = _plant_of(F, G, dict(states=states, n=n, params=params, nominal=nominal, F0=F0,
                                 G0=G0, description=description or None))
    return _own_scenario("seshagiri-khalil", plant, name, summary, citation, settings,
                         "seshagiri_khalil()")


FARRELL_POLYCARPOU = Scenario(
    name="farrell-polycarpou",
    summary="adaptive approximation-based feedback linearization (slides 49-52) of a pendulum "
            "with unknown friction and gravity; any approximator family",
    citation=CITATION_FP, params=FP_PARAMS, builder=_build_fp, figure=_PENDULUM_FIGURE,
    metrics=partial(metrics, plant=PENDULUM), loop_names=_loop_names(), observer_family=False,
    report=_report_of(_build_fp, "farrell-polycarpou: design"))

SESHAGIRI_KHALIL = Scenario(
    name="seshagiri-khalil",
    summary="robust adaptive approximation-based control with a high-gain observer (slides 53-61) "
            "of a pendulum with unknown friction and gravity; any approximator family",
    citation=CITATION_SK, params=SK_PARAMS, builder=_build_sk, figure=_PENDULUM_FIGURE,
    # no loop names: with auto_eps = 1 (the default) the observer's eps is min(eps, the
    # design's advice), so a sweep that wrote eps into observer.eps ran another eps than a
    # single run with that value (4622 against 4613 steps at eps = 0.0011): eps rebuilds
    metrics=partial(metrics, plant=PENDULUM), loop_names={}, observer_family=False,
    report=_report_of(_build_sk, "seshagiri-khalil: design"))

__all__ = ["FARRELL_POLYCARPOU", "PENDULUM", "SESHAGIRI_KHALIL", "build_farrell_polycarpou",
           "build_seshagiri_khalil", "design_report", "farrell_polycarpou", "metrics",
           "seshagiri_khalil"]
