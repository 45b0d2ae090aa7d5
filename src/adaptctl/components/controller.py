"""Certainty-equivalence adaptive controller with saturation (Khalil, Lecture 4, slides 10-11, 15-16; spec A.4, A.6).

    psi  = (-K e + y_r^(n) - f0(e + Y_r, z) - theta_hat' f(e + Y_r, z)) / (g0 + theta_hat' g)
    phi  = 2 e'Pb [f(e + Y_r, z) + g psi]               (psi unsaturated inside phi)
    psi^s = S sat(psi / S),   phi^s_i = S_i sat(phi_i / S_i)

The control is ``v = psi^s`` and the adaptive law is driven by ``phi^s``. In output
feedback ``e`` is the observer's ``e_hat`` (slide 21); in state feedback it is the true
tracking error. An infinite level means "no saturation". For ``m > 0`` the controller
owns the ``m`` integrators ``z = (u, ..., u^(m-1))`` of the dynamic extension (slide 5),
started from ``z0``; the plant receives ``u = z_1`` and ``v = u^(m)`` drives the chain.

Kernel contract: ``control(e, YR, th, f0v, fv, p, out)`` with
``p = [K(n), 2Pb(n), g0, g(q), S, S_i(q)]`` and
``out = [psi, psi^s, phi(q), phi^s(q)]``, shape (2 + 2q,) (:data:`OUTPUT_LAYOUT`, the one
place this layout is written; :func:`output_slices` gives the slices).

A state-dependent gain (slide 7: ``g0(X, z) + theta'g(X, z)``, :class:`IOModel` with a
``gain`` kernel) is read as a signal instead: the model's ``gain`` kernel writes
``gain = [g0(X, z), g(X, z)]`` and the kernel is
``control_gain(e, YR, th, f0v, fv, gain, p, out)`` with ``p = [K(n), 2Pb(n), S, S_i(q)]``
(:func:`gain_offsets`); a constant gain keeps the kernel and layout above, bit for bit.

Loop declaration (:mod:`adaptctl.sim.contract`): states ``z.1 .. z.m``; parameter groups
``model`` (the model's known constants, ``controller.model.<name>``) and ``ctrl``
(``controller.K_i``, ``controller.Pb2_i``, ``controller.g0``, ``controller.g.<theta>``
(constant gain only), ``controller.S``, ``controller.S.<theta>``); reads ``e_hat`` (the true error ``e`` in the
explicit state-feedback mode), ``YR`` and ``theta_hat``; writes ``X = e + Y_R`` (labels
``X.d0 ..``), ``f0``, ``f`` (``f.<theta>``), the output block ``ce`` and its views ``psi``,
``psi_s``, ``phi`` (``phi.<theta>``), ``phi_s`` (``phi_s.<theta>``), ``gain`` (``gain.g0``,
``gain.<theta>``; a state-dependent gain only), ``v = psi^s`` and the
plant input ``u`` (``u = v`` for ``m = 0``, ``u = z_1`` otherwise), and ``z``, the view of
its integrators. Switching functions (contract item 14): ``|psi| - S`` and ``|phi_i| - S_i``,
the saturations' kinks.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from adaptctl._jit import kernel

from adaptctl.components._base import as_tuple, finite_array
from adaptctl.components.model import IOModel
from adaptctl.design.polynomials import chain_matrices
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import (POSITIVE, Call, Component, Declaration, ParamGroup,
                                   ParamRange, Signal, Switches)

#: The certainty-equivalence kernel's output block, in order; ``q`` entries each for phi.
OUTPUT_LAYOUT = ("psi", "psi_s", "phi", "phi_s")


def output_slices(q: int) -> dict[str, slice]:
    """Slices of :data:`OUTPUT_LAYOUT` in the output block for ``q`` unknown parameters."""
    return {"psi": slice(0, 1), "psi_s": slice(1, 2), "phi": slice(2, 2 + q),
            "phi_s": slice(2 + q, 2 + 2 * q)}


@kernel
def _state_estimate(e, YR, X):
    # X = e + Y_R[:n]: the output derivatives the model is evaluated at (slide 21)
    for i in range(X.size):
        X[i] = e[i] + YR[i]


@kernel
def _integrator_chain(z, v, dz):
    # dynamic extension (slide 5): z_i' = z_(i+1), z_m' = v
    m = z.size
    for i in range(m - 1):
        dz[i] = z[i + 1]
    dz[m - 1] = v


@kernel
def _clip(x, level):
    # level * sat(x / level), written so that level = inf means "no saturation".
    if x > level:
        return level
    if x < -level:
        return -level
    return x


@kernel
def _ce_core(e, YR, th, f0v, fv, sig, p, out):
    # psi, psi^s, phi, phi^s; sig, subtracted in psi's numerator, is 0 for the lecture's
    # controller and the extended observer's sigma_hat with rejection (Freidovich and
    # Khalil, IEEE TAC 53(10), 2008); (y - f0) - 0.0 is y - f0 exactly
    n = e.size
    q = th.size
    num = YR[n] - f0v - sig
    pbe = 0.0
    for i in range(n):
        num -= p[i] * e[i]
        pbe += p[n + i] * e[i]
    den = p[2 * n]
    for j in range(q):
        num -= th[j] * fv[j]
        den += th[j] * p[2 * n + 1 + j]
    psi = num / den
    out[0] = psi
    out[1] = _clip(psi, p[2 * n + 1 + q])
    for j in range(q):
        ph = pbe * (fv[j] + p[2 * n + 1 + j] * psi)
        out[2 + j] = ph
        out[2 + q + j] = _clip(ph, p[2 * n + 2 + q + j])


@kernel
def _ce_core_gain(e, YR, th, f0v, fv, gv, p, out):
    # _ce_core with the gain read from the signal gv = [g0(X, z), g(X, z)] (slide 7) and
    # p = [K(n), 2Pb(n), S, S_i(q)]. A copy, not a shared core: _ce_core's arithmetic and
    # the C printer's translation of it stay exactly as they are for a constant gain
    n = e.size
    q = th.size
    num = YR[n] - f0v
    pbe = 0.0
    for i in range(n):
        num -= p[i] * e[i]
        pbe += p[n + i] * e[i]
    den = gv[0]
    for j in range(q):
        num -= th[j] * fv[j]
        den += th[j] * gv[1 + j]
    psi = num / den
    out[0] = psi
    out[1] = _clip(psi, p[2 * n])
    for j in range(q):
        ph = pbe * (fv[j] + gv[1 + j] * psi)
        out[2 + j] = ph
        out[2 + q + j] = _clip(ph, p[2 * n + 1 + j])


@kernel
def _ce_control_gain(e, YR, th, f0v, fv, gv, p, out):
    _ce_core_gain(e, YR, th, f0v, fv, gv, p, out)


@kernel
def _ce_switches_gain(ce, p, g):
    # as _ce_switches, for p = [K(n), 2Pb(n), S, S_i(q)]
    q = (ce.size - 2) // 2
    n = (p.size - 1 - q) // 2
    g[0] = abs(ce[0]) - p[2 * n]
    for j in range(q):
        g[1 + j] = abs(ce[2 + j]) - p[2 * n + 1 + j]


@kernel
def _ce_control(e, YR, th, f0v, fv, p, out):
    _ce_core(e, YR, th, f0v, fv, 0.0, p, out)


@kernel
def _ce_control_rejecting(e, YR, th, f0v, fv, sig, p, out):
    _ce_core(e, YR, th, f0v, fv, sig, p, out)


@kernel
def _ce_switches(ce, p, g):
    # the saturations' kinks (contract item 14): |psi| = S and |phi_j| = S_j; an infinite
    # level gives -inf, never a sign change. ce = [psi, psi^s, phi(q), phi^s(q)], p = p.ctrl
    q = (ce.size - 2) // 2
    n = (p.size - 2 - 2 * q) // 2
    g[0] = abs(ce[0]) - p[2 * n + 1 + q]
    for j in range(q):
        g[1 + j] = abs(ce[2 + j]) - p[2 * n + 2 + q + j]


@dataclass(frozen=True)
class CertaintyEquivalenceController(Component):
    """``psi`` and ``phi`` of slides 10-11 for an :class:`IOModel`, with saturation levels.

    Parameters
    ----------
    model : IOModel
    K : tuple of float, shape (n,)
        Gain with ``A - bK`` Hurwitz.
    P : ndarray, shape (n, n)
        Solution of ``P A_m + A_m' P = -Q``.
    S : float
        Saturation level of ``psi`` (``inf``: none).
    S_phi : tuple of float, shape (p,)
        Saturation levels of ``phi_i``.
    z0 : tuple of float, shape (m,)
        Initial state of the input integrators ``z(0) = (u, ..., u^(m-1))(0)`` (default 0).
    name : str
        Instance name in a loop.
    """

    model: IOModel
    K: tuple[float, ...]
    P: tuple[tuple[float, ...], ...]
    S: float = float("inf")
    S_phi: tuple[float, ...] = ()
    z0: tuple[float, ...] = ()
    name: str = "controller"
    #: subtract the extended observer's ``sigma_hat`` in ``psi`` (disturbance rejection,
    #: ``--set observer=extended-rejection``; docs/observers.md)
    reject_sigma: bool = False

    control = staticmethod(_ce_control)
    kind = "controller"

    def __post_init__(self):
        if not isinstance(self.model, IOModel):
            raise ParameterError(f"the controller's model must be an IOModel, got "
                                 f"{type(self.model).__name__}",
                                 hint="use SymbolicIOModel(...).io_model for a symbolic model")
        n, q = self.model.n, self.model.p
        object.__setattr__(self, "K", as_tuple(finite_array(self.K, "K", n)))
        P = np.asarray(self.P, dtype=float)
        if P.shape != (n, n) or not np.all(np.isfinite(P)):
            raise ParameterError(f"P must be a finite {n}x{n} matrix, got shape {P.shape}")
        object.__setattr__(self, "P", tuple(map(tuple, P)))
        S_phi = self.S_phi if len(self.S_phi) else (float("inf"),) * q
        S_phi = np.broadcast_to(np.asarray(S_phi, dtype=float), (q,))
        if isinstance(self.S, (str, bytes)):
            raise ParameterError(f"saturation level S must be a number, got {self.S!r}")
        for name, lev in [("S", self.S)] + [(f"S_{i + 1}", s) for i, s in enumerate(S_phi)]:
            if not lev > 0:
                raise ParameterError(f"saturation level {name} must be > 0, got {lev}")
        object.__setattr__(self, "S_phi", as_tuple(S_phi))
        if self.reject_sigma and self.model.state_dependent_gain:
            raise ParameterError("disturbance rejection (observer=extended-rejection) needs a "
                                 "constant gain g0 + theta'g",
                                 hint="use another observer, or give g0 and g as numbers")
        m = self.model.m
        z0 = self.z0 if len(self.z0) else np.zeros(m)
        object.__setattr__(self, "z0", as_tuple(finite_array(z0, "z0 = (u, ..., u^(m-1))(0)", m)))

    @property
    def states(self) -> tuple[str, ...]:
        """Names of the input-integrator states, ``z.1 .. z.m`` (``z_i = u^(i-1)``)."""
        return tuple(f"z.{i + 1}" for i in range(self.model.m))

    @property
    def Pb2(self) -> np.ndarray:
        """``2 P b`` (so that ``2 e'Pb = Pb2 . e``), shape (n,)."""
        _, b, _ = chain_matrices(self.model.n)
        return 2.0 * np.asarray(self.P) @ b

    @property
    def control_kernel(self):
        """The kernel this controller's ``ce`` block comes from: :func:`_ce_control`, or
        :func:`_ce_control_gain` (one more argument, the ``gain`` signal) for a
        state-dependent gain."""
        return _ce_control_gain if self.model.state_dependent_gain else _ce_control

    def param_vector(self) -> np.ndarray:
        m = self.model
        if m.state_dependent_gain:
            return np.concatenate([self.K, self.Pb2, [self.S], self.S_phi])
        return np.concatenate([self.K, self.Pb2, [m.g0], m.g, [self.S], self.S_phi])

    @property
    def param_names(self) -> tuple[str, ...]:
        n, th = self.model.n, self.model.theta_names
        gains = () if self.model.state_dependent_gain else ("g0",) + tuple(f"g.{t}" for t in th)
        return (tuple(f"K_{i + 1}" for i in range(n)) + tuple(f"Pb2_{i + 1}" for i in range(n))
                + gains + ("S",) + tuple(f"S.{t}" for t in th))

    @property
    def param_ranges(self) -> dict[str, ParamRange]:
        """The saturation levels ``S``, ``S.<theta>`` are > 0 (slide 16)."""
        return {n: POSITIVE for n in self.param_names if n == "S" or n.startswith("S.")}

    def declare(self, context: Mapping) -> Declaration:
        mdl = self.model
        n, m, th = mdl.n, mdl.m, mdl.theta_names
        q = len(th)
        sl = output_slices(q)
        ce_labels = (("psi", "psi_s") + tuple(f"phi.{t}" for t in th)
                     + tuple(f"phi_s.{t}" for t in th))

        def view(key):
            s = sl[key]
            return f"ce[{s.start}:{s.stop}]"

        signals = [
            Signal("X", shape=n, labels=tuple(f"X.d{i}" for i in range(n))),
            Signal("f0"),
            Signal("f", shape=q, labels=tuple(f"f.{t}" for t in th)),
            Signal("ce", shape=2 + 2 * q, labels=ce_labels),
            Signal("psi", source="ce[0]"),
            Signal("psi_s", source="ce[1]"),
            Signal("phi", shape=q, source=view("phi"), labels=ce_labels[2:2 + q]),
            Signal("phi_s", shape=q, source=view("phi_s"), labels=ce_labels[2 + q:]),
            Signal("v", source="ce[1]"),
            Signal("u", source="x[0]" if m > 0 else "ce[1]", labels=("u",)),
            Signal("z", shape=m, source="x"),
        ]
        calls = [
            Call(_state_estimate, ("e_hat", "YR", "out:X")),
            Call(mdl.f0, ("X", "z", "p.model"), returns="f0"),
            Call(mdl.f, ("X", "z", "p.model", "out:f")),
        ]
        switches = Switches(_ce_switches, ("ce", "p.ctrl"), 1 + q)
        if mdl.state_dependent_gain:  # slide 7: the gain is a signal of (X, z)
            signals.insert(3, Signal("gain", shape=1 + q,
                                     labels=("gain.g0",) + tuple(f"gain.{t}" for t in th)))
            calls += [Call(mdl.gain, ("X", "z", "p.model", "out:gain")),
                      Call(_ce_control_gain, ("e_hat", "YR", "theta_hat", "f0", "f", "gain",
                                              "p.ctrl", "out:ce"))]
            switches = Switches(_ce_switches_gain, ("ce", "p.ctrl"), 1 + q)
        elif self.reject_sigma:
            calls.append(Call(_ce_control_rejecting, ("e_hat", "YR", "theta_hat", "f0", "f",
                                                      "sigma_hat", "p.ctrl", "out:ce")))
        else:
            calls.append(Call(_ce_control, ("e_hat", "YR", "theta_hat", "f0", "f", "p.ctrl",
                                            "out:ce")))
        if m > 0:
            calls.append(Call(_integrator_chain, ("x", "v", "dx")))
        model_names = tuple(f"model.{k}" for k in mdl.params) or ("model.unused",)
        return Declaration(
            states=self.states, x0=self.z0,
            params=(ParamGroup("model", model_names, tuple(mdl.param_vector())),
                    ParamGroup("ctrl", self.param_names, tuple(self.param_vector()),
                               ranges=self.param_ranges)),
            signals=tuple(signals), calls=tuple(calls),
            state_feedback={"e_hat": "e"}, switches=switches)

    def evaluate(self, e, YR, theta_hat, z=()) -> dict[str, np.ndarray | float]:
        """Checked ``psi, psi^s, phi, phi^s`` at ``(e, Y_R, theta_hat, z)``; ``z`` shape (m,)."""
        m = self.model
        e = finite_array(e, "e", m.n)
        YR = finite_array(YR, "Y_R", m.n + 1)
        th = finite_array(theta_hat, "theta_hat", m.p)
        f0v, fv = m.evaluate(e + YR[: m.n], z)
        out = np.empty(2 + 2 * m.p)
        if m.state_dependent_gain:
            g0v, gv = m.gain_values(e + YR[: m.n], z)
            _ce_control_gain(e, YR, th, f0v, fv, np.concatenate([[g0v], gv]),
                             self.param_vector(), out)
        else:
            _ce_control(e, YR, th, f0v, fv, self.param_vector(), out)
        sl = output_slices(m.p)
        return {"psi": out[0], "psi_s": out[1], "phi": out[sl["phi"]], "phi_s": out[sl["phi_s"]]}
