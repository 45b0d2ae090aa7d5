"""A pendulum driven by a torque motor, with friction and gravity the controller does not know
(the plant of the ``farrell-polycarpou`` and ``seshagiri-khalil`` scenarios).

This plant is not in the documents. It was chosen here [G] to show approximation-based
control (Khalil, *High-Gain Observers in Nonlinear Feedback Control*, Lecture 4, slides
48-61) on a genuinely unknown nonlinearity. The slides give no example.

Plant, in the normal form of slides 49 and 53 (``n = 2``, ``m = 0``, ``y = x_1``, the angle)::

    x_1' = x_2
    x_2' = F(x) + G u,   F(x) = -(g/l) sin x_1 - b x_2 - c tanh(x_2 / v_s),  G = 1/(m l^2)

The true values are ``g/l = 9.81`` (l = 1 m), viscous friction ``b = 0.5`` and Coulomb-like
friction ``c = 1`` smoothed over ``v_s = 0.5`` rad/s, ``m l^2 = 1`` (so ``G = 1``). The
designer's nominal model has no friction and a wrong length and inertia (``l_0 = 1.1`` m,
``m_0 l_0^2 = 1.452``)::

    F_nom(x) = -(9.81 / 1.1) sin x_1,   G_nom = 1 / 1.452 = 0.689

- Farrell-Polycarpou (slide 49) uses ``f_0 = F_nom`` and ``g_0 = G_nom`` as the known parts.
  It approximates ``f = F - f_0`` (the friction and the gravity mismatch) and ``g = G - g_0``.
- Seshagiri-Khalil (slide 55) approximates all of ``F`` and ``G``. Its weights start from the
  nominal model's fit, and the projection set is centred there (docs/approximation-control.md).
"""

from __future__ import annotations

import math

import numpy as np

from adaptctl._jit import kernel

#: true plant parameters (names of the plant's loop parameters ``plant.<name>``)
TRUE = {"g_over_l": 9.81, "b": 0.5, "c": 1.0, "v_s": 0.5, "G": 1.0}
#: the designer's nominal model: gravity of a 1.1 m pendulum, no friction, inertia 1.452
NOMINAL = {"g_over_l": 9.81 / 1.1, "b": 0.0, "c": 0.0, "v_s": 0.5, "G": 1.0 / 1.452}
PARAM_NAMES = tuple(TRUE)


@kernel
def pendulum_F(x, p):
    """``F(x)`` with ``p = [g/l, b, c, v_s, G]``."""
    return -p[0] * math.sin(x[0]) - p[1] * x[1] - p[2] * math.tanh(x[1] / p[3])


@kernel
def pendulum_G(x, p):
    """``G`` (a constant here)."""
    return p[4]


def F_numpy(X, params=None) -> np.ndarray:
    """``F`` at many points, ``X`` shape (M, 2) -> shape (M,) (for offline fits and tests)."""
    p = TRUE if params is None else params
    X = np.asarray(X, dtype=float)
    return (-p["g_over_l"] * np.sin(X[:, 0]) - p["b"] * X[:, 1]
            - p["c"] * np.tanh(X[:, 1] / p["v_s"]))


def F_nominal(X) -> np.ndarray:
    """The nominal model's ``F`` (no friction, ``l_0 = 1.1`` m), shape (M,)."""
    return F_numpy(X, NOMINAL)


def f_unknown(X) -> np.ndarray:
    """Farrell-Polycarpou's unknown part ``f = F - f_0`` with ``f_0 = F_nom``, shape (M,)."""
    return F_numpy(X) - F_nominal(X)
