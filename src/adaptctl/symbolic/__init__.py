"""Models given as SymPy expressions, compiled to the library's numba kernels.

- :class:`SymbolicIOModel`: Khalil's input-output form, its normal form and zero dynamics.
- :class:`SymbolicPlant`: a state-space plant, its output derivatives (Lie derivatives) and
  a check that it satisfies a given input-output form.
"""

from adaptctl.symbolic.model import SymbolicIOModel
from adaptctl.symbolic.plant import SymbolicPlant, check_io_form
from adaptctl.symbolic.signals import derivative_name, input_symbols, output_symbols

__all__ = ["SymbolicIOModel", "SymbolicPlant", "check_io_form", "derivative_name",
           "input_symbols", "output_symbols"]
