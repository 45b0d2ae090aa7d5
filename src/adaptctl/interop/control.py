"""python-control interop: adaptctl loops as ``control.NonlinearIOSystem``, tf/ss as components.

Exports (python-control >= 0.10, ``pip install adaptctl[control]``):

- :func:`to_iosys`: a closed loop (e.g. Khalil's loop of Lecture 4, slides 9-21) as a
  ``NonlinearIOSystem`` whose states are the loop's states, in the loop's order and with
  its names, whose outputs are signals of the loop (``y``, ``u``, ``yr``, ...) and whose
  inputs, if any, are loop parameters driven from outside (e.g. the constant command of a
  :class:`~adaptctl.components.ConstantCommand`, ``reference.cmd.value``).
- :func:`controller_iosys`: the output-feedback controller alone (reference, observer,
  control law and adaptive law; Lecture 4, slides 13-21), input the measurement ``y``,
  output ``u``; :func:`controller_loop` is the adaptctl loop behind it. It can be
  ``control.interconnect``-ed with a plant of the user's by the names ``y`` and ``u``.
- :func:`reference_from_tf`: a reference model ``G_m(s)`` (slides 3, 26) from a transfer
  function or state-space system, giving ``Y_R = (y_r, ..., y_r^(rho))``.
- :func:`plant_from_tf`: a strictly proper linear plant as an adaptctl
  :class:`~adaptctl.components.LinearPlant` (with its true output derivatives for the
  explicit state-feedback mode).

The update and output functions evaluate adaptctl's compiled vector field (every call of
the compiled glue of :class:`~adaptctl.sim.ClosedLoop`, ``CompiledLoop.eval_at``), not a Python transcription: one call of
python-control's ``updfcn`` is one call of the compiled glue plus a few array copies.
External inputs are :class:`~adaptctl.components.ExternalInput` parameters written before
each evaluation. Parameters given to python-control (``params={"observer.eps": 0.02}``)
are adaptctl parameter names.

Limits: sampled-data loops (``Ts > 0``) are refused (their updates run at the sampling
instants inside adaptctl's driver, which python-control's solver does not have); seeded
measurement noise is held piecewise constant and is integrated correctly only by
adaptctl's driver (it stops steps on the hold instants), so export noise-free loops.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from adaptctl.errors import ParameterError

_HINT = "pip install adaptctl[control]  (python-control >= 0.10)"

#: Component kinds dropped to leave the controller alone: the plant and what acts on it or
#: reads its true state.
_NOT_CONTROLLER = ("plant", "disturbance", "monitor")


def _control():
    """The ``control`` module, or a ParameterError naming the extra that installs it."""
    try:
        import control
    except ImportError:
        raise ParameterError("python-control is not installed; adaptctl.interop.control "
                             "needs it", hint=_HINT) from None
    try:
        major, minor = (int(v) for v in control.__version__.split(".")[:2])
    except ValueError:
        major, minor = 0, 10
    if (major, minor) < (0, 10):
        raise ParameterError(f"python-control {control.__version__} is too old; "
                             "adaptctl.interop.control needs >= 0.10", hint=_HINT)
    return control


def _engine(loop):
    from adaptctl.sim.closed_loop import ClosedLoop

    eng = getattr(loop, "engine", loop)
    if not isinstance(eng, ClosedLoop):
        raise ParameterError(f"expected a closed loop (ClosedLoop or an assembly such as "
                             f"KhalilLoop), got {type(loop).__name__}")
    if eng.sampled:
        raise ParameterError("a sampled-data loop (Ts > 0) cannot be exported: its sample "
                             "updates run inside adaptctl's driver",
                             hint="export the continuous-time loop (Ts = 0)")
    return eng


def _param_array(eng, params) -> np.ndarray:
    if params is None:
        return eng.param_vector()
    if isinstance(params, Mapping):
        return eng.params(**params)
    return eng.check_params(params).copy()


class _VectorField:
    """``updfcn`` / ``outfcn`` of python-control over a compiled adaptctl loop.

    Parameters
    ----------
    eng : ClosedLoop
    params : ndarray, shape (np,)
        The base parameter array.
    inputs : sequence of str
        Parameter names written from the input vector ``u`` (in order) at every call.
    outputs : sequence of str
        State or signal labels returned by ``outfcn``.
    """

    def __init__(self, eng, params: np.ndarray, inputs: Sequence[str],
                 outputs: Sequence[str]):
        self.eng = eng
        self.mod = eng.compile()
        self.base = np.array(params, dtype=float)
        self.iu = np.array([eng.param_index(n) for n in inputs], dtype=np.int64)
        self.cols = np.array([eng.column(lab) for lab in outputs], dtype=np.int64)
        self.nx, self.nsig = eng.nx, max(eng.nsig, 1)
        self._key, self._over = None, None

    def _params(self, u, params) -> np.ndarray:
        base = self.base
        if params:
            key = tuple(sorted((k, float(v)) for k, v in params.items()))
            if key != self._key:  # python-control passes the same dict at every call
                self._over, self._key = self.eng.params(self.base, **dict(key)), key
            base = self._over
        p = base.copy()
        if self.iu.size:
            p[self.iu] = np.asarray(u, dtype=float).ravel()
        return p

    def evaluate(self, t, x, u, params) -> tuple[np.ndarray, np.ndarray]:
        """``(dx, sig)`` of the compiled glue at ``(t, x)`` with inputs ``u``."""
        x = np.array(x, dtype=float).ravel()
        if x.size != self.nx:
            raise ParameterError(f"state has {x.size} entries, the loop has {self.nx}")
        sig = np.zeros(self.nsig)
        dx = self.mod.eval_at(float(t), x, self._params(u, params), sig)
        return dx, sig

    def updfcn(self, t, x, u, params=None):
        return self.evaluate(t, x, u, params)[0]

    def outfcn(self, t, x, u, params=None):
        _, sig = self.evaluate(t, x, u, params)
        return np.concatenate([np.asarray(x, dtype=float).ravel(), sig])[self.cols]


def _inputs(eng, inputs) -> dict[str, str]:
    if inputs is None:
        return {}
    if isinstance(inputs, str):
        inputs = (inputs,)
    if not isinstance(inputs, Mapping):
        inputs = {_signal_name(n): n for n in inputs}
    for alias, name in inputs.items():
        eng.param_index(name)  # a ParameterError naming the closest names
    return _checked_names(dict(inputs), "input")


def _outputs(eng, outputs, default) -> dict[str, str]:
    if outputs is None:
        outputs = tuple(s for s in default if s in eng.labels)
    elif isinstance(outputs, str):
        outputs = (outputs,)
    if not isinstance(outputs, Mapping):
        outputs = {_signal_name(lab): lab for lab in outputs}
    for lab in outputs.values():
        eng.column(lab)  # a ParameterError naming the closest labels
    return _checked_names(dict(outputs), "output")


def _signal_name(label: str) -> str:
    """python-control's name for an adaptctl label: ``'.'`` (not allowed there) -> ``'_'``."""
    return label.replace(".", "_")


def _checked_names(names: dict[str, str], what: str) -> dict[str, str]:
    for alias, target in names.items():
        if not isinstance(alias, str) or not alias or "." in alias:
            raise ParameterError(f"{what} name {alias!r} (for {target!r}) is not a valid "
                                 "python-control signal name ('.' is not allowed)",
                                 hint=f"map it: {{{_signal_name(str(alias))!r}: {target!r}}}")
    if len(set(names.values())) != len(names):
        raise ParameterError(f"an {what} is listed twice: {list(names.values())}")
    return names


def to_iosys(loop, *, outputs: Sequence[str] | None = None,
             inputs: Sequence[str] | Mapping[str, str] | None = None,
             params=None, name: str = "adaptctl"):
    """A closed loop as a ``control.NonlinearIOSystem`` over its compiled vector field.

    Parameters
    ----------
    loop : ClosedLoop or KhalilLoop (any assembly with an ``engine``)
        A continuous-time loop.
    outputs : sequence of str or mapping name -> label, optional
        State or signal labels (``loop.labels``); default those of ``("y", "u", "yr")``
        the loop has. python-control allows no ``'.'`` in signal names: a label's name is
        the label with ``'.'`` replaced by ``'_'`` (``"yr.d1"`` -> ``yr_d1``) unless a
        mapping names it.
    inputs : sequence of str or mapping name -> parameter, optional
        Loop parameters driven by the system's inputs (e.g. ``{"r":
        "reference.cmd.value"}`` for a :class:`~adaptctl.components.ConstantCommand`;
        a sequence names each by the parameter with ``'.'`` -> ``'_'``); default none
        (the reference is inside the loop).
    params : ndarray, shape (np,), or mapping, optional
        Base parameter values (default the loop's); python-control's own ``params=``
        arguments (adaptctl names) override them per call.
    name : str
        The system's name in python-control.

    Returns
    -------
    control.NonlinearIOSystem
        States ``loop.state_names`` (``x0 = loop.initial_state()``), inputs the keys of
        ``inputs``, outputs ``outputs``.

    Examples
    --------
    >>> sys = to_iosys(setup.loop)                                      # doctest: +SKIP
    >>> res = control.input_output_response(sys, T, 0, setup.loop.initial_state())  # doctest: +SKIP
    """
    ct = _control()
    eng = _engine(loop)
    ins = _inputs(eng, inputs)
    outs = _outputs(eng, outputs, ("y", "u", "yr"))
    vf = _VectorField(eng, _param_array(eng, params), tuple(ins.values()),
                      tuple(outs.values()))
    return ct.NonlinearIOSystem(vf.updfcn, vf.outfcn, inputs=list(ins), outputs=list(outs),
                                states=list(eng.state_names), name=name)


def controller_loop(loop, measured: Sequence[str] | None = None):
    """The controller of an output-feedback loop alone, reading ``measured`` from outside.

    The plant, the disturbance and the monitors are removed; an
    :class:`~adaptctl.components.ExternalInput` named ``input`` writes the measured signals
    (default: those the plants declare measured, ``y``) from the parameters ``input.y``.

    Parameters
    ----------
    loop : ClosedLoop or KhalilLoop
        An output-feedback, continuous-time loop.
    measured : sequence of str, optional

    Returns
    -------
    ClosedLoop
        States: the loop's states without the plant's (reference, observer, integrators,
        estimates), in the loop's order.
    """
    from adaptctl.components.linear import ExternalInput
    from adaptctl.sim.closed_loop import ClosedLoop

    eng = _engine(loop)
    if eng.feedback != "output":
        raise ParameterError("the controller alone exists in output feedback only (in "
                             "state feedback it reads the plant's true state)",
                             hint="build the loop with feedback='output'")
    plants = [c for c in eng.components if c.kind == "plant"]
    if measured is None:
        measured = tuple(s.name for c in plants for s in eng.declaration(c.name).signals
                         if s.measured)
    keep = tuple(c for c in eng.components if c.kind not in _NOT_CONTROLLER)
    try:
        return ClosedLoop((ExternalInput(tuple(measured)), *keep), feedback="output",
                          context=eng.context)
    except ParameterError as exc:
        raise ParameterError(f"the controller alone cannot be built: {exc}",
                             hint="the controller may read only the measured signals "
                             f"({', '.join(measured)}); pass measured=...") from None


def controller_iosys(loop, *, measured: Sequence[str] | None = None,
                     outputs: Sequence[str] = ("u",), params=None, name: str = "controller"):
    """The output-feedback controller as a ``NonlinearIOSystem``: input ``y``, output ``u``.

    Parameters
    ----------
    loop : ClosedLoop or KhalilLoop
    measured : sequence of str, optional
        The system's inputs, signals of the plant (default its measured ones, ``y``).
    outputs : sequence of str or mapping name -> label
        Labels of the controller loop (default ``u``), named as in :func:`to_iosys`.
    params : ndarray, shape (np,) of ``loop``, or mapping, optional
        Parameter values of the full loop; those of the controller's components are kept.
    name : str

    Returns
    -------
    control.NonlinearIOSystem
        States ``controller_loop(loop).state_names`` (initial state
        ``controller_loop(loop).initial_state()``).
    """
    ct = _control()
    eng = _engine(loop)
    ctrl = controller_loop(eng, measured)
    p_full = _param_array(eng, params)
    p = ctrl.param_vector()
    for i, n in enumerate(ctrl.param_names):
        if n in eng.param_names:
            p[i] = p_full[eng.param_index(n)]
    ins = ctrl.component("input").signals
    outs = _outputs(ctrl, outputs, ("u",))
    vf = _VectorField(ctrl, p, tuple(f"input.{s}" for s in ins), tuple(outs.values()))
    return ct.NonlinearIOSystem(vf.updfcn, vf.outfcn, inputs=list(ins), outputs=list(outs),
                                states=list(ctrl.state_names), name=name)


def _siso(sys, what: str):
    """``(A, B, C, D)`` of a continuous SISO python-control system, via scipy's tf2ss."""
    ct = _control()
    from scipy import signal

    if not isinstance(sys, (ct.TransferFunction, ct.StateSpace)):
        raise ParameterError(f"{what} must be a python-control TransferFunction or StateSpace, "
                             f"got {type(sys).__name__}", hint="e.g. control.tf([1], [1, 2, 1])")
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise ParameterError(f"{what} must be SISO, got {sys.ninputs} inputs and "
                             f"{sys.noutputs} outputs")
    if sys.isdtime(strict=True):
        raise ParameterError(f"{what} must be continuous-time (dt = 0), got dt = {sys.dt}")
    if isinstance(sys, ct.StateSpace):
        A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    else:
        num = np.trim_zeros(np.atleast_1d(np.asarray(sys.num[0][0], dtype=float)), "f")
        den = np.trim_zeros(np.atleast_1d(np.asarray(sys.den[0][0], dtype=float)), "f")
        if num.size == 0:
            raise ParameterError(f"{what} is zero")
        if num.size >= den.size:
            raise ParameterError(f"{what} is not strictly proper (numerator degree "
                                 f"{num.size - 1}, denominator degree {den.size - 1})")
        A, B, C, D = signal.tf2ss(num, den)  # controller canonical form
    if A.size == 0:
        raise ParameterError(f"{what} has no states")
    if np.any(np.abs(D) > 0):
        raise ParameterError(f"{what} has a direct feedthrough D = {D.ravel().tolist()}",
                             hint="a plant or reference model must be strictly proper")
    return A, B.ravel(), C.ravel(), D


def reference_from_tf(sys, command, x0: Sequence[float] = (), name: str = "reference"):
    """A reference model ``y_r = G_m(s) r`` from a python-control system (slides 3, 26).

    Parameters
    ----------
    sys : control.TransferFunction or control.StateSpace
        SISO, continuous, strictly proper and stable; its relative degree ``rho`` must be
        at least the controller's ``n`` (it provides ``y_r .. y_r^(rho)``).
    command : SineCommand, ConstantCommand or MultiSineCommand
        The command ``r(t)``.
    x0 : sequence of float, optional
        Initial state: ``(y_r, y_r', ...)`` for an all-pole transfer function, otherwise in
        the realisation's coordinates (scipy's controller canonical form; a StateSpace's own).
    name : str

    Returns
    -------
    LinearReferenceModel or StateSpaceReference
        :class:`~adaptctl.components.LinearReferenceModel` for ``b0 / den(s)`` given as a
        transfer function, :class:`~adaptctl.components.StateSpaceReference` otherwise.
    """
    from adaptctl.components import LinearReferenceModel
    from adaptctl.components.linear import StateSpaceReference

    ct = _control()
    if isinstance(sys, ct.TransferFunction):
        _siso(sys, "the reference model")  # the checks
        num = np.trim_zeros(np.atleast_1d(np.asarray(sys.num[0][0], dtype=float)), "f")
        den = np.trim_zeros(np.atleast_1d(np.asarray(sys.den[0][0], dtype=float)), "f")
        if num.size == 1:
            return LinearReferenceModel(tuple(den[1:] / den[0]), float(num[0] / den[0]),
                                        command, tuple(x0), name=name)
    A, B, C, _ = _siso(sys, "the reference model")
    return StateSpaceReference(A, B, C, command, tuple(x0), name=name)


def plant_from_tf(sys, x0: Sequence[float] = (), name: str = "plant"):
    """A strictly proper linear plant from a python-control system, as an adaptctl Plant.

    Parameters
    ----------
    sys : control.TransferFunction or control.StateSpace
        SISO, continuous, strictly proper. A transfer function is realised by
        ``scipy.signal.tf2ss`` (controller canonical form); a StateSpace keeps its own.
    x0 : sequence of float, optional
        Initial state in the realisation's coordinates (default 0).
    name : str

    Returns
    -------
    LinearPlant
        States ``plant.x1 ..``, parameters ``plant.A_i_j``, ``plant.B_i``, ``plant.C_i``,
        measured output ``y`` and the true derivatives ``Y`` for state feedback.
    """
    from adaptctl.components.linear import LinearPlant

    A, B, C, _ = _siso(sys, "the plant")
    return LinearPlant.from_matrices(A, B, C, x0=tuple(x0), name=name,
                                     description=f"linear plant from {type(sys).__name__}")
