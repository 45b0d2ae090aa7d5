"""Measurement noise on the output: ``y_meas(t) = y(t) + n_k``, held over ``[k/rate, (k+1)/rate)``.

Controllers run on computers and read noisy sensors. The noise sample ``n_k`` of hold
interval ``k = floor(t * rate)`` is a pure function of ``(seed, k)``: a counter-based
generator (SplitMix64, Steele, Lea and Flood, "Fast splittable pseudorandom number
generators", OOPSLA 2014) turned into a uniform on (0, 1) and, for Gaussian noise, into a
normal deviate by the Box-Muller transform. So the noise has no hidden state: the same seed
gives the same run, whatever the integrator, its steps or where a run paused, and a
re-evaluation at the same time gives the same value.

    Gaussian: n_k = std * N(0, 1);   uniform: n_k = bound * U(-1, 1);  the two add up.

Loop declaration (:mod:`adaptctl.sim.contract`): parameters ``noise.std``, ``noise.bound``,
``noise.rate`` (Hz), ``noise.seed``; reads the measured ``y``; writes ``y_meas``. With
``std = bound = 0`` (the default) ``y_meas = y`` exactly and the loop's numbers are those
of a loop without noise.

A hand-written generator because the loop needs one that is a stateless function of the
sample index and compiles inside the kernel; numpy's generators are stateful objects.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from adaptctl._jit import kernel
from adaptctl.components._base import finite_number
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import (NONNEGATIVE, POSITIVE, Call, Component, Declaration,
                                   ParamGroup, ParamRange, Signal, TimeEvents)

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


@kernel
def _splitmix64(z):
    z = z + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


@kernel
def _uniform(seed, k, stream):
    # a uniform on (0, 1) from the top 53 bits of the hash of (seed, k, stream)
    z = _splitmix64(np.uint64(seed) * np.uint64(3) + np.uint64(stream))
    z = _splitmix64(z ^ np.uint64(k))
    return ((z >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@kernel
def _noise_sample(seed, k, std, bound):
    n = 0.0
    if std != 0.0:
        u1 = _uniform(seed, k, 0)
        u2 = _uniform(seed, k, 1)
        n += std * math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
    if bound != 0.0:
        n += bound * (2.0 * _uniform(seed, k, 2) - 1.0)
    return n


@kernel
def _measure(t, y, p):
    # p = [std, bound, rate, seed]
    if p[0] == 0.0 and p[1] == 0.0:
        return y
    # + 1e-8 periods: at a hold instant the new sample, also when t * rate rounds below k;
    # the driver evaluates a step's end on an instant 1e-6 periods before it (TimeEvents)
    k = int(math.floor(t * p[2] + 1e-8))
    if k < 0:
        k = 0
    return y + _noise_sample(int(p[3]), k, p[0], p[1])


def noise_samples(seed: int, k, std: float = 1.0, bound: float = 0.0) -> np.ndarray:
    """The noise values ``n_k`` for the sample indices ``k`` (for tests and figures)."""
    k = np.atleast_1d(np.asarray(k, dtype=np.int64))
    return np.array([_noise_sample(int(seed), int(i), float(std), float(bound)) for i in k])


@dataclass(frozen=True)
class MeasurementNoise(Component):
    """Seeded noise on ``y``, held at ``rate`` samples per second.

    Parameters
    ----------
    std : float
        Standard deviation of the Gaussian part (>= 0).
    bound : float
        Bound of the uniform part (>= 0).
    rate : float
        Samples per second (> 0), e.g. 1000 for a 1 kHz sensor.
    seed : int
        ``0 <= seed < 2**31``; the same seed gives the same noise.
    name : str
    """

    std: float = 0.0
    bound: float = 0.0
    rate: float = 1000.0
    seed: int = 0
    name: str = "noise"

    kind = "noise"

    def __post_init__(self):
        for what in ("std", "bound"):
            if finite_number(getattr(self, what), f"noise {what}") < 0:
                raise ParameterError(f"noise {what} must be >= 0, got {getattr(self, what)}")
        finite_number(self.rate, "noise rate (samples per second)", positive=True)
        if not (isinstance(self.seed, (int, np.integer)) and 0 <= int(self.seed) < 2**31):
            raise ParameterError(f"noise seed must be an integer in [0, 2**31), got "
                                 f"{self.seed!r}")

    def declare(self, context: Mapping) -> Declaration:
        return Declaration(
            params=(ParamGroup("", ("std", "bound", "rate", "seed"),
                               (self.std, self.bound, self.rate, float(self.seed)),
                               ranges={"std": NONNEGATIVE, "bound": NONNEGATIVE,
                                       "rate": POSITIVE,
                                       "seed": ParamRange(lo=0.0, hi=2.0**31, hi_open=True,
                                                          integer=True)}),),
            signals=(Signal("y_meas"),),
            calls=(Call(_measure, ("t", "y", "p"), returns="y_meas"),),
            # y_meas jumps at every hold instant: adaptive steps stop there (while noise is on)
            time_events=TimeEvents("rate", active=("std", "bound")))
