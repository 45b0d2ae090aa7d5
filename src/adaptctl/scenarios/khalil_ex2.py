"""Khalil, Lecture 4, Example 2: ``xi_1' = xi_2 + theta xi_1^2`` (n = 3, m = 1), slides 36-42.

Source: Khalil, *High-Gain Observers in Nonlinear Feedback Control*, Lecture 4, Example 2,
slides 36-42; reconstructed in ``docs/equations.md``, section A.11. Plant and input-output form in
:mod:`adaptctl.models.khalil_ex2`.

Design (slides 38-39), all computed by :func:`adaptctl.analysis.khalil_design`::

    K = [2, 4, 3]           (A_m: s^3 + 3 s^2 + 4 s + 2 = (s + 1)(s^2 + 2 s + 2))
    P A_m + A_m'P = -I      (P = [[39/20, 7/5, 1/4], [7/5, 99/40, 19/40], [1/4, 19/40, 13/40]])
    psi = -K e - u - y + y'' - 2 theta_hat (y y' + y'^2 + y y'') + y_r'''
    phi = 4 e'Pb (y y' + y'^2 + y y''),   4 e'Pb = e_1 + 1.9 e_2 + 1.3 e_3
    Omega = [0, 2], delta = 0.1, gamma = 10, c2 = 0.2205, c1 = 2, c4 = 2.4
    |z| <= 33 (printed; computed 16.2), S = 75, S_1 = 25 (printed; computed 48.7, 7.15)
    observer alpha = (2, 4, 3), eps = 0.01;   theta = 1, y_r = 0.1 sin t, 14 s

Reconstruction choices (spec A.11 in ``docs/equations.md``), exposed as parameters:

- "zero initial conditions except y(0) = 1" read as ``xi(0) = (1, 0, 0)`` [R/F]; then
  ``e(0) = (1, 0.9, 2)`` with ``e(0)'Pe(0) = 10.48`` lies *outside* ``E0`` (``c1 = 2``):
  the theory is sufficient only. The figure also shows the run from ``xi_1(0) = 0.45``
  (inside ``E0``), the lecture's second initial condition [G].
- the observer's leading "eps" on the slide is read as a hat glyph [R].
- the disturbance ``d sin(d_freq t)`` on the ``xi_2`` equation (default ``d = 0``) is not
  in the example; it serves the epsilon/disturbance study of slides 46-47 [G].
"""

from __future__ import annotations

import numpy as np

from adaptctl.components import (
    CertaintyEquivalenceController,
    Disturbance,
    HighGainObserver,
    ProjectionLaw,
    SinusoidReference,
)
from adaptctl.design import Box, lyapunov_P, observer_gains, observer_poles, tracking_matrix
from adaptctl.errors import DesignError
from adaptctl.models.khalil_ex2 import ex2_model, ex2_plant
from adaptctl.scenarios.base import Param, Scenario, Setup, integrator_params, solver_options
from adaptctl.loops import KhalilLoop
from adaptctl.scenarios.figures import finish
from adaptctl.sim.simulate import default_step

CITATION = ("Khalil, High-Gain Observers in Nonlinear Feedback Control, Lecture 4, "
            "Example 2, slides 36-42; reconstruction: adaptctl docs/equations.md A.11")

PRINTED = {"c2": 0.2205, "z_bound": [33.0], "S": 75.0, "S_1": 25.0, "c4": 2.4, "c1": 2.0}

PARAMS = (
    Param("theta", 1.0, "true theta (xi_1' = xi_2 + theta xi_1^2)", "C", lo=-1e6, hi=1e6),
    Param("k1", 2.0, "K = [k1, k2, k3], A_m polynomial s^3 + k3 s^2 + k2 s + k1",
          "C", lo=-1e6, hi=1e6),
    Param("k2", 4.0, "K = [k1, k2, k3]", "C", lo=-1e6, hi=1e6),
    Param("k3", 3.0, "K = [k1, k2, k3]", "C", lo=-1e6, hi=1e6),
    Param("gamma", 10.0, "adaptation gain", "C", positive=True, hi=1e8),
    Param("delta", 0.1, "projection margin", "C", positive=True, hi=1e6),
    Param("theta_min", 0.0, "Omega = [theta_min, theta_max]", "C", lo=-1e6, hi=1e6),
    Param("theta_max", 2.0, "Omega = [theta_min, theta_max]", "C", lo=-1e6, hi=1e6),
    Param("eps", 0.01, "high-gain observer epsilon", "C", lo=1e-6, hi=1.0),
    Param("alpha1", 2.0, "observer polynomial s^3 + alpha1 s^2 + alpha2 s + alpha3",
          "C", lo=-1e6, hi=1e6),
    Param("alpha2", 4.0, "observer polynomial", "C", lo=-1e6, hi=1e6),
    Param("alpha3", 3.0, "observer polynomial", "C", lo=-1e6, hi=1e6),
    Param("saturation", "printed", "saturation levels: the printed S, S1 or the computed maxima",
          "C", choices=("printed", "computed")),
    Param("S", 75.0, "saturation level of psi (printed; computed max 48.7)",
          "C", positive=True, hi=1e9),
    Param("S1", 25.0, "saturation level of phi (printed; computed max 7.15)",
          "C", positive=True, hi=1e9),
    Param("z_bound", 33.0, "|z| bound used for the saturation maxima (printed; computed 16.2)",
          "C", positive=True, hi=1e9),
    Param("c1", 2.0, "E0 = {e'Pe <= c1}", "C", positive=True, hi=1e9),
    Param("c4", 2.4, "E1 = {e'Pe <= c4}", "C", positive=True, hi=1e9),
    Param("yr_amp", 0.1, "reference y_r = yr_amp sin(yr_freq t)", "C", lo=-1e6, hi=1e6),
    Param("yr_freq", 1.0, "reference frequency [rad/s]", "C", positive=True, hi=1e4),
    Param("y0", 1.0, "xi_1(0) = y(0); xi_2(0) = xi_3(0) = 0", "R", lo=-1e6, hi=1e6),
    Param("theta_hat0", 0.0, "initial estimate", "C", lo=-1e6, hi=1e6),
    Param("u0", 0.0, "initial input u(0) = z(0)", "C", lo=-1e6, hi=1e6),
    Param("d", 0.0, "disturbance bound: d sin(d_freq t) added to xi_2' (slides 46-47)",
          "G", lo=0.0, hi=1e6),
    Param("d_freq", 5.0, "disturbance frequency [rad/s]", "G", positive=True, hi=1e4),
    Param("T", 14.0, "horizon [s]", "C", positive=True, hi=1e6),
    Param("dt_save", 1e-3, "save interval [s]", "G", lo=1e-6, hi=1e6),
    *integrator_params(1e-6, 1e-9, "measured: |theta_hat - ref| 3e-5, |u - ref| 3e-5 (Rodas4 "
                       "at 1e-5: 4e-5 and 4e-5 in 3.5 times the steps)", method="rodas5p"),
)


def _omega(v) -> Box:
    if not v["theta_min"] <= v["theta_max"]:
        raise DesignError(f"Omega = [{v['theta_min']:g}, {v['theta_max']:g}] is empty",
                          hint="need theta_min <= theta_max")
    return Box((v["theta_min"],), (v["theta_max"],), ("theta",))


def _yr_bounds(v, n=3):
    return [abs(v["yr_amp"]) * abs(v["yr_freq"]) ** k for k in range(n + 1)]


def report(values: dict, *, explain_printed: bool = True):
    """The design of slides 38-39 computed, beside the printed constants."""
    from adaptctl.analysis import khalil_design

    v = values
    K = [v["k1"], v["k2"], v["k3"]]
    # e(0) = (y, y', y'')(0) - Y_r(0), with the plant's own output derivatives (Lie derivatives)
    plant = ex2_plant(v["theta"], (v["y0"], 0.0, 0.0))
    Y0 = np.empty(3)
    plant.output_derivatives(0.0, np.asarray(plant.x0), np.array([v["u0"]]), plant.param_vector(), Y0)
    e0 = Y0 - SinusoidReference(v["yr_amp"], v["yr_freq"]).evaluate(0.0, (), 2)
    return khalil_design(
        ex2_model().io_model, K=K, omega=_omega(v), delta=v["delta"], gamma=v["gamma"],
        yr_bounds=_yr_bounds(v), c1=v["c1"], c4=v["c4"], z_bound=[v["z_bound"]],
        observer_alpha=(v["alpha1"], v["alpha2"], v["alpha3"]), eps=v["eps"],
        printed=PRINTED, initial_errors=[e0], explain_printed=explain_printed,
        reference=SinusoidReference(v["yr_amp"], v["yr_freq"]), theta_true=[v["theta"]],
        pe_window=2 * np.pi / v["yr_freq"], pe_horizon=40.0,
        title="Khalil Lecture 4, Example 2: design (slides 38-39)")


def _build(values: dict, feedback: str) -> Setup:
    v = values
    if not (np.isfinite(v["T"]) and v["T"] > 0):
        raise DesignError(f"horizon T must be a finite number > 0, got {v['T']}",
                          hint="the lecture simulates T = 14 s")
    model = ex2_model().io_model
    omega = _omega(v)
    omega.check_contains([v["theta"]], "the true theta must lie in Omega (slide 38)")
    K = np.array([v["k1"], v["k2"], v["k3"]])
    P = lyapunov_P(tracking_matrix(K), np.eye(3))
    if v["saturation"] == "computed":
        rep = report(v, explain_printed=False)
        S, S1 = rep["S"], rep["S_1"]
    else:
        S, S1 = v["S"], v["S1"]
    ctrl = CertaintyEquivalenceController(model, K=tuple(K), P=P, S=S, S_phi=(S1,), z0=(v["u0"],))
    law = ProjectionLaw(omega, v["delta"], v["gamma"], (v["theta_hat0"],))
    obs = HighGainObserver(tuple(observer_gains([v["alpha1"], v["alpha2"], v["alpha3"]])), v["eps"])
    ref = SinusoidReference(v["yr_amp"], v["yr_freq"])
    plant = ex2_plant(v["theta"], (v["y0"], 0.0, 0.0))
    dist = Disturbance.sine(v["d"], v["d_freq"], (0.0, 1.0, 0.0))
    loop = KhalilLoop(plant, ref, obs, ctrl, law, feedback=feedback, disturbance=dist)
    h = v["h"] if v["h"] > 0 else None
    info = {"K": K.tolist(), "P": P.tolist(), "saturation": {"S": S, "S1": S1, "source": v["saturation"]},
            "observer_poles": [[z.real, z.imag] for z in observer_poles(obs.alpha, obs.eps)],
            "step": h if h is not None else default_step(loop), "feedback": feedback,
            "disturbance_bound": abs(v["d"]), "c4": v["c4"],  # E1 = {e'Pe <= c4}
            "E0": {"c1": v["c1"], "P": P.tolist()}}  # E0 = {e'Pe <= c1} (scenarios/initial.py)
    return Setup(loop=loop, t_final=v["T"], dt_save=v["dt_save"], options=solver_options(v, h),
                 theta_true={"theta": v["theta"]}, design=info)


def _figure(res, setup, values):
    import matplotlib.pyplot as plt

    fb = setup.design["feedback"]
    other = "state" if fb == "output" else "output"
    res_other, _, _ = EX2.run({**values}, feedback=other)
    res_045, _, _ = EX2.run({**values, "y0": 0.45}, feedback=fb)
    of, sf = (res, res_other) if fb == "output" else (res_other, res)
    T = values["T"]
    fig, ax = plt.subplots(3, 2, figsize=(11, 9.5), constrained_layout=True)
    ax[0, 0].plot(res.t, res.tracking_error, label=f"y(0) = {values['y0']:g}")
    ax[0, 0].plot(res_045.t, res_045.tracking_error, "--", label="y(0) = 0.45")
    ax[0, 0].set(title="slide 40 (a): tracking error y - y_r", xlim=(0, T), ylim=(-0.5, 2),
                 ylabel="e [-]")
    ax[0, 0].legend()
    ax[0, 1].plot(res.t, res.signal("u"), label=f"y(0) = {values['y0']:g}")
    ax[0, 1].plot(res_045.t, res_045.signal("u"), "--", label="y(0) = 0.45")
    ax[0, 1].set(title="slide 40 (b): u", xlim=(0, T), ylim=(-8, 2), ylabel="u [-]")
    ax[0, 1].legend()
    m = res.t <= 0.3
    ax[1, 0].plot(res.t[m], res.signal("v")[m])
    ax[1, 0].set(title="slide 41 (a): v = u', peaking (saturated at +-S)", xlim=(0, 0.3),
                 ylim=(-100, 100), ylabel="v [1/s]")
    ax[1, 1].plot(res.t, res.signal("v"))
    ax[1, 1].set(title="slide 41 (b): v", xlim=(0, T), ylim=(-20, 20), ylabel="v [1/s]")
    ax[2, 0].plot(sf.t, sf.signal("y"), label="state feedback")
    ax[2, 0].plot(of.t, of.signal("y"), "--", label="output feedback")
    ax[2, 0].set(title="slide 42 (a): output y", xlim=(0, T), ylim=(-0.5, 2), ylabel="y [-]")
    ax[2, 0].legend()
    ax[2, 1].plot(sf.t, sf.signal("u"), label="state feedback")
    ax[2, 1].plot(of.t, of.signal("u"), "--", label="output feedback")
    ax[2, 1].set(title="slide 42 (b): control u", xlim=(0, T), ylim=(-8, 2), ylabel="u [-]")
    ax[2, 1].legend()
    return finish(fig, ax.flat, setup, values,
                  f"Khalil Lecture 4, Example 2: theta = {values['theta']:g}, y_r = "
                  f"{values['yr_amp']:g} sin({values['yr_freq']:g} t), eps = {values['eps']:g}"
                  " (row 3: both feedback modes)")


EX2 = Scenario(
    name="khalil-ex2",
    summary="Example 2, xi1' = xi2 + theta xi1^2 (n = 3, m = 1), theta = 1, y_r = 0.1 sin t (slides 36-42)",
    citation=CITATION,
    params=PARAMS,
    builder=_build,
    figure=_figure,
    report=report,
)
