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

The file is read by :mod:`adaptctl.scenarios.file_schema` (only a small regular file; the
type of every key checked) and every expression is parsed, never evaluated, by
:mod:`adaptctl.symbolic.safe_parse`; every error names the file, the section and the key.

Numbers in ``[design]``, ``[observer]``, ``[simulation]`` and the plant's ``params`` can be
overridden with ``--set`` (``eps``, ``gamma``, ``delta``, ``T``, ``dt_save``, ``method``,
``h``, ``d`` and each plant parameter by its name).
"""

from __future__ import annotations

from contextlib import contextmanager
from functools import lru_cache, wraps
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
from adaptctl.components.convex_projection import EllipsoidProjectionLaw
from adaptctl.design import Box, gain_for_polynomial, lyapunov_P, observer_gains, tracking_matrix
from adaptctl.errors import AdaptctlError, DesignError, ParameterError
from adaptctl.loops import KhalilLoop
from adaptctl.scenarios.base import COMMON_LIMITS, METHOD_CHOICES, Param, Scenario, Setup, solver_options
from adaptctl.scenarios.file_schema import check_document, read_document

def _need(tab: dict, key: str, where: str):
    if key not in tab:
        raise ParameterError(f"{where}: missing key {key!r}")
    return tab[key]


def _num(tab: dict, key: str, where: str, default=None) -> float:
    """A number from the file, or a clear error saying which key is malformed."""
    if key not in tab:
        if default is None:
            raise ParameterError(f"{where}: missing key {key!r}")
        return float(default)
    try:
        v = float(tab[key])
    except (TypeError, ValueError):
        raise ParameterError(f"{where} {key} = {tab[key]!r} is not a number") from None
    if v != v:
        raise ParameterError(f"{where} {key} is NaN")
    return v


def _vector(tab: dict, key: str, where: str, size: int | None = None) -> list[float] | None:
    """A list of numbers, a scalar broadcast to ``size``, or None when absent."""
    if key not in tab:
        return None
    val = tab[key]
    vals = val if isinstance(val, list) else [val]
    try:
        out = [float(x) for x in vals]
    except (TypeError, ValueError):
        raise ParameterError(f"{where} {key} = {val!r} must be a number or a list of numbers") from None
    if size is not None and isinstance(val, list) and len(out) != size:
        raise ParameterError(f"{where} {key} has {len(out)} entries, expected {size}")
    return out


def _reference(r: dict, path: Path):
    kind = r.get("type", "sinusoid")
    if kind == "sinusoid":
        return SinusoidReference(float(r.get("amplitude", 1.0)), float(r.get("frequency", 1.0)),
                                 float(r.get("phase", 0.0)), float(r.get("offset", 0.0)))
    if kind == "multisine":
        return MultiSineReference(tuple(_need(r, "amplitudes", f"{path}: [reference]")),
                                  tuple(_need(r, "frequencies", f"{path}: [reference]")),
                                  tuple(r.get("phases", ())), float(r.get("offset", 0.0)))
    if kind == "model":
        cmd = r.get("command", {"type": "sine"})
        if cmd.get("type", "sine") == "sine":
            c = SineCommand(float(cmd.get("amplitude", 1.0)), float(cmd.get("frequency", 1.0)))
        elif cmd.get("type") == "steps":  # "t1:l1,t2:l2,..." (slide 3), parsed, never run
            from adaptctl.components.reference import StepsCommand

            try:
                c = StepsCommand.from_text(_need(cmd, "steps", f"{path}: [reference] command"))
            except ParameterError as exc:
                raise ParameterError(f"{path}: [reference] command: {exc.message}",
                                     hint=exc.hint) from None
        else:
            c = MultiSineCommand(tuple(_need(cmd, "amplitudes", f"{path}: [reference] command")),
                                 tuple(_need(cmd, "frequencies", f"{path}: [reference] command")))
        return LinearReferenceModel(tuple(_need(r, "den", f"{path}: [reference]")),
                                    float(_need(r, "gain", f"{path}: [reference]")), c)
    raise ParameterError(f"{path}: [reference] type = {kind!r} is not one of sinusoid, "
                         "multisine, model")


def _ellipsoid(tab: dict, names: tuple, path: Path):
    """``[design] Omega = {type = "ellipsoid", center = {..}, E = [[..]] or semi_axes = {..}}``
    as an :class:`~adaptctl.design.sets.Ellipsoid` (``E``'s rows and columns in the order
    of the unknowns, the keys of ``[model] f``)."""
    from adaptctl.design import Ellipsoid

    where = f"{path}: [design] Omega"
    p = len(names)

    def keys_of(key):
        t = tab.get(key)
        if t is None:
            return None
        missing = [k for k in names if k not in t]
        extra = [k for k in t if k not in names]
        if missing or extra:
            raise ParameterError(
                f"{where}.{key}: " + "; ".join(
                    ([f"no entry for {missing}"] if missing else [])
                    + ([f"{extra} are not unknowns"] if extra else [])),
                hint="one entry per unknown: " + ", ".join(names))
        return [float(t[k]) for k in names]

    center = keys_of("center")
    if center is None:
        raise ParameterError(f"{where}: an ellipsoid needs its center, e.g. center = "
                             "{" + ", ".join(f"{k} = ..." for k in names) + "}")
    axes = keys_of("semi_axes")
    if ("E" in tab) == (axes is not None):
        raise ParameterError(f"{where}: give exactly one of E (the matrix of "
                             "(theta - c)'E(theta - c) <= 1) and semi_axes",
                             hint="semi_axes = {a = r_a, ...} is E = diag(1/r^2)")
    if axes is not None:
        bad = [k for k, r in zip(names, axes) if not r > 0]
        if bad:
            raise ParameterError(f"{where}.semi_axes: {bad} must be > 0")
        with np.errstate(over="ignore", divide="ignore"):
            E = np.diag(1.0 / np.square(axes))
        bad = [k for k, r, e in zip(names, axes, np.diag(E)) if not (np.isfinite(e) and e > 0)]
        if bad:  # 1e-200 squares to 0 (E infinite), 1e200 to inf (E zero)
            raise ParameterError(f"{where}.semi_axes: {bad} give 1/r^2 outside the numbers "
                                 "a double holds",
                                 hint="semi-axes between 1e-150 and 1e150")
    else:
        rows = tab["E"]
        if len(rows) != p or any(len(r) != p for r in rows):
            raise ParameterError(f"{where}.E must be a {p} x {p} matrix (rows and columns "
                                 f"in the order {', '.join(names)}), got "
                                 f"{[len(r) for r in rows]} entries per row")
        E = np.asarray(rows, dtype=float)
        asym = float(np.max(np.abs(E - E.T)))
        if asym > 1e-12 * max(1.0, float(np.max(np.abs(E)))):
            raise ParameterError(f"{where}.E must be symmetric: max |E - E'| = {asym:.3g}")
        lam = float(np.linalg.eigvalsh(E).min())
        if not lam > 0:
            raise ParameterError(f"{where}.E must be positive definite (an ellipsoid): its "
                                 f"smallest eigenvalue is {lam:.4g}",
                                 hint="e.g. E = diag(1/r_i^2) for semi-axes r_i")
    try:
        return Ellipsoid(tuple(center), tuple(map(tuple, E)), tuple(names))
    except DesignError as exc:  # what the set itself refuses, named by file and key
        raise ParameterError(f"{where}: {exc.message}", hint=exc.hint) from None


def load_scenario(path: str | Path) -> Scenario:
    """Build a :class:`Scenario` from a TOML file (see the module docstring for the format).

    Raises
    ------
    ParameterError, DesignError
        For a missing or malformed entry, naming the section and key.
    """
    path = Path(path)
    return _friendly(path, _load)(path)


def _friendly(path: Path, fn):
    """``fn`` with malformed-entry errors that no specific check caught turned into a
    ParameterError naming the file (never a bare traceback)."""
    @wraps(fn)
    def call(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except AdaptctlError:
            raise
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise ParameterError(f"{path}: malformed entry ({type(exc).__name__}: {exc})",
                                 hint="compare with examples/pendulum.toml and "
                                      "docs/general-design.md") from None
    return call


@contextmanager
def _in(path: Path, section: str):
    """Prefix the file and the section to an error raised while building that section."""
    try:
        yield
    except (ParameterError, DesignError) as exc:
        if str(path) in exc.message:
            raise
        raise type(exc)(f"{path}: {section} {exc.message}", hint=exc.hint) from None


def _check_lengths(path: Path, doc: dict, n: int, p: int, nx: int) -> None:
    """List lengths that follow from the model (n, p unknowns) and the plant (nx states)."""
    want = [("design", "K", n), ("design", "K_poly", n), ("design", "E0", n),
            ("design", "yr_bounds", n + 1), ("observer", "alpha", n), ("plant", "x0", nx),
            ("simulation", "theta_hat0", p), ("disturbance", "direction", nx)]
    for sec, key, size in want:
        val = doc.get(sec, {}).get(key)
        if isinstance(val, list) and len(val) != size:
            raise ParameterError(f"{path}: [{sec}] {key} has {len(val)} entries, expected {size}")
    alpha = doc["observer"].get("alpha")
    if alpha is not None and not isinstance(alpha, list) and n != 1:
        raise ParameterError(f"{path}: [observer] alpha must be a list of {n} numbers")
    q = doc["design"].get("Q")
    if q is not None and (len(q) != n or any(len(row) != n for row in q)):
        raise ParameterError(f"{path}: [design] Q must be an {n} x {n} matrix (a list of {n} "
                             f"lists of {n} numbers)")


def _load(path: Path) -> Scenario:
    from adaptctl.symbolic import SymbolicIOModel, SymbolicPlant

    doc = read_document(path)
    check_document(doc, path)
    if "approximation" in doc:
        from adaptctl.scenarios.from_file_approximation import approximation_scenario

        return approximation_scenario(doc, path)
    if "affine" in doc:
        from adaptctl.scenarios.from_file_affine import affine_scenario

        return affine_scenario(doc, path, _reference(doc.get("reference", {}), path))
    at = {sec: f"{path}: [{sec}]" for sec in ("model", "plant", "design", "observer",
                                                "simulation", "disturbance")}
    md, pl, de, ob = doc["model"], doc["plant"], doc["design"], doc["observer"]
    sim = doc.get("simulation", {})
    n, m = _need(md, "n", at["model"]), md.get("m", 0)
    if not m < n:
        raise ParameterError(f"{at['model']} needs 0 <= m < n, got n = {n}, m = {m}")
    f_tab = _need(md, "f", at["model"])
    with _in(path, "[model]"):
        sym_model = SymbolicIOModel(n, m, f0=md.get("f0", "0"), f=f_tab,
                                    g0=md.get("g0", 0.0), g=md.get("g"),
                                    params=md.get("params"), description=md.get("description", ""))
    theta_names = sym_model.theta_names
    p = len(theta_names)
    states, rhs, output = (_need(pl, k, at["plant"]) for k in ("states", "rhs", "output"))
    theta_expr = _need(pl, "theta", at["plant"])
    with _in(path, "[plant]"):
        sym_plant = SymbolicPlant(states, rhs, output, pl.get("params", {}),
                                  input=pl.get("input", "u"))
    _check_lengths(path, doc, n, p, len(sym_plant.state_names))
    from adaptctl.symbolic import check_io_form

    with _in(path, "[plant]"):
        chk = check_io_form(sym_plant, sym_model, theta_expr, simplify=False)
    tol = 1e-8 * (1.0 + max((abs(v) for v in sym_plant.params.values()), default=0.0)) ** n
    if not chk["max_residual"] < tol:
        raise DesignError(f"{path}: the plant does not satisfy the model's input-output form: "
                          f"residual up to {chk['max_residual']:.3g} at random points",
                          hint="check [model] f0, f, g against [plant] rhs and theta")
    omega_tab = _need(de, "Omega", at["design"])
    ellipsoid = _ellipsoid(omega_tab, theta_names, path) if "type" in omega_tab else None
    if ellipsoid is None:
        missing = [k for k in theta_names if k not in omega_tab]
        if missing:
            raise ParameterError(f"{at['design']} Omega has no interval for {missing}")
        lo = tuple(float(omega_tab[k][0]) for k in theta_names)
        hi = tuple(float(omega_tab[k][1]) for k in theta_names)
    else:
        box = ellipsoid.bounding_box()
        lo, hi = box.lo, box.hi
        if isinstance(de.get("delta"), list):
            raise ParameterError(f"{at['design']} delta: an ellipsoidal Omega takes one "
                                 "number (Omega_delta = {P <= delta}), not a list")

    def omega_set():
        return Box(lo, hi, theta_names) if ellipsoid is None else ellipsoid

    with _in(path, "[plant]"):
        compiled_plant = sym_plant.plant(n, m)
    plant_params = dict(sym_plant.params)
    alpha = _vector(ob, "alpha", at["observer"], n)
    if alpha is None:
        raise ParameterError(f"{at['observer']}: missing key 'alpha' (the observer "
                             f"polynomial's {n} coefficients)")
    gamma_vec = _vector(de, "gamma", at["design"], p) if isinstance(de.get("gamma"), list) else None
    delta_vec = _vector(de, "delta", at["design"], p) if isinstance(de.get("delta"), list) else None
    dist = doc.get("disturbance", {})
    # name -> (table, section, key in the file, default (None: required), what it is)
    settings = {"eps": (ob, "[observer]", "eps", None, "high-gain observer epsilon"),
                "T": (sim, "[simulation]", "T", 20.0, "horizon [s]"),
                "dt_save": (sim, "[simulation]", "dt_save", 0.01, "save interval [s]"),
                "h": (sim, "[simulation]", "h", 0.0, "RK4 step (0: from the fastest observer pole)"),
                "Ts": (sim, "[simulation]", "Ts", 0.0,
                       "sampling period of the controller and observer [s] (0: continuous)"),
                "discrete_law": (sim, "[simulation]", "discrete_law", 0,
                                 "1: the fully discrete controller (needs Ts > 0), as the "
                                 "generated C code runs it"),
                "d": (dist, "[disturbance]", "bound", 0.0, "disturbance bound"),
                "d_freq": (dist, "[disturbance]", "frequency", 1.0, "disturbance frequency [rad/s]")}
    if gamma_vec is None:
        settings["gamma"] = (de, "[design]", "gamma", 10.0, "adaptation gain")
    if delta_vec is None:
        settings["delta"] = (de, "[design]", "delta", 0.1, "projection margin")
    settings["rtol"] = (sim, "[simulation]", "rtol", 1e-6, "relative tolerance")
    settings["atol"] = (sim, "[simulation]", "atol", 1e-9, "absolute tolerance")
    settings["locate_switches"] = (sim, "[simulation]", "locate_switches", 1,
                                   "1: adaptive steps stop on the declared switching functions "
                                   "(saturation levels, projection edges); 0: they step across "
                                   "them (docs/integration.md)")
    settings["method"] = (sim, "[simulation]", "method", "rodas4", "integrator")
    numeric = {k: _num(tab, key, f"{path}: {sec}", dflt)
               for k, (tab, sec, key, dflt, _) in settings.items() if k != "method"}
    clash = set(plant_params) & (set(settings) | {"saturation"})
    if clash:
        raise ParameterError(f"{at['plant']} parameter name(s) {sorted(clash)} clash with "
                             "scenario settings; rename them")

    def setting(k, value, choices=None):
        # tag U only for what the file gives; a value the file leaves out is the library's
        tab, sec, key, _, what = settings[k]
        lim = COMMON_LIMITS.get(k, {})
        if key in tab:
            return Param(k, value, f"{what} ({sec} {key} in {path.name})", "U", choices, **lim)
        return Param(k, value, f"{what} ({path.name} has no {sec} {key})", "D", choices, **lim)

    params = [setting(k, v) for k, v in numeric.items()]
    params.append(setting("method", sim.get("method", "rodas4"), METHOD_CHOICES))
    from adaptctl.scenarios.base import OBSERVER_PARAM

    params.append(Param("observer", ob.get("type", "standard"),
                        f"the high-gain observer ([observer] type in {path.name}; "
                        "docs/observers.md)", "U" if "type" in ob else "D",
                        choices=OBSERVER_PARAM.choices))
    params += [Param(k, v, f"plant parameter (true value), [plant] params in {path.name}", "U")
               for k, v in plant_params.items()]
    sat = de.get("saturation", "computed")
    if isinstance(sat, dict):
        need = ["S"] + [f"S_{i + 1}" for i in range(p)]
        missing = [k for k in need if k not in sat]
        if missing:
            raise ParameterError(f"{at['design']} saturation levels miss {missing}",
                                 hint='give all of ' + ", ".join(need) + ' or saturation = "computed"')
    elif sat != "computed":
        raise ParameterError(f"{at['design']} saturation = {sat!r}: use \"computed\" or a table "
                             "{S = .., S_1 = .., ...}")
    if "K" not in de and "K_poly" not in de:
        raise ParameterError(f"{at['design']}: missing key 'K' (or 'K_poly')",
                             hint=f"give the {n} gains K of A_m = A - bK, or the coefficients "
                             "K_poly of its characteristic polynomial")

    def K_of():
        if "K" in de:
            return np.asarray(de["K"], dtype=float)
        return gain_for_polynomial(de["K_poly"])

    def true_theta(v):
        import sympy as sp

        from adaptctl.symbolic.printer import to_expr

        sy = {k: sp.Symbol(k, real=True) for k in plant_params}
        vals = {sy[k]: v[k] for k in plant_params}
        out = []
        for k in theta_names:
            with _in(path, "[plant]"):
                val = to_expr(theta_expr[k], sy, f"theta[{k}]").xreplace(vals)
            try:
                out.append(float(val))
            except TypeError:  # complex, or not a number
                out.append(float("nan"))
            if not np.isfinite(out[-1]):
                raise ParameterError(f"{path}: [plant] theta[{k}] = {theta_expr[k]!r} is "
                                     f"{val} at the plant's parameter values, not a finite "
                                     "real number")
        return np.array(out)

    # the true theta at the file's parameter values: refuse a complex or infinite one now,
    # not at the first run
    true_theta(dict(plant_params))

    def report(v, explain_printed=False, excitation=True):
        from adaptctl.analysis import khalil_design, reference_bounds

        ref = _reference(doc.get("reference", {}), path)
        yb = de.get("yr_bounds") or list(reference_bounds(ref, n))  # for all t >= 0
        omega = omega_set()
        printed = {k: de["saturation"][k] for k in de["saturation"]} if isinstance(sat, dict) else {}
        with _in(path, "[design]"):  # a design that fails says which file
            return khalil_design(
                sym_model.io_model, K=K_of(), Q=de.get("Q"), omega=omega,
                delta=delta_vec or v["delta"], gamma=gamma_vec or v["gamma"], yr_bounds=yb,
                E0=de.get("E0"), c1=de.get("c1"), c4=de.get("c4"), z0_bounds=de.get("Z0"),
                observer_alpha=tuple(alpha),
                eps=v.get("eps"), printed=printed, reference=ref if excitation else None,
                theta_true=true_theta(v),
                explain_printed=explain_printed, title=f"{doc.get('name', path.stem)}: design")

    # what the saturation levels depend on besides the parameter values: the file's model,
    # plant, sets, observer and reference (not its [simulation], [disturbance] or texts)
    design_doc = {k: doc[k] for k in ("model", "plant", "design", "observer", "reference")
                  if k in doc}
    level_names = ["S"] + [f"S_{i + 1}" for i in range(len(theta_names))]

    @lru_cache(maxsize=64)
    def levels(key):
        # a study over eps or d reuses one design: the levels do not depend on them; a
        # second run loads them from the design cache on disk
        from adaptctl.analysis.design_cache import cached_design

        def compute():
            rep = report(dict(key), excitation=False)
            return {**{name: rep[name] for name in level_names}, "c4": rep["c4"]}

        got = cached_design("scenario-file/levels", {"file": design_doc, "values": dict(key)},
                            compute)
        if "c4" not in got:  # a design stored before c4 was kept beside the levels
            got = compute()
        return got["S"], tuple(got[name] for name in level_names[1:]), float(got["c4"])

    def build(v, feedback):
        from dataclasses import replace

        model = sym_model.io_model
        omega = omega_set()
        th = true_theta(v)
        omega.check_contains(list(th), "the true theta (from [plant] theta) must lie in Omega")
        K = K_of()
        Q = np.eye(n) if de.get("Q") is None else np.asarray(de["Q"], dtype=float)
        P = lyapunov_P(tracking_matrix(K), Q)
        key = tuple(sorted((k, x) for k, x in v.items()
                           if k not in ("eps", "d", "d_freq", "method", "h", "dt_save", "T",
                                        "locate_switches")))
        if isinstance(sat, dict):
            S = float(sat["S"])
            S_phi = tuple(float(sat[f"S_{i + 1}"]) for i in range(len(theta_names)))
            c4 = de.get("c4")
            if model.state_dependent_gain:
                levels(key)  # the design checks the gain's sign over the sets (slide 7)
        else:
            S, S_phi, c4 = levels(key)
        ctrl = CertaintyEquivalenceController(model, K=tuple(K), P=P, S=S, S_phi=S_phi,
                                              z0=tuple(de.get("z0", ())))
        th0 = sim.get("theta_hat0", [0.5 * (a + c) for a, c in zip(lo, hi)])
        if ellipsoid is None:
            law = ProjectionLaw(omega, delta_vec or v["delta"], gamma_vec or v["gamma"],
                                tuple(th0))
        else:  # the smooth projection of Pomet and Praly (slides 12-13)
            with _in(path, "[simulation] theta_hat0"):
                law = EllipsoidProjectionLaw(ellipsoid.center, ellipsoid.E, v["delta"],
                                             tuple(gamma_vec or [v["gamma"]] * len(theta_names)),
                                             tuple(th0), theta_names)
        obs = HighGainObserver(tuple(observer_gains(alpha)), v["eps"])
        plant = replace(compiled_plant, params={k: v[k] for k in plant_params},
                        x0=tuple(pl.get("x0", [0.0] * len(sym_plant.state_names))))
        dvec = doc.get("disturbance", {}).get("direction", [0.0] * (len(sym_plant.state_names) - 1) + [1.0])
        dist = Disturbance.sine(v["d"], v["d_freq"], tuple(dvec))
        loop = KhalilLoop(plant, _reference(doc.get("reference", {}), path), obs, ctrl, law,
                          feedback=feedback, disturbance=dist)
        h = v["h"] if v["h"] > 0 else None
        return Setup(loop=loop, t_final=v["T"], dt_save=v["dt_save"],
                     options=solver_options(v, h), theta_true=dict(zip(theta_names, th.tolist())),
                     design={"K": K.tolist(), "P": P.tolist(), "feedback": feedback,
                             # the file's E0 (a box, or c1), checked against e(0)
                             "E0": ({"box": list(de["E0"])} if de.get("E0") is not None
                                    else {"c1": float(de["c1"]), "P": P.tolist()}
                                    if de.get("c1") is not None else None),
                             "saturation": {"S": S, **{f"S{i + 1}": x for i, x in enumerate(S_phi)}},
                             # E1 = {e'Pe <= c4} (the file's, or the design's choice)
                             **({"c4": float(c4)} if c4 is not None else {})})

    return Scenario(name=str(doc.get("name", path.stem)),
                    summary=str(doc.get("summary", f"user scenario from {path}")),
                    citation=str(doc.get("citation", str(path))), params=tuple(params),
                    builder=_friendly(path, build), figure=generic_figure,
                    report=_friendly(path, report))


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
    ax[1, 0].plot(t, res.tracking_error)
    ax[1, 0].set(title="tracking error e = y - y_r", xlabel="Time")
    for k, est in res.estimates.items():
        tv = setup.theta_true[k]
        ax[1, 1].plot(t, est / tv if tv != 0 else est, label=f"{k}_hat" + (f" / {tv:.4g}" if tv != 0 else ""))
    ax[1, 1].axhline(1.0, color="k", lw=0.6, ls=":")
    ax[1, 1].set(title="estimates (relative to the truth)", xlabel="Time")
    ax[1, 1].legend()
    fig.suptitle(f"{setup.design.get('feedback', '')} feedback, eps = {values.get('eps', 0):g}")
    return fig
