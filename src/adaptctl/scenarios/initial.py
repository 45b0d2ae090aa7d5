"""Whether a run starts inside the sets its design assumes (Khalil, Lecture 4, slides 12-14).

The design's guarantees hold for initial tracking errors in ``E0`` (a box ``{|e_i| <= E0_i}``
or a level set ``{e'Pe <= c1}``, the set ``c1`` is computed from) and initial estimates in
``Omega``. A run that starts outside is legitimate (the theory is only sufficient; the
lecture's Example 2 starts outside ``E0``), but its user should know. :func:`initial_findings`
returns what lies outside, with the numbers; the command line prints each as a
``warning: ...`` and goes on, or refuses the run under ``--strict``.

A builder declares its ``E0`` in ``setup.design["E0"]``: ``{"box": [E0_1, ..]}`` or
``{"c1": c1, "P": P}``. The initial error is the loop's own tracking error ``e`` at
``t = 0`` (the plant's ``x0`` against the reference's), evaluated by the compiled loop; the
estimates are the law's ``theta_hat`` states against the box ``[law.lo.k, law.hi.k]`` of the
parameter array the run uses (which ``--set law.lo.a=...`` may have moved).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adaptctl.errors import ParameterError


@dataclass(frozen=True)
class Finding:
    """One initial value outside its set.

    Attributes
    ----------
    what : str
        ``"e(0)"`` or ``"theta_hat.<k>(0)"``.
    value : tuple of float
    set : str
        The set in words, with its numbers (``"E0 = {|e_i| <= [1, 1]}"``).
    message : str
        One line: the value, the set and what it means.
    """

    what: str
    value: tuple[float, ...]
    set: str
    message: str


def _fmt(v) -> str:
    return "[" + ", ".join(f"{x:.6g}" for x in np.ravel(v)) + "]"


def _e0_finding(e0: np.ndarray, spec: dict) -> Finding | None:
    if "box" in spec:
        box = np.broadcast_to(np.asarray(spec["box"], dtype=float), e0.shape)
        if np.all(np.abs(e0) <= box):
            return None
        where = f"E0 = {{|e_i| <= {_fmt(box)}}}"
        worst = int(np.argmax(np.abs(e0) - box))
        detail = f"|e_{worst + 1}(0)| = {abs(e0[worst]):.6g} > {box[worst]:.6g}"
    else:
        P, c1 = np.asarray(spec["P"], dtype=float), float(spec["c1"])
        v = float(e0 @ P @ e0)
        if v <= c1:
            return None
        where = f"E0 = {{e'Pe <= c1 = {c1:.6g}}}"
        detail = f"e(0)'Pe(0) = {v:.6g} > {c1:.6g}"
    return Finding("e(0)", tuple(float(x) for x in e0), where,
                   f"initial tracking error e(0) = {_fmt(e0)} lies outside {where} "
                   f"({detail}): the design's guarantees (slide 14) do not cover this start")


def initial_findings(setup, e0=None) -> list[Finding]:
    """The initial values of ``setup`` that lie outside the design's sets (empty: none).

    Parameters
    ----------
    setup : Setup
        A built scenario (``Scenario.build``); ``setup.design["E0"]`` declares ``E0``.
    e0 : array_like, optional
        The initial tracking error when it is already known (a run's recorded ``e.i`` at
        t = 0); otherwise the loop's signals are evaluated at t = 0, which loads the
        components' kernels (about 0.2 s in a fresh process).
    """
    loop = setup.loop
    eng = getattr(loop, "engine", loop)
    p = setup.params if setup.params is not None else eng.param_vector()
    out = []
    spec = (setup.design or {}).get("E0")
    labels = [lab for lab in eng.plan.labels if lab.startswith("e.")]
    if spec and labels:
        if e0 is None:
            _, sig = eng.dynamics(0.0, eng.initial_state(), p)
            e0 = [sig[f"e.{i + 1}"] for i in range(len(labels))]
        f = _e0_finding(np.asarray(e0, dtype=float), spec)
        if f is not None:
            out.append(f)
    names = eng.param_names
    for c in eng.components:
        if c.kind != "law":
            continue
        sl = eng.state_slice(c.name)
        x0 = eng.initial_state()[sl]
        for i, s in enumerate(eng.state_names[sl]):
            k = s.split(".", 1)[1] if s.startswith("theta_hat.") else None
            lo, hi = f"{c.name}.lo.{k}", f"{c.name}.hi.{k}"
            if k is None or lo not in names or hi not in names:
                continue
            a, b, v = float(p[names.index(lo)]), float(p[names.index(hi)]), float(x0[i])
            if not a <= v <= b:
                where = f"Omega: [{lo}, {hi}] = [{a:.6g}, {b:.6g}]"
                out.append(Finding(f"{s}(0)", (v,), where,
                                   f"initial estimate {s}(0) = {v:.6g} lies outside {where}: "
                                   "the projection (slide 12) assumes it starts inside"))
    return out


def check_initial(setup, strict: bool = False, warn=None, e0=None) -> list[Finding]:
    """:func:`initial_findings`, each passed to ``warn`` (a callable taking the message),
    or, with ``strict``, the first raised as :class:`ParameterError`."""
    found = initial_findings(setup, e0)
    if found and strict:
        raise ParameterError(found[0].message, hint="move the initial state into the set, or "
                             "run without --strict to run it anyway (a warning)")
    for f in found:
        if warn is not None:
            warn(f.message)
    return found
