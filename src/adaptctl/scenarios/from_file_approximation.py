"""Scenario files with an ``[approximation]`` section: Farrell-Polycarpou or
Seshagiri-Khalil (Khalil, Lecture 4, slides 48-61) on your own plant in normal form.

    [approximation]              # x_n' = F(x) + G(x) u, y = x_1
    design = "seshagiri-khalil"  # or "farrell-polycarpou"
    states = ["x1", "x2"]        # (or n = 2)
    F = "-x1 + mu*(1 - x1**2)*x2"
    G = "1 + 0.2*cos(x1)"
    params = { mu = 1.0 }        # the truth
    nominal = { mu = 0.7 }       # the designer's model (and/or F0 = "...", G0 = "...")
    approximator = "rbf"         # every key below is optional: the built-ins' defaults
    N = 40
    E0 = [0.2, 0.2]
    g_range = [0.5, 2.0]
    b = 0.5                      # Seshagiri-Khalil only

    [reference]                  # y_r = amplitude sin(frequency t)
    [simulation]                 # T, dt_save, method, rtol, atol, h, locate_switches

The scenario is built by the same code as the built-in ``farrell-polycarpou`` and
``seshagiri-khalil`` (:func:`adaptctl.scenarios.approximation.build_farrell_polycarpou`,
:func:`~adaptctl.scenarios.approximation.build_seshagiri_khalil`); the plant's kernels are
printed from the expressions (:mod:`adaptctl.symbolic.normal_form`), which are parsed by
:mod:`adaptctl.symbolic.safe_parse`, never evaluated.
"""

from __future__ import annotations

from pathlib import Path

from adaptctl.errors import AdaptctlError, ParameterError
from adaptctl.scenarios.base import Scenario

#: keys of [approximation] that are scenario parameters, by design; the rest describe the
#: plant (design, states, n, F, G, params, nominal, F0, G0, description)
COMMON_KEYS = ("approximator", "N", "pole", "x0", "E0", "c_factor", "g_range", "eps")
DESIGN_KEYS = {"farrell-polycarpou": ("gamma", "gamma_g"),
               "seshagiri-khalil": ("b", "auto_eps", "g_share", "split")}
SIMULATION_KEYS = ("T", "dt_save", "method", "rtol", "atol", "h", "locate_switches")


def approximation_scenario(doc: dict, path: Path) -> Scenario:
    """The :class:`Scenario` of a checked document with an ``[approximation]`` section."""
    from adaptctl.scenarios.approximation import farrell_polycarpou, seshagiri_khalil

    ap, ref, sim = doc["approximation"], doc.get("reference", {}), doc.get("simulation", {})
    where = f"{path}: [approximation]"
    design = ap.get("design")
    if design is None:
        raise ParameterError(f"{where} needs design = \"farrell-polycarpou\" or "
                             "\"seshagiri-khalil\"")
    for key in ("F", "G"):
        if key not in ap:
            raise ParameterError(f"{where} needs {key} (x_n' = F(x) + G(x) u, an expression "
                                 "in the states and params)",
                                 hint="compare with examples/vanderpol_sk.toml")
    if "states" not in ap and "n" not in ap:
        raise ParameterError(f"{where} needs states = [...] or the order n")
    other = next(d for d in DESIGN_KEYS if d != design)
    wrong = [k for k in DESIGN_KEYS[other] if k in ap]
    if wrong:
        raise ParameterError(f"{where} {', '.join(wrong)}: a {other} setting; design = "
                             f"{design!r} takes {', '.join(COMMON_KEYS + DESIGN_KEYS[design])}")
    n = len(ap["states"]) if "states" in ap else int(ap["n"])
    if "states" in ap and "n" in ap and int(ap["n"]) != n:
        raise ParameterError(f"{where} n = {ap['n']} but states has {n} names")
    for key in ("x0", "E0"):
        if key in ap and len(ap[key]) != n:
            raise ParameterError(f"{where} {key} has {len(ap[key])} entries, expected {n} "
                                 "(one a state)")
    bad = sorted(set(ref) - {"type", "amplitude", "frequency"})
    if ref.get("type", "sinusoid") != "sinusoid" or bad:
        raise ParameterError(f"{path}: [reference] {', '.join(bad) or 'type'}: the "
                             "approximation designs take y_r = amplitude sin(frequency t) "
                             "only (their sets use |y_r^(i)| <= amplitude frequency^i)",
                             hint='give type = "sinusoid", amplitude and frequency')
    settings = {}
    for key in COMMON_KEYS + DESIGN_KEYS[design]:
        if key not in ap:
            continue
        if key == "x0":
            settings.update({f"x{i + 1}_0": v for i, v in enumerate(ap["x0"])})
        elif key == "E0":
            settings.update({f"e{i + 1}_max": v for i, v in enumerate(ap["E0"])})
        elif key == "g_range":
            settings["g_lo"], settings["g_hi"] = ap["g_range"]
        else:
            settings[key] = ap[key]
    settings.update({k: ref[k] for k in ("amplitude", "frequency") if k in ref})
    settings.update({k: sim[k] for k in SIMULATION_KEYS if k in sim})
    fn = farrell_polycarpou if design == "farrell-polycarpou" else seshagiri_khalil
    try:
        return fn(ap["F"], ap["G"], states=ap.get("states"), n=None if "states" in ap else n,
                  params=ap.get("params", {}), nominal=ap.get("nominal"), F0=ap.get("F0"),
                  G0=ap.get("G0"), description=ap.get("description", ""),
                  name=str(doc.get("name", path.stem)),
                  summary=doc.get("summary") or f"{design} from {path.name}",
                  citation=doc.get("citation"), **settings)
    except AdaptctlError as exc:
        if str(path) in exc.message:
            raise
        raise type(exc)(f"{where} {exc.message.replace(fn.__name__ + '(): ', '')}",
                        hint=exc.hint) from None
