"""The adaptive-gain smooth sliding observer-controller loop for an affine SISO model (docs/sliding.md).

    plant (true parameters) --y--> noise --y_meas--> SlidingObserver (nominal model) --z_hat,
        ^                                                  ^          psi_hat--+
        +------------------ u <-- SlidingController <--------------------------+
                                          ^
    reference ---- YR = (y_r, ..., y_r^(n)) --+

From an :class:`~adaptctl.symbolic.AffineModel`: the plant integrates ``x' = f + g u`` with
the *true* parameter values; the observer (17)/(32) and the controller (33)-(37) use the
*nominal* ones (the paper's hat values) through ``T^-1`` and form (11). The plant also
writes the privileged ``Y = T(x)`` with the true parameters (labels ``Y.d0 ..``: the true
transformed state ``z``, recorded so that the observer error ``z - z_hat`` can be plotted;
no observer or controller may read it, which the engine enforces in output feedback).

State layout: ``[ plant x (n) | reference | z_hat (n) | theta_o (n) | eta ]``.

Sampled data (``Ts > 0``, ``loop.sampled(Ts)``): the paper gives no discrete-time form, so
the observer and the controller become the fully discrete controller of
:mod:`adaptctl.sim.euler`: at every ``t_k`` their signals (``psi_hat``, ``S_o``, ``u``,
``S_c``) are computed from the held states and the measurement and held, and their states
take one forward-Euler step; the plant receives ``u(t_k)`` held. ``adaptctl codegen``
prints this controller.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from adaptctl.components.noise import MeasurementNoise
from adaptctl.components.plant import Plant
from adaptctl.components.sliding_controller import SlidingController
from adaptctl.components.sliding_observer import SlidingObserver
from adaptctl.design.sliding import default_b, observer_gamma, theta_gains
from adaptctl.errors import ParameterError
from adaptctl.loops._pickle import AssemblyPickle
from adaptctl.sim.closed_loop import ClosedLoop
from adaptctl.sim.recording import SETTLING_BAND, Reduction, tracking_reductions


@dataclass(frozen=True)
class SlidingDesign:
    """The observer's and controller's design numbers (all the paper's symbols).

    Parameters
    ----------
    b : tuple of float, shape (n,)
        ``[1, b_2, ..., b_n]`` of (18) (default: ``(s + 1)^(n-1)``).
    sigma : float
        (18).
    theta, theta_1 : float
        (23).
    k_o : float
    lam_o, vartheta_o : float
        Rates of (32), the same for every ``theta_i``.
    observer_mode : {"adaptive", "constant", "relay", "adaptive-relay"}
    xi : tuple of float, shape (rho - 1,)
        Surface (33) (default: ``(s + 10)^(rho-1)``).
    phi, k_c, eta0, lam_c, vartheta_c, u_max : float
        Controller (34)/(37) and its amplitude limit (0: none).
    controller_adaptive, controller_relay : bool
    measured_in_inverse : bool
        Evaluate ``T^-1`` with the measured ``y`` in place of ``z_hat_1``.
    fault_observer : bool
        Use :class:`~adaptctl.components.fault_observer.FaultSlidingObserver`, which also
        estimates an actuator fault ``pi`` (``u -> (1 + pi) u``).
    gamma_pi, pi_box, delta_pi : float, (float, float), float
        Its law: gain, the box ``[pi_lo, pi_hi]`` known to hold ``pi``, the projection's
        layer.
    """

    b: tuple[float, ...] = ()
    sigma: float = 10.0
    theta: float = 50.0
    theta_1: float = 1.0
    k_o: float = 1000.0
    lam_o: float = 0.01
    vartheta_o: float = 1.0
    observer_mode: str = "adaptive"
    xi: tuple[float, ...] = ()
    phi: float = 10.0
    k_c: float = 10.0
    eta0: float = -50.0
    lam_c: float = 0.01
    vartheta_c: float = 1.0
    u_max: float = 0.0
    controller_adaptive: bool = True
    controller_relay: bool = False
    measured_in_inverse: bool = True
    #: the observer with the fault estimate pi_hat (Marino and Tomei's filtered
    #: transformation, :mod:`adaptctl.components.fault_observer`) and its law's settings
    fault_observer: bool = False
    gamma_pi: float = 0.0
    pi_box: tuple[float, float] = (-0.5, 0.5)
    delta_pi: float = 0.05


def _check_output_injection(model) -> None:
    """The actuator fault's ``Psi(y, u) = [L_g L_f^i h] u`` is output injection (a function
    of ``y`` and ``u`` only, class (5)) only where no ``L_g L_f^i h`` depends on the state."""
    states = set(model.x)
    for i, e in enumerate(model.lie_g_lie_f):
        dep = sorted(str(s) for s in e.free_symbols & states)
        if dep:
            raise ParameterError(
                f"the fault observer needs L_g L_f^i h constant (Psi(y, u) = [L_g L_f^i h] u "
                f"in output-injection form), but L_g L_f^{i} h = {e} depends on "
                f"{', '.join(dep)}",
                hint="the actuator fault u -> (1 + pi) u fits a model whose input vector "
                     "field is constant in these coordinates (the flexible-joint robot)")


@dataclass(frozen=True)
class SlidingLoop(AssemblyPickle):
    """The sliding observer-controller loop on an affine model.

    Parameters
    ----------
    model : AffineModel
    reference : a reference component giving ``YR`` up to ``y_r^(n)``
        (e.g. :class:`~adaptctl.components.SinusoidReference`).
    design : SlidingDesign
    true_params, nominal_params : mapping str -> float, optional
        The plant's values and the observer/controller's (default: the model's for both).
    x0 : sequence of float, shape (n,)
        Plant initial state (default 0).
    z0 : sequence of float, shape (n,)
        ``z_hat(0)`` (default 0).
    noise : MeasurementNoise, optional
        On ``y`` (default: none, ``y_meas = y``).
    newton_start : sequence of float, optional
        Newton's starting point for a model without a symbolic ``T^-1``.
    fault : ActuatorFault, optional
        An actuator fault in the plant, ``u -> (1 + pi(t)) u`` (default: none).

    Attributes
    ----------
    engine : ClosedLoop
    rho : int
        The relative degree.
    Gamma, Theta : ndarray, shape (n,)
        (18) and (23).
    """

    model: AffineModel
    reference: object
    design: SlidingDesign = field(default_factory=SlidingDesign)
    true_params: Mapping[str, float] | None = None
    nominal_params: Mapping[str, float] | None = None
    x0: tuple[float, ...] = ()
    z0: tuple[float, ...] = ()
    noise: MeasurementNoise | None = None
    newton_start: tuple[float, ...] | None = None
    fault: object = None
    #: sampling period (0: continuous time; > 0: the Euler-discrete controller, module doc)
    Ts: float = 0.0
    _eng: ClosedLoop = field(init=False, repr=False, compare=False, default=None)

    RECORD = ("y", "y_meas", "yr", "u", "u_unlimited", "S_o", "S_c")

    def __post_init__(self):
        from adaptctl.symbolic.affine import AffineModel

        m = self.model
        if not isinstance(m, AffineModel):
            raise ParameterError(f"model must be an AffineModel, got {type(m).__name__}")
        n, rho = m.n, m.relative_degree  # DesignError if undefined
        m.jacobian_det  # DesignError if not observable
        d = self.design
        if getattr(self.reference, "max_derivative", -1) < n:
            raise ParameterError("the reference must provide y_r up to y_r^(n)")
        true = self._values(self.true_params, "true_params")
        nom = self._values(self.nominal_params, "nominal_params")
        kern = m.kernels(measured_in_inverse=d.measured_in_inverse,
                         newton_start=self.newton_start)
        from adaptctl.components.fault import ActuatorFault

        if self.fault is not None and not isinstance(self.fault, ActuatorFault):
            raise ParameterError(f"fault must be an ActuatorFault, got {type(self.fault).__name__}")
        plant = Plant(states=m.state_names, params=true, rhs=kern.rhs, output=kern.output,
                      output_derivatives=kern.T_of_x, x0=tuple(self.x0) if len(self.x0) else (),
                      description=m.description,
                      input="u" if self.fault is None else "u_applied")
        b = d.b if len(d.b) else default_b(n)
        Gamma = observer_gamma(b, d.sigma)
        Theta = theta_gains(n, d.theta, d.theta_1)
        common = dict(k_o=d.k_o, lam=(d.lam_o,) * n, vartheta=(d.vartheta_o,) * n,
                      mode=d.observer_mode, z0=tuple(self.z0),
                      newton=kern.inverse_mode == "newton")
        if d.fault_observer:
            from adaptctl.components.fault_observer import FaultSlidingObserver

            _check_output_injection(m)
            obs = FaultSlidingObserver(kern.psi, nom, tuple(Gamma), tuple(-Theta),
                                       b=tuple(b), gamma_pi=d.gamma_pi, pi_box=tuple(d.pi_box),
                                       delta_pi=d.delta_pi, **common)
        else:
            obs = SlidingObserver(kern.psi, nom, tuple(Gamma), tuple(-Theta), **common)
        xi = d.xi if len(d.xi) or rho == 1 else tuple(
            float(c) for c in np.polynomial.polynomial.polypow([10.0, 1.0], rho - 1)[:-1])
        ctrl = SlidingController(rho, tuple(xi), d.phi, d.k_c, d.eta0, d.lam_c, d.vartheta_c,
                                 d.u_max, d.controller_adaptive, d.controller_relay)
        noise = self.noise if self.noise is not None else MeasurementNoise()
        from adaptctl.components.sampled import Sampler, check_period

        Ts = check_period(self.Ts)
        object.__setattr__(self, "Ts", Ts)
        from adaptctl.components.monitor import SlidingMargin

        comps, period = (plant, self.reference, noise, obs, ctrl), None
        if n >= 2:  # (21) needs z_2
            comps = comps + (SlidingMargin(),)
        if self.fault is not None:
            comps = comps + (self.fault,)
        context = {"n": n, "m": 0}
        if Ts > 0:
            from adaptctl.sim.euler import euler_sampled

            sampler = Sampler(Ts)
            comps = euler_sampled(comps, ("observer", "controller"), context) + (sampler,)
            period = sampler.period
        if Ts > 0 and d.fault_observer:
            raise ParameterError("the fault observer has no sampled-data form yet",
                                 hint="run it with Ts = 0")
        record = self.RECORD + (("sliding_margin",) if n >= 2 else ()) \
            + (("pi_hat", "beta") if d.fault_observer else ()) \
            + (("pi_true",) if self.fault is not None else ())
        eng = ClosedLoop(comps, feedback="output", context=context, record=record,
                         period=period)
        object.__setattr__(self, "_eng", eng)
        object.__setattr__(self, "rho", rho)
        object.__setattr__(self, "Gamma", Gamma)
        object.__setattr__(self, "Theta", Theta)
        object.__setattr__(self, "inverse_mode", kern.inverse_mode)

    def _values(self, given, what) -> dict:
        v = dict(self.model.params)
        for k, x in (given or {}).items():
            if k not in v:
                raise ParameterError(f"{what}: unknown model parameter {k!r}",
                                     hint="parameters: " + ", ".join(v))
            v[k] = float(x)
        return v

    @property
    def engine(self) -> ClosedLoop:
        return self._eng

    def sampled(self, Ts: float, discrete_law: bool = True) -> SlidingLoop:
        """The same loop with the Euler-discrete controller at period ``Ts`` (module
        docstring); ``discrete_law`` is accepted for the scenarios' interface: the sampled
        sliding controller is always fully discrete."""
        from dataclasses import replace

        return replace(self, Ts=Ts)

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._eng, name)

    def summary_reductions(self, t_final: float, last: float = 10.0,
                           band: float = SETTLING_BAND) -> tuple[Reduction, ...]:
        """The tracking metrics of :func:`adaptctl.sim.recording.tracking_reductions`, with
        the peaks of the observer's ``z_hat`` (the chattering measure needs the recorded
        trajectory: :mod:`adaptctl.analysis.chattering`)."""
        return tracking_reductions(self, t_final, last, band, observer="z_hat.")
