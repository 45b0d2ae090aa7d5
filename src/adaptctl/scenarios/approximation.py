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
  error ``lambda``.

Integration: Dormand-Prince 5(4). Rodas4's finite-difference Jacobian costs ``N + 2n + 1``
evaluations per Jacobian, and the stiffness here is mild (observer poles ``-1/eps``).
"""

from __future__ import annotations


import numpy as np

from adaptctl.approx import FAMILIES
from adaptctl.components import SinusoidReference
from adaptctl.components.approx_controller import ApproximationController
from adaptctl.components.approx_law import ApproximationLaw
from adaptctl.components.approximator import ApproximatorComponent
from adaptctl.components.noise import MeasurementNoise
from adaptctl.components.normal_form_plant import NormalFormPlant
from adaptctl.components.observer import HighGainObserver
from adaptctl.design.lyapunov import lyapunov_P
from adaptctl.design.sets import c1_box
from adaptctl.design.polynomials import gain_for_polynomial, tracking_matrix
from adaptctl.errors import ParameterError
from adaptctl.loops.approximation import ApproximationLoop
from adaptctl.models import pendulum as pm
from adaptctl.scenarios.base import COMMON_LIMITS, Param, Scenario, Setup, integrator_params, solver_options
from adaptctl.scenarios.figures import finish

CITATION_FP = ("Khalil, High-Gain Observers in Nonlinear Feedback Control, Lecture 4, slides "
               "48-52 (Farrell and Polycarpou 2006); reconstruction: adaptctl docs/equations.md "
               "A.13; plant chosen here (docs/approximation-control.md)")
CITATION_SK = ("Khalil, High-Gain Observers in Nonlinear Feedback Control, Lecture 4, slides "
               "53-61 (Seshagiri and Khalil 2000); reconstruction: adaptctl docs/equations.md "
               "A.13; plant chosen here (docs/approximation-control.md)")


def _common(N: int, T: float, eps: float) -> tuple[Param, ...]:
    return (
        Param("approximator", "spline", "approximator family of F: " + ", ".join(FAMILIES),
              "G", choices=tuple(FAMILIES)),
        Param("N", float(N), "number of F weights (the family's size closest to N)", "G",
              lo=2.0, hi=5000.0, integer=True),
        Param("pole", 2.0, "A - BK has the polynomial (s + pole)^2", "G", positive=True,
              hi=1e3),
        Param("amplitude", 1.0, "y_r = amplitude sin(frequency t)", "G", lo=0.0, hi=3.0),
        Param("frequency", 1.0, "y_r = amplitude sin(frequency t) [rad/s]", "G",
              positive=True, hi=10.0),
        Param("x1_0", 0.1, "initial angle [rad] (e(0) = x(0) - (y_r(0), y_r'(0)) must lie in "
              "E_0)", "G", lo=-3.0, hi=3.0),
        Param("x2_0", 0.9, "initial angular velocity [rad/s]", "G", lo=-10.0, hi=10.0),
        Param("e1_max", 0.2, "E_0 = {|e_1| <= e1_max, |e_2| <= e2_max} (slide 58)", "G",
              positive=True, hi=10.0),
        Param("e2_max", 0.2, "E_0, see e1_max", "G", positive=True, hi=10.0),
        Param("c_factor", 2.0, "c = c_factor c_0 (slide 58: c > c_0)", "G", lo=1.0001, hi=1e3),
        Param("g_lo", 0.5, "Theta_g = [g_lo, g_hi]: the known range of the input gain G", "G",
              positive=True, hi=1e3),
        Param("g_hi", 2.0, "Theta_g = [g_lo, g_hi]", "G", positive=True, hi=1e3),
        Param("eps", eps, "high-gain observer epsilon (alpha = (2, 1))", "G", lo=1e-6, hi=1.0),
        Param("T", T, "horizon [s]", "G", positive=True, hi=1e6),
        Param("dt_save", 0.01, "save interval [s]", "G", lo=1e-6, hi=1e6),
    )


FP_PARAMS = _common(100, 50.0, 0.01) + (
    Param("gamma", 200.0, "adaptation gain of the f weights (measured, N = 40, state "
          "feedback: max |e| over the last 10 s 0.093 at gamma = 20, 0.0015 at 200)", "G",
          **COMMON_LIMITS["gamma"]),
    Param("gamma_g", 20.0, "adaptation gain of g_hat", "G", **COMMON_LIMITS["gamma"]),
    *integrator_params(1e-7, 1e-9, "measured: theta_hat.g and u within 1e-3 of dopri5 at "
                       "1e-10 (N = 40, 15 s)", method="dopri5"),
)

#: Seshagiri-Khalil defaults [G], measured (docs/approximation-control.md): auto_eps = 1 uses
#: min(eps = 1e-3, EPS_RATE / the weights' speed) in output feedback, since the designed gamma ~ 1e5 makes the weights
#: as fast as the observer at eps = 1e-2 (spline, N = 40: ||e|| over the last 10 s 0.53 at
#: eps = 1e-2, 0.084 at 1e-3, state feedback 7e-5);
#: rtol 1e-10, since u has bursts (|du/dt| ~ 6e3 /s) that make it sensitive (u within
#: 4.5e-4 of rtol 1e-11 at 1e-10, 1.7e-3 at 1e-9)
SK_PARAMS = _common(100, 30.0, 1e-3) + (
    Param("b", 0.5, "desired ultimate bound on ||e|| (slide 60)", "G", positive=True, hi=1e3),
    Param("auto_eps", 1.0, "1: in output feedback use min(eps, the design's advised eps), in "
          "state feedback (observer only recorded) max(eps, 1e-2); 0: eps as given (a "
          "warning when above the advice)", "G", lo=0.0, hi=1.0, integer=True),
    Param("g_share", 0.5, "share of the weights' term given to the G weight theta_g (its "
          "regressor u is large: a larger share lowers gamma_g and the stiffness of its "
          "projection)", "G", lo=0.001, hi=0.999),
    Param("split", 0.5, "share of the bound's budget given to the weights' term c2/gamma "
          "(the rest to lambda mu / (k (1 - lambda/k0)))", "G", lo=0.01, hi=0.99),
    *integrator_params(1e-10, 1e-12, "measured: u within 4.5e-4 of dopri5 at 1e-11 (N = 40, "
                       "15 s)", method="dopri5"),
)


#: family options [G]: the normalized Gaussian memberships at width 1 (in grid spacings)
#: instead of the library's 2, whose heavy overlap makes the fitted weights ill-conditioned
#: (at N = 100 the box Theta needed half-width r = 91 instead of 4, and gamma 1e8 instead
#: of 2e5)
FAMILY_OPTIONS = {"fuzzy": {"width": 1.0}}


def _e0(v: dict) -> list[float]:
    """``e(0) = x(0) - (y_r(0), y_r'(0))`` for ``y_r = A sin(w t)``."""
    return [v["x1_0"], v["x2_0"] - v["amplitude"] * v["frequency"]]


def _check_values(v: dict) -> None:
    if not v["g_lo"] < v["g_hi"]:
        raise ParameterError(f"need g_lo < g_hi, got {v['g_lo']:g} >= {v['g_hi']:g}")
    if not v["g_lo"] <= pm.TRUE["G"] <= v["g_hi"]:
        raise ParameterError(f"Theta_g = [{v['g_lo']:g}, {v['g_hi']:g}] must contain the true "
                             f"G = {pm.TRUE['G']:g} (slide 55: theta in Theta)")


def _reference(v: dict) -> SinusoidReference:
    return SinusoidReference(amplitude=v["amplitude"], frequency=v["frequency"])


def _yr_bounds(v: dict, n: int) -> np.ndarray:
    """``|y_r^(i)| <= A w^i``, shape (n, 2)."""
    a = np.array([v["amplitude"] * v["frequency"] ** i for i in range(n)])
    return np.column_stack([-a, a])


def _gains(v: dict) -> tuple[np.ndarray, np.ndarray]:
    K = gain_for_polynomial([2.0 * v["pole"], v["pole"] ** 2])
    return K, lyapunov_P(tracking_matrix(K), np.eye(2))


def _c0(P: np.ndarray, v: dict) -> float:
    """``c0 = max e'Pe`` over ``E_0`` (slide 58)."""
    return c1_box(P, (v["e1_max"], v["e2_max"]))


def _plant(v: dict) -> NormalFormPlant:
    return NormalFormPlant(pm.pendulum_F, pm.pendulum_G, pm.TRUE, states=("theta", "omega"),
                           x0=(v["x1_0"], v["x2_0"]),
                           description="pendulum with unknown friction and gravity")


def _observer(eps: float) -> HighGainObserver:
    return HighGainObserver((2.0, 1.0), eps)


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


def _build_sk(values: dict, feedback: str) -> Setup:
    from adaptctl.design.approximation import seshagiri_khalil_design

    v = values
    _check_values(v)
    K, P = _gains(v)
    d = seshagiri_khalil_design(
        pm.F_numpy, pm.TRUE["G"], family=v["approximator"], N=int(v["N"]), K=K,
        yr_bounds=_yr_bounds(v, 2), e0_box=[(-v["e1_max"], v["e1_max"]),
                                            (-v["e2_max"], v["e2_max"])],
        g_range=(v["g_lo"], v["g_hi"]), b=v["b"], c=v["c_factor"] * _c0(P, v),
        F_prior=pm.F_nominal, g_initial=min(max(pm.NOMINAL["G"], v["g_lo"]), v["g_hi"]),
        split=v["split"], options=FAMILY_OPTIONS.get(v["approximator"]), g_share=v["g_share"])
    auto = bool(v["auto_eps"])
    advice = _eps_advice(d, v["eps"], warn=not auto and feedback == "output")
    # automatic eps: in output feedback the advised one when smaller; in state feedback the
    # observer is only recorded, so at least 1e-2 (at 1e-3 it alone forced 354 000 steps
    # in 30 s instead of 25 000)
    eps = v["eps"] if not auto else (min(v["eps"], advice["eps_advised"])
                                     if feedback == "output" else max(v["eps"], 1e-2))
    loop = ApproximationLoop.seshagiri_khalil(d, _plant(v), _reference(v), eps=eps,
                                              alpha=(2.0, 1.0), feedback=feedback,
                                              noise=MeasurementNoise())
    design = d.summary()
    design.update(advice)
    design["eps"] = eps
    design["scenario"] = "seshagiri-khalil"
    e0 = _e0(v)
    design["e0"] = e0
    design["e0_in_E0"] = bool(abs(e0[0]) <= v["e1_max"] and abs(e0[1]) <= v["e2_max"])
    design["ultimate_bound"] = d.b
    return _setup(loop, v, design, {"g": pm.TRUE["G"]})


def _build_fp(values: dict, feedback: str) -> Setup:
    from adaptctl.design.approximation import approximation_setup, tracking_box

    v = values
    _check_values(v)
    K, P = _gains(v)
    # X as for Seshagiri-Khalil (slide 58): Y_r's range widened by max |e_i| on e'Pe <= c
    c0 = _c0(P, v)
    c = v["c_factor"] * c0
    _, lo, hi = tracking_box(P, c, _yr_bounds(v, 2))
    X = [(float(a), float(b)) for a, b in zip(lo, hi)]
    g0 = pm.NOMINAL["G"]
    # the total gain g0 + g_hat lies in [g_lo, g_hi]; the weight is g_hat = total - g0
    s = approximation_setup(pm.f_unknown, pm.TRUE["G"], family=v["approximator"],
                            N=int(v["N"]), X=X, F_prior=None, g_range=(v["g_lo"], v["g_hi"]),
                            g_initial=min(max(g0, v["g_lo"]), v["g_hi"]),
                            options=FAMILY_OPTIONS.get(v["approximator"]),
                            require_lambda_below_k0=False)
    law = ApproximationLaw(tuple(np.r_[s.theta_prior, s.g_initial - g0]),
                           tuple(np.r_[s.theta_lo, s.g_lo - g0]),
                           tuple(np.r_[s.theta_hi, s.g_hi - g0]),
                           gamma=v["gamma"], gamma_g=v["gamma_g"], delta_f=s.delta_f,
                           delta_g=s.delta_g)
    ctrl = ApproximationController(tuple(K), tuple(P[:, -1]), lam=0.0, k0=s.k0, mu=1.0,
                                   robust=False, f0=pm.pendulum_F, g0=pm.pendulum_G,
                                   nominal=pm.NOMINAL)
    loop = ApproximationLoop(_plant(v), _reference(v), _observer(v["eps"]),
                             ApproximatorComponent(s.approximator), ctrl, law,
                             feedback=feedback, noise=MeasurementNoise())
    design = {"scenario": "farrell-polycarpou", "setup": s.summary(), "K": K.tolist(), "P": P.tolist(), "c0": c0, "c": c,
              "X": X, "g0": g0, "f0": "-(9.81/1.1) sin x1 (nominal model)",
              "gamma": v["gamma"], "gamma_g": v["gamma_g"],
              "ultimate_bound": None,
              "ultimate_bound_note": "Farrell-Polycarpou (slides 49-52) has no robust term: no "
                                     "bound is designed; see seshagiri-khalil"}
    return _setup(loop, v, design, {"g": pm.TRUE["G"] - g0})


def metrics(res, setup, values) -> dict:
    """``summary.json`` additions: the designed ``ultimate_bound`` beside the measured
    ``max ||e||`` over the last 10 s, the approximation error and the weight norm."""
    t = res.t
    last = t >= t[-1] - 10.0
    e_norm = np.hypot(res.signal("e.1"), res.signal("e.2"))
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
    return out


def _figure(res, setup, values):
    import matplotlib.pyplot as plt

    t = res.t
    fig, ax = plt.subplots(3, 2, figsize=(11, 9), constrained_layout=True)
    ax[0, 0].plot(t, res.signal("y"), label="y (angle)")
    ax[0, 0].plot(t, res.signal("yr"), "--", label="y_r")
    ax[0, 0].set(title="output and reference", ylabel="y, y_r [rad]")
    ax[0, 0].legend()
    e_norm = np.hypot(res.signal("e.1"), res.signal("e.2"))
    ax[0, 1].semilogy(t, e_norm + 1e-16, label="||e|| (true)")
    b = setup.design.get("ultimate_bound")
    if b is not None:
        ax[0, 1].axhline(b, color="k", ls="--", label=f"designed bound b = {b:g}")
    ax[0, 1].set(title="tracking error norm", ylabel="||e|| [-]")
    ax[0, 1].legend()
    ax[1, 0].plot(t, res.signal("u"))
    ax[1, 0].set(title="u (torque)", ylabel="u [N m]")
    ax[1, 1].plot(t, res.signal("F_true"), label="F(x) (true)")
    ax[1, 1].plot(t, res.signal("F_hat"), "--", label="F_hat")
    ax[1, 1].set(title="the unknown function along the trajectory", ylabel="F [rad/s^2]")
    ax[1, 1].legend()
    ax[2, 0].plot(t, res.signal("approx_error"))
    ax[2, 0].set(title="approx_error = F(x) - F_hat", ylabel="F - F_hat [rad/s^2]")
    ax[2, 1].plot(t, res.signal("weight_norm"), label="||theta_f||")
    ax2 = ax[2, 1].twinx()
    ax2.plot(t, res.signal("theta_hat.g"), "C1", label="theta_hat.g")
    ax[2, 1].set(title="weights: ||theta_f|| (left), theta_hat.g (right)",
                 ylabel="||theta_f|| [-]")
    ax2.set_ylabel("theta_hat.g [-]")
    return finish(fig, ax.flat, setup, values,
                  f"{setup.design.get('scenario', '')} pendulum, {values['approximator']} "
                  f"approximator, N = {setup.loop.N}")


def _loop_names() -> dict:
    return {"eps": "observer.eps"}


FARRELL_POLYCARPOU = Scenario(
    name="farrell-polycarpou",
    summary="adaptive approximation-based feedback linearization (slides 49-52) of a pendulum "
            "with unknown friction and gravity; any approximator family",
    citation=CITATION_FP, params=FP_PARAMS, builder=_build_fp, figure=_figure,
    metrics=metrics, loop_names=_loop_names())

SESHAGIRI_KHALIL = Scenario(
    name="seshagiri-khalil",
    summary="robust adaptive approximation-based control with a high-gain observer (slides 53-61) "
            "of a pendulum with unknown friction and gravity; any approximator family",
    citation=CITATION_SK, params=SK_PARAMS, builder=_build_sk, figure=_figure,
    # no loop names: with auto_eps = 1 (the default) the observer's eps is min(eps, the
    # design's advice), so a sweep that wrote eps into observer.eps ran another eps than a
    # single run with that value (4622 against 4613 steps at eps = 0.0011): eps rebuilds
    metrics=metrics, loop_names={})

__all__ = ["FARRELL_POLYCARPOU", "SESHAGIRI_KHALIL", "metrics"]
