"""Sampled-data components: the period, a discrete-time high-gain observer, a held controller.

A computer reads the measurement at the instants ``t_k = t_0 + k Ts``, computes, and holds
its output until the next instant (zero-order hold). The components here run at those
instants (``Call(..., at="sample")``, item 11 of :mod:`adaptctl.sim.contract`); what they
hold are discrete states of the loop, so the plant, the reference and the adaptive law keep
integrating in continuous time between the samples.

:class:`Sampler`
    Holds the period ``Ts`` (parameter ``sampler.Ts``); name it in
    ``ClosedLoop(..., period="sampler.Ts")``. It lives in the parameter array, so a study
    over ``Ts`` compiles once.

:class:`DiscreteHighGainObserver`
    The high-gain observer of slide 21 (Khalil, Lecture 4; :mod:`.observer`) discretised by
    the bilinear (Tustin) transformation, the discretisation that Dabroom and Khalil found
    best for high-gain observers (A. M. Dabroom and H. K. Khalil, "Discrete-time
    implementation of high-gain observers for numerical differentiation", Int. J. Control
    72(17), 1999; used for sampled-data output feedback in Dabroom and Khalil, "Output
    feedback sampled-data control of nonlinear systems using high-gain observers", IEEE TAC
    46(11), 2001). In the scaled estimates ``xi_i = eps^(i-1) e_hat_i`` the observer is
    ``xi' = (1/eps) (M xi + alpha e_1)`` with ``M = A - alpha C`` (companion form, Hurwitz, no
    eps), and the bilinear map is the trapezoidal rule over one period on the samples
    ``e_1(t_k) = y(t_k) - y_r(t_k)``::

        (I - rho/2 M) xi_k = (I + rho/2 M) xi_(k-1) + rho/2 alpha (e_1(t_k) + e_1(t_(k-1))),
        rho = Ts / eps.

    So the discrete observer depends on ``Ts`` and ``eps`` through ``rho = Ts / eps`` only
    (its poles are ``(1 + rho lambda/2) / (1 - rho lambda/2)``, ``lambda`` the roots of
    ``s^n + alpha_1 s^(n-1) + ... + alpha_n``): sampling costs what ``Ts / eps`` says, which
    is the ratio Dabroom and Khalil keep fixed (``T = alpha eps``). The map is stable for
    every ``rho > 0`` (the bilinear transformation maps the open left half-plane into the
    unit disc), but for ``rho |lambda| >> 2`` its poles approach -1: the estimate rings at
    half the sampling frequency. It uses the current sample (a "current" estimator, as the
    bilinear transformation gives), so the controller's ``u(t_k)`` sees ``y(t_k)``.

    The update is solved in the scaled coordinates: the matrix ``I - rho/2 M`` has
    entries of order ``1 + rho``, whereas in ``e_hat`` the gains ``alpha_i / eps^i``
    (``1e16`` for ``n = 4``, ``eps = 1e-4``) would make it hopelessly ill-conditioned.

    States ``e_hat.1 .. e_hat.n`` (the held estimate) and ``e1_sample`` (the last sample of
    ``e_1``, needed by the trapezoidal rule; initially ``e_hat.1(0)``, so the sample at
    ``t_0`` is taken as if the previous one had equalled the initial estimate). Parameters
    ``observer.eps``, ``observer.alpha_i`` as for the continuous observer; it reads the
    measurement and ``yr`` and the loop's ``Ts``.

:class:`DiscreteProjectionLaw`
    The fully discrete adaptive law (``discrete_law=1``), the one the generated C code runs:
    at every sample, before the controller, the estimate takes one forward-Euler step of
    slide 13's law with the regressor the controller held since the previous sample,
    and is then projected (clipped, for a box and a diagonal Gamma) onto ``Omega_delta``::

        theta_k = Pi_(Omega_delta)(theta_(k-1) + Ts Proj(theta_(k-1), phi^s_(k-1))).

    The orthogonal projection onto a closed convex set is the discrete-time law's
    projection (G. C. Goodwin and K. S. Sin, *Adaptive Filtering, Prediction and Control*,
    Prentice-Hall 1984, the projection of the parameter estimate onto a convex region; P.
    A. Ioannou and J. Sun, *Robust Adaptive Control*, Prentice-Hall 1996, the
    discrete-time projection of Chapter 4): it is non-expansive, so
    ``|Pi(theta) - theta*|_(Gamma^-1) <= |theta - theta*|_(Gamma^-1)`` for every ``theta*``
    in Omega, and the Lyapunov decrease of the unprojected step is kept. The Euler step of
    ``Proj`` alone can overshoot ``Omega_delta`` by ``Ts gamma_i S_i``; the clip removes that,
    so ``theta_k`` lies in ``Omega_delta`` at every sample, whatever ``Ts``. As ``Ts -> 0`` the
    law tends to slide 13's. At the first sample the held regressor is 0 and
    ``theta_0 = theta_hat(0)``.

:class:`DiscreteLinearReference`
    The reference model ``y_r^(k) + a_1 y_r^(k-1) + ... + a_k y_r = b0 r(t)`` discretised by
    the bilinear (Tustin) transformation, as the observer is, on the command's samples::

        (I - Ts/2 A) x_k = (I + Ts/2 A) x_(k-1) + Ts/2 B (r(t_k) + r(t_(k-1))),

    ``A`` the companion matrix; the solve is an ``O(k)`` recursion (denominator
    ``1 + c a_1 + c^2 a_2 + ... > 0``, ``c = Ts/2``). ``y_r^(k)`` is ``b0 r(t_k) - a'x_k``.
    At the first sample the state stays ``x0``. It is ``O(Ts^2)`` from the continuous
    reference model (it is a reference model of its own, the one the board runs).

:class:`SampledController`
    A :class:`~adaptctl.components.controller.CertaintyEquivalenceController` evaluated at
    the samples from the observer's estimate, the reference and ``theta_hat`` there, with
    every output held: ``X``, ``f0``, ``f``, ``psi``, ``psi_s``, ``phi``, ``phi_s`` (and so
    ``v = psi_s``; and ``gain`` for a state-dependent gain, slide 7) are its discrete states, recorded under the continuous controller's
    labels. For ``m = 0`` the plant input ``u = psi_s`` is piecewise constant; for ``m > 0``
    the held signal is ``v = u^(m)`` and the integrator chain ``z`` (the dynamic extension of
    slide 5) integrates it in continuous time, so ``u = z_1`` is piecewise polynomial.
    Parameters as for the continuous controller (``controller.S``, ...). With
    ``discrete_chain=True`` (the fully discrete controller of ``discrete_law=1``) the chain
    is a discrete state too: at every sample, before the controller, it takes the exact step
    of ``z' = (z_2, .., z_m, v)`` over one period with the ``v`` held since the previous
    sample, ``z_i <- sum_(j < m-i+1) Ts^j/j! z_(i+j) + Ts^(m-i+1)/(m-i+1)! v``, and the plant
    receives ``u = z_1(t_k)`` held over the period (a zero-order hold on ``u``, as a board's
    actuator holds it).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from adaptctl._jit import kernel
from adaptctl.components._base import finite_array, finite_number
from adaptctl.components.adaptation import proj_rate
from adaptctl.components.controller import (
    CertaintyEquivalenceController,
    _ce_control,
    _ce_control_gain,
    _state_estimate,
    output_slices,
)
from adaptctl.components.observer import HighGainObserver, observer_ranges
from adaptctl.components.reference import _linear_model_signals
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import POSITIVE, Call, Component, Declaration, ParamGroup, Signal


@kernel
def _dhgo_update(x, y, yr, p, Ts):
    # x = [e_hat_1..e_hat_n, e1 at the previous sample]; p = [eps, alpha_1..alpha_n].
    # The trapezoidal step (I - c M) xi_k = (I + c M) xi_(k-1) + c alpha (e1_k + e1_(k-1)),
    # c = Ts / (2 eps), M = A - alpha C, in the scaled xi_i = eps^(i-1) e_hat_i, all in place.
    # Hand-written because M is a companion matrix: the solve is an O(n) recursion without
    # allocation (np.linalg.solve: 0.68 us per 2x2 call, allocation and LAPACK, at every
    # sample); tests/unit/test_sampled.py checks it against scipy.signal.cont2discrete.
    n = x.size - 1
    eps = p[0]
    c = 0.5 * Ts / eps
    e1 = y - yr
    drive = c * (x[n] + e1)
    sc = 1.0
    for i in range(n):  # scale: xi_i = eps^(i-1) e_hat_i
        x[i] *= sc
        sc *= eps
    xi0 = x[0]
    for i in range(n):  # right-hand side, in place (x[i + 1] is still xi_(k-1))
        nxt = x[i + 1] if i < n - 1 else 0.0
        x[i] = x[i] + c * (nxt - p[1 + i] * xi0) + p[1 + i] * drive
    # (I - c M) xi = r row by row: xi_i = r_i + c xi_(i+1) - c alpha_i xi_0, i.e. from the
    # last row up, xi_i = a_i + b_i xi_0 with a, b below; then xi_0 = a_0 / (1 - b_0), where
    # 1 - b_0 = 1 + c alpha_1 + c^2 alpha_2 + ... + c^n alpha_n > 0 (alpha Hurwitz: all > 0)
    b = -c * p[n]
    for i in range(n - 2, -1, -1):
        x[i] = x[i] + c * x[i + 1]
        b = c * b - c * p[1 + i]
    xi0 = x[0] / (1.0 - b)
    # xi_i = a_i + b_i xi_0, b_i again from the last row up; unscale
    b = -c * p[n]
    sc = eps ** (n - 1)
    for i in range(n - 1, 0, -1):
        x[i] = (x[i] + b * xi0) / sc
        b = c * b - c * p[i]
        sc /= eps
    x[0] = xi0
    x[n] = e1


@kernel
def _chain_and_held(x, v, mf, dx):
    # dynamic extension (slide 5) of a sampled controller: z' = (z_2, .., z_m, v) with the
    # held v; the held block after z is discrete (derivative 0)
    m = int(mf)
    for i in range(m - 1):
        dx[i] = x[i + 1]
    dx[m - 1] = v
    for i in range(m, x.size):
        dx[i] = 0.0


@kernel
def _chain_step(z, v, mf, Ts):
    # exact step of z' = (z_2, .., z_m, v) over one period with v held (ascending: z_i
    # reads only z_i .. z_m, not yet updated)
    m = int(mf)
    for i in range(m):
        acc = 0.0
        c = 1.0
        for j in range(m - i):
            acc += c * z[i + j]
            c *= Ts / (j + 1)
        z[i] = acc + c * v


@kernel
def _proj_step(x, phi, p, Ts):
    # theta_k = clip to Omega_delta of theta_(k-1) + Ts Proj(theta_(k-1), phi_(k-1));
    # p = [gamma(q), a(q), b(q), delta(q)] as for the continuous law
    q = x.size
    for i in range(q):
        b = p[2 * q + i]
        d = p[3 * q + i]
        a = p[q + i]
        t = x[i]
        t = t + Ts * proj_rate(t, phi[i], p[i], a, b, d)
        if t > b + d:
            t = b + d
        elif t < a - d:
            t = a - d
        x[i] = t


@kernel
def _tustin_reference_update(x, r, p, Ts):
    # x = [y_r .. y_r^(k-1), r at the previous sample, started]; p = [a_1..a_k, b0].
    # (I - c A) x_k = (I + c A) x_(k-1) + c B (r_k + r_(k-1)), c = Ts/2, A companion.
    k = x.size - 2
    if x[k + 1] == 0.0:  # the first sample: the reference starts at x0
        x[k] = r
        x[k + 1] = 1.0
        return
    c = 0.5 * Ts
    acc = p[k] * (r + x[k])
    for i in range(k):
        acc -= p[i] * x[k - 1 - i]
    last = x[k - 1] + c * acc
    for i in range(k - 1):  # rhs, in place (x[i + 1] is still x_(k-1))
        x[i] = x[i] + c * x[i + 1]
    x[k - 1] = last
    # x_i = alpha_i + c^(k-1-i) x_(k-1): alpha_(k-1) = 0, alpha_i = rhs_i + c alpha_(i+1)
    for i in range(k - 3, -1, -1):
        x[i] = x[i] + c * x[i + 1]
    num = x[k - 1]
    den = 1.0 + c * p[0]
    cj = 1.0
    for j in range(1, k):
        cj *= c
        num -= c * p[j] * x[k - 1 - j]
        den += c * p[j] * cj
    xl = num / den
    cj = 1.0
    for i in range(k - 2, -1, -1):
        cj *= c
        x[i] = x[i] + cj * xl
    x[k - 1] = xl
    x[k] = r


@kernel
def _tustin_reference_signals(t, x, r, p, out):
    # Y_R from the held state (the model's own map, without r_prev and started)
    _linear_model_signals(t, x[: x.size - 2], r, p, out)


@dataclass(frozen=True)
class Sampler(Component):
    """The loop's sampling period ``Ts`` (parameter ``<name>.Ts``).

    Parameters
    ----------
    Ts : float
        Sampling period in seconds (> 0).
    name : str
    """

    Ts: float
    name: str = "sampler"

    kind = "system"

    def __post_init__(self):
        finite_number(self.Ts, "sampling period Ts", positive=True, hint="e.g. Ts = 1e-3")

    @property
    def period(self) -> str:
        """The parameter's public name, for ``ClosedLoop(..., period=...)``."""
        return f"{self.name}.Ts"

    def declare(self, context: Mapping) -> Declaration:
        return Declaration(params=(ParamGroup("", ("Ts",), (float(self.Ts),),
                                              ranges={"Ts": POSITIVE}),))


@dataclass(frozen=True)
class DiscreteHighGainObserver(Component):
    """Khalil's high-gain observer discretised by the bilinear transformation (module docstring).

    Parameters
    ----------
    alpha : tuple of float, shape (n,)
        Hurwitz coefficients ``alpha_1..alpha_n``.
    eps : float
        ``epsilon > 0``.
    x0 : tuple of float, shape (n,)
        Initial estimate ``e_hat`` (zero by default).
    name : str
    measurement : str
        The measured signal it samples (``"y"``; ``"y_meas"`` behind measurement noise).
    """

    alpha: tuple[float, ...]
    eps: float
    x0: tuple[float, ...] = ()
    name: str = "observer"
    measurement: str = "y"

    kind = "observer"
    update = staticmethod(_dhgo_update)

    def __post_init__(self):
        ref = HighGainObserver(self.alpha, self.eps, self.x0, self.name, self.measurement)
        object.__setattr__(self, "alpha", ref.alpha)
        object.__setattr__(self, "x0", ref.x0)

    @classmethod
    def from_continuous(cls, obs: HighGainObserver, **changes) -> DiscreteHighGainObserver:
        """The discretisation of a :class:`HighGainObserver` (same gains, eps, x0, name)."""
        if not isinstance(obs, HighGainObserver):
            raise ParameterError(f"expected a HighGainObserver, got {type(obs).__name__}")
        kw = {"alpha": obs.alpha, "eps": obs.eps, "x0": obs.x0, "name": obs.name,
              "measurement": obs.measurement, **changes}
        return cls(**kw)

    @property
    def n(self) -> int:
        return len(self.alpha)

    @property
    def states(self) -> tuple[str, ...]:
        return tuple(f"e_hat.{i + 1}" for i in range(self.n)) + ("e1_sample",)

    @property
    def param_names(self) -> tuple[str, ...]:
        return ("eps",) + tuple(f"alpha_{i + 1}" for i in range(self.n))

    def param_vector(self) -> np.ndarray:
        return np.array((self.eps,) + self.alpha, dtype=float)

    def declare(self, context: Mapping) -> Declaration:
        n = self.n
        return Declaration(
            states=self.states, x0=self.x0 + (self.x0[0],),
            params=(ParamGroup("", self.param_names, tuple(self.param_vector()),
                               ranges=observer_ranges(self.n)),),
            signals=(Signal("e_hat", shape=n, source=f"x[0:{n}]"),
                     Signal("e1_sample", source=f"x[{n}]")),
            calls=(Call(_dhgo_update, ("x", self.measurement, "yr", "p", "Ts"), at="sample"),))

    def step(self, e_hat, e1_prev: float, e1: float, Ts: float) -> np.ndarray:
        """Checked update at one sample: the new ``e_hat``, shape (n,).

        Parameters
        ----------
        e_hat : array_like, shape (n,)
            The estimate held since the previous sample.
        e1_prev, e1 : float
            ``e_1 = y - y_r`` at the previous and at this sample.
        Ts : float
            The period (> 0).
        """
        x = np.append(finite_array(e_hat, "e_hat", self.n), finite_number(e1_prev, "e1_prev"))
        Ts = finite_number(Ts, "sampling period Ts", positive=True)
        _dhgo_update(x, finite_number(e1, "e1"), 0.0, self.param_vector(), Ts)
        return x[: self.n]

    def discrete_poles(self, Ts: float) -> np.ndarray:
        """Poles of the discrete observer, ``(1 + rho l/2) / (1 - rho l/2)``, ``rho = Ts/eps``."""
        Ts = finite_number(Ts, "sampling period Ts", positive=True)
        lam = np.roots((1.0,) + self.alpha)
        r = Ts / self.eps
        return (1 + r * lam / 2) / (1 - r * lam / 2)


@dataclass(frozen=True)
class SampledController(Component):
    """A certainty-equivalence controller computed at the samples and held (module docstring).

    Parameters
    ----------
    base : CertaintyEquivalenceController
        The design (model, K, P, saturation levels, z0, name) it evaluates at the samples.
    """

    base: CertaintyEquivalenceController
    discrete_chain: bool = False

    kind = "controller"

    def __post_init__(self):
        if not isinstance(self.base, CertaintyEquivalenceController):
            raise ParameterError(f"SampledController needs a CertaintyEquivalenceController, "
                                 f"got {type(self.base).__name__}")

    @property
    def name(self) -> str:
        return self.base.name

    @property
    def model(self):
        return self.base.model

    def held_labels(self) -> tuple[str, ...]:
        """Names of the held states, the continuous controller's signal labels."""
        th = self.model.theta_names
        n = self.model.n
        gain = (("gain.g0",) + tuple(f"gain.{t}" for t in th)
                if self.model.state_dependent_gain else ())
        return (tuple(f"X.d{i}" for i in range(n)) + ("f0",) + tuple(f"f.{t}" for t in th)
                + ("psi", "psi_s") + tuple(f"phi.{t}" for t in th)
                + tuple(f"phi_s.{t}" for t in th) + gain)

    def declare(self, context: Mapping) -> Declaration:
        base, mdl = self.base, self.model
        n, m, th = mdl.n, mdl.m, mdl.theta_names
        q = len(th)
        held = self.held_labels()
        iX, if0 = m, m + n
        i_f = if0 + 1
        ice = i_f + q
        sl = output_slices(q)

        def at(a, b=None):
            return f"x[{a}]" if b is None else f"x[{a}:{b}]"

        ph, phs = sl["phi"], sl["phi_s"]
        signals = [
            Signal("X", shape=n, source=at(iX, iX + n)),
            Signal("f0", source=at(if0)),
            Signal("f", shape=q, source=at(i_f, i_f + q)),
            Signal("ce", shape=2 + 2 * q, source=at(ice, ice + 2 + 2 * q)),
            Signal("psi", source=at(ice)),
            Signal("psi_s", source=at(ice + 1)),
            Signal("phi", shape=q, source=at(ice + ph.start, ice + ph.stop)),
            Signal("phi_s", shape=q, source=at(ice + phs.start, ice + phs.stop)),
            Signal("v", source=at(ice + 1), labels=("v",)),
            Signal("u", source=at(0) if m > 0 else at(ice + 1), labels=("u",)),
            Signal("z", shape=m, source=at(0, m)),
        ]
        calls = [
            Call(_state_estimate, ("e_hat", "YR", "out:X"), at="sample"),
            Call(mdl.f0, ("X", "z", "p.model"), returns="f0", at="sample"),
            Call(mdl.f, ("X", "z", "p.model", "out:f"), at="sample"),
        ]
        if mdl.state_dependent_gain:  # slide 7: the gain at the sample, held with the rest
            ig = ice + 2 + 2 * q
            signals.append(Signal("gain", shape=1 + q, source=at(ig, ig + 1 + q)))
            calls += [Call(mdl.gain, ("X", "z", "p.model", "out:gain"), at="sample"),
                      Call(_ce_control_gain, ("e_hat", "YR", "theta_hat", "f0", "f", "gain",
                                              "p.ctrl", "out:ce"), at="sample")]
        else:
            calls.append(Call(_ce_control, ("e_hat", "YR", "theta_hat", "f0", "f", "p.ctrl",
                                            "out:ce"), at="sample"))
        if m > 0 and self.discrete_chain:
            calls.insert(0, Call(_chain_step, ("out:z", "v", repr(float(m)), "Ts"),
                                 at="sample", held=("v",)))
        elif m > 0:
            calls.append(Call(_chain_and_held, ("x", "v", repr(float(m)), "dx")))
        model_names = tuple(f"model.{k}" for k in mdl.params) or ("model.unused",)
        return Declaration(
            states=base.states + held, x0=base.z0 + (0.0,) * len(held),
            params=(ParamGroup("model", model_names, tuple(mdl.param_vector())),
                    ParamGroup("ctrl", base.param_names, tuple(base.param_vector()),
                               ranges=base.param_ranges)),
            signals=tuple(signals), calls=tuple(calls),
            state_feedback={"e_hat": "e"})


class _Discretized(Component):
    """A discrete-time form of a continuous component ``base``: its name, and everything
    else it does not redefine, are the base's."""

    @property
    def name(self) -> str:
        return self.base.name

    def __getattr__(self, attr):
        # omega, names, p, param_vector, order, ...: the continuous component's
        if attr.startswith("_") or attr == "base":
            raise AttributeError(attr)
        return getattr(self.base, attr)

    def _check_base(self, cls, what: str):
        if not isinstance(self.base, cls):
            raise ParameterError(f"{type(self).__name__} needs a {what}, got "
                                 f"{type(self.base).__name__}")


@dataclass(frozen=True)
class DiscreteProjectionLaw(_Discretized):
    """The discrete adaptive law (module docstring): an Euler step of ``Proj`` at every
    sample, with the held ``phi^s``, then the clip to ``Omega_delta``.

    Parameters
    ----------
    base : ProjectionLaw
        The continuous law (Omega, delta, Gamma, theta_hat(0), name) it discretises.
    """

    base: object

    kind = "law"

    def __post_init__(self):
        from adaptctl.components.adaptation import ProjectionLaw

        self._check_base(ProjectionLaw, "ProjectionLaw")

    def declare(self, context: Mapping) -> Declaration:
        d = self.base.declare(context)
        return Declaration(
            states=d.states, x0=d.x0, params=d.params, signals=d.signals,
            calls=(Call(_proj_step, ("x", "phi_s", "p", "Ts"), at="sample",
                        held=("phi_s",)),))

    def step(self, theta_hat, phi, Ts: float) -> np.ndarray:
        """Checked update at one sample: the new ``theta_hat``, shape (p,)."""
        th = finite_array(theta_hat, "theta_hat", self.base.p).copy()
        ph = finite_array(phi, "phi", self.base.p)
        Ts = finite_number(Ts, "sampling period Ts", positive=True)
        _proj_step(th, ph, self.base.param_vector(), Ts)
        return th


@dataclass(frozen=True)
class DiscreteLinearReference(_Discretized):
    """The bilinear (Tustin) discretisation of a reference model (module docstring).

    Parameters
    ----------
    base : LinearReferenceModel
        The continuous reference model (its command, coefficients, x0 and name).
    """

    base: object

    kind = "reference"

    def __post_init__(self):
        from adaptctl.components.reference import LinearReferenceModel

        self._check_base(LinearReferenceModel, "LinearReferenceModel")

    def declare(self, context: Mapping) -> Declaration:
        d = self.base.declare(context)
        calls = [c for c in d.calls if "dx" not in c.args]
        calls = [Call(_tustin_reference_signals, c.args) if c.kernel is self.base.signals
                 else c for c in calls]
        calls.append(Call(_tustin_reference_update, ("x", "r", "p.ref", "Ts"), at="sample"))
        return Declaration(
            states=d.states + (f"{self.name}.r_prev", f"{self.name}.started"),
            x0=tuple(d.x0) + (0.0, 0.0), params=d.params, signals=d.signals,
            calls=tuple(calls))

    def step(self, x, r_prev: float, r: float, Ts: float) -> np.ndarray:
        """Checked Tustin update of the state ``x`` (shape (k,)) from ``r_prev`` to ``r``."""
        k = self.base.order
        st = np.concatenate([finite_array(x, "reference state", k),
                             [finite_number(r_prev, "r_prev"), 1.0]])
        _tustin_reference_update(st, finite_number(r, "r"), self.base.param_vector(),
                                 finite_number(Ts, "sampling period Ts", positive=True))
        return st[:k]


def check_period(Ts) -> float:
    """``Ts`` as a float if it is 0 (continuous) or a finite number > 0."""
    v = finite_number(Ts, "sampling period Ts", hint="Ts = 0: continuous time; e.g. Ts = 1e-3")
    if v < 0:
        raise ParameterError(f"sampling period Ts = {v:g} must be >= 0 (0: continuous time)")
    return v


__all__ = ["DiscreteHighGainObserver", "DiscreteLinearReference", "DiscreteProjectionLaw",
           "SampledController", "Sampler", "check_period"]
