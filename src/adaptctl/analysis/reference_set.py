"""The reference signal ``Y_R = (y_r, ..., y_r^(n))``: its trajectory and the set ``Y_R``.

Khalil, *High-Gain Observers in Nonlinear Feedback Control*, Lecture 4, slide 3: the
reference and its first ``n`` derivatives are bounded, ``Y_R(t) in Y_R`` for all
``t >= 0``, and the saturation levels (slides 14-16) are maxima over that set. A bound
taken over the simulated horizon only is too small for a longer run, and computing it by
integrating the reference over the horizon costs time that grows with the horizon
(17 s at T = 1500 for the flexible joint). The references of this library have closed
forms, which give the set for all ``t >= 0`` at a cost independent of any horizon:

- ``SinusoidReference``, ``MultiSineReference``: ``y_r = c + sum_j A_j sin(w_j t + phi_j)``,
  so ``|y_r^(k)| <= [k = 0] |c| + sum_j |A_j| |w_j|^k``, the exact supremum over
  ``t >= 0`` when the frequencies are rationally independent.
- ``LinearReferenceModel`` ``y^(q) + a_1 y^(q-1) + ... + a_q y = b0 r`` driven by a sine,
  multi-sine or constant command: with ``H(s) = b0 / (s^q + a_1 s^(q-1) + ... + a_q)``,
  ``Y_R(t) = Y_ss(t) + C e^(A t) d``. The steady state of ``r = A_j sin(w_j t + phi_j)``
  is ``y_ss^(k) = Im(A_j H(i w_j) (i w_j)^k e^(i (w_j t + phi_j)))``; ``A`` is the
  companion matrix of the model, ``d = x0 - x_ss(0)``, ``C = [I; -a_q ... -a_1]``. The
  bound is the larger of the sampled maximum over a transient window ``[0, t1]``
  (enlarged by ``margin`` for the values between samples) and the steady-state bound
  ``sum_j |A_j H(i w_j)| |w_j|^k`` plus what is left of the transient after ``t1``.
  ``t1`` is where the transient's guaranteed envelope has decayed by ``1e-6``: with
  ``(A + mu I)'P + P(A + mu I) = -I`` and ``mu`` half the decay rate of ``A``,
  ``|C_k e^(A t) d| <= sqrt(C_k P^-1 C_k') sqrt(d'Pd) e^(-mu t)``.

Any other reference is sampled over a given horizon, as before.
"""

from __future__ import annotations

import math

import numpy as np

from adaptctl.errors import DesignError

#: the transient window ends where its envelope has decayed by this factor
_TRANSIENT_DECAY = 1e-6
#: longest transient window sampled [s] (a reference model with a pole near 0)
_MAX_WINDOW = 5000.0


def _sinusoids(obj):
    """``(amplitudes, frequencies, phases, offset)`` of a (multi-)sine, or None."""
    if hasattr(obj, "amplitudes") and hasattr(obj, "frequencies"):
        k = len(obj.amplitudes)
        ph = tuple(obj.phases) if len(obj.phases) else (0.0,) * k
        return (np.asarray(obj.amplitudes, float), np.asarray(obj.frequencies, float),
                np.asarray(ph, float), float(obj.offset))
    if hasattr(obj, "amplitude") and hasattr(obj, "frequency"):
        return (np.array([float(obj.amplitude)]), np.array([float(obj.frequency)]),
                np.array([float(getattr(obj, "phase", 0.0))]), float(getattr(obj, "offset", 0.0)))
    if hasattr(obj, "value_"):  # ConstantCommand
        return np.zeros(0), np.zeros(0), np.zeros(0), float(obj.value_)
    return None


def _check_order(reference, n: int) -> None:
    top = getattr(reference, "max_derivative", n)
    if n > top:
        raise DesignError(f"this reference provides derivatives up to {top}, {n} requested",
                          hint="use a reference model of order >= n, or a sinusoid")


class _LinearModel:
    """Closed form of ``LinearReferenceModel`` under a (multi-)sine or constant command."""

    def __init__(self, reference, n: int):
        self.a = np.asarray(reference.den, float)
        q = self.a.size
        self.q, self.n = q, n
        self.b0 = float(reference.gain)
        amps, freqs, phases, offset = _sinusoids(reference.command)
        self.w = freqs
        # phasors of y_ss for each sinusoid: A_j H(i w_j) e^(i phi_j)
        H = self.b0 / np.polyval(np.concatenate([[1.0], self.a]), 1j * freqs)
        self.c = amps * H * np.exp(1j * phases)
        self.dc = offset * self.b0 / self.a[-1]   # a_q != 0: the model is Hurwitz
        self.A = np.zeros((q, q))
        self.A[:-1, 1:] = np.eye(q - 1)
        self.A[-1, :] = -self.a[::-1]
        # Y_R = C x for the derivatives 0..q (y^(q) = b0 r - a'x reversed, transient part)
        self.C = np.vstack([np.eye(q), -self.a[::-1][None, :]])[: n + 1]
        x_ss0 = self.steady(np.zeros(1), q - 1)[0]
        self.d = np.asarray(reference.x0, float) - x_ss0

    def steady(self, t: np.ndarray, kmax: int) -> np.ndarray:
        """``y_ss^(k)(t)`` for ``k = 0..kmax``, shape (N, kmax + 1)."""
        k = np.arange(kmax + 1)
        ph = np.exp(1j * np.outer(t, self.w))                         # (N, J)
        gains = self.c[None, :] * (1j * self.w[None, :]) ** k[:, None]  # (K, J)
        out = np.imag(ph @ gains.T)
        out[:, 0] += self.dc
        return out

    def steady_bound(self) -> np.ndarray:
        k = np.arange(self.n + 1)
        b = (np.abs(self.c)[None, :] * np.abs(self.w)[None, :] ** k[:, None]).sum(axis=1)
        b[0] += abs(self.dc)
        return b

    def transient(self, t: np.ndarray) -> np.ndarray:
        """``C e^(A t) d`` on a uniform grid ``t``, shape (N, n + 1)."""
        import scipy.linalg

        N = t.size
        dt = t[1] - t[0] if N > 1 else 0.0
        B = 256  # e^(A j dt) for j < B once, then block by block: N / B Python steps
        steps = np.empty((B, self.q, self.q))
        steps[0] = np.eye(self.q)
        E = scipy.linalg.expm(self.A * dt)
        for j in range(1, B):
            steps[j] = E @ steps[j - 1]
        EB = E @ steps[-1]
        X = np.empty((N, self.q))
        x = scipy.linalg.expm(self.A * t[0]) @ self.d
        for s in range(0, N, B):
            m = min(B, N - s)
            X[s:s + m] = steps[:m] @ x
            x = EB @ x
        return X @ self.C.T

    def envelope(self) -> tuple[float, np.ndarray]:
        """``(mu, e0)``: ``|C_k e^(A t) d| <= e0_k e^(-mu t)`` for all ``t >= 0``."""
        from adaptctl.design.lyapunov import lyapunov_P

        mu = 0.5 * float(-np.max(np.linalg.eigvals(self.A).real))
        P = lyapunov_P(self.A + mu * np.eye(self.q), np.eye(self.q))
        Pi = np.linalg.inv(P)
        e0 = np.sqrt(np.einsum("ki,ij,kj->k", self.C, Pi, self.C)) * math.sqrt(self.d @ P @ self.d)
        return mu, e0

    def trajectory(self, t: np.ndarray) -> np.ndarray:
        import scipy.linalg

        t = np.asarray(t, float)
        if t.size > 1 and np.allclose(np.diff(t), t[1] - t[0], rtol=1e-9, atol=0):
            tr = self.transient(t)
        else:
            tr = np.array([self.C @ (scipy.linalg.expm(self.A * tk) @ self.d) for tk in t])
        return self.steady(t, self.n) + tr


def _closed_form(reference, n: int):
    """A ``_LinearModel``, ``"sines"`` or None (no closed form known)."""
    if len(getattr(reference, "states", ())) == 0 and _sinusoids(reference) is not None:
        return "sines"
    if hasattr(reference, "den") and hasattr(reference, "gain") and \
            _sinusoids(getattr(reference, "command", None)) is not None:
        return _LinearModel(reference, n)
    return None


def reference_trajectory(reference, t: np.ndarray, n: int) -> np.ndarray:
    """``Y_R`` on the grid ``t``, shape (N, n + 1): closed form where known, else integrated.

    Parameters
    ----------
    reference : a reference component (``evaluate(t, x, n)``)
    t : ndarray, shape (N,)
    n : int
        Highest derivative.
    """
    from scipy.integrate import solve_ivp  # deferred: ~0.3 s of start-up otherwise

    _check_order(reference, n)
    t = np.asarray(t, dtype=float)
    form = _closed_form(reference, n)
    if isinstance(form, _LinearModel):
        return form.trajectory(t)
    nr = len(reference.states)
    if nr == 0:
        return np.array([reference.evaluate(tk, (), n) for tk in t])
    p = reference.param_vector()

    def rhs(tk, x):
        dx = np.empty(nr)
        reference.rhs(tk, x, reference.command(tk), p, dx)
        return dx

    sol = solve_ivp(rhs, (t[0], t[-1]), np.asarray(reference.x0, float), t_eval=t,
                    method="DOP853", rtol=1e-10, atol=1e-12)
    return np.array([reference.evaluate(tk, sol.y[:, k], n) for k, tk in enumerate(t)])


def reference_bounds(reference, n: int, horizon: float | None = None, *, margin: float = 0.05,
                     points_per_second: int = 200) -> np.ndarray:
    """Bounds on ``|y_r^(k)|``, ``k = 0..n``, for all ``t >= 0``: the set ``Y_R`` of slide 3.

    Closed forms (see the module docstring) for sinusoids, multi-sines and linear reference
    models driven by them; the work does not grow with any horizon.

    Parameters
    ----------
    reference : a reference component
    n : int
        Highest derivative (the model's order).
    horizon : float, optional
        Only for a reference without a known closed form: the maxima are sampled over
        ``[0, horizon]`` (default 60 s), which bounds ``Y_R`` on that interval only.
    margin : float
        Relative enlargement of sampled maxima, for the values between samples (the
        closed-form parts need none).
    points_per_second : int
        Sampling density (raised to 20 samples per period of the fastest mode).

    Returns
    -------
    ndarray, shape (n + 1,)
    """
    _check_order(reference, n)
    form = _closed_form(reference, n)
    if form == "sines":
        amps, freqs, _, offset = _sinusoids(reference)
        k = np.arange(n + 1)
        b = (np.abs(amps)[None, :] * np.abs(freqs)[None, :] ** k[:, None]).sum(axis=1)
        b[0] += abs(offset)
        return b
    if isinstance(form, _LinearModel):
        mu, e0 = form.envelope()
        t1 = min(math.log(1.0 / _TRANSIENT_DECAY) / mu, _MAX_WINDOW)
        fastest = max(float(np.max(np.abs(np.linalg.eigvals(form.A)))),
                      float(np.max(np.abs(form.w), initial=0.0)))
        rate = max(points_per_second, 20.0 * fastest / (2 * math.pi))
        t = np.linspace(0.0, t1, int(math.ceil(t1 * rate)) + 1)
        sampled = (1.0 + margin) * np.max(np.abs(form.trajectory(t)), axis=0)
        after = form.steady_bound() + e0 * math.exp(-mu * t1)
        return np.maximum(sampled, after)
    horizon = 60.0 if horizon is None else float(horizon)
    if not (math.isfinite(horizon) and horizon > 0):
        raise DesignError(f"reference_bounds: the horizon must be > 0 and finite, got {horizon}")
    t = np.linspace(0.0, horizon, int(horizon * points_per_second) + 1)
    return (1.0 + margin) * np.max(np.abs(reference_trajectory(reference, t, n)), axis=0)
