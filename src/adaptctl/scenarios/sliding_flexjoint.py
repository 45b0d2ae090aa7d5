"""The sliding paper's flexible-joint robot: Fig. 1 (nominal), Fig. 2 (uncertain, noisy, limited)
and the set-up where adaptive gains beat constant ones (``sliding-flexjoint-adaptive``).

Source: the conference paper "adaptive gain smooth sliding observer-controller for SISO
nonlinear affine systems, application to a single-arm flexible-joint robot" (its section 4,
eqs. (38)-(45), Figs. 1-2); the equations are reconstructed from a garbled text
(docs/sliding.md states each one and tags what is reconstruction or a guess).

Set-up (``[C]`` printed, ``[R]`` reconstructed, ``[G]`` chosen here, ``[X]`` resolved):

- plant (38)-(39) with the true lumped parameters ``Jm = 0.05, Ma = 25, Ka = 200,
  Km = 4000 [X: printed 4500], Bm = 2``; observer and controller on the printed estimates
  ``0.06, 30, 300, 4500, 1.5`` [C]; ``y = q2`` [C]; ``y_r = 1 + cos 2t`` [C];
- ``b = (s + 1)^3, sigma = 10`` so ``Gamma = [-13, -33, -31, -10]`` [C]; ``theta = 50,
  theta_1 = 1``, ``theta_i(0) = -[1, 150, 7500, 125000]`` [C]; ``xi = 10, eta(0) = -50`` [C];
- ``k_o = 1000, k_c = 10, phi = 10, lambda = 0.01, vartheta = 1``, ``x(0) = 0``,
  ``z_hat(0) = 0``, ``T = 10 s``, the measured ``y`` inside the observer's ``sin`` [G];
- Fig. 2 [G]: all five true lumped parameters +5 % (``Jm`` included: only that gives the
  ``u`` range [-60, 84] an independent re-implementation found), Gaussian noise of
  standard deviation 1e-3 on ``y`` held at 1 kHz (seeded), ``|u| <= 100``.

``sliding-flexjoint-adaptive`` [G] (docs/sliding.md, "Where adaptation matters"): the Fig. 1
set-up with +5 % parameters, ``z_hat_3(0) = 350`` (outside the constant gains' domain of
attraction) and ``vartheta_o = 1000``; its metrics rerun the loop with the adaptation of (32),
(37) switched off and report both max |e| over the last 5 s.

Integration (measured, docs/sliding.md): Dormand-Prince 5(4), at rtol = atol = 1e-8
(nominal: ``u`` within 1.2e-6 of dopri5 at 1e-10) and rtol 1e-7 / atol 1e-9 (uncertain:
within 3e-4; the engine's time events stop the steps on the 1 ms noise holds, so the jumps cost no
rejected steps). Rodas4 is 5-20 times slower here (the stiffness, ``|lambda| ~ 850`` from
the linearised observer error, is mild), and fixed-step RK4 (``--set method=rk4``, step
``min(cap, 0.5/k_o)`` dividing 1 ms) is less accurate at the same cost.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from adaptctl.components import SinusoidReference
from adaptctl.components.noise import MeasurementNoise
from adaptctl.components.sliding_observer import MODES
from adaptctl.loops.sliding import SlidingDesign, SlidingLoop
from adaptctl.models.flexjoint_sliding import NOMINAL, PARAM_NAMES, TRUE, flexjoint_affine
from adaptctl.scenarios.base import Param, Scenario, Setup, integrator_params, solver_options
from adaptctl.scenarios.figures import finish

CITATION = ("adaptive gain smooth sliding observer-controller for SISO nonlinear affine "
            "systems, application to a single-arm flexible-joint robot (conference paper), "
            "sec. 4, eqs. (38)-(45), Figs. 1-2; reconstruction: adaptctl docs/sliding.md")


def _params(uncertain: bool) -> tuple[Param, ...]:
    rtol, atol = (1e-7, 1e-9) if uncertain else (1e-8, 1e-8)
    why = ("measured: u within 3e-4 of dopri5 at 1e-10 in 49 ms (at 1e-6: 2e-3, over the "
           "1e-3 the accurate-defaults test allows); RK4 at h = 1e-4 is off by 0.095 in u"
           if uncertain else
           "measured: u within 1.2e-6, y within 9e-10 of dopri5 at 1e-10 in ~12-16 ms")
    integ = integrator_params(rtol, atol, why, method="dopri5")
    cap = H_CAP[uncertain]
    integ = tuple(replace(p, doc=f"RK4 step, or the adaptive methods' first step [s]; 0: "
                          f"for rk4 {cap:g} s, or 0.5/k_o when smaller, rounded down to "
                          "divide the 1 ms noise hold (RK4 needs h |lambda_max| < 2.8 with "
                          "|lambda_max| ~ 0.85 k_o); for the adaptive methods their own guess")
                  if p.name == "h" else
                  replace(p, default="auto", choices=p.choices + ("auto",),
                          doc="integrator: auto (default: dopri5, or rk4 in a relay mode, "
                          "whose sign switching makes an adaptive step collapse on S = 0), "
                          + p.doc.split(": ", 1)[1])
                  if p.name == "method" else p for p in integ)
    return (
        Param("k_o", 1000.0, "observer tanh slope k_o (>= 100 needed, docs/sliding.md)", "G",
              positive=True, hi=1e7),
        Param("k_c", 10.0, "controller tanh slope k_c (Remark 4.1: k_o > k_c)", "G",
              positive=True, hi=1e7),
        Param("phi", 10.0, "linear gain phi on S_c", "G", positive=True, hi=1e6),
        Param("xi", 10.0, "sliding surface S_c = (z_hat_2 - y_r') + xi (z_hat_1 - y_r)", "C",
              positive=True, hi=1e6),
        Param("sigma", 10.0, "Gamma = -A_c b - sigma b, b = (s + 1)^3 (18)", "C",
              positive=True, hi=1e6),
        Param("theta", 50.0, "Theta from (s + theta)^3, theta_1 = 1 (23)", "C",
              positive=True, hi=1e4),
        Param("eta0", -50.0, "eta(0) of (37)", "C", lo=-1e6, hi=0.0),
        Param("lam_o", 0.01, "lambda of the observer gains (32)", "G", lo=0.0, hi=1e4),
        Param("vartheta_o", 1.0, "vartheta of the observer gains (32)", "G", lo=0.0, hi=1e6),
        Param("lam_c", 0.01, "lambda of eta (37)", "G", lo=0.0, hi=1e4),
        Param("vartheta_c", 1.0, "vartheta of eta (37)", "G", lo=0.0, hi=1e6),
        Param("observer_mode", "adaptive", "observer gains: adaptive (32), constant, relay "
              "(sign switching, constant gains) or adaptive-relay", "G", choices=tuple(MODES)),
        Param("controller_adaptive", 1.0, "1: eta follows (37); 0: eta = eta(0)", "G",
              lo=0.0, hi=1.0, integer=True),
        Param("controller_relay", 0.0, "1: sign(S_c) instead of tanh(k_c S_c)", "G",
              lo=0.0, hi=1.0, integer=True),
        Param("Km_true", 4000.0, "true Km (k/J_m = 4000; printed 4500, read as a typo)", "X",
              positive=True, hi=1e7),
        Param("uncertainty", 0.05 if uncertain else 0.0, "relative change of all five true "
              "lumped parameters (Fig. 2: +5 %)", "G", lo=-0.5, hi=0.5),
        Param("noise_std", 1e-3 if uncertain else 0.0, "std of the Gaussian noise on y [rad]",
              "G", lo=0.0, hi=1.0),
        Param("noise_rate", 1000.0, "noise samples per second (held)", "G", positive=True,
              hi=1e6),
        Param("seed", 1.0, "noise seed", "G", lo=0.0, hi=2**31 - 1, integer=True),
        Param("u_max", 100.0 if uncertain else 0.0, "|u| <= u_max [N m] (0: no limit)", "G",
              lo=0.0, hi=1e9),
        Param("zhat0_2", 0.0, "z_hat_2(0), the observer's initial estimate of q2' (x(0) = 0, so "
              "z~_2(0) = -zhat0_2; reaching S_o = 0 needs |z~_2| < theta_1 = 1, (21))", "G",
              lo=-1e6, hi=1e6),
        Param("zhat0_3", 0.0, "z_hat_3(0), the initial estimate of q2'' (z~_3(0) = -zhat0_3; "
              "the observer's domain of attraction is small: |z~_3(0)| <~ 200 at k_o = 1000, "
              "docs/sliding.md)", "G", lo=-1e6, hi=1e6),
        Param("T", 10.0, "horizon [s]", "G", positive=True, hi=1e6),
        Param("dt_save", 1e-3, "save interval [s] (the chattering measures use a 1 ms grid)",
              "G", lo=1e-6, hi=1e6),
        *integ,
    )


#: the default RK4 step's cap [s] (nominal, uncertain): measured in docs/sliding.md
H_CAP = {False: 5e-4, True: 1e-4}


def default_step(k_o: float, uncertain: bool) -> float:
    """``min(cap, 0.5 / k_o)`` rounded down to a divisor of 1 ms."""
    h = min(H_CAP[uncertain], 0.5 / k_o)
    return 1e-3 / math.ceil(1e-3 / h - 1e-9)


def build_loop(v: dict) -> SlidingLoop:
    """The loop for resolved scenario values ``v``."""
    true = dict(TRUE, Km=v["Km_true"])
    true = {k: x * (1.0 + v["uncertainty"]) for k, x in true.items()}
    d = SlidingDesign(sigma=v["sigma"], theta=v["theta"], k_o=v["k_o"], lam_o=v["lam_o"],
                      vartheta_o=v["vartheta_o"], observer_mode=v["observer_mode"],
                      xi=(v["xi"],), phi=v["phi"], k_c=v["k_c"], eta0=v["eta0"],
                      lam_c=v["lam_c"], vartheta_c=v["vartheta_c"], u_max=v["u_max"],
                      controller_adaptive=bool(v["controller_adaptive"]),
                      controller_relay=bool(v["controller_relay"]))
    noise = MeasurementNoise(std=v["noise_std"], rate=v["noise_rate"], seed=int(v["seed"]))
    ref = SinusoidReference(amplitude=1.0, frequency=2.0, phase=math.pi / 2, offset=1.0)
    z0 = (0.0, float(v.get("zhat0_2", 0.0)), float(v.get("zhat0_3", 0.0)), 0.0)
    return SlidingLoop(flexjoint_affine(), ref, d, true_params=true, nominal_params=NOMINAL,
                       noise=noise, z0=z0)


def _build(values: dict, feedback: str) -> Setup:
    from adaptctl.errors import ParameterError

    if feedback != "output":
        raise ParameterError("the sliding observer-controller runs in output feedback only",
                             hint="leave --feedback output")
    v = dict(values)
    if v["method"] == "auto":  # a relay switches by sign: no adaptive step crosses S = 0
        relay = v["observer_mode"] in ("relay", "adaptive-relay") or bool(v["controller_relay"])
        v["method"] = "rk4" if relay else "dopri5"
    loop = build_loop(v)
    noisy = v["noise_std"] > 0 or v["uncertainty"] != 0 or v["u_max"] > 0
    h = (v["h"] if v["h"] > 0 else default_step(v["k_o"], noisy) if v["method"] == "rk4"
         else None)
    obs = loop.engine.component("observer")
    info = {"rho": loop.rho, "Gamma": loop.Gamma.tolist(), "Theta": loop.Theta.tolist(),
            "theta0": list(obs.theta0), "inverse": loop.inverse_mode,
            "true_params": loop.engine.component("plant").params,
            "nominal_params": dict(NOMINAL)}
    info["step"] = h
    return Setup(loop=loop, t_final=v["T"], dt_save=v["dt_save"], options=solver_options(v, h),
                 theta_true={}, design=info)


def metrics(res, setup, values) -> dict:
    """``summary.json`` additions: max |y - y_r| on [5, 10] s, the u range for t > 1 s and
    the chattering measures (1 ms grid) over the run and for t >= 1 s."""
    from adaptctl.analysis.chattering import chattering

    t, u = res.t, res.signal("u")
    e = res.tracking_error
    w = (t >= 5.0) & (t <= 10.0)
    late = t > 1.0
    out = {"max_error_5_10s": float(np.max(np.abs(e[w]))) if w.any() else None,
           "u_range_after_1s": [float(u[late].min()), float(u[late].max())] if late.any()
           else None}
    if t.size >= 3 and t[-1] - t[0] >= 3e-3:
        out["chattering"] = chattering(t, u, grid=1e-3)
        if t[-1] > 1.003:
            out["chattering_after_1s"] = chattering(t, u, grid=1e-3, t0=1.0)
    out.update(sliding_times(res, values))
    return out


def _first_inside(t: np.ndarray, s: np.ndarray, band: float):
    """The first save time with ``|s| <= band`` (the end of the reaching phase; None if
    never; NaN after an early stop counts as outside)."""
    inside = np.abs(s) <= band
    return float(t[int(np.argmax(inside))]) if inside.any() else None


def sliding_times(res, values) -> dict:
    """When each surface is reached, and the margin of (21) after the observer's.

    ``observer_surface_reached_at``: the first save time with ``|S_o| <= 1/k_o`` (the
    ``tanh``'s boundary layer: the end of the reaching phase; noise may take ``S_o`` out
    again); ``controller_surface_reached_at`` the same for ``|S_c| <= 1/k_c``;
    ``observer_first``: the observer's came first
    (Remark 4.1's claim, as a number). ``sliding_margin_min``: the least
    ``|theta_1(t)| - |z_2 - z_hat_2|`` (condition (21)) from the observer's reaching time
    on, and when it occurs; ``None`` where a surface is never reached.
    """
    t = res.t
    names = set(res.signal_names) | set(res.state_names)
    if not {"S_o", "S_c"} <= names:
        return {}
    to = _first_inside(t, res.signal("S_o"), 1.0 / float(values["k_o"]))
    tc = _first_inside(t, res.signal("S_c"), 1.0 / float(values["k_c"]))
    out = {"observer_surface_reached_at": to, "controller_surface_reached_at": tc,
           "observer_first": None if to is None or tc is None else bool(to <= tc),
           "sliding_margin_min": None, "sliding_margin_min_at": None,
           "sliding_margin_min_overall": None}
    if "sliding_margin" in names:
        m = res.signal("sliding_margin")
        ok = np.isfinite(m)
        if ok.any():
            out["sliding_margin_min_overall"] = float(m[ok].min())
        if to is not None:
            w = ok & (t >= to)
            if w.any():
                i = int(np.flatnonzero(w)[np.argmin(m[w])])
                out["sliding_margin_min"] = float(m[i])
                out["sliding_margin_min_at"] = float(t[i])
    return out


#: The chattering measures a sweep of these scenarios adds, for t >= 1 s on a 1 ms grid
#: (the columns ``chattering.<measure>`` of ``runs.parquet``).
CHATTERING_COLUMNS = ("sign_changes_per_s", "total_variation_per_s",
                      "high_frequency_power_share")


def sweep_metrics(values):
    """The chattering of ``u`` after 1 s (1 ms grid) as sweep columns: a measure on the
    recorded trajectory, so each run records ``u`` (:class:`TrajectoryMetrics`)."""
    from adaptctl.analysis.chattering import chattering
    from adaptctl.analysis.metrics import TrajectoryMetrics

    cols = tuple(f"chattering.{k}" for k in CHATTERING_COLUMNS)

    def compute(point, t, traj, row):
        u = traj["u"]
        ok = np.isfinite(u)
        n = u.size if ok.all() else int(np.argmin(ok))  # the save points reached
        if n < 3 or t[n - 1] <= 1.003:
            return dict.fromkeys(cols, float("nan"))
        ch = chattering(t[:n], u[:n], grid=1e-3, t0=1.0)
        return {f"chattering.{k}": float(ch[k]) for k in CHATTERING_COLUMNS}

    return TrajectoryMetrics(columns=cols, record=("u",), compute=compute,
                             spec={"chattering": {"grid_s": 1e-3, "t0": 1.0,
                                                  "cutoff_hz": 20.0}})


#: the values the paper prints for the design (docs/sliding.md, section 4)
PRINTED = {"Gamma": [-13.0, -33.0, -31.0, -10.0], "Theta": [1.0, 150.0, 7500.0, 125000.0]}


def report(values, progress=None):
    """``adaptctl design``: the gains (18), (23), the identity (20), the conditions the
    paper states, and the bounds (15)-(16) over the region one run of the scenario visits
    (:mod:`adaptctl.analysis.sliding_report`; the run is the continuous-time loop)."""
    from adaptctl.analysis.design_cache import reporter
    from adaptctl.analysis.sliding_report import sliding_design_report

    say = reporter(progress)
    setup = _build(values, "output")
    say("running the scenario once for the region of the bounds ...")
    res = Scenario.simulate(setup)
    loop = setup.loop
    kind = "Fig. 2 set-up" if values["uncertainty"] or values["noise_std"] else "Fig. 1 set-up"
    return sliding_design_report(
        loop, res, true=loop.engine.component("plant").params, nominal=NOMINAL,
        k_o=values["k_o"], k_c=values["k_c"], sigma=values["sigma"], theta=values["theta"],
        printed=PRINTED, progress=say,
        title=f"sliding observer-controller, flexible-joint robot ({kind}): design")


def _figure(res, setup, values):
    import matplotlib.pyplot as plt

    t = res.t
    n = 4
    fig, ax = plt.subplots(3, 2, figsize=(11, 9), constrained_layout=True)
    ax[0, 0].plot(t, res.signal("y"), label="y = q2")
    ax[0, 0].plot(t, res.signal("yr"), "--", label="y_r = 1 + cos 2t")
    ax[0, 0].set(title="motor angle and reference", ylabel="q2, y_r [rad]")
    ax[0, 0].legend()
    ax[0, 1].plot(t, res.tracking_error)
    ax[0, 1].set(title="tracking error y - y_r", ylim=(-0.05, 0.05), ylabel="e [rad]")
    ax[1, 0].plot(t, res.signal("u"))
    ax[1, 0].set(title="u (motor torque)", ylabel="u [N m]")
    for i in range(n):
        err = res.signal(f"Y.d{i}") - res.signal(f"z_hat.{i + 1}")
        ax[1, 1].semilogy(t, np.abs(err) + 1e-12, label=f"|z{i + 1} - z_hat{i + 1}|")
    ax[1, 1].set(title="observer errors (true z = T(x) with the true parameters)",
                 ylabel="|z_i - z_hat_i| [rad/s^(i-1)]")
    ax[1, 1].legend(fontsize=7)
    for i in range(n):
        th = res.signal(f"theta_o.{i + 1}")
        ax[2, 0].plot(t, th / abs(th[0]), label=f"theta_{i + 1}(t) / |theta_{i + 1}(0)|")
    ax[2, 0].set(title="observer gains (32), relative", ylabel="theta_i / |theta_i(0)| [-]")
    ax[2, 0].legend(fontsize=7)
    ax[2, 1].plot(t, res.signal("eta"))
    ax[2, 1].set(title="controller gain eta(t) (37)", ylabel="eta [-]")
    kind = "Fig. 2 set-up" if values.get("uncertainty", 0) or values.get("noise_std", 0) \
        else "Fig. 1 set-up"
    return finish(fig, ax.flat, setup, values,
                  f"Flexible-joint robot, adaptive smooth sliding observer-controller ({kind})")


def _scenario(name, summary, uncertain):
    return Scenario(name=name, summary=summary, citation=CITATION, params=_params(uncertain),
                    builder=_build, figure=_figure, metrics=metrics, report=report,
                    sweep_metrics=sweep_metrics, observer_family=False,
                    loop_names={"k_o": "observer.k_o", "k_c": "controller.k_c",
                                "phi": "controller.phi", "u_max": "controller.u_max"})


NOMINAL_SCENARIO = _scenario(
    "sliding-flexjoint-nominal",
    "sliding paper, flexible-joint robot, Fig. 1: true plant, hat model, no noise, no limit",
    False)
UNCERTAIN_SCENARIO = _scenario(
    "sliding-flexjoint-uncertain",
    "sliding paper, flexible-joint robot, Fig. 2: +5 % parameters, noise 1e-3 held at 1 kHz, "
    "|u| <= 100", True)


# --- sliding-flexjoint-adaptive: where the adaptive gains beat constant ones (issue 25) ------

#: The set-up of ``sliding-flexjoint-adaptive``, on top of the Fig. 1 defaults: the study of
#: docs/sliding.md ("Where adaptation matters") found it. An initial observer error outside
#: the constant gains' domain of attraction, +5 % parameter errors, and a fast observer law.
ADAPTIVE_DEFAULTS = {"uncertainty": 0.05, "zhat0_3": 350.0, "vartheta_o": 1000.0}

#: the engine's parameters that switch (32) and (37) on: the constant-gain twin sets them to 0
_ADAPTATION_SWITCHES = ("observer.adaptive", "controller.adaptive")


def max_abs_e_last(res, t_final: float, window: float = 5.0):
    """``max |y - y_r|`` over ``[t_final - window, t_final]`` (the whole run when it is
    shorter); None when no save point lies there (a run that stopped early)."""
    t, e = res.t, res.tracking_error
    w = (t >= t_final - window - 1e-12) & np.isfinite(e)
    return float(np.max(np.abs(e[w]))) if w.any() and t[-1] >= t_final - 1e-9 else None


def constant_gain_setup(setup):
    """``setup`` with the adaptation of (32) and (37) off: the same loop, integrator and
    parameter array except the two switches, so ``theta_i = theta_i(0)``, ``eta = eta(0)``
    throughout (``observer_mode`` adaptive -> constant, adaptive-relay -> relay;
    ``controller_adaptive = 0``)."""
    eng = setup.loop.engine
    p = eng.params(setup.params, **dict.fromkeys(_ADAPTATION_SWITCHES, 0.0))
    return replace(setup, params=p)


def adaptive_metrics(res, setup, values) -> dict:
    """The Fig. 1 scenarios' :func:`metrics`, and the comparison with constant gains.

    ``max_abs_e_last_5s``: max |y - y_r| over the last 5 s of this run;
    ``constant_gain_max_abs_e_last_5s``: the same for a second run that differs only in the
    gains, held at their initial values (:func:`constant_gain_setup`), with its status and
    chattering after 1 s; ``adaptive_to_constant_ratio``: the first over the second (< 1:
    the adaptive gains track better).
    """
    from adaptctl.analysis.chattering import chattering

    out = metrics(res, setup, values)
    T = float(values["T"])
    out["max_abs_e_last_5s"] = mine = max_abs_e_last(res, T)
    if res.status != "ok":  # an interrupted or failed run: no second run to compare with
        out.update(constant_gain_status="not run (the adaptive run did not finish)",
                   constant_gain_max_abs_e_last_5s=None, adaptive_to_constant_ratio=None)
        return out
    twin = Scenario.simulate(constant_gain_setup(setup))
    out["constant_gain_status"] = twin.status
    out["constant_gain_max_abs_e_last_5s"] = theirs = max_abs_e_last(twin, T)
    out["adaptive_to_constant_ratio"] = (mine / theirs if mine is not None and theirs
                                         else None)
    t, u = twin.t, twin.signal("u")
    if t.size >= 3 and t[-1] > 1.003 and np.isfinite(u).all():
        out["constant_gain_chattering_after_1s"] = chattering(t, u, grid=1e-3, t0=1.0)
    return out


def _adaptive_params() -> tuple[Param, ...]:
    return tuple(replace(p, default=ADAPTIVE_DEFAULTS[p.name]) if p.name in ADAPTIVE_DEFAULTS
                 else p for p in _params(False))


ADAPTIVE_SUMMARY = ("sliding paper, flexible-joint robot: where adaptive gains beat constant "
                    "ones (z_hat_3(0) = 350 outside the constant gains' domain, +5 % "
                    "parameters); summary.json compares with a constant-gain run")

ADAPTIVE_SCENARIO = Scenario(
    name="sliding-flexjoint-adaptive", summary=ADAPTIVE_SUMMARY, citation=CITATION,
    params=_adaptive_params(), builder=_build, figure=_figure, metrics=adaptive_metrics,
    report=report, sweep_metrics=sweep_metrics, observer_family=False,
    loop_names={"k_o": "observer.k_o", "k_c": "controller.k_c", "phi": "controller.phi",
                "u_max": "controller.u_max"})

__all__ = ["ADAPTIVE_SCENARIO", "CHATTERING_COLUMNS", "NOMINAL_SCENARIO", "PARAM_NAMES",
           "UNCERTAIN_SCENARIO", "adaptive_metrics", "build_loop", "constant_gain_setup",
           "max_abs_e_last", "metrics", "sweep_metrics"]
