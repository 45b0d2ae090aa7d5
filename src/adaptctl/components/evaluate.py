"""Vectorised evaluation of a model's and a controller's kernels over many points.

The design tools (saturation levels, zero-dynamics bounds, the regressor along the
reference) evaluate ``f0``, ``f``, ``psi`` and ``phi`` at 10^5 points or more. Calling the
kernels from a Python loop costs about 1 us per call; these generated loops call the very
kernels the simulation uses (so the design and the simulation cannot disagree) at
compiled speed. Like the closed loop, they are generated modules, cached on disk.
"""

from __future__ import annotations

import numpy as np

from adaptctl.sim.kernels import kernel_ref
from adaptctl.components.controller import output_slices
from adaptctl.errors import ParameterError
from adaptctl.sim import codegen

_BODY = '''
@njit(cache=True, error_model='numpy')
def _model_batch(X, Z, pm, F0, F):
    for k in range(X.shape[0]):
        F0[k] = mdl_f0(X[k], Z[k], pm)
        mdl_f(X[k], Z[k], pm, F[k])


@njit(cache=True, error_model='numpy')
def _control_batch(E, Z, YR, TH, pm, pk, out):
    n = E.shape[1]
    X = np.empty(n)
    fv = np.empty(TH.shape[1])
    for k in range(E.shape[0]):
        for i in range(n):
            X[i] = E[k, i] + YR[k, i]
        f0v = mdl_f0(X, Z[k], pm)
        mdl_f(X, Z[k], pm, fv)
        ctl(E[k], YR[k], TH[k], f0v, fv, pk, out[k])
'''

# a state-dependent gain (slide 7): the model's gain kernel, read by the controller as a signal
_BODY_GAIN = '''
@njit(cache=True, error_model='numpy')
def _gain_batch(X, Z, pm, G):
    for k in range(X.shape[0]):
        mdl_gain(X[k], Z[k], pm, G[k])


@njit(cache=True, error_model='numpy')
def _control_batch(E, Z, YR, TH, pm, pk, out):
    n = E.shape[1]
    X = np.empty(n)
    fv = np.empty(TH.shape[1])
    gv = np.empty(TH.shape[1] + 1)
    for k in range(E.shape[0]):
        for i in range(n):
            X[i] = E[k, i] + YR[k, i]
        f0v = mdl_f0(X, Z[k], pm)
        mdl_f(X, Z[k], pm, fv)
        mdl_gain(X, Z[k], pm, gv)
        ctl(E[k], YR[k], TH[k], f0v, fv, gv, pk, out[k])
'''


def _module(model, controller=None):
    imp = {"mdl_f0": kernel_ref(model.f0), "mdl_f": kernel_ref(model.f)}
    imp["ctl"] = (kernel_ref(controller.control_kernel) if controller is not None
                  else imp["mdl_f0"])
    body = _BODY if controller is not None else _BODY.split("\n\n\n@njit")[0]
    if model.state_dependent_gain:
        imp["mdl_gain"] = kernel_ref(model.gain)
        body = _BODY.split("\n\n\n@njit")[0] + "\n\n" + (
            _BODY_GAIN if controller is not None else _BODY_GAIN.split("\n\n\n@njit")[0])
    return codegen.load_kernels(body, prefix="adaptctl_batch", imports=imp)


def _rows(a, width: int, what: str, N: int | None = None) -> np.ndarray:
    a = np.ascontiguousarray(np.asarray(a, dtype=float).reshape(-1, width) if width
                             else np.zeros((N or 0, 0)))
    if N is not None and a.shape[0] != N:
        raise ParameterError(f"{what} has {a.shape[0]} rows, expected {N}")
    return a


def model_values(model, X, Z=None) -> tuple[np.ndarray, np.ndarray]:
    """``f0`` and ``f`` of an :class:`~adaptctl.components.IOModel` at many points.

    Parameters
    ----------
    X : array_like, shape (N, n)
    Z : array_like, shape (N, m), optional when ``m = 0``

    Returns
    -------
    f0 : ndarray, shape (N,)
    f : ndarray, shape (N, p)
    """
    X = _rows(X, model.n, "X")
    N = X.shape[0]
    Z = _rows(Z if Z is not None else np.zeros((N, model.m)), model.m, "Z", N)
    F0 = np.empty(N)
    F = np.empty((N, model.p))
    _module(model)._model_batch(X, Z, model.param_vector(), F0, F)
    return F0, F


def gain_values(model, X, Z=None) -> np.ndarray:
    """``[g0(X, z), g(X, z)]`` of an :class:`~adaptctl.components.IOModel` at many points,
    shape (N, 1 + p); the constants repeated for a constant gain.

    Parameters
    ----------
    X : array_like, shape (N, n)
    Z : array_like, shape (N, m), optional when ``m = 0``
    """
    X = _rows(X, model.n, "X")
    N = X.shape[0]
    if not model.state_dependent_gain:
        return np.tile(np.concatenate([[model.g0], model.g]), (N, 1))
    Z = _rows(Z if Z is not None else np.zeros((N, model.m)), model.m, "Z", N)
    G = np.empty((N, 1 + model.p))
    _module(model)._gain_batch(X, Z, model.param_vector(), G)
    return G


def controller_values(controller, E, Z, YR, TH) -> np.ndarray:
    """``[psi, psi^s, phi (p), phi^s (p)]`` of a controller at many points, shape (N, 2 + 2p).

    Parameters
    ----------
    controller : CertaintyEquivalenceController
    E : shape (N, n) tracking errors; Z : shape (N, m); YR : shape (N, n + 1);
    TH : shape (N, p) estimates.
    """
    m = controller.model
    E = _rows(E, m.n, "E")
    N = E.shape[0]
    Z = _rows(Z, m.m, "Z", N)
    YR = _rows(YR, m.n + 1, "YR", N)
    TH = _rows(TH, m.p, "TH", N)
    out = np.empty((N, output_slices(m.p)["phi_s"].stop))  # controller.OUTPUT_LAYOUT
    _module(m, controller)._control_batch(E, Z, YR, TH, m.param_vector(),
                                          controller.param_vector(), out)
    return out
