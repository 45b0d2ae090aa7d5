"""Khalil, Lecture 4, Example 1: ``G(s) = c / (s (s + a))`` tracking a reference model.

Source: Khalil, *High-Gain Observers in Nonlinear Feedback Control*, Lecture 4, Example 1,
slides 26-35; reconstructed in ``docs/equations.md``, section A.10.

Design (slides 28-30)::

    K = [omega^2, 2 zeta omega],  A_m = A - bK
    P = alpha [[2 omega (1 + zeta), 1], [1, 2/omega]],  Q = alpha diag(2 omega^2, 2 (4 zeta - 1))
    u = psi = (1/c_hat) [-K e + y_r'' + a_hat (e_2 + y_r')]
    phi = [-2 alpha (e_1 + 2 e_2/omega)(e_2 + y_r'),  2 alpha (e_1 + 2 e_2/omega) psi]
    zeta = 0.7, omega = 1, alpha = 0.5, gamma = 10, delta = 0.1, eps = 0.01
    c1 = max_{E0} e'Pe = 7.4 alpha,  c2 = 9.41/gamma (<= 10/gamma),  c4 = 4.8
    S = 10.1, S1 = 10, S2 = 32.2  (printed; see the note below)

Here Q is chosen by the formula above and P is *computed* from the Lyapunov equation
(scipy.linalg); the tests check that it equals the slide's closed form. K comes from the
reference model's polynomial, c1 and c2 from the sets; the saturation levels are the
printed ones because the lecture's own bounds on |psi|, |phi_i| are not reproducible from
the stated sets (spec A.10 [X]: the exact maxima are 12.06, 16.47, 52.54).

Reconstruction choices (spec A.10 in ``docs/equations.md``), exposed as parameters:

- r(t) = sin t, not stated in the lecture [G];
- observer polynomial s^2 + s + 1 (alpha1 = alpha2 = 1), not printed, inferred from the
  axes of slide 35 [F];
- the saturation levels are printed but inconsistent with the stated sets [X].

The module also holds a plain-Python transcription of slides 26-29 (``slide29_*`` and
:func:`python_closed_loop`), written without the library's components, used by the tests
as an independent oracle and by the benchmark as the peers' right-hand side.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from adaptctl.components import (
    CertaintyEquivalenceController,
    Disturbance,
    HighGainObserver,
    LinearReferenceModel,
    ProjectionLaw,
    SineCommand,
)
from adaptctl.design import (
    Box,
    c1_box,
    c2_box,
    gain_for_polynomial,
    lyapunov_P,
    observer_gains,
    observer_poles,
    tracking_matrix,
)
from adaptctl.errors import DesignError
from adaptctl.models.servo import servo_model, servo_plant
from adaptctl.scenarios.base import Param, Scenario, Setup, integrator_params, solver_options
from adaptctl.loops import KhalilLoop
from adaptctl.scenarios.figures import finish
from adaptctl.sim.simulate import default_step

CITATION = ("Khalil, High-Gain Observers in Nonlinear Feedback Control, Lecture 4, "
            "Example 1, slides 26-35; reconstruction: adaptctl docs/equations.md A.10")

_COMMON = (
    Param("zeta", 0.7, "reference-model damping ratio", "C", positive=True, hi=100.0),
    Param("omega", 1.0, "reference-model natural frequency [rad/s]", "C", positive=True, hi=1e4),
    Param("alpha", 0.5, "scale of P = alpha [[2w(1+z), 1], [1, 2/w]] (slide 28)",
          "C", positive=True, hi=1e6),
    Param("gamma", 10.0, "adaptation gain, Gamma = gamma I", "C", positive=True, hi=1e8),
    Param("delta", 0.1, "projection margin, Omega_delta = Omega enlarged by delta",
          "C", positive=True, hi=1e6),
    Param("eps", 0.01, "high-gain observer epsilon", "C", lo=1e-6, hi=1.0),
    Param("alpha1", 1.0, "observer polynomial s^2 + alpha1 s + alpha2", "F", lo=-1e6, hi=1e6),
    Param("alpha2", 1.0, "observer polynomial s^2 + alpha1 s + alpha2", "F", lo=-1e6, hi=1e6),
    Param("saturation", "printed", "saturation levels: the printed S, S1, S2 or the computed maxima "
          "over the stated sets", "X", choices=("printed", "computed")),
    Param("S", 10.1, "saturation level of psi (printed; exact max over the stated sets is 12.06)",
          "X", positive=True, hi=1e9),
    Param("S1", 10.0, "saturation level of phi_1 (printed; exact max 16.47)",
          "X", positive=True, hi=1e9),
    Param("a_min", -1.9, "Omega: lower bound of a", "C", lo=-1e6, hi=1e6),
    Param("a_max", 1.9, "Omega: upper bound of a", "C", lo=-1e6, hi=1e6),
    Param("e0", 1.0, "E0 = {|e_1| <= e0, |e_2| <= e0}, used for c1", "C", lo=0.0, hi=1e6),
    Param("c4", 4.8, "E1 = {e'Pe <= c4}", "C", positive=True, hi=1e9),
    Param("yr_bound", 1.5, "|y_r'|, |y_r''| <= yr_bound, the set Y_R of the saturation levels",
          "C", lo=0.0, hi=1e6),
    Param("r_amp", 1.0, "command r(t) = r_amp sin(r_freq t)", "G", lo=-1e6, hi=1e6),
    Param("r_freq", 1.0, "command frequency [rad/s]", "G", positive=True, hi=1e4),
    Param("command", "sine", "the command r: sine (r_amp sin(r_freq t)), square (r_amp "
          "sign(sin(r_freq t))) or steps (the piecewise-constant levels of steps); square and "
          "steps are slide 3's piecewise-continuous commands", "G",
          choices=("sine", "square", "steps")),
    Param("steps", "0:1,10:-1,20:0.5,30:0", "with command=steps: TIME:LEVEL pairs, r = LEVEL "
          "from TIME on (0 before the first)", "G", text=lambda v: _steps_text(v)),
    Param("ydot0", 0.0, "initial y'", "C", lo=-1e6, hi=1e6),
    Param("a_hat0", 0.0, "initial estimate of a", "C", lo=-1e6, hi=1e6),
    Param("d", 0.0, "disturbance bound: d sin(d_freq t) added to y'' (slides 46-47)",
          "G", lo=0.0, hi=1e6),
    Param("d_freq", 5.0, "disturbance frequency [rad/s]", "G", positive=True, hi=1e4),
    Param("T", 50.0, "horizon [s]", "C", positive=True, hi=1e6),
    Param("dt_save", 1e-3, "save interval of the trajectory [s]", "G", lo=1e-6, hi=1e6),
    *integrator_params(5e-7, 1e-7, "Rodas5P with the switch test: measured on "
                       "khalil-ex1-unknown over it and 12 draws of (a, c) from Omega, "
                       "|theta_hat - ref| at most 4.7e-6 and |u - ref| 2.4e-6, and 1.5e-6 in "
                       "theta_hat from 12 initial steps (Rodas4 at 1e-6 / 1e-7: 7.7e-6 and "
                       "4.0e-5 in twice the steps; without the switch test Rodas5P loses a "
                       "0.35 ms pulse of phi_a from some step sequences: 3.5e-4); RK4 at its "
                       "pole-rule step is off by 0.12 and 1.0", method="rodas5p"),
)

KNOWN_C_PARAMS = (
    Param("a", 1.0, "true a (plant y'' = -a y' + c u)", "C", lo=-1e6, hi=1e6),
    Param("c", 2.0, "true and known c", "C", lo=-1e6, hi=1e6),
    Param("y0", 0.0, "initial output y(0)", "C", lo=-1e6, hi=1e6),
) + _COMMON

UNKNOWN_PARAMS = (
    Param("a", -1.0, "true a (plant y'' = -a y' + c u)", "C", lo=-1e6, hi=1e6),
    Param("c", 2.0, "true c", "C", lo=-1e6, hi=1e6),
    Param("y0", 1.0, "initial output y(0)", "C", lo=-1e6, hi=1e6),
    Param("c_hat0", 1.1, "initial estimate of c", "C", lo=-1e6, hi=1e6),
    Param("S2", 32.2, "saturation level of phi_2 (printed; exact max 52.54)",
          "X", positive=True, hi=1e9),
    Param("c_min", 1.1, "Omega: lower bound of c", "C", lo=-1e6, hi=1e6),
    Param("c_max", 2.9, "Omega: upper bound of c", "C", lo=-1e6, hi=1e6),
) + _COMMON


def _steps_text(value: str) -> str:
    from adaptctl.components.reference import parse_steps

    times, levels = parse_steps(value, "steps")
    return ",".join(f"{t:g}:{lv:g}" for t, lv in zip(times, levels))


def _command(v: dict):
    """The command r of the reference model: the sine, the square wave or the steps."""
    if v.get("command", "sine") == "steps":
        from adaptctl.components.reference import StepsCommand

        return StepsCommand.from_text(v["steps"])
    if v.get("command") == "square":
        from adaptctl.components.reference import SquareCommand

        return SquareCommand(v["r_amp"], v["r_freq"])
    return SineCommand(v["r_amp"], v["r_freq"])


def design(zeta: float, omega: float, alpha: float) -> dict[str, np.ndarray]:
    """K, A_m, Q and P of slide 28.

    ``Q = alpha diag(2 omega^2, 2 (4 zeta - 1))`` must be positive definite, i.e.
    ``zeta > 1/4``; ``P`` then solves ``P A_m + A_m' P = -Q``.
    """
    if not omega > 0:
        raise DesignError(f"omega must be > 0, got {omega}")
    if not alpha > 0:
        raise DesignError(f"alpha (the scale of P) must be > 0, got {alpha}")
    if not zeta > 0.25:
        raise DesignError(f"zeta = {zeta:g}: the slide-28 P needs zeta > 1/4 "
                          "(then Q = alpha diag(2 w^2, 2(4 zeta - 1)) > 0)",
                          hint="the lecture uses zeta = 0.7")
    K = gain_for_polynomial([2 * zeta * omega, omega**2])
    Am = tracking_matrix(K)
    Q = alpha * np.diag([2 * omega**2, 2 * (4 * zeta - 1)])
    P = lyapunov_P(Am, Q)
    return {"K": K, "Am": Am, "Q": Q, "P": P}


def _sets(v, known_c: bool):
    if known_c:
        return Box((v["a_min"],), (v["a_max"],), ("a",)), {"S": 10.1, "S_1": 10.0}
    return (Box((v["a_min"], v["c_min"]), (v["a_max"], v["c_max"]), ("a", "c")),
            {"S": 10.1, "S_1": 10.0, "S_2": 32.2})


def report(values: dict, known_c: bool, *, explain_printed: bool = True):
    """The design of slides 28-30 computed, beside the printed constants (spec A.10)."""
    from adaptctl.analysis import khalil_design

    v = values
    d = design(v["zeta"], v["omega"], v["alpha"])
    omega_set, printed = _sets(v, known_c)
    printed.update({"c1": 3.7, "c2": 0.941 if not known_c else None, "c4": 4.8})
    model = servo_model(c_known=v["c"]) if known_c else servo_model()
    e0 = [v["y0"], v["ydot0"]]  # y_r(0) = y_r'(0) = 0
    return khalil_design(
        model, K=d["K"], Q=d["Q"], omega=omega_set, delta=v["delta"], gamma=v["gamma"],
        yr_bounds=[v["yr_bound"]] * 3, E0=[v["e0"], v["e0"]], c4=v["c4"],
        observer_alpha=(v["alpha1"], v["alpha2"]), eps=v["eps"], printed=printed,
        initial_errors=[e0], explain_printed=explain_printed,
        reference=LinearReferenceModel.second_order(v["zeta"], v["omega"], _command(v)),
        theta_true=[v["a"]] if known_c else [v["a"], v["c"]],
        pe_window=4 * np.pi / v["r_freq"], pe_horizon=60.0,
        title="Khalil Lecture 4, Example 1" + (" (c known)" if known_c else "")
              + ": design (slides 28-30)")


def _check_truth(values: dict, known_c: bool) -> None:
    """Refuse a true ``(a, c)`` outside Omega (slide 26); also a sweep's per-run check."""
    omega_set, _ = _sets(values, known_c)
    truth = [values["a"]] if known_c else [values["a"], values["c"]]
    omega_set.check_contains(truth, "the true parameter must lie in Omega (slide 26)")


#: The true plant parameters are plain entries of the loop's parameter array: the design
#: (Omega, the saturation levels, K, P) does not depend on them, so a Monte Carlo over Omega
#: changes ``plant.a`` / ``plant.c`` of one built loop (``adaptctl sweep``). With c known,
#: c also enters the controller's model, so only a is a loop parameter there.
_LOOP_NAMES = {"eps": "observer.eps", "d": "disturbance.gain", "Ts": "sampler.Ts",
               "a": "plant.a"}


def _build(values: dict, feedback: str, known_c: bool) -> Setup:
    v = values
    if not (np.isfinite(v["T"]) and v["T"] > 0):
        raise DesignError(f"horizon T must be a finite number > 0, got {v['T']}",
                          hint="the lecture simulates T = 50 s")
    d = design(v["zeta"], v["omega"], v["alpha"])
    omega_set, _ = _sets(v, known_c)
    if known_c:
        theta0 = (v["a_hat0"],)
        S, S_phi = v["S"], (v["S1"],)
        model = servo_model(c_known=v["c"])
        theta_true = {"a": v["a"]}
    else:
        theta0 = (v["a_hat0"], v["c_hat0"])
        S, S_phi = v["S"], (v["S1"], v["S2"])
        model = servo_model()
        theta_true = {"a": v["a"], "c": v["c"]}
    if v["saturation"] == "computed":
        rep = report(v, known_c, explain_printed=False)
        S = rep["S"]
        S_phi = tuple(rep[f"S_{i + 1}"] for i in range(len(S_phi)))
    _check_truth(v, known_c)
    law = ProjectionLaw(omega_set, v["delta"], v["gamma"], theta0)
    obs = HighGainObserver(tuple(observer_gains([v["alpha1"], v["alpha2"]])), v["eps"])
    ref = LinearReferenceModel.second_order(v["zeta"], v["omega"],
                                            _command(v))
    ctrl = CertaintyEquivalenceController(model, K=tuple(d["K"]), P=d["P"], S=S,
                                          S_phi=S_phi)
    plant = servo_plant(v["a"], v["c"], y0=v["y0"], ydot0=v["ydot0"])
    dist = Disturbance.sine(v["d"], v["d_freq"], (0.0, 1.0))
    loop = KhalilLoop(plant, ref, obs, ctrl, law, feedback=feedback, disturbance=dist)
    c1 = c1_box(d["P"], [v["e0"], v["e0"]])
    c2 = c2_box(omega_set, v["delta"], v["gamma"])
    P, Q = d["P"], d["Q"]
    h = v["h"] if v["h"] > 0 else None
    info = {
        "K": d["K"].tolist(), "P": P.tolist(), "Q": Q.tolist(),
        "c0": float(np.linalg.eigvalsh(Q).min() / np.linalg.eigvalsh(P).max()),
        "c1": c1, "c2": c2, "c4": v["c4"], "c1_plus_c2_below_c4": bool(c1 + c2 < v["c4"]),
        "Omega": str(omega_set), "Omega_delta": str(law.omega_delta),
        "saturation": {"S": S, **{f"S{i + 1}": s for i, s in enumerate(S_phi)},
                       "source": v["saturation"]},
        "disturbance_bound": abs(v["d"]),
        "observer_poles": [[z.real, z.imag] for z in observer_poles(obs.alpha, obs.eps)],
        "step": h if h is not None else default_step(loop),
        "feedback": feedback,
        "E0": {"box": [v["e0"], v["e0"]]},  # checked against e(0) (scenarios/initial.py)
    }
    return Setup(loop=loop, t_final=v["T"], dt_save=v["dt_save"], options=solver_options(v, h),
                 theta_true=theta_true, design=info)


# -- the plain-Python transcription of slides 26-29 ------------------------------------------

def slide29_psi(e, yr_d1, yr_d2, a_hat, c_hat, zeta=0.7, omega=1.0):
    """``psi = (1/c_hat) [-K e + y_r'' + a_hat (e_2 + y_r')]`` (slide 29), hand-written."""
    K = (omega**2, 2 * zeta * omega)
    return (-(K[0] * e[0] + K[1] * e[1]) + yr_d2 + a_hat * (e[1] + yr_d1)) / c_hat


def slide29_phi(e, yr_d1, psi, alpha=0.5, omega=1.0):
    """``phi = [-2 alpha (e_1 + 2 e_2/omega)(e_2 + y_r'),  2 alpha (e_1 + 2 e_2/omega) psi]`` (slide 29)."""
    w = 2 * alpha * (e[0] + 2 * e[1] / omega)
    return np.array([-w * (e[1] + yr_d1), w * psi])


def python_closed_loop(values: dict, feedback: str = "output"):
    """Plain-Python right-hand side of Example 1 (unknown a, c) from the slide formulas.

    State ``[y, y', y_r, y_r', e_hat_1, e_hat_2, a_hat, c_hat]`` (the library's layout).
    Written directly from slides 13, 16, 21, 26-29 without any adaptctl component, so it
    is an independent check of the compiled closed loop.

    Returns
    -------
    rhs : callable(t, x) -> ndarray, shape (8,)
    u_of : callable(t, x) -> float
    x0 : ndarray, shape (8,)
    """
    v = values
    z, w, al, g, d, eps = v["zeta"], v["omega"], v["alpha"], v["gamma"], v["delta"], v["eps"]
    a1, a2 = v["alpha1"], v["alpha2"]
    lo = np.array([v["a_min"], v["c_min"]])
    hi = np.array([v["a_max"], v["c_max"]])
    S, S1, S2 = v["S"], v["S1"], v["S2"]
    a, c = v["a"], v["c"]
    ra, rf = v["r_amp"], v["r_freq"]

    def sat(x, L):
        return L * np.clip(x / L, -1.0, 1.0)

    def control(t, x):
        y, yd, yr, yrd, eh1, eh2, ah, ch = x
        r = ra * np.sin(rf * t)
        yrdd = -2 * z * w * yrd - w**2 * yr + w**2 * r
        e = (eh1, eh2) if feedback == "output" else (y - yr, yd - yrd)
        psi = slide29_psi(e, yrd, yrdd, ah, ch, z, w)
        phi = slide29_phi(e, yrd, psi, al, w)
        return sat(psi, S), np.array([sat(phi[0], S1), sat(phi[1], S2)]), yrdd

    def rhs(t, x):
        y, yd, yr, yrd, eh1, eh2, ah, ch = x
        u, phis, yrdd = control(t, x)
        th = np.array([ah, ch])
        dth = g * phis
        for i in range(2):  # projection, slide 13
            if th[i] > hi[i] and phis[i] > 0:
                dth[i] *= 1 + (hi[i] - th[i]) / d
            elif th[i] < lo[i] and phis[i] < 0:
                dth[i] *= 1 + (th[i] - lo[i]) / d
        e1 = y - yr
        return np.array([yd, -a * yd + c * u, yrd, yrdd,
                         eh2 + a1 / eps * (e1 - eh1), a2 / eps**2 * (e1 - eh1),
                         dth[0], dth[1]])

    x0 = np.array([v["y0"], v["ydot0"], 0.0, 0.0, 0.0, 0.0, v["a_hat0"], v["c_hat0"]])
    return rhs, (lambda t, x: control(t, x)[0]), x0


# -- figures ------------------------------------------------------------------------------


def _panel_tracking(ax, res, slide):
    ax.plot(res.t, res.signal("y"), label="y")
    ax.plot(res.t, res.signal("yr"), "--", label="y_r")
    ax.set(title=f"slide {slide} (a): output and reference", xlim=(0, 50), ylim=(-2, 2),
           ylabel="y, y_r [-]")
    ax.legend()


def _fig_known(res, setup, values):
    import matplotlib.pyplot as plt

    t = res.t
    fig, ax = plt.subplots(2, 2, figsize=(11, 6.5), constrained_layout=True)
    _panel_tracking(ax[0, 0], res, 31)
    ax[1, 0].plot(t, res.signal("u"))
    ax[1, 0].set(title="slide 31 (b): u", xlim=(0, 50), ylim=(-1, 1), ylabel="u [-]")
    ax[0, 1].plot(t, res.tracking_error)
    ax[0, 1].set(title="slide 32 (a): e = y - y_r", xlim=(0, 20), ylim=(-0.15, 0.05),
                 ylabel="e [-]")
    ax[1, 1].plot(t, res.estimates["a"], label="estimate of a")
    ax[1, 1].axhline(values["a"], color="k", lw=0.6, ls=":")
    ax[1, 1].set(title="slide 32 (b): estimate of a", xlim=(0, 20), ylim=(0, 1.5),
                 ylabel="a_hat [-]")
    return finish(fig, ax.flat, setup, values,
                  f"Khalil Lecture 4, Example 1, c known: a = {values['a']:g}, "
                  f"c = {values['c']:g}, eps = {values['eps']:g}")


def _fig_unknown(res, setup, values):
    import matplotlib.pyplot as plt

    t = res.t
    fig, ax = plt.subplots(3, 2, figsize=(11, 9), constrained_layout=True)
    _panel_tracking(ax[0, 0], res, 33)
    ax[0, 1].plot(t, res.signal("u"))
    ax[0, 1].set(title="slide 33 (b): u (saturates at +-S during peaking)", xlim=(0, 50),
                 ylim=(-2, 2), ylabel="u [-]")
    ax[1, 0].plot(t, res.tracking_error)
    ax[1, 0].set(title="slide 34 (a): e = y - y_r", xlim=(0, 50), ylim=(-0.5, 1),
                 ylabel="e [-]")
    ax[1, 1].plot(t, res.estimates["a"], label="estimate of a")
    ax[1, 1].plot(t, res.estimates["c"], "--", label="estimate of c")
    ax[1, 1].set(title="slide 34 (b): estimates", xlim=(0, 50), ylim=(-2, 3),
                 ylabel="a_hat, c_hat [-]")
    ax[1, 1].legend()
    m = t <= 0.3
    ax[2, 0].plot(t[m], res.signal("u")[m])
    ax[2, 0].set(title="slide 35 (a): u, peaking", xlim=(0, 0.3), ylim=(-20, 20),
                 ylabel="u [-]")
    ax[2, 1].plot(t[m], res.signal("e.2")[m], label="e_2")
    ax[2, 1].plot(t[m], res.e_hat[m, 1], "--", label="estimate of e_2")
    ax[2, 1].set(title="slide 35 (b): e_2 and its estimate", xlim=(0, 0.3), ylim=(-20, 60),
                 ylabel="e_2, e_hat_2 [1/s]")
    ax[2, 1].legend()
    return finish(fig, ax.flat, setup, values,
                  f"Khalil Lecture 4, Example 1, a and c unknown: a = {values['a']:g}, "
                  f"c = {values['c']:g}, eps = {values['eps']:g}")


KNOWN_C = Scenario(
    name="khalil-ex1-known-c",
    summary="Example 1, c/(s(s+a)) with c = 2 known, a = 1 adapted (slides 31-32)",
    citation=CITATION,
    params=KNOWN_C_PARAMS,
    builder=lambda values, fb: _build(values, fb, known_c=True),
    figure=_fig_known,
    report=lambda values: report(values, known_c=True),
    loop_names=_LOOP_NAMES,
    point_check=lambda values: _check_truth(values, known_c=True),
)

UNKNOWN = Scenario(
    name="khalil-ex1-unknown",
    summary="Example 1, c/(s(s+a)) with a = -1, c = 2 both adapted, y(0) = 1 (slides 33-35)",
    citation=CITATION,
    params=UNKNOWN_PARAMS,
    builder=lambda values, fb: _build(values, fb, known_c=False),
    figure=_fig_unknown,
    report=lambda values: report(values, known_c=False),
    loop_names={**_LOOP_NAMES, "c": "plant.c"},
    point_check=lambda values: _check_truth(values, known_c=False),
)


# -- tracking without persistent excitation (Khalil, Lecture 4, slides 17-20, 43-47) -----

#: Example 1 with both parameters unknown and the command r = 0: the reference y_r = 0
#: excites nothing, so the regressor along it vanishes
NO_PE_PARAMS = tuple(replace(p, default=0.0, doc="command r(t) = r_amp sin(r_freq t); 0 here: "
                             "y_r = 0, no excitation")
                     if p.name == "r_amp" else p for p in UNKNOWN_PARAMS)


def _no_pe_metrics(res, setup, values) -> dict:
    """The excitation level along the reference (slides 17-20) and the estimates' errors:
    tracking converges (e -> 0) while theta_hat stops at a point that is not theta."""
    from adaptctl.analysis.excitation import excitation_level, regressor_along_reference

    loop = setup.loop
    T = float(values["T"])
    t = np.linspace(0.0, T, 2001)
    w, _, _ = regressor_along_reference(loop.controller.model, setup.theta_true,
                                        loop.reference, t)
    window = min(T, 2 * np.pi / float(values["r_freq"]))
    level = excitation_level(t, w, window=window)
    final = {k: float(v[-1]) for k, v in res.estimates.items()}
    verdict = ("sufficient" if level.exciting else "insufficient: the regressor along the "
               "reference is not persistently exciting, so theta_hat need not converge to "
               "theta (slides 17-20)")
    return {"excitation": {**level.as_dict(), "verdict": verdict},
            "parameter_error": {k: final[k] - setup.theta_true[k] for k in final}}


def _fig_no_pe(res, setup, values):
    fig = _fig_unknown(res, setup, values)
    title = fig._suptitle.get_text() if fig._suptitle is not None else ""  # it names the mode
    fig.suptitle(f"Without excitation (r = {values['r_amp']:g}): e -> 0, theta_hat stops away "
                 f"from theta (slides 17-20)\n{title}")
    return fig


NO_PE = replace(
    UNKNOWN, name="khalil-ex1-no-pe",
    summary="Example 1 with r = 0: no persistent excitation, e -> 0 while theta_hat stops "
    "away from theta (slides 17-20)",
    params=NO_PE_PARAMS, figure=_fig_no_pe, metrics=_no_pe_metrics)
