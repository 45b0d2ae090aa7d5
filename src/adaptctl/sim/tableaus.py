"""Integration methods as data, integrated by one compiled driver.

Two families, each a tableau of coefficients (the driver, ``sim/_driver.py``, owns the
stepping):

* explicit Runge-Kutta methods (:class:`ButcherTableau`): classical RK4, fixed step, and the
  Dormand-Prince 5(4) pair, adaptive;
* linearly implicit Rosenbrock methods (:class:`RosenbrockTableau`): Hairer and Wanner's
  Rodas4, a stiffly accurate, L-stable 4(3) pair, and Steinebach's Rodas5P (BIT Numer.
  Math. 63, 27, 2023), a stiffly accurate, L-stable 5(4) pair, both adaptive; their cost
  does not grow as a high-gain observer's eps shrinks (the observer poles roots(alpha)/eps
  are stiff modes that the linear solve with ``I / (h gamma) - J`` damps instead of
  resolving).

Both carry a dense-output matrix ``P`` of the same shape convention (as scipy's ``RK45.P``):
between ``t`` and ``t + h`` the solution is

    x(t + theta h) = x + sum_s kappa_s sum_q P[s, q] theta^(q + 1),

with ``kappa_s = h k_s`` (explicit: ``k_s`` stage derivatives, the last one the FSAL
derivative at the new point) or ``kappa_s = k_s`` (Rosenbrock: the stage increments, which
already carry ``h``).

Rosenbrock stages (Hairer and Wanner's transformed form, as in their code ``rodas.f``):

    (I / (h gamma) - J) k_i = f(t + c_i h, x + sum_{j<i} A_ij k_j)
                              + sum_{j<i} (G_ij / h) k_j + h d_i df/dt(t, x),
    x_new = x + sum_i m_i k_i,        err = sum_i e_i k_i,

with ``J = df/dx(t, x)``. The driver forms ``J`` and ``df/dt`` by forward differences in the
compiled loop (the loop's components are compiled kernels, not formulas, so no symbolic
Jacobian exists in general).

References
----------
Hairer, Norsett, Wanner, *Solving Ordinary Differential Equations I*, 2nd ed., Springer
1993: classical RK4 (Table 1.2 of II.1), Dormand-Prince 5(4) (Table 5.2 of II.5).
Hairer, Wanner, *Solving Ordinary Differential Equations II*, 2nd ed., Springer 1996:
Rosenbrock methods (IV.7), Rodas4 (Table 7.2 and the code ``rodas.f``, coefficient set
``METH = 1``, with its dense output of order 3).
SciPy ``scipy.integrate.RK45``: the dense-output matrix ``P`` of Dormand-Prince.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from adaptctl.sim._driver import (  # the driver codes (Method.kind), re-exported
    ADAPTIVE_EXPLICIT,
    ADAPTIVE_ROSENBROCK,
    FIXED_EXPLICIT,
    FIXED_ROSENBROCK,
)

def pi_exponents(tab) -> tuple[float, float]:
    """The PI step-size controller's exponents ``(a, b)`` for ``tab``: a step is accepted
    with the factor ``0.9 err^-a errold^b`` (Hairer, Norsett, Wanner I, II.4; Hairer-Wanner
    II, IV.2), ``a = 1/k - 0.75 beta``, ``b = beta = 0.04`` as in Hairer's dopri5.f, with
    ``k`` the error estimator's order + 1.

    Measured on Example 1 (a, c unknown, 50 s): against the former I controller, dopri5 at
    rtol 1e-6 rejects 308 steps instead of 504; against Gustafsson's ``0.7/k, 0.4/k``,
    Rodas4 needs 17 % and dopri5 at rtol 1e-8 11 % fewer evaluations (Gustafsson's is 13 %
    cheaper for dopri5 only where the step is stability-limited, eps = 1e-3, where Rodas4
    is the method to use).
    """
    k = float(tab.error_estimator_order + 1)
    return 1.0 / k - 0.75 * 0.04, 0.04




def _check_P(name, P, stages):
    if P is not None and (P.ndim != 2 or P.shape[0] != stages):
        raise ValueError(f"{name}: dense-output matrix P must have shape ({stages}, q)")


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
        exponents are ``0.7 / k`` and ``0.4 / k`` with ``k = error_estimator_order + 1``.
    fsal : bool
        First-same-as-last: the last stage is the derivative at the new point.
    P : ndarray, shape (s, q) or None
        Dense-output matrix (see the module docstring); adaptive methods need it.
    dense_order : int
        Order of the dense output (the interpolant's local error is O(h^(dense_order+1))).
    """

    name: str
    A: np.ndarray
    b: np.ndarray
    c: np.ndarray
    e: np.ndarray | None
    order: int
    fsal: bool = False
    P: np.ndarray | None = None
    error_estimator_order: int | None = None
    dense_order: int = 0
    family: str = field(default="explicit", init=False)

    def __post_init__(self):
        if self.e is not None and (self.P is None or not self.fsal):
            raise ValueError(f"{self.name}: adaptive tableaus need FSAL and a dense-output matrix")
        if self.e is not None and self.error_estimator_order is None:
            raise ValueError(f"{self.name}: adaptive tableaus need error_estimator_order")
        _check_P(self.name, self.P, self.stages)
        if self.fsal and not (np.array_equal(self.A[-1], self.b) and self.c[-1] == 1.0):
            # the driver takes the last stage's point as the new solution
            raise ValueError(f"{self.name}: FSAL needs A[-1] == b and c[-1] == 1")

    @property
    def adaptive(self) -> bool:
        return self.e is not None

    @property
    def stages(self) -> int:
        return self.b.size

    @property
    def kind(self) -> int:
        return ADAPTIVE_EXPLICIT if self.adaptive else FIXED_EXPLICIT


@dataclass(frozen=True)
class RosenbrockTableau:
    """A Rosenbrock (linearly implicit Runge-Kutta) method in Hairer-Wanner's transformed
    form (module docstring).

    Attributes
    ----------
    name : str
    A : ndarray, shape (s, s)
        Strictly lower-triangular: where the stages evaluate ``f``.
    G : ndarray, shape (s, s)
        Strictly lower-triangular: the stage couplings ``G_ij / h`` (``C_ij`` in ``rodas.f``).
    gamma : float
        The diagonal: every stage solves with ``I / (h gamma) - J``.
    c : ndarray, shape (s,)
        Nodes (``sum_j alpha_ij``).
    d : ndarray, shape (s,)
        Weights of the time derivative ``df/dt`` (non-autonomous problems).
    m : ndarray, shape (s,)
        Weights of the new solution.
    e : ndarray, shape (s,)
        Weights of the error estimate.
    P : ndarray, shape (s, q)
        Dense-output matrix (module docstring).
    order, error_estimator_order, dense_order : int
    """

    name: str
    A: np.ndarray
    G: np.ndarray
    gamma: float
    c: np.ndarray
    d: np.ndarray
    m: np.ndarray
    e: np.ndarray
    P: np.ndarray
    order: int
    error_estimator_order: int
    dense_order: int
    family: str = field(default="rosenbrock", init=False)

    def __post_init__(self):
        s = self.m.size
        for nm in ("A", "G"):
            M = getattr(self, nm)
            if M.shape != (s, s) or np.any(np.triu(M) != 0):
                raise ValueError(f"{self.name}: {nm} must be strictly lower triangular ({s}x{s})")
        _check_P(self.name, self.P, s)

    adaptive = True
    fsal = False

    @property
    def stages(self) -> int:
        return self.m.size

    @property
    def b(self) -> np.ndarray:  # the driver's "propagated weights" slot
        return self.m

    @property
    def kind(self) -> int:
        return ADAPTIVE_ROSENBROCK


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
    # scipy.integrate.RK45.P (Shampine's 4th-order continuous extension)
    P=np.array([
        [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
        [0, 0, 0, 0],
        [0, 131558114200 / 32700410799, -68118460800 / 10900136933,
         87487479700 / 32700410799],
        [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
        [0, 127303824393 / 49829197408, -318862633887 / 49829197408,
         701980252875 / 199316789632],
        [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
        [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423]]),
    dense_order=4,
)


def _rodas4() -> RosenbrockTableau:
    # Hairer & Wanner's rodas.f, METH = 1 (the coefficients as printed there, 16 digits)
    s = 6
    A = np.zeros((s, s))
    A[1, 0] = 1.544
    A[2, :2] = [0.9466785280815826, 0.2557011698983284]
    A[3, :3] = [3.314825187068521, 2.896124015972201, 0.9986419139977817]
    A[4, :4] = [1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950]
    A[5, :5] = [*A[4, :4], 1.0]  # stage 6 evaluates at the stage-5 solution x + a5 k + k5
    G = np.zeros((s, s))
    G[1, 0] = -5.6688
    G[2, :2] = [-2.430093356833875, -0.2063599157091915]
    G[3, :3] = [-0.1073529058151375, -9.594562251023355, -20.47028614809616]
    G[4, :4] = [7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160]
    G[5, :5] = [8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136,
                -6.058818238834054]
    m = np.array([*A[4, :4], 1.0, 1.0])  # stiffly accurate: x_new is the last stage's point
    e = np.array([0, 0, 0, 0, 0, 1.0])
    # dense output x(theta) = (1-theta) x + theta (x_new + (1-theta)(H1 k + theta H2 k)),
    # rewritten in powers of theta: P[:, 0] = m + H1, P[:, 1] = H2 - H1, P[:, 2] = -H2
    H1 = np.array([10.12623508344586, -7.487995877610167, -34.80091861555747,
                   -7.992771707568823, 1.025137723295662, 0.0])
    H2 = np.array([-0.6762803392801253, 6.087714651680015, 16.43084320892478,
                   24.76722511418386, -6.594389125716872, 0.0])
    P = np.ascontiguousarray(np.stack([m + H1, H2 - H1, -H2], axis=1))
    return RosenbrockTableau(
        name="rodas4", A=A, G=G, gamma=0.25, c=np.array([0, 0.386, 0.21, 0.63, 1.0, 1.0]),
        d=np.array([0.25, -0.1043, 0.1035, -0.03620000000000023, 0.0, 0.0]), m=m, e=e, P=P, order=4,
        error_estimator_order=3, dense_order=3)


RODAS4 = _rodas4()


def _rodas5p() -> RosenbrockTableau:
    # Steinebach, "Construction of Rosenbrock-Wanner method Rodas5P and numerical
    # benchmarks within the Julia Differential Equations package", BIT Numer. Math. 63, 27
    # (2023): order 5 (embedded 4), L-stable, stiffly accurate, 8 stages; the coefficients
    # in the transformed form of Hairer and Wanner (as rodas.f), 17 digits as published
    s = 8
    A = np.zeros((s, s))
    A[1, 0] = 3.0
    A[2, :2] = [2.849394379747939, 0.45842242204463923]
    A[3, :3] = [-6.954028509809101, 2.489845061869568, -10.358996098473584]
    A[4, :4] = [2.8029986275628964, 0.5072464736228206, -0.3988312541770524,
                -0.04721187230404641]
    A[5, :5] = [-7.502846399306121, 2.561846144803919, -11.627539656261098,
                -0.18268767659942256, 0.030198172008377946]
    A[6, :6] = [*A[5, :5], 1.0]  # stages 7 and 8 evaluate at the previous stage's solution
    A[7, :7] = [*A[6, :6], 1.0]
    G = np.zeros((s, s))
    G[1, 0] = -14.155112264123755
    G[2, :2] = [-17.97296035885952, -2.859693295451294]
    G[3, :3] = [147.12150275711716, -1.41221402718213, 71.68940251302358]
    G[4, :4] = [165.43517024871676, -0.4592823456491126, 42.90938336958603, -5.961986721573306]
    G[5, :5] = [24.854864614690072, -3.0009227002832186, 47.4931110020768, 5.5814197821558125,
                -0.6610691825249471]
    G[6, :6] = [30.91273214028599, -3.1208243349937974, 77.79954646070892, 34.28646028294783,
                -19.097331116725623, -28.087943162872662]
    G[7, :7] = [37.80277123390563, -3.2571969029072276, 112.26918849496327, 66.9347231244047,
                -40.06618937091002, -54.66780262877968, -9.48861652309627]
    m = np.array([*A[7, :7], 1.0])  # stiffly accurate
    e = np.zeros(s)
    e[-1] = 1.0
    # dense output (order 4): x(theta) = (1-theta) x + theta (x_new + (1-theta)(H2 k +
    # theta H3 k + theta^2 H4 k)), in powers of theta as for rodas4
    H2 = np.array([25.948786856663858, -2.5579724845846235, 10.433815404888879,
                   -2.3679251022685204, 0.524948541321073, 1.1241088310450404,
                   0.4272876194431874, -0.17202221070155493])
    H3 = np.array([-9.91568850695171, -0.9689944594115154, 3.0438037242978453,
                   -24.495224566215796, 20.176138334709044, 15.98066361424651,
                   -6.789040303419874, -6.710236069923372])
    H4 = np.array([11.419903575922262, 2.8879645146136994, 72.92137995996029,
                   80.12511834622643, -52.072871366152654, -59.78993625266729,
                   -0.15582684282751913, 4.883087185713722])
    P = np.ascontiguousarray(np.stack([m + H2, H3 - H2, H4 - H3, -H4], axis=1))
    c = np.array([0.0, 0.6358126895828704, 0.4095798393397535, 0.9769306725060716,
                  0.4288403609558664, 1.0, 1.0, 1.0])
    d = np.array([0.21193756319429014, -0.42387512638858027, -0.3384627126235924,
                  1.8046452872882734, 2.325825639765069, 0.0, 0.0, 0.0])
    return RosenbrockTableau(
        name="rodas5p", A=A, G=G, gamma=0.21193756319429014, c=c, d=d, m=m, e=e, P=P,
        order=5, error_estimator_order=4, dense_order=4)


RODAS5P = _rodas5p()

METHODS = {t.name: t for t in (RK4, DOPRI5, RODAS4, RODAS5P)}
