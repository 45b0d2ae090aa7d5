"""Scenario files with an ``[affine]`` section: the sliding observer-controller on your model.

    [affine]                     # x' = f(x) + g(x) u, y = h(x), in SymPy syntax
    states = ["x1", "x2", "x3", "x4"]
    f = ["x2", "-Ma*sin(x1) - Ka*(x1 - x3)", "x4", "Km*(x1 - x3) - Bm*x4"]
    g = ["0", "0", "0", "1/Jm"]
    h = "x3"
    params = { Jm = 0.05, Ma = 25, Ka = 200, Km = 4000, Bm = 2 }     # the truth (plant)
    nominal = { Jm = 0.06, Ma = 30, Ka = 300, Km = 4500, Bm = 1.5 }  # observer/controller
    region = { x1 = [-3, 3], x2 = [-20, 20], x3 = [-3, 3], x4 = [-20, 20] }  # T checked here

    [sliding]                    # (18), (23), (32)-(37); every key optional
    sigma = 10.0
    theta = 50.0
    k_o = 1000.0
    xi = [10.0]

    [reference]                  # as in the Khalil files; sinusoid by default
    [simulation]                 # T, dt_save, method (rk4 by default), h, rtol, atol

    [fault]                      # optional: an actuator fault and its estimate
    schedule = "5:-0.2"          # u -> (1 + pi(t)) u, TIME:PI pairs (--set fault=none: none)
    gamma_pi = 1000.0            # the Marino-Tomei law's gain
    box = [-0.5, 0.5]            # the box known to hold pi
    delta_pi = 0.05              # the projection's layer
    detect_threshold = 0.15      # |pi_hat(t) - pi_hat(detect_arm)| that declares a fault
    detect_arm = 2.0             # the detector's start [s]

With ``[fault]`` the observer is the sliding observer with the fault parameter
(:mod:`adaptctl.components.fault_observer`; the model must have every ``L_g L_f^i h``
constant), and ``summary.json`` gets the detector's numbers, as the built-in
``sliding-pendulum-fault`` does.

The expressions are parsed by the whitelist parser (:mod:`adaptctl.symbolic.safe_parse`),
never evaluated. ``region`` (optional) runs :meth:`AffineModel.check_diffeomorphism` when
the scenario is built.
"""

from __future__ import annotations

from pathlib import Path

from adaptctl.components.noise import MeasurementNoise
from adaptctl.errors import ParameterError
from adaptctl.scenarios.base import Param, Scenario, Setup, integrator_params, solver_options


def affine_scenario(doc: dict, path: Path, reference) -> Scenario:
    """The :class:`Scenario` of a checked document with an ``[affine]`` section."""
    from adaptctl.loops.sliding import SlidingDesign, SlidingLoop
    from adaptctl.symbolic.affine import AffineModel

    af, sl, sim = doc["affine"], doc.get("sliding", {}), doc.get("simulation", {})
    for key in ("states", "f", "g", "h"):
        if key not in af:
            raise ParameterError(f"{path}: [affine] needs {key}")
    try:
        model = AffineModel(af["states"], af["f"], af["g"], af["h"], params=af.get("params"),
                            description=af.get("description", ""))
    except ParameterError as exc:
        raise ParameterError(f"{path}: [affine] {exc.message}", hint=exc.hint) from None
    tag = lambda k, tab: "U" if k in tab else "D"  # noqa: E731
    d0 = SlidingDesign()
    nums = [("k_o", "observer tanh slope", {"positive": True, "hi": 1e7}),
            ("k_c", "controller tanh slope", {"positive": True, "hi": 1e7}),
            ("phi", "linear gain on S_c", {"positive": True, "hi": 1e6}),
            ("lam_o", "lambda of (32)", {"lo": 0.0, "hi": 1e4}),
            ("vartheta_o", "vartheta of (32)", {"lo": 0.0, "hi": 1e6}),
            ("lam_c", "lambda of (37)", {"lo": 0.0, "hi": 1e4}),
            ("vartheta_c", "vartheta of (37)", {"lo": 0.0, "hi": 1e6}),
            ("u_max", "|u| <= u_max (0: none)", {"lo": 0.0, "hi": 1e9})]
    params = [Param(k, float(sl.get(k, getattr(d0, k))), doc_, tag(k, sl), **lim)
              for k, doc_, lim in nums]
    params += [Param("noise_std", float(sl.get("noise_std", 0.0)), "std of the noise on y",
                     tag("noise_std", sl), lo=0.0, hi=1e6),
               Param("seed", float(sl.get("seed", 1)), "noise seed", tag("seed", sl), lo=0.0,
                     hi=2**31 - 1, integer=True),
               Param("T", float(sim.get("T", 10.0)), "horizon [s]", tag("T", sim),
                     positive=True, hi=1e6),
               Param("dt_save", float(sim.get("dt_save", 1e-3)), "save interval [s]",
                     tag("dt_save", sim), lo=1e-6, hi=1e6)]
    integ = integrator_params(float(sim.get("rtol", 1e-7)), float(sim.get("atol", 1e-7)),
                              "the file's, or 1e-7", method=sim.get("method", "rk4"))
    from dataclasses import replace

    integ = tuple(replace(p, default=float(sim.get("h", 1e-4)),
                          doc="RK4 step [s] (default 1e-4)") if p.name == "h" else p
                  for p in integ)
    params += list(integ)
    fl = doc.get("fault")
    if fl is not None:
        from adaptctl.scenarios.sliding_pendulum_fault import _fault_text

        if "schedule" not in fl:
            raise ParameterError(f"{path}: [fault] needs schedule (e.g. \"5:-0.2\")")
        try:
            schedule = _fault_text(fl["schedule"])
        except ParameterError as exc:
            raise ParameterError(f"{path}: [fault] schedule: {exc.message}",
                                 hint=exc.hint) from None
        box = tuple(float(x) for x in fl.get("box", (-0.5, 0.5)))
        params += [Param("fault", schedule, "the fault schedule TIME:PI pairs (none: none)",
                         tag("schedule", fl), text=_fault_text),
                   Param("gamma_pi", float(fl.get("gamma_pi", 1000.0)), "adaptation gain of "
                         "pi_hat", tag("gamma_pi", fl), lo=0.0, hi=1e9),
                   Param("detect_threshold", float(fl.get("detect_threshold", 0.15)),
                         "|pi_hat(t) - pi_hat(detect_arm)| that declares a fault",
                         tag("detect_threshold", fl), positive=True, hi=10.0),
                   Param("detect_arm", float(fl.get("detect_arm", 2.0)), "the detector's "
                         "start [s]", tag("detect_arm", fl), lo=0.0, hi=1e6)]
    fixed = {k: sl[k] for k in ("sigma", "theta", "theta_1", "eta0", "observer_mode")
             if k in sl}
    if fl is not None:
        fixed.update(fault_observer=True, pi_box=box,
                     delta_pi=float(fl.get("delta_pi", 0.05)))
    if "b" in sl:
        fixed["b"] = tuple(sl["b"])
    if "xi" in sl:
        fixed["xi"] = tuple(sl["xi"])

    def build(v: dict, feedback: str) -> Setup:
        if feedback != "output":
            raise ParameterError("the sliding observer-controller runs in output feedback only")
        if "region" in af:
            model.check_diffeomorphism(af["region"], values=af.get("nominal"))
        extra = {"gamma_pi": v["gamma_pi"]} if fl is not None else {}
        design = SlidingDesign(**fixed, **extra, **{k: v[k] for k, _, _ in nums})
        fault = None
        if fl is not None and v["fault"] != "none":
            from adaptctl.components.fault import ActuatorFault

            fault = ActuatorFault.from_text(v["fault"])
        loop = SlidingLoop(model, reference, design, nominal_params=af.get("nominal"),
                           fault=fault,
                           x0=tuple(af.get("x0", ())), z0=tuple(af.get("z0", ())),
                           noise=MeasurementNoise(std=v["noise_std"], seed=int(v["seed"]),
                                                  rate=float(sl.get("noise_rate", 1000.0))),
                           newton_start=tuple(af["newton_start"]) if "newton_start" in af
                           else None)
        info = {"rho": loop.rho, "Gamma": loop.Gamma.tolist(), "Theta": loop.Theta.tolist(),
                "inverse": loop.inverse_mode, "lie_f_h": [str(e) for e in model.lie_f],
                "lg_lf_h": [str(e) for e in model.lie_g_lie_f]}
        if fl is not None:
            import math

            onset = fault.onset if fault is not None else math.inf
            info.update(fault=v["fault"], fault_time=onset if math.isfinite(onset) else None,
                        detect_threshold=v["detect_threshold"], detect_arm=v["detect_arm"])
        return Setup(loop=loop, t_final=v["T"], dt_save=v["dt_save"],
                     options=solver_options(v, v["h"] if v["h"] > 0 else None),
                     theta_true={}, design=info)

    from adaptctl.scenarios.sliding_flexjoint import metrics as sliding_metrics

    def metrics(res, setup, values):
        out = sliding_metrics(res, setup, values)
        if fl is not None:
            from adaptctl.scenarios.sliding_pendulum_fault import metrics as fault_metrics

            out.update(fault_metrics(res, setup, values))
        return out

    return Scenario(name=str(doc.get("name", path.stem)),
                    summary=str(doc.get("summary", f"user sliding scenario from {path}")),
                    citation=str(doc.get("citation", str(path))), params=tuple(params),
                    builder=build, figure=_figure, metrics=metrics, observer_family=False,
                    loop_names={"k_o": "observer.k_o", "k_c": "controller.k_c"})


def _figure(res, setup, values):
    import matplotlib.pyplot as plt

    t = res.t
    fig, ax = plt.subplots(2, 2, figsize=(11, 6.5), constrained_layout=True)
    ax[0, 0].plot(t, res.signal("y"), label="y")
    ax[0, 0].plot(t, res.signal("yr"), "--", label="y_r")
    ax[0, 0].legend()
    ax[0, 0].set(title="output and reference")
    ax[0, 1].plot(t, res.tracking_error)
    ax[0, 1].set(title="tracking error y - y_r")
    ax[1, 0].plot(t, res.signal("u"))
    ax[1, 0].set(title="u", xlabel="t [s]")
    ax[1, 1].plot(t, res.signal("eta"))
    ax[1, 1].set(title="eta(t)", xlabel="t [s]")
    return fig
