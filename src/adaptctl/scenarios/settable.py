"""Every name ``--set`` accepts for a scenario, with its default and range (``adaptctl params``).

``--set NAME=VALUE`` (:func:`~adaptctl.scenarios.base.parse_assignments`, then
:meth:`Scenario.resolve <adaptctl.scenarios.base.Scenario.resolve>` and
:meth:`~adaptctl.scenarios.base.Scenario.build`) accepts four kinds of names:

- the scenario's own parameters (:attr:`Scenario.params`), which go through its design;
- ``Ts`` (:data:`~adaptctl.scenarios.base.TS_PARAM`, every scenario) and the short names of
  the measurement noise (:data:`~adaptctl.scenarios.base.LOOP_ALIASES`: ``noise_std`` sets
  ``noise.std``), where the loop has that entry;
- the integrator's settings (``T``, ``dt_save``, ``method``, ``rtol``, ``atol``, ``h``,
  ``locate_switches``), scenario parameters too;
- every entry of the built loop's flat parameter array, ``component.name``
  (``observer.eps``), set after the design, in the range its component declared; the
  sampled-data loop (``Ts > 0``) adds ``sampler.Ts``.

:func:`settable` lists them from that same machinery (the scenario's parameters, the alias
table and the built loops' parameter names and declared ranges), so that nothing ``--set``
accepts is missing from ``adaptctl params`` and nothing listed is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

from adaptctl.errors import AdaptctlError
from adaptctl.scenarios.base import LOOP_ALIASES, TAGS, Scenario, sampled_setup

#: The groups of :func:`settable`, in the order ``adaptctl params`` shows them.
GROUPS = {
    "scenario": "scenario parameters (through the design)",
    "sampling": "sampling and noise",
    "integrator": "integrator",
    "loop": "loop parameters component.name (set the flat parameter array after the design)",
}

#: Scenario parameters that are integrator settings rather than the document's set-up.
INTEGRATOR_NAMES = ("T", "dt_save", "method", "rtol", "atol", "h", "locate_switches")


@dataclass(frozen=True)
class Settable:
    """One name ``--set`` accepts.

    Attributes
    ----------
    name : str
    default : float or str
        The value the scenario uses without ``--set``.
    allowed : str
        The range (``"observer.eps >= 1e-12"``) or the choices, in words.
    group : str
        A key of :data:`GROUPS`.
    doc : str
    tag : str
        The status tag of a scenario parameter (:data:`~adaptctl.scenarios.base.TAGS`), else "".
    needs : dict
        Other ``--set`` values the name needs to exist (``{"Ts": ...}`` for ``sampler.Ts``).
    """

    name: str
    default: float | str
    allowed: str
    group: str
    doc: str = ""
    tag: str = ""
    needs: dict | None = None


def _loop_entry(loop, name: str, value: float, group: str, doc: str, needs=None) -> Settable:
    r = loop.param_range(name)
    allowed = r.text(name) if r is not None else "any finite value"
    pairs = [f"{a} < {b}" for a, b in loop.param_pairs() if name in (a, b)]
    if pairs:
        allowed = "; ".join(([allowed] if r is not None else []) + pairs)
    return Settable(name, float(value), allowed, group, doc, needs=needs)


def _sampled_loop(sc: Scenario, setup):
    """The loop of ``sc`` at ``Ts > 0`` and that ``Ts``, or ``(None, None)`` without one."""
    ts = 1e-3
    try:
        return sampled_setup(setup, ts).loop, ts
    except AdaptctlError:
        return None, None


def settable(sc: Scenario) -> list[Settable]:
    """Every name ``--set`` accepts for ``sc``, grouped (:data:`GROUPS`), with its default
    and allowed values (builds the scenario's loop, and its sampled-data loop where it has
    one; compiles nothing)."""
    out = []
    for p in sc.params:
        group = ("integrator" if p.name in INTEGRATOR_NAMES
                 else "sampling" if p.name in ("Ts", "discrete_law") else "scenario")
        allowed = f"one of {', '.join(p.choices)}" if p.choices else p.limits()
        out.append(Settable(p.name, p.default, allowed, group, p.doc, p.tag))
    setup, _ = sc.build({})
    loop = setup.loop
    pv = setup.params if setup.params is not None else loop.param_vector()
    names = loop.param_names
    for alias, target in LOOP_ALIASES.items():
        if target in names and alias not in sc.param_names:
            out.append(Settable(alias, float(pv[names.index(target)]),
                                _range_text(loop, target, alias), "sampling",
                                f"measurement noise: sets {target}"))
    for i, n in enumerate(names):
        out.append(_loop_entry(loop, n, pv[i], "loop", ""))
    sampled, ts = _sampled_loop(sc, setup)
    if sampled is not None:
        spv = sampled.param_vector()
        for i, n in enumerate(sampled.param_names):
            if n not in names:
                out.append(_loop_entry(sampled, n, spv[i], "loop", f"with Ts > 0 (here Ts = "
                                       f"{ts:g})", needs={"Ts": ts}))
    return out


def _range_text(loop, target: str, alias: str) -> str:
    r = loop.param_range(target)
    return r.text(alias) if r is not None else "any finite value"


def describe(entry: Settable) -> str:
    """One line of ``adaptctl params`` for ``entry`` (without the name column)."""
    tag = f"[{entry.tag}: {TAGS.get(entry.tag, entry.tag)}] " if entry.tag else ""
    doc = f"  ({tag}{entry.doc})" if entry.doc or tag else ""
    default = entry.default if isinstance(entry.default, str) else f"{entry.default:.10g}"
    return f"= {default:<10} {entry.allowed}{doc}"
