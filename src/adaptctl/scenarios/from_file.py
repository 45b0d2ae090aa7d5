"""Scenarios from TOML files: bring your own plant in Khalil's input-output form, no Python.

A file gives the controller's model, the true plant, the sets and the simulation; the
library does the whole design of Lecture 4, slides 4-25 (:func:`adaptctl.analysis.khalil_design`:
K's check, P, c1..c4, Z, the saturation levels) and the run. Example
(``examples/pendulum.toml`` has a complete, commented one)::

    name = "pendulum"
    summary = "pendulum with unknown gravity, friction and gain"

    [model]                      # y^(n) = f0 + theta'f + (g0 + theta'g) u^(m)
    n = 2
    m = 0
    f0 = "0"
    f = { a = "-sin(y)", b = "-dy", c = "0" }
    g0 = 0.0
    g = { c = 1.0 }

    [plant]                      # the truth, in state form
    states = ["q", "dq"]
    rhs = { q = "dq", dq = "-a0*sin(q) - b0*dq + c0*u" }
    output = "q"
    params = { a0 = 9.81, b0 = 0.5, c0 = 2.0 }
    theta = { a = "a0", b = "b0", c = "c0" }      # the true theta from the plant's values
    x0 = [0.5, 0.0]

    [design]
    K = [4.0, 4.0]               # A_m = A - bK Hurwitz (or K_poly = [a_1, ..., a_n])
    Omega = { a = [5, 15], b = [0.1, 1.0], c = [1, 3] }
    delta = 0.1
    gamma = 10.0
    E0 = [1.0, 1.0]              # box of initial errors (or c1 = ...)

    [observer]
    alpha = [2.0, 1.0]
    eps = 0.01

    [reference]
    type = "sinusoid"            # or "multisine" (amplitudes, frequencies)
    amplitude = 0.5
    frequency = 1.0

    [simulation]
    T = 30.0

Numbers in ``[design]``, ``[observer]``, ``[simulation]`` and the plant's ``params`` can be
overridden with ``--set`` (``eps``, ``gamma``, ``delta``, ``T``, ``dt_save``, ``method``,
``h``, ``d`` and each plant parameter by its name).
"""

from __future__ import annotations

import tomllib
from functools import lru_cache
from pathlib import Path

import numpy as np

from adaptctl.components import (
    CertaintyEquivalenceController,
    Disturbance,
    HighGainObserver,
    LinearReferenceModel,
    MultiSineCommand,
    MultiSineReference,
    ProjectionLaw,
    SineCommand,
    SinusoidReference,
)
from adaptctl.design import Box, chain_matrices, gain_for_polynomial, lyapunov_P, observer_gains
from adaptctl.errors import DesignError, ParameterError
from adaptctl.scenarios.base import Param, Scenario, Setup
from adaptctl.sim import ClosedLoop

_SECTIONS = {"name", "summary", "citation", "model", "plant", "design", "observer",
             "reference", "simulation", "disturbance"}


def _need(tab: dict, key: str, where: str):
    if key not in tab:
        raise ParameterError(f"{where}: missing key {key!r}")
    return tab[key]


def _reference(r: dict):
    kind = r.get("type", "sinusoid")
    if kind == "sinusoid":
        return SinusoidReference(float(r.get("amplitude", 1.0)), float(r.get("frequency", 1.0)),
                                 float(r.get("phase", 0.0)), float(r.get("offset", 0.0)))
    if kind == "multisine":
        return MultiSineReference(tuple(_need(r, "amplitudes", "[reference]")),
                                  tuple(_need(r, "frequencies", "[reference]")),
                                  tuple(r.get("phases", ())), float(r.get("offset", 0.0)))
    if kind == "model":
        cmd = r.get("command", {"type": "sine"})
        if cmd.get("type", "sine") == "sine":
            c = SineCommand(float(cmd.get("amplitude", 1.0)), float(cmd.get("frequency", 1.0)))
        else:
            c = MultiSineCommand(tuple(cmd["amplitudes"]), tuple(cmd["frequencies"]))
        return LinearReferenceModel(tuple(_need(r, "den", "[reference]")),
                                    float(_need(r, "gain", "[reference]")), c)
    raise ParameterError(f"[reference] type = {kind!r} is not one of sinusoid, multisine, model")


def load_scenario(path: str | Path) -> Scenario:
    """Build a :class:`Scenario` from a TOML file (see the module docstring for the format)."""
    from adaptctl.symbolic import SymbolicIOModel, SymbolicPlant

    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ParameterError(f"scenario file {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML ({exc})") from None
    unknown = set(doc) - _SECTIONS
    if unknown:
        raise ParameterError(f"{path}: unknown section(s) {sorted(unknown)}",
                             hint="valid: " + ", ".join(sorted(_SECTIONS)))
    md = _need(doc, "model", path.name)
    pl = _need(doc, "plant", path.name)
    de = _need(doc, "design", path.name)
    ob = _need(doc, "observer", path.name)
    sim = doc.get("simulation", {})
    n, m = int(_need(md, "n", "[model]")), int(md.get("m", 0))
    sym_model = SymbolicIOModel(n, m, f0=md.get("f0", "0"), f=_need(md, "f", "[model]"),
                                g0=float(md.get("g0", 0.0)), g=md.get("g"),
                                params=md.get("params"), description=md.get("description", ""))
    theta_names = sym_model.theta_names
    sym_plant = SymbolicPlant(_need(pl, "states", "[plant]"), _need(pl, "rhs", "[plant]"),
                              _need(pl, "output", "[plant]"), pl.get("params", {}),
                              input=pl.get("input", "u"))
    theta_expr = _need(pl, "theta", "[plant]")
    from adaptctl.symbolic import check_io_form

    chk = check_io_form(sym_plant, sym_model, theta_expr, simplify=False)
    tol = 1e-8 * (1.0 + max((abs(v) for v in sym_plant.params.values()), default=0.0)) ** n
    if not chk["max_residual"] < tol:
        raise DesignError(f"{path}: the plant does not satisfy the model's input-output form: "
                          f"residual up to {chk['max_residual']:.3g} at random points",
                          hint="check [model] f0, f, g against [plant] rhs and theta")
    omega_tab = _need(de, "Omega", "[design]")
    missing = [k for k in theta_names if k not in omega_tab]
    if missing:
        raise ParameterError(f"[design] Omega has no interval for {missing}")
    lo = tuple(float(omega_tab[k][0]) for k in theta_names)
    hi = tuple(float(omega_tab[k][1]) for k in theta_names)
    compiled_plant = sym_plant.plant(n, m)
    plant_params = dict(sym_plant.params)
    numeric = {"eps": float(_need(ob, "eps", "[observer]")), "gamma": de.get("gamma", 10.0),
               "delta": de.get("delta", 0.1), "T": float(sim.get("T", 20.0)),
               "dt_save": float(sim.get("dt_save", 0.01)), "h": float(sim.get("h", 0.0)),
               "d": float(doc.get("disturbance", {}).get("bound", 0.0)),
               "d_freq": float(doc.get("disturbance", {}).get("frequency", 1.0))}
    clash = set(plant_params) & (set(numeric) | {"method", "saturation"})
    if clash:
        raise ParameterError(f"plant parameter name(s) {sorted(clash)} clash with scenario "
                             "settings; rename them")
    params = [Param(k, float(v), f"from {path.name}", "U")
              for k, v in numeric.items() if not isinstance(v, list)]
    params.append(Param("method", sim.get("method", "dopri5"), "integrator", "U",
                        choices=("rk4", "dopri5")))
    params += [Param(k, v, f"plant parameter (true value) from {path.name}", "U")
               for k, v in plant_params.items()]
    gamma_vec = de.get("gamma") if isinstance(de.get("gamma"), list) else None
    sat = de.get("saturation", "computed")

    def K_of():
        if "K" in de:
            return np.asarray(de["K"], dtype=float)
        return gain_for_polynomial(_need(de, "K_poly", "[design]"))

    def true_theta(v):
        import sympy as sp

        from adaptctl.symbolic.printer import to_expr

        sy = {k: sp.Symbol(k, real=True) for k in plant_params}
        vals = {sy[k]: v[k] for k in plant_params}
        return np.array([float(to_expr(theta_expr[k], sy, f"theta[{k}]").xreplace(vals))
                         for k in theta_names])

    def report(v, explain_printed=False, excitation=True):
        from adaptctl.analysis import khalil_design, reference_bounds

        ref = _reference(doc.get("reference", {}))
        yb = de.get("yr_bounds") or list(reference_bounds(ref, n, max(v["T"], 20.0)))
        omega = Box(lo, hi, theta_names)
        printed = {k: de["saturation"][k] for k in de["saturation"]} if isinstance(sat, dict) else {}
        return khalil_design(
            sym_model.io_model, K=K_of(), Q=de.get("Q"), omega=omega, delta=v["delta"],
            gamma=gamma_vec or v["gamma"], yr_bounds=yb, E0=de.get("E0"), c1=de.get("c1"),
            c4=de.get("c4"), z0_bounds=de.get("Z0"), observer_alpha=tuple(ob["alpha"]),
            eps=v.get("eps"), printed=printed, reference=ref if excitation else None,
            theta_true=true_theta(v),
            explain_printed=explain_printed, title=f"{doc.get('name', path.stem)}: design")

    @lru_cache(maxsize=64)
    def levels(key):
        # a study over eps or d reuses one design: the levels do not depend on them
        rep = report(dict(key), excitation=False)
        return rep["S"], tuple(rep[f"S_{i + 1}"] for i in range(len(theta_names)))

    def build(v, feedback):
        from dataclasses import replace

        model = sym_model.io_model
        omega = Box(lo, hi, theta_names)
        th = true_theta(v)
        omega.check_contains(list(th), "the true theta (from [plant] theta) must lie in Omega")
        K = K_of()
        A, b, _ = chain_matrices(n)
        Q = np.eye(n) if de.get("Q") is None else np.asarray(de["Q"], dtype=float)
        P = lyapunov_P(A - np.outer(b, K), Q)
        if isinstance(sat, dict):
            S = float(sat["S"])
            S_phi = tuple(float(sat[f"S_{i + 1}"]) for i in range(len(theta_names)))
        else:
            S, S_phi = levels(tuple(sorted((k, x) for k, x in v.items()
                                           if k not in ("eps", "d", "d_freq", "method", "h",
                                                        "dt_save"))))
        ctrl = CertaintyEquivalenceController(model, K=tuple(K), P=P, S=S, S_phi=S_phi,
                                              z0=tuple(de.get("z0", ())))
        th0 = sim.get("theta_hat0", [0.5 * (a + c) for a, c in zip(lo, hi)])
        law = ProjectionLaw(omega, v["delta"], gamma_vec or v["gamma"], tuple(th0))
        obs = HighGainObserver(tuple(observer_gains(ob["alpha"])), v["eps"])
        plant = replace(compiled_plant, params={k: v[k] for k in plant_params},
                        x0=tuple(pl.get("x0", [0.0] * len(sym_plant.state_names))))
        dvec = doc.get("disturbance", {}).get("direction", [0.0] * (len(sym_plant.state_names) - 1) + [1.0])
        dist = Disturbance.sine(v["d"], v["d_freq"], tuple(dvec))
        loop = ClosedLoop(plant, _reference(doc.get("reference", {})), obs, ctrl, law,
                          feedback=feedback, disturbance=dist)
        h = v["h"] if v["h"] > 0 else None
        return Setup(loop=loop, t_final=v["T"], dt_save=v["dt_save"], method=v["method"], h=h,
                     theta_true=dict(zip(theta_names, th.tolist())),
                     design={"K": K.tolist(), "P": P.tolist(), "feedback": feedback,
                             "saturation": {"S": S, **{f"S{i + 1}": x for i, x in enumerate(S_phi)}}})

    return Scenario(name=str(doc.get("name", path.stem)),
                    summary=str(doc.get("summary", f"user scenario from {path}")),
                    citation=str(doc.get("citation", str(path))), params=tuple(params),
                    builder=build, figure=generic_figure, report=report)


def generic_figure(res, setup, values):
    """Tracking, control, estimates (relative to the truth) and the observer's estimate."""
    import matplotlib.pyplot as plt

    t = res.t
    fig, ax = plt.subplots(2, 2, figsize=(11, 6.5), constrained_layout=True)
    ax[0, 0].plot(t, res.signal("y"), label="y")
    ax[0, 0].plot(t, res.signal("yr"), "--", label="y_r")
    ax[0, 0].set(title="output and reference")
    ax[0, 0].legend()
    ax[0, 1].plot(t, res.signal("u"), label="u")
    if "z.1" in res.state_names:
        ax[0, 1].plot(t, res.signal("v"), lw=0.6, label="v = u^(m)")
    ax[0, 1].set(title="control")
    ax[0, 1].legend()
    ax[1, 0].plot(t, res.tracking_error())
    ax[1, 0].set(title="tracking error e = y - y_r", xlabel="Time")
    for k, est in res.estimates.items():
        tv = setup.theta_true[k]
        ax[1, 1].plot(t, est / tv if tv != 0 else est, label=f"{k}_hat" + (f" / {tv:.4g}" if tv != 0 else ""))
    ax[1, 1].axhline(1.0, color="k", lw=0.6, ls=":")
    ax[1, 1].set(title="estimates (relative to the truth)", xlabel="Time")
    ax[1, 1].legend()
    fig.suptitle(f"{setup.design.get('feedback', '')} feedback, eps = {values.get('eps', 0):g}")
    return fig
