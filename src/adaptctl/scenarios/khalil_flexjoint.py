"""The single-link flexible-joint manipulator of Khalil, Lecture 4, slide 8 (spec A.12), adapted.

The lecture gives only the model and its parametrisation (no numbers, no simulation);
this scenario completes it as a worked example of the general design
(:func:`adaptctl.analysis.khalil_design`) for ``n = 4``, ``m = 0`` and four unknown
parameters::

    y'''' = theta_1 (y'^2 sin y - y'' cos y) - theta_2 y'' - theta_3 sin y + theta_4 u

Every number below that is not on slide 8 is a choice of this library [G], stated and
justified in ``docs/flexible-joint.md``:

- physical values ``I = 1``, ``J = 0.5 kg m^2``, ``M = 0.2 kg``, ``L = 1 m``,
  ``k = 1 N m/rad``, so ``theta = (1.962, 3, 3.924, 2)``; a soft joint puts the flexible
  mode (``sqrt(theta_2) = 1.7 rad/s``) inside the reference's band, which makes every
  parameter visible in the output;
- ``Omega``: each ``theta_i`` within +-30 % of its true value (``theta_4 >= 1.4 > 0``);
  ``theta_hat(0)`` 30 % below the truth; ``delta_i`` 5 % of each width;
- the reference: ``lambda^4 / (s + lambda)^4`` (``lambda = 4``) driven by
  ``r = 2.5 sin 0.7t + sin 1.7t + 0.5 sin 3.1t`` (swings of about +-2.5 rad). Fewer
  frequencies do not excite all four parameters: along one sinusoid ``y_r^(4) ~ y_r''``,
  so ``w_r4`` lies in the span of ``w_r1..w_r3`` (``--set r_amp2=0 --set r_amp3=0`` gives
  excitation level 0 in ``adaptctl design``), and small swings leave ``theta_1`` and
  ``theta_2`` nearly collinear (``cos y ~ 1``);
- ``K`` from ``(s + 2)^4``, ``Q = I``; observer ``(s + 1)^4`` over ``eps = 0.002``;
  ``Gamma`` scaled to the widths of ``Omega``; saturation levels computed by the library
  over ``E1 x Y_R x Omega_delta``. With ``(s + 1)^4`` for ``K`` instead, ``2Pb`` weights
  ``e_4`` (the observer's least accurate estimate) 4.5 times more, and the estimates do
  not settle under output feedback at this eps (state feedback still converges).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from adaptctl.components import (
    CertaintyEquivalenceController,
    Disturbance,
    HighGainObserver,
    LinearReferenceModel,
    MultiSineCommand,
    ProjectionLaw,
)
from adaptctl.design import Box, gain_for_polynomial, lyapunov_P, observer_gains, tracking_matrix
from adaptctl.design import observer_poles
from adaptctl.errors import DesignError
from adaptctl.models.flexible_joint import THETA_NAMES, flexjoint_model, flexjoint_plant, theta_of
from adaptctl.scenarios.base import Param, Scenario, Setup, integrator_params, solver_options
from adaptctl.loops import KhalilLoop
from adaptctl.scenarios.figures import finish
from adaptctl.sim.simulate import default_step

CITATION = ("Khalil, High-Gain Observers in Nonlinear Feedback Control, Lecture 4, slide 8 "
            "(model and parametrisation); numbers chosen here; "
            "reconstruction: adaptctl docs/equations.md A.12")

PARAMS = (
    Param("I", 1.0, "link inertia [kg m^2]", "G", positive=True, hi=1e6),
    Param("J", 0.5, "motor inertia [kg m^2]", "G", positive=True, hi=1e6),
    Param("M", 0.2, "link mass [kg]", "G", positive=True, hi=1e6),
    Param("L", 1.0, "distance to the centre of mass [m]", "G", positive=True, hi=1e6),
    Param("k", 1.0, "joint stiffness [N m/rad]", "G", positive=True, hi=1e6),
    Param("g", 9.81, "gravity [m/s^2]", "C", positive=True, hi=1e6),
    Param("uncertainty", 0.3, "Omega: each theta_i in [(1-u) theta_i, (1+u) theta_i]",
          "G", positive=True, hi=0.99),
    Param("theta_hat0_scale", 0.7, "theta_hat(0) = scale * theta (inside Omega)",
          "G", positive=True, hi=10.0),
    Param("gamma", 500.0, "adaptation gain: Gamma_ii = gamma w_i^2 / sum_j w_j^2, w_i = width of "
          "Omega_i (each estimate crosses its set at a similar pace)", "G", positive=True, hi=1e8),
    Param("delta_rel", 0.05, "projection margin delta_i = delta_rel * (width of Omega_i)",
          "G", positive=True, hi=1.0),
    Param("pole", 2.0, "A_m polynomial (s + pole)^4", "G", positive=True, hi=1e4),
    Param("eps", 0.002, "high-gain observer epsilon; observer polynomial (s + 1)^4",
          "G", lo=1e-6, hi=1.0),
    Param("lam", 4.0, "reference filter lambda^4 / (s + lambda)^4", "G", positive=True, hi=1e4),
    Param("r_amp1", 2.5, "command r = sum_j r_ampj sin(r_freqj t), j = 1..3", "G", lo=-1e6, hi=1e6),
    Param("r_freq1", 0.7, "first command frequency [rad/s]", "G", positive=True, hi=1e4),
    Param("r_amp2", 1.0, "second command amplitude (0 drops the term)", "G", lo=-1e6, hi=1e6),
    Param("r_freq2", 1.7, "second command frequency [rad/s]", "G", positive=True, hi=1e4),
    Param("r_amp3", 0.5, "third command amplitude (0 drops the term)", "G", lo=-1e6, hi=1e6),
    Param("r_freq3", 3.1, "third command frequency [rad/s]", "G", positive=True, hi=1e4),
    Param("q1_0", 0.0, "initial link angle q1(0) [rad]; the reference and the observer start "
          "at 0, so q1_0 is e_1(0) - e_hat_1(0), the mismatch that makes the observer peak "
          "(docs/observers.md)", "G", lo=-10.0, hi=10.0),
    Param("e0", 0.05, "E0 = {|e_i| <= e0}: the plant and the reference start at rest",
          "G", lo=0.0, hi=1e6),
    Param("saturation", "computed", "saturation levels: computed maxima (no printed values exist)",
          "G", choices=("computed",)),
    Param("d", 0.0, "disturbance bound: d sin(d_freq t) added to q2'' (torque)",
          "G", lo=0.0, hi=1e6),
    Param("d_freq", 3.0, "disturbance frequency [rad/s]", "G", positive=True, hi=1e4),
    Param("T", 150.0, "horizon [s]", "G", positive=True, hi=1e6),
    Param("dt_save", 0.01, "save interval [s]", "G", lo=1e-6, hi=1e6),
    *integrator_params(1e-6, 1e-6, "measured: |theta_hat - ref| 6e-5, |u - ref| 4e-4 in 0.3 s; "
                       "dopri5 at 1e-6 is off by 1.5e-3 in u, and tolerances below ~1e-8 reach "
                       "the round-off floor of the alpha_4 / eps^4 = 6e10 observer gain"),
)


def _theta(v) -> dict:
    for name in ("I", "J", "M", "L", "k", "g"):
        if not (np.isfinite(v[name]) and v[name] > 0):
            raise DesignError(f"physical parameter {name} must be > 0, got {v[name]}")
    return theta_of(v["I"], v["J"], v["M"], v["L"], v["k"], v["g"])


def _sets(v):
    th = np.array(list(_theta(v).values()))
    u = v["uncertainty"]
    if not 0 < u < 1:
        raise DesignError(f"uncertainty must be in (0, 1), got {u}",
                          hint="theta_4 (the high-frequency gain) must stay > 0 on Omega")
    omega = Box(tuple(th * (1 - u)), tuple(th * (1 + u)), THETA_NAMES)
    delta = v["delta_rel"] * (np.array(omega.hi) - np.array(omega.lo))
    # Gamma scaled to each parameter's range, so every estimate moves at a similar pace
    gamma = v["gamma"] * (np.array(omega.hi) - np.array(omega.lo)) ** 2 / np.sum(
        (np.array(omega.hi) - np.array(omega.lo)) ** 2)
    return th, omega, tuple(delta), tuple(gamma)


def _reference(v):
    lam = v["lam"]
    terms = [(v[f"r_amp{j}"], v[f"r_freq{j}"]) for j in (1, 2, 3) if v[f"r_amp{j}"] != 0]
    if not terms:
        raise DesignError("the command r is identically 0: no reference to track",
                          hint="give at least one nonzero r_ampj")
    amps, freqs = zip(*terms)
    return LinearReferenceModel((4 * lam, 6 * lam**2, 4 * lam**3, lam**4), lam**4,
                                MultiSineCommand(amps, freqs))


def _K(v):
    pole = v["pole"]
    return gain_for_polynomial([4 * pole, 6 * pole**2, 4 * pole**3, pole**4])


def report(values: dict, *, explain_printed: bool = False, excitation: bool = True):
    """The design computed from the physical values (no printed values exist)."""
    from adaptctl.analysis import khalil_design, reference_bounds

    v = values
    th, omega, delta, gamma = _sets(v)
    ref = _reference(v)
    yb = reference_bounds(ref, 4)  # for all t >= 0: independent of the horizon T
    return khalil_design(
        flexjoint_model().io_model, K=_K(v), omega=omega, delta=delta, gamma=gamma,
        yr_bounds=yb, E0=[v["e0"]] * 4, observer_alpha=(4, 6, 4, 1), eps=v.get("eps"),
        reference=ref if excitation else None, theta_true=th, pe_window=20.0,
        pe_horizon=100.0, explain_printed=explain_printed,
        title="Flexible-joint manipulator (Khalil Lecture 4, slide 8): design")


#: parameters that do not change the saturation levels (a study over them reuses one design;
#: nor does the horizon T, since Y_R bounds the reference for all t >= 0)
_NOT_IN_DESIGN = frozenset({"eps", "d", "d_freq", "method", "h", "dt_save", "saturation", "T",
                            "q1_0"})


@lru_cache(maxsize=64)
def _levels(key: tuple) -> dict:
    from adaptctl.analysis.design_cache import cached_design

    def compute():
        rep = report(dict(key), excitation=False)
        return {name: rep[name] for name in ("S", "S_1", "S_2", "S_3", "S_4", "c1", "c2", "c4")}

    # on disk by its inputs: the design takes seconds, a run after the first needs none of it
    return cached_design("khalil-flexjoint/levels", dict(key), compute)


def _build(values: dict, feedback: str) -> Setup:
    v = values
    th, omega, delta, gamma = _sets(v)
    model = flexjoint_model().io_model
    rep = _levels(tuple(sorted((k, x) for k, x in v.items() if k not in _NOT_IN_DESIGN)))
    K = _K(v)
    P = lyapunov_P(tracking_matrix(K), np.eye(4))
    S = rep["S"]
    S_phi = tuple(rep[f"S_{i + 1}"] for i in range(4))
    ctrl = CertaintyEquivalenceController(model, K=tuple(K), P=P, S=S, S_phi=S_phi)
    s0 = v["theta_hat0_scale"]
    law = ProjectionLaw(omega, delta, gamma, tuple(s0 * th))
    obs = HighGainObserver(tuple(observer_gains([4, 6, 4, 1])), v["eps"])
    plant = flexjoint_plant(v["I"], v["J"], v["M"], v["L"], v["k"], v["g"],
                            (v["q1_0"], 0.0, 0.0, 0.0))
    dist = Disturbance.sine(v["d"], v["d_freq"], (0.0, 0.0, 0.0, 1.0 / v["J"]))
    loop = KhalilLoop(plant, _reference(v), obs, ctrl, law, feedback=feedback, disturbance=dist)
    h = v["h"] if v["h"] > 0 else None
    info = {"theta": dict(zip(THETA_NAMES, th.tolist())), "K": K.tolist(), "P": P.tolist(),
            "Omega": str(omega), "gamma": list(gamma), "delta": list(delta),
            "saturation": {"S": S, **{f"S{i + 1}": s for i, s in enumerate(S_phi)},
                           "source": "computed"},
            "c1": rep["c1"], "c2": rep["c2"], "c4": rep["c4"],
            "observer_poles": [[z.real, z.imag] for z in observer_poles(obs.alpha, obs.eps)],
            "step": h if h is not None else default_step(loop), "feedback": feedback,
            "disturbance_bound": abs(v["d"]), "E0": {"box": [v["e0"]] * 4}}
    return Setup(loop=loop, t_final=v["T"], dt_save=v["dt_save"], options=solver_options(v, h),
                 theta_true=dict(zip(THETA_NAMES, th.tolist())), design=info)


def _figure(res, setup, values):
    import matplotlib.pyplot as plt

    t = res.t
    fig, ax = plt.subplots(3, 2, figsize=(11, 9), constrained_layout=True)
    ax[0, 0].plot(t, res.signal("y"), label="y = q1")
    ax[0, 0].plot(t, res.signal("yr"), "--", label="y_r")
    ax[0, 0].set(title="link angle and reference (first 30 s)", xlim=(0, min(30, t[-1])),
                 ylabel="q1, y_r [rad]")
    ax[0, 0].legend()
    ax[0, 1].semilogy(t, np.abs(res.tracking_error) + 1e-12)
    ax[0, 1].set(title="|e| = |y - y_r|", xlim=(0, t[-1]), ylabel="|e| [rad]")
    ax[1, 0].plot(t, res.signal("u"))
    ax[1, 0].set(title="u (motor torque)", xlim=(0, t[-1]), ylabel="u [N m]")
    m = t <= 0.5
    ax[1, 1].plot(t[m], res.signal("u")[m])
    ax[1, 1].set(title=f"u during the observer's peaking (level S = "
                 f"{setup.design['saturation']['S']:.3g})", xlim=(0, 0.5), ylabel="u [N m]")
    for i, (k, est) in enumerate(res.estimates.items()):
        tv = setup.theta_true[k]
        a = ax[2, 0] if i < 2 else ax[2, 1]
        a.plot(t, est / tv, label=f"{k}_hat / {k} (true {tv:.4g})")
        a.axhline(1.0, color="k", lw=0.6, ls=":")
    for a in ax[2]:
        a.set(title="estimates relative to the truth", xlim=(0, t[-1]), ylim=(0.4, 1.6),
              ylabel="theta_hat / theta [-]")
        a.legend()
    return finish(fig, ax.flat, setup, values,
                  f"Flexible-joint manipulator (slide 8), eps = {values['eps']:g}")


FLEXJOINT = Scenario(
    name="khalil-flexjoint",
    summary="single-link flexible-joint manipulator of slide 8 (n = 4, four unknown theta), "
            "exciting three-sine reference",
    citation=CITATION,
    params=PARAMS,
    builder=_build,
    figure=_figure,
    report=report,
)
