"""Your own plant on the approximation-based designs, from Python, given once.

Seshagiri-Khalil on a Van der Pol oscillator written as SymPy text, and Farrell-Polycarpou
on the same plant written as plain Python functions of the state vector. Each call returns
a Scenario (``.run``, ``.build``, sweeps) built by the same code as the built-in
``seshagiri-khalil`` and ``farrell-polycarpou`` scenarios.

    python examples/own_plant_approximation.py
"""

import math

import numpy as np

from adaptctl.scenarios.approximation import farrell_polycarpou, seshagiri_khalil


# the plant as Python functions: module level, math/numpy operations numba compiles
def F(x):
    return -x[0] + 1.0 * (1.0 - x[0] ** 2) * x[1]


def G(x):
    return 1.0 + 0.2 * math.cos(x[0])


def F0(x):  # the designer's model: the spring only
    return -x[0]


def G0(x):
    return 1.0


def main(T: float = 20.0) -> None:
    sk = seshagiri_khalil("-x1 + mu*(1 - x1**2)*x2", "1 + k*cos(x1)", n=2,
                          params={"mu": 1.0, "k": 0.2}, nominal={"mu": 0.6, "k": 0.0},
                          description="Van der Pol oscillator", approximator="spline", N=36,
                          T=T)
    res, setup, _ = sk.run(feedback="output")
    last = res.t >= res.t[-1] - 10.0
    e = np.hypot(res.signal("e.1"), res.signal("e.2"))
    print(f"seshagiri-khalil: designed bound b = {setup.design['ultimate_bound']:g}, "
          f"max ||e|| over the last 10 s = {e[last].max():.3g} (eps = "
          f"{setup.design['eps']:.3g})")

    fp = farrell_polycarpou(F, G, F0=F0, G0=G0, n=2, description="Van der Pol oscillator",
                            N=49, T=T)
    res, setup, _ = fp.run(feedback="state")
    last = res.t >= res.t[-1] - 10.0
    e = np.hypot(res.signal("e.1"), res.signal("e.2"))
    print(f"farrell-polycarpou: max ||e|| over the last 10 s = {e[last].max():.3g}, "
          f"g_hat = {res.signal('theta_hat.g')[-1]:.3g}")


if __name__ == "__main__":
    main()
