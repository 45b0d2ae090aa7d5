"""Roles: what a slot of an assembly needs a component to declare, checked by declaration.

An assembly (:class:`~adaptctl.loops.KhalilLoop`, :class:`~adaptctl.loops.ApproximationLoop`,
:class:`~adaptctl.loops.SlidingLoop`) has slots (plant, reference, observer, controller,
law, ...). A slot takes any :class:`~adaptctl.sim.contract.Component` that fills its
:class:`Role`: of the role's kind, writing the role's signals with the widths the loop
needs, reading what the role allows. The check reads the component's declaration, never
its class, so an observer written outside the package (an extended high-gain observer, a
clipped one) runs in a scenario, from the command line and in a sweep like the package's
own (``docs/architecture.md``, "Roles").

The assembly also declares the result's named views through the roles (:func:`views`): the
labels of the estimates (the law's ``theta_hat`` entries), of the observer's estimate
(``e_hat``), of the output and the reference. :class:`~adaptctl.sim.SimulationResult`,
``trajectory.csv``, the figures and the sweeps read the views, not a naming convention.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace

from adaptctl.errors import ParameterError
from adaptctl.sim.contract import Component, Declaration


@dataclass(frozen=True)
class Role:
    """What one slot needs.

    Attributes
    ----------
    slot : str
        The assembly's name for it (``"observer"``).
    kind : str
        The component kind (``Component.kind``).
    writes : mapping signal -> width
        Signals the component must declare: ``None`` a scalar, an int ``k`` a vector of
        ``k`` entries, ``-k`` a vector of at least ``k``.
    reads_one_of : tuple of str
        The component must read at least one of these (empty: no condition).
    what : str
        A phrase for messages ("the observer of e = y - y_r").
    """

    slot: str
    kind: str
    writes: Mapping
    reads_one_of: tuple[str, ...] = ()
    what: str = ""


def _width(d: Declaration, name: str):
    for s in d.signals:
        if s.name == name:
            return s, s.shape
    return None, None


def check(component, role: Role, context: Mapping, assembly: str) -> Declaration:
    """``component``'s declaration if it fills ``role``; else a message saying what is
    missing and what the role needs.

    Raises
    ------
    ParameterError
        Not a component, another kind, a missing signal or one of another width, or none
        of the reads the role needs.
    """
    who = f"{assembly}: the {role.slot}"
    if not isinstance(component, Component):
        raise ParameterError(f"{who} must be a component (adaptctl.sim.contract.Component), "
                             f"got {type(component).__name__}",
                             hint=f"a {role.kind} that {describe(role)}")
    if component.kind != role.kind:
        raise ParameterError(f"{who} must be a component of kind {role.kind!r}; "
                             f"{type(component).__name__} is a {component.kind!r}",
                             hint=f"set kind = {role.kind!r} on the class")
    d = component.declare(dict(context))
    for name, want in role.writes.items():
        sig, shape = _width(d, name)
        if sig is None:
            raise ParameterError(f"{who} ({type(component).__name__}) writes no signal "
                                 f"{name!r}", hint=f"the {role.slot} {describe(role)}")
        ok = (shape is None if want is None else shape is not None and (
            shape == want if want >= 0 else shape >= -want))
        if not ok:
            got = "a scalar" if shape is None else f"{shape} entries"
            need = ("a scalar" if want is None else f"{want} entries" if want >= 0
                    else f"at least {-want} entries")
            raise ParameterError(f"{who} ({type(component).__name__}) writes {name!r} with "
                                 f"{got}; this loop needs {need}",
                                 hint=f"the {role.slot} {describe(role)}")
    if role.reads_one_of:
        reads = {a for c in d.calls for a in c.args}
        if not reads & set(role.reads_one_of):
            raise ParameterError(
                f"{who} ({type(component).__name__}) reads none of "
                f"{', '.join(role.reads_one_of)}",
                hint=f"the {role.slot} {describe(role)}")
    return d


def describe(role: Role) -> str:
    """The role in words: what it writes and reads."""
    parts = []
    for name, want in role.writes.items():
        parts.append(f"{name} ({'scalar' if want is None else f'{want} entries' if want >= 0 else f'at least {-want} entries'})")
    text = "writes " + ", ".join(parts)
    if role.reads_one_of:
        text += " from " + " or ".join(role.reads_one_of)
    return text + (f": {role.what}" if role.what else "")


def measuring(component, signal: str):
    """``component`` reading ``signal`` as its measurement: a copy with its ``measurement``
    field set (the package's observers have one), or the component itself if it has no
    such field (it must then read ``signal`` already; :func:`check` tells)."""
    names = {f.name for f in fields(component)} if hasattr(component, "__dataclass_fields__") \
        else set()
    if "measurement" in names:
        return replace(component, measurement=signal)
    return component


def labels(d: Declaration, signal: str, state_names: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The recorded labels of ``signal`` in ``d`` (a view of the states: their names)."""
    from adaptctl.sim.contract import labels_for, parse_source

    for s in d.signals:
        if s.name != signal:
            continue
        if s.source is not None and not s.labels:
            base, i, j, _ = parse_source(s.source)
            if base == "x":
                own = tuple(d.states)
                lab = own[i:j] if i is not None else own
                if s.shape is None:
                    return lab[:1]
                return tuple(lab)
        return labels_for(s)
    return ()


def views(*, estimates: Mapping[str, str] | None = None, observer: tuple[str, ...] = (),
          output: str = "y", reference: str = "yr") -> dict:
    """The result's named views an assembly declares (:attr:`SimulationResult.views`):
    ``estimates`` (parameter name -> label), ``observer`` (the labels of the observer's
    estimate of the tracking error, in order), ``output`` and ``reference`` labels."""
    return {"estimates": dict(estimates or {}), "observer": tuple(observer),
            "output": output, "reference": reference}
