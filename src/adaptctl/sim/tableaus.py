"""Explicit Runge-Kutta methods as data (Butcher tableaus), integrated by one compiled driver.

References
----------
Hairer, Norsett, Wanner, *Solving Ordinary Differential Equations I*, 2nd ed., Springer
1993: classical RK4 (Table 1.2 of II.1), Dormand-Prince 5(4) (Table 5.2 of II.5) and its
dense output (II.6; coefficients as in the authors' code dopri5.f).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ButcherTableau:
    """An explicit Runge-Kutta method.

    Attributes
    ----------
    name : str
    A : ndarray, shape (s, s)
        Strictly lower-triangular stage matrix.
    b : ndarray, shape (s,)
        Weights of the propagated solution.
    c : ndarray, shape (s,)
        Nodes.
    e : ndarray, shape (s,) or None
        ``b - b_hat``, the weights of the embedded error estimate (adaptive methods).
    order : int
        Order of the propagated solution.
    error_estimator_order : int, optional
        Order of the embedded error estimate (adaptive methods); the step-size controller's
        exponent is ``-1 / (error_estimator_order + 1)`` (as in scipy's ``RungeKutta``).
    fsal : bool
        First-same-as-last: the last stage is the derivative at the new point.
    d : ndarray, shape (s,) or None
        Dense-output weights (Hairer's ``rcont5`` coefficients): with ``fsal`` they give
        the 4th-order continuous extension the driver uses to fill save points between
        steps. Adaptive methods must provide them.
    """

    name: str
    A: np.ndarray
    b: np.ndarray
    c: np.ndarray
    e: np.ndarray | None
    order: int
    fsal: bool = False
    d: np.ndarray | None = None
    error_estimator_order: int | None = None

    def __post_init__(self):
        if self.e is not None and (self.d is None or not self.fsal):
            raise ValueError(f"{self.name}: adaptive tableaus need FSAL and dense-output weights")
        if self.e is not None and self.error_estimator_order is None:
            raise ValueError(f"{self.name}: adaptive tableaus need error_estimator_order")

    @property
    def adaptive(self) -> bool:
        return self.e is not None

    @property
    def stages(self) -> int:
        return self.b.size


RK4 = ButcherTableau(
    name="rk4",
    A=np.array([[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1.0, 0]], dtype=float),
    b=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
    c=np.array([0.0, 0.5, 0.5, 1.0]),
    e=None,
    order=4,
)

_dp_A = np.zeros((7, 7))
_dp_A[1, :1] = [1 / 5]
_dp_A[2, :2] = [3 / 40, 9 / 40]
_dp_A[3, :3] = [44 / 45, -56 / 15, 32 / 9]
_dp_A[4, :4] = [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729]
_dp_A[5, :5] = [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]
_dp_A[6, :6] = [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]
_dp_b = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0])
_dp_bhat = np.array([5179 / 57600, 0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100,
                     1 / 40])

DOPRI5 = ButcherTableau(
    name="dopri5",
    A=_dp_A,
    b=_dp_b,
    c=np.array([0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1]),
    e=_dp_b - _dp_bhat,
    order=5,
    error_estimator_order=4,
    fsal=True,
    # Hairer's dopri5.f, CONTD5 (dense output of order 4)
    d=np.array([-12715105075 / 11282082432, 0, 87487479700 / 32700410799,
                -10690763975 / 1880347072, 701980252875 / 199316789632,
                -1453857185 / 822651844, 69997945 / 29380423]),
)

METHODS = {t.name: t for t in (RK4, DOPRI5)}
