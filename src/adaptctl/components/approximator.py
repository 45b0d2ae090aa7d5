"""An approximator's regressor as a loop component: ``phi = phi(x_in)`` (Khalil, Lecture 4,
slides 48-52; the families in :mod:`adaptctl.approx`).

The component holds no weights. The adaptive law owns them as states, and the controller
forms ``F_hat = theta' phi``. The component evaluates the family's compiled kernel
``phi(x, data, out)`` on an input signal and writes the regressor vector. The family's
fixed data (centres, widths, knots) is the component's parameter block ``<name>.data.<k>``,
so a new width or domain reuses the compiled loop. Cost per evaluation: that of the
family's kernel, ``O(N)`` time and memory.

Loop declaration: no states; parameters ``<name>.data.0 ..``; reads the input vector signal
(``x_hat`` by default, the controller's saturated state estimate); writes the regressor
(``phi_f`` by default, labels ``phi_f.1 .. phi_f.N``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from adaptctl.approx import Approximator
from adaptctl.errors import ParameterError
from adaptctl.sim.contract import Call, Component, Declaration, ParamGroup, Signal, check_name


@dataclass(frozen=True)
class ApproximatorComponent(Component):
    """The regressor ``phi(x_in)`` of an :class:`~adaptctl.approx.Approximator`.

    Parameters
    ----------
    approximator : Approximator
    input : str
        The vector signal evaluated (shape (d,), d the approximator's input dimension).
    output : str
        The regressor signal written, shape (N,).
    name : str
    """

    approximator: Approximator
    input: str = "x_hat"
    output: str = "phi_f"
    name: str = "approximator"

    kind = "approximator"

    def __post_init__(self):
        if not isinstance(self.approximator, Approximator):
            raise ParameterError(f"approximator must be an adaptctl.approx.Approximator, got "
                                 f"{type(self.approximator).__name__}")
        check_name(self.input, "approximator input signal")
        check_name(self.output, "approximator output signal")

    @property
    def size(self) -> int:
        return self.approximator.size

    def declare(self, context: Mapping) -> Declaration:
        a = self.approximator
        data = tuple(float(v) for v in a.data)
        names = tuple(f"data.{k}" for k in range(len(data)))
        return Declaration(
            params=(ParamGroup("", names, data),),
            signals=(Signal(self.output, shape=a.size),),
            calls=(Call(a.kernel, (self.input, "p", f"out:{self.output}")),))
